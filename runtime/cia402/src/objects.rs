//! Object dictionary indices ravs uses (CiA 301 communication area and CiA 402 profile area).

/// SyncManager communication types (0x1C00): sub n+1 is the type of SM n.
pub const SM_COMM_TYPE: u16 = 0x1C00;
/// RxPDO assignment of SM2 (outputs).
pub const SM2_ASSIGN: u16 = 0x1C12;
/// TxPDO assignment of SM3 (inputs).
pub const SM3_ASSIGN: u16 = 0x1C13;
/// The RxPDO ravs maps.
pub const RXPDO: u16 = 0x1600;
/// The TxPDO ravs maps.
pub const TXPDO: u16 = 0x1A00;
/// Device type (0x1000): 0x00020192 for a CiA 402 servo drive.
pub const DEVICE_TYPE: u16 = 0x1000;
/// Error code of the last fault.
pub const ERROR_CODE: u16 = 0x603F;
/// Controlword.
pub const CONTROLWORD: u16 = 0x6040;
/// Statusword.
pub const STATUSWORD: u16 = 0x6041;
/// Modes of operation.
pub const MODES_OF_OPERATION: u16 = 0x6060;
/// Modes of operation display.
pub const MODES_DISPLAY: u16 = 0x6061;
/// Position actual value, counts.
pub const POSITION_ACTUAL: u16 = 0x6064;
/// Following error window, counts.
pub const FOLLOWING_ERROR_WINDOW: u16 = 0x6065;
/// Velocity actual value, counts/s.
pub const VELOCITY_ACTUAL: u16 = 0x606C;
/// Target position, counts.
pub const TARGET_POSITION: u16 = 0x607A;
/// Following error actual value, counts.
pub const FOLLOWING_ERROR: u16 = 0x60F4;
/// Target velocity, counts/s.
pub const TARGET_VELOCITY: u16 = 0x60FF;

/// The device type a CiA 402 servo drive reports.
pub const DEVICE_TYPE_SERVO: u32 = 0x0002_0192;

/// Error codes (0x603F) the drive model raises.
pub mod error_code {
    /// Following error too large.
    pub const FOLLOWING_ERROR: u16 = 0x8611;
    /// Synchronisation lost (no valid process data in OP).
    pub const SYNC_LOST: u16 = 0x8700;
}
