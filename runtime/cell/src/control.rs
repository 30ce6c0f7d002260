//! `ravs-control`: the servo thread and the cycle. The servo thread waits for each new feature
//! set and runs the law on it; the cycle (the real-time thread) reads the newest command
//! lock-free, judges its freshness, and moves the joints through the drive under every limit;
//! the robot state goes out every cycle. The two exchange only triple buffers (the joints one
//! way, the command the other), so a slow law never delays a cycle.
//!
//! The law and the drive are the two seams: [`Law`] ([`HoldLaw`], which keeps the arm still,
//! or the IBVS law of [`crate::servo_law`]) and [`Drive`] ([`SimulatedDrive`], an ideal arm
//! that follows the limited velocity, or [`EthercatDrive`], the CiA 402 drives on the bus).
//! A drive that is not ready or reports a fault makes the cycle brake to zero within the
//! acceleration limits and hold; an operator `Reset` command asks the drive to recover.

use crate::error::CellError;
use ipc::clock::now_ns;
use ipc::services::{newest, wait_event};
use ipc::{Services, Shutdown};
use kinematics::{Joints, Limiter};
use realtime::{Periodic, apply};
use rt_config::CellConfig;
use shm_schemas::{FeatureSet, Mode, RobotState, SCHEMA_VERSION, faults};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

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

impl LawOutput {
    /// Stand still, not servoing, no fault.
    pub const HOLD: Self =
        Self { velocity: Joints::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0), error_px: 0.0, servoing: false, faults: 0 };
}

/// Turns a feature set into joint velocities (on the servo thread, at the vision rate).
pub trait Law: Send {
    /// The command for a new feature set; `q` is the newest joint position the cycle measured.
    fn on_features(&mut self, features: &FeatureSet, q: &Joints) -> LawOutput;
}

/// Keeps the arm where it is.
#[derive(Clone, Copy, Debug, Default)]
pub struct HoldLaw;

impl Law for HoldLaw {
    fn on_features(&mut self, _: &FeatureSet, _: &Joints) -> LawOutput {
        LawOutput::HOLD
    }
}

/// The law's newest command with the feature set it came from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ServoCommand {
    /// What the law said.
    pub output: LawOutput,
    /// When the feature set arrived, ns (0: none yet).
    pub arrived_ns: u64,
    /// When its frame was captured, ns.
    pub capture_ns: u64,
    /// Its frame's sequence number.
    pub frame_sequence: u64,
}

impl ServoCommand {
    /// No feature set yet: hold.
    pub const NONE: Self = Self { output: LawOutput::HOLD, arrived_ns: 0, capture_ns: 0, frame_sequence: 0 };
}

/// Longest wait for a feature set before the servo thread looks at the shutdown flag.
const FEATURE_WAIT: Duration = Duration::from_millis(100);

/// The servo thread: waits for each feature set, runs `law` on it with the newest joints,
/// and hands the command to the cycle, until `stop`. Its own iceoryx2 node (ports stay on the
/// thread that made them).
fn servo(
    cell: &CellConfig,
    law: &mut dyn Law,
    joints: &mut triple_buffer::Output<Joints>,
    commands: &mut triple_buffer::Input<ServoCommand>,
    stop: &AtomicBool,
) -> Result<(), CellError> {
    // Just below the cycle, on its CPUs: the law waits for nothing but the cycle (it would
    // wait for camera and vision at the normal scheduler, and the features grow stale).
    let s = &cell.processes.control;
    apply("control servo", &rt_config::Scheduling { priority: s.priority.saturating_sub(1), ..s.clone() });
    let services = Services::open("control-servo", cell)?;
    let iox = |what: &'static str| move |e: &dyn std::fmt::Debug| ipc::IpcError::iceoryx(what, e);
    let features = services.features()?.subscriber_builder().create().map_err(|e| iox("feature subscriber")(&e))?;
    let listener = services.feature_events()?.listener_builder().create().map_err(|e| iox("feature listener")(&e))?;
    let mut skipped = 0u64;
    while !stop.load(Ordering::Relaxed) {
        wait_event(&listener, FEATURE_WAIT)?;
        let Some(f) = newest(&features, &mut skipped)? else { continue };
        if let Err(e) = shm_schemas::check_schema(f.schema) {
            tracing::error!("feature set refused: {e}");
            continue;
        }
        let arrived_ns = now_ns();
        let output = law.on_features(&f, joints.read());
        commands.write(ServoCommand {
            output,
            arrived_ns,
            capture_ns: f.times.capture_ns,
            frame_sequence: f.frame_sequence,
        });
    }
    Ok(())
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
    /// Bus figures for the robot state: cycles with a lost working counter (after the start-up,
    /// during it), round trip p99 in ns.
    fn bus_figures(&mut self) -> BusFigures {
        BusFigures::default()
    }
    /// Cycles with a lost working counter since start (cheap: read every cycle).
    fn lost_cycles(&self) -> u64 {
        0
    }
}

/// The bus's figures for the robot state.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BusFigures {
    /// Cycles with a wrong working counter since the drives were first enabled.
    pub lost_cycles: u64,
    /// Cycles with a wrong working counter before that.
    pub startup_lost_cycles: u64,
    /// 99th percentile of the round trip, ns.
    pub roundtrip_p99_ns: u64,
}

/// How long a repeated condition must be gone before its spell is logged as over.
const SPELL_SETTLE_NS: u64 = 2_000_000_000;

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
        let master = ethercat::drives::bring_up(
            &b.interface,
            (b.vendor, b.product, b.revision),
            b.cycle_us * 1000,
            |step| tracing::info!(interface = %b.interface, "bus: {step}"),
        )?;
        let mut drives =
            ethercat::drives::Drives::new(master, ethercat::axes::from_cell(cell)?, b.cycle_us * 1000, b.fault_cycles)?;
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

    fn bus_figures(&mut self) -> BusFigures {
        BusFigures {
            lost_cycles: self.drives.lost_cycles,
            startup_lost_cycles: self.drives.startup_lost_cycles,
            roundtrip_p99_ns: self.drives.timing.roundtrip.value_at_quantile(0.99),
        }
    }

    fn lost_cycles(&self) -> u64 {
        self.drives.lost_cycles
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

/// Runs the servo thread and the cycle until a termination signal (or `cycles_limit` cycles);
/// returns the cycles run. An error of the servo thread ends the run with that error.
pub fn run(
    cell: &CellConfig,
    shutdown: &Shutdown,
    law: &mut dyn Law,
    cycles_limit: Option<u64>,
) -> Result<u64, CellError> {
    let (mut joints_in, mut joints_out) = triple_buffer::triple_buffer(&Joints::zeros());
    let (mut commands_in, mut commands_out) = triple_buffer::triple_buffer(&ServoCommand::NONE);
    let stop = AtomicBool::new(false);
    std::thread::scope(|scope| {
        let servo_thread = std::thread::Builder::new()
            .name("servo".into())
            .spawn_scoped(scope, || {
                let r = servo(cell, law, &mut joints_out, &mut commands_in, &stop);
                stop.store(true, Ordering::Relaxed);
                r
            })
            .map_err(|e| CellError::Thread(format!("servo thread: {e}")))?;
        let cycled = cycle(cell, shutdown, &mut joints_in, &mut commands_out, &stop, cycles_limit);
        stop.store(true, Ordering::Relaxed);
        let served = servo_thread.join().unwrap_or_else(|_| Err(CellError::Thread("the servo thread panicked".into())));
        // The servo thread's error is the cause when it ended the cycle.
        served.and(cycled)
    })
}

/// The cycle, on the calling thread, until `shutdown`, `stop` (the servo thread ended) or
/// `cycles_limit`.
fn cycle(
    cell: &CellConfig,
    shutdown: &Shutdown,
    joints: &mut triple_buffer::Input<Joints>,
    law_out: &mut triple_buffer::Output<ServoCommand>,
    stop: &AtomicBool,
    cycles_limit: Option<u64>,
) -> Result<u64, CellError> {
    let services = Services::open("control", cell)?;
    let iox = |what: &'static str| move |e: &dyn std::fmt::Debug| ipc::IpcError::iceoryx(what, e);
    let state_out =
        services.robot_state()?.publisher_builder().create().map_err(|e| iox("robot state publisher")(&e))?;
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
    joints.write(q);
    let mut fresh_once = false;
    let mut stale = spells::Spell::new("features stale", SPELL_SETTLE_NS);
    let mut lost = spells::Spell::new("bus cycles lost", SPELL_SETTLE_NS);
    let mut lost_before = 0;
    let period_ns = cell.bus.cycle_us as u64 * 1000;
    // The cycle runs on this thread, with the configured scheduling.
    apply("control", &cell.processes.control);
    ipc::systemd::ready("cycling");
    tracing::info!(cycle_us = cell.bus.cycle_us, law = %cell.control.law, drive = %cell.bus.drive, "control cycling");
    let mut wakeup = ethercat::timing::Timing::histogram();
    let mut last_fault = None;
    let mut ready = false;
    let mut watchdog = ipc::systemd::Watchdog::from_env();
    let mut recovering = false;
    let mut periodic = Periodic::new(period_ns, now_ns());
    let mut cycles = 0u64;
    while !shutdown.requested() && !stop.load(Ordering::Relaxed) && cycles_limit.is_none_or(|n| cycles < n) {
        let now = now_ns();
        ethercat::timing::Timing::record(&mut wakeup, now.saturating_sub(periodic.deadline_ns()));
        while let Ok(Some(c)) = commands.receive() {
            if c.schema == SCHEMA_VERSION && c.kind == shm_schemas::CommandKind::Reset as u32 {
                tracing::info!(sequence = c.sequence, "operator reset");
                drive.reset();
                // The next drive cycle may configure the bus again, holding the loop meanwhile.
                watchdog.allow(ethercat::drives::RECOVERY_BOUND);
                recovering = true;
            }
        }
        let ServoCommand { output: out, arrived_ns, capture_ns, frame_sequence } = *law_out.read();
        let fresh = arrived_ns > 0 && freshness.fresh(now, arrived_ns, capture_ns);
        if fresh && !fresh_once {
            tracing::info!(frame_sequence, "features fresh: servo may act");
            fresh_once = true;
        }
        // Stale before the first features is the start, not a spell; a camera slower than
        // its configured rate flickers between fresh and stale, and that is one spell.
        let t = stale.observe(fresh_once && !fresh, now);
        stale.log(
            t,
            format_args!("holding (frame {frame_sequence}, {:.1} ms old)", now.saturating_sub(capture_ns) as f64 / 1e6),
        );
        let target = if fresh && ready && out.servoing { out.velocity } else { Joints::zeros() };
        let (limited, _) = limiter.limit(&q, &qd, &target);
        qd = limited;
        let d = drive.cycle(&qd);
        let lost_now = drive.lost_cycles();
        let t = if lost_now > lost_before { lost.event(now) } else { lost.settle(now) };
        lost.log(t, format_args!("working counter wrong ({lost_now} cycles since start)"));
        lost_before = lost_now;
        if recovering {
            watchdog.restore();
            recovering = false;
        }
        q = d.q;
        joints.write(q);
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
        state.servo_error_px = if fresh { out.error_px } else { 0.0 };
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
        if cycles.is_multiple_of(1000) {
            let bus = drive.bus_figures();
            state.bus_lost_cycles = bus.lost_cycles;
            state.bus_startup_lost_cycles = bus.startup_lost_cycles;
            state.bus_roundtrip_p99_ns = bus.roundtrip_p99_ns;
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
    tracing::info!(
        cycles,
        overruns,
        wakeup_p50_us = w.p50,
        wakeup_p99_us = w.p99,
        wakeup_max_us = w.max,
        "control stopped"
    );
    Ok(cycles)
}
