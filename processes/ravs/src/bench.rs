//! `ravs bench vision`: per-stage and total frame times of the CPU pipeline.

use crate::detectors::detector_parser;
use crate::load::load_image;
use crate::stats::{MicroStat, micro, percentiles};
use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;
use vision::Preset;
use vision::{EdgeDetector, Frame, GreyView};

/// Benchmark subcommands.
#[derive(Subcommand)]
pub enum BenchCommand {
    /// Shared-memory latency (ravs, raw iceoryx2, Unix socket) and camera-to-features stages.
    Ipc(crate::bench_ipc::IpcArgs),
    /// A GenICam camera through ravs-camera and ravs-vision: frames lost, arrival-to-features
    /// latency, the camera process's CPU per frame.
    Camera(crate::bench_camera::CameraBenchArgs),
    /// Time the vision pipeline per stage at one or more frame sizes.
    Vision(VisionArgs),
    /// Time one control cycle's kinematics: Jacobian, damped least squares, joint limits.
    Kinematics(KinematicsArgs),
    /// The real 1 kHz EtherCAT cycle against the bus: wake-up latency, round trip, compute.
    Cycle(crate::bench_cycle::CycleArgs),
    /// Vision fps, camera-to-features latency and cycle wake-up with the HMI in use (page
    /// open, metrics scraped) against the same without, in alternating rounds.
    Hmi(crate::bench_hmi::HmiBenchArgs),
}

/// Arguments of `ravs bench kinematics`.
#[derive(Args)]
pub struct KinematicsArgs {
    /// Cycles to time.
    #[arg(long, default_value_t = 100_000)]
    pub cycles: usize,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// One vision frame's servo work on four points: correspondence of 20 corners (4 of the target,
/// 16 outliers), the target-motion filter and the control law with its feedforward.
struct ServoLaw {
    task: servo::Task,
    matcher: servo::Correspondence,
    motion: servo::TargetMotion,
    corners: Vec<nalgebra::Point2<f64>>,
    matched: Vec<nalgebra::Point2<f64>>,
    current: Vec<servo::PointFeature>,
    errors: Vec<nalgebra::Vector2<f64>>,
}

impl ServoLaw {
    fn new() -> Result<Self> {
        use nalgebra::Point2;
        let camera = servo::PinholeCamera::ideal(800.0, 800.0, 319.5, 239.5)?;
        let square = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
            .map(|(x, y)| Point2::new(319.5 + 100.0 * x, 239.5 + 100.0 * y));
        let desired = square.iter().map(|p| servo::PointFeature { n: camera.normalise(*p), z: 0.5 }).collect();
        let task = servo::Task::new(
            desired,
            servo::Gain::Adaptive { at_zero: 4.0, at_infinity: 1.0, slope_at_zero: 30.0 },
            servo::InteractionAt::Mean,
            servo::DepthMode::Current,
        )?;
        let mut matcher = servo::Correspondence::new(4, 20.0, 64);
        matcher.acquire(&square);
        let mut corners: Vec<Point2<f64>> = square.to_vec();
        corners.extend((0..16).map(|i| Point2::new(40.0 * i as f64, 470.0 - 7.0 * i as f64)));
        Ok(Self {
            task,
            matcher,
            motion: servo::TargetMotion::new(4, servo::MotionNoise::default()),
            corners,
            matched: vec![Point2::origin(); 4],
            current: vec![servo::PointFeature { n: Point2::origin(), z: 0.5 }; 4],
            errors: vec![nalgebra::Vector2::zeros(); 4],
        })
    }

    /// The twist for frame `k`: the target drifts by a tenth of a pixel a frame.
    fn step(&mut self, k: usize) -> servo::Twist {
        let drift = nalgebra::Vector2::new(0.1, 0.05) * ((k / 9) % 100) as f64;
        for (c, s) in self.corners[..4].iter_mut().zip([(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]) {
            *c = nalgebra::Point2::new(319.5 + 100.0 * s.0, 239.5 + 100.0 * s.1) + drift;
        }
        if self.matcher.update(&self.corners, &mut self.matched) != servo::MatchState::Matched {
            self.matcher.acquire(&self.corners[..4]);
            return servo::Twist::zeros();
        }
        for ((c, e), (m, d)) in
            self.current.iter_mut().zip(self.errors.iter_mut()).zip(self.matched.iter().zip(self.task.desired()))
        {
            c.n = nalgebra::Point2::new((m.x - 319.5) / 800.0, (m.y - 239.5) / 800.0);
            *e = c.n - d.n;
        }
        self.motion.update(&self.errors, &[nalgebra::Vector2::zeros(); 4], 1.0 / 110.0);
        self.task.compute_with_feedforward(&self.current, Some(self.motion.rate())).map(|o| o.twist).unwrap_or_default()
    }
}

fn kinematics_bench(a: KinematicsArgs) -> Result<ExitCode> {
    use kinematics::dls::solve_at;
    use kinematics::{DlsParams, Joints, Limiter, Twist, kr16};
    use std::time::Instant;
    if a.cycles == 0 {
        bail!("--cycles 0: need at least one cycle");
    }
    let chain = kr16::chain();
    let limiter = Limiter::new(*chain.limits(), 0.001)?;
    let params = DlsParams::default();
    let mut q = Joints::new(0.1, -1.3, 1.5, 0.2, 0.6, 0.0);
    let mut prev = Joints::zeros();
    let (mut jac, mut dls, mut lim, mut total) = (
        Vec::with_capacity(a.cycles),
        Vec::with_capacity(a.cycles),
        Vec::with_capacity(a.cycles),
        Vec::with_capacity(a.cycles),
    );
    let mut law = ServoLaw::new()?;
    let mut servo = Vec::with_capacity(a.cycles / 9 + 1);
    for k in 0..a.cycles {
        // The servo law runs once per vision frame (110 Hz: every ninth cycle or so).
        if k % 9 == 0 {
            let t0 = Instant::now();
            std::hint::black_box(law.step(k));
            servo.push(t0.elapsed());
        }
        // A slowly turning camera twist, so the arm wanders through its workspace.
        let t = k as f64 * 1e-3;
        let twist = Twist::new(0.05 * t.sin(), 0.04 * t.cos(), 0.02, 0.1 * (0.3 * t).sin(), 0.05, -0.08 * t.cos());
        let t0 = Instant::now();
        let j = std::hint::black_box(chain.jacobian(&q));
        let t1 = Instant::now();
        let s = solve_at(&chain, &q, &twist, &params);
        let t2 = Instant::now();
        let (qd, _) = limiter.limit(&q, &prev, &s.qd);
        let t3 = Instant::now();
        std::hint::black_box(j);
        jac.push(t1 - t0);
        dls.push(t2 - t1);
        lim.push(t3 - t2);
        total.push(t3 - t0);
        q += qd * 0.001;
        prev = qd;
    }
    let rows = [
        ("jacobian", micro(jac)),
        ("dls", micro(dls)),
        ("limits", micro(lim)),
        ("total", micro(total)),
        ("servo_law", micro(servo)),
    ];
    if a.json {
        let map: BTreeMap<&str, &MicroStat> = rows.iter().map(|(k, v)| (*k, v)).collect();
        println!("{}", serde_json::to_string_pretty(&serde_json::json!({"cycles": a.cycles, "stages": map}))?);
    } else {
        println!("{:<10} {:>10} {:>10} {:>10}", "part", "median µs", "p99 µs", "max µs");
        for (name, s) in &rows {
            println!("{:<10} {:>10.2} {:>10.2} {:>10.2}", name, s.median_us, s.p99_us, s.max_us);
        }
        println!("({} cycles; the 1 ms cycle's budget is 1000 µs)", a.cycles);
    }
    Ok(ExitCode::SUCCESS)
}

/// Arguments of `ravs bench vision`.
#[derive(Args)]
pub struct VisionArgs {
    /// Frame size WxH; repeat for several (default: 256x256 512x512 1024x960 4096x2160).
    #[arg(long = "size", value_parser = crate::args::parse_size)]
    pub sizes: Vec<(usize, usize)>,
    /// Worker threads (0: one per core).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Image to resize to each size, as grey (default: a synthetic scene).
    #[arg(long)]
    pub image: Option<PathBuf>,
    /// Timed frames per size.
    #[arg(long, default_value_t = 30)]
    pub frames: usize,
    /// Which detector.
    #[arg(long, value_parser = detector_parser(), default_value = "bfs-canny")]
    pub detector: Preset,
    /// Where the pipeline runs: auto, gpu (any adapter) or cpu.
    #[arg(long, value_parser = crate::detectors::device_parser(), default_value = "cpu")]
    pub device: vision_gpu::DeviceChoice,
    /// Compare every size's output with the CPU path's (edge map, thresholds, corners, bit
    /// for bit); fail on a difference.
    #[arg(long)]
    pub check: bool,
    /// Skip tracing edge chains (host work on the GPU path): the frame time is then upload,
    /// dispatches, readback and corner ranking.
    #[arg(long)]
    pub no_chains: bool,
    /// Skip Harris corners: the frame time is then the edges alone, like for like with an
    /// edge detector such as OpenCV's Canny.
    #[arg(long)]
    pub no_corners: bool,
    /// Widest CPU kernels to run: portable, avx2 or avx-512 (default: the CPU's widest).
    #[arg(long)]
    pub simd: Option<vision::SimdLevel>,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// Median and 99th percentile of one measurement.
#[derive(Serialize, Clone, Copy)]
pub struct Stat {
    /// Median in milliseconds.
    pub median_ms: f64,
    /// 99th percentile (nearest rank) in milliseconds.
    pub p99_ms: f64,
}

/// Results at one size.
#[derive(Serialize)]
pub struct SizeResult {
    /// "WxH".
    pub size: String,
    /// The device: "cpu" or the GPU adapter.
    pub device: String,
    /// Whether the output equalled the CPU path's (with --check).
    pub equal: Option<bool>,
    /// Worker threads used (0 on the GPU).
    pub threads: usize,
    /// The CPU kernels that ran: "avx-512", "avx2" or "portable" (chosen at run time).
    pub simd: &'static str,
    /// Edge pixels of the frame (how detailed it is).
    pub edge_pixels: usize,
    /// Corners of the frame (0 with --no-corners).
    pub corners: usize,
    /// Per-stage statistics (on the GPU: device time from timestamp queries, where the
    /// adapter has them; thresholds and chains are host time).
    pub stages: BTreeMap<String, Stat>,
    /// Whole-frame statistics.
    pub total: Stat,
}

fn stat(v: Vec<Duration>) -> Stat {
    let [median, p99, _] = percentiles(v).map(|d| d.as_secs_f64() * 1e3);
    Stat { median_ms: median, p99_ms: p99 }
}

/// A deterministic grey test scene: shaded rectangles, a disc and a chequer patch, mild noise.
pub fn synthetic_scene(w: usize, h: usize) -> Vec<u8> {
    let mut rng = 0x2545f4914f6cdd1du64;
    let mut img = vec![0u8; w * h];
    for y in 0..h {
        for x in 0..w {
            let (fx, fy) = (x as f64 / w as f64, y as f64 / h as f64);
            let mut v = 60.0 + 80.0 * fx;
            if (0.1..0.45).contains(&fx) && (0.15..0.6).contains(&fy) {
                v = 200.0 - 40.0 * fy;
            }
            if (fx - 0.7).powi(2) + (fy - 0.35).powi(2) < 0.03 {
                v = 30.0;
            }
            if (0.55..0.9).contains(&fx) && (0.65..0.9).contains(&fy) && ((x / 16 + y / 16) % 2 == 0) {
                v = 230.0;
            }
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            img[y * w + x] = (v + (rng % 9) as f64 - 4.0).clamp(0.0, 255.0) as u8;
        }
    }
    img
}

/// Runs a benchmark.
pub fn run(c: BenchCommand) -> Result<ExitCode> {
    match c {
        BenchCommand::Vision(a) => vision_bench(a),
        BenchCommand::Kinematics(a) => kinematics_bench(a),
        BenchCommand::Ipc(a) => crate::bench_ipc::run(a),
        BenchCommand::Camera(a) => crate::bench_camera::run(a),
        BenchCommand::Cycle(a) => crate::bench_cycle::run(a),
        BenchCommand::Hmi(a) => crate::bench_hmi::run(a),
    }
}

fn vision_bench(a: VisionArgs) -> Result<ExitCode> {
    if a.frames == 0 {
        bail!("--frames 0: need at least one timed frame");
    }
    if let Some(level) = a.simd {
        vision::cap_simd(level);
    }
    let sizes =
        if a.sizes.is_empty() { vec![(256, 256), (512, 512), (1024, 960), (4096, 2160)] } else { a.sizes.clone() };
    let source = a.image.as_ref().map(|p| load_image(p).map(|i| (p, i))).transpose()?;
    // Grey frames: the colour gradient is CPU-only, and grey is what the camera sends.
    let mut params = vision::DetectorParams { chains: !a.no_chains, ..a.detector.params() };
    if a.no_corners {
        params.corners.max_corners = 0;
    }
    let mut det = vision_gpu::Detector::new(params, a.threads, a.device)?;
    let device = det.device();
    let mut cpu = a.check.then(|| EdgeDetector::new(params, a.threads)).transpose()?;
    let threads = if det.on_gpu() { 0 } else { det.threads() };
    let mut results = Vec::new();
    for (w, h) in sizes {
        let pixels = match &source {
            Some((p, img)) => {
                tracing::debug!(image = %p.display(), w, h, "resized");
                crate::load::grey_resized(img, w, h)
            }
            None => synthetic_scene(w, h),
        };
        let view = GreyView::new(&pixels, w, h, w).with_context(|| format!("--size {w}x{h}"))?;
        let warmup = 3.min(a.frames);
        let mut totals = Vec::with_capacity(a.frames);
        let mut per_stage: BTreeMap<&'static str, Vec<Duration>> = BTreeMap::new();
        let (mut edge_pixels, mut corners) = (0, 0);
        for i in 0..warmup + a.frames {
            let f = det.detect(Frame::Grey(view))?;
            if i + 1 == warmup + a.frames {
                // Counted on the last frame, after its times were taken.
                edge_pixels = f.edges.as_slice().iter().filter(|v| **v != 0).count();
                corners = f.corners.len();
            }
            if i < warmup {
                continue;
            }
            totals.push(f.times.total);
            for (name, d) in f.times.stages() {
                per_stage.entry(name).or_default().push(d);
            }
        }
        if let (_, _, failed @ 1..) = det.counts() {
            bail!(
                "{failed} frames failed on the GPU ({}); the timings would mix devices",
                det.last_error().unwrap_or("?")
            );
        }
        let equal = if let Some(cpu) = &mut cpu {
            let g = det.detect(Frame::Grey(view))?;
            let (edges, corners, th) = (g.edges.as_slice().to_vec(), g.corners.to_vec(), g.thresholds);
            let c = cpu.detect(Frame::Grey(view))?;
            let differ = edges.iter().zip(c.edges.as_slice()).filter(|(a, b)| a != b).count();
            let same_corners = corners.len() == c.corners.len()
                && corners.iter().zip(c.corners).all(|(a, b)| (a.x - b.x).abs() <= 1e-3 && (a.y - b.y).abs() <= 1e-3);
            if differ > 0 || !same_corners || th != c.thresholds {
                bail!(
                    "{w}x{h}: {device} differs from the CPU path: {differ} edge pixels, corners {} vs {}, thresholds {th:?} vs {:?}",
                    corners.len(),
                    c.corners.len(),
                    c.thresholds
                );
            }
            Some(true)
        } else {
            None
        };
        results.push(SizeResult {
            size: format!("{w}x{h}"),
            device: device.clone(),
            equal,
            threads,
            simd: vision::simd_level().as_str(),
            edge_pixels,
            corners,
            stages: per_stage.into_iter().map(|(k, v)| (k.to_string(), stat(v))).collect(),
            total: stat(totals),
        });
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&results)?);
    } else {
        print_table(&results);
    }
    Ok(ExitCode::SUCCESS)
}

fn print_table(results: &[SizeResult]) {
    let Some(first) = results.first() else { return };
    let names: Vec<&String> = first.stages.keys().collect();
    print!("{:<10} {:>3}", "size", "thr");
    for n in &names {
        print!(" {:>10}", n);
    }
    println!(" {:>10} {:>10} {:>10}", "total", "total p99", "edge px");
    for r in results {
        print!("{:<10} {:>3}", r.size, r.threads);
        for n in &names {
            print!(" {:>10.3}", r.stages[*n].median_ms);
        }
        println!(" {:>10.3} {:>10.3} {:>10}", r.total.median_ms, r.total.p99_ms, r.edge_pixels);
    }
    println!(
        "(median milliseconds per frame; p99 = 99th percentile; device: {}; CPU kernels: {})",
        first.device, first.simd
    );
}
