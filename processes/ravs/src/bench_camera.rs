//! `ravs bench camera`: a GenICam camera (or the synthetic one) through ravs-camera and
//! ravs-vision: frames lost, arrival-to-features latency, and the camera process's CPU per
//! frame.

use crate::bench_ipc::{bench_cell, run_pipeline};
use anyhow::Result;
use clap::Args;
use std::process::ExitCode;

/// Arguments of `ravs bench camera`.
#[derive(Args)]
pub struct CameraBenchArgs {
    /// The camera, as `ravs camera list` names it (default: the synthetic camera).
    #[arg(long)]
    id: Option<String>,
    /// Region WxH.
    #[arg(long, value_parser = crate::args::parse_size, default_value = "1920x1080")]
    size: (usize, usize),
    /// Frames per second asked of the camera.
    #[arg(long, default_value_t = 100.0)]
    rate: f64,
    /// The camera's pixel format.
    #[arg(long, default_value = "Mono8")]
    pixel_format: rt_config::SensorFormat,
    /// Seconds to measure (after the first features).
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

/// Runs the benchmark.
pub fn run(a: CameraBenchArgs) -> Result<ExitCode> {
    let (w, h) = a.size;
    let (name, source, table) = match &a.id {
        Some(id) => {
            (id.clone(), "genicam", format!("\n[camera.genicam]\nid = {id:?}\npixel_format = \"{}\"\n", a.pixel_format))
        }
        None => ("synthetic".to_string(), "synthetic", String::new()),
    };
    let (text, cell) = bench_cell("camera", source, "grey", a.rate, (w, h), &table)?;
    let run = run_pipeline(&text, &cell, a.seconds)?;
    let fps = run.frames as f64 / run.seconds;
    let cpu_ms = 1e3 * run.camera_cpu_s / run.frames.max(1) as f64;
    let lost_pct = 100.0 * run.lost as f64 / (run.frames + run.lost).max(1) as f64;
    let latency = run.stages.iter().find(|s| s.stage == "capture -> published").map(|s| s.ms);
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "camera": name, "size": format!("{w}x{h}"), "rate_asked": a.rate, "pixel_format": a.pixel_format.to_string(),
                "seconds": run.seconds, "frames": run.frames, "fps": fps, "lost": run.lost, "lost_percent": lost_pct,
                "camera_cpu_ms_per_frame": cpu_ms, "stages": run.stages,
            }))?
        );
    } else {
        println!("{name} {w}x{h} {} asked at {} Hz, {:.1} s", a.pixel_format, a.rate, run.seconds);
        println!(
            "frames {} ({fps:.1} fps), lost {} ({lost_pct:.2}%), camera CPU {cpu_ms:.2} ms a frame",
            run.frames, run.lost
        );
        if let Some(l) = latency {
            println!("arrival -> features: median {:.2} ms, p99 {:.2} ms", l.median_ms, l.p99_ms);
        }
    }
    Ok(ExitCode::SUCCESS)
}
