//! The WGSL modules and the uniform blocks their kernels read (`#[repr(C)]`, laid out as the
//! WGSL structs of the same name: 16-byte aligned vectors, padded to 16 bytes).
use bytemuck::{Pod, Zeroable};

const COMMON: &str = include_str!("shaders/common.wgsl");

/// A module's source with the shared helpers (`common.wgsl`) in front.
pub fn source(module: &str) -> String {
    let body = match module {
        "hash" => include_str!("shaders/hash.wgsl"),
        "dense" => include_str!("shaders/dense.wgsl"),
        "adam" => include_str!("shaders/adam.wgsl"),
        "nerf" => include_str!("shaders/nerf.wgsl"),
        "rays" => include_str!("shaders/rays.wgsl"),
        other => panic!("no WGSL module `{other}`"),
    };
    format!("{COMMON}\n{body}")
}

/// Activation codes of `common.wgsl`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Act {
    /// Identity.
    None = 0,
    /// max(0, x).
    Relu = 1,
    /// 1 / (1 + e^−x).
    Sigmoid = 2,
}

/// `HashDims` of hash.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct HashDims {
    /// Rows the buffers hold.
    pub capacity: u32,
    /// Levels L.
    pub levels: u32,
    /// Features per entry F.
    pub features: u32,
    /// L·F.
    pub width: u32,
}

/// `Level` of hash.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct LevelInfo {
    /// Cells per unit length.
    pub res: u32,
    /// 1 where the level is indexed densely.
    pub dense: u32,
    /// Entries in the level's table.
    pub size: u32,
    /// First entry of the level.
    pub offset: u32,
}

/// `DenseDims` of dense.wgsl (the shape and activation are its pipeline constants).
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct DenseDims {
    /// Rows the buffers hold.
    pub capacity: u32,
    /// 1: the backward pass writes ∂L/∂x.
    pub write_dx: u32,
    /// Padding.
    pub pad: [u32; 2],
}

/// `AdamDims` of adam.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct AdamDims {
    /// Parameters in the tensor.
    pub n: u32,
    /// 1: entries with a zero gradient are left alone (hash tables).
    pub sparse: u32,
    /// The tensor's index (reported by the finite check).
    pub tensor: u32,
    /// Padding.
    pub pad: u32,
    /// β₁.
    pub beta1: f32,
    /// β₂.
    pub beta2: f32,
    /// ε.
    pub epsilon: f32,
    /// Bias-corrected learning rate.
    pub step: f32,
    /// L2 regularisation.
    pub l2: f32,
    /// Padding.
    pub pad1: [f32; 3],
}

/// `GlueDims` of nerf.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GlueDims {
    /// Rows the buffers hold.
    pub capacity: u32,
    /// Geometric features g.
    pub geo: u32,
    /// σ = this · exp(log-density), 1/m.
    pub density_scale: f32,
    /// Padding.
    pub pad: u32,
}

/// `StepDims` of rays.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct StepDims {
    /// Rays this step.
    pub n_rays: u32,
    /// Samples the buffers hold.
    pub capacity: u32,
    /// Samples per ray at most.
    pub max_samples: u32,
    /// Training views.
    pub n_views: u32,
    /// Pixels over all training views.
    pub total_pixels: u32,
    /// Seed (low bits of the config's seed).
    pub seed: u32,
    /// Step number (1-based).
    pub step: u32,
    /// 1: opaque pixels use the learned background.
    pub learned_bg: u32,
    /// Occupancy-grid cells per axis.
    pub grid_res: u32,
    /// 1: Huber loss, 0: L2.
    pub huber: u32,
    /// Padding.
    pub pad0: [u32; 2],
    /// Model bound, world m (w unused).
    pub bound_min: [f32; 4],
    /// Model bound, world m (w unused).
    pub bound_max: [f32; 4],
    /// Marching step, m.
    pub dt: f32,
    /// Early-termination transmittance.
    pub min_transmittance: f32,
    /// 2 / (3 · rays).
    pub loss_scale: f32,
    /// Padding.
    pub pad2: f32,
}

/// `Camera` of rays.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct CameraRecord {
    /// Rows of world_from_camera's rotation, translation in w.
    pub rot: [[f32; 4]; 3],
    /// fx, fy, cx, cy (px).
    pub intrinsics: [f32; 4],
    /// width, height, first pixel in the pixel buffer, 0.
    pub size: [u32; 4],
}

/// `Sample` of common.wgsl: unit-cube position (w: t) and direction (w: ray index as bits).
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, PartialEq)]
pub struct SampleRecord {
    /// Unit-cube position; w: ray parameter t (m).
    pub pos: [f32; 4],
    /// Unit direction; w: the ray's index (bits).
    pub dir: [f32; 4],
}

/// `RayRecord` of rays.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct RayRecord {
    /// Ray origin (world m).
    pub origin: [f32; 4],
    /// Unit direction (world).
    pub dir: [f32; 4],
    /// Target colour; w: 1 where the learned background is used.
    pub target: [f32; 4],
    /// Random background colour.
    pub bg: [f32; 4],
    /// First sample, samples, valid, 0.
    pub span: [u32; 4],
}

/// The tensor index rays.wgsl's composite reports a non-finite loss as.
pub const LOSS_TENSOR: u32 = 1000;
