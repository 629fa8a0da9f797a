//! The wgpu compute backend of glassgrasp: the NeRF of [`pipeline::nerf`] trained on a GPU (or on
//! a CPU Vulkan device such as Mesa's lavapipe, which is how CI tests it).
//!
//! - [`context`]: the adapter and device, buffer helpers.
//! - [`shaders`]: the WGSL modules (`src/shaders/*.wgsl`) and their uniform blocks.
//! - [`network`]: the hash encoding and the model's MLPs ([`mlp`]: tensors with Adam, dense
//!   layers) as kernels over the CPU model's parameter layout.
//! - [`trainer`]: a whole training step on the GPU ([`GpuTrainer`]), the CPU
//!   [`pipeline::nerf::Trainer`] kept as its mirror for checkpoints.
//! - [`field`]: a trained model as a [`pipeline::nerf::RadianceField`] on the GPU
//!   ([`GpuField`]), for rendering, evaluation and clouds.
//!
//! Frames and units are the CPU NeRF's: world metres, unit-cube positions for the encoding,
//! σ in 1/m.
pub mod context;
pub mod error;
pub mod field;
pub mod kernels;
pub mod mlp;
pub mod network;
pub mod shaders;
pub mod trainer;

pub use context::{AdapterChoice, GpuContext};
pub use error::{GpuError, Result};
pub use field::GpuField;
pub use kernels::Kernels;
pub use network::GpuNerf;
pub use trainer::GpuTrainer;
