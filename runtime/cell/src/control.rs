//! `ravs-control`: the cycle. Each cycle takes the newest features, judges their freshness,
//! asks the law for joint velocities, and moves the joints through the drive under every
//! limit; the robot state goes out every cycle.
//!
//! The law and the drive are the two seams: [`Law`] ([`HoldLaw`], which keeps the arm still,
//! or the IBVS law of [`crate::servo_law`]) and [`Drive`] ([`SimulatedDrive`], an ideal arm
//! that follows the limited velocity, or [`EthercatDrive`], the CiA 402 drives on the bus).
//! A drive that is not ready or reports a fault makes the cycle brake to zero within the
//! acceleration limits and hold; an operator `Reset` command asks the drive to recover.

use crate::error::CellError;
use realtime::{apply, Periodic};
use ipc::clock::now_ns;
use ipc::services::newest;
use ipc::{Services, Shutdown};
use kinematics::{Joints, Limiter};
use rt_config::CellConfig;
use shm_schemas::{faults, FeatureSet, Mode, RobotState, SCHEMA_VERSION};

/// What the law wants for one cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LawOutput {
    /// Joint velocities, rad/s (before limits).
    pub velocity: Joints,
    /// Feature error, px (0 when not servoing).
    pub error_px: f64,
    /// Whether the law is servoing (else holding).
    pub servoing: bool,
    /// Extra fault bits (e.g. features lost).
    pub faults: u32,
}

/// Turns fresh features into joint velocities.
pub trait Law {
    /// Called when a new feature set arrived; `q` is the current joint position.
    fn on_features(&mut self, features: &FeatureSet, q: &Joints);
    /// The command for this cycle; `fresh` is false when the features are stale (the law must
    /// then command zero).
    fn command(&mut self, q: &Joints, fresh: bool) -> LawOutput;
}

/// Keeps the arm where it is.
#[derive(Clone, Copy, Debug, Default)]
pub struct HoldLaw;

impl Law for HoldLaw {
    fn on_features(&mut self, _: &FeatureSet, _: &Joints) {}
    fn command(&mut self, _: &Joints, _: bool) -> LawOutput {
        LawOutput { velocity: Joints::zeros(), error_px: 0.0, servoing: false, faults: 0 }
    }
}

/// What a drive did in one cycle.
#[derive(Clone, Debug, PartialEq)]
pub struct DriveCycle {
    /// Joint positions, rad.
    pub q: Joints,
    /// The drives follow commands (else the cycle commands zero).
    pub ready: bool,
    /// A fault: [`faults`] bits and the slave (from 1, 0 for none); [`Drive::fault_text`]
    /// says what happened.
    pub fault: Option<(u32, u32)>,
}

/// Moves the joints.
pub trait Drive {
    /// Commands velocities `qd` (already limited) for one cycle.
    fn cycle(&mut self, qd: &Joints) -> DriveCycle;
    /// The operator asked to clear a fault.
    fn reset(&mut self) {}
    /// What the present fault is, for the log (called when the fault changes, not per cycle).
    fn fault_text(&self) -> Option<String> {
        None
    }
    /// Bus figures for the robot state: cycles with a lost working counter, round trip p99 in ns.
    fn bus_figures(&mut self) -> (u64, u64) {
        (0, 0)
    }
}

/// An ideal arm: positions integrate the commanded velocity.
#[derive(Clone, Debug)]
pub struct SimulatedDrive {
    q: Joints,
    dt: f64,
}

impl SimulatedDrive {
    /// Starts at `q`, cycles of `dt` seconds.
    pub fn new(q: Joints, dt: f64) -> Self {
        Self { q, dt }
    }
}

impl Drive for SimulatedDrive {
    fn cycle(&mut self, qd: &Joints) -> DriveCycle {
        self.q += qd * self.dt;
        DriveCycle { q: self.q, ready: true, fault: None }
    }
}

/// The arm's CiA 402 drives on the EtherCAT bus.
pub struct EthercatDrive {
    drives: ethercat::drives::Drives,
}

impl EthercatDrive {
    /// Brings the cell's bus to OP (identity checked) and takes its drives.
    pub fn open(cell: &CellConfig) -> Result<Self, CellError> {
        let b = &cell.bus;
        let master = ethercat::drives::bring_up(&b.interface, (b.vendor, b.product, b.revision), b.cycle_us * 1000, |step| tracing::info!(interface = %b.interface, "bus: {step}"))?;
        let mut drives = ethercat::drives::Drives::new(master, ethercat::axes::from_cell(cell)?, b.cycle_us * 1000, b.fault_cycles)?;
        drives.use_csv(b.mode == "csv");
        Ok(Self { drives })
    }

    /// Where the drives stand now, rad.
    pub fn positions(&self) -> Joints {
        Joints::from_row_slice(&self.drives.setpoints())
    }
}

impl Drive for EthercatDrive {
    fn cycle(&mut self, qd: &Joints) -> DriveCycle {
        let out = self.drives.cycle(&(*qd).into());
        let fault = out.fault.map(|f| {
            let bits = match f {
                ethercat::drives::Fault::Bus { .. } => faults::BUS,
                ethercat::drives::Fault::Drive { .. } => faults::DRIVE,
            };
            (bits, f.slave() as u32)
        });
        DriveCycle { q: Joints::from_row_slice(&out.q), ready: out.ready, fault }
    }

    fn reset(&mut self) {
        self.drives.request_reset();
    }

    fn fault_text(&self) -> Option<String> {
        self.drives.fault().map(|f| f.to_string())
    }

    fn bus_figures(&mut self) -> (u64, u64) {
        (self.drives.lost_cycles, self.drives.timing.roundtrip.value_at_quantile(0.99))
    }
}

/// Freshness of features: stale when none arrived for two frame periods, or when the newest
/// is older than `max_age_ns` (the camera-to-control latency allowed).
#[derive(Clone, Copy, Debug)]
pub struct Freshness {
    /// Longest gap between feature arrivals, ns.
    pub max_gap_ns: u64,
    /// Oldest acceptable capture time, ns before now.
    pub max_age_ns: u64,
}

impl Freshness {
    /// Two frame periods at `rate_hz`, and at most 100 ms of latency.
    pub fn for_rate(rate_hz: f64) -> Self {
        Self { max_gap_ns: (2e9 / rate_hz) as u64, max_age_ns: 100_000_000 }
    }

    /// Whether features that arrived at `arrived_ns`, captured at `capture_ns`, are fresh now.
    pub fn fresh(&self, now_ns: u64, arrived_ns: u64, capture_ns: u64) -> bool {
        now_ns.saturating_sub(arrived_ns) <= self.max_gap_ns && now_ns.saturating_sub(capture_ns) <= self.max_age_ns
    }
}

/// Runs the cycle until a termination signal (or `cycles_limit` cycles); returns the cycles run.
pub fn run(cell: &CellConfig, shutdown: &Shutdown, law: &mut dyn Law, cycles_limit: Option<u64>) -> Result<u64, CellError> {
    let services = Services::open("control", cell)?;
    let iox = |what: &'static str| move |e: &dyn std::fmt::Debug| ipc::IpcError::iceoryx(what, e);
    let features = services.features()?.subscriber_builder().create().map_err(|e| iox("feature subscriber")(&e))?;
    let state_out = services.robot_state()?.publisher_builder().create().map_err(|e| iox("robot state publisher")(&e))?;
    let chain = cell.robot.chain()?;
    let dt = cell.bus.cycle_us as f64 * 1e-6;
    let limiter = Limiter::new(*chain.limits(), dt)?;
    let commands = services.commands()?.subscriber_builder().create().map_err(|e| iox("command subscriber")(&e))?;
    let home = Joints::from_iterator(cell.robot.home_deg.iter().map(|d| d.to_radians()));
    let (mut drive, home): (Box<dyn Drive>, Joints) = match cell.bus.drive.as_str() {
        "ethercat" => {
            let d = EthercatDrive::open(cell)?;
            let q = d.positions();
            (Box::new(d), q)
        }
        _ => (Box::new(SimulatedDrive::new(home, dt)), home),
    };
    let freshness = Freshness::for_rate(cell.camera.rate_hz);
    let mut state = RobotState::holding(home.into());
    let (mut q, mut qd) = (home, Joints::zeros());
    let (mut arrived_ns, mut capture_ns, mut frame_sequence) = (0u64, 0u64, 0u64);
    let (mut skipped, mut was_fresh) = (0u64, false);
    let period_ns = cell.bus.cycle_us as u64 * 1000;
    // The cycle runs on this thread, with the configured scheduling.
    apply("control", &cell.processes.control);
    ipc::systemd::ready("cycling");
    tracing::info!(cycle_us = cell.bus.cycle_us, law = %cell.control.law, drive = %cell.bus.drive, "control cycling");
    let mut wakeup = ethercat::timing::Timing::histogram();
    let mut last_fault = None;
    let mut ready = false;
    let mut watchdog = ipc::systemd::Watchdog::from_env();
    let mut periodic = Periodic::new(period_ns, now_ns());
    let mut cycles = 0u64;
    while !shutdown.requested() && cycles_limit.is_none_or(|n| cycles < n) {
        let now = now_ns();
        ethercat::timing::Timing::record(&mut wakeup, now.saturating_sub(periodic.deadline_ns()));
        while let Ok(Some(c)) = commands.receive() {
            if c.schema == SCHEMA_VERSION && c.kind == shm_schemas::CommandKind::Reset as u32 {
                tracing::info!(sequence = c.sequence, "operator reset");
                drive.reset();
            }
        }
        if let Some(f) = newest(&features, &mut skipped)? {
            if shm_schemas::check_schema(f.schema).is_ok() {
                arrived_ns = now;
                capture_ns = f.times.capture_ns;
                frame_sequence = f.frame_sequence;
                law.on_features(&f, &q);
            } else {
                tracing::error!("{}", shm_schemas::SchemaError::Version { ours: SCHEMA_VERSION, theirs: f.schema });
            }
        }
        let fresh = arrived_ns > 0 && freshness.fresh(now, arrived_ns, capture_ns);
        if fresh != was_fresh {
            if fresh {
                tracing::info!(frame_sequence, "features fresh: servo may act");
            } else {
                tracing::warn!(frame_sequence, age_ms = now.saturating_sub(capture_ns) as f64 / 1e6, "features stale: holding");
            }
            was_fresh = fresh;
        }
        let out = law.command(&q, fresh);
        let target = if fresh && ready { out.velocity } else { Joints::zeros() };
        let (limited, _) = limiter.limit(&q, &qd, &target);
        qd = limited;
        let d = drive.cycle(&qd);
        q = d.q;
        ready = d.ready;
        if d.fault != last_fault {
            match drive.fault_text() {
                Some(t) => tracing::error!("quick stop, then hold until reset: {t}"),
                None => tracing::info!("fault cleared, drives enabling"),
            }
            last_fault = d.fault;
        }
        state.sequence = cycles;
        state.time_ns = now;
        state.joint_positions = q.into();
        state.joint_velocities = qd.into();
        state.servo_error_px = out.error_px;
        state.feature_frame_sequence = frame_sequence;
        state.feature_age_ns = if capture_ns > 0 { now.saturating_sub(capture_ns) } else { 0 };
        let (fault_bits, fault_slave) = d.fault.unwrap_or((0, 0));
        state.faults = out.faults | fault_bits | if fresh { 0 } else { faults::STALE_FEATURES };
        state.fault_slave = fault_slave;
        let stopped = qd.iter().all(|v| *v == 0.0);
        state.mode = match (&d.fault, stopped) {
            (Some(_), false) => Mode::QuickStop,
            (Some(_), true) => Mode::Fault,
            _ if fresh && ready && out.servoing => Mode::Servo,
            _ => Mode::Hold,
        } as u32;
        if cycles % 1000 == 0 {
            let (lost, roundtrip) = drive.bus_figures();
            state.bus_lost_cycles = lost;
            state.bus_roundtrip_p99_ns = roundtrip;
            state.wakeup_latency_p99_ns = wakeup.value_at_quantile(0.99);
        }
        state.cycle_overruns = periodic.overruns;
        state_out.send_copy(state).map_err(|e| iox("robot state send")(&e))?;
        cycles += 1;
        watchdog.kick();
        periodic.wait(now_ns());
    }
    let overruns = periodic.overruns;
    ipc::systemd::stopping();
    let w = ethercat::timing::Timing::summary(&wakeup);
    tracing::info!(cycles, overruns, wakeup_p50_us = w.p50, wakeup_p99_us = w.p99, wakeup_max_us = w.max, "control stopped");
    Ok(cycles)
}
