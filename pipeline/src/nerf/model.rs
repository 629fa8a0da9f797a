//! The NeRF network of instant-ngp: hash encoding → density MLP (whose first output is the
//! log-density, all 16 outputs being the geometric features) → colour MLP on [features, SH(view
//! direction)] with a sigmoid; density through the truncated exponential.
use super::data::Aabb;
use crate::nn::{Activation, AdamConfig, HashEncoding, HashEncodingConfig, Mlp, MlpCache, MlpConfig, SH_OUTPUTS, sh_forward};
use rayon::prelude::*;
use scenes::Camera;
use serde::{Deserialize, Serialize};

/// Rows per rayon task in the element-wise steps between the network's layers.
const ROWS_PER_TASK: usize = 2048;

/// Occupancy-grid settings (see [`super::occupancy::OccupancyGrid`]).
///
/// Defaults next to instant-ngp's: a CPU run lasts hundreds to a few thousand steps, not 35 000,
/// so the grid is coarser (each update queries every cell: 32³ cells cost as much as two training
/// batches, 64³ cells as sixteen, which took half of every step) and its history shorter. The
/// threshold is instant-ngp's density threshold: its 0.01 applies to its step of 1/1024 of the
/// bound's diagonal, ours is 4× longer (see `steps_per_diagonal`), so σ·Δt > 0.04 is the same σ.
/// At 0.01 the fog of a short run (σ ≈ 3–10 /m) kept every cell occupied on the default scene.
///
/// | field | here | instant-ngp |
/// |---|---|---|
/// | `resolution` | 32 | 128 per cascade |
/// | `update_interval` | 16 | 16 |
/// | `decay` | 0.8 | 0.95 |
/// | `min_optical_thickness` | 0.04 | 0.01 |
/// | `warmup_steps` | 32 | 256 |
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OccupancyConfig {
    /// Cells per axis over the scene bound.
    pub resolution: usize,
    /// Training steps between two updates.
    pub update_interval: u64,
    /// Factor applied to every cell's density at each update.
    pub decay: f32,
    /// A cell is occupied when σ·Δt exceeds min(this, mean σ·Δt).
    pub min_optical_thickness: f32,
    /// Steps during which every cell counts as occupied while the grid fills. instant-ngp's 256
    /// steps are more than a whole 60 s CPU run at the old defaults, so the grid never culled.
    pub warmup_steps: u64,
}

impl Default for OccupancyConfig {
    fn default() -> Self {
        OccupancyConfig { resolution: 32, update_interval: 16, decay: 0.8, min_optical_thickness: 0.04, warmup_steps: 32 }
    }
}

/// What a ray sees after the scene bound.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BackgroundMode {
    /// A random colour per training ray, composited into the target where the pixel is
    /// transparent (instant-ngp's choice for images with alpha): the model must make every opaque
    /// pixel's ray opaque inside the bound.
    Random,
    /// A learned colour per direction (a linear map of the degree-3 SH basis of the ray direction,
    /// then a sigmoid), used on training rays whose pixel is opaque (α = 1); transparent pixels
    /// still get a random colour. Photographs and our renders see desk and sky beyond the scene
    /// bound; without this the model fills the bound with view-dependent fog to explain them.
    /// (instant-ngp's learned environment map plays the same part.)
    Learned,
}

/// The colour loss of a training ray, per channel, on the difference e between the rendered and
/// the target colour (sRGB-encoded, [0, 1]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ColorLoss {
    /// e².
    L2,
    /// instant-ngp's NeRF loss: Huber with δ = 0.1, divided by 5 — e² for |e| < 0.1, else
    /// 0.2·|e| − 0.01; so its gradient is L2's clipped at |e| = 0.1 (robust to the renders'
    /// fireflies and to pixels the model cannot explain).
    Huber,
}

impl ColorLoss {
    /// Huber's δ (colour units).
    pub const HUBER_DELTA: f32 = 0.1;

    /// ∂loss/∂e divided by 2 (so that L2 gives e itself), per channel.
    pub fn half_gradient(self, e: glam::Vec3) -> glam::Vec3 {
        match self {
            ColorLoss::L2 => e,
            ColorLoss::Huber => e.clamp(glam::Vec3::splat(-Self::HUBER_DELTA), glam::Vec3::splat(Self::HUBER_DELTA)),
        }
    }
}

/// Everything that defines a NeRF model and its training.
///
/// Defaults, for a 2-core CPU, next to instant-ngp's (`base.json`; fields not listed are equal):
///
/// | field | here | instant-ngp | why |
/// |---|---|---|---|
/// | `encoding.log2_table_size` | 15 | 19 | see [`HashEncodingConfig`] |
/// | `steps_per_diagonal` | 256 | 1024 (√3/1024 in its unit cube) | 4× fewer samples per ray: at 1024, rays held up to 1000 samples, a batch only ~64 rays |
/// | `max_samples_per_ray` | 256 | 1024 | follows the step |
/// | `target_samples_per_step` | 2¹⁴ | 2¹⁸ | ~250 rays per step at ~0.3 s per step instead of one step per second |
/// | `occupancy` | see [`OccupancyConfig`] | | |
/// | `background` | learned after 30 random-background steps | random (synthetic data) or a learned environment map | our images see desk and sky beyond the bound |
/// | `adam` | lr 1e-2, β 0.9/0.99, ε 1e-15 | same | decay scaled to short runs, see [`AdamConfig`] |
/// | `distortion_weight` | 0 (off) | none | Mip-NeRF 360 uses 0.01; see the field |
/// | `bound_scale` | 1 | `aabb_scale` | the scene bound itself; larger for captures |
/// | `floor_coverage` | 0.9 | none | the bound reaches over the floor the cameras see, see the field |
/// | `loss` | Huber, δ 0.1 | Huber, δ 0.1 | |
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NerfConfig {
    /// Position encoding.
    pub encoding: HashEncodingConfig,
    /// Width of the density MLP's hidden layers (instant-ngp: 64).
    pub density_hidden: usize,
    /// Hidden layers of the density MLP (instant-ngp: 1).
    pub density_layers: usize,
    /// Outputs of the density MLP: log-density plus geometric features (instant-ngp: 16).
    pub geo_features: usize,
    /// Width of the colour MLP's hidden layers (instant-ngp: 64).
    pub color_hidden: usize,
    /// Hidden layers of the colour MLP (instant-ngp: 2).
    pub color_layers: usize,
    /// Optimiser.
    pub adam: AdamConfig,
    /// L2 regularisation of the MLP weights (instant-ngp: 1e-6).
    pub mlp_l2: f32,
    /// Occupancy grid.
    pub occupancy: OccupancyConfig,
    /// Ray-marching steps along the bound's diagonal: Δt = diagonal / this (instant-ngp: √3/1024 of
    /// its unit cube, i.e. 1024 along the diagonal; 256 here, 3 mm on the default scene).
    pub steps_per_diagonal: u32,
    /// Samples per ray at most.
    pub max_samples_per_ray: usize,
    /// Samples aimed at per training step; the number of rays adapts to it (instant-ngp: 2¹⁸;
    /// 2¹⁴ here).
    pub target_samples_per_step: usize,
    /// Rays per step at most.
    pub max_rays_per_step: usize,
    /// Transmittance below which a ray stops (early ray termination; instant-ngp: 1e-4).
    pub min_transmittance: f32,
    /// Background behind the bound (default [`BackgroundMode::Learned`]).
    pub background: BackgroundMode,
    /// Under [`BackgroundMode::Learned`], steps trained on a random background first (default
    /// 30), so that surfaces become dense before the learned background can take over light
    /// that density should stop: a learned background from step 1 left the smoke run's density
    /// below σ = 10 /m everywhere after 40 steps (an empty density cloud).
    pub background_warmup_steps: u64,
    /// Weight λ of the distortion loss (Mip-NeRF 360; see [`super::render::distortion_backward`]),
    /// added to the colour MSE as λ × its mean over the batch's rays; 0 (the default) turns it
    /// off, as in instant-ngp. It pulls each ray's weight together. On the default scene in 2000
    /// steps even λ = 0.01 cost 3.7 dB of held-out PSNR and doubled the depth errors: Adam
    /// normalises each parameter's step, so the loss's small but consistent push outweighs the
    /// noisy colour gradient of a short run's few rays per step.
    pub distortion_weight: f32,
    /// The model's bound is the scene bound scaled by this about its centre (instant-ngp's
    /// `aabb_scale`; default 1, in 1..=16), so that density can explain what the views see just
    /// beyond the scene bound (for a capture, whatever surrounds the objects); the density cloud
    /// and the depth scores stay in the scene bound, and the step stays 1/`steps_per_diagonal`
    /// of the scene bound's diagonal. On the default scene 2 changed neither held-out PSNR
    /// (25.5 dB after 2000 steps) nor depth error much, at 2.5× fewer rays per step.
    pub bound_scale: f32,
    /// Extends the model's bound in x and y (world, z up) over the floor the training cameras
    /// see: to the central `floor_coverage` fraction, per axis, of the points where the training
    /// pixels' rays cross the plane of the bound's bottom face (0 turns it off; at most 0.99). No
    /// ground truth is used, only the cameras. A bound that stops short of the visible desk makes
    /// the model explain the desk beyond it with view-dependent fog inside the bound (the
    /// floaters instant-ngp's dataset tips warn of); the step, the density cloud and the depth
    /// scores stay with the scene bound.
    pub floor_coverage: f32,
    /// Colour loss per channel.
    pub loss: ColorLoss,
    /// Root seed of every random choice (initialisation, rays, jitter, background, grid samples).
    pub seed: u64,
}

impl Default for NerfConfig {
    fn default() -> Self {
        NerfConfig {
            encoding: HashEncodingConfig::default(),
            density_hidden: 64,
            density_layers: 1,
            geo_features: 16,
            color_hidden: 64,
            color_layers: 2,
            adam: AdamConfig::default(),
            mlp_l2: 1e-6,
            occupancy: OccupancyConfig::default(),
            steps_per_diagonal: 256,
            max_samples_per_ray: 256,
            target_samples_per_step: 1 << 14,
            max_rays_per_step: 1 << 14,
            min_transmittance: 1e-4,
            background: BackgroundMode::Learned,
            background_warmup_steps: 30,
            distortion_weight: 0.0,
            bound_scale: 1.0,
            floor_coverage: 0.9,
            loss: ColorLoss::Huber,
            seed: 42,
        }
    }
}

impl NerfConfig {
    /// Checks the fields a model cannot be built or trained with; names the first bad one.
    pub fn validate(&self) -> crate::error::Result<()> {
        use crate::error::PipelineError;
        let e = &self.encoding;
        if e.levels == 0 {
            return Err(PipelineError::invalid("config.encoding.levels", "0: must be positive"));
        }
        if !crate::nn::SUPPORTED_FEATURES.contains(&e.features) {
            return Err(PipelineError::invalid(
                "config.encoding.features",
                format!("{} features per entry; supported: {:?}", e.features, crate::nn::SUPPORTED_FEATURES),
            ));
        }
        if e.log2_table_size > 26 {
            return Err(PipelineError::invalid("config.encoding.log2_table_size", "must be at most 26"));
        }
        if !(self.distortion_weight >= 0.0 && self.distortion_weight.is_finite()) {
            return Err(PipelineError::invalid("config.distortion_weight", "must be finite and non-negative"));
        }
        if !(self.bound_scale >= 1.0 && self.bound_scale <= 16.0) {
            return Err(PipelineError::invalid("config.bound_scale", "must be in 1..=16"));
        }
        if !(0.0..=0.99).contains(&self.floor_coverage) {
            return Err(PipelineError::invalid("config.floor_coverage", format!("{}: must be in 0..=0.99", self.floor_coverage)));
        }
        if self.occupancy.resolution == 0 || self.occupancy.resolution > 1024 {
            return Err(PipelineError::invalid("config.occupancy.resolution", "must be in 1..=1024"));
        }
        // Network shape: a zero width used to panic deep in the first forward pass.
        for (field, value, max) in [
            ("geo_features", self.geo_features, MAX_WIDTH),
            ("density_hidden", self.density_hidden, MAX_WIDTH),
            ("color_hidden", self.color_hidden, MAX_WIDTH),
        ] {
            if !(1..=max).contains(&value) {
                return Err(PipelineError::invalid(format!("config.{field}"), format!("{value}: must be in 1..={max}")));
            }
        }
        for (field, value) in [("density_layers", self.density_layers), ("color_layers", self.color_layers)] {
            if value > MAX_HIDDEN_LAYERS {
                return Err(PipelineError::invalid(
                    format!("config.{field}"),
                    format!("{value}: must be at most {MAX_HIDDEN_LAYERS}"),
                ));
            }
        }
        self.adam.validate("config.adam")?;
        if !(self.mlp_l2 >= 0.0 && self.mlp_l2.is_finite()) {
            return Err(PipelineError::invalid("config.mlp_l2", format!("{}: must be finite and non-negative", self.mlp_l2)));
        }
        // Sampling.
        if self.max_samples_per_ray == 0 {
            return Err(PipelineError::invalid("config.max_samples_per_ray", "0: must be at least 1"));
        }
        if !(self.min_transmittance > 0.0 && self.min_transmittance < 1.0) {
            return Err(PipelineError::invalid(
                "config.min_transmittance",
                format!("{}: must be in (0, 1)", self.min_transmittance),
            ));
        }
        Ok(())
    }
}

/// `bound` extended in x and y to the central `coverage` fraction (per axis) of the points where
/// the cameras' pixel rays (every 4th pixel in each direction) cross the plane of the bound's
/// bottom face going down; `bound` itself for coverage 0 or no such crossing. Never shrinks.
pub fn floor_extended(bound: Aabb, cameras: &[Camera], coverage: f32) -> Aabb {
    if coverage <= 0.0 {
        return bound;
    }
    let floor = bound.min.z;
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    for cam in cameras {
        for y in (0..cam.height).step_by(4) {
            for x in (0..cam.width).step_by(4) {
                let ray = super::render::Ray::through_pixel(cam, glam::Vec2::new(x as f32 + 0.5, y as f32 + 0.5));
                if ray.dir.z < 0.0 && ray.origin.z > floor {
                    let p = ray.origin + ray.dir * ((floor - ray.origin.z) / ray.dir.z);
                    xs.push(p.x);
                    ys.push(p.y);
                }
            }
        }
    }
    if xs.is_empty() {
        return bound;
    }
    let tail = 0.5 * (1.0 - coverage.min(0.99));
    let quantiles = |v: &mut Vec<f32>| {
        v.sort_by(f32::total_cmp);
        let at = |q: f32| v[((q * (v.len() - 1) as f32).round() as usize).min(v.len() - 1)];
        (at(tail), at(1.0 - tail))
    };
    let ((x0, x1), (y0, y1)) = (quantiles(&mut xs), quantiles(&mut ys));
    Aabb {
        min: glam::Vec3::new(bound.min.x.min(x0), bound.min.y.min(y0), bound.min.z),
        max: glam::Vec3::new(bound.max.x.max(x1), bound.max.y.max(y1), bound.max.z),
    }
}

/// Widest MLP layer (and most geometric features) [`NerfConfig::validate`] accepts; instant-ngp
/// uses 64.
pub const MAX_WIDTH: usize = 1024;
/// Most hidden layers per MLP [`NerfConfig::validate`] accepts; instant-ngp uses 1 and 2.
pub const MAX_HIDDEN_LAYERS: usize = 16;

/// The trainable parts of a NeRF and the bounds they live in.
#[derive(Debug, Clone, PartialEq)]
pub struct NerfModel {
    /// Configuration.
    pub config: NerfConfig,
    /// The model's bound (world m): the scene bound scaled by `config.bound_scale`, then extended
    /// over the visible floor (`config.floor_coverage`); positions are normalised to its unit cube for the encoding, rays are marched inside it.
    pub bound: Aabb,
    /// The scene bound (world m): where the density cloud is taken and depth is scored.
    pub region: Aabb,
    /// Position encoding.
    pub encoding: HashEncoding,
    /// Encoding → [log σ, geometric features].
    pub density: Mlp,
    /// [geometric features, SH(direction)] → RGB (sigmoid).
    pub color: Mlp,
    /// SH(direction) → background RGB (sigmoid), used under [`BackgroundMode::Learned`].
    pub background: Mlp,
}

/// Forward state of a batch of samples, kept for the backward pass. Reusing one cache across
/// steps reuses its buffers (fresh multi-megabyte buffers every step cost page faults).
#[derive(Debug, Clone, Default)]
pub struct SampleCache {
    /// Unit-cube positions of the samples.
    pub unit: Vec<[f32; 3]>,
    /// Encodings (samples × L·F).
    pub encoded: Vec<f32>,
    /// Density MLP state.
    pub density: MlpCache,
    /// Colour MLP inputs and state.
    pub color: MlpCache,
    /// σ per sample, 1/m.
    pub sigma: Vec<f32>,
    /// Seconds spent in the encoding.
    pub t_encoding: f64,
    /// Seconds spent in the MLPs.
    pub t_mlp: f64,
    /// Scratch: SH of the directions, colour-MLP input rows, and the backward pass's gradients
    /// w.r.t. colour input, geometric features and encoding.
    scratch: [Vec<f32>; 5],
}

impl NerfModel {
    /// A freshly initialised model for the scene bound `region` (world m) seen by the training
    /// `cameras` (they set the bound's reach over the floor, see [`NerfConfig::floor_coverage`]).
    /// `config` must pass [`NerfConfig::validate`] (the trainer and the checkpoint loader check it
    /// first); a zero layer width panics.
    pub fn new(config: NerfConfig, region: Aabb, cameras: &[Camera]) -> NerfModel {
        let bound = floor_extended(region.scaled(config.bound_scale), cameras, config.floor_coverage);
        let s = config.seed;
        let encoding = config.encoding.init(scenes::rng::hash(s, &[1]));
        let density = MlpConfig {
            n_in: encoding.n_outputs(),
            hidden: config.density_hidden,
            hidden_layers: config.density_layers,
            n_out: config.geo_features,
            hidden_activation: Activation::Relu,
            output_activation: Activation::None,
            bias: false,
        }
        .init(scenes::rng::hash(s, &[2]));
        let color = MlpConfig {
            n_in: config.geo_features + SH_OUTPUTS,
            hidden: config.color_hidden,
            hidden_layers: config.color_layers,
            n_out: 3,
            hidden_activation: Activation::Relu,
            output_activation: Activation::Sigmoid,
            bias: false,
        }
        .init(scenes::rng::hash(s, &[3]));
        let background = MlpConfig {
            n_in: SH_OUTPUTS,
            hidden: 0,
            hidden_layers: 0,
            n_out: 3,
            hidden_activation: Activation::None,
            output_activation: Activation::Sigmoid,
            bias: false,
        }
        .init(scenes::rng::hash(s, &[4]));
        NerfModel { config, bound, region, encoding, density, color, background }
    }

    /// Learned background colours (RGB in [0, 1]) seen along unit directions `dirs` (world),
    /// with the state [`Self::background_backward`] needs.
    pub fn background_forward(&self, dirs: &[[f32; 3]], cache: &mut MlpCache) {
        let mut sh = vec![0.0f32; dirs.len() * SH_OUTPUTS];
        sh_forward(dirs, &mut sh);
        self.background.forward(&sh, cache);
    }

    /// Adds ∂L/∂(background weights) to `grads` given ∂L/∂rgb (directions × 3).
    pub fn background_backward(&self, cache: &mut MlpCache, drgb: &[f32], grads: &mut [crate::nn::DenseGrad]) {
        self.background.backward(cache, drgb, grads, None);
    }

    /// Ray-marching step, m: the scene bound's diagonal over `steps_per_diagonal`.
    pub fn step_size(&self) -> f32 {
        self.region.diagonal() / self.config.steps_per_diagonal.max(1) as f32
    }

    /// Factor from the network's density to σ in 1/m: σ = trunc_exp(x) / (longest side of the
    /// bound, m). The network so works in units of the bound, as instant-ngp's in its unit cube,
    /// and a fresh network (x ≈ 0) has σ·Δt below the occupancy threshold at any scene scale.
    pub fn density_scale(&self) -> f32 {
        1.0 / self.bound.extent().max_element()
    }

    /// σ (1/m) at world points, evaluating only the encoding and the density MLP; chunks of
    /// points run in parallel, each with its own buffers.
    pub fn query_density(&self, points_world: &[glam::Vec3]) -> Vec<f32> {
        let (g, k) = (self.config.geo_features, self.density_scale());
        let mut out = vec![0.0f32; points_world.len()];
        out.par_chunks_mut(4096).zip(points_world.par_chunks(4096)).for_each(|(o, chunk)| {
            let unit: Vec<[f32; 3]> = chunk.iter().map(|p| self.bound.to_unit(*p).to_array()).collect();
            let mut enc = vec![0.0; unit.len() * self.encoding.n_outputs()];
            self.encoding.forward(&unit, &mut enc);
            let mut cache = MlpCache::default();
            self.density.forward(&enc, &mut cache);
            o.iter_mut().zip(cache.output.chunks(g)).for_each(|(s, r)| *s = k * Activation::TruncExp.value(r[0]));
        });
        out
    }

    /// Forward pass on samples at world positions `points` seen along unit directions `dirs`:
    /// fills `cache` (σ in `cache.sigma`, RGB in `cache.color.output`).
    pub fn forward(&self, points: &[glam::Vec3], dirs: &[[f32; 3]], cache: &mut SampleCache) {
        let n = points.len();
        let t0 = std::time::Instant::now();
        // The element-wise steps run in parallel chunks too: serial, they left a core idle for
        // about a tenth of each training step.
        cache.unit.resize(n, [0.0; 3]);
        cache
            .unit
            .par_iter_mut()
            .zip(points.par_iter())
            .with_min_len(ROWS_PER_TASK)
            .for_each(|(u, p)| *u = self.bound.to_unit(*p).to_array());
        cache.encoded.resize(n * self.encoding.n_outputs(), 0.0);
        self.encoding.forward(&cache.unit, &mut cache.encoded);
        let t1 = std::time::Instant::now();
        self.density.forward(&cache.encoded, &mut cache.density);
        let (g, k) = (self.config.geo_features, self.density_scale());
        cache.sigma.resize(n, 0.0);
        cache
            .sigma
            .par_iter_mut()
            .zip(cache.density.output.par_chunks(g))
            .with_min_len(ROWS_PER_TASK)
            .for_each(|(s, r)| *s = k * Activation::TruncExp.value(r[0]));
        let w = g + SH_OUTPUTS;
        let [sh, input, ..] = &mut cache.scratch;
        sh.resize(n * SH_OUTPUTS, 0.0);
        sh_forward(dirs, sh);
        input.resize(n * w, 0.0);
        input
            .par_chunks_mut(ROWS_PER_TASK * w)
            .zip(cache.density.output.par_chunks(ROWS_PER_TASK * g))
            .zip(sh.par_chunks(ROWS_PER_TASK * SH_OUTPUTS))
            .for_each(|((rows, geo), sh)| {
                for ((row, geo), s) in rows.chunks_mut(w).zip(geo.chunks(g)).zip(sh.chunks(SH_OUTPUTS)) {
                    row[..g].copy_from_slice(geo);
                    row[g..].copy_from_slice(s);
                }
            });
        self.color.forward(input, &mut cache.color);
        cache.t_encoding += (t1 - t0).as_secs_f64();
        cache.t_mlp += t1.elapsed().as_secs_f64();
    }

    /// Backward pass from ∂L/∂σ and ∂L/∂rgb (samples × 3) into `grads`.
    pub fn backward(&self, cache: &mut SampleCache, dsigma: &[f32], drgb: &[f32], grads: &mut NerfGrads) {
        let g = self.config.geo_features;
        let w = g + SH_OUTPUTS;
        let n = dsigma.len();
        let t0 = std::time::Instant::now();
        let [_, _, dcolor_in, dgeo, denc] = &mut cache.scratch;
        dcolor_in.resize(n * w, 0.0);
        self.color.backward(&mut cache.color, drgb, &mut grads.color, Some(dcolor_in));
        let k = self.density_scale();
        dgeo.resize(n * g, 0.0);
        let (pre_sigma, sigma) = (&cache.density.output, &cache.sigma);
        dgeo.par_chunks_mut(g).zip(dcolor_in.par_chunks(w)).enumerate().with_min_len(ROWS_PER_TASK).for_each(|(i, (dg, dc))| {
            dg.copy_from_slice(&dc[..g]);
            dg[0] += dsigma[i] * k * Activation::TruncExp.derivative(pre_sigma[i * g], sigma[i]);
        });
        denc.resize(cache.encoded.len(), 0.0);
        self.density.backward(&mut cache.density, dgeo, &mut grads.density, Some(denc));
        let t1 = std::time::Instant::now();
        self.encoding.backward(&cache.unit, denc, &mut grads.encoding);
        cache.t_mlp += (t1 - t0).as_secs_f64();
        cache.t_encoding += t1.elapsed().as_secs_f64();
    }

    /// Zeroed gradients for this model.
    pub fn zero_grad(&self) -> NerfGrads {
        NerfGrads {
            encoding: vec![0.0; self.encoding.params.len()],
            density: self.density.zero_grad(),
            color: self.color.zero_grad(),
            background: self.background.zero_grad(),
        }
    }
}

/// Gradients of a [`NerfModel`]'s parameters.
#[derive(Debug, Clone)]
pub struct NerfGrads {
    /// Hash tables.
    pub encoding: Vec<f32>,
    /// Density MLP layers.
    pub density: Vec<crate::nn::DenseGrad>,
    /// Colour MLP layers.
    pub color: Vec<crate::nn::DenseGrad>,
    /// Background layer.
    pub background: Vec<crate::nn::DenseGrad>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    #[test]
    fn a_scaled_bound_keeps_the_scene_region_and_the_step() {
        let region = Aabb { min: Vec3::new(-0.2, -0.1, 0.0), max: Vec3::new(0.2, 0.3, 0.2) };
        let one = NerfModel::new(NerfConfig { floor_coverage: 0.0, ..Default::default() }, region, &[]);
        let two = NerfModel::new(NerfConfig { bound_scale: 2.0, floor_coverage: 0.0, ..Default::default() }, region, &[]);
        assert_eq!((one.bound, one.region), (region, region));
        assert_eq!(two.region, region);
        let want = Aabb { min: Vec3::new(-0.4, -0.3, -0.1), max: Vec3::new(0.4, 0.5, 0.3) };
        assert!((two.bound.min - want.min).abs().max_element() < 1e-6 && (two.bound.max - want.max).abs().max_element() < 1e-6);
        assert_eq!(one.step_size(), two.step_size());
        assert!(NerfConfig { bound_scale: 0.5, ..Default::default() }.validate().is_err());
    }

    #[test]
    fn the_bound_reaches_over_the_floor_the_cameras_see() {
        // A camera 1 m above the floor looking straight down, 90° field of view on a square
        // image: its footprint on z = 0 is [−1, 1]²; the sampled pixels (every 4th of 40, at
        // their centres) reach from −0.975 to 0.825.
        let down = Camera::look_at("down", 40, 40, std::f32::consts::FRAC_PI_2, Vec3::new(0.0, 0.0, 1.0), Vec3::ZERO);
        let region = Aabb { min: Vec3::new(-0.1, -0.1, 0.0), max: Vec3::new(0.1, 0.1, 0.2) };
        let wide = floor_extended(region, std::slice::from_ref(&down), 0.98);
        for (got, want) in [(wide.min.x, -0.975), (wide.max.x, 0.825), (wide.min.z, 0.0), (wide.max.z, 0.2)] {
            assert!((got - want).abs() < 1e-4, "{got} vs {want}");
        }
        // The y axis of an OpenCV image points down the image, so which end is −0.975 depends on
        // the camera's roll; the span is the same.
        assert!(((wide.max.y - wide.min.y) - 1.8).abs() < 1e-4, "{wide:?}");
        assert_eq!(floor_extended(region, std::slice::from_ref(&down), 0.0), region, "0 turns it off");
        // A camera looking up sees no floor; a bound wider than the footprint is kept.
        let up = Camera::look_at("up", 40, 40, 1.0, Vec3::new(0.0, 0.0, 1.0), Vec3::new(0.0, 0.0, 2.0));
        assert_eq!(floor_extended(region, &[up], 0.9), region);
        let big = Aabb { min: Vec3::new(-5.0, -5.0, 0.0), max: Vec3::new(5.0, 5.0, 0.2) };
        assert_eq!(floor_extended(big, &[down], 0.9), big);
        assert!(NerfConfig { floor_coverage: 1.0, ..Default::default() }.validate().is_err());
    }

    #[test]
    fn huber_is_l2_with_its_gradient_clipped_at_a_tenth() {
        // instant-ngp: huber(e, 0.1) / 5 = e² below 0.1, 0.2·|e| − 0.01 above; half its gradient
        // is e below and ±0.1 above, L2's half gradient e everywhere.
        let e = Vec3::new(0.05, -0.3, 0.1);
        assert_eq!(ColorLoss::L2.half_gradient(e), e);
        assert_eq!(ColorLoss::Huber.half_gradient(e), Vec3::new(0.05, -0.1, 0.1));
    }

    #[test]
    fn unusable_configs_are_refused_naming_the_field() {
        assert!(NerfConfig::default().validate().is_ok());
        let err = |c: NerfConfig| c.validate().unwrap_err().to_string();
        let d = NerfConfig::default;
        for (cfg, field) in [
            (NerfConfig { density_hidden: 0, ..d() }, "config.density_hidden"),
            (NerfConfig { color_hidden: 0, ..d() }, "config.color_hidden"),
            (NerfConfig { color_hidden: 1 << 20, ..d() }, "config.color_hidden"),
            (NerfConfig { geo_features: 0, ..d() }, "config.geo_features"),
            (NerfConfig { density_layers: 1000, ..d() }, "config.density_layers"),
            (NerfConfig { color_layers: 17, ..d() }, "config.color_layers"),
            (NerfConfig { adam: AdamConfig { beta1: 1.0, ..Default::default() }, ..d() }, "config.adam.beta1"),
            (NerfConfig { adam: AdamConfig { beta2: 1.5, ..Default::default() }, ..d() }, "config.adam.beta2"),
            (NerfConfig { adam: AdamConfig { lr: -1e-2, ..Default::default() }, ..d() }, "config.adam.lr"),
            (NerfConfig { adam: AdamConfig { epsilon: 0.0, ..Default::default() }, ..d() }, "config.adam.epsilon"),
            (NerfConfig { mlp_l2: f32::NAN, ..d() }, "config.mlp_l2"),
            (NerfConfig { max_samples_per_ray: 0, ..d() }, "config.max_samples_per_ray"),
            (NerfConfig { min_transmittance: 0.0, ..d() }, "config.min_transmittance"),
            (NerfConfig { min_transmittance: 1.0, ..d() }, "config.min_transmittance"),
            (NerfConfig { min_transmittance: f32::NAN, ..d() }, "config.min_transmittance"),
        ] {
            let e = err(cfg);
            assert!(e.contains(field), "{field}: {e}");
        }
        // No hidden layers is a linear map, which is allowed.
        assert!(NerfConfig { density_layers: 0, ..d() }.validate().is_ok());
    }

    #[test]
    fn model_gradients_match_finite_differences() {
        let cfg = NerfConfig {
            encoding: HashEncodingConfig { levels: 3, log2_table_size: 8, features: 2, n_min: 2, n_max: 8 },
            density_hidden: 8,
            color_hidden: 8,
            geo_features: 4,
            ..Default::default()
        };
        let mut m = NerfModel::new(cfg, Aabb { min: Vec3::new(-1.0, -1.0, 0.0), max: Vec3::new(1.0, 1.0, 0.5) }, &[]);
        m.encoding.params.iter_mut().enumerate().for_each(|(i, v)| *v = scenes::rng::uniform(4, &[i as u64]) - 0.5);
        let n = 16;
        let pts: Vec<Vec3> = (0..n)
            .map(|i| {
                Vec3::new(
                    1.8 * scenes::rng::uniform(5, &[i, 0]) - 0.9,
                    1.8 * scenes::rng::uniform(5, &[i, 1]) - 0.9,
                    0.45 * scenes::rng::uniform(5, &[i, 2]),
                )
            })
            .collect();
        let dirs: Vec<[f32; 3]> = (0..n).map(|i| Vec3::new(0.3, -0.2 + 0.05 * i as f32, -0.9).normalize().to_array()).collect();
        let rs: Vec<f32> = (0..n).map(|i| scenes::rng::uniform(6, &[i]) - 0.5).collect();
        let rc: Vec<f32> = (0..3 * n).map(|i| scenes::rng::uniform(7, &[i]) - 0.5).collect();
        let loss = |m: &NerfModel| -> f64 {
            let mut c = SampleCache::default();
            m.forward(&pts, &dirs, &mut c);
            c.sigma.iter().zip(&rs).map(|(a, b)| (*a * *b) as f64).sum::<f64>()
                + c.color.output.iter().zip(&rc).map(|(a, b)| (*a * *b) as f64).sum::<f64>()
        };
        let mut cache = SampleCache::default();
        m.forward(&pts, &dirs, &mut cache);
        let mut grads = m.zero_grad();
        m.backward(&mut cache, &rs, &rc, &mut grads);
        // Central differences at steps h and h/2; where they disagree the step crossed a ReLU kink
        // and the entry is skipped (counted, and only a few may be).
        let mut skipped = 0;
        let mut checked = 0;
        let mut check = |perturb: &dyn Fn(&mut NerfModel, f32), an: f32, what: String| {
            let fd_at = |h: f32| {
                let (mut p, mut q) = (m.clone(), m.clone());
                perturb(&mut p, h);
                perturb(&mut q, -h);
                (loss(&p) - loss(&q)) / (2.0 * h as f64)
            };
            let (a, b) = (fd_at(1e-3), fd_at(5e-4));
            if (a - b).abs() > 1e-3 + 1e-2 * a.abs() {
                skipped += 1;
                return;
            }
            checked += 1;
            assert!((a - an as f64).abs() < 1e-3 + 2e-2 * a.abs(), "{what}: fd {a} vs {an}");
        };
        for i in (0..m.encoding.params.len()).step_by(5) {
            check(&|m, h| m.encoding.params[i] += h, grads.encoding[i], format!("table {i}"));
        }
        for l in 0..m.density.layers.len() {
            for i in 0..m.density.layers[l].weights.len() {
                check(&|m, h| m.density.layers[l].weights[i] += h, grads.density[l].weights[i], format!("density {l}/{i}"));
            }
        }
        for l in 0..m.color.layers.len() {
            for i in (0..m.color.layers[l].weights.len()).step_by(3) {
                check(&|m, h| m.color.layers[l].weights[i] += h, grads.color[l].weights[i], format!("colour {l}/{i}"));
            }
        }
        assert!(skipped * 20 < checked, "{skipped} of {} entries sit on kinks", skipped + checked);
    }
}
