//! `ravs-mock-slave`: answers EtherCAT frames on an interface as a line of CiA 402 drives.

use clap::Parser;
use mock_slave::options::MockOptions;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// A chain of software EtherCAT slaves on a network interface (one end of a veth pair).
#[derive(Parser)]
#[command(version)]
struct Args {
    /// Interface to answer on.
    #[arg(long)]
    interface: String,
    /// Control socket for fault injection (see `ravs bus fault`).
    #[arg(long)]
    control: Option<PathBuf>,
    #[command(flatten)]
    options: MockOptions,
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()))
        .with_writer(std::io::stderr)
        // Its stderr is a log file (`ravs bus up`): no colour codes there.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    let a = Args::parse();
    let bad = |what: &str| {
        eprintln!("error: {what}");
        ExitCode::from(2)
    };
    if let Err(e) = a.options.check() {
        return bad(&e);
    }
    let cfg = a.options.config(a.interface, a.control);
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        if let Err(e) = signal_hook::flag::register(sig, stop.clone()) {
            return bad(&format!("cannot handle signal {sig}: {e}"));
        }
    }
    realtime::apply(
        "mock slave",
        &rt_config::Scheduling { cpus: a.options.cpus.clone(), priority: a.options.priority.unwrap_or(0) },
    );
    match mock_slave::run(&cfg, &stop) {
        Ok(n) => {
            tracing::info!(
                answered = n.answered,
                dropped = n.dropped,
                delayed = n.delayed,
                malformed = n.malformed,
                "mock slaves stopped"
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
