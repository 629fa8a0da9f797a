//! The options of a COLMAP run, its progress events and its result.
use super::ColmapInfo;
use crate::cloud::PointCloud;
use crate::colmap::database::DatabaseStats;
use crate::colmap::model::ColmapPoint;
use std::path::PathBuf;

/// Whether to run COLMAP's dense stereo after triangulation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DenseMode {
    /// Run it when the `colmap` build has CUDA (patch-match stereo exists only there).
    #[default]
    Auto,
    /// Never run it.
    Off,
}

/// Options of a COLMAP run.
#[derive(Debug, Clone, PartialEq)]
pub struct ColmapOptions {
    /// The `colmap` program (name on `PATH` or a path). Default `colmap`.
    pub program: PathBuf,
    /// Threads for extraction, matching and triangulation. Default 2.
    pub num_threads: usize,
    /// Images are downscaled so that their longer side is at most this, px. Default 3200 (COLMAP's).
    pub max_image_size: u32,
    /// SIFT features kept per image. Default 8192 (COLMAP's).
    pub max_num_features: u32,
    /// Seed of COLMAP's random number generator (RANSAC). Default 0.
    pub seed: u64,
    /// Dense stereo. Default [`DenseMode::Auto`].
    pub dense: DenseMode,
}

impl Default for ColmapOptions {
    fn default() -> Self {
        ColmapOptions {
            program: "colmap".into(),
            num_threads: 2,
            max_image_size: 3200,
            max_num_features: 8192,
            seed: 0,
            dense: DenseMode::Auto,
        }
    }
}

/// Progress of a run, reported to the caller's callback.
#[derive(Debug, Clone, PartialEq)]
pub enum Progress {
    /// A step is starting: its number (1-based), the planned number of steps and its name.
    Start {
        /// 1-based step number.
        index: usize,
        /// Steps planned.
        total: usize,
        /// COLMAP subcommand or our own step.
        step: String,
    },
    /// A step finished after `seconds`.
    Done {
        /// The step.
        step: String,
        /// Wall time, s.
        seconds: f64,
    },
    /// Something worth telling (what was found, what is skipped and why).
    Note(String),
}

/// One step that ran.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReport {
    /// COLMAP subcommand.
    pub step: String,
    /// Wall time, s.
    pub seconds: f64,
    /// Its log file (the full command line, then everything it printed).
    pub log: PathBuf,
}

/// The result of [`run`](super::run).
#[derive(Debug, Clone, PartialEq)]
pub struct ColmapRun {
    /// The `colmap` that ran.
    pub info: ColmapInfo,
    /// Images given to COLMAP.
    pub images: usize,
    /// Keypoints and matches found.
    pub database: DatabaseStats,
    /// The triangulated sparse points (world frame, m).
    pub sparse_points: Vec<ColmapPoint>,
    /// The same as a cloud: world frame, m; linear RGB colours.
    pub sparse_cloud: PointCloud,
    /// The fused dense cloud (world frame, m) when dense stereo ran.
    pub dense_cloud: Option<PointCloud>,
    /// Why dense stereo did not run, when it did not.
    pub dense_skipped: Option<String>,
    /// The COLMAP steps in the order they ran.
    pub steps: Vec<StepReport>,
    /// The output folder.
    pub out: PathBuf,
}

impl ColmapRun {
    /// The method's cloud: the dense one when it exists, else the sparse one (world frame, m).
    pub fn cloud(&self) -> &PointCloud {
        self.dense_cloud.as_ref().unwrap_or(&self.sparse_cloud)
    }
    /// Total wall time of the COLMAP steps, s.
    pub fn seconds(&self) -> f64 {
        self.steps.iter().map(|s| s.seconds).sum()
    }
}
