//! Errors of the vision pipeline.

use thiserror::Error;

/// What can go wrong when a frame or a parameter is handed to the pipeline.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum VisionError {
    /// The frame is smaller or larger than the pipeline supports.
    #[error("image size {width}x{height} is out of range: each side must be {min}..={max} pixels")]
    SizeOutOfRange {
        /// Width, pixels.
        width: usize,
        /// Height, pixels.
        height: usize,
        /// Smallest allowed.
        min: usize,
        /// Largest allowed.
        max: usize,
    },
    /// The row stride is smaller than one row of pixels.
    #[error("row stride {stride} bytes is smaller than a row of {row_bytes} bytes")]
    StrideTooSmall {
        /// Row stride, bytes.
        stride: usize,
        /// Bytes of one row.
        row_bytes: usize,
    },
    /// The pixel buffer is shorter than width, height and stride require.
    #[error("pixel buffer holds {len} bytes, but {width}x{height} at stride {stride} needs {needed}")]
    BufferTooSmall {
        /// Bytes given.
        len: usize,
        /// Bytes needed.
        needed: usize,
        /// Width, pixels.
        width: usize,
        /// Height, pixels.
        height: usize,
        /// Row stride, bytes.
        stride: usize,
    },
    /// A parameter is outside its allowed range.
    #[error("parameter `{name}` = {value} is invalid: expected {expected}")]
    InvalidParameter {
        /// The parameter.
        name: &'static str,
        /// The value given.
        value: String,
        /// The range allowed.
        expected: &'static str,
    },
    /// The worker thread pool could not be created.
    #[error("cannot start {threads} worker threads: {reason}")]
    ThreadPool {
        /// Threads asked for.
        threads: usize,
        /// Why it failed.
        reason: String,
    },
}

/// Builds an [`VisionError::InvalidParameter`].
pub(crate) fn invalid(name: &'static str, value: impl ToString, expected: &'static str) -> VisionError {
    VisionError::InvalidParameter { name, value: value.to_string(), expected }
}
