//! Harris and Shi-Tomasi corners on the smoothed Sobel gradients.
//!
//! The structure tensor (gx², gx·gy, gy²) is averaged with a separable Gaussian window in
//! square tiles, so no full-size tensor plane is ever written, and only where a corner can be:
//! a tile's response is bounded by its largest gradient, the tiles computed first give a lower
//! bound of the frame's strongest response, and tiles bounded below `quality` times that are
//! skipped. Corners are local maxima of the response in a square window above that fraction of
//! the strongest, best first, refined to sub-pixel by a quadratic fit of the response around
//! the maximum; the pass keeps each tile row's maximum, so the search reads only the rows that
//! reach the floor. The search takes the tiles strongest first, and once it holds `max_corners`
//! peaks their weakest becomes the floor. In a stream, the previous frame's weakest corner is
//! tried first as a further cut on the tiles and as the search's floor, and dropped where this
//! frame has fewer corners that strong; without one, the search tries the `max_corners`-th
//! strongest tile maximum as its floor first, checked alike. Every pixel's response is
//! computed by the same operations in the same order, whichever tile or thread computes it, so
//! results are identical with or without pruning.

use crate::SUBLEVELS;
use crate::bands::{BLOCK, Bands, clamp_row};
use crate::error::{VisionError, invalid};
use crate::gaussian::MAX_SIGMA;
use crate::gradient::Gradients;
use crate::image::Plane;
use crate::segments::{SEGMENT, segment_maxima};
use rayon::prelude::*;
use std::cmp::{Ordering, Reverse};
use std::collections::BinaryHeap;
use std::sync::atomic::{AtomicU32, Ordering as AtomicOrdering};

/// The corner measure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CornerResponse {
    /// det(M) - k·trace(M)².
    Harris {
        /// Harris's k.
        k: f32,
    },
    /// The smaller eigenvalue of M.
    ShiTomasi,
}

/// Corner detection parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CornerParams {
    /// Harris or Shi-Tomasi.
    pub response: CornerResponse,
    /// σ of the Gaussian window over the structure tensor (radius ceil(3σ)).
    pub window_sigma: f32,
    /// A corner is the maximum of the (2r+1)² window around it.
    pub nms_radius: usize,
    /// Keep responses above this fraction of the frame's strongest response.
    pub quality: f32,
    /// Keep at most this many corners, strongest first (0: no corner detection).
    pub max_corners: usize,
}

impl Default for CornerParams {
    fn default() -> Self {
        Self {
            response: CornerResponse::Harris { k: 0.04 },
            window_sigma: 1.0,
            nms_radius: 3,
            quality: 0.01,
            max_corners: 500,
        }
    }
}

impl CornerParams {
    /// Checks every parameter's range.
    pub fn validate(&self) -> Result<(), VisionError> {
        if let CornerResponse::Harris { k } = self.response
            && !(0.0..=0.25).contains(&k)
        {
            return Err(invalid("harris_k", k, "a number in [0, 0.25]"));
        }
        if !(self.window_sigma.is_finite() && self.window_sigma > 0.0 && self.window_sigma <= MAX_SIGMA) {
            return Err(invalid("window_sigma", self.window_sigma, "a number in (0, 10]"));
        }
        if !(1..=32).contains(&self.nms_radius) {
            return Err(invalid("nms_radius", self.nms_radius, "1..=32 pixels"));
        }
        if !(0.0..1.0).contains(&self.quality) {
            return Err(invalid("quality", self.quality, "a fraction in [0, 1)"));
        }
        if self.max_corners > 1 << 20 {
            return Err(invalid("max_corners", self.max_corners, "at most 1048576"));
        }
        Ok(())
    }
}

/// A corner at sub-pixel position (x, y) with its response.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Corner {
    /// Sub-pixel column.
    pub x: f32,
    /// Sub-pixel row.
    pub y: f32,
    /// Corner response at the pixel maximum.
    pub response: f32,
}

/// A corner candidate (a peak above the quality floor) before ranking. Ordered stronger first,
/// then in raster order, so results never depend on banding or on the device.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    /// Response at the peak.
    pub response: f32,
    /// Column of the peak.
    pub x: u16,
    /// Row of the peak.
    pub y: u16,
}

impl Eq for Candidate {}

impl Ord for Candidate {
    fn cmp(&self, o: &Self) -> Ordering {
        self.response.total_cmp(&o.response).then(o.y.cmp(&self.y)).then(o.x.cmp(&self.x))
    }
}

impl PartialOrd for Candidate {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

/// Normalised Gaussian window weights (f32, summing to 1 up to rounding), radius ceil(3σ).
pub fn window(sigma: f32) -> Vec<f32> {
    let r = (3.0 * sigma).ceil() as i32;
    let raw: Vec<f64> = (-r..=r).map(|x| (-(x * x) as f64 / (2.0 * sigma as f64 * sigma as f64)).exp()).collect();
    let total: f64 = raw.iter().sum();
    raw.iter().map(|w| (w / total) as f32).collect()
}

/// The corner response of the averaged tensor (a, b; b, c). Rust never contracts a product and
/// a sum into one fused multiply-add, so every operation rounds on its own; the GPU path keeps
/// its compilers from fusing them, and so computes the same bits.
#[inline]
fn response(a: f32, b: f32, c: f32, kind: CornerResponse) -> f32 {
    match kind {
        CornerResponse::Harris { k } => a * c - b * b - k * (a + c) * (a + c),
        CornerResponse::ShiTomasi => {
            let h = 0.5 * (a - c);
            0.5 * (a + c) - (h * h + b * b).sqrt()
        }
    }
}

/// Per-band corner candidates.
#[derive(Default)]
pub(crate) struct CornerScratch {
    heap: BinaryHeap<Reverse<Candidate>>,
}

/// Side of the square tiles the response is bounded, skipped and searched in.
const TILE: usize = 64;

/// Side of the square groups of 2x2 tiles the response is stored and computed in. A pass
/// filters the window's radius of rows and columns beyond its rectangle and pays a fixed cost
/// per row, so the due tiles of a group are computed in one pass (a detailed frame's corners
/// about 0.9x against a pass per tile), while the bounds keep a tile's finer grain (a pass
/// per 128-pixel tile cost a sparse frame's corners 1.1-1.8x).
const GROUP: usize = 2 * TILE;

/// Row maxima a group keeps: a row of each of its four tiles.
const ROWS_PER_GROUP: usize = 4 * TILE;

/// Where a tile of the response stands in a frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
enum TileState {
    /// Not computed: provably below the corner threshold (or not yet needed).
    #[default]
    Skipped,
    /// Due in the current pass.
    Due,
    /// Computed.
    Done,
}

/// The response plane, group by group (GROUP² values each, row-major inside), with what is
/// known of each tile: an upper bound of its response, whether it was computed, its maximum.
#[derive(Default)]
pub(crate) struct Response {
    values: Vec<f32>,
    /// Per group, what the current pass computed of it: the rectangle of tiles (columns
    /// tx0..tx1, rows ty0..ty1) and the maxima of its four tiles.
    passes: Vec<Option<(Rect, [f32; 4])>>,
    state: Vec<TileState>,
    bound: Vec<f32>,
    /// Segment maxima of the magnitude rows, where the caller has none.
    segments: Plane<u16>,
    /// Per tile row, the segment maxima over its rows and the window's reach.
    tile_rows: Vec<u16>,
    tile_max: Vec<f32>,
    /// Per group, the maximum of each row of its four tiles (`ROWS_PER_GROUP` values, tile by
    /// tile in raster order): the peak search skips a row below the floor without reading it.
    row_max: Vec<f32>,
    order: Vec<u32>,
    /// The computed tiles that reach the floor, strongest maximum first: the peak search's
    /// order.
    ranked: Vec<u32>,
    /// The tile that held the previous frame's maximum: computed first as a hint (the result
    /// never depends on it, only how soon the cut rises).
    hint: Option<usize>,
    /// The previous frame's weakest corner where it had `max_corners` of them: tried first as
    /// the cut (see [`corners_into`]; the result never depends on it).
    last_cut: Option<f32>,
    w: usize,
    h: usize,
    tiles_x: usize,
    groups_x: usize,
}

impl Response {
    fn resize(&mut self, w: usize, h: usize) {
        let (tx, ty) = (w.div_ceil(TILE), h.div_ceil(TILE));
        let n = tx * ty;
        let groups = w.div_ceil(GROUP) * h.div_ceil(GROUP);
        crate::image::grow(&mut self.values, groups * GROUP * GROUP, 0.0);
        self.row_max.resize(groups * ROWS_PER_GROUP, f32::MIN);
        self.passes.resize(groups, None);
        for v in [&mut self.bound, &mut self.tile_max] {
            v.resize(n, 0.0);
        }
        self.state.resize(n, TileState::Skipped);
        self.order.resize(n, 0);
        self.ranked.reserve(n.saturating_sub(self.ranked.len()));
        if (self.w, self.h) != (w, h) {
            (self.hint, self.last_cut) = (None, None);
        }
        (self.w, self.h, self.tiles_x, self.groups_x) = (w, h, tx, w.div_ceil(GROUP));
    }

    /// The tiles of tile `t`'s group (itself among them).
    fn group_tiles(&self, t: usize) -> impl Iterator<Item = usize> + use<> {
        let tiles_x = self.tiles_x;
        let group = t / tiles_x / 2 * self.groups_x + t % tiles_x / 2;
        tiles_of_group(group, self.groups_x, tiles_x, self.h.div_ceil(TILE)).map(move |(x, y)| y * tiles_x + x)
    }

    /// Where (x, y)'s value is stored.
    fn index(&self, x: usize, y: usize) -> usize {
        ((y / GROUP) * self.groups_x + x / GROUP) * GROUP * GROUP + (y % GROUP) * GROUP + x % GROUP
    }

    /// The response at (x, y); f32::MIN where its tile was not computed.
    fn at(&self, x: usize, y: usize) -> f32 {
        let t = (y / TILE) * self.tiles_x + x / TILE;
        if self.state[t] == TileState::Done { self.values[self.index(x, y)] } else { f32::MIN }
    }

    /// Where the maxima of tile `t`'s rows start in `row_max`.
    fn row_max_start(&self, t: usize) -> usize {
        let (tx, ty) = (t % self.tiles_x, t / self.tiles_x);
        ((ty / 2 * self.groups_x + tx / 2) * 4 + ty % 2 * 2 + tx % 2) * TILE
    }

    fn rect(&self, t: usize) -> Rect {
        let (x0, y0) = ((t % self.tiles_x) * TILE, (t / self.tiles_x) * TILE);
        (x0, (x0 + TILE).min(self.w), y0, (y0 + TILE).min(self.h))
    }
}

/// The tiles (column, row) of group `i` in a frame of `tiles_x` x `tiles_y` tiles, `groups_x`
/// groups a row: up to 2x2, fewer at the frame's right and bottom edges.
fn tiles_of_group(i: usize, groups_x: usize, tiles_x: usize, tiles_y: usize) -> impl Iterator<Item = (usize, usize)> {
    let (gx, gy) = (2 * (i % groups_x), 2 * (i / groups_x));
    (gy..(gy + 2).min(tiles_y)).flat_map(move |ty| (gx..(gx + 2).min(tiles_x)).map(move |tx| (tx, ty)))
}

/// Per-thread scratch of the tile computation: products of one source row and the
/// horizontally filtered rows of one tile.
#[derive(Default)]
struct TileScratch {
    products: Vec<f32>,
    rows: Vec<f32>,
}

/// Floats in a 64-byte cache line: the scratch's rows start on one, so that no vector load
/// of a whole line spans two.
const LINE: usize = 16;

impl TileScratch {
    /// Room for windows of `taps` taps (a line of slack each, to align them).
    fn fit(&mut self, taps: usize) {
        self.products.resize(3 * (GROUP + taps).next_multiple_of(LINE) + LINE, 0.0);
        self.rows.resize((GROUP + taps) * 3 * GROUP + LINE, 0.0);
    }

    /// The products and the filtered rows, each from its first line-aligned value on.
    fn lines(&mut self) -> (&mut [f32], &mut [f32]) {
        fn aligned(v: &mut [f32]) -> &mut [f32] {
            let off = v.as_ptr().align_offset(64);
            &mut v[off..]
        }
        let Self { products, rows } = self;
        (aligned(products), aligned(rows))
    }
}

thread_local! {
    // One per worker thread, sized on the first frame (see `warm_scratch`), then reused.
    static SCRATCH: std::cell::RefCell<TileScratch> = std::cell::RefCell::new(TileScratch::default());
}

/// Sizes this thread's scratch for windows of `taps` taps.
pub(crate) fn warm_scratch(taps: usize) {
    SCRATCH.with(|s| {
        s.borrow_mut().fit(taps);
    });
}

/// BLOCK window sums, centre tap first, then the mirrored pairs in order: tap k (0..=2r) of
/// the window `win` (radius `R`, or its own where `R` is 0) is the BLOCK values `STRIDE * k`
/// on from the start of `from`. One check of the window's extent proves every tap in bounds.
///
/// Plain loops, not `std::array::from_fn`: that stays an out-of-line call, which cannot use
/// the caller's AVX-512 and hands its result over through memory.
#[inline(always)]
fn window_block<const STRIDE: usize, const R: usize>(win: &[f32], from: &[f32]) -> [f32; BLOCK] {
    let r = if R == 0 { win.len() / 2 } else { R };
    let (win, from) = (&win[..2 * r + 1], &from[..2 * r * STRIDE + BLOCK]);
    let tap = |k: usize| -> &[f32; BLOCK] { from[k * STRIDE..k * STRIDE + BLOCK].try_into().unwrap() };
    let (c, wc) = (tap(r), win[r]);
    let mut a = [0f32; BLOCK];
    for l in 0..BLOCK {
        a[l] = wc * c[l];
    }
    for (k, &wk) in win[..r].iter().enumerate() {
        let (lo, hi) = (tap(k), tap(2 * r - k));
        for l in 0..BLOCK {
            a[l] += wk * (lo[l] + hi[l]);
        }
    }
    a
}

/// [`window_block`] of one row (`STRIDE` 1, radius `R` in 1..=8) in AVX-512: each tap's 16
/// lanes shifted out of three loads rather than loaded at their own, unaligned, offset (a
/// 64-byte load at a 4-byte offset spans two cache lines). The same operations in the same
/// order, so the same bits.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
fn window_row_block_512<const R: usize>(win: &[f32], from: &[f32]) -> [f32; BLOCK] {
    use std::arch::x86_64::*;
    const _: () = assert!(BLOCK == 32, "two vectors of 16 lanes");
    let (win, from) = (&win[..2 * R + 1], &from[..BLOCK + 2 * R]);
    // SAFETY: the first two loads read 16 values each of `from`, the third its last 2R (the
    // mask's lanes), which the slice holds (checked just above); the other lanes read as 0.
    let v: [__m512; 3] = unsafe {
        let p = from.as_ptr();
        [
            _mm512_loadu_ps(p),
            _mm512_loadu_ps(p.add(16)),
            _mm512_maskz_loadu_ps(((1u32 << (2 * R)) - 1) as u16, p.add(32)),
        ]
    };
    let mut out = [0f32; BLOCK];
    for half in 0..2 {
        let (lo, hi) = (_mm512_castps_si512(v[half]), _mm512_castps_si512(v[half + 1]));
        let tap = |k: usize| _mm512_castsi512_ps(shift_lanes(lo, hi, k));
        let mut a = _mm512_mul_ps(_mm512_set1_ps(win[R]), tap(R));
        for (k, &wk) in win[..R].iter().enumerate() {
            a = _mm512_add_ps(a, _mm512_mul_ps(_mm512_set1_ps(wk), _mm512_add_ps(tap(k), tap(2 * R - k))));
        }
        // SAFETY: the store writes 16 values of `out`, which holds 32.
        unsafe { _mm512_storeu_ps(out[16 * half..].as_mut_ptr(), a) };
    }
    out
}

/// [`window_row_block_512`] in AVX2 (radius `R` in 1..=4): each 8-lane piece's taps
/// shifted out of two loads and the halves between them, swapped in once.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
fn window_row_block_256<const R: usize>(win: &[f32], from: &[f32]) -> [f32; BLOCK] {
    use std::arch::x86_64::*;
    const _: () = assert!(BLOCK == 32, "four vectors of 8 lanes");
    let (win, from) = (&win[..2 * R + 1], &from[..BLOCK + 2 * R]);
    let tail = _mm256_cmpgt_epi32(_mm256_set1_epi32(2 * R as i32), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7));
    // SAFETY: the first four loads read 8 values each of `from`, the fifth its last 2R (the
    // mask's lanes), which the slice holds (checked just above); the other lanes read as 0.
    let v: [__m256i; 5] = unsafe {
        let p = from.as_ptr();
        let load = |i: usize| _mm256_castps_si256(_mm256_loadu_ps(p.add(i)));
        [load(0), load(8), load(16), load(24), _mm256_castps_si256(_mm256_maskload_ps(p.add(32), tail))]
    };
    let mut out = [0f32; BLOCK];
    for piece in 0..4 {
        let (lo, hi) = (v[piece], v[piece + 1]);
        let mid = _mm256_permute2x128_si256::<0x21>(lo, hi);
        let tap = |k: usize| _mm256_castsi256_ps(shift_lanes_256(lo, mid, hi, k));
        let mut a = _mm256_mul_ps(_mm256_set1_ps(win[R]), tap(R));
        for (k, &wk) in win[..R].iter().enumerate() {
            a = _mm256_add_ps(a, _mm256_mul_ps(_mm256_set1_ps(wk), _mm256_add_ps(tap(k), tap(2 * R - k))));
        }
        // SAFETY: the store writes 8 values of `out`, which holds 32.
        unsafe { _mm256_storeu_ps(out[8 * piece..].as_mut_ptr(), a) };
    }
    out
}

/// Lanes k..k + 8 of the 16 lanes `lo` then `hi` (k at most 8), `mid` being their middle
/// eight (`lo`'s upper half, then `hi`'s lower one): `alignr` shifts within 128-bit halves.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
fn shift_lanes_256(
    lo: std::arch::x86_64::__m256i,
    mid: std::arch::x86_64::__m256i,
    hi: std::arch::x86_64::__m256i,
    k: usize,
) -> std::arch::x86_64::__m256i {
    use std::arch::x86_64::_mm256_alignr_epi8 as align;
    match k {
        0 => lo,
        1 => align::<4>(mid, lo),
        2 => align::<8>(mid, lo),
        3 => align::<12>(mid, lo),
        4 => mid,
        5 => align::<4>(hi, mid),
        6 => align::<8>(hi, mid),
        7 => align::<12>(hi, mid),
        _ => hi,
    }
}

/// Lanes k..k + 16 of the 32 lanes `lo` then `hi` (k at most 16).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
fn shift_lanes(lo: std::arch::x86_64::__m512i, hi: std::arch::x86_64::__m512i, k: usize) -> std::arch::x86_64::__m512i {
    use std::arch::x86_64::_mm512_alignr_epi32 as align;
    match k {
        0 => lo,
        1 => align::<1>(hi, lo),
        2 => align::<2>(hi, lo),
        3 => align::<3>(hi, lo),
        4 => align::<4>(hi, lo),
        5 => align::<5>(hi, lo),
        6 => align::<6>(hi, lo),
        7 => align::<7>(hi, lo),
        8 => align::<8>(hi, lo),
        9 => align::<9>(hi, lo),
        10 => align::<10>(hi, lo),
        11 => align::<11>(hi, lo),
        12 => align::<12>(hi, lo),
        13 => align::<13>(hi, lo),
        14 => align::<14>(hi, lo),
        15 => align::<15>(hi, lo),
        _ => hi,
    }
}

/// Horizontal window sums of the three products for columns x0..x1 of one source row, from
/// `products` (3 channels, each from column `c0` on) into `out` (3 x GROUP).
///
/// Per output: inside the image (x >= r, x + r < w) centre tap first, then the mirrored pairs;
/// at the image border all taps in order over clamped columns. The same operations in the
/// same order for every pixel, whatever tile or thread computes it.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn filter_row<const R: usize, const LANES: usize>(
    products: [&[f32]; 3],
    c0: usize,
    win: &[f32],
    w: usize,
    x0: usize,
    x1: usize,
    out: &mut [f32],
) {
    let r = win.len() / 2;
    let (xi0, xi1) = if w > 2 * r { (x0.max(r), x1.min(w - r)) } else { (x1, x1) };
    for (ch, p) in products.into_iter().enumerate() {
        let o = &mut out[ch * GROUP..(ch + 1) * GROUP];
        let border = |x: usize| {
            let mut acc = 0.0f32;
            for (k, &wk) in win.iter().enumerate() {
                acc += wk * p[(x as isize + k as isize - r as isize).clamp(0, w as isize - 1) as usize - c0];
            }
            acc
        };
        for x in (x0..xi0.min(x1)).chain(xi1.max(x0)..x1) {
            o[x - x0] = border(x);
        }
        if xi0 < xi1 {
            let n = xi1 - xi0;
            let full = n / BLOCK * BLOCK;
            // Whole blocks, then one more ending at the span's end (overlapping, same values)
            // rather than a scalar tail.
            let tail = (n >= BLOCK && full < n).then(|| n - BLOCK);
            for b in (0..full).step_by(BLOCK).chain(tail) {
                // Tap k of output column xi0 + b + l is product column xi0 + b + l - r + k.
                let xl = xi0 + b - c0 - r;
                #[cfg(target_arch = "x86_64")]
                let a = if LANES == 16 && (1..=8).contains(&R) {
                    // SAFETY: 16 lanes are the AVX-512 form's, which runs where the CPU has
                    // AVX-512F (see `compute_rect`).
                    unsafe { window_row_block_512::<R>(win, &p[xl..]) }
                } else if LANES == 8 && (1..=4).contains(&R) {
                    // SAFETY: 8 lanes are the AVX2 form's, which runs where the CPU has AVX2.
                    unsafe { window_row_block_256::<R>(win, &p[xl..]) }
                } else {
                    window_block::<1, R>(win, &p[xl..])
                };
                #[cfg(not(target_arch = "x86_64"))]
                let a = window_block::<1, R>(win, &p[xl..]);
                o[xi0 + b - x0..xi0 + b - x0 + BLOCK].copy_from_slice(&a);
            }
            let scalar_from = if tail.is_some() { xi1 } else { xi0 + full };
            for x in scalar_from..xi1 {
                let xl = x - c0;
                o[x - x0] = (0..r).fold(win[r] * p[xl], |acc, k| acc + win[k] * (p[xl - r + k] + p[xl + r - k]));
            }
        }
    }
}

/// Rows a tile fetches ahead of the one it works on.
const PREFETCH: usize = 8;

/// Asks the cache for columns c0..c1 of row `y` of both gradient planes (a hint: no effect on
/// results).
#[inline(always)]
fn prefetch_piece(g: &Gradients, y: usize, c0: usize, c1: usize) {
    for plane in [&g.gx, &g.gy] {
        let piece = &plane.row(y)[c0..c1];
        // One hint per 64-byte line of 32 gradients.
        for i in (0..piece.len()).step_by(32) {
            crate::simd::prefetch(piece, i);
        }
    }
}

/// Columns x0..x1 and rows y0..y1 of the frame.
type Rect = (usize, usize, usize, usize);

/// One group's share of the response plane.
struct GroupOut<'a> {
    /// Its GROUP² values.
    values: &'a mut [f32],
    /// The maxima of its tiles' rows (ROWS_PER_GROUP).
    row_max: &'a mut [f32],
}

/// Computes the response in `rect` (whole tiles of one group, clipped to the frame), and the
/// maxima of its tiles' rows in the frame, into `out`; returns the maxima of the group's four
/// tiles in raster order (f32::MIN for those outside `rect`).
fn compute_rect(
    g: &Gradients,
    win: &[f32],
    kind: CornerResponse,
    size: (usize, usize),
    rect: Rect,
    out: GroupOut<'_>,
    s: &mut TileScratch,
) -> [f32; 4] {
    #[cfg(target_arch = "x86_64")]
    if crate::avx512() {
        // SAFETY: the CPU has AVX-512 F and BW (checked just above).
        return unsafe { compute_rect_512(g, win, kind, size, rect, out, s) };
    } else if crate::avx2() {
        // SAFETY: the CPU has the features `crate::avx2` checks (just above).
        return unsafe { compute_rect_256(g, win, kind, size, rect, out, s) };
    }
    rect_response::<1>(g, win, kind, size, rect, out, s)
}

simd_form!(
    fn(
        g: &Gradients,
        win: &[f32],
        kind: CornerResponse,
        size: (usize, usize),
        rect: Rect,
        out: GroupOut<'_>,
        s: &mut TileScratch,
    ) -> [f32; 4] = rect_response::<8>;
    /// [`rect_response`] in 8-lane vectors (AVX2), the same bits as every other width.
    avx2 compute_rect_256,
    /// [`rect_response`] in 16-lane vectors, a row's taps shifted out of whole lines (see
    /// [`window_row_block_512`]). The operations and their order per pixel are those of every
    /// other width (no contraction into fused multiply-adds), so the results are the same bits.
    avx512 compute_rect_512 = rect_response::<16>
);

/// The body of [`compute_rect`], inlined into each instruction-set form: `LANES` is its
/// vector's width in f32 lanes (16 in AVX-512, 8 in AVX2, 1 in the portable form).
#[inline(always)]
fn rect_response<const LANES: usize>(
    g: &Gradients,
    win: &[f32],
    kind: CornerResponse,
    (w, h): (usize, usize),
    (x0, x1, y0, y1): Rect,
    GroupOut { values: out, row_max }: GroupOut<'_>,
    s: &mut TileScratch,
) -> [f32; 4] {
    let r = win.len() / 2;
    let (c0, c1) = (x0.saturating_sub(r), (x1 + r).min(w));
    let pw = c1 - c0;
    let rows = y1 - y0 + 2 * r;
    let unscale = unscale(kind);
    let src_row = |i: usize| clamp_row(y0 as isize - r as isize + i as isize, h);
    // A pass reads a short piece of each of its rows, each on another page of planes written
    // long before: waiting on each in turn stalled it on memory. So the pieces are fetched
    // PREFETCH rows ahead.
    for i in 0..PREFETCH.min(rows) {
        prefetch_piece(g, src_row(i), c0, c1);
    }
    let (products, filtered) = s.lines();
    // Each channel's products from a line on.
    let stride = pw.next_multiple_of(LINE);
    for i in 0..rows {
        if i + PREFETCH < rows {
            prefetch_piece(g, src_row(i + PREFETCH), c0, c1);
        }
        let src = src_row(i);
        let (gx, gy) = (&g.gx.row(src)[c0..c1], &g.gy.row(src)[c0..c1]);
        let (pxx, rest) = products[..3 * stride].split_at_mut(stride);
        let (pxy, pyy) = rest.split_at_mut(stride);
        // Products of the stored gradients, not yet divided by SUBLEVELS: see `unscale`.
        for j in 0..pw {
            let (a, b) = (gx[j] as f32, gy[j] as f32);
            pxx[j] = a * a;
            pxy[j] = a * b;
            pyy[j] = b * b;
        }
        let p = [&pxx[..pw], &pxy[..pw], &pyy[..pw]];
        let out = &mut filtered[i * 3 * GROUP..(i + 1) * 3 * GROUP];
        by_radius!(r, filter_row::<_, LANES>(p, c0, win, w, x0, x1, out));
    }
    let (ox, oy, rw) = (x0 % GROUP, y0 % GROUP, x1 - x0);
    // Whole tiles' columns are written, so that those past the frame's edge hold f32::MIN
    // and never count as a maximum.
    let span = rw.div_ceil(TILE) * TILE;
    let mut maxima = [f32::MIN; 4];
    for y in 0..y1 - y0 {
        // Vertical pass over the filtered rows y - r ..= y + r: centre first, then pairs.
        let rows = &filtered[y * 3 * GROUP..(y + 2 * r + 1) * 3 * GROUP];
        let out = &mut out[(oy + y) * GROUP + ox..][..span];
        let tile_row = |q: usize, v: f32| {
            let t = (oy + y) / TILE * 2 + ox / TILE + q;
            row_max[t * TILE + (oy + y) % TILE] = v;
            maxima[t] = if v > maxima[t] { v } else { maxima[t] };
        };
        by_radius!(r, response_row::<_, LANES>(win, kind, unscale, rows, out, rw, tile_row));
    }
    maxima
}

/// One row of the response over whole tiles (`out`, one or two tiles wide; `rw` of its
/// columns in the frame, the rest f32::MIN) from the filtered rows `rows` (3 x GROUP values
/// each, 2r + 1 of them); hands each tile's row maximum to `tile_row` (the tile's place in
/// the row, the maximum) as it is made: returned in an array, they went through memory.
#[inline(always)]
fn response_row<const R: usize, const LANES: usize>(
    win: &[f32],
    kind: CornerResponse,
    unscale: f32,
    rows: &[f32],
    out: &mut [f32],
    rw: usize,
    mut tile_row: impl FnMut(usize, f32),
) {
    for (q, out) in out.chunks_exact_mut(TILE).enumerate() {
        // BLOCK columns at a time, the three sums and the response in registers (a row of
        // sums in memory had to be zeroed first: a memset per row); each value's operations
        // and their order are those of a single pixel. The row's maximum is kept in
        // registers too: a pass over the stored row cost a tenth of the pass.
        let mut m = f32::MIN;
        #[cfg(target_arch = "x86_64")]
        let mut lanes = [f32::MIN; 16];
        for xb in (0..TILE).step_by(BLOCK) {
            let x = q * TILE + xb;
            // Tap k of a channel is row y + k of the filtered rows, 3 x GROUP values apart.
            let a = window_block::<{ 3 * GROUP }, R>(win, &rows[x..]);
            let b = window_block::<{ 3 * GROUP }, R>(win, &rows[GROUP + x..]);
            let c = window_block::<{ 3 * GROUP }, R>(win, &rows[2 * GROUP + x..]);
            let mut v = [0f32; BLOCK];
            for l in 0..BLOCK {
                v[l] = response(a[l], b[l], c[l], kind) * unscale;
            }
            if x + BLOCK > rw {
                for (l, v) in v.iter_mut().enumerate() {
                    if x + l >= rw {
                        *v = f32::MIN;
                    }
                }
            }
            out[xb..xb + BLOCK].copy_from_slice(&v);
            #[cfg(target_arch = "x86_64")]
            match LANES {
                16 => {
                    // SAFETY: 16 lanes are the AVX-512 form's (see `filter_row`).
                    unsafe { lane_max_512(&mut lanes, &v) };
                    continue;
                }
                8 => {
                    // SAFETY: 8 lanes are the AVX2 form's, which runs where the CPU has AVX2.
                    unsafe { lane_max_256(&mut lanes, &v) };
                    continue;
                }
                _ => {}
            }
            // Each block's maximum by halving its lanes: a maximum of whole blocks carried
            // from one to the next was split into pairs of lanes with shuffles between them.
            let b = block_max(v);
            m = if b > m { b } else { m };
        }
        #[cfg(target_arch = "x86_64")]
        if LANES == 16 || LANES == 8 {
            // SAFETY: both forms run where the CPU has AVX2.
            m = unsafe { reduce_max_256(&lanes) };
        }
        tile_row(q, m);
    }
}

/// The lane-wise maximum of `lanes` and both halves of the block `v`, in AVX-512: carried
/// across a tile row's blocks, then [`reduce_max_256`] once, where each block's own halving
/// tree had compiled to 128-bit pieces with shuffles between them (a sixth of the pass's
/// samples). No value is NaN, so the order does not matter.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline]
fn lane_max_512(lanes: &mut [f32; 16], v: &[f32; BLOCK]) {
    use std::arch::x86_64::*;
    // SAFETY: the loads read 16 values each of `lanes` and of `v` (32 values), the store
    // writes `lanes`.
    unsafe {
        let (m, a, b) =
            (_mm512_loadu_ps(lanes.as_ptr()), _mm512_loadu_ps(v.as_ptr()), _mm512_loadu_ps(v[16..].as_ptr()));
        _mm512_storeu_ps(lanes.as_mut_ptr(), _mm512_max_ps(m, _mm512_max_ps(a, b)));
    }
}

/// [`lane_max_512`] in AVX2: the lane-wise maximum of `lanes` and the block's four
/// 8-lane pieces, into `lanes[..8]` (the rest stays as it is).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
fn lane_max_256(lanes: &mut [f32; 16], v: &[f32; BLOCK]) {
    use std::arch::x86_64::*;
    // SAFETY: the loads read 8 values each of `lanes` and of `v` (32 values), the store
    // writes `lanes[..8]`.
    unsafe {
        let piece = |i: usize| _mm256_loadu_ps(v[8 * i..].as_ptr());
        let m = _mm256_max_ps(_mm256_max_ps(piece(0), piece(1)), _mm256_max_ps(piece(2), piece(3)));
        _mm256_storeu_ps(lanes.as_mut_ptr(), _mm256_max_ps(_mm256_loadu_ps(lanes.as_ptr()), m));
    }
}

/// The largest of `lanes` (see [`lane_max_512`]; f32::MIN where a form left lanes unused).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
fn reduce_max_256(lanes: &[f32; 16]) -> f32 {
    use std::arch::x86_64::*;
    // SAFETY: the loads read the 16 values of `lanes`.
    unsafe {
        let m = _mm256_max_ps(_mm256_loadu_ps(lanes.as_ptr()), _mm256_loadu_ps(lanes[8..].as_ptr()));
        let m = _mm_max_ps(_mm256_castps256_ps128(m), _mm256_extractf128_ps::<1>(m));
        let m = _mm_max_ps(m, _mm_movehl_ps(m, m));
        _mm_cvtss_f32(_mm_max_ss(m, _mm_shuffle_ps::<1>(m, m)))
    }
}

/// The largest of a block's values, halving the lanes at each step (so that it vectorises).
/// No value is NaN, so the order does not matter.
#[inline(always)]
fn block_max(mut m: [f32; BLOCK]) -> f32 {
    let mut n = BLOCK;
    while n > 1 {
        n /= 2;
        for l in 0..n {
            m[l] = if m[l + n] > m[l] { m[l + n] } else { m[l] };
        }
    }
    m[0]
}

/// What turns the response of the stored gradients (SUBLEVELS times the true ones) into the
/// response of the true ones: 1/SUBLEVELS to the response's degree in the gradients. As
/// SUBLEVELS is a power of two, each product, window sum and response of the stored gradients
/// is the true one times an exact power of two, rounded alike (no value comes near the
/// subnormals or overflows), so one exact multiplication at the end gives the same bits as
/// dividing every gradient first, and saves two multiplications a pixel.
#[inline(always)]
fn unscale(kind: CornerResponse) -> f32 {
    const _: () = assert!(SUBLEVELS.is_power_of_two(), "exact unscaling needs a power of two");
    let s = 1.0 / SUBLEVELS as f32;
    match kind {
        CornerResponse::Harris { .. } => s * s * s * s,
        CornerResponse::ShiTomasi => s * s,
    }
}

/// Whether (x, y) is the unique maximum of its window: strictly above earlier pixels in raster
/// order, at least equal to later ones.
fn is_peak(resp: &Response, x: usize, y: usize, r: usize) -> bool {
    let (w, h) = (resp.w, resp.h);
    let v = resp.at(x, y);
    let beaten = |nx: usize, ny: usize| {
        let q = resp.at(nx, ny);
        q > v || (q == v && (ny, nx) < (y, x))
    };
    // The 3x3 ring first: most candidates fail there.
    for ny in y.saturating_sub(1)..=(y + 1).min(h - 1) {
        for nx in x.saturating_sub(1)..=(x + 1).min(w - 1) {
            if (nx, ny) != (x, y) && beaten(nx, ny) {
                return false;
            }
        }
    }
    for ny in y.saturating_sub(r)..=(y + r).min(h - 1) {
        for nx in x.saturating_sub(r)..=(x + r).min(w - 1) {
            if (nx, ny) != (x, y) && beaten(nx, ny) {
                return false;
            }
        }
    }
    true
}

/// [`is_peak`] for a window inside one computed tile, whose values are all valid and lie in
/// one group, `GROUP` apart a row: read directly, without looking up each neighbour's tile
/// state and place. `i` is the index of the value `v`; earlier pixels beat it when equal,
/// later ones only when above.
#[inline(always)]
fn is_inner_peak(values: &[f32], i: usize, v: f32, r: usize) -> bool {
    let earlier = |q: &[f32]| q.iter().fold(false, |b, &q| b | (q >= v));
    let later = |q: &[f32]| q.iter().fold(false, |b, &q| b | (q > v));
    let row = |above: bool, dy: usize, half: usize| {
        let c = if above { i - dy * GROUP } else { i + dy * GROUP };
        &values[c - half..=c + half]
    };
    // The 3x3 ring first: most candidates fail there.
    if earlier(row(true, 1, 1))
        || earlier(&values[i - 1..i])
        || later(&values[i + 1..=i + 1])
        || later(row(false, 1, 1))
    {
        return false;
    }
    if earlier(&values[i - r..i]) || later(&values[i + 1..=i + r]) {
        return false;
    }
    (1..=r).all(|dy| !earlier(row(true, dy, r)) && !later(row(false, dy, r)))
}

/// The peaks above the floor in `tiles` (computed ones, strongest maximum first), the
/// strongest `max_corners` of them kept in the slot's heap.
///
/// `shared` holds the bits of the floor all slots share (non-negative, so the bits order as
/// the values): at first the quality floor; once a slot's heap is full, just below its weakest
/// peak, since `max_corners` peaks at least as strong exist and no weaker one can be among
/// the strongest `max_corners` (an equal one can, earlier in raster order). Rows and tiles
/// below the floor are skipped unread, and, the tiles coming strongest first, a slot's search
/// ends at its first tile below it.
fn peaks_tiles(
    resp: &Response,
    p: &CornerParams,
    shared: &AtomicU32,
    tiles: impl Iterator<Item = usize>,
    s: &mut CornerScratch,
) {
    const NONE: [f32; TILE] = [f32::MIN; TILE];
    let (w, h, r) = (resp.w, resp.h, p.nms_radius);
    s.heap.clear();
    let load = || f32::from_bits(shared.load(AtomicOrdering::Relaxed));
    let mut floor_now = load();
    for t in tiles {
        floor_now = floor_now.max(load());
        if resp.tile_max[t] <= floor_now {
            break;
        }
        let (x0, x1, y0, y1) = resp.rect(t);
        let (xs, xe) = (x0.max(1), x1.min(w - 1));
        let tile_row =
            |y: usize| -> &[f32; TILE] { resp.values[resp.index(x0, y)..][..TILE].try_into().expect("TILE") };
        let row_max = &resp.row_max[resp.row_max_start(t)..][..TILE];
        for y in y0.max(1)..y1.min(h - 1) {
            // Few values pass the floor, even in a tile that holds a corner: a row's maximum
            // (the pass kept it) rules out most rows at once, unread.
            floor_now = floor_now.max(load());
            let floor = floor_now;
            if row_max[y - y0] <= floor {
                continue;
            }
            let row = tile_row(y);
            // The four nearest neighbours inside the tile (f32::MIN, beating nothing, past its
            // edges) rule out most of the rest, PEAK_CHUNK lanes side by side, where one value
            // at a time took an unpredictable branch for the floor and then one per neighbour.
            // The survivors get the whole window's test.
            let (up, down) =
                (if y > y0 { tile_row(y - 1) } else { &NONE }, if y + 1 < y1 { tile_row(y + 1) } else { &NONE });
            let mut padded = [f32::MIN; TILE + 2];
            padded[1..=TILE].copy_from_slice(row);
            for c in 0..TILE / PEAK_CHUNK {
                let i0 = c * PEAK_CHUNK;
                let mut keep = [false; PEAK_CHUNK];
                for (l, k) in keep.iter_mut().enumerate() {
                    let (i, v) = (i0 + l, padded[i0 + l + 1]);
                    // Earlier pixels (left, above) beat an equal value, later ones do not.
                    *k = (v > floor) & (v > padded[i]) & (v >= padded[i + 2]) & (v > up[i]) & (v >= down[i]);
                }
                if !keep.iter().fold(false, |a, &k| a | k) {
                    continue;
                }
                for (l, _) in keep.iter().enumerate().filter(|(_, k)| **k) {
                    let (x, v) = (x0 + i0 + l, row[i0 + l]);
                    if !(xs..xe).contains(&x) {
                        continue;
                    }
                    // A window inside the tile reads its values directly (see `is_inner_peak`).
                    let peak = if x >= x0 + r && x + r < x1 && y >= y0 + r && y + r < y1 {
                        is_inner_peak(&resp.values, resp.index(x, y), v, r)
                    } else {
                        is_peak(resp, x, y, r)
                    };
                    if !peak {
                        continue;
                    }
                    let c = Candidate { response: v, x: x as u16, y: y as u16 };
                    if s.heap.len() < p.max_corners {
                        s.heap.push(Reverse(c));
                    } else if s.heap.peek().is_some_and(|Reverse(min)| c > *min) {
                        s.heap.pop();
                        s.heap.push(Reverse(c));
                    }
                    if s.heap.len() == p.max_corners
                        && let Some(Reverse(min)) = s.heap.peek()
                    {
                        let below = min.response.next_down().max(0.0);
                        floor_now =
                            f32::from_bits(shared.fetch_max(below.to_bits(), AtomicOrdering::Relaxed)).max(below);
                    }
                }
            }
        }
    }
}

/// The strongest `max_corners` peaks above `floor` of the computed tiles into `merged`,
/// strongest first, searched by `scratch`'s slots in parallel. The tiles that reach the floor
/// go strongest first, dealt round the slots, so that the slots' heaps fill with strong peaks
/// early and the floor they share rises (see [`peaks_tiles`]).
///
/// The search looks no lower than a trial floor where one holds: `guess` (the caller checks
/// it), or else the `max_corners`-th strongest tile maximum, since most tiles' maxima are
/// peaks. Where the frame has `max_corners` peaks at least as strong as the trial, every
/// corner is among them; else the search is done again from `floor`. From the quality floor
/// alone, a slot's heap fills (and the floor rises) only after `max_corners` peaks of its own:
/// on a detailed frame that took most of the search's time.
fn strongest_peaks(
    resp: &mut Response,
    p: &CornerParams,
    floor: f32,
    guess: Option<f32>,
    scratch: &mut [CornerScratch],
    merged: &mut Vec<Candidate>,
) {
    let (state, tile_max) = (&resp.state, &resp.tile_max);
    resp.ranked.clear();
    let reach = |t: &u32| state[*t as usize] == TileState::Done && tile_max[*t as usize] > floor;
    resp.ranked.extend((0..state.len() as u32).filter(reach));
    resp.ranked.sort_unstable_by(|&a, &b| tile_max[b as usize].total_cmp(&tile_max[a as usize]).then(a.cmp(&b)));
    let of_tiles = || resp.ranked.get(p.max_corners.checked_sub(1)?).map(|&t| tile_max[t as usize]);
    let trial = guess.or_else(of_tiles).filter(|&g| g > floor);
    let slots = scratch.len();
    let resp = &*resp;
    let mut search = |floor: f32, merged: &mut Vec<Candidate>| {
        let shared = AtomicU32::new(floor.max(0.0).to_bits());
        scratch.par_iter_mut().enumerate().for_each(|(s, sc)| {
            let tiles = resp.ranked.iter().skip(s).step_by(slots).map(|&t| t as usize);
            peaks_tiles(resp, p, &shared, tiles, sc)
        });
        merged.clear();
        for s in scratch.iter_mut() {
            merged.extend(s.heap.drain().map(|Reverse(c)| c));
        }
        merged.sort_unstable_by(|a, b| b.cmp(a));
        merged.truncate(p.max_corners);
    };
    let Some(t) = trial else {
        return search(floor, merged);
    };
    // Just below the trial, so that a peak equal to it is searched too.
    search(t.next_down(), merged);
    // A guess that fails is the caller's to drop (it computes the tiles that guess left out,
    // then searches again); the tiles' own trial needs no more tiles, so it is dropped here.
    if guess.is_none() && !reaches(merged, p.max_corners, t) {
        search(floor, merged);
    }
}

/// Whether `merged` (strongest first) holds `max_corners` peaks, all at least `at_least`: then
/// a floor of `at_least` lost none of the frame's strongest `max_corners`.
fn reaches(merged: &[Candidate], max_corners: usize, at_least: f32) -> bool {
    merged.len() == max_corners && merged.last().is_some_and(|c| c.response >= at_least)
}

/// Response values the peak search tests together.
const PEAK_CHUNK: usize = 16;

/// Sub-pixel offset of the response maximum at (x, y) by a 2-D quadratic fit of its 3x3
/// neighbourhood; each coordinate within ±0.5.
fn refine(resp: &Response, x: usize, y: usize) -> (f32, f32) {
    refine_peak(std::array::from_fn(|j| std::array::from_fn(|i| resp.at(x + i - 1, y + j - 1))))
}

/// Sub-pixel offset of a response maximum from its 3x3 neighbourhood `n[dy + 1][dx + 1]` by a
/// 2-D quadratic fit (a parabola per axis where the fit is not a maximum); each within ±0.5.
pub fn refine_peak(n: [[f32; 3]; 3]) -> (f32, f32) {
    let v = |dx: isize, dy: isize| n[(dy + 1) as usize][(dx + 1) as usize];
    let c = v(0, 0);
    let gx = 0.5 * (v(1, 0) - v(-1, 0));
    let gy = 0.5 * (v(0, 1) - v(0, -1));
    let hxx = v(1, 0) - 2.0 * c + v(-1, 0);
    let hyy = v(0, 1) - 2.0 * c + v(0, -1);
    let hxy = 0.25 * (v(1, 1) - v(1, -1) - v(-1, 1) + v(-1, -1));
    let det = hxx * hyy - hxy * hxy;
    if hxx < 0.0 && det > 0.0 {
        let ox = -(hyy * gx - hxy * gy) / det;
        let oy = -(hxx * gy - hxy * gx) / det;
        if ox.abs() <= 1.0 && oy.abs() <= 1.0 {
            return (ox.clamp(-0.5, 0.5), oy.clamp(-0.5, 0.5));
        }
    }
    (crate::subpixel::parabola_peak(v(-1, 0), c, v(1, 0)), crate::subpixel::parabola_peak(v(0, -1), c, v(0, 1)))
}

/// Computes every tile marked Due, group by group in parallel (the rectangle around a
/// group's due tiles in one pass; a tile in it that was not due is computed too, which
/// changes no value); they become Done. Returns the strongest of them as (response, tile), if
/// any was due.
fn compute_due(g: &Gradients, win: &[f32], kind: CornerResponse, resp: &mut Response) -> Option<(f32, usize)> {
    let Response { values, row_max, passes, state, tile_max, w, h, tiles_x, groups_x, .. } = resp;
    let (w, h, tiles_x, groups_x) = (*w, *h, *tiles_x, *groups_x);
    let tiles_y = h.div_ceil(TILE);
    let st = &*state;
    let groups = values
        .par_chunks_mut(GROUP * GROUP)
        .zip(row_max.par_chunks_mut(ROWS_PER_GROUP))
        .map(|(values, row_max)| GroupOut { values, row_max });
    groups.zip(passes.par_iter_mut()).enumerate().for_each(|(i, (out, pass))| {
        // The rectangle around the group's due tiles, in tiles.
        let due =
            tiles_of_group(i, groups_x, tiles_x, tiles_y).filter(|&(tx, ty)| st[ty * tiles_x + tx] == TileState::Due);
        *pass = due
            .fold(None, |rect: Option<Rect>, (tx, ty)| {
                Some(rect.map_or((tx, tx + 1, ty, ty + 1), |(a, b, c, d)| {
                    (a.min(tx), b.max(tx + 1), c.min(ty), d.max(ty + 1))
                }))
            })
            .map(|tiles @ (tx0, tx1, ty0, ty1)| {
                let rect = (tx0 * TILE, (tx1 * TILE).min(w), ty0 * TILE, (ty1 * TILE).min(h));
                (tiles, SCRATCH.with(|s| compute_rect(g, win, kind, (w, h), rect, out, &mut s.borrow_mut())))
            });
    });
    let mut best: Option<(f32, usize)> = None;
    for &((tx0, tx1, ty0, ty1), max) in passes.iter().flatten() {
        for ty in ty0..ty1 {
            for tx in tx0..tx1 {
                let t = ty * tiles_x + tx;
                let m = max[(ty % 2) * 2 + tx % 2];
                (state[t], tile_max[t]) = (TileState::Done, m);
                // The stronger, and of equals the earlier tile.
                if best.is_none_or(|(b, bt)| m.total_cmp(&b).then(bt.cmp(&t)).is_gt()) {
                    best = Some((m, t));
                }
            }
        }
    }
    best
}

/// Upper bounds of each tile's response from the largest gradient within the window's reach:
/// the tile and `r` pixels around it, at segment resolution. R <= det(M) - k·trace(M)² <=
/// (1/4 - k)·trace(M)² and λmin <= trace M / 2, with trace M <= max |∇|² (the window's weights
/// sum to one). `segments` holds the segment maxima of every magnitude row (the fused pass
/// makes them); without it they are computed here. Without `exact` (the magnitudes do not
/// bound the Sobel gradients, Kirsch) every tile is computed.
fn bounds(
    g: &Gradients,
    kind: CornerResponse,
    exact: bool,
    r: usize,
    segments: Option<&Plane<u16>>,
    resp: &mut Response,
) {
    let (tx, ty) = (resp.tiles_x, resp.h.div_ceil(TILE));
    if !exact {
        resp.bound.fill(f32::INFINITY);
        return;
    }
    let (w, h) = (resp.w, resp.h);
    let segs = w.div_ceil(SEGMENT);
    let segments = match segments {
        Some(s) => s,
        None => {
            resp.segments.resize(segs, h);
            resp.segments
                .as_mut_slice()
                .par_chunks_mut(segs)
                .enumerate()
                .for_each(|(y, out)| segment_maxima(g.mag.row(y), out));
            &resp.segments
        }
    };
    // Per tile row, the maxima of each segment over the tile's rows and r beyond.
    resp.tile_rows.clear();
    resp.tile_rows.resize(ty * segs, 0);
    for (t, maxima) in resp.tile_rows.chunks_mut(segs).enumerate() {
        for y in (t * TILE).saturating_sub(r)..((t + 1) * TILE + r).min(h) {
            for (m, &v) in maxima.iter_mut().zip(segments.row(y)) {
                *m = (*m).max(v);
            }
        }
    }
    let (rows, bound) = (&resp.tile_rows, &mut resp.bound);
    for (t, b) in bound.iter_mut().enumerate() {
        let (cx, cy) = (t % tx, t / tx);
        let (x0, x1) = ((cx * TILE).saturating_sub(r), ((cx + 1) * TILE + r).min(w));
        let m = rows[cy * segs + x0 / SEGMENT..=cy * segs + (x1 - 1) / SEGMENT].iter().fold(0u16, |a, &v| a.max(v));
        // Stored gradients may exceed the rounded magnitude by about one unit (colour: 1.21).
        let g = (m as f32 + 2.0) / SUBLEVELS as f32;
        let trace = g * g * 1.001;
        *b = match kind {
            // 1e-4: room for the rounding of det - k·trace², so that k near 1/4 stays safe.
            CornerResponse::Harris { k } => (0.25 - k + 1e-4) * trace * trace,
            CornerResponse::ShiTomasi => 0.5 * trace,
        };
    }
}

/// Computes the response where a corner can be, then the strongest `max_corners` corners.
///
/// The tiles with the highest bounds are computed first; their maximum is a lower bound of the
/// frame's, so every tile whose bound is below `quality` times it cannot hold a corner and is
/// skipped. Where the previous frame had `max_corners` corners, a tile bounded below its
/// weakest is left out at first too, and computed after all if this frame turns out not to
/// have as many peaks as strong. The result is exactly that of computing every tile.
#[allow(clippy::too_many_arguments)]
pub(crate) fn corners_into(
    g: &Gradients,
    p: &CornerParams,
    win: &[f32],
    exact_bounds: bool,
    segments: Option<&Plane<u16>>,
    bands: &Bands,
    scratch: &mut [CornerScratch],
    resp: &mut Response,
    out: &mut Vec<Corner>,
    merged: &mut Vec<Candidate>,
) {
    out.clear();
    merged.clear();
    if p.max_corners == 0 {
        return;
    }
    resp.resize(g.gx.width(), g.gx.height());
    resp.state.fill(TileState::Skipped);
    bounds(g, p.response, exact_bounds, win.len() / 2, segments, resp);
    let n = resp.state.len();
    for (i, o) in resp.order.iter_mut().enumerate() {
        *o = i as u32;
    }
    let bound = &resp.bound;
    resp.order.sort_unstable_by(|&a, &b| bound[b as usize].total_cmp(&bound[a as usize]).then(a.cmp(&b)));
    // Batches in order of bound; after each, the best response found so far raises the cut
    // below which no tile can hold a corner. The previous frame's best tile goes first.
    let mut batch = 2 * rayon::current_num_threads().max(4);
    // A frame of a few batches' worth of tiles gains nothing from pruning: one pass.
    if n <= 4 * batch {
        resp.state.fill(TileState::Due);
    }
    // (response, tile) of the strongest tile computed so far.
    let mut best: Option<(f32, usize)> = None;
    let stronger = |a: Option<(f32, usize)>, b: Option<(f32, usize)>| match (a, b) {
        (Some(x), Some(y)) => Some(if y.0 > x.0 { y } else { x }),
        (x, y) => x.or(y),
    };
    if let Some(t) = resp.hint.filter(|&t| t < n) {
        resp.state[t] = TileState::Due;
        best = compute_due(g, win, p.response, resp);
    }
    // First with the previous frame's weakest corner as a further cut, as a stream's frames
    // change little: the result stands where this frame has `max_corners` peaks at least that
    // strong, since every tile left out is bounded below them (so no peak there can rank
    // among them, nor beat one of them in its window). Else the tiles that cut left out
    // follow, and the peaks are searched again.
    let slots = scratch.len().min(bands.count).max(1);
    let mut guess = resp.last_cut;
    loop {
        let extra = guess.unwrap_or(f32::MIN);
        let mut i = 0;
        while i < n {
            let lower = best.map_or(f32::MIN, |b| b.0);
            let cut = if lower > 0.0 { p.quality * lower } else { f32::MIN };
            let ruled_out = |bound: f32| bound < cut.max(extra) || (cut >= 0.0 && bound <= 0.0);
            let mut taken = 0;
            while i < n && taken < batch {
                let t = resp.order[i] as usize;
                if ruled_out(resp.bound[t]) {
                    i = n;
                    break;
                }
                if resp.state[t] == TileState::Skipped {
                    // With the tiles of its group the cut does not rule out: a group's due
                    // tiles are computed in one pass, and those would come in a later one.
                    for s in resp.group_tiles(t) {
                        if resp.state[s] == TileState::Skipped && !ruled_out(resp.bound[s]) {
                            resp.state[s] = TileState::Due;
                            taken += 1;
                        }
                    }
                }
                i += 1;
            }
            best = stronger(best, compute_due(g, win, p.response, resp));
            // Each pass sweeps every tile's state in parallel (about 20 µs at 4096x2160). The
            // first batches set the cut, which then rarely rises, and a tile below the cut
            // stops the loop whatever the batch size: so later passes take more tiles at once.
            batch *= 2;
        }
        let max = best.map_or(f32::MIN, |b| b.0);
        if max > 0.0 {
            // The search, too, tries the guess first (see `strongest_peaks`).
            strongest_peaks(resp, p, p.quality * max, guess, &mut scratch[..slots], merged);
        }
        let held = reaches(merged, p.max_corners, extra);
        if guess.is_none() || held {
            break;
        }
        merged.clear();
        guess = None;
    }
    resp.hint = best.map(|b| b.1);
    resp.last_cut = merged.get(p.max_corners - 1).map(|c| c.response);
    if merged.is_empty() {
        return;
    }
    // A corner next to a skipped tile needs that tile's true values for its refinement.
    for c in merged.iter() {
        let (x, y) = (c.x as usize, c.y as usize);
        for ny in y - 1..=y + 1 {
            for nx in x - 1..=x + 1 {
                let t = (ny / TILE) * resp.tiles_x + nx / TILE;
                if resp.state[t] != TileState::Done {
                    resp.state[t] = TileState::Due;
                }
            }
        }
    }
    compute_due(g, win, p.response, resp);
    for c in merged.iter() {
        let (x, y) = (c.x as usize, c.y as usize);
        let (ox, oy) = refine(resp, x, y);
        out.push(Corner { x: c.x as f32 + ox, y: c.y as f32 + oy, response: c.response });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The response at every pixel of a tile as the module's doc defines it, one pixel at a
    /// time: window sums centre first, then mirrored pairs (all taps in order over clamped
    /// columns at the image's left and right border), rows clamped at the top and bottom.
    fn reference(g: &Gradients, win: &[f32], kind: CornerResponse, x: usize, y: usize) -> f32 {
        let (w, h) = (g.gx.width(), g.gx.height());
        let r = win.len() / 2;
        let scale = 1.0 / SUBLEVELS as f32;
        let product = |ch: usize, x: usize, y: usize| {
            let (a, b) = (g.gx.get(x, y) as f32 * scale, g.gy.get(x, y) as f32 * scale);
            [a * a, a * b, b * b][ch]
        };
        let horizontal = |ch: usize, y: usize| {
            if x >= r && x + r < w {
                (0..r).fold(win[r] * product(ch, x, y), |acc, k| {
                    acc + win[k] * (product(ch, x - r + k, y) + product(ch, x + r - k, y))
                })
            } else {
                win.iter().enumerate().fold(0.0, |acc, (k, &wk)| {
                    acc + wk * product(ch, (x as isize + k as isize - r as isize).clamp(0, w as isize - 1) as usize, y)
                })
            }
        };
        let row = |k: usize| clamp_row(y as isize + k as isize - r as isize, h);
        let [a, b, c] = std::array::from_fn(|ch| {
            (0..r).fold(win[r] * horizontal(ch, row(r)), |acc, k| {
                acc + win[k] * (horizontal(ch, row(k)) + horizontal(ch, row(2 * r - k)))
            })
        });
        response(a, b, c, kind)
    }

    #[test]
    fn every_rect_form_computes_the_reference_response_bit_for_bit() {
        let mut rng = ravs_tests::Rng(0x7a11e5);
        // Partial tiles and groups on both axes, whole groups, a frame narrower than the
        // window, and radii 1, 3, 7, 8 (the widest whose row taps AVX-512 shifts out of three
        // loads) and 10 (past the unrolled ones).
        let cases = [
            (150, 70, 1.0),
            (133, 129, 0.3),
            (200, 90, 2.2),
            (5, 64, 1.0),
            (256, 140, 1.0),
            (160, 80, 2.6),
            (140, 70, 3.2),
        ];
        for (w, h, sigma) in cases {
            let mut g = Gradients::default();
            g.resize(w, h);
            // Sobel's range at 16 sublevels, and the same sign pattern often enough for
            // strong responses.
            for p in [&mut g.gx, &mut g.gy] {
                for v in p.as_mut_slice() {
                    *v = rng.below(2 * 16320 + 1) as i16 - 16320;
                }
            }
            let win = window(sigma);
            let (tiles_x, tiles_y) = (w.div_ceil(TILE), h.div_ceil(TILE));
            let mut s = TileScratch::default();
            s.fit(win.len());
            for kind in [CornerResponse::Harris { k: 0.04 }, CornerResponse::ShiTomasi] {
                // Every rectangle of whole tiles inside a group: 1x1, 2x1, 1x2 and 2x2.
                for (gx, gy) in
                    (0..tiles_y.div_ceil(2)).flat_map(|y| (0..tiles_x.div_ceil(2)).map(move |x| (2 * x, 2 * y)))
                {
                    let (tx_end, ty_end) = ((gx + 2).min(tiles_x), (gy + 2).min(tiles_y));
                    for (tx0, tx1, ty0, ty1) in (gx..tx_end).flat_map(|a| {
                        (a + 1..=tx_end).flat_map(move |b| {
                            (gy..ty_end).flat_map(move |c| (c + 1..=ty_end).map(move |d| (a, b, c, d)))
                        })
                    }) {
                        let rect = (tx0 * TILE, (tx1 * TILE).min(w), ty0 * TILE, (ty1 * TILE).min(h));
                        check_rect(&g, &win, kind, rect, &mut s, sigma);
                    }
                }
            }
        }
    }

    /// Computes `rect` in every form the CPU has and checks each value and tile maximum
    /// against [`reference`], and that columns past the frame's edge hold f32::MIN.
    fn check_rect(g: &Gradients, win: &[f32], kind: CornerResponse, rect: Rect, s: &mut TileScratch, sigma: f32) {
        let (w, h) = (g.gx.width(), g.gx.height());
        let (x0, x1, y0, y1) = rect;
        let size = (w, h);
        let (mut out, mut rows) = (vec![0f32; GROUP * GROUP], vec![f32::NAN; ROWS_PER_GROUP]);
        let max = rect_response::<1>(g, win, kind, size, rect, GroupOut { values: &mut out, row_max: &mut rows }, s);
        let mut forms = vec![("portable", out, rows)];
        #[cfg(target_arch = "x86_64")]
        {
            type Form = unsafe fn(
                &Gradients,
                &[f32],
                CornerResponse,
                (usize, usize),
                Rect,
                GroupOut<'_>,
                &mut TileScratch,
            ) -> [f32; 4];
            let wide: [(&str, bool, Form); 2] =
                [("avx-512", crate::avx512(), compute_rect_512), ("avx2", crate::avx2(), compute_rect_256)];
            for (name, _, form) in wide.into_iter().filter(|&(_, has, _)| has) {
                let (mut out, mut rows) = (vec![0f32; GROUP * GROUP], vec![f32::NAN; ROWS_PER_GROUP]);
                // SAFETY: the CPU has the instruction set the form was compiled for (checked
                // by the filter just above).
                let m = unsafe { form(g, win, kind, size, rect, GroupOut { values: &mut out, row_max: &mut rows }, s) };
                assert_eq!(m.map(f32::to_bits), max.map(f32::to_bits), "{name}, {rect:?}: tile maxima");
                forms.push((name, out, rows));
            }
        }
        let (ox, oy) = (x0 % GROUP, y0 % GROUP);
        let mut want_max = [f32::MIN; 4];
        for y in y0..y1 {
            let mut want_rows = [f32::MIN; 4];
            for x in x0..x1 {
                let want = reference(g, win, kind, x, y);
                let q = (y % GROUP) / TILE * 2 + (x % GROUP) / TILE;
                want_max[q] = want_max[q].max(want);
                want_rows[q] = want_rows[q].max(want);
                for (name, out, _) in &forms {
                    let got = out[(y % GROUP) * GROUP + x % GROUP];
                    assert_eq!(
                        got.to_bits(),
                        want.to_bits(),
                        "{name}, {w}x{h}, σ {sigma}, {kind:?}, {rect:?}, ({x}, {y}): {got} against {want}"
                    );
                }
            }
            let edge = ox + (x1 - x0).div_ceil(TILE) * TILE;
            for (name, out, rows) in &forms {
                let past = &out[(y - y0 + oy) * GROUP + ox + x1 - x0..(y - y0 + oy) * GROUP + edge];
                assert!(past.iter().all(|&v| v == f32::MIN), "{name}, {w}x{h}, {rect:?}, row {y}: past the edge");
                // Each tile of the rectangle has its row's maximum; the others' rows are untouched.
                let pair = (y % GROUP) / TILE * 2;
                for (q, want) in want_rows.into_iter().enumerate().skip(pair).take(2) {
                    let got = rows[q * TILE + y % TILE];
                    if want > f32::MIN {
                        assert_eq!(got.to_bits(), want.to_bits(), "{name}, {rect:?}, row {y}, tile {q}: row maximum");
                    } else {
                        assert!(got.is_nan(), "{name}, {rect:?}, row {y}, tile {q}: a row outside the rectangle");
                    }
                }
            }
        }
        assert_eq!(max, want_max, "{w}x{h}, σ {sigma}, {kind:?}, {rect:?}: tile maxima");
    }

    /// A response plane of `w` x `h` computed everywhere but every `skip`-th tile (where
    /// given), with `value(x, y)` inside the frame, and its row and tile maxima.
    fn computed(w: usize, h: usize, mut value: impl FnMut(usize, usize) -> f32, skip: Option<usize>) -> Response {
        let mut resp = Response::default();
        resp.resize(w, h);
        resp.state.fill(TileState::Done);
        for t in skip.map_or(0..0, |_| 0..resp.state.len()).step_by(skip.unwrap_or(1)) {
            resp.state[t] = TileState::Skipped;
        }
        for y in 0..h.div_ceil(GROUP) * GROUP {
            for x in 0..w.div_ceil(GROUP) * GROUP {
                let i = resp.index(x, y);
                resp.values[i] = if x < w && y < h { value(x, y) } else { f32::MIN };
            }
        }
        for t in 0..resp.state.len() {
            let (x0, x1, y0, y1) = resp.rect(t);
            let start = resp.row_max_start(t);
            for y in y0..y1 {
                resp.row_max[start + y - y0] = (x0..x1).fold(f32::MIN, |m, x| m.max(resp.values[resp.index(x, y)]));
            }
            resp.tile_max[t] = resp.row_max[start..start + y1 - y0].iter().fold(f32::MIN, |m, &v| m.max(v));
        }
        resp
    }

    #[test]
    fn a_tile_maximum_beaten_across_its_edge_fails_the_search_trial_and_the_search_falls_back() {
        // One peak of 10 at a tiles' corner, 9 beside it in each of the three other tiles (no
        // peaks: the 10 beats them), and weak peaks of 2 far off: the 2nd strongest tile
        // maximum, 9, is the trial, but a single peak reaches it.
        let (c, far) = (TILE, [(20, 150), (150, 20), (170, 170)]);
        let value = |x: usize, y: usize| match (x, y) {
            _ if (x, y) == (c, c) => 10.0,
            _ if (x + 1 == c || x == c) && (y + 1 == c || y == c) => 9.0,
            _ if far.contains(&(x, y)) => 2.0,
            _ => 1.0,
        };
        let resp = &mut computed(200, 200, value, None);
        let p = CornerParams { nms_radius: 3, max_corners: 2, ..Default::default() };
        let mut scratch: Vec<CornerScratch> = (0..2).map(|_| CornerScratch::default()).collect();
        let mut got = Vec::new();
        strongest_peaks(resp, &p, 0.5, None, &mut scratch, &mut got);
        let want = [Candidate { response: 10.0, x: c as u16, y: c as u16 }, Candidate { response: 2.0, x: 150, y: 20 }];
        assert_eq!(got, want);
    }

    #[test]
    fn the_peak_search_finds_exactly_the_window_maxima_ties_included() {
        let mut rng = ravs_tests::Rng(0x9ea4);
        // Partial tiles and groups, a frame one tile high, radii 1, 3 and past a tile.
        for (w, h, r) in [(300, 200, 3), (130, 64, 1), (200, 150, 5), (140, 130, 40)] {
            // Few distinct values, so that equal neighbours are common; a few tiles not
            // computed: their neighbours' windows reach into them.
            let resp = &mut computed(w, h, |_, _| rng.below(6) as f32, Some(5));
            for floor in [0.5, 3.5] {
                // Every window maximum above the floor, strongest first (then in raster order).
                let mut all: Vec<Candidate> = (1..h - 1)
                    .flat_map(|y| (1..w - 1).map(move |x| (x, y)))
                    .filter(|&(x, y)| resp.at(x, y) > floor && is_peak(resp, x, y, r))
                    .map(|(x, y)| Candidate { response: resp.at(x, y), x: x as u16, y: y as u16 })
                    .collect();
                all.sort_unstable_by(|a, b| b.cmp(a));
                assert!(!all.is_empty(), "{w}x{h} r {r} floor {floor}");
                // All of them, and few enough that the slots' shared floor rises, ties at it
                // included.
                for max_corners in [usize::MAX >> 1, (all.len() / 2).max(1), 3, 1] {
                    for slots in [1, 2, 5] {
                        let p = CornerParams { nms_radius: r, max_corners, ..Default::default() };
                        let mut scratch: Vec<CornerScratch> = (0..slots).map(|_| CornerScratch::default()).collect();
                        let mut got = Vec::new();
                        let want = &all[..max_corners.min(all.len())];
                        let at = format!("{w}x{h} r {r} floor {floor}, {max_corners} corners, {slots} slots");
                        // Without a guess the search tries the tiles' own maxima as a floor,
                        // and falls back to `floor` where too few peaks reach it.
                        strongest_peaks(resp, &p, floor, None, &mut scratch, &mut got);
                        assert_eq!(got, want, "{at}");
                        // A guess is the caller's to check: the result stands exactly where
                        // `max_corners` peaks reach it, and then it does.
                        for guess in [1.0, 3.0, 4.0, 5.0] {
                            strongest_peaks(resp, &p, floor, Some(guess), &mut scratch, &mut got);
                            let held = reaches(&got, max_corners, guess);
                            assert_eq!(held, reaches(want, max_corners, guess), "{at}, guess {guess}");
                            if held {
                                assert_eq!(got, want, "{at}, guess {guess}");
                            }
                        }
                    }
                }
            }
        }
    }
}
