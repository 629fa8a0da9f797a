//! The NeRF network of instant-ngp: hash encoding → density MLP (whose first output is the
//! log-density, all 16 outputs being the geometric features) → colour MLP on [features, SH(view
//! direction)] with a sigmoid; density through the truncated exponential.
mod config;

pub use config::{BackgroundMode, ColorLoss, MAX_HIDDEN_LAYERS, MAX_WIDTH, NerfConfig, OccupancyConfig};

use super::data::Aabb;
use crate::nn::{Activation, HashEncoding, Mlp, MlpCache, MlpConfig, SH_OUTPUTS, sh_forward};
use rayon::prelude::*;
use scenes::Camera;

/// Rows per rayon task in the element-wise steps between the network's layers.
const ROWS_PER_TASK: usize = 2048;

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
    use crate::nn::{AdamConfig, HashEncodingConfig};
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
