//! CiA 402 (IEC 61800-7-201), the servo-drive profile over CoE: the objects ravs maps, the
//! process-data layouts both ends agree on, and the power state machine seen from the drive
//! (`transition`) and from the master (`controlword_towards`).

#![warn(missing_docs)]
pub mod errors;
pub mod mapping;
pub mod objects;
pub mod pdo;
pub mod state;

pub use pdo::{RxPdo, TxPdo};
pub use state::{Controlword, State, controlword_towards, transition};

/// Modes of operation (0x6060).
pub mod mode {
    /// Cyclic synchronous position.
    pub const CSP: i8 = 8;
    /// Cyclic synchronous velocity.
    pub const CSV: i8 = 9;
}
