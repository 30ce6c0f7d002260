//! The shared-memory plumbing every ravs process uses, so that all of them agree on the
//! services and their QoS: one function per service creates or opens it with explicit buffer
//! sizes, history and subscriber counts; frames are published zero-copy with a pre-touched
//! pool and a wake-up event; sequence gaps (iceoryx2 drops silently on overflow) and the age of
//! the newest sample are counted; SIGINT/SIGTERM end loops cleanly; systemd hears READY and
//! WATCHDOG from each process.

#![warn(missing_docs)]
pub mod clock;
pub mod error;
pub mod frames;
pub mod operator;
pub mod sequence;
pub mod services;
pub mod shutdown;
pub mod systemd;

pub use error::IpcError;
pub use frames::{FramePublisher, FrameReader};
pub use operator::{Operator, OperatorError};
pub use sequence::Gaps;
pub use services::Services;
pub use shutdown::Shutdown;
