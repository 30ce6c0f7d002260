//! Smoothing, gradients and non-maximum suppression of a grey frame in one pass per band of
//! rows.
//!
//! Run one after the other, the three stages wrote a smoothed plane and read it back, then
//! read the magnitude and sector planes back again: at 4096x2160 that traffic, not the
//! arithmetic, set their pace. Here each band streams its rows through small rings that stay in
//! cache: a smoothed row is made, the gradient row above it follows, then the suppressed row
//! above that. The results are those of the stages one by one, bit for bit.

use crate::bands::{Bands, clamp_row};
use crate::gaussian::{BlurScratch, GROUP, GaussianKernel, RowSink, blur_rows};
use crate::gradient::{GradientOperator, GradientScratch, Gradients, Norm, Sector, for_each_band, gradient_row};
use crate::image::{GreyView, Plane};
use crate::nms::suppress_row;
use crate::otsu::Histogram;
use crate::segments::{SEGMENT, segment_maxima};
use rayon::prelude::*;
use std::time::{Duration, Instant};

/// Smoothed rows kept: the [`GROUP`] rows being written and the two before them, which the
/// next gradient row still reads.
const RING: usize = GROUP + 2;

/// The gradient row just outside a band at either end, which its edge rows' suppression
/// reads.
#[derive(Default)]
struct EdgeRow {
    gx: Vec<i16>,
    gy: Vec<i16>,
    mag: Vec<u16>,
    dir: Vec<Sector>,
}

/// Per-band scratch of the fused pass, and what the band measured.
pub(crate) struct FusedScratch {
    blur: BlurScratch,
    ring: Vec<u16>,
    sobel: GradientScratch,
    above: EdgeRow,
    below: EdgeRow,
    /// Histogram of the band's smoothed values (grey-level Otsu only).
    pub grey: Histogram,
    /// Histogram of the band's surviving magnitudes.
    pub survivors: Histogram,
    /// Time the band spent in each stage.
    pub time: StageSplit,
}

impl Default for FusedScratch {
    fn default() -> Self {
        Self {
            blur: BlurScratch::default(),
            ring: Vec::new(),
            sobel: GradientScratch::default(),
            above: EdgeRow::default(),
            below: EdgeRow::default(),
            // One bin per grey level: smoothed values are in 1/16 grey level.
            grey: Histogram::new(crate::SUBLEVELS.trailing_zeros()),
            survivors: Histogram::default(),
            time: StageSplit::default(),
        }
    }
}

/// Time one band of the fused pass spent in each stage.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct StageSplit {
    /// Smoothing.
    pub blur: Duration,
    /// Gradients.
    pub gradient: Duration,
    /// Suppression and its histogram.
    pub nms: Duration,
}

/// One band's outputs: its rows of the four gradient planes and of the suppressed plane.
struct BandOut<'a> {
    gx: &'a mut [i16],
    gy: &'a mut [i16],
    mag: &'a mut [u16],
    dir: &'a mut [Sector],
    nms: &'a mut [u16],
    segments: &'a mut [u16],
}

/// The fused pass's sink: each smoothed row lands in the ring; a gradient row is computed as
/// soon as the smoothed row below it is there, a suppressed row as soon as the gradient row
/// below it is.
struct Sink<'a> {
    ring: &'a mut [u16],
    w: usize,
    h: usize,
    band: std::ops::Range<usize>,
    out: BandOut<'a>,
    above: &'a mut EdgeRow,
    below: &'a mut EdgeRow,
    op: GradientOperator,
    norm: Norm,
    sobel: &'a mut GradientScratch,
    grey: Option<&'a mut Histogram>,
    survivors: &'a mut Histogram,
    gradient_time: Duration,
    nms_time: Duration,
}

impl Sink<'_> {
    /// Gradient row `y`: one of the band's, or the one just outside it.
    #[inline(always)]
    fn gradient(&mut self, y: usize) {
        let (h, w) = (self.h, self.w);
        let ring = &*self.ring;
        let smoothed = |y: usize| &ring[(y % RING) * w..][..w];
        let (a, b, c) = (smoothed(clamp_row(y as isize - 1, h)), smoothed(y), smoothed(clamp_row(y as isize + 1, h)));
        if self.band.contains(&y) {
            let o = (y - self.band.start) * w;
            let out = &mut self.out;
            let planes = (&mut out.gx[o..o + w], &mut out.gy[o..o + w], &mut out.mag[o..o + w], &mut out.dir[o..o + w]);
            gradient_row(a, b, c, self.op, self.norm, planes, self.sobel);
            let segs = w.div_ceil(SEGMENT);
            let so = (y - self.band.start) * segs;
            segment_maxima(&out.mag[o..o + w], &mut out.segments[so..so + segs]);
        } else {
            let e = if y < self.band.start { &mut *self.above } else { &mut *self.below };
            gradient_row(a, b, c, self.op, self.norm, (&mut e.gx, &mut e.gy, &mut e.mag, &mut e.dir), self.sobel);
        }
    }

    /// The magnitudes of gradient row `y` (computed already).
    fn mag(&self, y: usize) -> &[u16] {
        match y {
            _ if y < self.band.start => &self.above.mag,
            _ if y >= self.band.end => &self.below.mag,
            _ => &self.out.mag[(y - self.band.start) * self.w..][..self.w],
        }
    }

    /// Suppressed row `y` of the band, counted into the survivors' histogram.
    #[inline(always)]
    fn suppress(&mut self, y: usize) {
        let (w, o) = (self.w, (y - self.band.start) * self.w);
        let row = std::mem::take(&mut self.out.nms);
        let out = &mut row[o..o + w];
        if y == 0 || y + 1 == self.h {
            out.fill(0);
        } else {
            let dir = &self.out.dir[o..o + w];
            suppress_row(self.mag(y - 1), self.mag(y), self.mag(y + 1), dir, out);
            self.survivors.add_nonzero(out);
        }
        self.out.nms = row;
    }
}

impl RowSink for Sink<'_> {
    fn rows<const N: usize>(&mut self, y: usize) -> [&mut [u16]; N] {
        let w = self.w;
        self.ring
            .get_disjoint_mut(std::array::from_fn(|j| ((y + j) % RING) * w..((y + j) % RING + 1) * w))
            .expect("distinct ring slots")
    }

    #[inline(always)]
    fn filled(&mut self, y: usize, n: usize) {
        // The gradient rows this pass makes: the band's and one beyond it at each end.
        let wanted = self.band.start.saturating_sub(1)..(self.band.end + 1).min(self.h);
        for s in y..y + n {
            let t = Instant::now();
            if self.band.contains(&s)
                && let Some(grey) = self.grey.as_deref_mut()
            {
                for &v in &self.ring[(s % RING) * self.w..][..self.w] {
                    grey.add(v);
                }
            }
            // Smoothed row s completes gradient row s - 1, and the frame's last row itself.
            let mut done = [None; 2];
            if s >= 1 && wanted.contains(&(s - 1)) {
                self.gradient(s - 1);
                done[0] = Some(s - 1);
            }
            if s + 1 == self.h && wanted.contains(&s) {
                self.gradient(s);
                done[1] = Some(s);
            }
            let t2 = Instant::now();
            self.gradient_time += t2 - t;
            // Gradient row g completes suppressed row g - 1, and the frame's last row itself.
            for g in done.into_iter().flatten() {
                if g >= 1 && self.band.contains(&(g - 1)) {
                    self.suppress(g - 1);
                }
                if g + 1 == self.h && self.band.contains(&g) {
                    self.suppress(g);
                }
            }
            self.nms_time += t2.elapsed();
        }
    }
}

/// Smooths the grey frame `src`, computes all gradient planes, the suppressed magnitudes
/// `nms` and the magnitudes' segment maxima (for the corner bounds), in one pass per band of
/// rows (see the module). Each band's scratch gets the
/// histogram of its survivors, with `grey_hist` that of its smoothed values (for the
/// grey-level Otsu), and the time it spent in each stage.
#[allow(clippy::too_many_arguments)]
pub(crate) fn smooth_gradients_suppress_into(
    src: &GreyView<'_>,
    k: &GaussianKernel,
    op: GradientOperator,
    norm: Norm,
    grey_hist: bool,
    bands: &Bands,
    scratch: &mut [FusedScratch],
    g: &mut Gradients,
    nms: &mut Plane<u16>,
    segments: &mut Plane<u16>,
) {
    let (w, h) = (src.width(), src.height());
    nms.resize(w, h);
    let segs = w.div_ceil(SEGMENT);
    segments.resize(segs, h);
    let extra = nms
        .as_mut_slice()
        .par_chunks_mut(bands.rows * w)
        .zip(segments.as_mut_slice().par_chunks_mut(bands.rows * segs))
        .zip(scratch[..bands.count].par_iter_mut());
    for_each_band(g, w, h, bands, extra, |rows, (gx, gy, mag, dir), ((nms, segments), sc)| {
        let t = Instant::now();
        sc.ring.resize(RING * w, 0);
        for e in [&mut sc.above, &mut sc.below] {
            e.gx.resize(w, 0);
            e.gy.resize(w, 0);
            e.mag.resize(w, 0);
            e.dir.resize(w, 0);
        }
        sc.grey.clear();
        sc.survivors.clear();
        let FusedScratch { blur, ring, sobel, above, below, grey, survivors, time } = sc;
        let mut sink = Sink {
            ring,
            w,
            h,
            band: rows.clone(),
            out: BandOut { gx, gy, mag, dir, nms, segments },
            above,
            below,
            op,
            norm,
            sobel,
            grey: grey_hist.then_some(grey),
            survivors,
            gradient_time: Duration::ZERO,
            nms_time: Duration::ZERO,
        };
        // Two smoothed rows beyond the band at each end (where the frame has them): the
        // gradient row beyond it needs its neighbours.
        let span = rows.start.saturating_sub(2)..(rows.end + 2).min(h);
        #[cfg(target_arch = "x86_64")]
        if crate::avx2() {
            // SAFETY: the CPU has the features `crate::avx2` checks (at run time).
            unsafe { blur_rows_avx2(src, k, span, blur, &mut sink) };
        } else {
            blur_rows(src, k, span, blur, &mut sink);
        }
        #[cfg(not(target_arch = "x86_64"))]
        blur_rows(src, k, span, blur, &mut sink);
        let (gradient, nms) = (sink.gradient_time, sink.nms_time);
        *time = StageSplit { blur: t.elapsed().saturating_sub(gradient + nms), gradient, nms };
    });
}
simd_form!(avx2,
    /// The band's smoothing, gradient and suppression ([`blur_rows`] into the [`Sink`]) with
    /// AVX2 enabled, so that the row work between the kernels vectorises 32 bytes wide.
    fn blur_rows_avx2(
        src: &GreyView<'_>,
        k: &GaussianKernel,
        rows: std::ops::Range<usize>,
        s: &mut crate::gaussian::BlurScratch,
        sink: &mut Sink<'_>,
    ) = blur_rows
);
