//! The COLMAP baseline: multi-view reconstruction of the same RGB views by the real COLMAP
//! (Schönberger & Frahm 2016, "Structure-from-Motion Revisited"; Schönberger et al. 2016,
//! "Pixelwise View Selection for Unstructured Multi-View Stereo"), with our known camera poses.
//!
//! - [`model`]: our cameras ↔ COLMAP's text model (`cameras.txt`, `images.txt`, `points3D.txt`),
//!   and COLMAP's points (text or binary) → [`crate::PointCloud`] in the world frame.
//! - [`database`]: the image ids COLMAP assigned and our intrinsics in its SQLite database.
//! - [`run`](mod@run): the end-to-end run of the `colmap` program (CPU features, matching and
//!   triangulation with known poses; dense stereo and fusion where COLMAP has CUDA).
//!
//! Needs the `colmap` program (Debian package `colmap`, 3.8) only for [`run()`]; everything else
//! works on files.
pub mod database;
pub mod model;
pub mod run;

pub use model::{
    ColmapCamera, ColmapImage, ColmapModel, ColmapPoint, ImageIds, points_to_cloud, read_points3d, read_points3d_binary,
    read_points3d_text,
};
pub use run::{
    ColmapInfo, ColmapOptions, ColmapRun, DenseMode, INSTALL_HINT, Progress, StepReport, present_for_test, probe, run,
};
