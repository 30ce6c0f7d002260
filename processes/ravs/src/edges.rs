//! `ravs edges`: edge maps, corner lists and overlays for images on disk.

use crate::detectors::detector_parser;
use crate::load::{image_files, load_image};
use crate::progress::bar;
use anyhow::{Context, Result, bail};
use clap::Args;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use vision::Features;
use vision::Preset;
use vision_gpu::{Detector, DeviceChoice};

/// Arguments of `ravs edges`.
#[derive(Args)]
pub struct EdgesArgs {
    /// An image file, or a directory of images.
    pub input: PathBuf,
    /// Edge map PNG (255 = edge); a directory when the input is one.
    #[arg(long)]
    pub out: PathBuf,
    /// Corners as CSV `x,y,response`; a directory when the input is one.
    #[arg(long)]
    pub corners: Option<PathBuf>,
    /// Edges and corners drawn on the image; a directory when the input is one.
    #[arg(long)]
    pub overlay: Option<PathBuf>,
    /// Which detector.
    #[arg(long, value_parser = detector_parser(), default_value = "bfs-canny")]
    pub detector: Preset,
    #[command(flatten)]
    pub tuning: crate::detectors::Tuning,
    /// Worker threads (0: one per core).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Where the pipeline runs: auto (a hardware GPU if there is one), gpu (any adapter,
    /// software ones included), cpu.
    #[arg(long, value_parser = crate::detectors::device_parser(), default_value = "auto")]
    pub device: DeviceChoice,
}

struct Outputs {
    edges: PathBuf,
    corners: Option<PathBuf>,
    overlay: Option<PathBuf>,
}

/// Runs `ravs edges`.
pub fn run(a: EdgesArgs) -> Result<ExitCode> {
    let mut det = Detector::new(crate::detectors::params(a.detector, &a.tuning), a.threads, a.device)?;
    tracing::info!(device = %det.device(), "edges");
    if !a.input.is_dir() {
        if !a.input.exists() {
            bail!("{}: no such file or directory", a.input.display());
        }
        process(&mut det, &a.input, &Outputs { edges: a.out, corners: a.corners, overlay: a.overlay })?;
        return Ok(ExitCode::SUCCESS);
    }
    let files = image_files(&a.input)?;
    for d in [Some(&a.out), a.corners.as_ref(), a.overlay.as_ref()].into_iter().flatten() {
        std::fs::create_dir_all(d).with_context(|| format!("{}: cannot create output directory", d.display()))?;
    }
    let pb = bar(files.len(), "edges");
    let mut failed = Vec::new();
    for f in &files {
        let stem = f.file_stem().unwrap_or_default().to_string_lossy().to_string();
        let outs = Outputs {
            edges: a.out.join(format!("{stem}.png")),
            corners: a.corners.as_ref().map(|d| d.join(format!("{stem}.csv"))),
            overlay: a.overlay.as_ref().map(|d| d.join(format!("{stem}.png"))),
        };
        if let Err(e) = process(&mut det, f, &outs) {
            pb.suspend(|| eprintln!("error: {e:#}"));
            failed.push(f.clone());
        }
        pb.inc(1);
    }
    pb.finish_and_clear();
    println!("{} of {} images processed", files.len() - failed.len(), files.len());
    if failed.is_empty() {
        Ok(ExitCode::SUCCESS)
    } else {
        eprintln!(
            "{} failed: {}",
            failed.len(),
            failed.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(", ")
        );
        Ok(ExitCode::FAILURE)
    }
}

fn process(det: &mut Detector, input: &Path, outs: &Outputs) -> Result<()> {
    let img = load_image(input)?;
    let f = det.detect(img.frame()?)?;
    save_edges(&f, &outs.edges)?;
    if let Some(p) = &outs.corners {
        save_corners(&f, p)?;
    }
    if let Some(p) = &outs.overlay {
        let mut rgb = img.to_rgb();
        draw_overlay(&mut rgb, &f);
        rgb.save(p).with_context(|| format!("{}: cannot write overlay", p.display()))?;
    }
    Ok(())
}

fn save_edges(f: &Features<'_>, path: &Path) -> Result<()> {
    let e = f.edges;
    let img =
        image::GrayImage::from_raw(e.width() as u32, e.height() as u32, e.as_slice().to_vec()).expect("plane size");
    img.save(path).with_context(|| format!("{}: cannot write edge map", path.display()))
}

fn save_corners(f: &Features<'_>, path: &Path) -> Result<()> {
    let mut out = std::io::BufWriter::new(
        std::fs::File::create(path).with_context(|| format!("{}: cannot create", path.display()))?,
    );
    writeln!(out, "x,y,response")?;
    for c in f.corners {
        writeln!(out, "{:.3},{:.3},{}", c.x, c.y, c.response)?;
    }
    out.flush().with_context(|| format!("{}: cannot write corners", path.display()))
}

/// Dims the image, paints edges green and corners as red crosses.
fn draw_overlay(rgb: &mut image::RgbImage, f: &Features<'_>) {
    for (px, &e) in rgb.pixels_mut().zip(f.edges.as_slice()) {
        if e != 0 {
            *px = image::Rgb([0, 255, 0]);
        } else {
            px.0 = px.0.map(|v| v / 2);
        }
    }
    let (w, h) = (rgb.width() as i64, rgb.height() as i64);
    for c in f.corners {
        let (cx, cy) = (c.x.round() as i64, c.y.round() as i64);
        for d in -4..=4i64 {
            for (x, y) in [(cx + d, cy), (cx, cy + d)] {
                if (0..w).contains(&x) && (0..h).contains(&y) {
                    rgb.put_pixel(x as u32, y as u32, image::Rgb([255, 0, 0]));
                }
            }
        }
    }
}
