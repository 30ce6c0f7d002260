//! SDO abort codes (CiA 301 7.2.4.3.17, as CoE carries them): why a slave refused to read or
//! write an object.

/// Toggle bit not alternated, or a command the server does not know.
pub const COMMAND: u32 = 0x0504_0001;
/// Unsupported access to an object (also: complete access not supported).
pub const UNSUPPORTED_ACCESS: u32 = 0x0601_0000;
/// Attempt to read a write-only object.
pub const WRITE_ONLY: u32 = 0x0601_0001;
/// Attempt to write a read-only object.
pub const READ_ONLY: u32 = 0x0601_0002;
/// The object does not exist in the object dictionary.
pub const NO_OBJECT: u32 = 0x0602_0000;
/// The object cannot be mapped to a PDO.
pub const NOT_MAPPABLE: u32 = 0x0604_0041;
/// The number and length of the mapped objects would exceed the PDO length.
pub const PDO_LENGTH: u32 = 0x0604_0042;
/// The data type does not match, the length of the service parameter does not match.
pub const LENGTH: u32 = 0x0607_0010;
/// The subindex does not exist.
pub const NO_SUBINDEX: u32 = 0x0609_0011;
/// The value is out of range.
pub const RANGE: u32 = 0x0609_0030;
/// Data cannot be transferred or stored because of the present device state.
pub const STATE: u32 = 0x0800_0022;

/// What an SDO abort code means.
///
/// ```
/// assert_eq!(ecat::abort::text(0x0602_0000), "the object does not exist in the object dictionary");
/// assert_eq!(ecat::abort::text(0x1234_5678), "unknown abort code");
/// ```
pub fn text(code: u32) -> &'static str {
    match code {
        0x0503_0000 => "toggle bit not changed",
        0x0504_0000 => "SDO protocol timeout",
        COMMAND => "client/server command specifier not valid or unknown",
        0x0504_0005 => "out of memory",
        UNSUPPORTED_ACCESS => "unsupported access to an object (or complete access not supported)",
        WRITE_ONLY => "attempt to read a write-only object",
        READ_ONLY => "attempt to write a read-only object",
        0x0601_0003 => "subindex cannot be written, subindex 0 must be 0 for write access",
        0x0601_0004 => "SDO complete access not supported for objects of variable length",
        0x0601_0005 => "object length exceeds mailbox size",
        0x0601_0006 => "object mapped to RxPDO, SDO download blocked",
        NO_OBJECT => "the object does not exist in the object dictionary",
        NOT_MAPPABLE => "the object cannot be mapped to the PDO",
        PDO_LENGTH => "the number and length of the objects to be mapped would exceed the PDO length",
        0x0604_0043 => "general parameter incompatibility",
        0x0604_0047 => "general internal incompatibility in the device",
        0x0606_0000 => "access failed due to a hardware error",
        LENGTH => "data type does not match, length of service parameter does not match",
        0x0607_0012 => "data type does not match, length of service parameter too high",
        0x0607_0013 => "data type does not match, length of service parameter too low",
        NO_SUBINDEX => "the subindex does not exist",
        RANGE => "value range of parameter exceeded",
        0x0609_0031 => "value of parameter written too high",
        0x0609_0032 => "value of parameter written too low",
        0x0609_0036 => "maximum value is less than minimum value",
        0x0800_0000 => "general error",
        0x0800_0020 => "data cannot be transferred or stored to the application",
        0x0800_0021 => "data cannot be transferred or stored because of local control",
        STATE => "data cannot be transferred or stored in the present device state",
        0x0800_0023 => "no object dictionary present",
        _ => "unknown abort code",
    }
}
