//! `ravs run`: starts the camera, vision and control processes, shows a live status line, and
//! stops them all cleanly on Ctrl-C, SIGTERM or the end of `--seconds`. A process that exits on
//! its own is reported and the others are stopped: nothing restarts silently (that is
//! systemd's job, with Restart=on-failure).

use anyhow::{Context, Result, bail};
use clap::Args;
use ipc::services::newest;
use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::process::{Child, Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

/// Arguments of `ravs run`.
#[derive(Args)]
pub struct RunArgs {
    /// The cell configuration; the built-in demo profile when absent.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Stop after this many seconds (default: run until Ctrl-C or SIGTERM).
    #[arg(long)]
    seconds: Option<f64>,
}

const PROCESSES: [&str; 3] = ["ravs-control", "ravs-vision", "ravs-camera"];

/// The mock bus `ravs run` brought up for a cell whose drives are on it, taken down at the end.
struct MockBus(Option<mock_slave::bus::BusNames>);

impl MockBus {
    /// Brings up the mock bus when the cell's drives are EtherCAT on a mock interface
    /// (`ravs-NAME0`) that does not exist yet.
    fn if_needed(cell: &rt_config::CellConfig, dir: &std::path::Path) -> Result<Self> {
        let b = &cell.bus;
        let Some(names) = mock_slave::bus::BusNames::for_interface(&b.interface) else { return Ok(Self(None)) };
        if b.drive != "ethercat" || std::path::Path::new("/sys/class/net").join(&b.interface).exists() {
            return Ok(Self(None));
        }
        let mut mock = mock_slave::options::MockOptions {
            positions: ethercat::axes::home_counts(cell)?.to_vec(),
            ..mock_slave::options::MockOptions::defaults()
        };
        crate::bus::place_for(&mut mock, cell);
        mock_slave::bus::up(&names, &dir.join("ravs-mock-slave"), &mock.to_args())
            .context("the cell's drives are on the mock EtherCAT bus, which `ravs run` brings up for you (or set bus.drive = \"simulated\")")?;
        eprintln!("mock EtherCAT bus up on {} (six CiA 402 drives); it goes down with the cell", b.interface);
        Ok(Self(Some(names)))
    }
}

impl Drop for MockBus {
    fn drop(&mut self) {
        if let Some(n) = &self.0
            && let Err(e) = mock_slave::bus::down(n)
        {
            eprintln!("warning: taking the mock bus down: {e}");
        }
    }
}

/// Runs the cell.
pub fn run(a: RunArgs) -> Result<ExitCode> {
    // A bad configuration is refused before anything starts.
    let cell = rt_config::load_or_demo(a.config.as_deref())?;
    let dir = std::env::current_exe()?.parent().map(PathBuf::from).context("locating the ravs executables")?;
    let _bus = MockBus::if_needed(&cell, &dir)?;
    let shutdown = ipc::Shutdown::install()?;
    let mut children: Vec<(&str, Child)> = Vec::new();
    for name in PROCESSES {
        let exe = dir.join(name);
        let mut cmd = Command::new(&exe);
        if let Some(c) = &a.config {
            cmd.arg("--config").arg(c);
        }
        match cmd.stdin(Stdio::null()).spawn() {
            Ok(child) => children.push((name, child)),
            Err(e) => {
                stop(&mut children);
                bail!("cannot start {}: {e} (build it with `cargo build --release --workspace`)", exe.display());
            }
        }
    }
    let services = ipc::Services::open("launcher", &cell)?;
    let iox = |e: &dyn std::fmt::Debug| anyhow::anyhow!("observer ports: {e:?}");
    let features = services.features()?.subscriber_builder().create().map_err(|e| iox(&e))?;
    let state = services.robot_state()?.subscriber_builder().create().map_err(|e| iox(&e))?;
    let terminal = std::io::stdout().is_terminal();
    let started = Instant::now();
    let mut status = Status::default();
    let mut last_print = Instant::now();
    let mut failure = None;
    while !shutdown.requested() && a.seconds.is_none_or(|s| started.elapsed().as_secs_f64() < s) {
        std::thread::sleep(Duration::from_millis(20));
        if let Some((name, code)) = children.iter_mut().find_map(|(n, c)| c.try_wait().ok().flatten().map(|s| (*n, s)))
        {
            failure = Some(format!("{name} exited on its own ({code}); stopping the others"));
            break;
        }
        let mut skipped = 0;
        while let Some(f) = newest(&features, &mut skipped)? {
            status.feature(
                f.times.published_ns.saturating_sub(f.times.capture_ns),
                f.frames_dropped,
                f.frames_rejected,
            );
        }
        if let Some(s) = newest(&state, &mut skipped)? {
            status.mode = s.mode().map(|m| format!("{m:?}")).unwrap_or_else(|e| e.to_string());
            status.stale = s.faults & shm_schemas::faults::STALE_FEATURES != 0;
            status.error_px = s.servo_error_px;
            if cell.bus.drive == "ethercat" {
                let f = s.faults & (shm_schemas::faults::BUS | shm_schemas::faults::DRIVE);
                let fault = match (f, s.fault_slave) {
                    (0, _) => String::new(),
                    (_, slave) if f & shm_schemas::faults::BUS != 0 => format!(" BUS FAULT (slave {slave})"),
                    (_, slave) => format!(" DRIVE FAULT (slave {slave})"),
                };
                status.bus = Some((fault, s.bus_lost_cycles, s.bus_roundtrip_p99_ns as f64 / 1e3));
            }
        }
        let every = if terminal { Duration::from_millis(500) } else { Duration::from_secs(2) };
        if last_print.elapsed() >= every {
            let line = status.line(last_print.elapsed());
            if terminal {
                print!("\r\x1b[K{line}");
            } else {
                println!("{line}");
            }
            std::io::stdout().flush().ok();
            last_print = Instant::now();
        }
    }
    if terminal {
        println!();
    }
    let clean = stop(&mut children);
    if let Some(f) = failure {
        bail!(f);
    }
    if !clean {
        bail!("not every process stopped cleanly (see above)");
    }
    println!(
        "stopped after {:.1} s: {} feature sets seen, vision dropped {} frames and rejected {}",
        started.elapsed().as_secs_f64(),
        status.total,
        status.dropped,
        status.rejected
    );
    Ok(ExitCode::SUCCESS)
}

/// Sends SIGTERM to every child (camera first, so no frame is left half-handled), waits up to
/// 3 s for each, then kills what is left; true when all exited with success.
fn stop(children: &mut [(&str, Child)]) -> bool {
    let mut clean = true;
    for (name, child) in children.iter_mut().rev() {
        if let Ok(None) = child.try_wait()
            && let Some(pid) = rustix::process::Pid::from_raw(child.id() as i32)
        {
            let _ = rustix::process::kill_process(pid, rustix::process::Signal::TERM);
        }
        let deadline = Instant::now() + Duration::from_secs(3);
        let status = loop {
            match child.try_wait() {
                Ok(Some(s)) => break Some(s),
                Ok(None) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(10)),
                _ => break None,
            }
        };
        match status {
            Some(s) if s.success() => {}
            Some(s) => {
                eprintln!("{name}: {s}");
                clean = false;
            }
            None => {
                eprintln!("{name}: did not stop within 3 s of SIGTERM; killed");
                let _ = child.kill();
                let _ = child.wait();
                clean = false;
            }
        }
    }
    clean
}

/// The figures of the status line.
#[derive(Default)]
struct Status {
    window: u64,
    total: u64,
    dropped: u64,
    rejected: u64,
    latency_ns: Vec<u64>,
    mode: String,
    stale: bool,
    error_px: f64,
    /// Bus: fault text, lost cycles, round trip p99 (µs); None without figures yet.
    bus: Option<(String, u64, f64)>,
}

impl Status {
    fn feature(&mut self, latency_ns: u64, dropped: u32, rejected: u32) {
        self.dropped = dropped as u64;
        self.rejected = rejected as u64;
        self.window += 1;
        self.total += 1;
        self.latency_ns.push(latency_ns);
    }

    fn line(&mut self, over: Duration) -> String {
        self.latency_ns.sort_unstable();
        let median =
            self.latency_ns.get(self.latency_ns.len() / 2).map_or("-".into(), |l| format!("{:.1} ms", *l as f64 / 1e6));
        let bus = match &self.bus {
            Some((fault, lost, p99)) => format!(" | bus{fault} lost {lost} round trip p99 {p99:.0} µs"),
            None => String::new(),
        };
        let line = format!(
            "{:.1} fps | camera-to-features {median} | dropped {} rejected {} | control {}{} | error {:.2} px{bus}",
            self.window as f64 / over.as_secs_f64(),
            self.dropped,
            self.rejected,
            if self.mode.is_empty() { "-" } else { &self.mode },
            if self.stale { " (stale features)" } else { "" },
            self.error_px,
        );
        self.window = 0;
        self.latency_ns.clear();
        line
    }
}
