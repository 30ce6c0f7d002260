//! The CiA 402 power state machine. The drive moves between states on controlword commands
//! (`transition`, what the mock's drive model runs); the master reads the state from the
//! statusword and picks the command that moves it one step towards where it wants to be
//! (`controlword_towards`).

use std::fmt;

/// A state of the power state machine.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum State {
    /// Initialising; no command is accepted yet.
    NotReadyToSwitchOn,
    /// Power stage off, commands accepted.
    SwitchOnDisabled,
    /// Ready: the next step switches on.
    ReadyToSwitchOn,
    /// Switched on, not following setpoints.
    SwitchedOn,
    /// Following setpoints.
    OperationEnabled,
    /// Stopping or stopped after a quick stop.
    QuickStopActive,
    /// Reacting to a fault.
    FaultReactionActive,
    /// Faulted; needs a fault reset.
    Fault,
}

/// Statusword bits.
pub mod sw {
    /// Ready to switch on.
    pub const READY: u16 = 1 << 0;
    /// Switched on.
    pub const SWITCHED_ON: u16 = 1 << 1;
    /// Operation enabled.
    pub const OPERATION_ENABLED: u16 = 1 << 2;
    /// Fault.
    pub const FAULT: u16 = 1 << 3;
    /// Voltage enabled.
    pub const VOLTAGE_ENABLED: u16 = 1 << 4;
    /// Quick stop (active low: set when no quick stop is active).
    pub const QUICK_STOP: u16 = 1 << 5;
    /// Switch on disabled.
    pub const SWITCH_ON_DISABLED: u16 = 1 << 6;
    /// Warning.
    pub const WARNING: u16 = 1 << 7;
    /// Remote: the controlword is in charge.
    pub const REMOTE: u16 = 1 << 9;
    /// Target reached (CSP: the drive follows the setpoint).
    pub const TARGET_REACHED: u16 = 1 << 10;
    /// Following error.
    pub const FOLLOWING_ERROR: u16 = 1 << 13;
}

impl State {
    /// Decodes the state bits of a statusword.
    pub fn from_statusword(s: u16) -> Self {
        match (s & 0x4F, s & 0x6F) {
            (0x00, _) => State::NotReadyToSwitchOn,
            (0x40, _) => State::SwitchOnDisabled,
            (0x0F, _) => State::FaultReactionActive,
            (0x08, _) => State::Fault,
            (_, 0x21) => State::ReadyToSwitchOn,
            (_, 0x23) => State::SwitchedOn,
            (_, 0x27) => State::OperationEnabled,
            (_, 0x07) => State::QuickStopActive,
            // Any other pattern is not a state; a drive reporting it is treated as not ready.
            _ => State::NotReadyToSwitchOn,
        }
    }

    /// The state bits of the statusword (bits 0-3, 5, 6) plus voltage enabled where it applies.
    pub fn statusword(self) -> u16 {
        use sw::*;
        match self {
            State::NotReadyToSwitchOn => 0,
            State::SwitchOnDisabled => SWITCH_ON_DISABLED,
            State::ReadyToSwitchOn => READY | QUICK_STOP,
            State::SwitchedOn => READY | SWITCHED_ON | QUICK_STOP | VOLTAGE_ENABLED,
            State::OperationEnabled => READY | SWITCHED_ON | OPERATION_ENABLED | QUICK_STOP | VOLTAGE_ENABLED,
            State::QuickStopActive => READY | SWITCHED_ON | OPERATION_ENABLED | VOLTAGE_ENABLED,
            State::FaultReactionActive => READY | SWITCHED_ON | OPERATION_ENABLED | FAULT,
            State::Fault => FAULT,
        }
    }
}

impl State {
    /// Every state, in the order of [`State::code`].
    pub const ALL: [State; 8] = [
        State::NotReadyToSwitchOn,
        State::SwitchOnDisabled,
        State::ReadyToSwitchOn,
        State::SwitchedOn,
        State::OperationEnabled,
        State::QuickStopActive,
        State::FaultReactionActive,
        State::Fault,
    ];

    /// A small integer for the state (1..=8), for shared memory; 0 is no state.
    pub fn code(self) -> u16 {
        Self::ALL.iter().position(|s| *s == self).map_or(0, |i| i as u16 + 1)
    }

    /// The state of a [`State::code`].
    pub fn from_code(code: u16) -> Option<Self> {
        Self::ALL.get((code as usize).wrapping_sub(1)).copied()
    }
}

impl fmt::Display for State {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            State::NotReadyToSwitchOn => "not ready to switch on",
            State::SwitchOnDisabled => "switch on disabled",
            State::ReadyToSwitchOn => "ready to switch on",
            State::SwitchedOn => "switched on",
            State::OperationEnabled => "operation enabled",
            State::QuickStopActive => "quick stop active",
            State::FaultReactionActive => "fault reaction active",
            State::Fault => "fault",
        })
    }
}

/// Controlword commands (bits 0-3 and 7).
pub struct Controlword;

impl Controlword {
    /// Shutdown: to ready to switch on.
    pub const SHUTDOWN: u16 = 0x0006;
    /// Switch on: to switched on.
    pub const SWITCH_ON: u16 = 0x0007;
    /// Enable operation: to operation enabled.
    pub const ENABLE_OPERATION: u16 = 0x000F;
    /// Disable voltage: to switch on disabled.
    pub const DISABLE_VOLTAGE: u16 = 0x0000;
    /// Quick stop.
    pub const QUICK_STOP: u16 = 0x0002;
    /// Fault reset (acts on the rising edge of bit 7).
    pub const FAULT_RESET: u16 = 0x0080;
}

/// The drive's next state after controlword `cw` (the previous controlword `prev` gives the
/// fault-reset edge). Transition numbers as in IEC 61800-7-201.
pub fn transition(state: State, cw: u16, prev: u16) -> State {
    let reset_edge = cw & 0x80 != 0 && prev & 0x80 == 0;
    let enable_voltage = cw & 0x02 != 0;
    let quick_stop = cw & 0x04 == 0; // active low
    let switch_on = cw & 0x01 != 0;
    let enable_op = cw & 0x08 != 0;
    match state {
        State::NotReadyToSwitchOn => State::SwitchOnDisabled, // 1: automatic
        State::Fault if reset_edge => State::SwitchOnDisabled, // 15
        State::Fault | State::FaultReactionActive => state,
        _ if !enable_voltage => State::SwitchOnDisabled, // 7, 9, 10, 12
        State::SwitchOnDisabled if !quick_stop && !switch_on => State::ReadyToSwitchOn, // 2
        State::SwitchOnDisabled => state,
        _ if quick_stop => match state {
            State::OperationEnabled | State::QuickStopActive => State::QuickStopActive, // 11
            _ => State::SwitchOnDisabled,                                               // 7, 10
        },
        State::ReadyToSwitchOn if switch_on && enable_op => State::OperationEnabled, // 3 + 4
        State::ReadyToSwitchOn if switch_on => State::SwitchedOn,                    // 3
        State::ReadyToSwitchOn => state,
        State::SwitchedOn if !switch_on => State::ReadyToSwitchOn, // 6
        State::SwitchedOn if enable_op => State::OperationEnabled, // 4
        State::SwitchedOn => state,
        State::OperationEnabled if !switch_on => State::ReadyToSwitchOn, // 8
        State::OperationEnabled if !enable_op => State::SwitchedOn,      // 5
        State::OperationEnabled => state,
        // 16 (back to operation enabled) is optional; ravs's drives stay until disabled.
        State::QuickStopActive => state,
    }
}

/// The controlword that moves a drive in `state` one step towards operation enabled (when
/// `enable`) or towards switch on disabled (when not). A faulted drive gets a fault reset
/// only when `reset` is set; its bit 7 must have been low the cycle before.
pub fn controlword_towards(state: State, enable: bool, reset: bool) -> u16 {
    match state {
        State::Fault | State::FaultReactionActive => {
            if reset {
                Controlword::FAULT_RESET
            } else {
                Controlword::DISABLE_VOLTAGE
            }
        }
        _ if !enable => Controlword::DISABLE_VOLTAGE,
        // Quick stop active leaves only through disable voltage (transition 12).
        State::QuickStopActive => Controlword::DISABLE_VOLTAGE,
        State::NotReadyToSwitchOn | State::SwitchOnDisabled => Controlword::SHUTDOWN,
        State::ReadyToSwitchOn => Controlword::SWITCH_ON,
        State::SwitchedOn | State::OperationEnabled => Controlword::ENABLE_OPERATION,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ALL: [State; 8] = State::ALL;

    #[test]
    fn codes_round_trip() {
        for s in ALL {
            assert_eq!(State::from_code(s.code()), Some(s));
        }
        assert_eq!((State::from_code(0), State::from_code(9)), (None, None));
    }

    #[test]
    fn statusword_round_trips_with_extra_bits() {
        for s in ALL {
            assert_eq!(State::from_statusword(s.statusword()), s);
            assert_eq!(
                State::from_statusword(s.statusword() | sw::REMOTE | sw::TARGET_REACHED | sw::WARNING),
                s,
                "{s}"
            );
        }
    }

    #[test]
    fn the_master_enables_every_state_in_at_most_four_steps() {
        for start in ALL {
            let (mut s, mut prev) = (start, 0u16);
            for _ in 0..5 {
                let cw = controlword_towards(s, true, true);
                // A reset needs a low bit 7 first: the master sends DISABLE_VOLTAGE in between.
                let cw = if cw & 0x80 != 0 && prev & 0x80 != 0 { Controlword::DISABLE_VOLTAGE } else { cw };
                s = transition(s, cw, prev);
                prev = cw;
            }
            let expect =
                if start == State::FaultReactionActive { State::FaultReactionActive } else { State::OperationEnabled };
            assert_eq!(s, expect, "from {start}");
        }
    }

    #[test]
    fn quick_stop_and_disable() {
        assert_eq!(transition(State::OperationEnabled, Controlword::QUICK_STOP, 0x0F), State::QuickStopActive);
        assert_eq!(transition(State::QuickStopActive, Controlword::DISABLE_VOLTAGE, 0x02), State::SwitchOnDisabled);
        assert_eq!(transition(State::SwitchedOn, Controlword::QUICK_STOP, 0x07), State::SwitchOnDisabled);
        assert_eq!(transition(State::OperationEnabled, Controlword::SWITCH_ON, 0x0F), State::SwitchedOn);
        // A fault stays until a reset edge, and a held reset bit is not an edge.
        assert_eq!(transition(State::Fault, Controlword::ENABLE_OPERATION, 0), State::Fault);
        assert_eq!(transition(State::Fault, Controlword::FAULT_RESET, Controlword::FAULT_RESET), State::Fault);
        assert_eq!(transition(State::Fault, Controlword::FAULT_RESET, 0), State::SwitchOnDisabled);
        assert_eq!(controlword_towards(State::Fault, true, false), Controlword::DISABLE_VOLTAGE);
        assert_eq!(controlword_towards(State::OperationEnabled, false, false), Controlword::DISABLE_VOLTAGE);
    }
}
