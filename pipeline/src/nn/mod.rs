//! Hand-written neural-network parts with exact backward passes, checked against finite
//! differences: dense layers (SGEMM from `matrixmultiply`, batches split across rayon workers),
//! activations, MLPs, the multiresolution hash encoding, the spherical-harmonics direction
//! encoding and Adam. Batches are row-major `rows × width` slices of `f32`.
pub mod activation;
pub mod adam;
pub mod dense;
pub mod hash;
pub mod mlp;
pub mod sh;

pub use activation::Activation;
pub use adam::{AdamConfig, AdamState};
pub use dense::{Dense, DenseGrad};
pub use hash::{HashEncoding, HashEncodingConfig, SUPPORTED_FEATURES};
pub use mlp::{Mlp, MlpCache, MlpConfig};
pub use sh::{SH_OUTPUTS, sh_backward, sh_forward};
