//! `ravs camera`: GenICam cameras found, their settings, and frames grabbed to files.

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use genicam::{Camera, Next};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

/// `ravs camera` subcommands.
#[derive(Subcommand)]
pub enum CameraCommand {
    /// The GenICam cameras that answer (GigE Vision, USB3 Vision): vendor, model, serial,
    /// interface, address.
    List {
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// The features ravs sets on a camera, with their current values and ranges.
    Show {
        /// The camera: its name as `ravs camera list` shows it, its address or its serial.
        id: String,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Grab frames to PNG files (16-bit for deeper grey formats) with a CSV of timestamps.
    Grab(GrabArgs),
}

/// Arguments of `ravs camera grab`.
#[derive(Args)]
pub struct GrabArgs {
    /// The camera (as for `show`).
    id: String,
    /// Frames to grab.
    #[arg(long, default_value_t = 1)]
    count: usize,
    /// Directory for the files (made if missing).
    #[arg(long)]
    out: PathBuf,
    /// A cell file whose [camera.genicam] settings (and camera.width/height/rate_hz) to apply;
    /// without it the camera is used as it is set.
    #[arg(long)]
    config: Option<PathBuf>,
}

/// Runs a `ravs camera` subcommand.
pub fn run(c: CameraCommand) -> Result<ExitCode> {
    match c {
        CameraCommand::List { json } => {
            let all = genicam::list();
            if json {
                println!("{}", serde_json::to_string_pretty(&all)?);
            } else if all.is_empty() {
                println!("no GenICam camera answers");
            } else {
                println!("{:<32} {:<16} {:<20} {:<12} {:<12} address", "id", "vendor", "model", "serial", "interface");
                for c in all {
                    println!(
                        "{:<32} {:<16} {:<20} {:<12} {:<12} {}",
                        c.id, c.vendor, c.model, c.serial, c.interface, c.address
                    );
                }
            }
        }
        CameraCommand::Show { id, json } => {
            let (info, features) = genicam::show(&id)?;
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&serde_json::json!({"camera": info, "features": features}))?
                );
            } else {
                println!(
                    "{} ({} {}, serial {}, {} {})",
                    info.id, info.vendor, info.model, info.serial, info.interface, info.address
                );
                for f in features {
                    println!("  {:<22} {:<16} {}", f.name, f.value, f.range);
                }
            }
        }
        CameraCommand::Grab(a) => return grab(a),
    }
    Ok(ExitCode::SUCCESS)
}

fn grab(a: GrabArgs) -> Result<ExitCode> {
    if a.count == 0 {
        bail!("--count 0: grab at least one frame");
    }
    let (cfg, w, h, rate) = match &a.config {
        Some(path) => {
            let cell = rt_config::load(path)?;
            let mut g =
                cell.camera.genicam.clone().with_context(|| {
                    format!("{}: no [camera.genicam] table to take the settings from", path.display())
                })?;
            g.id = a.id.clone();
            (g, cell.camera.width, cell.camera.height, cell.camera.rate_hz)
        }
        None => {
            let (w, h, rate, format) = genicam::current(&a.id)?;
            let mut g = rt_config::GenicamConfig::keep(&a.id);
            g.pixel_format = format.parse().map_err(|e| anyhow::anyhow!("camera {}: PixelFormat {e}", a.id))?;
            (g, w, h, rate)
        }
    };
    std::fs::create_dir_all(&a.out).with_context(|| format!("cannot make {}", a.out.display()))?;
    let (mut camera, applied) = Camera::open(&cfg, w, h, rate)?;
    let csv_path = a.out.join("frames.csv");
    let mut csv = std::fs::File::create(&csv_path).with_context(|| format!("cannot write {}", csv_path.display()))?;
    writeln!(csv, "index,file,frame_id,camera_ns,arrival_ns,width,height,pixel_format")?;
    let (mut got, mut waits) = (0, 0);
    while got < a.count {
        let next = camera.next_frame()?;
        let arrival_ns = ipc::clock::now_ns();
        let f = match next {
            Next::Frame(f) => f,
            Next::Incomplete(why) => {
                eprintln!("frame dropped: {why}");
                continue;
            }
            Next::Timeout => {
                waits += 1;
                if waits == 3 {
                    bail!("camera {}: no frame in {} ms, three times", applied.camera.id, cfg.timeout_ms);
                }
                continue;
            }
        };
        let name = format!("frame-{got:05}.png");
        let path = a.out.join(&name);
        let (fw, fh) = (f.width as u32, f.height as u32);
        let saved = if f.format.colour() {
            let mut rgb = vec![0; f.width * f.height * 3];
            pixfmt::convert(f.format, f.data, f.width, f.height, f.stride, pixfmt::Output::Rgb8(&mut rgb))?;
            image::RgbImage::from_raw(fw, fh, rgb).map(|i| i.save(&path))
        } else if f.format.bits() > 8 {
            let mut grey = vec![0; f.width * f.height];
            pixfmt::convert(f.format, f.data, f.width, f.height, f.stride, pixfmt::Output::Grey16(&mut grey))?;
            image::ImageBuffer::<image::Luma<u16>, _>::from_raw(fw, fh, grey).map(|i| i.save(&path))
        } else {
            let mut grey = vec![0; f.width * f.height];
            pixfmt::convert(f.format, f.data, f.width, f.height, f.stride, pixfmt::Output::Grey8(&mut grey))?;
            image::GrayImage::from_raw(fw, fh, grey).map(|i| i.save(&path))
        };
        saved.context("frame buffer size")?.with_context(|| format!("cannot write {}", path.display()))?;
        writeln!(
            csv,
            "{got},{name},{},{},{arrival_ns},{},{},{}",
            f.frame_id, f.camera_ns, f.width, f.height, f.format
        )?;
        got += 1;
    }
    let s = camera.stats();
    println!(
        "{} frames from {} to {} ({} incomplete dropped, {} underruns)",
        got,
        applied.camera.id,
        a.out.display(),
        s.incomplete,
        s.underruns
    );
    Ok(ExitCode::SUCCESS)
}
