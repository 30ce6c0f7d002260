//! Errors of the cell's loops.

use thiserror::Error;

/// Why a loop could not start or had to stop.
#[derive(Debug, Error)]
pub enum CellError {
    /// Shared memory.
    #[error(transparent)]
    Ipc(#[from] ipc::IpcError),
    /// The configuration.
    #[error(transparent)]
    Config(#[from] rt_config::ConfigError),
    /// The robot description.
    #[error("robot: {0}")]
    Kinematics(#[from] kinematics::KinematicsError),
    /// The vision pipeline.
    #[error("vision: {0}")]
    Vision(#[from] vision::VisionError),
    /// The GPU asked for (`vision.device = "gpu"`) cannot run the pipeline.
    #[error("vision device: {0}")]
    Gpu(#[from] vision_gpu::GpuError),
    /// The synthetic scene.
    #[error("scene: {0}")]
    Scene(#[from] scene::SceneError),
    /// An image source file.
    #[error("{file}: {message}")]
    Image {
        /// The image file or folder.
        file: String,
        /// What went wrong reading it.
        message: String,
    },
    /// A recording to replay could not be read (the error names the file).
    #[error("replay: {0}")]
    Record(#[from] record::RecordError),
    /// A GenICam camera.
    #[error("camera: {0}")]
    Camera(#[from] genicam::CameraError),
    /// A V4L2 device.
    #[error("camera: {0}")]
    Webcam(#[from] webcam::WebcamError),
    /// The EtherCAT bus.
    #[error("EtherCAT: {0}")]
    Bus(#[from] ethercat::BusError),
    /// A thread of the loop could not start or died.
    #[error("{0}")]
    Thread(String),
    /// Signal handling.
    #[error("signals: {0}")]
    Signals(#[from] std::io::Error),
}
