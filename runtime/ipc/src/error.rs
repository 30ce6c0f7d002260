//! Plumbing errors.

use thiserror::Error;

/// Why a service, port or sample could not be had.
#[derive(Debug, Error)]
pub enum IpcError {
    /// iceoryx2 refused; `what` names the service and the step.
    #[error("{what}: {message}")]
    Iceoryx {
        /// The service and the step (e.g. "frame publisher").
        what: String,
        /// iceoryx2's error.
        message: String,
    },
    /// A peer speaks another schema, or a sample is malformed.
    #[error(transparent)]
    Schema(#[from] shm_schemas::SchemaError),
    /// A frame larger than the service was sized for.
    #[error("frame of {bytes} bytes does not fit the service's {max} bytes (size it with camera.width/height/format)")]
    FrameTooLarge {
        /// The frame's size.
        bytes: usize,
        /// The largest frame the service holds.
        max: usize,
    },
}

impl IpcError {
    /// iceoryx2's error `e` at the step `what`.
    pub fn iceoryx(what: &str, e: &dyn std::fmt::Debug) -> Self {
        IpcError::Iceoryx { what: what.to_string(), message: format!("{e:?}") }
    }
}

pub(crate) fn iox(what: impl Into<String>) -> impl FnOnce(&dyn std::fmt::Debug) -> IpcError {
    let what = what.into();
    move |e| IpcError::iceoryx(&what, e)
}
