//! `ravs-mock-slave`: answers EtherCAT frames on an interface as a line of CiA 402 drives.

use clap::Parser;
use mock_slave::{MockConfig, DEFAULT_IDENTITY};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// A chain of software EtherCAT slaves on a network interface (one end of a veth pair).
#[derive(Parser)]
#[command(version)]
struct Args {
    /// Interface to answer on.
    #[arg(long)]
    interface: String,
    /// Number of drives.
    #[arg(long, default_value_t = 6)]
    slaves: usize,
    /// Initial positions, counts, comma-separated (one per drive; missing ones are 0).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    positions: Vec<i32>,
    /// Position lag time constant, ms.
    #[arg(long, default_value_t = 2.0)]
    lag_ms: f64,
    /// Following error window, counts.
    #[arg(long, default_value_t = 200_000)]
    following_window: u32,
    /// This slave (from 1) reports a wrong product code.
    #[arg(long)]
    wrong_identity: Option<usize>,
    /// Fraction of frames to drop.
    #[arg(long, default_value_t = 0.0)]
    drop: f64,
    /// Fraction of frames to delay.
    #[arg(long, default_value_t = 0.0)]
    delay_fraction: f64,
    /// Delay of those frames, µs.
    #[arg(long, default_value_t = 0)]
    delay_us: u64,
    /// Seed for choosing which frames to drop or delay.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Control socket for fault injection (see `ravs bus fault`).
    #[arg(long)]
    control: Option<PathBuf>,
    /// Spin on the socket (fast answers, one busy core) instead of sleeping in it.
    #[arg(long)]
    busy_poll: bool,
    /// SCHED_FIFO priority of the frame loop (0: the normal scheduler), so that a loaded
    /// machine does not delay the answers as a hardware ESC never would.
    #[arg(long, default_value_t = 0)]
    priority: u8,
    /// CPUs for the frame loop (comma-separated; default: any), away from the master's.
    #[arg(long, value_delimiter = ',')]
    cpus: Vec<usize>,
}

fn main() -> ExitCode {
    tracing_subscriber::fmt().with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into())).with_writer(std::io::stderr).init();
    let a = Args::parse();
    let bad = |what: &str| {
        eprintln!("error: {what}");
        ExitCode::from(2)
    };
    if a.slaves == 0 || a.slaves > 64 {
        return bad(&format!("--slaves {} out of range 1..=64", a.slaves));
    }
    if !(0.0..=1.0).contains(&a.drop) || !(0.0..=1.0).contains(&a.delay_fraction) {
        return bad("--drop and --delay-fraction must be in 0..=1");
    }
    if !(a.lag_ms > 0.0 && a.lag_ms.is_finite()) {
        return bad(&format!("--lag-ms {} must be positive", a.lag_ms));
    }
    if a.wrong_identity.is_some_and(|k| k == 0 || k > a.slaves) {
        return bad(&format!("--wrong-identity must be 1..={}", a.slaves));
    }
    let cfg = MockConfig {
        interface: a.interface,
        slaves: a.slaves,
        identity: DEFAULT_IDENTITY,
        wrong_identity: a.wrong_identity,
        positions: a.positions,
        lag_s: a.lag_ms * 1e-3,
        following_window: a.following_window,
        drop: a.drop,
        delay: (a.delay_fraction, a.delay_us),
        seed: a.seed,
        control: a.control,
        busy_poll: a.busy_poll,
    };
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        if let Err(e) = signal_hook::flag::register(sig, stop.clone()) {
            return bad(&format!("cannot handle signal {sig}: {e}"));
        }
    }
    realtime::apply("mock slave", &rt_config::Scheduling { cpus: a.cpus.clone(), priority: a.priority });
    match mock_slave::run(&cfg, &stop) {
        Ok(n) => {
            tracing::info!(answered = n.answered, dropped = n.dropped, delayed = n.delayed, malformed = n.malformed, "mock slaves stopped");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
