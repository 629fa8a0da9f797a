//! An instant-ngp style NeRF trained on the CPU (or, through the `gpu` crate, on a GPU), and the
//! scene point cloud from its density.
//!
//! Data flow: [`data::Dataset::load`] reads a `transforms.json` and its images →
//! [`train::Trainer`] fits a [`model::NerfModel`] (hash encoding, density and colour MLPs from
//! [`crate::nn`]) with an [`occupancy::OccupancyGrid`] for empty-space skipping, and
//! [`schedule::run`] drives a whole run (budget, evaluations, checkpoints) on any
//! [`train::TrainingBackend`] → [`checkpoint`] saves/resumes it → [`render`] renders held-out
//! views that [`eval`] scores → [`cloud::density_cloud`] thresholds σ on a grid into a
//! [`crate::PointCloud`], or [`cloud::ray_cloud`] keeps each training ray's first crossing of σ
//! where other views agree (Dex-NeRF's extraction). Rendering and the clouds read a model through
//! [`field::RadianceField`], which the wgpu backend also implements.
//!
//! Frames and units: world metres (the frame of the `transforms.json`), cameras OpenCV, ray
//! parameters in metres along unit directions, σ in 1/m, depth images as z-depth in metres.
pub mod checkpoint;
pub mod cloud;
pub mod data;
pub mod eval;
pub mod field;
pub mod model;
pub mod occupancy;
pub mod render;
pub mod schedule;
pub mod train;

pub use cloud::{
    CrossingView, DensityCloudConfig, RayCloudConfig, density_cloud, density_clouds, first_crossings, fuse_crossings, ray_cloud,
};
pub use data::{Aabb, Dataset, LoadOptions, View};
pub use eval::{ViewMetrics, evaluate, psnr, render_and_evaluate, ssim};
pub use field::RadianceField;
pub use model::{BackgroundMode, ColorLoss, NerfConfig, NerfModel, OccupancyConfig};
pub use occupancy::OccupancyGrid;
pub use render::{Ray, RenderedView, render_view, render_view_bg};
pub use schedule::{EvalPoint, RunObserver, RunSummary, Schedule};
pub use train::{Backend, StepStats, Trainer, TrainingBackend};
