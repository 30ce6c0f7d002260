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

/// Interpolation time period (0x60C2: sub 1 the value, sub 2 the power of ten).
pub const INTERPOLATION_PERIOD: u16 = 0x60C2;
/// Quick stop option code.
pub const QUICK_STOP_OPTION: u16 = 0x605A;
/// Max profile velocity, counts/s.
pub const MAX_PROFILE_VELOCITY: u16 = 0x607F;

/// The CiA 402 objects ravs knows by name: index, name, bit length (of sub 0).
const KNOWN: [(u16, &str, u8); 16] = [
    (ERROR_CODE, "error code", 16),
    (CONTROLWORD, "controlword", 16),
    (STATUSWORD, "statusword", 16),
    (QUICK_STOP_OPTION, "quick stop option code", 16),
    (MODES_OF_OPERATION, "modes of operation", 8),
    (MODES_DISPLAY, "modes of operation display", 8),
    (POSITION_ACTUAL, "position actual value", 32),
    (FOLLOWING_ERROR_WINDOW, "following error window", 32),
    (VELOCITY_ACTUAL, "velocity actual value", 32),
    (0x6077, "torque actual value", 16),
    (TARGET_POSITION, "target position", 32),
    (MAX_PROFILE_VELOCITY, "max profile velocity", 32),
    (0x60B1, "velocity offset", 32),
    (0x60B2, "torque offset", 16),
    (FOLLOWING_ERROR, "following error actual value", 32),
    (TARGET_VELOCITY, "target velocity", 32),
];

/// The name of a CiA 402 object ravs knows, e.g. "statusword" for 0x6041.
///
/// ```
/// assert_eq!(cia402::objects::name(0x6064), Some("position actual value"));
/// assert_eq!(cia402::objects::name(0x2000), None);
/// ```
pub fn name(index: u16) -> Option<&'static str> {
    KNOWN.iter().find(|k| k.0 == index).map(|k| k.1)
}

/// The bit length of a CiA 402 object ravs knows (its sub 0), e.g. 16 for the controlword.
pub fn bits(index: u16) -> Option<u8> {
    KNOWN.iter().find(|k| k.0 == index).map(|k| k.2)
}

/// An object for a message: `0x6064 (position actual value)`, or the bare index.
pub fn describe(index: u16) -> String {
    match name(index) {
        Some(n) => format!("{index:#06x} ({n})"),
        None => format!("{index:#06x}"),
    }
}
