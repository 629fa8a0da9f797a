//! The error type of the `scenes` crate.
use std::path::PathBuf;

/// Everything that can go wrong while reading, validating, resolving or exporting a scene.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SceneError {
    /// A file could not be read or written. The OS error is part of the message and not a
    /// `source()`, so a report that prints the chain (`{:#}`) shows it once.
    #[error("{path}: {error}")]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// The underlying error.
        error: std::io::Error,
    },
    /// A scene argument names neither a preset nor a readable file.
    #[error("scene `{arg}` is neither a preset ({presets}) nor a readable file ({reason})")]
    UnknownScene {
        /// The argument as given.
        arg: String,
        /// Comma-separated preset names.
        presets: String,
        /// Why the file could not be read (the OS error).
        reason: String,
    },
    /// A spec or scene file is not valid TOML/JSON or has unknown or mistyped fields.
    #[error("{path}: {message}")]
    Parse {
        /// The file concerned.
        path: PathBuf,
        /// The parser's message, which names the field and line.
        message: String,
    },
    /// A field has a value outside its allowed range.
    #[error("invalid value for `{field}`: {value} ({reason})")]
    InvalidValue {
        /// Dotted path of the field, e.g. `objects[2].ior`.
        field: String,
        /// The offending value, as written.
        value: String,
        /// What the allowed range is.
        reason: String,
    },
    /// The layout sampler could not place an object without overlap in any of its layouts.
    #[error(
        "cannot place object {index} (`{kind}`) without overlap in {rounds} layouts of {attempts} attempts each; use a bigger `layout.area` or fewer objects"
    )]
    Placement {
        /// Index of the object in the resolved list (of the last layout tried).
        index: usize,
        /// Its kind.
        kind: String,
        /// How many random positions were tried per object and layout.
        attempts: usize,
        /// How many layouts were drawn.
        rounds: usize,
    },
    /// A mesh failed a topology check.
    #[error("mesh `{name}` is not a closed oriented manifold: {reason}")]
    Topology {
        /// The mesh concerned.
        name: String,
        /// What was wrong (first bad edge, etc.).
        reason: String,
    },
}

impl SceneError {
    /// Shorthand for an [`SceneError::InvalidValue`].
    pub fn invalid(field: impl Into<String>, value: impl std::fmt::Display, reason: impl Into<String>) -> Self {
        SceneError::InvalidValue { field: field.into(), value: value.to_string(), reason: reason.into() }
    }
    /// Shorthand for an [`SceneError::Io`].
    pub fn io(path: impl Into<PathBuf>, error: std::io::Error) -> Self {
        SceneError::Io { path: path.into(), error }
    }
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, SceneError>;
