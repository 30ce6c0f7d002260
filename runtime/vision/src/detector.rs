//! The reusable edge and corner detector with its preallocated workspace.

use crate::bands::Bands;
use crate::chains::{BandTracer, Chain, EdgePoint};
use crate::colour::{ChannelWeights, Colour, rgb_to_grey, rgb_to_lab, split_channels};
use crate::error::{VisionError, invalid};
use crate::fused::{FusedScratch, smooth_gradients_suppress_into};
use crate::gaussian::{BlurScratch, GaussianKernel, gaussian_blur_into};
use crate::gradient::{GradientOperator, GradientScratch, Gradients, Norm, colour_gradients_into};
use crate::harris::{Candidate, Corner, CornerParams, CornerScratch, Response, corners_into, warm_scratch, window};
use crate::hysteresis::{EdgeList, drop_small_components, hysteresis_into};
use crate::image::{Frame, GreyView, Plane, RgbView};
use crate::nms::suppress_into;
use crate::otsu::{BIN_SHIFT, Histogram};
use crate::pyramid::{EdgeSupport, Pyramid};
use crate::thresholds::{ThresholdInputs, ThresholdMode, Thresholds, choose};
use rayon::prelude::*;
use std::time::{Duration, Instant};

/// Everything that configures a detector.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DetectorParams {
    /// σ of the Gaussian smoothing, in pixels.
    pub sigma: f32,
    /// Edge-strength operator.
    pub operator: GradientOperator,
    /// Magnitude norm (Sobel only; Kirsch has its own).
    pub norm: Norm,
    /// How hysteresis thresholds are chosen.
    pub thresholds: ThresholdMode,
    /// Trace edge chains with sub-pixel points.
    pub chains: bool,
    /// What RGB frames' gradient is taken on: grey, or Di Zenzo's gradient of RGB or CIELAB
    /// (Sobel only; the grey-level Otsu variant always works on grey).
    pub colour: Colour,
    /// Drop 8-connected edge components of fewer pixels than this (0 or 1: keep all).
    pub min_component: usize,
    /// Which suppressed edges hysteresis may take (EDPS: those its pyramid supports).
    pub support: EdgeSupport,
    /// Corner detection (`max_corners` 0 turns it off).
    pub corners: CornerParams,
}

impl Default for DetectorParams {
    fn default() -> Self {
        Self {
            sigma: 3.0,
            operator: GradientOperator::Sobel,
            norm: Norm::L2,
            thresholds: ThresholdMode::default(),
            chains: true,
            colour: Colour::default(),
            min_component: 0,
            support: EdgeSupport::All,
            corners: CornerParams::default(),
        }
    }
}

impl DetectorParams {
    /// Checks every parameter's range.
    pub fn validate(&self) -> Result<(), VisionError> {
        self.thresholds.validate()?;
        self.corners.validate()?;
        self.colour.validate()?;
        self.support.validate()?;
        if self.min_component > 1 << 20 {
            return Err(invalid("min_component", self.min_component, "at most 1048576 pixels"));
        }
        GaussianKernel::new(self.sigma).map(drop)
    }

    /// Whether RGB frames take Di Zenzo's colour gradient (else they are converted to grey).
    pub fn colour_gradient(&self) -> bool {
        self.channel_weights().is_some()
    }

    /// Di Zenzo's weights of the three planes, where RGB frames take the colour gradient.
    fn channel_weights(&self) -> Option<ChannelWeights> {
        let applies = self.operator == GradientOperator::Sobel && self.thresholds != ThresholdMode::Otsu3Grey;
        self.colour.weights().filter(|_| applies)
    }
}

/// Wall time of each stage of the last frame. On grey frames smoothing, gradients and
/// suppression are one pass (module `fused`): its wall time is split between the three as
/// the worker threads' own time in each was. The edges (hysteresis, then chains) and the
/// corners run at the same time (chain tracing is serial; the other threads detect corners
/// meanwhile), so their times overlap and the total is less than the sum of the stages.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageTimes {
    /// RGB to grey, channels or CIELAB (zero for grey input).
    pub grey: Duration,
    /// Gaussian smoothing.
    pub gaussian: Duration,
    /// Sobel/Kirsch gradients, magnitude, direction.
    pub gradient: Duration,
    /// Non-maximum suppression (with EDPS's pyramid support, which suppresses further).
    pub nms: Duration,
    /// Threshold selection.
    pub thresholds: Duration,
    /// BFS hysteresis.
    pub hysteresis: Duration,
    /// Chain tracing with sub-pixel points.
    pub chains: Duration,
    /// Harris response, peaks and refinement.
    pub corners: Duration,
    /// The whole frame.
    pub total: Duration,
}

impl StageTimes {
    /// Stage names and times in pipeline order (without the total).
    pub fn stages(&self) -> [(&'static str, Duration); 8] {
        [
            ("grey", self.grey),
            ("gaussian", self.gaussian),
            ("gradient", self.gradient),
            ("nms", self.nms),
            ("thresholds", self.thresholds),
            ("hysteresis", self.hysteresis),
            ("chains", self.chains),
            ("corners", self.corners),
        ]
    }
}

/// What one frame produced; borrows the detector until the next frame.
pub struct Features<'a> {
    /// Binary edge map, 255 on edges.
    pub edges: &'a Plane<u8>,
    /// All chain points; each chain is a range of them.
    pub points: &'a [EdgePoint],
    /// Edge chains.
    pub chains: &'a [Chain],
    /// Corners, strongest first.
    pub corners: &'a [Corner],
    /// Magnitudes that survived non-maximum suppression (0 elsewhere), in 1/16 Sobel units,
    /// where the detector keeps them on the host (the GPU path does not read them back).
    pub suppressed: Option<&'a Plane<u16>>,
    /// The thresholds applied.
    pub thresholds: Thresholds,
    /// Per-stage wall time.
    pub times: StageTimes,
}

impl Features<'_> {
    /// The points of chain `c`.
    pub fn chain_points(&self, c: &Chain) -> &[EdgePoint] {
        &self.points[c.start as usize..(c.start + c.len) as usize]
    }
}

#[derive(Default)]
struct Workspace {
    size: (usize, usize),
    bands: Option<Bands>,
    grey: Plane<u8>,
    fused: Vec<FusedScratch>,
    channels: [Plane<u8>; 3],
    smooth_rgb: [Plane<u16>; 3],
    colour: Vec<[GradientScratch; 3]>,
    grad: Gradients,
    nms: Plane<u16>,
    segments: Plane<u16>,
    edges: Plane<u8>,
    resp: Response,
    edge_list: EdgeList,
    points: Vec<EdgePoint>,
    chains: Vec<Chain>,
    tracer: BandTracer,
    corners: Vec<Corner>,
    merged: Vec<Candidate>,
    blur: Vec<BlurScratch>,
    corner: Vec<CornerScratch>,
    band_hists: Vec<Histogram>,
    all: Histogram,
    survivors: Histogram,
    grey_total: Histogram,
    pyramid: Pyramid,
}

/// BFS-Canny edges and Harris corners, reusable across frames: make one per stream of frames,
/// size it once with [`EdgeDetector::prepare`], and every later frame of that size allocates
/// nothing.
///
/// ```
/// use vision::{DetectorParams, EdgeDetector, Frame, GreyView};
/// // A dark square on a light ground.
/// let (w, h) = (160, 120);
/// let px: Vec<u8> = (0..w * h).map(|i| if (40..120).contains(&(i % w)) && (30..90).contains(&(i / w)) { 40 } else { 200 }).collect();
/// let mut detector = EdgeDetector::new(DetectorParams::default(), 1).unwrap();
/// detector.prepare(w, h);
/// let f = detector.detect(Frame::Grey(GreyView::new(&px, w, h, w).unwrap())).unwrap();
/// // Chains of sub-pixel points round the square's 280 px perimeter.
/// assert!(!f.chains.is_empty() && (250..320).contains(&f.points.len()), "{} points", f.points.len());
/// // Its four corners are the strongest: near the square's, a little inside them (the peak of
/// // Harris's response lies within a blurred corner, by about σ).
/// for (x, y) in [(39.5, 29.5), (119.5, 29.5), (119.5, 89.5), (39.5, 89.5)] {
///     let near = |c: &&vision::Corner| (c.x - x).abs() < 5.0 && (c.y - y).abs() < 5.0;
///     assert!(f.corners[..4].iter().any(|c| near(&c)), "({x}, {y}): {:?}", &f.corners[..4]);
/// }
/// ```
pub struct EdgeDetector {
    params: DetectorParams,
    /// Skip tiles of the image that provably hold no corner (the corners are the same either
    /// way; off only in the test that proves it).
    prune_tiles: bool,
    kernel: GaussianKernel,
    window: Vec<f32>,
    pool: rayon::ThreadPool,
    threads: usize,
    ws: Workspace,
}

impl EdgeDetector {
    /// A detector running on `threads` worker threads (0: one per core).
    pub fn new(params: DetectorParams, threads: usize) -> Result<Self, VisionError> {
        params.validate()?;
        if threads > 1024 {
            return Err(invalid("threads", threads, "0 (one per core) to 1024"));
        }
        let kernel = GaussianKernel::new(params.sigma)?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("ravs-vision-{i}"))
            .build()
            .map_err(|e| VisionError::ThreadPool { threads, reason: e.to_string() })?;
        let threads = pool.current_num_threads();
        Ok(Self {
            window: window(params.corners.window_sigma),
            params,
            prune_tiles: true,
            kernel,
            pool,
            threads,
            ws: Workspace::default(),
        })
    }

    /// The parameters this detector was built with.
    pub fn params(&self) -> &DetectorParams {
        &self.params
    }

    /// Number of worker threads.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Runs `f` on this detector's worker threads, where the parallel work inside it runs (the
    /// GPU path traces its chains there).
    pub fn install<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        self.pool.install(f)
    }

    /// Sizes every buffer for `width` x `height` frames; `detect` does this on a size change.
    pub fn prepare(&mut self, width: usize, height: usize) {
        let ws = &mut self.ws;
        if ws.size == (width, height) && ws.bands.is_some() {
            return;
        }
        let bands = Bands::new(height, self.threads, 4);
        ws.size = (width, height);
        ws.bands = Some(bands);
        ws.grey.resize(width, height);
        ws.nms.resize(width, height);
        ws.edges.resize(width, height);
        ws.edge_list.fit(width, height, &bands);
        let n = width * height;
        ws.points.reserve(n / 8);
        ws.chains.reserve(n / 32);
        ws.blur.resize_with(bands.count, BlurScratch::default);
        ws.fused.resize_with(bands.count, FusedScratch::default);
        ws.colour.resize_with(bands.count, Default::default);
        ws.corner.resize_with(bands.count, CornerScratch::default);
        ws.band_hists.resize_with(bands.count, || Histogram::new(BIN_SHIFT));
        ws.grey_total = Histogram::new(crate::SUBLEVELS.trailing_zeros());
        let taps = self.window.len();
        self.pool.broadcast(|_| warm_scratch(taps));
        let mc = self.params.corners.max_corners;
        ws.corners.reserve(mc);
        ws.merged.reserve(mc * bands.count);
    }

    /// Runs the whole pipeline on one frame.
    pub fn detect(&mut self, frame: Frame<'_>) -> Result<Features<'_>, VisionError> {
        let (w, h) = frame.size();
        self.prepare(w, h);
        let t0 = Instant::now();
        let mut times = StageTimes::default();
        let params = self.params;
        let (kernel, win, prune_tiles) = (&self.kernel, &self.window, self.prune_tiles);
        let ws = &mut self.ws;
        let bands = ws.bands.expect("prepared");
        let thresholds = self.pool.install(|| {
            let colour = match (frame, params.channel_weights()) {
                (Frame::Rgb(v), Some(cw)) => Some((v, cw)),
                _ => None,
            };
            let mut laps = Laps::start("grey");
            match colour {
                Some((v, cw)) => colour_front(ws, &params, kernel, &bands, v, cw, &mut times, &mut laps)?,
                None => grey_front(ws, &params, kernel, &bands, frame, &mut times, &mut laps)?,
            }
            if let EdgeSupport::Pyramid { levels } = params.support {
                let mut t = Duration::ZERO;
                laps.lap(&mut t, Some("pyramid"));
                ws.pyramid.restrict(frame, levels, &mut ws.nms);
                laps.lap(&mut t, Some("thresholds"));
                times.nms += t;
            }
            let th = choose(
                params.thresholds,
                ThresholdInputs { all: &ws.all, survivors: &ws.survivors, grey: &ws.grey_total },
            );
            laps.lap(&mut times.thresholds, None);
            // The fused grey pass made the magnitudes' segment maxima; the colour path did not.
            let fused = colour.is_none();
            // Sobel magnitudes bound the gradients Harris uses; Kirsch's do not.
            let exact_bounds = params.operator == GradientOperator::Sobel && prune_tiles;
            edges_and_corners(ws, &params, win, th, fused, exact_bounds, &bands, &mut times);
            Ok::<_, VisionError>(th)
        })?;
        times.total = t0.elapsed();
        tracing::debug!(
            width = w,
            height = h,
            edge_points = ws.points.len(),
            chains = ws.chains.len(),
            corners = ws.corners.len(),
            low = thresholds.low,
            high = thresholds.high,
            total_us = times.total.as_micros() as u64,
            "frame"
        );
        Ok(Features {
            edges: &ws.edges,
            points: &ws.points,
            chains: &ws.chains,
            corners: &ws.corners,
            suppressed: Some(&ws.nms),
            thresholds,
            times,
        })
    }
}

/// Histogram of a plane (bin width as `hists` have it), bands in parallel.
fn histogram_into(s: &Plane<u16>, bands: &Bands, hists: &mut [Histogram], total: &mut Histogram) {
    let w = s.width();
    s.as_slice().par_chunks(bands.rows * w).zip(hists[..bands.count].par_iter_mut()).for_each(|(rows, hist)| {
        hist.clear();
        for &v in rows {
            hist.add(v);
        }
    });
    total.set_sum(&hists[..bands.count]);
}

/// Stage laps: each one's wall time, and a trace span per stage (a few ns each when nobody
/// listens).
struct Laps {
    t: Instant,
    span: Option<tracing::span::EnteredSpan>,
}

impl Laps {
    fn start(first: &'static str) -> Self {
        Self { t: Instant::now(), span: Some(tracing::trace_span!("stage", name = first).entered()) }
    }

    /// Ends the running stage into `slot` and starts `next`.
    fn lap(&mut self, slot: &mut Duration, next: Option<&'static str>) {
        let now = Instant::now();
        *slot = now - self.t;
        self.t = now;
        self.span = None;
        self.span = next.map(|name| tracing::trace_span!("stage", name).entered());
    }
}

/// The colour front end: CIELAB or the RGB channels, each smoothed, Di Zenzo's gradient, the
/// histogram where the thresholds adapt, non-maximum suppression.
#[allow(clippy::too_many_arguments)]
fn colour_front(
    ws: &mut Workspace,
    params: &DetectorParams,
    kernel: &GaussianKernel,
    bands: &Bands,
    v: RgbView<'_>,
    cw: ChannelWeights,
    times: &mut StageTimes,
    laps: &mut Laps,
) -> Result<(), VisionError> {
    let (w, h) = (v.width(), v.height());
    match params.colour {
        Colour::Lab { .. } => rgb_to_lab(&v, &mut ws.channels),
        _ => split_channels(&v, &mut ws.channels),
    }
    laps.lap(&mut times.grey, Some("gaussian"));
    for (c, s) in ws.channels.iter().zip(ws.smooth_rgb.iter_mut()) {
        gaussian_blur_into(&GreyView::new(c.as_slice(), w, h, w)?, kernel, bands, &mut ws.blur, s);
    }
    laps.lap(&mut times.gaussian, Some("gradient"));
    let [r, g, b] = &ws.smooth_rgb;
    colour_gradients_into([r, g, b], cw, bands, &mut ws.colour, &mut ws.grad);
    if matches!(params.thresholds, ThresholdMode::Adaptive { .. }) {
        histogram_into(&ws.grad.mag, bands, &mut ws.band_hists, &mut ws.all);
    }
    laps.lap(&mut times.gradient, Some("nms"));
    suppress_into(&ws.grad, bands, &mut ws.band_hists, &mut ws.nms, &mut ws.survivors);
    laps.lap(&mut times.nms, Some("thresholds"));
    Ok(())
}

/// The grey front end: grey levels, then one fused pass of smoothing, gradient and
/// suppression (its wall time split between the three stages as the bands' own time was), the
/// survivors' (and grey levels') histograms, the magnitudes' where the thresholds adapt.
fn grey_front(
    ws: &mut Workspace,
    params: &DetectorParams,
    kernel: &GaussianKernel,
    bands: &Bands,
    frame: Frame<'_>,
    times: &mut StageTimes,
    laps: &mut Laps,
) -> Result<(), VisionError> {
    let (w, h) = frame.size();
    let grey = match frame {
        Frame::Grey(v) => v,
        Frame::Rgb(v) => {
            rgb_to_grey(&v, &mut ws.grey);
            GreyView::new(ws.grey.as_slice(), w, h, w)?
        }
    };
    laps.lap(&mut times.grey, Some("gaussian"));
    let grey_otsu = params.thresholds == ThresholdMode::Otsu3Grey;
    smooth_gradients_suppress_into(
        &grey,
        kernel,
        params.operator,
        params.norm,
        grey_otsu,
        bands,
        &mut ws.fused,
        &mut ws.grad,
        &mut ws.nms,
        &mut ws.segments,
    );
    let mut wall = Duration::ZERO;
    laps.lap(&mut wall, Some("gradient"));
    let fused = &ws.fused[..bands.count];
    let total = |part: fn(&FusedScratch) -> Duration| fused.iter().map(part).sum::<Duration>().as_secs_f64();
    let (blur, grad, nms) = (total(|s| s.time.blur), total(|s| s.time.gradient), total(|s| s.time.nms));
    let share = |part: f64| wall.mul_f64(part / (blur + grad + nms).max(1e-12));
    (times.gaussian, times.gradient) = (share(blur), share(grad));
    times.nms = wall.saturating_sub(times.gaussian + times.gradient);
    ws.survivors.set_sum_of(fused.iter().map(|s| &s.survivors));
    if grey_otsu {
        ws.grey_total.set_sum_of(fused.iter().map(|s| &s.grey));
    }
    if matches!(params.thresholds, ThresholdMode::Adaptive { .. }) {
        histogram_into(&ws.grad.mag, bands, &mut ws.band_hists, &mut ws.all);
    }
    let mut rest = Duration::ZERO;
    laps.lap(&mut rest, Some("thresholds"));
    times.gradient += rest;
    Ok(())
}

/// The edges (hysteresis, then chains) and the corners, side by side: they need nothing of
/// each other, so the other threads detect corners while chains are traced, which is serial
/// (each stage's time is its own wall time; they overlap). `fused`: the grey pass made the
/// magnitudes' segment maxima.
#[allow(clippy::too_many_arguments)]
fn edges_and_corners(
    ws: &mut Workspace,
    params: &DetectorParams,
    win: &[f32],
    th: Thresholds,
    fused: bool,
    exact_bounds: bool,
    bands: &Bands,
    times: &mut StageTimes,
) {
    let timed = |name: &'static str, stage: &mut dyn FnMut()| {
        let _span = tracing::trace_span!("stage", name).entered();
        let start = Instant::now();
        stage();
        start.elapsed()
    };
    let segments = fused.then_some(&ws.segments);
    let (nms, list, edges, grad, points, chains, tracer) =
        (&ws.nms, &mut ws.edge_list, &mut ws.edges, &ws.grad, &mut ws.points, &mut ws.chains, &mut ws.tracer);
    let (corner, resp, corners, merged) = (&mut ws.corner, &mut ws.resp, &mut ws.corners, &mut ws.merged);
    // Corners, the longer side, start at once on this thread; the edges wait for the other
    // thread to take them.
    (times.corners, (times.hysteresis, times.chains)) = rayon::join(
        || {
            timed("corners", &mut || {
                corners_into(grad, &params.corners, win, exact_bounds, segments, bands, corner, resp, corners, merged)
            })
        },
        || {
            let hysteresis = timed("hysteresis", &mut || {
                hysteresis_into(nms, th, segments, bands, list, edges);
                if params.min_component > 1 {
                    drop_small_components(edges, params.min_component, list.scratch());
                }
            });
            let chains = timed("chains", &mut || {
                if params.chains {
                    tracer.trace_gradients(edges, list.sorted(), grad, points, chains);
                } else {
                    points.clear();
                    chains.clear();
                }
            });
            (hysteresis, chains)
        },
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::harris::CornerResponse;
    use crate::image::GreyView;
    use ravs_tests::{Rng, scene};

    #[test]
    fn pruning_tiles_never_changes_the_corners() {
        let mut rng = Rng(21);
        let noise: Vec<u8> = (0..300 * 200).map(|_| 100 + rng.below(40) as u8).collect();
        let images = [(scene(640, 400, 3), 640, 400), (scene(1000, 700, 4), 1000, 700), (noise, 300, 200)];
        for (img, w, h) in &images {
            for response in [CornerResponse::Harris { k: 0.04 }, CornerResponse::ShiTomasi] {
                for quality in [0.0, 0.01, 0.2] {
                    let mut p = DetectorParams { sigma: 2.0, ..Default::default() };
                    p.corners.response = response;
                    p.corners.quality = quality;
                    let frame = Frame::Grey(GreyView::new(img, *w, *h, *w).unwrap());
                    let mut pruned = EdgeDetector::new(p, 2).unwrap();
                    let mut full = EdgeDetector::new(p, 2).unwrap();
                    full.prune_tiles = false;
                    // Twice: the second frame starts from the previous frame's best tile.
                    for _ in 0..2 {
                        let a = pruned.detect(frame).unwrap().corners.to_vec();
                        let b = full.detect(frame).unwrap().corners.to_vec();
                        assert!(!b.is_empty());
                        assert_eq!(a, b, "{w}x{h} {response:?} quality {quality}");
                    }
                }
            }
        }
    }

    #[test]
    fn the_previous_frames_cut_never_changes_the_corners() {
        let mut rng = Rng(77);
        let noise: Vec<u8> = (0..640 * 400).map(|_| 100 + rng.below(40) as u8).collect();
        let flat: Vec<u8> = (0..640 * 400).map(|i| 100 + ((i % 640) / 80) as u8 * 3).collect();
        // Frames whose weakest corners are far apart, in both orders: the cut a frame leaves
        // is too high for the next one, or too low.
        let frames = [scene(640, 400, 3), noise, scene(640, 400, 5), flat, scene(640, 400, 3)];
        for max_corners in [12, 60] {
            let mut p = DetectorParams { sigma: 2.0, ..Default::default() };
            p.corners.max_corners = max_corners;
            let mut stream = EdgeDetector::new(p, 2).unwrap();
            for (k, img) in frames.iter().chain(frames.iter().rev()).enumerate() {
                let frame = Frame::Grey(GreyView::new(img, 640, 400, 640).unwrap());
                let mut fresh = EdgeDetector::new(p, 2).unwrap();
                fresh.prune_tiles = false;
                let want = fresh.detect(frame).unwrap().corners.to_vec();
                assert_eq!(stream.detect(frame).unwrap().corners.to_vec(), want, "frame {k}, {max_corners} corners");
            }
        }
    }
}
