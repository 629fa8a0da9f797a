//! The error type of the `pipeline` crate. Each stage adds the variants it needs; every variant
//! names what was wrong and where (file, field, index).
use std::path::PathBuf;

/// Everything that can go wrong in the pipeline's stages.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PipelineError {
    /// A file could not be read or written. The OS error is part of the message and not also a
    /// `source()`, so an error chain (`{:#}`) prints it once.
    #[error("{path}: {error}")]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        error: std::io::Error,
    },
    /// A file is malformed.
    #[error("{path}: {message}")]
    Parse {
        /// The file concerned.
        path: PathBuf,
        /// What is wrong and where (line, element, field).
        message: String,
    },
    /// An input or parameter is out of range or inconsistent.
    #[error("invalid {what}: {reason}")]
    Invalid {
        /// The input or parameter, e.g. `voxel_size` or `cloud`.
        what: String,
        /// Why it was rejected.
        reason: String,
    },
    /// A compute backend (the wgpu NeRF trainer) failed or refused its input.
    #[error("{backend} backend: {message}")]
    Backend {
        /// The backend, e.g. `wgpu`.
        backend: String,
        /// What went wrong, and where.
        message: String,
    },
    /// A stage needed points and got none (e.g. an empty cloud, or nothing left after a filter).
    #[error("{what}: the point cloud is empty")]
    EmptyCloud {
        /// The stage or input concerned, e.g. `segment` or `neighbour index`.
        what: String,
    },
    /// No plane carrying enough points was found (RANSAC desk fit).
    #[error("no desk plane in a cloud of {points} points: best plane holds {best_inliers} inliers, {needed} needed")]
    NoPlane {
        /// Points in the cloud searched.
        points: usize,
        /// Inliers of the best plane hypothesis.
        best_inliers: usize,
        /// Inliers required to accept a plane.
        needed: usize,
    },
    /// A segment has too few points for the estimate asked of it (e.g. a ring fit).
    #[error("{what}: {have} points, at least {need} needed")]
    TooFewPoints {
        /// The estimate and segment concerned, e.g. `ring fit of segment 3`.
        what: String,
        /// Points available.
        have: usize,
        /// Points required.
        need: usize,
    },
    /// An external program the stage runs (e.g. `colmap`) is not installed or not on `PATH`.
    #[error("`{program}` was not found ({reason}); {install}")]
    ToolMissing {
        /// The program as it was invoked.
        program: String,
        /// Why it could not be started.
        reason: String,
        /// How to install it.
        install: String,
    },
    /// An external program ran and failed; its log is kept.
    #[error("{program} {step} failed ({status}); full log: {log}\n--- last lines of the log ---\n{tail}")]
    ToolFailed {
        /// The program, e.g. `colmap`.
        program: String,
        /// The step (subcommand), e.g. `point_triangulator`.
        step: String,
        /// Exit status or the reason it is considered failed.
        status: String,
        /// The log file holding its whole output.
        log: PathBuf,
        /// The last lines of that log.
        tail: String,
    },
}

impl PipelineError {
    /// Shorthand for [`PipelineError::Io`].
    pub fn io(path: impl Into<PathBuf>, error: std::io::Error) -> Self {
        PipelineError::Io { path: path.into(), error }
    }
    /// Shorthand for [`PipelineError::Invalid`].
    pub fn invalid(what: impl Into<String>, reason: impl Into<String>) -> Self {
        PipelineError::Invalid { what: what.into(), reason: reason.into() }
    }
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, PipelineError>;
