//! Every compute pipeline of the NeRF backend ([`Kernels`]), compiled once per device, and the
//! shape limits the kernels are written for.
use crate::context::{GpuContext, Kernel, module};
use crate::error::Result;
use crate::shaders;

/// Widest layer input or output the dense kernel takes (its weights sit in workgroup memory).
pub const MAX_LAYER_WIDTH: usize = 64;
/// Most features per hash-table entry the encoding kernel takes.
pub const MAX_FEATURES: usize = 8;

/// Every compute pipeline the backend uses, compiled once.
pub struct Kernels {
    pub(crate) encode: Kernel,
    pub(crate) encode_backward: Kernel,
    /// The dense-layer module; each layer compiles its own pipelines from it (its shape and
    /// activation are pipeline constants).
    pub(crate) dense: wgpu::ShaderModule,
    pub(crate) adam: Kernel,
    pub(crate) check_finite: Kernel,
    pub(crate) glue_forward: Kernel,
    pub(crate) sh_rows: Kernel,
    pub(crate) density_backward: Kernel,
    pub(crate) generate: Kernel,
    pub(crate) composite: Kernel,
}

impl Kernels {
    /// Compiles every module; `Err` names the module that failed.
    pub fn new(ctx: &GpuContext) -> Result<Kernels> {
        let hash = module(ctx, "hash", &shaders::source("hash"))?;
        let dense = module(ctx, "dense", &shaders::source("dense"))?;
        let adam = module(ctx, "adam", &shaders::source("adam"))?;
        let nerf = module(ctx, "nerf", &shaders::source("nerf"))?;
        let rays = module(ctx, "rays", &shaders::source("rays"))?;
        Ok(Kernels {
            encode: Kernel::new(ctx, &hash, "encode"),
            encode_backward: Kernel::new(ctx, &hash, "encode_backward"),
            dense,
            adam: Kernel::new(ctx, &adam, "adam"),
            check_finite: Kernel::new(ctx, &adam, "check_finite"),
            glue_forward: Kernel::new(ctx, &nerf, "density_and_color_input"),
            sh_rows: Kernel::new(ctx, &nerf, "sh_rows"),
            density_backward: Kernel::new(ctx, &nerf, "density_backward"),
            generate: Kernel::new(ctx, &rays, "generate"),
            composite: Kernel::new(ctx, &rays, "composite"),
        })
    }
}
