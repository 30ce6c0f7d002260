//! What a drive's error code (0x603F, and the emergency messages) means: the classes of the
//! CiA 301 / IEC 61800-7-201 error code table, by the code's high bits. Vendors refine the
//! low bits in their manuals; the class is what an operator reads first.

/// The class of error `code`, in words ("no error" for 0).
///
/// ```
/// assert_eq!(cia402::errors::error_code_text(0x8611), "following error");
/// assert_eq!(cia402::errors::error_code_text(0x2310), "continuous over-current");
/// assert_eq!(cia402::errors::error_code_text(0x0000), "no error");
/// ```
pub fn error_code_text(code: u16) -> &'static str {
    match code {
        0x0000 => "no error",
        0x8611 => "following error",
        0x8612 => "reference limit",
        0x2310 => "continuous over-current",
        0x3210 => "DC link over-voltage",
        0x3220 => "DC link under-voltage",
        0x4310 => "drive over-temperature",
        0x7305 => "incremental sensor 1 fault",
        0x8130 => "life guard or heartbeat error",
        0x8700 => "sync controller error",
        _ => match code >> 12 {
            0x1 => "generic error",
            0x2 => "current",
            0x3 => "voltage",
            0x4 => "temperature",
            0x5 => "device hardware",
            0x6 => "device software",
            0x7 => "additional modules (sensor, brake)",
            0x8 => match code >> 8 {
                0x81 => "communication",
                0x82 => "protocol error",
                0x86 => "control (positioning, following)",
                _ => "monitoring",
            },
            0x9 => "external error",
            0xF if code >> 8 == 0xFF => "device specific",
            0xF => "additional functions",
            _ => "unknown error class",
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_code_has_a_class_and_the_common_ones_their_name() {
        assert_eq!(error_code_text(0x3210), "DC link over-voltage");
        assert_eq!(error_code_text(0x5530), "device hardware");
        assert_eq!(error_code_text(0x8110), "communication");
        assert_eq!(error_code_text(0xF001), "additional functions");
        assert_eq!(error_code_text(0xFF01), "device specific");
        for code in (0..=u16::MAX).step_by(97) {
            assert!(!error_code_text(code).is_empty(), "{code:#06x}");
        }
    }
}
