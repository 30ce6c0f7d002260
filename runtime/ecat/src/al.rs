//! Application-layer states: what AL control asks for and AL status reports.

/// An AL state, as its value in AL control and AL status (bits 0-3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum AlState {
    /// INIT.
    Init = 1,
    /// PRE-OP.
    PreOp = 2,
    /// BOOT (firmware update).
    Boot = 3,
    /// SAFE-OP.
    SafeOp = 4,
    /// OP.
    Op = 8,
}

/// INIT as its register value.
pub const INIT: u8 = AlState::Init as u8;
/// PRE-OP as its register value.
pub const PREOP: u8 = AlState::PreOp as u8;
/// BOOT as its register value.
pub const BOOT: u8 = AlState::Boot as u8;
/// SAFE-OP as its register value.
pub const SAFEOP: u8 = AlState::SafeOp as u8;
/// OP as its register value.
pub const OP: u8 = AlState::Op as u8;
/// Bit 4: error indication in AL status, error acknowledge in AL control.
pub const ERROR: u8 = 0x10;
/// Bits 0-3: the state.
pub const STATE_MASK: u8 = 0x0F;

impl AlState {
    /// The state's name as EtherCAT writes it.
    pub fn name(self) -> &'static str {
        match self {
            AlState::Init => "INIT",
            AlState::PreOp => "PRE-OP",
            AlState::Boot => "BOOT",
            AlState::SafeOp => "SAFE-OP",
            AlState::Op => "OP",
        }
    }

    /// The state of a register value's bits 0-3, if they hold one.
    pub fn from_bits(raw: u16) -> Option<Self> {
        Some(match raw as u8 & STATE_MASK {
            INIT => AlState::Init,
            PREOP => AlState::PreOp,
            BOOT => AlState::Boot,
            SAFEOP => AlState::SafeOp,
            OP => AlState::Op,
            _ => return None,
        })
    }
}

/// Names an AL status register value: the state and the error flag ("SAFE-OP + ERROR"), "no
/// answer" for 0.
///
/// ```
/// assert_eq!(ecat::al::state_text(0x14), "SAFE-OP + ERROR");
/// assert_eq!(ecat::al::state_text(8), "OP");
/// ```
pub fn state_text(raw: u16) -> String {
    let base = match (raw as u8 & STATE_MASK, AlState::from_bits(raw)) {
        (0, _) => "no answer",
        (_, Some(s)) => s.name(),
        (_, None) => "unknown state",
    };
    if raw as u8 & ERROR != 0 { format!("{base} + ERROR") } else { base.to_string() }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_state_round_trips_through_its_bits() {
        for s in [AlState::Init, AlState::PreOp, AlState::Boot, AlState::SafeOp, AlState::Op] {
            assert_eq!(AlState::from_bits(s as u16 | ERROR as u16), Some(s));
        }
        assert_eq!(AlState::from_bits(5), None);
        assert_eq!(state_text(0), "no answer");
        assert_eq!(state_text(6), "unknown state");
    }
}
