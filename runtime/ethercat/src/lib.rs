//! The EtherCAT side of ravs: [`Master`] wraps SOEM (bound with bindgen by
//! `ethercat-soem-sys`), [`axes`] converts between encoder counts and joint radians, and
//! [`drives::Drives`] runs the CiA 402 drives of one cycle: enable, CSP setpoints that never
//! jump, fault detection and the quick stop. [`plan`] is the chain the cell file describes,
//! [`coe`] writes and reads back each drive's PDO mapping, whose layout the cycle uses.

#![warn(missing_docs)]

pub mod axes;
pub mod coe;
pub mod configure;
pub mod drives;
pub mod error;
pub mod master;
pub mod plan;
pub mod timing;

pub use error::BusError;
pub use master::{AlState, Master, SlaveInfo};
