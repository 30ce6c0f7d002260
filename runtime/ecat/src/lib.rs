//! The EtherCAT vocabulary that both ends of the bus speak, in one place: the master
//! (`ethercat`) reads the AL status and names what it finds with these, the mock slave
//! (`mock-slave`) sets them with the same values, so the two cannot drift apart.
//!
//! - [`abort`]: the SDO abort codes and their meaning (CiA 301).
//! - [`al`]: the application-layer states and the error indication (ETG.1000.6 5.3).
//! - [`status`]: the AL status codes and their meaning (ETG.1000.6 table 11).
//! - [`registers`]: the ESC register addresses (ETG.1000.4 6).
#![warn(missing_docs)]

pub mod abort;
pub mod al;
pub mod registers;
pub mod status;

pub use al::AlState;
