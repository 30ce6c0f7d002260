//! `ravs cmd`: the operator's commands to a running cell, each waited for until control says
//! accepted (exit 0) or refused with its reason (exit 2); `ravs status`: what the cell is
//! doing, read as one more subscriber.

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use ipc::{Operator, Services};
use shm_schemas::{CommandKind, CommandResult, JogFrame, Mode, OperatorCommand, RobotState, faults};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Arguments of `ravs cmd`.
#[derive(Args)]
pub struct CmdArgs {
    /// The running cell's configuration (its service names); the demo profile when absent.
    #[arg(long, global = true)]
    config: Option<PathBuf>,
    /// How long to wait for control's answer, seconds.
    #[arg(long, global = true, default_value_t = 3.0)]
    timeout: f64,
    #[command(subcommand)]
    command: Command,
}

/// One operator command.
#[derive(Subcommand)]
enum Command {
    /// Enable the drives: Disabled -> Hold.
    Enable,
    /// Ramp to zero, then disable the drives.
    Disable,
    /// Servo on the features: Hold -> Servo.
    Start,
    /// Ramp to zero and hold.
    Hold,
    /// Quick stop: ramp to zero within the limits, then disable.
    Stop,
    /// Clear a bus or drive fault; the drives stay disabled until enabled.
    Reset,
    /// The current features become the goal.
    Teach,
    /// The goal: the target's pose in the camera frame, X Y Z in m, RX RY RZ (θu) in degrees.
    #[command(allow_negative_numbers = true)]
    Target { x: f64, y: f64, z: f64, rx: f64, ry: f64, rz: f64 },
    /// The goal as four pixels of the target's corners: X1 Y1 X2 Y2 X3 Y3 X4 Y4.
    #[command(allow_negative_numbers = true)]
    Features {
        #[arg(num_args = 8, value_names = ["X1", "Y1", "X2", "Y2", "X3", "Y3", "X4", "Y4"])]
        points: Vec<f32>,
    },
    /// A constant gain λ, 1/s.
    Gain { gain: f64 },
    /// Jog while this command runs (renewed every 50 ms; it stops within 100 ms of the end).
    #[command(allow_negative_numbers = true)]
    Jog(JogArgs),
}

/// Arguments of `ravs cmd jog`.
#[derive(Args)]
struct JogArgs {
    /// The six velocities are the camera's twist (vx vy vz in m/s, wx wy wz in rad/s) instead
    /// of joint velocities (rad/s).
    #[arg(long)]
    camera: bool,
    /// How long to jog, seconds (one command, 100 ms, when 0).
    #[arg(long = "for", default_value_t = 0.0)]
    seconds: f64,
    /// The six velocities.
    #[arg(num_args = 6, value_names = ["V1", "V2", "V3", "V4", "V5", "V6"])]
    velocity: Vec<f64>,
}

/// The exit code of a refused command.
const REFUSED: u8 = 2;

/// Runs `ravs cmd`.
pub fn run(a: CmdArgs) -> Result<ExitCode> {
    let cell = rt_config::load_or_demo(a.config.as_deref())?;
    let services = Services::open("operator", &cell)?;
    let mut op = Operator::new(&services)?;
    let timeout = Duration::from_secs_f64(a.timeout.max(0.01));
    let simple = |op: &mut Operator, k| op.command(k);
    let c = match &a.command {
        Command::Enable => simple(&mut op, CommandKind::Enable),
        Command::Disable => simple(&mut op, CommandKind::Disable),
        Command::Start => simple(&mut op, CommandKind::Start),
        Command::Hold => simple(&mut op, CommandKind::Hold),
        Command::Stop => simple(&mut op, CommandKind::Stop),
        Command::Reset => simple(&mut op, CommandKind::Reset),
        Command::Teach => simple(&mut op, CommandKind::Teach),
        Command::Target { x, y, z, rx, ry, rz } => {
            let mut c = op.command(CommandKind::SetDesiredPose);
            c.pose = [*x, *y, *z, rx.to_radians(), ry.to_radians(), rz.to_radians()];
            c
        }
        Command::Features { points } => {
            let mut c = op.command(CommandKind::SetDesiredFeatures);
            c.desired_count = 4;
            for (d, p) in c.desired.iter_mut().zip(points.chunks_exact(2)) {
                *d = [p[0], p[1]];
            }
            c
        }
        Command::Gain { gain } => {
            let mut c = op.command(CommandKind::SetGain);
            c.values[0] = *gain;
            c
        }
        Command::Jog(j) => return jog(&mut op, j, timeout),
    };
    Ok(answer(&op.send(c, timeout)?))
}

/// Prints a result: what was done on stdout, or why it was refused on stderr.
fn answer(r: &CommandResult) -> ExitCode {
    let name = r.kind().map_or("command", |k| k.name());
    if r.accepted() {
        println!("{name}: accepted: {}", r.reason());
        ExitCode::SUCCESS
    } else {
        let why = r.refusal().map_or_else(|| format!("refusal {}", r.outcome), |f| f.name().to_string());
        eprintln!("{name}: refused ({why}): {}", r.reason());
        ExitCode::from(REFUSED)
    }
}

/// Jogs for `--for` seconds: one command every 50 ms, each valid for 100 ms, so the arm
/// ramps to zero within 100 ms of the end (or of this process dying: the deadman).
fn jog(op: &mut Operator, j: &JogArgs, timeout: Duration) -> Result<ExitCode> {
    let make = |op: &mut Operator| {
        let mut c: OperatorCommand = op.command(CommandKind::Jog);
        c.jog_frame = if j.camera { JogFrame::Camera as u32 } else { JogFrame::Joint as u32 };
        c.values.copy_from_slice(&j.velocity);
        c
    };
    let start = Instant::now();
    let c = make(op);
    let first = op.send(c, timeout)?;
    if !first.accepted() || j.seconds <= 0.0 {
        return Ok(answer(&first));
    }
    while start.elapsed().as_secs_f64() < j.seconds {
        std::thread::sleep(Duration::from_millis(50));
        let c = make(op);
        let r = op.send(c, timeout)?;
        if !r.accepted() {
            return Ok(answer(&r));
        }
    }
    println!("jog: accepted: jogged for {:.1} s; ramping to zero", start.elapsed().as_secs_f64());
    Ok(ExitCode::SUCCESS)
}

/// Arguments of `ravs status`.
#[derive(Args)]
pub struct StatusArgs {
    /// The running cell's configuration (its service names); the demo profile when absent.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
    /// Print again every second until Ctrl-C.
    #[arg(long)]
    watch: bool,
}

/// Runs `ravs status`.
pub fn status(a: StatusArgs) -> Result<ExitCode> {
    let cell = rt_config::load_or_demo(a.config.as_deref())?;
    let services = Services::open("status", &cell)?;
    let op = Operator::new(&services)?;
    let features = services.feature_subscriber()?;
    let shutdown = ipc::Shutdown::install()?;
    loop {
        // A second of feature sets gives the camera's and vision's own rates.
        let (mut first, mut last) = (None, None);
        let until = Instant::now() + Duration::from_secs(1);
        let mut skipped = 0;
        while Instant::now() < until && !shutdown.requested() {
            if let Some(f) = ipc::services::newest(&features, &mut skipped)? {
                first.get_or_insert(f);
                last = Some(f);
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let state = op.state(Duration::from_secs(1))?.with_context(|| {
            format!("no robot state on {} within 2 s: is the cell running?", cell.services.robot_state)
        })?;
        let report = Report::of(&state, first.as_ref(), last.as_ref());
        if a.json {
            println!("{}", serde_json::to_string(&report.json())?);
        } else {
            println!("{}", report.text());
        }
        if !a.watch || shutdown.requested() {
            return Ok(ExitCode::SUCCESS);
        }
    }
}

/// What `ravs status` shows.
struct Report<'a> {
    state: &'a RobotState,
    camera_fps: Option<f64>,
    vision_fps: Option<f64>,
    latency_ms: Option<f64>,
}

impl<'a> Report<'a> {
    fn of(
        state: &'a RobotState,
        first: Option<&shm_schemas::FeatureSet>,
        last: Option<&shm_schemas::FeatureSet>,
    ) -> Self {
        let (camera_fps, vision_fps) = match (first, last) {
            (Some(a), Some(b)) => b.counters().rates_since(&a.counters()),
            _ => (None, None),
        };
        let latency_ms = last.map(|f| f.times.published_ns.saturating_sub(f.times.capture_ns) as f64 / 1e6);
        Self { state, camera_fps, vision_fps, latency_ms }
    }

    fn mode(&self) -> String {
        self.state.mode().map_or_else(|e| e.to_string(), |m: Mode| m.name().to_string())
    }

    fn fault_names(&self) -> Vec<&'static str> {
        faults::names(self.state.faults).collect()
    }

    fn drives(&self) -> Vec<(String, u16, &'static str)> {
        (0..shm_schemas::JOINTS)
            .filter(|&i| self.state.drive_states[i] != 0)
            .map(|i| {
                let state =
                    cia402::State::from_code(self.state.drive_states[i]).map_or("unknown".into(), |s| s.to_string());
                let code = self.state.drive_error_codes[i];
                (state, code, cia402::errors::error_code_text(code))
            })
            .collect()
    }

    fn json(&self) -> serde_json::Value {
        let s = self.state;
        let last = &s.last_command;
        serde_json::json!({
            "mode": self.mode(),
            "faults": self.fault_names(),
            "fault_slave": s.fault_slave,
            "feature_error_px": (s.faults & faults::STALE_FEATURES == 0).then_some(s.servo_error_px),
            "camera_fps": self.camera_fps,
            "vision_fps": self.vision_fps,
            "camera_to_features_ms": self.latency_ms,
            "wakeup_p99_us": s.wakeup_latency_p99_ns as f64 / 1e3,
            "bus_roundtrip_p99_us": s.bus_roundtrip_p99_ns as f64 / 1e3,
            "cycle_overruns": s.cycle_overruns,
            "bus_lost_cycles": s.bus_lost_cycles,
            "bus_startup_lost_cycles": s.bus_startup_lost_cycles,
            "joint_positions_deg": s.joint_positions.map(f64::to_degrees),
            "drives": self.drives().into_iter().enumerate().map(|(i, (state, code, text))| serde_json::json!({
                "slave": i + 1, "state": state, "error_code": code, "error": text,
            })).collect::<Vec<_>>(),
            "last_command": (last.kind != 0).then(|| hmi::server::result_json(last)),
        })
    }

    fn text(&self) -> String {
        let s = self.state;
        let opt = |v: Option<f64>, unit: &str| v.map_or("-".into(), |v| format!("{v:.1}{unit}"));
        let faults = self.fault_names();
        let mut out = format!(
            "mode {} | faults {} | error {} | camera {} fps, vision {} fps | camera-to-features {}\n",
            self.mode(),
            if faults.is_empty() { "none".into() } else { faults.join(", ") },
            if s.faults & faults::STALE_FEATURES == 0 { format!("{:.2} px", s.servo_error_px) } else { "-".into() },
            opt(self.camera_fps, ""),
            opt(self.vision_fps, ""),
            opt(self.latency_ms, " ms"),
        );
        out += &format!(
            "cycle wake-up p99 {:.0} µs, overruns {} | bus round trip p99 {:.0} µs, lost {} (+{} at start-up)",
            s.wakeup_latency_p99_ns as f64 / 1e3,
            s.cycle_overruns,
            s.bus_roundtrip_p99_ns as f64 / 1e3,
            s.bus_lost_cycles,
            s.bus_startup_lost_cycles
        );
        for (i, (state, code, text)) in self.drives().iter().enumerate() {
            out += &format!("\ndrive {}: {state}", i + 1);
            if *code != 0 {
                out += &format!(", error {code:#06x} ({text})");
            }
        }
        let last = &s.last_command;
        if last.kind != 0 {
            let verdict = if last.accepted() { "accepted" } else { "refused" };
            out += &format!("\nlast command: {} {verdict}: {}", last.kind().map_or("?", |k| k.name()), last.reason());
        }
        out
    }
}

/// Sends `kind` and fails with the reason unless accepted (for `ravs run --start`).
pub fn expect_accepted(op: &mut Operator, kind: CommandKind, timeout: Duration) -> Result<()> {
    let c = op.command(kind);
    let r = op.send(c, timeout)?;
    if !r.accepted() {
        bail!("{} refused: {}", kind.name(), r.reason());
    }
    Ok(())
}
