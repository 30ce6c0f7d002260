//! Errors of the GPU path.

use thiserror::Error;

/// What can go wrong on the GPU path; every one of them sends the frame to the CPU path.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum GpuError {
    /// No adapter of the kind asked for.
    #[error("no GPU adapter: {0}")]
    NoAdapter(String),
    /// The adapter would not open a device.
    #[error("cannot open a device on {adapter}: {reason}")]
    Device {
        /// The adapter.
        adapter: String,
        /// Why it failed.
        reason: String,
    },
    /// The device lacks a limit the pipeline needs.
    #[error("{adapter} cannot run the pipeline: {what} is {have}, the pipeline needs {need}")]
    Limit {
        /// The adapter.
        adapter: String,
        /// What is wrong.
        what: &'static str,
        /// What the device has.
        have: u64,
        /// What the pipeline needs.
        need: u64,
    },
    /// The frame or the parameters ask for something the GPU path does not do.
    #[error("the GPU path does not run {what}: {why}")]
    Unsupported {
        /// What is wrong.
        what: String,
        /// Why not.
        why: String,
    },
    /// The device was lost (driver reset, removal, or destroyed on purpose).
    #[error("GPU device lost: {0}")]
    Lost(String),
    /// A dispatch, copy or allocation failed on the device.
    #[error("GPU {stage} failed: {reason}")]
    Dispatch {
        /// The stage.
        stage: &'static str,
        /// Why it failed.
        reason: String,
    },
    /// Hysteresis did not settle within its bound of passes.
    #[error("hysteresis did not settle in {passes} passes")]
    Unsettled {
        /// The passes it ran.
        passes: u32,
    },
    /// The frame or a parameter was refused by the pipeline's own checks.
    #[error(transparent)]
    Vision(#[from] vision::VisionError),
}
