//! The configuration of a NeRF model and its training ([`NerfConfig`]): occupancy grid,
//! background, colour loss, and the limits of its validation.
use crate::nn::{AdamConfig, HashEncodingConfig};
use serde::{Deserialize, Serialize};

/// Occupancy-grid settings (see [`crate::nerf::occupancy::OccupancyGrid`]).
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
    /// Weight λ of the distortion loss (Mip-NeRF 360; see [`crate::nerf::render::distortion_backward`]),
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

/// Widest MLP layer (and most geometric features) [`NerfConfig::validate`] accepts; instant-ngp
/// uses 64.
pub const MAX_WIDTH: usize = 1024;
/// Most hidden layers per MLP [`NerfConfig::validate`] accepts; instant-ngp uses 1 and 2.
pub const MAX_HIDDEN_LAYERS: usize = 16;
