//! Separable Gaussian smoothing in fixed point.
//!
//! Both passes use integer weights that sum to 256 exactly. The horizontal pass turns 8-bit grey
//! into `u16` with 8 fractional bits; the vertical pass keeps 4 of them, so the result is in
//! 1/16 grey level ([`crate::SUBLEVELS`]). Borders replicate the edge pixel. Integer arithmetic
//! makes the result independent of the order of additions, hence of threads and devices: the
//! vector forms of the horizontal pass weigh two taps of the 8-bit pixels per instruction where
//! the weights allow it (σ from 1.5 on), the others one tap of 16-bit values, and all give the
//! same bits.

#[cfg(target_arch = "x86_64")]
use crate::avx512;
use crate::bands::{Bands, MAX_TAPS, clamp_row, ring_stride};
use crate::error::{VisionError, invalid};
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

/// Per-band scratch: a ring of horizontally filtered rows (each value h as h - 2^15 in 16
/// bits, [`BIAS`]) and one accumulator row.
#[derive(Default)]
pub(crate) struct BlurScratch {
    row: Vec<u16>,
    ring: Vec<u16>,
}

/// Ring rows hold a horizontal result h (at most 255·256) as the 16-bit signed h - 2^15, which
/// is h ^ 0x8000: the vertical pass then multiplies signed 16-bit pairs (two taps per
/// instruction), and the weights' sum of 256 adds 256·2^15 = 2^23 back.
const BIAS: u16 = 0x8000;

impl BlurScratch {
    /// Room for rows of `width` values, a widened row with `radius` values each side, and a
    /// ring of `slots` rows.
    fn fit(&mut self, width: usize, radius: usize, slots: usize) {
        self.row.resize(width + 2 * radius, 0);
        self.ring.resize(ring_stride(width) * slots, 0);
    }
}

/// Horizontal pass of one row into the ring row `out` (biased, [`BIAS`]), as [`blur_row`]
/// computes it: in AVX2 where the CPU has it (chosen at run time), else portable. `scratch`
/// holds a row widened by the kernel's radius each side; `ahead` is the next row, prefetched.
fn horizontal(src: &[u8], ahead: &[u8], w: &[u16], scratch: &mut [u16], out: &mut [u16]) {
    #[cfg(target_arch = "x86_64")]
    if crate::avx2() {
        // SAFETY: the CPU has the features `crate::avx2` checks (at run time).
        return unsafe { horizontal_avx2(src, ahead, w, scratch, out) };
    }
    horizontal_portable(src, w, scratch, out)
}

/// [`horizontal`] in AVX2 (AVX-512 where the CPU has it).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
fn horizontal_avx2(src: &[u8], ahead: &[u8], w: &[u16], wide: &mut [u16], out: &mut [u16]) {
    let n = src.len();
    let r = w.len() / 2;
    if n >= 32 && byte_pairs(w) {
        if n >= 64 && avx512() {
            // SAFETY: the CPU has AVX-512BW (checked at run time).
            return unsafe { by_radius!(r, horizontal_bytes_512(src, ahead, w, out)) };
        }
        return by_radius!(r, horizontal_bytes_256(src, ahead, w, out));
    }
    // The row widened once, with its end pixels replicated r times on each side: every tap is
    // a plain load, and the borders need no clamping.
    let wide = &mut wide[..n + 2 * r];
    wide[..r].fill(src[0] as u16);
    wide[r + n..].fill(src[n - 1] as u16);
    // A row of a wide frame is a page of its own, where the hardware prefetcher starts afresh,
    // and this pass waited on each row's first read: the next row is asked for meanwhile, one
    // line per line widened (a hint: it changes no result).
    for (i, (d, s)) in wide[r..r + n].chunks_mut(64).zip(src.chunks(64)).enumerate() {
        crate::simd::prefetch(ahead, i * 64);
        for (d, &v) in d.iter_mut().zip(s) {
            *d = v as u16;
        }
    }
    let wide = &*wide;
    if n >= 32 && avx512() {
        // SAFETY: the CPU has AVX-512BW (checked at run time).
        return unsafe { horizontal_512(wide, w, out) };
    }
    if n < 16 {
        for (x, o) in out.iter_mut().enumerate() {
            *o = w.iter().enumerate().fold(0u16, |a, (k, &wk)| a + wk * wide[x + k]) ^ BIAS;
        }
        return;
    }
    by_radius!(w.len() / 2, horizontal_blocks_256(wide, w, out))
}

/// Whether the weights `w` suit the byte form of the horizontal pass ([`horizontal_bytes_256`]):
/// each at most 127 (a signed byte), and each pair of taps 2j, 2j + 1 at most 128 together, so
/// that a pair of pixels weighted (at most 255·128) fits a signed 16-bit sum. σ 3's do (its
/// largest pair is 66), from σ 1.5 on; σ 1.2's do not (60 + 86), and take the 16-bit form.
fn byte_pairs(w: &[u16]) -> bool {
    w.iter().all(|&v| v <= 127) && w.chunks(2).all(|p| p.iter().sum::<u16>() <= 128)
}

/// Bytes of [`block_source`]'s copy: a block of 64 outputs and the taps of the widest kernel.
const PAD: usize = 64 + MAX_TAPS + 1;

/// The source bytes of the block of `lanes` outputs from column `x0` on: byte i + t is tap t of
/// output x0 + i (t in 0..=2r, and one more whose weight is 0), `lanes + 2r + 1` bytes. A
/// block away from the row's ends reads the row itself; one within r of them reads `pad`,
/// filled with the row's bytes at clamped columns (the ends replicated, as every form does).
#[inline(always)]
fn block_source<'a>(src: &'a [u8], x0: usize, r: usize, lanes: usize, pad: &'a mut [u8; PAD]) -> &'a [u8] {
    let len = lanes + 2 * r + 1;
    if x0 >= r && x0 + r + lanes < src.len() {
        return &src[x0 - r..x0 - r + len];
    }
    // Bytes i of the copy are columns x0 + i - r: those before column 0 are its value, those
    // past the end the last column's, the rest a plain copy.
    let n = src.len();
    let lead = r.saturating_sub(x0).min(len);
    let from = (x0 + lead - r).min(n);
    let copied = (n - from).min(len - lead);
    pad[..lead].fill(src[0]);
    pad[lead..lead + copied].copy_from_slice(&src[from..from + copied]);
    pad[lead + copied..len].fill(src[n - 1]);
    &pad[..len]
}

/// The weight pairs of [`horizontal_bytes_256`]: pair j holds taps 2j and 2j + 1 (0 past the
/// kernel's end) as the two signed bytes of each 16-bit lane, tap 2j in the low one.
#[inline(always)]
fn byte_pair(w: &[u16], j: usize) -> i16 {
    let tap = |t: usize| w.get(t).copied().unwrap_or(0);
    ((tap(2 * j + 1) << 8) | tap(2 * j)) as i16
}

/// [`horizontal`] from the row's bytes, for weights that pass [`byte_pairs`], radius `R` (0: the
/// weights' own, at run time), the row at least 32 pixels: `pmaddubsw` weighs two taps of 16
/// outputs at a time, straight from the bytes (no widened row), the outputs at even columns
/// from one load and those at odd columns from the next byte's. The sum is exact and the same
/// as the 16-bit form's: every pair at most 255·128, all of them at most 255·256.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
#[inline]
fn horizontal_bytes_256<const R: usize>(src: &[u8], ahead: &[u8], w: &[u16], out: &mut [u16]) {
    use std::arch::x86_64::*;
    let n = src.len();
    let r = if R == 0 { w.len() / 2 } else { R };
    assert!(n >= 32 && out.len() == n && w.len() == 2 * r + 1 && w.len() <= MAX_TAPS);
    let pairs: [__m256i; MAX_TAPS / 2 + 1] = std::array::from_fn(|j| _mm256_set1_epi16(byte_pair(w, j)));
    let bias = _mm256_set1_epi16(BIAS as i16);
    let mut pad = [0u8; PAD];
    // Blocks of 32 outputs, the last one overlapping the one before (same values).
    let last = n - 32;
    for x0 in (0..last).step_by(32).chain([last]) {
        // The next row asked for meanwhile, a line per 64 pixels (see `horizontal_avx2`).
        if x0 % 64 == 0 {
            crate::simd::prefetch(ahead, x0);
        }
        let p = block_source(src, x0, r, 32, &mut pad);
        // SAFETY: this function enables AVX2 (its callers checked the CPU). Load k reads 32
        // bytes from byte k <= 2r + 1 of `p`, which holds 32 + 2r + 1 (the slice below checks
        // it); the stores write 16 values each of out[x0..x0 + 32], x0 <= n - 32.
        unsafe {
            let p = p[..32 + 2 * r + 1].as_ptr();
            let load = |k: usize| _mm256_loadu_si256(p.add(k).cast());
            let mut even = _mm256_maddubs_epi16(load(0), pairs[0]);
            let mut odd = _mm256_maddubs_epi16(load(1), pairs[0]);
            // A plain range, unrolled for a constant R (an iterator chain was not: its sums
            // went through the stack).
            #[allow(clippy::needless_range_loop)]
            for j in 1..=r {
                // Wrapping 16-bit sums of non-negative terms whose total is under 2^16: exact.
                even = _mm256_add_epi16(even, _mm256_maddubs_epi16(load(2 * j), pairs[j]));
                odd = _mm256_add_epi16(odd, _mm256_maddubs_epi16(load(2 * j + 1), pairs[j]));
            }
            // Interleaved within 128-bit halves: lo holds outputs 0-7 and 16-23, hi 8-15 and
            // 24-31.
            let (lo, hi) = (_mm256_unpacklo_epi16(even, odd), _mm256_unpackhi_epi16(even, odd));
            let o = out.as_mut_ptr().add(x0);
            _mm256_storeu_si256(o.cast(), _mm256_xor_si256(_mm256_permute2x128_si256::<0x20>(lo, hi), bias));
            _mm256_storeu_si256(o.add(16).cast(), _mm256_xor_si256(_mm256_permute2x128_si256::<0x31>(lo, hi), bias));
        }
    }
}

/// [`horizontal_bytes_256`] in AVX-512BW: blocks of 64 outputs (the row at least 64 pixels).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512bw,bmi1,bmi2,lzcnt,popcnt")]
#[inline]
fn horizontal_bytes_512<const R: usize>(src: &[u8], ahead: &[u8], w: &[u16], out: &mut [u16]) {
    use std::arch::x86_64::*;
    let n = src.len();
    let r = if R == 0 { w.len() / 2 } else { R };
    assert!(n >= 64 && out.len() == n && w.len() == 2 * r + 1 && w.len() <= MAX_TAPS);
    let pairs: [__m512i; MAX_TAPS / 2 + 1] = std::array::from_fn(|j| _mm512_set1_epi16(byte_pair(w, j)));
    let bias = _mm512_set1_epi16(BIAS as i16);
    // Quadwords of lo and hi (8 + i for hi's) in output order: see the unpacks below.
    let first = _mm512_setr_epi64(0, 1, 8, 9, 2, 3, 10, 11);
    let second = _mm512_setr_epi64(4, 5, 12, 13, 6, 7, 14, 15);
    let mut pad = [0u8; PAD];
    let last = n - 64;
    for x0 in (0..last).step_by(64).chain([last]) {
        crate::simd::prefetch(ahead, x0);
        let p = block_source(src, x0, r, 64, &mut pad);
        // SAFETY: as in `horizontal_bytes_256`, with 64 lanes: load k reads 64 bytes from byte
        // k <= 2r + 1 of `p`, which holds 64 + 2r + 1; the stores write out[x0..x0 + 64].
        unsafe {
            let p = p[..64 + 2 * r + 1].as_ptr();
            let load = |k: usize| _mm512_loadu_si512(p.add(k).cast());
            let mut even = _mm512_maddubs_epi16(load(0), pairs[0]);
            let mut odd = _mm512_maddubs_epi16(load(1), pairs[0]);
            #[allow(clippy::needless_range_loop)]
            for j in 1..=r {
                even = _mm512_add_epi16(even, _mm512_maddubs_epi16(load(2 * j), pairs[j]));
                odd = _mm512_add_epi16(odd, _mm512_maddubs_epi16(load(2 * j + 1), pairs[j]));
            }
            // 128-bit lane q of lo holds outputs 16q..16q + 8, of hi 16q + 8..16q + 16.
            let (lo, hi) = (_mm512_unpacklo_epi16(even, odd), _mm512_unpackhi_epi16(even, odd));
            let o = out.as_mut_ptr().add(x0);
            _mm512_storeu_si512(o.cast(), _mm512_xor_si512(_mm512_permutex2var_epi64(lo, first, hi), bias));
            _mm512_storeu_si512(o.add(32).cast(), _mm512_xor_si512(_mm512_permutex2var_epi64(lo, second, hi), bias));
        }
    }
}

/// [`horizontal_avx2`]'s blocks of 16 outputs from the widened row `wide` (`out.len()` >= 16)
/// for radius `R` (0: the weights' own, at run time).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
#[inline]
fn horizontal_blocks_256<const R: usize>(wide: &[u16], w: &[u16], out: &mut [u16]) {
    use std::arch::x86_64::*;
    let n = out.len();
    let r = if R == 0 { w.len() / 2 } else { R };
    assert!(n >= 16 && wide.len() == n + 2 * r && w.len() == 2 * r + 1);
    // Blocks of 16 outputs, the last one overlapping the one before (same values) rather than
    // a scalar tail.
    let last = n - 16;
    let weights: [__m256i; MAX_TAPS / 2 + 1] =
        std::array::from_fn(|k| _mm256_set1_epi16(w.get(k).copied().unwrap_or(0) as i16));
    let (p, o) = (wide.as_ptr(), out.as_mut_ptr());
    for x0 in (0..last).step_by(16).chain([last]) {
        // SAFETY: this function enables AVX2 (its callers checked the CPU). Output x is
        // wide[x + r] filtered, its taps wide[x..=x + 2r]: for x0 <= n - 16 every load of 16
        // lanes from x0 + t (t <= 2r) ends by n + 2r = wide.len() (asserted above), every
        // store of 16 by n = out.len().
        unsafe {
            let load = |t: usize| _mm256_loadu_si256(p.add(x0 + t).cast());
            // Each folded term is at most 2·255·w[k] <= 255·256: no u16 overflow (as blur_row).
            let mut acc = _mm256_mullo_epi16(load(r), weights[r]);
            for (k, wk) in weights[..r].iter().enumerate() {
                acc = _mm256_add_epi16(acc, _mm256_mullo_epi16(_mm256_add_epi16(load(k), load(2 * r - k)), *wk));
            }
            _mm256_storeu_si256(o.add(x0).cast(), _mm256_xor_si256(acc, _mm256_set1_epi16(BIAS as i16)));
        }
    }
}

/// [`horizontal`]'s blocks with AVX-512: 32 outputs each, from the widened row `wide`
/// (`out.len()` >= 32).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512bw,bmi1,bmi2,lzcnt,popcnt")]
fn horizontal_512(wide: &[u16], w: &[u16], out: &mut [u16]) {
    by_radius!(w.len() / 2, horizontal_512_r(wide, w, out))
}

/// [`horizontal_512`] for radius `R` (0: the weights' own, at run time).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512bw,bmi1,bmi2,lzcnt,popcnt")]
#[inline]
fn horizontal_512_r<const R: usize>(wide: &[u16], w: &[u16], out: &mut [u16]) {
    use std::arch::x86_64::*;
    let n = out.len();
    let r = if R == 0 { w.len() / 2 } else { R };
    assert!(n >= 32 && wide.len() == n + 2 * r && w.len() == 2 * r + 1);
    let last = n - 32;
    let weights: [__m512i; MAX_TAPS / 2 + 1] =
        std::array::from_fn(|k| _mm512_set1_epi16(w.get(k).copied().unwrap_or(0) as i16));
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
            _mm512_storeu_si512(o.add(x0).cast(), _mm512_xor_si512(acc, _mm512_set1_epi16(BIAS as i16)));
        }
    }
}

/// Horizontal pass of one row into the ring row `out`, biased (portable form).
fn horizontal_portable(src: &[u8], w: &[u16], row: &mut [u16], out: &mut [u16]) {
    let row = &mut row[..src.len()];
    blur_row(src, w, row);
    for (d, &v) in out.iter_mut().zip(row.iter()) {
        *d = v ^ BIAS;
    }
}

/// Horizontal pass of one row: `out[x] = Σ w[k] src[clamp(x + k - r)]`, at most 255·256.
// Inlined into the band loop it vectorises worse: 2.4x slower at 4096x2160 (measured).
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
/// (taps + 7) / 8 (the whole ring, 24 rows of 8 KiB at 4096 columns, does not fit L1). With
/// AVX-512's 32 registers, 8 rows of accumulators fit; 8 rather than 4 made the pass 10-30%
/// faster at 4096x2160 (alternating runs).
pub(crate) const GROUP: usize = 8;

/// Output rows of one AVX2 sweep: 4 rows of two-vector accumulators fill most of its 16
/// registers.
#[cfg(target_arch = "x86_64")]
const GROUP_256: usize = 4;

/// Columns of one AVX2 vertical-pass block: one vector of 16-bit values per ring row.
const VBLOCK: usize = 16;

/// 256·256 = 2^16 units per grey level in; keep 16 of them: divide by 2^12, rounding. `acc`
/// is the biased sum (see [`BIAS`]).
#[inline]
fn finish(acc: i32) -> u16 {
    ((acc + (1 << 23) + 2048) >> 12) as u16
}

/// Vertical pass of `N` consecutive output rows: `out[j][x] = Σ_k w[k] in[j + k][x]`, where `in`
/// are the `taps + N - 1` ring rows from the first output's top tap on. Integer arithmetic
/// throughout, so every form gives the same bits.
fn vertical<const N: usize>(rows: &[&[u16]], w: &[u16], out: &mut [&mut [u16]; N]) {
    let width = out[0].len();
    #[cfg(target_arch = "x86_64")]
    // SAFETY: the CPU has the features `crate::avx2` checks (at run time).
    let done = if crate::avx2() { unsafe { vertical_simd(rows, w, out) } } else { 0 };
    // Without AVX2 and FMA every column takes the scalar loop below.
    #[cfg(not(target_arch = "x86_64"))]
    let done = 0;
    for x in done..width {
        for (j, o) in out.iter_mut().enumerate() {
            o[x] = finish(w.iter().enumerate().map(|(k, &wk)| wk as i32 * rows[j + k][x] as i16 as i32).sum());
        }
    }
}

/// The vector part of [`vertical`]: AVX-512 (with VNNI where there is) over blocks of 32
/// columns where the CPU has it, AVX2 over the rest; returns the columns done.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
fn vertical_simd<const N: usize>(rows: &[&[u16]], w: &[u16], out: &mut [&mut [u16]; N]) -> usize {
    let pp = pairs::<N>(w);
    let from = if avx512() {
        // SAFETY: the CPU has AVX-512F/BW, and AVX-512 VNNI for the first (checked at run
        // time).
        unsafe {
            if vnni() {
                vertical_blocks_vnni(rows, w.len(), &pp, out)
            } else {
                vertical_blocks_512(rows, w.len(), &pp, out)
            }
        }
    } else {
        0
    };
    if N <= GROUP_256 {
        vertical_blocks(rows, w.len(), &pp, out, from)
    } else {
        // Output rows GROUP_256 at a time, each from its own first tap on.
        let pp = pairs::<GROUP_256>(w);
        let mut done = from;
        for (k, part) in out.chunks_mut(GROUP_256).enumerate() {
            let part: &mut [&mut [u16]; GROUP_256] = part.try_into().expect("GROUP a multiple of GROUP_256");
            done = vertical_blocks(&rows[k * GROUP_256..], w.len(), &pp, part, from);
        }
        done
    }
}

/// Whether the CPU has AVX-512 VNNI (a multiply of 16-bit pairs and its sum in one).
#[cfg(target_arch = "x86_64")]
fn vnni() -> bool {
    std::arch::is_x86_feature_detected!("avx512vnni")
}

/// Pairs of weights for the vertical kernels, one per 32-bit lane: `pp[i]` = (wpad[i],
/// wpad[i + 1]) in its low and high half, where `wpad[k + N - 1] = w[k]` and 0 elsewhere. Ring
/// rows t and t + 1 feed output j with `pp[t + N - 1 - j]`.
#[cfg(target_arch = "x86_64")]
type Pairs = [i32; MAX_TAPS + 2 * GROUP];

/// [`Pairs`] of the weights `w` for `N` outputs.
#[cfg(target_arch = "x86_64")]
fn pairs<const N: usize>(w: &[u16]) -> Pairs {
    let mut wpad = [0i32; MAX_TAPS + 2 * GROUP + 1];
    for (k, &wk) in w.iter().enumerate() {
        wpad[k + N - 1] = wk as i32;
    }
    std::array::from_fn(|i| (wpad[i + 1] << 16) | wpad[i])
}

/// The AVX-512 vertical pass over whole blocks of 32 columns, `mac(acc, pairs, weights)` adding
/// each lane's two 16-bit products. Ring rows go in pairs (the last one with itself where the
/// rows are odd, its weight 0), interleaved so that a lane holds one column of both; every
/// pair takes every output, the weights 0 where a row is not among its taps. Returns the
/// columns done.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn vertical_blocks_wide<const N: usize>(
    rows: &[&[u16]],
    taps: usize,
    pp: &Pairs,
    out: &mut [&mut [u16]; N],
    mac: impl Fn(
        std::arch::x86_64::__m512i,
        std::arch::x86_64::__m512i,
        std::arch::x86_64::__m512i,
    ) -> std::arch::x86_64::__m512i,
) -> usize {
    use std::arch::x86_64::*;
    const BLOCK: usize = 2 * VBLOCK;
    let full = out[0].len() / BLOCK * BLOCK;
    let n = taps + N - 1;
    let rows = &rows[..n];
    // SAFETY: (the block) the caller's CPU has AVX-512F/BW; every load reads the 32 values of a
    // bounds-checked slice, every store writes the 32 values of one.
    unsafe {
        let round = _mm512_set1_epi32((1 << 23) + 2048);
        for x0 in (0..full).step_by(BLOCK) {
            let mut acc = [[_mm512_setzero_si512(); 2]; N];
            for t in (0..n).step_by(2) {
                let load = |r: &[u16]| _mm512_loadu_si512(r[x0..x0 + BLOCK].as_ptr().cast());
                let (a, b) = (load(rows[t]), load(rows[(t + 1).min(n - 1)]));
                let (lo, hi) = (_mm512_unpacklo_epi16(a, b), _mm512_unpackhi_epi16(a, b));
                for (j, acc) in acc.iter_mut().enumerate() {
                    let wv = _mm512_set1_epi32(pp[t + N - 1 - j]);
                    acc[0] = mac(acc[0], lo, wv);
                    acc[1] = mac(acc[1], hi, wv);
                }
            }
            // The unpacks and the pack both work within 128-bit lanes: columns come back in
            // order.
            for (o, a) in out.iter_mut().zip(&acc) {
                let q = a.map(|v| _mm512_srai_epi32::<12>(_mm512_add_epi32(v, round)));
                _mm512_storeu_si512(o[x0..x0 + BLOCK].as_mut_ptr().cast(), _mm512_packus_epi32(q[0], q[1]));
            }
        }
    }
    full
}

/// [`vertical_blocks_wide`] with AVX-512 VNNI: one instruction per 32 products.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512bw,avx512vnni,bmi1,bmi2,lzcnt,popcnt")]
fn vertical_blocks_vnni<const N: usize>(rows: &[&[u16]], taps: usize, pp: &Pairs, out: &mut [&mut [u16]; N]) -> usize {
    use std::arch::x86_64::*;
    // SAFETY: this function's features are the ones the kernel needs.
    unsafe { vertical_blocks_wide(rows, taps, pp, out, |acc, p, w| _mm512_dpwssd_epi32(acc, p, w)) }
}

/// [`vertical_blocks_wide`] with AVX-512BW alone: a multiply of pairs, then an add.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512bw,bmi1,bmi2,lzcnt,popcnt")]
fn vertical_blocks_512<const N: usize>(rows: &[&[u16]], taps: usize, pp: &Pairs, out: &mut [&mut [u16]; N]) -> usize {
    use std::arch::x86_64::*;
    // SAFETY: this function's features are the ones the kernel needs.
    unsafe { vertical_blocks_wide(rows, taps, pp, out, |acc, p, w| _mm512_add_epi32(acc, _mm512_madd_epi16(p, w))) }
}

/// [`vertical_blocks_wide`] in AVX2, over whole blocks of [`VBLOCK`] columns from column
/// `from` on, `N` (at most [`GROUP_256`]) rows of accumulators in registers. Returns the
/// columns done.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
fn vertical_blocks<const N: usize>(
    rows: &[&[u16]],
    taps: usize,
    pp: &Pairs,
    out: &mut [&mut [u16]; N],
    from: usize,
) -> usize {
    use std::arch::x86_64::*;
    let full = out[0].len() / VBLOCK * VBLOCK;
    let n = taps + N - 1;
    let rows = &rows[..n];
    // SAFETY: this function enables AVX2 and FMA (its caller checked the CPU); every load reads the VBLOCK values of
    // a bounds-checked slice, every store writes the VBLOCK values of one.
    unsafe {
        let round = _mm256_set1_epi32((1 << 23) + 2048);
        for x0 in (from..full).step_by(VBLOCK) {
            let mut acc = [[_mm256_setzero_si256(); 2]; N];
            for t in (0..n).step_by(2) {
                let load = |r: &[u16]| _mm256_loadu_si256(r[x0..x0 + VBLOCK].as_ptr().cast());
                let (a, b) = (load(rows[t]), load(rows[(t + 1).min(n - 1)]));
                let (lo, hi) = (_mm256_unpacklo_epi16(a, b), _mm256_unpackhi_epi16(a, b));
                for (j, acc) in acc.iter_mut().enumerate() {
                    let wv = _mm256_set1_epi32(pp[t + N - 1 - j]);
                    acc[0] = _mm256_add_epi32(acc[0], _mm256_madd_epi16(lo, wv));
                    acc[1] = _mm256_add_epi32(acc[1], _mm256_madd_epi16(hi, wv));
                }
            }
            for (o, a) in out.iter_mut().zip(&acc) {
                let q = a.map(|v| _mm256_srai_epi32::<12>(_mm256_add_epi32(v, round)));
                _mm256_storeu_si256(o[x0..x0 + VBLOCK].as_mut_ptr().cast(), _mm256_packus_epi32(q[0], q[1]));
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
/// Inlined into each instruction-set form of its caller.
#[inline(always)]
pub(crate) fn blur_rows(
    src: &GreyView<'_>,
    k: &GaussianKernel,
    rows: std::ops::Range<usize>,
    s: &mut BlurScratch,
    sink: &mut impl RowSink,
) {
    let w = src.width();
    let (kw, radius) = k.support();
    let r = radius as isize;
    let taps = kw.len();
    // The ring holds the rows of one group of outputs.
    let slots = taps + GROUP - 1;
    s.fit(w, radius, slots);
    let stride = ring_stride(w);
    let first = rows.start as isize - r;
    let weights = kw;
    let mut next = first;
    let mut y = rows.start;
    while y < rows.end {
        // Whole groups, then half groups, then single rows at the band's end.
        let n = [GROUP, GROUP / 2, 1].into_iter().find(|&n| rows.end - y >= n).expect("a row is left");
        // Filter horizontally every source row this group needs that is not in the ring yet.
        while next <= (y + n - 1) as isize + r {
            let slot = (next - first) as usize % slots;
            let row = |y: isize| src.row(clamp_row(y, src.height()));
            horizontal(row(next), row(next + 1), kw, &mut s.row, &mut s.ring[slot * stride..][..w]);
            next += 1;
        }
        let ring: [&[u16]; MAX_TAPS + GROUP] = std::array::from_fn(|t| {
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
    out.as_mut_slice().par_chunks_mut(bands.rows * w).zip(scratch[..bands.count].par_iter_mut()).enumerate().for_each(
        |(b, (band, s))| {
            let rows = bands.range(b);
            blur_rows(src, k, rows.clone(), s, &mut BandSink { band, start: rows.start, w });
        },
    );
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

#[cfg(all(test, target_arch = "x86_64"))]
mod tests {
    use super::*;

    /// Each vector form of the horizontal pass this CPU has, and the one it runs, against the
    /// portable one, for every radius the forms unroll as a constant (1 to 9) and two past
    /// them, on rows of whole and partial blocks.
    #[test]
    fn horizontal_forms_equal_the_portable_row() {
        let mut rng = ravs_tests::Rng(5);
        let (mut radii, mut bytes) = (Vec::new(), 0);
        for sigma in [0.3, 0.6, 0.9, 1.2, 1.5, 1.8, 2.2, 2.6, 3.0, 3.4, 4.0, 5.0, 10.0] {
            let k = GaussianKernel::new(sigma).unwrap();
            let (w, _) = k.support();
            let r = w.len() / 2;
            radii.push(r);
            for n in [32, 47, 100, 333] {
                let src: Vec<u8> = (0..n).map(|_| rng.below(256) as u8).collect();
                let (mut row, mut want) = (vec![0u16; n], vec![0u16; n]);
                horizontal_portable(&src, w, &mut row, &mut want);
                let (mut wide, mut got) = (vec![0u16; n + w.len()], vec![0u16; n]);
                horizontal(&src, &src, w, &mut wide, &mut got);
                assert_eq!(got, want, "σ {sigma} (radius {r}), {n} pixels, the form this CPU runs");
                // The row widened as `horizontal_avx2` widens it: its ends replicated r times.
                let mut wide = vec![src[0] as u16; r];
                wide.extend(src.iter().map(|&v| v as u16));
                wide.extend(std::iter::repeat_n(src[n - 1] as u16, r));
                if crate::avx2() {
                    let mut got = vec![0u16; n];
                    // SAFETY: the CPU has the features `crate::avx2` checks (just above).
                    unsafe { by_radius!(r, horizontal_blocks_256(&wide, w, &mut got)) };
                    assert_eq!(got, want, "σ {sigma} (radius {r}), {n} pixels, AVX2");
                }
                if avx512() {
                    let mut got = vec![0u16; n];
                    // SAFETY: the CPU has AVX-512F/BW (checked just above).
                    unsafe { horizontal_512(&wide, w, &mut got) };
                    assert_eq!(got, want, "σ {sigma} (radius {r}), {n} pixels, AVX-512");
                }
                if byte_pairs(w) {
                    bytes += 1;
                    if crate::avx2() {
                        let mut got = vec![0u16; n];
                        // SAFETY: the CPU has the features `crate::avx2` checks (just above).
                        unsafe { by_radius!(r, horizontal_bytes_256(&src, &src, w, &mut got)) };
                        assert_eq!(got, want, "σ {sigma} (radius {r}), {n} pixels, AVX2 from bytes");
                    }
                    if avx512() && n >= 64 {
                        let mut got = vec![0u16; n];
                        // SAFETY: the CPU has AVX-512F/BW (checked just above).
                        unsafe { by_radius!(r, horizontal_bytes_512(&src, &src, w, &mut got)) };
                        assert_eq!(got, want, "σ {sigma} (radius {r}), {n} pixels, AVX-512 from bytes");
                    }
                }
            }
        }
        radii.sort_unstable();
        radii.dedup();
        assert!((1..=9).all(|r| radii.contains(&r)) && radii.iter().filter(|&&r| r > 9).count() >= 2, "{radii:?}");
        // The byte forms ran from σ 1.5 on (σ 1.2's centre pair, 60 + 86, is over 128), the
        // widest kernel (σ 10, 61 taps) among them.
        assert_eq!(bytes, 4 * 9, "kernels the byte forms took");
    }

    /// The byte forms' source copy at a row's ends: every pixel of a short row, each end
    /// replicated, whatever the block's start.
    #[test]
    fn byte_blocks_replicate_the_row_ends() {
        let src: Vec<u8> = (1..=40).collect();
        let mut pad = [0u8; PAD];
        for (x0, r) in [(0, 4), (3, 4), (8, 4), (0, 30), (2, 30), (9, 2)] {
            let got = block_source(&src, x0, r, 32, &mut pad).to_vec();
            let want: Vec<u8> = (0..33 + 2 * r).map(|i| src[(x0 + i).saturating_sub(r).min(39)]).collect();
            assert_eq!(got, want, "block at {x0}, radius {r}");
        }
        assert_eq!(block_source(&src, 4, 2, 32, &mut pad).as_ptr(), src[2..].as_ptr(), "an inner block reads the row");
    }

    /// Each vector form of the vertical pass against the scalar sum, on every biased value's
    /// extremes and random ones, for a group, half a group and one row, short and long kernels.
    #[test]
    fn vertical_kernels_equal_the_integer_sum() {
        if !crate::avx2() {
            eprintln!("no AVX2 on this CPU: only the portable form runs, and other tests cover it");
            return;
        }
        let mut rng = ravs_tests::Rng(3);
        let width = 96;
        for sigma in [3.0, 1.0, 0.2] {
            let k = GaussianKernel::new(sigma).unwrap();
            let (w, _) = k.support();
            let rows: Vec<Vec<u16>> = (0..w.len() + GROUP)
                .map(|_| {
                    (0..width)
                        .map(|_| match rng.below(4) {
                            0 => BIAS,
                            1 => BIAS ^ 0xFF00,
                            _ => (rng.below(65281) as u16) ^ BIAS,
                        })
                        .collect()
                })
                .collect();
            let rows: Vec<&[u16]> = rows.iter().map(|r| &r[..]).collect();
            fn check<const N: usize>(rows: &[&[u16]], w: &[u16], width: usize, sigma: f32) {
                let want: Vec<Vec<u16>> = (0..N)
                    .map(|j| {
                        (0..width)
                            .map(|x| {
                                finish(
                                    w.iter().enumerate().map(|(k, &wk)| wk as i32 * rows[j + k][x] as i16 as i32).sum(),
                                )
                            })
                            .collect()
                    })
                    .collect();
                let mut forms: Vec<(&str, Vec<Vec<u16>>)> = Vec::new();
                let mut run = |name, f: &dyn Fn(&mut [&mut [u16]; N]) -> usize| {
                    let mut out = vec![vec![0u16; width]; N];
                    let mut refs: [&mut [u16]; N] =
                        out.iter_mut().map(|o| &mut o[..]).collect::<Vec<_>>().try_into().unwrap();
                    assert_eq!(f(&mut refs), width, "{name} does every column of {width}");
                    forms.push((name, out));
                };
                if N <= GROUP_256 {
                    // SAFETY: the CPU has the features `crate::avx2` checks (above).
                    run("avx2", &|o| unsafe { vertical_blocks(rows, w.len(), &pairs::<N>(w), o, 0) });
                }
                if avx512() {
                    // SAFETY: the CPU has AVX-512F/BW (checked), and VNNI for that form.
                    run("avx-512", &|o| unsafe { vertical_blocks_512(rows, w.len(), &pairs::<N>(w), o) });
                    if vnni() {
                        // SAFETY: VNNI as well (checked).
                        run("vnni", &|o| unsafe { vertical_blocks_vnni(rows, w.len(), &pairs::<N>(w), o) });
                    }
                }
                for (name, got) in forms {
                    assert_eq!(got, want, "{name}, {N} rows, sigma {sigma}");
                }
            }
            check::<GROUP>(&rows, w, width, sigma);
            check::<{ GROUP / 2 }>(&rows, w, width, sigma);
            check::<1>(&rows, w, width, sigma);
        }
    }
}
