//! What can go wrong with a camera, naming it and the feature.

/// A camera that cannot be used as configured.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// No camera answers to the id.
    #[error("no GenICam camera {id:?} (found: {found})")]
    NotFound {
        /// The id asked for.
        id: String,
        /// The cameras found, as `ravs camera list` names them, or "none".
        found: String,
    },
    /// The camera refused a value, or kept another.
    #[error("camera {camera}: {feature} = {value} refused: {why}")]
    Refused {
        /// The camera.
        camera: String,
        /// The GenICam feature.
        feature: &'static str,
        /// The value asked for.
        value: String,
        /// The camera's range or its own words.
        why: String,
    },
    /// The camera lacks a feature the configuration needs.
    #[error("camera {camera} has no {feature} (needed for {what})")]
    Missing {
        /// The camera.
        camera: String,
        /// The GenICam feature.
        feature: &'static str,
        /// The setting that needs it.
        what: String,
    },
    /// The camera sends a pixel format the converter does not know.
    #[error("camera {camera} sends pixel format 0x{code:08x}, which ravs cannot convert")]
    Format {
        /// The camera.
        camera: String,
        /// The PFNC code.
        code: u32,
    },
    /// Aravis failed at something else.
    #[error("camera {camera}: {what}: {message}")]
    Aravis {
        /// The camera.
        camera: String,
        /// What was being done.
        what: &'static str,
        /// Aravis's message.
        message: String,
    },
}

impl CameraError {
    /// Maps an Aravis error of camera `camera` while doing `what`.
    pub(crate) fn aravis(camera: &str, what: &'static str) -> impl Fn(glib::Error) -> CameraError {
        let camera = camera.to_string();
        move |e| CameraError::Aravis { camera: camera.clone(), what, message: e.message().into() }
    }
}
