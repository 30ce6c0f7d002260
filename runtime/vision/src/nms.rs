//! Non-maximum suppression along the quantised gradient direction.
//!
//! A pixel survives when its magnitude is greater than the neighbour behind it and at least the
//! one ahead of it along its sector, so a plateau two pixels wide keeps exactly one. The one-pixel
//! frame of the image never survives: its neighbours are not all real.

use crate::bands::Bands;
use crate::gradient::Gradients;
use crate::image::Plane;
use crate::otsu::Histogram;
use rayon::prelude::*;

/// Neighbour offsets (dx, dy) ahead along each sector; the one behind is the negation.
pub const SECTOR_STEP: [(isize, isize); 4] = [(1, 0), (1, 1), (0, 1), (1, -1)];

fn nms_band(g: &Gradients, rows: std::ops::Range<usize>, out: &mut [u16], hist: &mut Histogram) {
    let (w, h) = (g.mag.width(), g.mag.height());
    hist.clear();
    for y in rows.clone() {
        let o = &mut out[(y - rows.start) * w..][..w];
        if y == 0 || y + 1 == h {
            o.fill(0);
            continue;
        }
        suppress_row(g.mag.row(y - 1), g.mag.row(y), g.mag.row(y + 1), g.dir.row(y), o);
        // Counted while the row is still in L1.
        hist.add_nonzero(o);
    }
}

/// Non-maximum suppression of one row that is not on the frame's top or bottom edge, from the
/// magnitudes of the rows above, at and below it and its sectors.
pub(crate) fn suppress_row(above: &[u16], here: &[u16], below: &[u16], dir: &[u8], o: &mut [u16]) {
    let w = here.len();
    let done = suppress_blocks(above, here, below, dir, o);
    o[0] = 0;
    o[w - 1] = 0;
    // Equal-length slices of the three rows at x-1, x, x+1 let the loop vectorise; every
    // candidate neighbour is loaded and the sector picks with masks, without branches.
    let n = (w - 1).saturating_sub(done);
    let (a0, a1, a2) = (&above[done - 1..][..n], &above[done..][..n], &above[done + 1..][..n]);
    let (h0, h1, h2) = (&here[done - 1..][..n], &here[done..][..n], &here[done + 1..][..n]);
    let (b0, b1, b2) = (&below[done - 1..][..n], &below[done..][..n], &below[done + 1..][..n]);
    let d = &dir[done..][..n];
    let rest = &mut o[done..][..n];
    for i in 0..n {
        let sel = |k: u8| 0u16.wrapping_sub((d[i] == k) as u16);
        let (m0, m1, m2, m3) = (sel(0), sel(1), sel(2), sel(3));
        let ahead = (h2[i] & m0) | (b2[i] & m1) | (b1[i] & m2) | (a2[i] & m3);
        let behind = (h0[i] & m0) | (a0[i] & m1) | (a1[i] & m2) | (b0[i] & m3);
        let m = h1[i];
        rest[i] = m & 0u16.wrapping_sub((m > behind && m >= ahead) as u16);
    }
}

/// Non-maximum suppression of one row in blocks of 16 columns from column 1, exactly as the
/// scalar loop of [`suppress_row`] (which LLVM vectorises with a costly widening of the sectors).
/// Returns the first column not done (at least 1).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma,bmi1,bmi2,lzcnt,popcnt")]
fn suppress_blocks_256(above: &[u16], here: &[u16], below: &[u16], dir: &[u8], out: &mut [u16]) -> usize {
    use std::arch::x86_64::*;
    let w = here.len();
    // SAFETY: the CPU has AVX-512F/BW (checked at run time).
    let from = if crate::avx512() { unsafe { suppress_blocks_512(above, here, below, dir, out) } } else { 1 };
    // Block x0..x0 + 16 reads columns x0 - 1 ..= x0 + 16.
    let end = from + w.saturating_sub(from + 1) / 16 * 16;
    for x0 in (from..end).step_by(16) {
        // SAFETY: this function enables AVX2 and FMA (its caller checked the CPU). Every load reads 16 values of a
        // bounds-checked slice (16 bytes for the sectors), every store writes 16 values of one.
        unsafe {
            let load = |r: &[u16], x: usize| _mm256_loadu_si256(r[x..x + 16].as_ptr().cast());
            let sector = _mm256_cvtepu8_epi16(_mm_loadu_si128(dir[x0..x0 + 16].as_ptr().cast()));
            let is = |k: i16| _mm256_cmpeq_epi16(sector, _mm256_set1_epi16(k));
            let (s1, s2, s3) = (is(1), is(2), is(3));
            // Sector 0 by default, then 1, 2, 3 where they apply (steps as SECTOR_STEP).
            let pick =
                |d0, d1, d2, d3| _mm256_blendv_epi8(_mm256_blendv_epi8(_mm256_blendv_epi8(d0, d1, s1), d2, s2), d3, s3);
            let ahead = pick(load(here, x0 + 1), load(below, x0 + 1), load(below, x0), load(above, x0 + 1));
            let behind = pick(load(here, x0 - 1), load(above, x0 - 1), load(above, x0), load(below, x0 - 1));
            let m = load(here, x0);
            // Unsigned: m >= ahead is max(m, ahead) == m; m > behind is max(behind, m) != behind.
            let at_least_ahead = _mm256_cmpeq_epi16(_mm256_max_epu16(m, ahead), m);
            let not_above_behind = _mm256_cmpeq_epi16(_mm256_max_epu16(behind, m), behind);
            let keep = _mm256_andnot_si256(not_above_behind, at_least_ahead);
            _mm256_storeu_si256(out[x0..x0 + 16].as_mut_ptr().cast(), _mm256_and_si256(m, keep));
        }
    }
    end
}

/// [`suppress_blocks`] with AVX-512, in blocks of 32 columns from column 1, the sector choice
/// and the comparisons in mask registers. Returns the first column not done.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512bw,bmi1,bmi2,lzcnt,popcnt")]
fn suppress_blocks_512(above: &[u16], here: &[u16], below: &[u16], dir: &[u8], out: &mut [u16]) -> usize {
    use std::arch::x86_64::*;
    let w = here.len();
    // Block x0..x0 + 32 reads columns x0 - 1 ..= x0 + 32. The last block ends at column
    // w - 2, overlapping the one before (same values) rather than leaving a ragged end.
    let (end, last) = crate::bands::blocks_to_edge(w);
    for x0 in (1..end).step_by(32).chain(last) {
        // SAFETY: every load reads 32 values of a bounds-checked slice (32 bytes for the
        // sectors), every store writes 32 values of one.
        unsafe {
            let load = |r: &[u16], x: usize| _mm512_loadu_si512(r[x..x + 32].as_ptr().cast());
            let sector = _mm512_cvtepu8_epi16(_mm256_loadu_si256(dir[x0..x0 + 32].as_ptr().cast()));
            let is = |k: i16| _mm512_cmpeq_epi16_mask(sector, _mm512_set1_epi16(k));
            let (s1, s2, s3) = (is(1), is(2), is(3));
            let pick = |d0, d1, d2, d3| {
                _mm512_mask_blend_epi16(s3, _mm512_mask_blend_epi16(s2, _mm512_mask_blend_epi16(s1, d0, d1), d2), d3)
            };
            let ahead = pick(load(here, x0 + 1), load(below, x0 + 1), load(below, x0), load(above, x0 + 1));
            let behind = pick(load(here, x0 - 1), load(above, x0 - 1), load(above, x0), load(below, x0 - 1));
            let m = load(here, x0);
            let keep = _mm512_cmpge_epu16_mask(m, ahead) & _mm512_cmpgt_epu16_mask(m, behind);
            _mm512_storeu_si512(out[x0..x0 + 32].as_mut_ptr().cast(), _mm512_maskz_mov_epi16(keep, m));
        }
    }
    last.map_or(end, |x0| x0 + 32)
}

/// [`suppress_blocks_256`] where the CPU has AVX2 and FMA (chosen at run time); without them
/// every column takes the scalar loop of [`suppress_row`]. Returns the first column not done.
fn suppress_blocks(above: &[u16], here: &[u16], below: &[u16], dir: &[u8], out: &mut [u16]) -> usize {
    #[cfg(target_arch = "x86_64")]
    if crate::avx2() {
        // SAFETY: the CPU has the features `crate::avx2` checks (at run time).
        return unsafe { suppress_blocks_256(above, here, below, dir, out) };
    }
    1
}

/// Writes the surviving magnitudes (0 elsewhere) to `out` and their histogram to `total`.
pub(crate) fn suppress_into(
    g: &Gradients,
    bands: &Bands,
    hists: &mut [Histogram],
    out: &mut Plane<u16>,
    total: &mut Histogram,
) {
    let w = g.mag.width();
    out.resize(w, g.mag.height());
    out.as_mut_slice()
        .par_chunks_mut(bands.rows * w)
        .zip(hists[..bands.count].par_iter_mut())
        .enumerate()
        .for_each(|(b, (chunk, hist))| nms_band(g, bands.range(b), chunk, hist));
    total.set_sum(&hists[..bands.count]);
}

/// Non-maximum suppression: the one-call form, allocating its own buffers.
pub fn suppress(g: &Gradients) -> Plane<u16> {
    let bands = Bands::new(g.mag.height(), rayon::current_num_threads(), 4);
    let mut hists: Vec<Histogram> = (0..bands.count).map(|_| Histogram::default()).collect();
    let mut out = Plane::new(g.mag.width(), g.mag.height());
    suppress_into(g, &bands, &mut hists, &mut out, &mut Histogram::default());
    out
}
