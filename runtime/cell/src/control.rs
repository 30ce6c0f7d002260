//! `ravs-control`: the cycle. Each cycle takes the newest features, judges their freshness,
//! asks the law for joint velocities, and moves the joints through the drive under every
//! limit; the robot state goes out every cycle.
//!
//! The law and the drive are the two seams the servo and bus work fill: [`Law`] (here
//! [`HoldLaw`], which keeps the arm still) and [`Drive`] (here [`SimulatedDrive`], an ideal
//! arm that follows the limited velocity; the EtherCAT drive replaces it).

use crate::error::CellError;
use crate::realtime::{apply, sleep_until};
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

/// Moves the joints.
pub trait Drive {
    /// Commands velocities `qd` (already limited) for one cycle; returns the joint positions.
    fn cycle(&mut self, qd: &Joints) -> Joints;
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
    fn cycle(&mut self, qd: &Joints) -> Joints {
        self.q += qd * self.dt;
        self.q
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
    let home = Joints::from_iterator(cell.robot.home_deg.iter().map(|d| d.to_radians()));
    let mut drive = SimulatedDrive::new(home, dt);
    let freshness = Freshness::for_rate(cell.camera.rate_hz);
    let mut state = RobotState::holding(home.into());
    let (mut q, mut qd) = (home, Joints::zeros());
    let (mut arrived_ns, mut capture_ns, mut frame_sequence) = (0u64, 0u64, 0u64);
    let (mut skipped, mut was_fresh, mut overruns) = (0u64, false, 0u64);
    let period_ns = cell.bus.cycle_us as u64 * 1000;
    // The cycle runs on this thread, with the configured scheduling.
    apply("control", &cell.processes.control);
    ipc::systemd::ready("cycling");
    tracing::info!(cycle_us = cell.bus.cycle_us, law = %cell.control.law, "control cycling (simulated drive)");
    let mut watchdog = ipc::systemd::Watchdog::from_env();
    let mut next = now_ns();
    let mut cycles = 0u64;
    while !shutdown.requested() && cycles_limit.is_none_or(|n| cycles < n) {
        let now = now_ns();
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
        let target = if fresh { out.velocity } else { Joints::zeros() };
        let (limited, _) = limiter.limit(&q, &qd, &target);
        qd = limited;
        q = drive.cycle(&qd);
        state.sequence = cycles;
        state.time_ns = now;
        state.joint_positions = q.into();
        state.joint_velocities = qd.into();
        state.servo_error_px = out.error_px;
        state.feature_frame_sequence = frame_sequence;
        state.feature_age_ns = if capture_ns > 0 { now.saturating_sub(capture_ns) } else { 0 };
        state.faults = out.faults | if fresh { 0 } else { faults::STALE_FEATURES };
        state.mode = if fresh && out.servoing { Mode::Servo } else { Mode::Hold } as u32;
        state_out.send_copy(state).map_err(|e| iox("robot state send")(&e))?;
        cycles += 1;
        watchdog.kick();
        next += period_ns;
        let after = now_ns();
        if after > next {
            overruns += 1;
            next = after;
        }
        sleep_until(next);
    }
    ipc::systemd::stopping();
    tracing::info!(cycles, overruns, "control stopped");
    Ok(cycles)
}
