//! The drive behind the process data: the CiA 402 power state machine, and a motor whose
//! position follows the CSP setpoint (or whose velocity follows the CSV setpoint) through a
//! first-order lag, with the following error a real drive watches.

use cia402::state::sw;
use cia402::{RxPdo, State, TxPdo, mode, transition};

/// One servo axis.
#[derive(Clone, Debug)]
pub struct Drive {
    state: State,
    prev_controlword: u16,
    mode: i8,
    /// Position, counts (kept in f64 so the lag does not stall on rounding).
    position: f64,
    velocity: f64,
    following_error: f64,
    error_code: u16,
    /// Time constant of the lag, s.
    tau_s: f64,
    /// Largest |following error| before the drive faults, counts (0x6065).
    pub following_window: u32,
}

impl Drive {
    /// An axis at `position` counts, lag `tau_s`, following window in counts.
    pub fn new(position: i32, tau_s: f64, following_window: u32) -> Self {
        Self {
            state: State::NotReadyToSwitchOn,
            prev_controlword: 0,
            mode: 0,
            position: position as f64,
            velocity: 0.0,
            following_error: 0.0,
            error_code: 0,
            tau_s,
            following_window,
        }
    }

    /// The power state.
    pub fn state(&self) -> State {
        self.state
    }

    /// Sets the mode of operation (also written by the RxPDO every cycle).
    pub fn set_mode(&mut self, m: i8) {
        self.mode = m;
    }

    /// Puts the drive in fault with `code` (0x603F), as an internal error would.
    pub fn fault(&mut self, code: u16) {
        self.state = State::Fault;
        self.error_code = code;
        self.velocity = 0.0;
    }

    /// The bus stopped delivering valid outputs (the slave left OP): an enabled drive faults.
    pub fn lose_sync(&mut self) {
        if matches!(self.state, State::OperationEnabled | State::QuickStopActive) {
            self.fault(cia402::objects::error_code::SYNC_LOST);
        }
    }

    /// The master left OP in order: the power stage switches off, without a fault.
    pub fn disable(&mut self) {
        if !matches!(self.state, State::Fault | State::FaultReactionActive) {
            self.state = State::SwitchOnDisabled;
        }
        self.velocity = 0.0;
    }

    /// One cycle of `dt` seconds with outputs `rx`.
    pub fn step(&mut self, rx: &RxPdo, dt: f64) {
        let before = self.state;
        self.state = transition(self.state, rx.controlword, self.prev_controlword);
        self.prev_controlword = rx.controlword;
        if before == State::Fault && self.state != State::Fault {
            self.error_code = 0;
        }
        self.mode = rx.mode;
        let last = self.position;
        match self.state {
            State::OperationEnabled if self.mode == mode::CSP => {
                let target = rx.target_position as f64;
                self.position += (target - self.position) * (1.0 - (-dt / self.tau_s).exp());
                self.following_error = target - self.position;
            }
            State::OperationEnabled if self.mode == mode::CSV => {
                let target = rx.target_velocity as f64;
                self.velocity += (target - self.velocity) * (1.0 - (-dt / self.tau_s).exp());
                self.position += self.velocity * dt;
                self.following_error = 0.0;
            }
            // Quick stop, disabled or faulted: the brake holds the axis.
            _ => self.following_error = 0.0,
        }
        self.velocity = if dt > 0.0 { (self.position - last) / dt } else { 0.0 };
        if self.following_error.abs() > self.following_window as f64 {
            self.fault(cia402::objects::error_code::FOLLOWING_ERROR);
        }
    }

    /// What the drive reports.
    pub fn tx(&self) -> TxPdo {
        let mut statusword = self.state.statusword() | sw::REMOTE;
        if self.state == State::OperationEnabled && self.following_error.abs() < 0.01 * self.following_window as f64 {
            statusword |= sw::TARGET_REACHED;
        }
        if self.error_code == cia402::objects::error_code::FOLLOWING_ERROR {
            statusword |= sw::FOLLOWING_ERROR;
        }
        TxPdo {
            statusword,
            mode: self.mode,
            position: self.position.round() as i32,
            velocity: self.velocity.round() as i32,
            following_error: self.following_error.round() as i32,
            error_code: self.error_code,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use cia402::Controlword;

    fn enable(d: &mut Drive, target: i32) {
        for cw in [0, Controlword::SHUTDOWN, Controlword::SWITCH_ON, Controlword::ENABLE_OPERATION] {
            d.step(&RxPdo { controlword: cw, mode: mode::CSP, target_position: target, target_velocity: 0 }, 0.001);
        }
    }

    #[test]
    fn follows_csp_through_the_lag() {
        let mut d = Drive::new(1000, 0.002, 100_000);
        enable(&mut d, 1000);
        assert_eq!(d.state(), State::OperationEnabled);
        let rx = RxPdo {
            controlword: Controlword::ENABLE_OPERATION,
            mode: mode::CSP,
            target_position: 2000,
            target_velocity: 0,
        };
        d.step(&rx, 0.001);
        let first = d.tx();
        // One step of a 2 ms lag at 1 ms covers 1 - e^-0.5 of the way.
        assert!((first.position - (1000 + (1000.0 * (1.0 - (-0.5f64).exp())) as i32)).abs() <= 1, "{first:?}");
        for _ in 0..50 {
            d.step(&rx, 0.001);
        }
        assert_eq!(d.tx().position, 2000);
        assert_ne!(d.tx().statusword & sw::TARGET_REACHED, 0);
    }

    #[test]
    fn a_jump_beyond_the_window_faults_and_a_reset_clears_it() {
        let mut d = Drive::new(0, 0.002, 1000);
        enable(&mut d, 0);
        d.step(
            &RxPdo {
                controlword: Controlword::ENABLE_OPERATION,
                mode: mode::CSP,
                target_position: 5000,
                target_velocity: 0,
            },
            0.001,
        );
        assert_eq!(d.state(), State::Fault);
        assert_eq!(d.tx().error_code, 0x8611);
        assert_ne!(d.tx().statusword & sw::FOLLOWING_ERROR, 0);
        d.step(&RxPdo { controlword: Controlword::FAULT_RESET, ..Default::default() }, 0.001);
        assert_eq!((d.state(), d.tx().error_code), (State::SwitchOnDisabled, 0));
    }

    #[test]
    fn a_disabled_drive_holds() {
        let mut d = Drive::new(77, 0.002, 1000);
        d.step(&RxPdo { controlword: 0, mode: mode::CSP, target_position: 500, target_velocity: 0 }, 0.001);
        assert_eq!((d.tx().position, d.tx().velocity), (77, 0));
    }
}
