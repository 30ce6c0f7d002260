//! AL status codes (ETG.1000.6 table 11): why a slave refused a state or fell back from one.

/// Invalid requested state change.
pub const INVALID_STATE_CHANGE: u16 = 0x0011;
/// Unknown requested state.
pub const UNKNOWN_STATE: u16 = 0x0012;
/// Bootstrap not supported.
pub const BOOT_NOT_SUPPORTED: u16 = 0x0013;
/// Invalid mailbox configuration.
pub const INVALID_MAILBOX: u16 = 0x0016;
/// Sync manager watchdog.
pub const SM_WATCHDOG: u16 = 0x001B;
/// Invalid output configuration.
pub const INVALID_OUTPUTS: u16 = 0x001D;
/// Invalid input configuration.
pub const INVALID_INPUTS: u16 = 0x001E;
/// Invalid DC SYNC configuration.
pub const INVALID_SYNC: u16 = 0x0030;

/// The meaning of an AL status code.
///
/// ```
/// assert_eq!(ecat::status::text(ecat::status::SM_WATCHDOG), "sync manager watchdog");
/// ```
pub fn text(code: u16) -> &'static str {
    match code {
        0x0000 => "no error",
        0x0001 => "unspecified error",
        0x0002 => "no memory",
        0x0011 => "invalid requested state change",
        0x0012 => "unknown requested state",
        0x0013 => "bootstrap not supported",
        0x0014 => "no valid firmware",
        0x0015 => "invalid mailbox configuration (bootstrap)",
        0x0016 => "invalid mailbox configuration",
        0x0017 => "invalid sync manager configuration",
        0x0018 => "no valid inputs available",
        0x0019 => "no valid outputs",
        0x001A => "synchronization error",
        0x001B => "sync manager watchdog",
        0x001C => "invalid sync manager types",
        0x001D => "invalid output configuration",
        0x001E => "invalid input configuration",
        0x001F => "invalid watchdog configuration",
        0x0020 => "slave needs cold start",
        0x0021 => "slave needs INIT",
        0x0022 => "slave needs PREOP",
        0x0023 => "slave needs SAFEOP",
        0x0024 => "invalid input mapping",
        0x0025 => "invalid output mapping",
        0x0026 => "inconsistent settings",
        0x0027 => "freerun not supported",
        0x0028 => "synchronization not supported",
        0x0029 => "freerun needs 3-buffer mode",
        0x002A => "background watchdog",
        0x002B => "no valid inputs and outputs",
        0x002C => "fatal sync error",
        0x002D => "no sync error",
        0x0030 => "invalid DC SYNC configuration",
        0x0031 => "invalid DC latch configuration",
        0x0032 => "PLL error",
        0x0033 => "DC sync IO error",
        0x0034 => "DC sync timeout error",
        0x0035 => "DC invalid sync cycle time",
        0x0036 => "DC sync0 cycle time",
        0x0037 => "DC sync1 cycle time",
        _ => "vendor-specific or unknown",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_codes_the_mock_raises_have_their_meaning() {
        for c in [
            INVALID_STATE_CHANGE,
            UNKNOWN_STATE,
            BOOT_NOT_SUPPORTED,
            INVALID_MAILBOX,
            SM_WATCHDOG,
            INVALID_OUTPUTS,
            INVALID_INPUTS,
            INVALID_SYNC,
        ] {
            assert_ne!(text(c), "vendor-specific or unknown", "{c:#06x}");
        }
        assert_eq!(text(0x8001), "vendor-specific or unknown");
    }
}
