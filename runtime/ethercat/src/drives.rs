//! The six CiA 402 drives of the arm, one cycle at a time: enable them (setpoints start at the
//! actual position, so enabling never moves the arm), turn joint velocities into CSP position
//! setpoints under the position, velocity and acceleration limits, watch the working counter
//! and the statuswords, and on a fault brake to zero within the acceleration limit and hold
//! until the operator resets.

use crate::axes::Axis;
use crate::error::BusError;
use crate::master::{AlState, Master, al_state_text};
use crate::plan::ChainPlan;
use crate::timing::Timing;
use cia402::mapping::Layout;
use cia402::{RxPdo, State, controlword_towards};
use kinematics::{Joints, Limiter};
use std::time::Instant;

pub use crate::plan::AXES;

/// Why the drives stopped (plain data: the cycle passes it on without allocating).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fault {
    /// The working counter was wrong for `cycles` cycles in a row; `slave` is the first one not
    /// answering in OP when that was checked (0 when all answered), `state` its AL status.
    Bus {
        /// The slave, from 1 (0 when none is known).
        slave: usize,
        /// Cycles in a row.
        cycles: u32,
        /// Working counter received.
        wkc: i32,
        /// Working counter expected.
        expected: i32,
        /// AL state as read.
        state: u16,
        /// AL status code.
        al_code: u16,
    },
    /// A drive reported a fault for `cycles` cycles in a row.
    Drive {
        /// The slave, from 1 (0 when none is known).
        slave: usize,
        /// Error code (0x603F).
        code: u16,
        /// Cycles in a row.
        cycles: u32,
    },
}

impl Fault {
    /// The slave (from 1) the fault is on, 0 when none is known.
    pub fn slave(&self) -> usize {
        match self {
            Fault::Bus { slave, .. } | Fault::Drive { slave, .. } => *slave,
        }
    }
}

impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Fault::Bus { slave: 0, cycles, wkc, expected, .. } => {
                write!(f, "bus: working counter {wkc} instead of {expected} for {cycles} cycles")
            }
            Fault::Bus { slave, cycles, wkc, expected, state, al_code } => {
                write!(f, "bus: slave {slave} is {}", al_state_text(*state))?;
                if *al_code != 0 {
                    write!(f, " (AL status code {al_code:#06x}: {})", crate::error::al_status_text(*al_code))?;
                }
                write!(f, "; working counter {wkc} instead of {expected} for {cycles} cycles")
            }
            Fault::Drive { slave, code, cycles } => {
                write!(f, "drive {slave}: fault, error code {code:#06x} (0x603F), for {cycles} cycles")
            }
        }
    }
}

/// What one cycle did.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    /// Joint positions, rad: the encoders where they answered, else the last setpoint.
    pub q: [f64; AXES],
    /// Joint velocities commanded this cycle, rad/s.
    pub qd: [f64; AXES],
    /// All drives follow setpoints and no fault is active: motion may be commanded.
    pub ready: bool,
    /// The active fault, if any.
    pub fault: Option<Fault>,
    /// This cycle's working counter was right.
    pub wkc_ok: bool,
    /// Send to receive of this cycle's frame, ns.
    pub roundtrip_ns: u64,
}

/// An I/O signal resolved to its place in the process image.
#[derive(Clone, Debug, PartialEq, Eq)]
struct Signal {
    name: String,
    position: usize,
    /// Bit from the start of the slave's inputs or outputs.
    bit: usize,
    output: bool,
}

/// The arm's drives on a configured bus in OP.
pub struct Drives {
    master: Master,
    /// The chain it was brought up with (a recovery checks the bus against it again).
    plan: ChainPlan,
    /// Bus position of each joint's drive.
    positions: [usize; AXES],
    /// Each joint's process-data layout, from the mapping its drive reported.
    layouts: [Layout; AXES],
    /// The I/O terminals' named signals.
    signals: Vec<Signal>,
    axes: [Axis; AXES],
    limiter: Limiter,
    dt: f64,
    tolerance: u32,
    setpoint: [f64; AXES],
    velocity: [f64; AXES],
    actual: [f64; AXES],
    state: [State; AXES],
    error_code: [u16; AXES],
    previous_cw: [u16; AXES],
    enabled_once: [bool; AXES],
    bad_wkc: u32,
    bad_drive: [u32; AXES],
    fault: Option<Fault>,
    reset: bool,
    /// The operator's reset is being carried out: faulted drives get a fault reset.
    resetting: bool,
    /// Cycles whose working counter was wrong after the bus's first second.
    pub lost_cycles: u64,
    /// Cycles whose working counter was wrong in the bus's first second: its start-up,
    /// counted apart so that a healthy cell's lost count is 0 (see docs/ethercat.md).
    pub startup_lost_cycles: u64,
    /// Cycles run so far.
    cycles: u64,
    /// Cycles of the start-up.
    startup_cycles: u64,
    /// The drives are to be enabled (else disabled, or left disabled).
    enable: bool,
    /// Attempts the last reconfiguration of the bus took (0 before any).
    pub recovery_attempts: u32,
    /// Timing of the exchanges.
    pub timing: Timing,
    cycle_ns: u32,
    mode: i8,
}

impl Drives {
    /// Takes a master whose bus `plan` brought to OP (see [`bring_up`]); `tolerance` bad
    /// cycles in a row make a fault.
    pub fn new(
        master: Master,
        plan: ChainPlan,
        axes: [Axis; AXES],
        cycle_ns: u32,
        tolerance: u32,
    ) -> Result<Self, BusError> {
        let dt = cycle_ns as f64 * 1e-9;
        let limiter = Limiter::new(axes.map(|a| a.limits), dt).map_err(|e| BusError::Config(e.to_string()))?;
        let positions = plan.drive_positions()?;
        let mut found = Vec::with_capacity(AXES);
        for (j, p) in positions.iter().enumerate() {
            found.push(*master.layout(*p).ok_or_else(|| {
                BusError::Config(format!("the drive of joint {} (slave {p}) is not configured", j + 1))
            })?);
        }
        let layouts: [Layout; AXES] = found.try_into().map_err(|_| BusError::Config("one layout per joint".into()))?;
        let mut signals = Vec::new();
        for s in &plan.signals {
            let (ostart, obits, istart, ibits) = master.bit_layout(s.position);
            let (start, bits) = if s.output { (ostart, obits) } else { (istart, ibits) };
            if s.channel == 0 || s.channel as u16 > bits {
                return Err(BusError::Config(format!(
                    "signal {:?}: slave {} has {bits} {} bits, no channel {}",
                    s.name,
                    s.position,
                    if s.output { "output" } else { "input" },
                    s.channel
                )));
            }
            let bit = start as usize + s.channel as usize - 1;
            signals.push(Signal { name: s.name.clone(), position: s.position, bit, output: s.output });
        }
        let mode = plan.mode;
        let mut d = Self {
            master,
            plan,
            positions,
            layouts,
            signals,
            axes,
            limiter,
            dt,
            tolerance: tolerance.max(1),
            setpoint: [0.0; AXES],
            velocity: [0.0; AXES],
            actual: [0.0; AXES],
            state: [State::NotReadyToSwitchOn; AXES],
            error_code: [0; AXES],
            previous_cw: [0; AXES],
            enabled_once: [false; AXES],
            bad_wkc: 0,
            bad_drive: [0; AXES],
            fault: None,
            reset: false,
            resetting: false,
            lost_cycles: 0,
            startup_lost_cycles: 0,
            cycles: 0,
            startup_cycles: (1_000_000_000 / cycle_ns.max(1)) as u64,
            enable: false,
            recovery_attempts: 0,
            timing: Timing::new(),
            cycle_ns,
            mode,
        };
        d.read_inputs();
        d.setpoint = d.actual;
        Ok(d)
    }

    /// The index of the I/O signal the cell file names `name` (see [`Drives::signal`]).
    pub fn signal_index(&self, name: &str) -> Option<usize> {
        self.signals.iter().position(|s| s.name == name)
    }

    /// The named signals: (name, whether an output, its present state).
    pub fn signals(&self) -> Vec<(&str, bool, bool)> {
        (0..self.signals.len())
            .map(|i| (self.signals[i].name.as_str(), self.signals[i].output, self.signal(i)))
            .collect()
    }

    /// Signal `i`'s state: an input as the last exchange read it, an output as last set.
    pub fn signal(&self, i: usize) -> bool {
        let s = &self.signals[i];
        let bytes = if s.output { self.master.outputs_ref(s.position) } else { self.master.inputs(s.position) };
        bytes.get(s.bit / 8).is_some_and(|b| b >> (s.bit % 8) & 1 == 1)
    }

    /// Sets output signal `i` (sent with the next exchange); an input is left alone.
    pub fn set_signal(&mut self, i: usize, on: bool) {
        let Signal { output, position, bit, .. } = self.signals[i];
        if let (true, Some(b)) = (output, self.master.outputs(position).get_mut(bit / 8)) {
            *b = (*b & !(1 << (bit % 8))) | ((on as u8) << (bit % 8));
        }
    }

    /// The master (for SDOs and registers).
    pub fn master(&mut self) -> &mut Master {
        &mut self.master
    }

    /// The drives' power states.
    pub fn states(&self) -> [State; AXES] {
        self.state
    }

    /// The drives' last error codes (0x603F from the TxPDO; 0 for none).
    pub fn error_codes(&self) -> [u16; AXES] {
        self.error_code
    }

    /// Enables the drives (they step through the CiA 402 states to Operation enabled, from
    /// where they stand) or disables them (a moving arm should be braked to zero first). A
    /// new `Drives` is disabled: nothing enables a drive but this call.
    pub fn set_enabled(&mut self, enable: bool) {
        if !enable {
            // A drive leaving Operation enabled on purpose is not a fault.
            self.enabled_once = [false; AXES];
        }
        self.enable = enable;
    }

    /// Cycles whose working counter was wrong since the start, start-up included.
    pub fn all_lost_cycles(&self) -> u64 {
        self.lost_cycles + self.startup_lost_cycles
    }

    /// Whether the drives are asked to be enabled.
    pub fn enabled(&self) -> bool {
        self.enable
    }

    /// The CSP setpoints, rad.
    pub fn setpoints(&self) -> [f64; AXES] {
        self.setpoint
    }

    /// The active fault.
    pub fn fault(&self) -> Option<&Fault> {
        self.fault.as_ref()
    }

    fn read_inputs(&mut self) {
        for i in 0..AXES {
            let l = &self.layouts[i].tx;
            let b = self.master.inputs(self.positions[i]);
            if b.len() >= l.bytes {
                let tx = l.read(b);
                self.actual[i] = self.axes[i].radians(tx.position);
                self.state[i] = State::from_statusword(tx.statusword);
                if l.error_code.is_some() {
                    self.error_code[i] = tx.error_code;
                }
            }
        }
    }

    /// Asks to clear the fault: faulted drives get a fault reset and a lost bus is configured
    /// again; the drives are enabled again only if [`Drives::set_enabled`] says so.
    pub fn request_reset(&mut self) {
        self.reset = true;
    }

    /// One cycle: `qd` is the joint velocity wanted (rad/s); it is followed only when
    /// [`Outcome::ready`], otherwise the arm brakes to zero and holds.
    pub fn cycle(&mut self, qd: &[f64; AXES]) -> Outcome {
        if self.reset {
            self.reset = false;
            self.recover();
        }
        let moving = self.fault.is_none() && self.state.iter().all(|s| *s == State::OperationEnabled);
        // The same limiter as the control loop's, on the setpoints: the last guard that they
        // move within the velocity, acceleration and position limits whoever commands them.
        let want = if moving { Joints::from_row_slice(qd) } else { Joints::zeros() };
        let (limited, _) =
            self.limiter.limit(&Joints::from_row_slice(&self.setpoint), &Joints::from_row_slice(&self.velocity), &want);
        for i in 0..AXES {
            let a = self.axes[i];
            let mut v = limited[i];
            if self.state[i] != State::OperationEnabled {
                // A drive that does not follow setpoints is held where it stands, so that the
                // first setpoint after enabling is its own position.
                v = 0.0;
                self.setpoint[i] = self.actual[i];
            } else {
                self.setpoint[i] = (self.setpoint[i] + v * self.dt).clamp(a.limits.min, a.limits.max);
            }
            self.velocity[i] = v;
            // On a fault a drive that follows setpoints keeps following them: it brakes the
            // arm to zero under the limits and holds it, rather than dropping it.
            let enable = self.enable && (self.fault.is_none() || self.state[i] == State::OperationEnabled);
            // Only the operator clears a drive fault, never the cycle on its own.
            let reset = self.resetting && self.state[i] == State::Fault;
            let mut cw = controlword_towards(self.state[i], enable, reset);
            if cw & 0x80 != 0 && self.previous_cw[i] & 0x80 != 0 {
                cw = cia402::Controlword::DISABLE_VOLTAGE;
            }
            self.previous_cw[i] = cw;
            let target_velocity = (v * a.counts_per_rad).round().clamp(i32::MIN as f64, i32::MAX as f64) as i32;
            self.write_outputs(i, cw, target_velocity);
        }
        self.cycles += 1;
        let sent = Instant::now();
        // Wait for the frame up to most of the cycle; a late one counts as lost.
        let wkc = self.master.exchange((self.cycle_ns / 1000 * 3 / 4) as i32);
        let roundtrip_ns = sent.elapsed().as_nanos() as u64;
        Timing::record(&mut self.timing.roundtrip, roundtrip_ns);
        let wkc_ok = wkc == self.master.expected_wkc();
        if wkc_ok {
            self.bad_wkc = 0;
            self.read_inputs();
            // Only while enabling: a drive still in Operation enabled in the cycles after a
            // disable is on its way out, and its leaving is no fault.
            for i in 0..AXES {
                self.enabled_once[i] |= self.enable && self.state[i] == State::OperationEnabled;
            }
        } else {
            self.bad_wkc += 1;
            if self.cycles < self.startup_cycles {
                self.startup_lost_cycles += 1;
                tracing::debug!(cycle = self.cycles, wkc, roundtrip_us = roundtrip_ns / 1000, states = ?self.state, "start-up cycle lost");
            } else {
                self.lost_cycles += 1;
            }
        }
        if self.fault.is_none() {
            self.detect(wkc);
        }
        let ready = self.fault.is_none() && self.state.iter().all(|s| *s == State::OperationEnabled);
        if ready {
            self.resetting = false;
        }
        let q = std::array::from_fn(|i| if wkc_ok { self.actual[i] } else { self.setpoint[i] });
        Outcome { q, qd: self.velocity, ready, fault: self.fault, wkc_ok, roundtrip_ns }
    }

    /// Writes drive `i`'s RxPDO: `controlword`, the mode, its setpoint and `target_velocity`.
    fn write_outputs(&mut self, i: usize, controlword: u16, target_velocity: i32) {
        let rx = RxPdo {
            controlword,
            mode: self.mode,
            target_position: self.axes[i].counts(self.setpoint[i]),
            target_velocity,
        };
        let l = &self.layouts[i].rx;
        let out = self.master.outputs(self.positions[i]);
        if out.len() >= l.bytes {
            l.write(out, &rx);
        }
    }

    /// Switches the drives off (disable voltage, up to 50 cycles until they all report it),
    /// then takes the bus to INIT: the orderly end of a run.
    pub fn stop(mut self) {
        for _ in 0..50 {
            for i in 0..AXES {
                self.write_outputs(i, cia402::Controlword::DISABLE_VOLTAGE, 0);
            }
            if self.master.exchange(2000) == self.master.expected_wkc() {
                self.read_inputs();
                if self.state.iter().all(|s| matches!(s, State::SwitchOnDisabled | State::Fault)) {
                    break;
                }
            }
        }
        self.master.stop();
    }

    fn detect(&mut self, wkc: i32) {
        if self.bad_wkc >= self.tolerance {
            // Only now, once, ask the slaves who is missing (a few frames, outside the steady state).
            self.master.read_states();
            let missing = self.master.slaves().into_iter().find(|s| s.state != AlState::Op as u16);
            let (slave, state, al_code) =
                missing.map(|s| (s.position, s.state, s.al_code)).unwrap_or((0, AlState::Op as u16, 0));
            self.fault = Some(Fault::Bus {
                slave,
                cycles: self.bad_wkc,
                wkc,
                expected: self.master.expected_wkc(),
                state,
                al_code,
            });
        } else {
            for i in 0..AXES {
                let faulted = matches!(self.state[i], State::Fault | State::FaultReactionActive)
                    || (self.enabled_once[i] && self.state[i] != State::OperationEnabled);
                self.bad_drive[i] = if faulted { self.bad_drive[i] + 1 } else { 0 };
                if self.bad_drive[i] >= self.tolerance {
                    let slave = self.positions[i];
                    if self.layouts[i].tx.error_code.is_none() {
                        // Not in its inputs: ask once, now (a few ms of mailbox, on a fault only).
                        match self.master.sdo_read(slave, cia402::objects::ERROR_CODE, 0) {
                            Ok(code) => self.error_code[i] = code as u16,
                            Err(e) => tracing::warn!("drive {slave}: reading its error code 0x603F: {e}"),
                        }
                    }
                    self.fault = Some(Fault::Drive { slave, code: self.error_code[i], cycles: self.bad_drive[i] });
                    break;
                }
            }
        }
        if self.fault.is_some() {
            // The caller reports the fault itself (it is in the outcome); what SOEM noted on the
            // way (emergencies, mailbox errors) only this side can fetch.
            for e in self.master.pop_errors() {
                tracing::warn!("SOEM: {e}");
            }
        }
    }

    fn recover(&mut self) {
        let Some(fault) = self.fault.take() else { return };
        tracing::info!("operator reset of: {fault}");
        if let Fault::Bus { .. } = fault {
            // The lost slaves came back power-cycled: configure the whole bus again.
            match reconfigure(&mut self.master, &self.plan, self.cycle_ns) {
                Ok(n) => self.recovery_attempts = n,
                Err(e) => {
                    self.recovery_attempts = ATTEMPTS;
                    tracing::error!("recovery failed after {ATTEMPTS} attempts: {e}");
                    self.fault = Some(fault);
                    return;
                }
            }
            self.read_inputs();
        }
        self.resetting = true;
        self.bad_wkc = 0;
        self.bad_drive = [0; AXES];
        self.enabled_once = [false; AXES];
        self.velocity = [0.0; AXES];
        self.setpoint = self.actual;
    }
}

/// Tries a bring-up or a reconfiguration gets before its error stands. Each starts from a
/// fresh scan, so a step that failed on lost replies (a host that starves the bus of CPU
/// loses one frame in five) is made again from a known state.
pub const ATTEMPTS: u32 = 3;

/// How long a reconfiguration can block its caller at most: an attempt waits up to 2 s each
/// for PRE-OP and SAFE-OP and 3 s for OP, and 10 s leaves room for its scan and the pauses.
pub const RECOVERY_BOUND: std::time::Duration = std::time::Duration::from_secs(10 * ATTEMPTS as u64);

/// Runs `attempt` until it succeeds, at most [`ATTEMPTS`] times, 100 ms and then 200 ms
/// apart (a stalled host usually has its CPU back by then); returns the attempts made. Each
/// failure but the last is logged with its number, the last one is returned.
fn retried(what: &str, mut attempt: impl FnMut() -> Result<(), BusError>) -> Result<u32, BusError> {
    for n in 1.. {
        match attempt() {
            Err(e) if n < ATTEMPTS => {
                tracing::warn!("{what}, attempt {n} of {ATTEMPTS} failed: {e}; trying again");
                std::thread::sleep(std::time::Duration::from_millis(100 * n as u64));
            }
            r => return r.map(|()| n),
        }
    }
    unreachable!("the loop returns by the last attempt")
}

/// Scans again, checks that the bus still holds the chain of `plan` (a drive swapped meanwhile
/// is refused), configures and goes to OP; up to [`ATTEMPTS`] times.
fn reconfigure(master: &mut Master, plan: &ChainPlan, cycle_ns: u32) -> Result<u32, BusError> {
    retried("reconfiguring the bus", || configure_to_op(master, plan, cycle_ns, &mut |_| {}))
}

/// Scan, identity check, configuration and OP, `step` hearing each step as it completes.
fn configure_to_op(
    m: &mut Master,
    plan: &ChainPlan,
    cycle_ns: u32,
    step: &mut dyn FnMut(&str),
) -> Result<(), BusError> {
    let found = m.scan()?;
    step(&format!("scan: {} slaves", found.len()));
    plan.check(&found)?;
    step("identity: as configured");
    let notes = crate::configure::configure(m, cycle_ns, plan)?;
    for n in &notes {
        step(n);
    }
    step(&format!(
        "PRE-OP, PDO mapping written and read back over CoE, DC SYNC0 every {} µs, SAFE-OP",
        cycle_ns / 1000
    ));
    m.go_operational(3_000_000)?;
    step("OP");
    Ok(())
}

/// Opens `interface`, checks that it holds the chain of `plan`, configures it and brings the
/// bus to OP, up to [`ATTEMPTS`] times; `step` hears each step as it completes.
pub fn bring_up(
    interface: &str,
    plan: &ChainPlan,
    cycle_ns: u32,
    mut step: impl FnMut(&str),
) -> Result<Master, BusError> {
    let mut m = Master::open(interface)?;
    retried("bringing the bus up", || configure_to_op(&mut m, plan, cycle_ns, &mut step)).map(|_| m)
}
