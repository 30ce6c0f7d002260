//! `ravs`: the user-facing command line of the ravs visual-servoing runtime.

mod args;
mod bench;
mod bench_camera;
mod bench_cycle;
mod bench_hmi;
mod bench_ipc;
mod bus;
mod calibrate;
mod camera;
mod cmd;
mod config;
mod detectors;
mod edges;
mod eval;
mod eval_paper;
mod hmi;
mod load;
mod progress;
mod record;
mod reset;
mod run;
mod scoring;
mod sim;
mod stats;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "ravs", version, about = "Robotic-arm visual servoing runtime", propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Detect edges (and corners) in an image or a directory of images.
    Edges(edges::EdgesArgs),
    /// Evaluate edge detectors.
    #[command(subcommand)]
    Eval(eval::EvalCommand),
    /// Benchmarks.
    #[command(subcommand)]
    Bench(bench::BenchCommand),
    /// GenICam cameras: list, show their settings, grab frames.
    #[command(subcommand)]
    Camera(camera::CameraCommand),
    /// Camera and hand-eye calibration.
    #[command(subcommand)]
    Calibrate(calibrate::CalibrateCommand),
    /// Cell configuration.
    #[command(subcommand)]
    Config(config::ConfigCommand),
    /// Run the cell: camera, vision and control processes, with a live status line.
    Run(run::RunArgs),
    /// Simulate closed-loop visual servoing on a scenario.
    Sim(sim::SimArgs),
    /// The EtherCAT bus: the mock bus, scanning, fault injection.
    #[command(subcommand)]
    Bus(bus::BusCommand),
    /// An operator's command to the running cell (enable, start, hold, stop, reset, teach,
    /// target, features, gain, jog); exit 0 accepted, 2 refused (the reason on stderr).
    Cmd(cmd::CmdArgs),
    /// What the running cell is doing: mode, faults, rates, latencies, drives, last command.
    Status(cmd::StatusArgs),
    /// Serve the running cell over HTTP: Prometheus metrics at /metrics, its state at
    /// /api/state, the operator's commands at POST /api/command/NAME.
    Hmi(hmi::HmiArgs),
    /// Record the running cell (frames, features, robot state, commands) to an MCAP file,
    /// readable in Foxglove and replayed with camera.source = "replay".
    Record(record::RecordArgs),
    /// Clear a bus or drive fault in the running cell (as `ravs cmd reset`; the drives stay
    /// disabled until enabled).
    Reset(reset::ResetArgs),
}

impl Command {
    /// A command that prints a report and ends, rather than a service or one that drives the
    /// cell: piped into `head`, it ends quietly when the reader does.
    fn is_report(&self) -> bool {
        match self {
            Command::Edges(_)
            | Command::Eval(_)
            | Command::Bench(_)
            | Command::Config(_)
            | Command::Calibrate(_)
            | Command::Camera(_)
            | Command::Status(_) => true,
            Command::Bus(c) => c.is_report(),
            Command::Sim(_)
            | Command::Run(_)
            | Command::Cmd(_)
            | Command::Hmi(_)
            | Command::Record(_)
            | Command::Reset(_) => false,
        }
    }
}

/// Lets a write to a closed pipe end the process, as it does other Unix tools. Rust ignores
/// SIGPIPE, so `println!` into a reader that has gone (`ravs bench vision --json | head -1`)
/// panicked with a backtrace. Services keep it ignored: a restarted journal's socket must not
/// end them.
fn quit_on_closed_pipe() {
    // SAFETY: called on the main thread before any other thread exists (only the tracing
    // subscriber is set up), and SIG_DFL is a valid disposition for SIGPIPE.
    unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
}

fn main() -> ExitCode {
    // SAFETY: the first statement of main: no other thread exists yet.
    unsafe { vision_gpu::skip_display_probe() };
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("RAVS_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        // Colour codes only for a terminal: not in a log file or the journal.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    let cli = Cli::parse();
    if cli.command.is_report() {
        quit_on_closed_pipe();
    }
    let result = match cli.command {
        Command::Edges(a) => edges::run(a),
        Command::Eval(c) => eval::run(c),
        Command::Bench(c) => bench::run(c),
        Command::Config(c) => config::run(c),
        Command::Calibrate(c) => calibrate::run(c),
        Command::Camera(c) => camera::run(c),
        Command::Sim(a) => sim::run(a),
        Command::Run(a) => run::run(a),
        Command::Bus(c) => bus::run(c),
        Command::Cmd(a) => cmd::run(a),
        Command::Status(a) => cmd::status(a),
        Command::Reset(a) => reset::run(a),
        Command::Hmi(a) => hmi::run(a),
        Command::Record(a) => record::run(a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
