//! The error type of the `twin` crate.
use std::path::PathBuf;

/// Everything that can go wrong while building a model, reading grasps or running trials.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TwinError {
    /// A file could not be read or written. The OS error is part of the message and not a
    /// `source()`, so a report that prints the chain (`{:#}`) shows it once.
    #[error("{path}: {error}")]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        error: std::io::Error,
    },
    /// A trajectory or configuration file is malformed.
    #[error("{path}: {message}")]
    Parse {
        /// The file concerned.
        path: PathBuf,
        /// What is wrong and where (header field, row, column).
        message: String,
    },
    /// An input or parameter is out of range or inconsistent.
    #[error("invalid {what}: {reason}")]
    Invalid {
        /// The input, e.g. `grasp 3` or `scene object 2`.
        what: String,
        /// Why it was rejected.
        reason: String,
    },
    /// The scene could not be loaded (from the `scenes` crate).
    #[error(transparent)]
    Scene(#[from] scenes::SceneError),
    /// MuJoCo rejected the generated model.
    #[error("MuJoCo could not load the generated model: {0}")]
    Model(String),
    /// A grasp names an object that is not in the scene.
    #[error("grasp {index} targets object id {object_id}, which is not in the scene (ids: {known:?})")]
    UnknownObject {
        /// Row of the grasp.
        index: usize,
        /// The id it names.
        object_id: u32,
        /// The ids the scene has.
        known: Vec<u16>,
    },
}

impl TwinError {
    /// Shorthand for an [`TwinError::Invalid`].
    pub fn invalid(what: impl Into<String>, reason: impl Into<String>) -> Self {
        TwinError::Invalid { what: what.into(), reason: reason.into() }
    }
    /// Shorthand for an [`TwinError::Io`].
    pub fn io(path: impl Into<PathBuf>, error: std::io::Error) -> Self {
        TwinError::Io { path: path.into(), error }
    }
    /// Shorthand for an [`TwinError::Parse`].
    pub fn parse(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        TwinError::Parse { path: path.into(), message: message.into() }
    }
}

/// Result with [`TwinError`].
pub type Result<T> = std::result::Result<T, TwinError>;
