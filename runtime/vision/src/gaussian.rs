//! Separable Gaussian smoothing in fixed point.
//!
//! Both passes use integer weights that sum to 256 exactly. The horizontal pass turns 8-bit grey
//! into `u16` with 8 fractional bits; the vertical pass keeps 4 of them, so the result is in
//! 1/16 grey level ([`crate::SUBLEVELS`]). Borders replicate the edge pixel. Integer arithmetic
//! makes the result independent of the order of additions, hence of threads and devices.

use crate::bands::{clamp_row, ring_stride, Bands, MAX_TAPS};
#[cfg(all(target_feature = "avx2", target_feature = "fma"))]
use crate::avx512;
use crate::error::{invalid, VisionError};
use crate::image::{GreyView, Plane};
use rayon::prelude::*;

/// Largest supported σ (radius 30).
pub const MAX_SIGMA: f32 = 10.0;

/// A 1-D Gaussian of radius ceil(3σ) as integer weights summing to 256.
#[derive(Clone, Debug, PartialEq)]
pub struct GaussianKernel {
    weights: Vec<u16>,
    radius: usize,
}

impl GaussianKernel {
    /// Samples exp(-x²/2σ²) at integer x in [-ceil(3σ), ceil(3σ)] and rounds to sum 256.
    pub fn new(sigma: f32) -> Result<Self, VisionError> {
        if !(sigma.is_finite() && sigma > 0.0 && sigma <= MAX_SIGMA) {
            return Err(invalid("sigma", sigma, "a number in (0, 10]"));
        }
        let radius = (3.0 * sigma).ceil() as usize;
        let raw: Vec<f64> = (0..=2 * radius)
            .map(|i| {
                let x = i as f64 - radius as f64;
                (-x * x / (2.0 * sigma as f64 * sigma as f64)).exp()
            })
            .collect();
        let total: f64 = raw.iter().sum();
        let mut weights: Vec<u16> = raw.iter().map(|w| (w / total * 256.0).round() as u16).collect();
        // Rounding may miss 256 by a few units; the centre absorbs the difference so that a flat
        // image stays exactly flat.
        let sum: i32 = weights.iter().map(|&w| w as i32).sum();
        weights[radius] = (weights[radius] as i32 + 256 - sum) as u16;
        Ok(Self { weights, radius })
    }

    /// Integer weights, `2 * radius + 1` of them, summing to 256.
    pub fn weights(&self) -> &[u16] {
        &self.weights
    }

    /// Half-width of the kernel.
    pub fn radius(&self) -> usize {
        self.radius
    }

    /// The weights without their zero ends (σ = 3 rounds its outermost taps to 0), and the
    /// radius they span: the passes filter with these, same bits, fewer multiplications.
    fn support(&self) -> (&[u16], usize) {
        let lead = self.weights.iter().take_while(|&&v| v == 0).count();
        let zeros = lead.min(self.weights.iter().rev().take_while(|&&v| v == 0).count());
        (&self.weights[zeros..self.weights.len() - zeros], self.radius - zeros)
    }
}

/// Per-band scratch: a ring of horizontally filtered rows and one accumulator row.
#[derive(Default)]
pub(crate) struct BlurScratch {
    row: Vec<u16>,
    ring: Vec<f32>,
}

impl BlurScratch {
    /// Room for rows of `width` values, a widened row with `radius` values each side, and a
    /// ring of `slots` rows.
    fn fit(&mut self, width: usize, radius: usize, slots: usize) {
        self.row.resize(width + 2 * radius, 0);
        self.ring.resize(ring_stride(width) * slots, 0.0);
    }
}

/// Horizontal pass of one row into the f32 ring row `out`, as [`blur_row`] computes it.
#[cfg(target_feature = "avx2")]
fn horizontal(src: &[u8], w: &[u16], wide: &mut [u16], out: &mut [f32]) {
    use std::arch::x86_64::*;
    let n = src.len();
    let r = w.len() / 2;
    // The row widened once, with its end pixels replicated r times on each side: every tap is
    // a plain load, and the borders need no clamping.
    let wide = &mut wide[..n + 2 * r];
    wide[..r].fill(src[0] as u16);
    wide[r + n..].fill(src[n - 1] as u16);
    for (d, &v) in wide[r..r + n].iter_mut().zip(src) {
        *d = v as u16;
    }
    let wide = &*wide;
    #[cfg(target_feature = "fma")]
    if n >= 32 && avx512() {
        // SAFETY: the CPU has AVX-512BW (checked at run time).
        return unsafe { horizontal_512(wide, w, out) };
    }
    if n < 16 {
        for (x, o) in out.iter_mut().enumerate() {
            *o = w.iter().enumerate().fold(0u16, |a, (k, &wk)| a + wk * wide[x + k]) as f32;
        }
        return;
    }
    // Blocks of 16 outputs, the last one overlapping the one before (same values) rather than
    // a scalar tail.
    let last = n - 16;
    // SAFETY (all of the block below): AVX2 is enabled at compile time (the cfg). Output x is
    // wide[x + r] filtered, its taps wide[x..=x + 2r]: for x0 <= n - 16 every load of 16 lanes
    // from x0 + t (t <= 2r) ends by n + 2r = wide.len(), every store of 8 by n = out.len().
    unsafe {
        let weights: [__m256i; MAX_TAPS / 2 + 1] = std::array::from_fn(|k| _mm256_set1_epi16(w.get(k).copied().unwrap_or(0) as i16));
        let (p, o) = (wide.as_ptr(), out.as_mut_ptr());
        assert!(wide.len() == n + 2 * r && out.len() == n);
        for x0 in (0..last).step_by(16).chain([last]) {
            let load = |t: usize| _mm256_loadu_si256(p.add(x0 + t).cast());
            // Each folded term is at most 2·255·w[k] <= 255·256: no u16 overflow (as blur_row).
            let mut acc = _mm256_mullo_epi16(load(r), weights[r]);
            for (k, wk) in weights[..r].iter().enumerate() {
                acc = _mm256_add_epi16(acc, _mm256_mullo_epi16(_mm256_add_epi16(load(k), load(2 * r - k)), *wk));
            }
            _mm256_storeu_ps(o.add(x0), _mm256_cvtepi32_ps(_mm256_cvtepu16_epi32(_mm256_castsi256_si128(acc))));
            _mm256_storeu_ps(o.add(x0 + 8), _mm256_cvtepi32_ps(_mm256_cvtepu16_epi32(_mm256_extracti128_si256::<1>(acc))));
        }
    }
}

/// [`horizontal`]'s blocks with AVX-512: 32 outputs each, from the widened row `wide`
/// (`out.len()` >= 32).
#[cfg(all(target_feature = "avx2", target_feature = "fma"))]
#[target_feature(enable = "avx512f,avx512bw")]
fn horizontal_512(wide: &[u16], w: &[u16], out: &mut [f32]) {
    use std::arch::x86_64::*;
    let n = out.len();
    let r = w.len() / 2;
    assert!(n >= 32 && wide.len() == n + 2 * r);
    let last = n - 32;
    let weights: [__m512i; MAX_TAPS / 2 + 1] = std::array::from_fn(|k| _mm512_set1_epi16(w.get(k).copied().unwrap_or(0) as i16));
    let (p, o) = (wide.as_ptr(), out.as_mut_ptr());
    for x0 in (0..last).step_by(32).chain([last]) {
        // SAFETY: as in `horizontal`, with 32 lanes: for x0 <= n - 32 every load from x0 + t
        // (t <= 2r) ends by n + 2r = wide.len(), and the stores end by n = out.len().
        unsafe {
            let load = |t: usize| _mm512_loadu_si512(p.add(x0 + t).cast());
            let mut acc = _mm512_mullo_epi16(load(r), weights[r]);
            for (k, wk) in weights[..r].iter().enumerate() {
                acc = _mm512_add_epi16(acc, _mm512_mullo_epi16(_mm512_add_epi16(load(k), load(2 * r - k)), *wk));
            }
            _mm512_storeu_ps(o.add(x0), _mm512_cvtepi32_ps(_mm512_cvtepu16_epi32(_mm512_castsi512_si256(acc))));
            _mm512_storeu_ps(o.add(x0 + 16), _mm512_cvtepi32_ps(_mm512_cvtepu16_epi32(_mm512_extracti64x4_epi64::<1>(acc))));
        }
    }
}

/// Horizontal pass of one row into the f32 ring row `out` (portable form).
#[cfg(not(target_feature = "avx2"))]
fn horizontal(src: &[u8], w: &[u16], row: &mut [u16], out: &mut [f32]) {
    let row = &mut row[..src.len()];
    blur_row(src, w, row);
    for (d, &v) in out.iter_mut().zip(row.iter()) {
        *d = v as f32;
    }
}

/// Horizontal pass of one row: `out[x] = Σ w[k] src[clamp(x + k - r)]`, at most 255·256.
// Inlined into the band loop it vectorises worse: 2.4x slower at 4096x2160 (measured).
#[cfg_attr(target_feature = "avx2", allow(dead_code))]
#[inline(never)]
fn blur_row(src: &[u8], w: &[u16], out: &mut [u16]) {
    let n = src.len();
    let r = w.len() / 2;
    if n > 2 * r {
        // Interior without clamping, symmetric taps folded, so the loops vectorise. Each folded
        // term is at most 2·255·w[k] <= 255·256: two mirrored weights never exceed 256 together.
        let m = n - 2 * r;
        let body = &mut out[r..n - r];
        for (o, &p) in body.iter_mut().zip(&src[r..r + m]) {
            *o = w[r] * p as u16;
        }
        for k in 0..r {
            let (a, b) = (&src[k..k + m], &src[2 * r - k..2 * r - k + m]);
            for ((o, &p), &q) in body.iter_mut().zip(a).zip(b) {
                *o += w[k] * (p as u16 + q as u16);
            }
        }
    }
    let border = (0..r.min(n)).chain(n.saturating_sub(r).max(r.min(n))..n);
    for x in border {
        let mut acc = 0u16;
        for (k, &wk) in w.iter().enumerate() {
            let sx = (x as isize + k as isize - r as isize).clamp(0, n as isize - 1) as usize;
            acc += wk * src[sx] as u16;
        }
        out[x] = acc;
    }
}

/// Output rows the vertical pass computes from one sweep over the ring: each ring row loaded
/// serves this many outputs, which cuts the pass's L2 traffic from `taps` rows per output row to
/// (taps + 7) / 8 (the whole ring, 24 rows of 16 KiB at 4096 columns, does not fit L1). With
/// AVX-512's 32 registers, 8 rows of accumulators fit; 8 rather than 4 made the pass 10-30%
/// faster at 4096x2160 (alternating runs).
pub(crate) const GROUP: usize = 8;

/// Output rows of one AVX2 sweep: 4 rows of two-vector accumulators fill most of its 16
/// registers.
#[cfg(all(target_feature = "avx2", target_feature = "fma"))]
const GROUP_256: usize = 4;

/// Columns of one vertical-pass block: two AVX2 vectors per output row, so `GROUP_256` rows of
/// accumulators stay in registers.
#[cfg_attr(not(all(target_feature = "avx2", target_feature = "fma")), allow(dead_code))]
const VBLOCK: usize = 16;

/// 256·256 = 2^16 units per grey level in; keep 16 of them: divide by 2^12, rounding. The
/// floored value is an integer below 2^16; adding 2^23 puts it in the mantissa (a saturating
/// cast would not vectorise).
#[inline]
fn finish(a: f32) -> u16 {
    ((((a + 2048.0) * (1.0 / 4096.0)).floor() + 8_388_608.0).to_bits() - 0x4B00_0000) as u16
}

/// Vertical pass of `N` consecutive output rows: `out[j][x] = Σ_k w[k] in[j + k][x]`, where `in`
/// are the `taps + N - 1` ring rows from the first output's top tap on. Every partial sum is an
/// integer below 255·256·256 < 2^24, so f32 (with fused multiply-adds) is exact and matches
/// integer arithmetic bit for bit, while multiplying faster than 32-bit integers.
fn vertical<const N: usize>(rows: &[&[f32]], w: &[f32], out: &mut [&mut [u16]; N]) {
    let width = out[0].len();
    #[cfg(all(target_feature = "avx2", target_feature = "fma"))]
    let done = {
        // SAFETY: the CPU has AVX-512F (checked at run time).
        let from = if avx512() { unsafe { vertical_blocks_512(rows, w.len(), &padded::<N>(w), out) } } else { 0 };
        if N <= GROUP_256 {
            vertical_blocks(rows, w.len(), &padded::<N>(w), out, from)
        } else {
            // Output rows GROUP_256 at a time, each from its own first tap on.
            let wpad = padded::<GROUP_256>(w);
            let mut done = from;
            for (k, part) in out.chunks_mut(GROUP_256).enumerate() {
                let part: &mut [&mut [u16]; GROUP_256] = part.try_into().expect("GROUP a multiple of GROUP_256");
                done = vertical_blocks(&rows[k * GROUP_256..], w.len(), &wpad, part, from);
            }
            done
        }
    };
    // Without AVX2 and FMA every column takes the scalar loop below.
    #[cfg(not(all(target_feature = "avx2", target_feature = "fma")))]
    let done = 0;
    for x in done..width {
        for (j, o) in out.iter_mut().enumerate() {
            o[x] = finish(w.iter().enumerate().fold(0.0, |a, (k, &wk)| wk.mul_add(rows[j + k][x], a)));
        }
    }
}

/// Weights padded with zeros for the vertical kernels.
#[cfg(all(target_feature = "avx2", target_feature = "fma"))]
type Padded = [f32; MAX_TAPS + 2 * GROUP];

/// `wpad[k + N - 1] = w[k]`, zero outside: input row t feeds output j with weight
/// `wpad[t + N - 1 - j]`.
#[cfg(all(target_feature = "avx2", target_feature = "fma"))]
fn padded<const N: usize>(w: &[f32]) -> Padded {
    let mut wpad = [0f32; MAX_TAPS + 2 * GROUP];
    wpad[N - 1..N - 1 + w.len()].copy_from_slice(w);
    wpad
}

/// Calls `step(t, outputs)` for each of the `taps + n - 1` input rows of `n` output rows, with
/// the outputs that row feeds (t + 1 - taps..=t, those that exist): all `n` in the middle, a
/// triangle at each end, so that no zero weight is multiplied.
#[cfg(all(target_feature = "avx2", target_feature = "fma"))]
#[inline(always)]
fn sweep(taps: usize, n: usize, mut step: impl FnMut(usize, std::ops::Range<usize>)) {
    if taps >= n - 1 {
        for t in 0..n - 1 {
            step(t, 0..t + 1);
        }
        for t in n - 1..taps {
            step(t, 0..n);
        }
        for t in taps..taps + n - 1 {
            step(t, t + 1 - taps..n);
        }
    } else {
        // A kernel shorter than the group: every row with every output, through wpad's zeros.
        for t in 0..taps + n - 1 {
            step(t, 0..n);
        }
    }
}

/// [`vertical_blocks`] with AVX-512: blocks of twice the columns. Returns the columns done.
#[cfg(all(target_feature = "avx2", target_feature = "fma"))]
#[target_feature(enable = "avx512f")]
fn vertical_blocks_512<const N: usize>(rows: &[&[f32]], taps: usize, wpad: &Padded, out: &mut [&mut [u16]; N]) -> usize {
    use std::arch::x86_64::*;
    const BLOCK: usize = 2 * VBLOCK;
    let full = out[0].len() / BLOCK * BLOCK;
    let rows = &rows[..taps + N - 1];
    let (half, scale) = (_mm512_set1_ps(2048.0), _mm512_set1_ps(1.0 / 4096.0));
    for x0 in (0..full).step_by(BLOCK) {
        let mut acc = [[_mm512_setzero_ps(); 2]; N];
        sweep(taps, N, |t, outputs| {
            let row = &rows[t][x0..x0 + BLOCK];
            // SAFETY: two loads of 16 values from a slice of 32.
            let (v0, v1) = unsafe { (_mm512_loadu_ps(row.as_ptr()), _mm512_loadu_ps(row.as_ptr().add(16))) };
            for j in outputs {
                let wt = _mm512_set1_ps(wpad[t + N - 1 - j]);
                acc[j][0] = _mm512_fmadd_ps(wt, v0, acc[j][0]);
                acc[j][1] = _mm512_fmadd_ps(wt, v1, acc[j][1]);
            }
        });
        // `finish` on 32 lanes, as in vertical_blocks; the values fit 16 bits, so the
        // narrowing keeps them.
        for (o, a) in out.iter_mut().zip(&acc) {
            let o = &mut o[x0..x0 + BLOCK];
            for (h, v) in a.iter().enumerate() {
                let q = _mm512_cvtps_epi32(_mm512_roundscale_ps::<{ _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC }>(_mm512_mul_ps(_mm512_add_ps(*v, half), scale)));
                // SAFETY: a store of 16 values into a slice of 32.
                unsafe { _mm256_storeu_si256(o.as_mut_ptr().add(16 * h).cast(), _mm512_cvtepi32_epi16(q)) };
            }
        }
    }
    full
}

/// The vectorised part of [`vertical`] for a kernel of `taps` weights, padded as [`padded`]:
/// whole blocks of [`VBLOCK`] columns from column `from` on, `N` (at most [`GROUP_256`]) rows
/// of accumulators in registers (LLVM leaves this loop nest scalar). Returns the columns done.
#[cfg(all(target_feature = "avx2", target_feature = "fma"))]
fn vertical_blocks<const N: usize>(rows: &[&[f32]], taps: usize, wpad: &Padded, out: &mut [&mut [u16]; N], from: usize) -> usize {
    use std::arch::x86_64::*;
    let full = out[0].len() / VBLOCK * VBLOCK;
    let rows = &rows[..taps + N - 1];
    for x0 in (from..full).step_by(VBLOCK) {
        // SAFETY: AVX2 and FMA are enabled at compile time (the cfg); every load reads the
        // VBLOCK values of a bounds-checked slice, every store writes the VBLOCK values of one.
        unsafe {
            let mut acc = [[_mm256_setzero_ps(); 2]; N];
            sweep(taps, N, |t, outputs| {
                let p = rows[t][x0..x0 + VBLOCK].as_ptr();
                let (v0, v1) = (_mm256_loadu_ps(p), _mm256_loadu_ps(p.add(8)));
                for j in outputs {
                    let wt = _mm256_set1_ps(wpad[t + N - 1 - j]);
                    acc[j][0] = _mm256_fmadd_ps(wt, v0, acc[j][0]);
                    acc[j][1] = _mm256_fmadd_ps(wt, v1, acc[j][1]);
                }
            });
            // `finish` on 16 lanes: the floored values are integers below 2^16, so the
            // conversion is exact and the unsigned pack never saturates.
            let (half, scale) = (_mm256_set1_ps(2048.0), _mm256_set1_ps(1.0 / 4096.0));
            for (o, a) in out.iter_mut().zip(&acc) {
                let q = a.map(|v| _mm256_cvtps_epi32(_mm256_floor_ps(_mm256_mul_ps(_mm256_add_ps(v, half), scale))));
                let packed = _mm256_permute4x64_epi64::<0b11_01_10_00>(_mm256_packus_epi32(q[0], q[1]));
                _mm256_storeu_si256(o[x0..x0 + VBLOCK].as_mut_ptr().cast(), packed);
            }
        }
    }
    full
}

/// Where [`blur_rows`] puts the smoothed rows: `N` output rows from `y` on, then told they are
/// filled.
pub(crate) trait RowSink {
    /// The `N` rows y..y + N to write.
    fn rows<const N: usize>(&mut self, y: usize) -> [&mut [u16]; N];
    /// Rows y..y + n are written.
    fn filled(&mut self, y: usize, n: usize);
}

/// The rows of one band of an output plane.
struct BandSink<'a> {
    band: &'a mut [u16],
    start: usize,
    w: usize,
}

impl RowSink for BandSink<'_> {
    fn rows<const N: usize>(&mut self, y: usize) -> [&mut [u16]; N] {
        let o = (y - self.start) * self.w;
        let w = self.w;
        self.band.get_disjoint_mut(std::array::from_fn(|j| o + j * w..o + (j + 1) * w)).expect("rows inside the band")
    }

    fn filled(&mut self, _: usize, _: usize) {}
}

/// Smooths rows `rows` of `src` (borders replicated) and hands them to `sink` in order, in
/// groups of [`GROUP`] rows while a whole group remains, then of half that, then one by one.
pub(crate) fn blur_rows(src: &GreyView<'_>, k: &GaussianKernel, rows: std::ops::Range<usize>, s: &mut BlurScratch, sink: &mut impl RowSink) {
    let w = src.width();
    let (kw, radius) = k.support();
    let r = radius as isize;
    let taps = kw.len();
    // The ring holds the rows of one group of outputs.
    let slots = taps + GROUP - 1;
    s.fit(w, radius, slots);
    let stride = ring_stride(w);
    let first = rows.start as isize - r;
    let weights: [f32; MAX_TAPS] = std::array::from_fn(|t| kw.get(t).copied().unwrap_or(0) as f32);
    let weights = &weights[..taps];
    let mut next = first;
    let mut y = rows.start;
    while y < rows.end {
        // Whole groups, then half groups, then single rows at the band's end.
        let n = [GROUP, GROUP / 2, 1].into_iter().find(|&n| rows.end - y >= n).expect("a row is left");
        // Filter horizontally every source row this group needs that is not in the ring yet.
        while next <= (y + n - 1) as isize + r {
            let slot = (next - first) as usize % slots;
            horizontal(src.row(clamp_row(next, src.height())), kw, &mut s.row, &mut s.ring[slot * stride..][..w]);
            next += 1;
        }
        let ring: [&[f32]; MAX_TAPS + GROUP] = std::array::from_fn(|t| {
            let slot = (y as isize - r + t as isize - first).rem_euclid(slots as isize) as usize;
            &s.ring[slot * stride..][..w]
        });
        match n {
            GROUP => vertical::<GROUP>(&ring, weights, &mut sink.rows::<GROUP>(y)),
            1 => vertical::<1>(&ring, weights, &mut sink.rows::<1>(y)),
            _ => vertical::<{ GROUP / 2 }>(&ring, weights, &mut sink.rows::<{ GROUP / 2 }>(y)),
        }
        sink.filled(y, n);
        y += n;
    }
}

/// Smooths `src` into `out` (1/16 grey level), bands of rows in parallel.
pub(crate) fn gaussian_blur_into(
    src: &GreyView<'_>,
    k: &GaussianKernel,
    bands: &Bands,
    scratch: &mut [BlurScratch],
    out: &mut Plane<u16>,
) {
    let w = src.width();
    out.resize(w, src.height());
    out.as_mut_slice()
        .par_chunks_mut(bands.rows * w)
        .zip(scratch[..bands.count].par_iter_mut())
        .enumerate()
        .for_each(|(b, (band, s))| {
            let rows = bands.range(b);
            blur_rows(src, k, rows.clone(), s, &mut BandSink { band, start: rows.start, w });
        });
}

/// Smooths `src` with a Gaussian of `sigma`: the one-call form, allocating its own buffers.
pub fn gaussian_blur(src: &GreyView<'_>, sigma: f32) -> Result<Plane<u16>, VisionError> {
    let k = GaussianKernel::new(sigma)?;
    let bands = Bands::new(src.height(), rayon::current_num_threads(), 4);
    let mut scratch: Vec<BlurScratch> = (0..bands.count).map(|_| BlurScratch::default()).collect();
    let mut out = Plane::new(src.width(), src.height());
    gaussian_blur_into(src, &k, &bands, &mut scratch, &mut out);
    Ok(out)
}
