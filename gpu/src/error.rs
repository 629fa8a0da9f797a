//! Errors of the wgpu backend.

/// What went wrong on the GPU side.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// No usable adapter (or device) was found; says what was found instead.
    #[error("no usable GPU adapter: {0}")]
    NoAdapter(String),
    /// A WGSL module did not compile.
    #[error("shader did not compile: {0}")]
    Shader(String),
    /// The device failed (lost, out of memory, a mapping failed).
    #[error("GPU device error: {0}")]
    Device(String),
    /// A model or data set the backend cannot take (names the field and the limit).
    #[error("{field}: {reason}")]
    Unsupported {
        /// The field or input.
        field: String,
        /// Why, and what would work.
        reason: String,
    },
    /// Training refused a step (non-finite loss or gradient); the update was not applied.
    #[error("{0}")]
    Training(String),
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, GpuError>;

impl GpuError {
    /// An [`GpuError::Unsupported`] for `field`.
    pub fn unsupported(field: impl Into<String>, reason: impl Into<String>) -> GpuError {
        GpuError::Unsupported { field: field.into(), reason: reason.into() }
    }
}
