//! Plots of a run as PNG, like the paper's figures 10 to 13: feature error against time, joint
//! angles against time, the features' paths in the image, and the camera velocity. Drawn as SVG
//! with plotters and rasterised with resvg, so no C font library is needed.

use crate::run::Trace;
use plotters::prelude::*;
use resvg::{tiny_skia, usvg};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Why plots could not be written.
#[derive(Debug, Error)]
pub enum PlotError {
    /// Drawing failed.
    #[error("drawing {file}: {message}")]
    Draw {
        /// The plot file.
        file: String,
        /// What the plotting library said.
        message: String,
    },
    /// Writing failed.
    #[error("writing {file}: {message}")]
    Write {
        /// The plot file.
        file: String,
        /// What the file system said.
        message: String,
    },
}

const SIZE: (u32, u32) = (1000, 600);
const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// Writes `error.png`, `joints.png`, `paths.png` and `velocity.png` of `trace` (whose figures
/// are `metrics`) into `dir`; returns them.
pub fn write_all(trace: &Trace, metrics: &crate::Metrics, dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| PlotError::Write { file: dir.display().to_string(), message: e.to_string() })?;
    let fonts = fonts();
    let mut written = Vec::new();
    let t: Vec<f64> = trace.samples.iter().map(|s| s.t).collect();
    let n = trace.desired.len();

    let errors: Vec<Series> = (0..n)
        .map(|i| Series {
            label: format!("point {}", i + 1),
            points: trace
                .samples
                .iter()
                .filter(|s| s.matched)
                .map(|s| (s.t, (s.measured[i] - trace.desired[i]).norm()))
                .collect(),
        })
        .collect();
    written.push(save(
        &fonts,
        dir,
        "error.png",
        &format!("{}: feature error", trace.scenario),
        "time (s)",
        "error (px)",
        &errors,
        false,
    )?);

    let joints: Vec<Series> = (0..6)
        .map(|j| Series {
            label: format!("q{}", j + 1),
            points: t.iter().zip(&trace.samples).map(|(t, s)| (*t, s.q[j].to_degrees())).collect(),
        })
        .collect();
    written.push(save(
        &fonts,
        dir,
        "joints.png",
        &format!("{}: joint angles", trace.scenario),
        "time (s)",
        "angle (deg)",
        &joints,
        false,
    )?);

    // Each point labelled with its largest distance from its straight start-to-goal line.
    let deviation = &metrics.path_deviation_px;
    let mut paths: Vec<Series> = (0..n)
        .map(|i| Series {
            label: format!("point {}: {:.1} px off its line", i + 1, deviation.get(i).copied().unwrap_or(f64::NAN)),
            points: trace.samples.iter().map(|s| (s.truth[i].x, s.truth[i].y)).collect(),
        })
        .collect();
    paths.push(Series { label: "desired".into(), points: trace.desired_truth.iter().map(|p| (p.x, p.y)).collect() });
    written.push(save(
        &fonts,
        dir,
        "paths.png",
        &format!("{}: feature paths in the image", trace.scenario),
        "u (px)",
        "v (px)",
        &paths,
        true,
    )?);

    let names = ["vx (m/s)", "vy (m/s)", "vz (m/s)", "wx (rad/s)", "wy (rad/s)", "wz (rad/s)"];
    let velocity: Vec<Series> = (0..6)
        .map(|k| Series {
            label: names[k].into(),
            points: t.iter().zip(&trace.samples).map(|(t, s)| (*t, s.twist[k])).collect(),
        })
        .collect();
    written.push(save(
        &fonts,
        dir,
        "velocity.png",
        &format!("{}: camera velocity", trace.scenario),
        "time (s)",
        "velocity",
        &velocity,
        false,
    )?);
    Ok(written)
}

struct Series {
    label: String,
    points: Vec<(f64, f64)>,
}

/// System fonts, with the generic sans-serif family mapped to one that exists.
fn fonts() -> std::sync::Arc<usvg::fontdb::Database> {
    let mut db = usvg::fontdb::Database::new();
    db.load_system_fonts();
    let family = ["DejaVu Sans", "Liberation Sans", "Noto Sans", "FreeSans", "Arial"]
        .into_iter()
        .find(|f| db.faces().any(|face| face.families.iter().any(|(name, _)| name == f)))
        .map(str::to_string)
        .or_else(|| db.faces().next().and_then(|f| f.families.first().map(|(n, _)| n.clone())));
    if let Some(f) = family {
        db.set_sans_serif_family(f);
    } else {
        tracing::warn!("no system fonts found: plots will have no text (install fonts-dejavu-core)");
    }
    std::sync::Arc::new(db)
}

#[allow(clippy::too_many_arguments)]
fn save(
    fonts: &std::sync::Arc<usvg::fontdb::Database>,
    dir: &Path,
    name: &str,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    image: bool,
) -> Result<PathBuf, PlotError> {
    let path = dir.join(name);
    let file = path.display().to_string();
    let draw = |e: &dyn std::fmt::Display| PlotError::Draw { file: file.clone(), message: e.to_string() };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(|e| draw(&e))?;
        let all = || series.iter().flat_map(|s| s.points.iter()).filter(|p| p.0.is_finite() && p.1.is_finite());
        let (mut x0, mut x1, mut y0, mut y1) = all()
            .fold((f64::MAX, f64::MIN, f64::MAX, f64::MIN), |(a, b, c, d), p| {
                (a.min(p.0), b.max(p.0), c.min(p.1), d.max(p.1))
            });
        if x0 > x1 {
            (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
        }
        let pad = |lo: f64, hi: f64| {
            let m = ((hi - lo) * 0.05).max(1e-9);
            (lo - m, hi + m)
        };
        let ((x0, x1), (y0, y1)) = (pad(x0, x1), pad(y0, y1));
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 24))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, if image { y1..y0 } else { y0..y1 })
            .map_err(|e| draw(&e))?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .label_style(("sans-serif", 15))
            .draw()
            .map_err(|e| draw(&e))?;
        for (i, s) in series.iter().enumerate() {
            let colour = if image && i + 1 == series.len() { BLACK } else { COLOURS[i % COLOURS.len()] };
            let style = colour.stroke_width(2);
            if image && i + 1 == series.len() {
                chart.draw_series(s.points.iter().map(|&p| Cross::new(p, 8, style))).map_err(|e| draw(&e))?
            } else {
                chart
                    .draw_series(LineSeries::new(s.points.iter().copied().filter(|p| p.1.is_finite()), style))
                    .map_err(|e| draw(&e))?
            }
            .label(s.label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .draw()
            .map_err(|e| draw(&e))?;
        root.present().map_err(|e| draw(&e))?;
    }
    let options = usvg::Options { fontdb: fonts.clone(), ..usvg::Options::default() };
    let tree = usvg::Tree::from_str(&svg, &options).map_err(|e| draw(&e))?;
    let mut pixmap = tiny_skia::Pixmap::new(SIZE.0, SIZE.1).expect("non-zero size");
    resvg::render(&tree, tiny_skia::Transform::default(), &mut pixmap.as_mut());
    pixmap.save_png(&path).map_err(|e| PlotError::Write { file: file.clone(), message: e.to_string() })?;
    Ok(path)
}
