//! The paper's method, seeing only what a robot would see (never ground truth): `nn` (dense
//! layers, hash encoding, Adam), `nerf`, `cloud` (point sets, kNN, normals, PLY), `segment`,
//! `pose`, `complete`, `grasp`.
pub mod circle;
pub mod cloud;
pub mod colmap;
pub mod complete;
pub mod error;
pub mod grasp;
pub mod nerf;
pub mod nn;
pub mod pose;
pub mod segment;
pub mod segmentation;
pub mod stage_file;

pub use cloud::PointCloud;
pub use error::{PipelineError, Result};
