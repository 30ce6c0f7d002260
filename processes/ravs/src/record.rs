//! `ravs record`: the running cell into an MCAP file (readable in Foxglove; replayed with
//! `camera.source = "replay"`).

use anyhow::{Result, bail};
use clap::Args;
use record::Compression;
use record::capture::{Frames, capture};
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `ravs record`.
#[derive(Args)]
pub struct RecordArgs {
    /// The running cell's configuration (its service names); the demo when absent.
    #[arg(long)]
    config: Option<PathBuf>,
    /// The MCAP file to write (replaced if it exists).
    #[arg(long)]
    out: PathBuf,
    /// Frames to keep: `every`, `none`, or a number N (every N-th by the camera's sequence).
    #[arg(long, default_value = "every")]
    frames: String,
    /// How chunks are stored: `zstd` (smaller, some CPU) or `none`.
    #[arg(long, default_value = "zstd", value_parser = clap::builder::PossibleValuesParser::new(Compression::NAMES))]
    compression: String,
    /// Stop after this many seconds (default: Ctrl-C or SIGTERM).
    #[arg(long)]
    seconds: Option<f64>,
}

/// Runs `ravs record`.
pub fn run(a: RecordArgs) -> Result<ExitCode> {
    let frames = match a.frames.as_str() {
        "every" => Frames::Every,
        "none" => Frames::None,
        n => match n.parse::<u64>() {
            Ok(n) if n >= 1 => Frames::Nth(n),
            _ => bail!("--frames {n:?}: expected every, none or a whole number from 1"),
        },
    };
    if let Some(s) = a.seconds
        && !(s.is_finite() && s > 0.0)
    {
        bail!("--seconds {s}: expected a positive number");
    }
    let cell = rt_config::load_or_demo(a.config.as_deref())?;
    let shutdown = ipc::Shutdown::install()?;
    let compression = Compression::from_name(&a.compression).expect("clap checked the name");
    let s = capture(&cell, &a.out, compression, frames, a.seconds, &|| shutdown.requested())?;
    let c = s.counts;
    println!(
        "{}: {} frames ({} the camera sent in between were not taken), {} feature sets, {} robot states, {} commands",
        a.out.display(),
        c.frames,
        s.frames_missed,
        c.features,
        c.states,
        c.commands
    );
    Ok(ExitCode::SUCCESS)
}
