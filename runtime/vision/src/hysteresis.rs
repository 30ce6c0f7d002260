//! Hysteresis by breadth-first search: strong pixels seed a queue that grows through the
//! 8-neighbourhood into weak pixels.
//!
//! Bands of rows run their searches in parallel, each confined to its own rows and its own part
//! of one preallocated queue; a serial pass then continues the search across band seams. The
//! result is the set of candidate pixels connected to a strong one, whatever the banding.
//!
//! After a frame with many edges, the bands find theirs by connected runs instead (the
//! crate's private `runs` module): the same pixels, in one raster pass rather than a walk along
//! each edge.

use crate::bands::Bands;
use crate::image::Plane;
use crate::runs::Runs;
use crate::segments::SEGMENT;
use crate::thresholds::Thresholds;
use rayon::prelude::*;

/// Value of an edge pixel in the edge map.
pub const EDGE: u8 = 255;

/// Marks pixel `q` and queues it if it is a candidate not yet marked.
#[inline(always)]
fn mark(nms: &[u16], low: u16, edges: &mut [u8], base: usize, queue: &mut [u32], len: &mut usize, q: usize) {
    if nms[q] >= low && edges[q - base] == 0 {
        edges[q - base] = EDGE;
        queue[*len] = q as u32;
        *len += 1;
    }
}

/// What one search reads and where it may mark: the suppressed magnitudes (`w` x `h`), the
/// rows it is confined to and the low threshold.
#[derive(Clone)]
struct Search<'a> {
    nms: &'a [u16],
    w: usize,
    h: usize,
    rows: std::ops::Range<usize>,
    low: u16,
    /// The one-pixel frame of the plane holds nothing at or above `low` (see [`Search::grow`]).
    framed: bool,
}

impl Search<'_> {
    /// Expands the queued pixels from `head` to `len` through 8-neighbours with magnitude >=
    /// `low`, inside `rows`, queueing each pixel it marks; `edges` starts at pixel index
    /// `base`. Returns the queue's new length.
    #[inline(always)]
    fn grow(&self, edges: &mut [u8], base: usize, queue: &mut [u32], head: usize, len: usize) -> usize {
        if self.framed {
            self.grow_in::<true>(edges, base, queue, head, len)
        } else {
            self.grow_in::<false>(edges, base, queue, head, len)
        }
    }

    /// [`Search::grow`]. `FRAMED`: the plane's frame holds nothing at or above `low`
    /// (suppression never leaves it), so no queued pixel lies on it and each one's neighbours
    /// all exist: the search then needs neither the pixel's column (a division) nor clamping,
    /// only whether it is on the band's first or last row.
    #[inline(always)]
    fn grow_in<const FRAMED: bool>(
        &self,
        edges: &mut [u8],
        base: usize,
        queue: &mut [u32],
        mut head: usize,
        mut len: usize,
    ) -> usize {
        let Search { nms, w, h, low, .. } = *self;
        let rows = self.rows.clone();
        let (first, last) = (rows.start * w + w, rows.end * w - w);
        while head < len {
            let p = queue[head] as usize;
            head += 1;
            if FRAMED {
                if p >= first {
                    for q in [p - w - 1, p - w, p - w + 1] {
                        mark(nms, low, edges, base, queue, &mut len, q);
                    }
                }
                mark(nms, low, edges, base, queue, &mut len, p - 1);
                mark(nms, low, edges, base, queue, &mut len, p + 1);
                if p < last {
                    for q in [p + w - 1, p + w, p + w + 1] {
                        mark(nms, low, edges, base, queue, &mut len, q);
                    }
                }
                continue;
            }
            let (x, y) = (p % w, p / w);
            let y0 = y.saturating_sub(1).max(rows.start);
            let y1 = (y + 1).min(h - 1).min(rows.end - 1);
            for ny in y0..=y1 {
                for nx in x.saturating_sub(1)..=(x + 1).min(w - 1) {
                    mark(nms, low, edges, base, queue, &mut len, ny * w + nx);
                }
            }
        }
        len
    }
}

/// Whether the one-pixel frame of `nms` (`w` x `h`) holds nothing at or above `low`.
fn framed(nms: &[u16], w: usize, h: usize, low: u16) -> bool {
    let quiet = |v: &u16| *v < low;
    nms[..w].iter().all(quiet)
        && nms[(h - 1) * w..].iter().all(quiet)
        && (1..h - 1).all(|y| nms[y * w] < low && nms[y * w + w - 1] < low)
}

/// [`band_search`] compiled with AVX2 where the CPU has it (chosen at run time), its block
/// maxima and scans then 32 bytes wide.
fn band_search_any(
    s: &Search<'_>,
    high: u16,
    bounds: Option<&Plane<u16>>,
    clear: bool,
    edges: &mut [u8],
    queue: &mut [u32],
) -> usize {
    #[cfg(target_arch = "x86_64")]
    if crate::avx2() {
        // SAFETY: the CPU has the features `crate::avx2` checks (at run time).
        return unsafe { band_search_avx2(s, high, bounds, clear, edges, queue) };
    }
    band_search(s, high, bounds, clear, edges, queue)
}

simd_form!(avx2,
    /// [`band_search`] with AVX2 enabled.
    fn band_search_avx2(
        s: &Search<'_>,
        high: u16,
        bounds: Option<&Plane<u16>>,
        clear: bool,
        edges: &mut [u8],
        queue: &mut [u32],
    ) -> usize = band_search
);

/// Marks the edges of the band `s.rows` in `edges` (the band's part, cleared first where
/// `clear`), from the seeds at or above `high`, queueing every pixel it marks in `queue` (the
/// band's part). Returns how many.
#[inline(always)]
fn band_search(
    s: &Search<'_>,
    high: u16,
    bounds: Option<&Plane<u16>>,
    clear: bool,
    edges: &mut [u8],
    queue: &mut [u32],
) -> usize {
    let (nms, w, rows) = (s.nms, s.w, s.rows.clone());
    let base = rows.start * w;
    if clear {
        edges.fill(0);
    }
    let mut len = 0;
    let mut seeds = |pixels: std::ops::Range<usize>| {
        for p in pixels {
            if nms[p] >= high && edges[p - base] == 0 {
                edges[p - base] = EDGE;
                queue[len] = p as u32;
                // Each search starts where the last one ended, so the queue keeps them all.
                len = s.grow(edges, base, queue, len, len + 1);
            }
        }
    };
    match bounds {
        // Only segments whose bound reaches `high` can hold a seed: the scan reads the bounds
        // (one value per SEGMENT pixels) and the suppressed magnitudes of those segments alone.
        Some(b) => {
            for y in rows.clone() {
                let row = b.row(y);
                for (c, chunk) in row.chunks(SEED_BLOCK).enumerate() {
                    if block_max(chunk) < high {
                        continue;
                    }
                    for (i, _) in chunk.iter().enumerate().filter(|(_, m)| **m >= high) {
                        let x0 = (c * SEED_BLOCK + i) * SEGMENT;
                        seeds(y * w + x0..y * w + (x0 + SEGMENT).min(w));
                    }
                }
            }
        }
        // Seeds are rare: a vectorised maximum over a fixed-size block rules out whole blocks.
        None => {
            for (b, block) in nms[base..rows.end * w].chunks(SEED_BLOCK).enumerate() {
                if block_max(block) >= high {
                    let start = base + b * SEED_BLOCK;
                    seeds(start..start + block.len());
                }
            }
        }
    }
    len
}

/// Marks the edges of the band `s.rows` as [`band_search`] does, by connected runs
/// ([`crate::runs`]); returns how many it marked ([`list_runs`] lists them).
fn band_runs(s: &Search<'_>, high: u16, clear: bool, edges: &mut [u8], runs: &mut Runs) -> usize {
    runs.find(s.nms, s.w, s.rows.clone(), (s.low, high));
    if clear {
        edges.fill(0);
    }
    let w = s.w;
    let mut len = 0;
    runs.for_each_edge(|r, x0, x1| {
        edges[r * w + x0..r * w + x1].fill(EDGE);
        len += x1 - x0;
    });
    len
}

/// Lists the pixels of the edge runs that [`band_runs`] marked in the band of rows from `y0`
/// (`w` pixels a row) into `queue`: only where the frame's list turns out short enough to be
/// kept, since on a detailed frame nothing reads it (half a million writes, and their
/// compaction).
fn list_runs(runs: &mut Runs, w: usize, y0: usize, queue: &mut [u32]) {
    let mut len = 0;
    runs.for_each_edge(|r, x0, x1| {
        for p in (y0 + r) * w + x0..(y0 + r) * w + x1 {
            queue[len] = p as u32;
            len += 1;
        }
    });
}

/// The largest value of `block`; a whole block of [`SEED_BLOCK`] vectorises (a block of
/// run-time length did not, and scanning took 4x longer).
fn block_max(block: &[u16]) -> u16 {
    match <&[u16; SEED_BLOCK]>::try_from(block) {
        Ok(full) => full.iter().fold(0, |m, &v| m.max(v)),
        Err(_) => block.iter().fold(0, |m, &v| m.max(v)),
    }
}

/// Pixels whose maximum the seed scan tests at once.
const SEED_BLOCK: usize = 64;

fn clamp_threshold(v: u32) -> u16 {
    v.min(u16::MAX as u32) as u16
}

/// The (low, high) magnitudes hysteresis applies for thresholds `t`: each at least 1, at most
/// the largest magnitude; `None` when `t` rules out every edge.
pub fn applied(t: Thresholds) -> Option<(u16, u16)> {
    (t.high != u32::MAX).then(|| (clamp_threshold(t.low.max(1)), clamp_threshold(t.high.max(1))))
}

/// The edge pixels of the last frame, listed: hysteresis's search queue, which keeps every
/// pixel it marks (each once, in no particular order).
///
/// Edges are sparse (about 0.2% of a 4096x2160 frame): with the list, the next frame clears
/// just these pixels instead of the whole edge map, and chains start from the list, sorted,
/// instead of scanning the map.
#[derive(Default)]
pub(crate) struct EdgeList {
    queue: Vec<u32>,
    counts: Vec<usize>,
    /// Per band, the runs of [`crate::runs`].
    runs: Vec<Runs>,
    /// How many nonzero pixels the edge map has, where known; the queue's start lists them
    /// where they are few (see [`EdgeList::short`]).
    len: Option<usize>,
}

impl EdgeList {
    /// Room for frames of `w` x `h` pixels in `bands`; forgets the list (the edge map is
    /// resized with it).
    pub(crate) fn fit(&mut self, w: usize, h: usize, bands: &Bands) {
        crate::image::grow(&mut self.queue, w * h, 0);
        self.counts.resize(bands.count, 0);
        self.runs.resize_with(bands.count, Runs::default);
        for runs in &mut self.runs {
            runs.fit(w, bands.rows);
        }
        self.len = None;
    }

    /// Every nonzero pixel of the edge map (as `y * width + x`), each once, where the list
    /// holds them (where [`Self::short`]).
    #[cfg(test)]
    fn pixels(&self) -> Option<&[u32]> {
        self.short().map(|n| &self.queue[..n])
    }

    /// The whole queue as scratch, for a search that no longer keeps the list.
    pub(crate) fn scratch(&mut self) -> &mut [u32] {
        self.len = None;
        &mut self.queue
    }

    /// The list's length, where it holds the edge map's pixels and is short: at most a
    /// [`SPARSE`]th of the frame.
    fn short(&self) -> Option<usize> {
        self.len.filter(|&n| is_short(n, self.queue.len()))
    }

    /// The list in raster order, where [`Self::short`]: sorted in place, the queue's unused
    /// part its scratch.
    pub(crate) fn sorted(&mut self) -> Option<&[u32]> {
        let n = self.short()?;
        let bits = u32::BITS - (self.queue.len().max(2) as u32 - 1).leading_zeros();
        let (list, rest) = self.queue.split_at_mut(n);
        radix_sort(list, &mut rest[..n], bits);
        Some(list)
    }
}

/// Sorts `keys` (each below 2^bits) by their bytes, least significant first, through
/// `scratch` (as long as `keys`): linear in their number, where a comparison sort of the
/// 80,000 edge pixels of a detailed 4096x2160 frame took 2 ms.
fn radix_sort(keys: &mut [u32], scratch: &mut [u32], bits: u32) {
    let mut from_keys = true;
    for shift in (0..bits).step_by(8) {
        let (src, dst) = if from_keys { (&*keys, &mut *scratch) } else { (&*scratch, &mut *keys) };
        let mut start = [0usize; 256];
        for &k in src.iter() {
            start[(k >> shift) as usize & 255] += 1;
        }
        let mut sum = 0;
        for s in start.iter_mut() {
            (*s, sum) = (sum, sum + *s);
        }
        for &k in src.iter() {
            let b = &mut start[(k >> shift) as usize & 255];
            dst[*b] = k;
            *b += 1;
        }
        from_keys = !from_keys;
    }
    if !from_keys {
        keys.copy_from_slice(scratch);
    }
}

/// A list longer than this fraction of the frame is not worth clearing pixel by pixel or
/// sorting: the whole map is cleared and scanned instead.
pub(crate) const SPARSE: usize = 32;

/// Whether a list of `n` edge pixels of a frame of `pixels` is short enough to keep (see
/// [`SPARSE`]).
fn is_short(n: usize, pixels: usize) -> bool {
    n <= pixels / SPARSE
}

/// After a frame that marked more than this fraction of its pixels, the next is searched by
/// runs. Measured at 4096x2160 on one AVX2 core: the search took 16 ms for 445,000 edges and
/// 1.4 ms for 18,000, runs 9 ms and 4.9 ms; they break even near 1/64 of the frame.
const DENSE: usize = 64;

/// Whether a frame is searched by connected runs ([`crate::runs`]; else breadth-first from the
/// seeds), after a frame that listed `last` edge pixels of its `pixels` (None: not listed, or
/// no frame yet). A stream's frames change little from one to the next, so the last one's
/// edges predict the quicker method; the first frame takes runs, whose time the frame's size
/// bounds. Both mark the same pixels.
fn by_runs(last: Option<usize>, pixels: usize) -> bool {
    last.is_none_or(|n| n * DENSE > pixels)
}

/// Marks the edges of `nms` (surviving magnitudes) in `edges` ([`EDGE`] or 0), listing them
/// in `list` (which also serves as the search queue). `bounds`, where given, holds per row the
/// maximum of each [`SEGMENT`] columns of a plane at least `nms` (the magnitudes before
/// suppression): segments below the high threshold are not scanned for seeds.
pub(crate) fn hysteresis_into(
    nms: &Plane<u16>,
    t: Thresholds,
    bounds: Option<&Plane<u16>>,
    bands: &Bands,
    list: &mut EdgeList,
    edges: &mut Plane<u8>,
) {
    let (w, h) = (nms.width(), nms.height());
    // Decided before the list is refitted below, which forgets the last frame's count.
    let dense = by_runs(list.len, w * h);
    if (edges.width(), edges.height()) != (w, h) || list.queue.len() != w * h || list.counts.len() < bands.count {
        edges.resize(w, h);
        list.fit(w, h, bands);
    }
    // The last frame's edges, where few and listed, are all that is not 0 yet.
    let sparse = list.short();
    if let Some(n) = sparse {
        let e = edges.as_mut_slice();
        for &p in &list.queue[..n] {
            e[p as usize] = 0;
        }
    }
    let Some((low, high)) = applied(t) else {
        if sparse.is_none() {
            edges.as_mut_slice().fill(0);
        }
        list.len = Some(0);
        return;
    };
    let n = nms.as_slice();
    let whole = Search { nms: n, w, h, rows: 0..h, low, framed: framed(n, w, h, low) };
    let EdgeList { queue, counts, runs, .. } = list;
    edges
        .as_mut_slice()
        .par_chunks_mut(bands.rows * w)
        .zip(queue.par_chunks_mut(bands.rows * w))
        .zip(counts.par_iter_mut().zip(runs.par_iter_mut()))
        .enumerate()
        .for_each(|(b, ((e, q), (count, runs)))| {
            let band = Search { rows: bands.range(b), ..whole.clone() };
            *count = if dense {
                band_runs(&band, high, sparse.is_none(), e, runs)
            } else {
                band_search_any(&band, high, bounds, sparse.is_none(), e, q)
            };
        });
    // The searched bands' lists, one after the other at the queue's start; runs list theirs
    // at the end, where the frame's list is short.
    let mut len = 0;
    if !dense {
        for (b, &count) in counts[..bands.count].iter().enumerate() {
            let from = b * bands.rows * w;
            queue.copy_within(from..from + count, len);
            len += count;
        }
    }
    // Seams: an edge pixel on a band's last row may reach candidates in the next band's first
    // row and the other way round; from there the search runs unconfined.
    let e = edges.as_mut_slice();
    let head = len;
    for b in 1..bands.count {
        let y = bands.range(b).start;
        for (ya, yb) in [(y - 1, y), (y, y - 1)] {
            for x in 0..w {
                if e[ya * w + x] != EDGE {
                    continue;
                }
                for nx in x.saturating_sub(1)..=(x + 1).min(w - 1) {
                    let q = yb * w + nx;
                    if n[q] >= low && e[q] == 0 {
                        e[q] = EDGE;
                        queue[len] = q as u32;
                        len += 1;
                    }
                }
            }
        }
    }
    let grown = whole.grow(e, 0, queue, head, len);
    // The runs' pixels, counted but not yet listed.
    let in_runs: usize = if dense { counts[..bands.count].iter().sum() } else { 0 };
    let total = in_runs + grown;
    if dense && is_short(total, queue.len()) {
        // The seams' pixels after the runs', then each band's runs at its place.
        queue.copy_within(..grown, in_runs);
        let mut rest = &mut queue[..in_runs];
        for (b, (runs, &count)) in runs.iter_mut().zip(&counts[..bands.count]).enumerate() {
            let (part, tail) = rest.split_at_mut(count);
            list_runs(runs, w, bands.range(b).start, part);
            rest = tail;
        }
    }
    list.len = Some(total);
}

/// Hysteresis of one plane of surviving magnitudes: the one-call form, allocating its buffers.
pub fn hysteresis(nms: &Plane<u16>, t: Thresholds) -> Plane<u8> {
    let bands = Bands::new(nms.height(), rayon::current_num_threads(), 4);
    let mut edges = Plane::new(nms.width(), nms.height());
    hysteresis_into(nms, t, None, &bands, &mut EdgeList::default(), &mut edges);
    edges
}

/// The first pixel at or after `from` that is [`EDGE`]: a mask of a block's edge pixels (a
/// fixed-size block vectorises to compares and a byte mask), the pixels before `from` masked
/// off, gives it from the lowest set bit. Byte by byte from `from` to it took one compare and
/// branch a pixel, and each chain's start began one such stretch.
pub(crate) fn next_edge(e: &[u8], from: usize) -> Option<usize> {
    const BLOCK: usize = 64;
    let mut start = from - from % BLOCK;
    let mut below = from % BLOCK;
    while start < e.len() {
        let m = match <&[u8; BLOCK]>::try_from(e.get(start..start + BLOCK).unwrap_or_default()) {
            Ok(block) => edge_mask(block),
            Err(_) => edge_bits(&e[start..]),
        } & (u64::MAX << below);
        if m != 0 {
            return Some(start + m.trailing_zeros() as usize);
        }
        (start, below) = (start + BLOCK, 0);
    }
    None
}

/// Bit i set where `block[i]` is [`EDGE`]: a compare and a byte mask per 16 bytes (SSE2, which
/// every x86-64 has; the portable fold of the bits compiled to a shuffle per byte).
#[inline(always)]
pub(crate) fn edge_mask(block: &[u8; 64]) -> u64 {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::*;
        // SAFETY: SSE2 is part of every x86-64 CPU; each load reads the 16 bytes of `block`
        // from 16·k, inside it.
        unsafe {
            let edge = _mm_set1_epi8(EDGE as i8);
            let mut m = 0u64;
            for k in 0..4 {
                let v = _mm_loadu_si128(block[16 * k..].as_ptr().cast());
                m |= (_mm_movemask_epi8(_mm_cmpeq_epi8(v, edge)) as u16 as u64) << (16 * k);
            }
            m
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    edge_bits(block)
}

/// Bit i set where `pixels[i]` is [`EDGE`], for at most 64 pixels, one at a time.
pub(crate) fn edge_bits(pixels: &[u8]) -> u64 {
    pixels.iter().enumerate().fold(0u64, |m, (i, &b)| m | ((b == EDGE) as u64) << i)
}

/// Marks pixels of a component under inspection.
const SEEN: u8 = 253;

/// Removes 8-connected edge components of fewer than `min` pixels, using `queue` (one slot per
/// pixel) for the search.
pub fn drop_small_components(edges: &mut Plane<u8>, min: usize, queue: &mut [u32]) {
    let (w, h) = (edges.width(), edges.height());
    let e = edges.as_mut_slice();
    let mut done = 0; // queue[..done] holds components already kept, to restore afterwards
    let mut from = 0;
    while let Some(p) = next_edge(e, from) {
        from = p + 1;
        e[p] = SEEN;
        queue[done] = p as u32;
        let (mut head, mut len) = (done, done + 1);
        while head < len {
            let q = queue[head] as usize;
            head += 1;
            let (x, y) = (q % w, q / w);
            for ny in y.saturating_sub(1)..=(y + 1).min(h - 1) {
                for nx in x.saturating_sub(1)..=(x + 1).min(w - 1) {
                    let r = ny * w + nx;
                    if e[r] == EDGE {
                        e[r] = SEEN;
                        queue[len] = r as u32;
                        len += 1;
                    }
                }
            }
        }
        if len - done < min {
            for &q in &queue[done..len] {
                e[q as usize] = 0;
            }
        } else {
            done = len;
        }
    }
    for &q in &queue[..done] {
        e[q as usize] = EDGE;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::segments::segment_maxima;

    #[test]
    fn segment_bounds_skip_no_seed_for_any_banding() {
        let mut rng = ravs_tests::Rng(11);
        // Wider than one block of bounds (SEED_BLOCK segments), ragged ends, short frames.
        for (w, h) in [(1100, 40), (77, 90), (16, 16), (2100, 20)] {
            // Sparse strong pixels in long weak runs; the magnitudes are at least the
            // survivors, larger where suppression left 0.
            let (mut nms, mut mag) = (Vec::with_capacity(w * h), Vec::with_capacity(w * h));
            for _ in 0..w * h {
                let v = match rng.below(100) {
                    0..=39 => 0,
                    40..=97 => 30 + rng.below(40) as u16,
                    _ => 100 + rng.below(50) as u16,
                };
                nms.push(v);
                mag.push(if v == 0 { rng.below(140) as u16 } else { v });
            }
            let nms = Plane::from_vec(w, h, nms).unwrap();
            let segs = w.div_ceil(SEGMENT);
            let bounds = |plane: &[u16]| {
                let mut b = Plane::<u16>::new(segs, h);
                for y in 0..h {
                    segment_maxima(&plane[y * w..(y + 1) * w], &mut b.as_mut_slice()[y * segs..(y + 1) * segs]);
                }
                b
            };
            let (of_nms, of_mag) = (bounds(nms.as_slice()), bounds(&mag));
            let t = Thresholds { low: 40, high: 100 };
            for threads in [1, 2, 3] {
                let bands = Bands::new(h, threads, 4);
                let run = |b: Option<&Plane<u16>>| {
                    let mut edges = Plane::new(w, h);
                    hysteresis_into(&nms, t, b, &bands, &mut EdgeList::default(), &mut edges);
                    edges
                };
                let want = run(None);
                assert!(want.as_slice().contains(&EDGE), "{w}x{h}: no edges to find");
                assert_eq!(run(Some(&of_nms)).as_slice(), want.as_slice(), "{w}x{h}, {threads} threads, bounds of nms");
                assert_eq!(
                    run(Some(&of_mag)).as_slice(),
                    want.as_slice(),
                    "{w}x{h}, {threads} threads, bounds of magnitudes"
                );
            }
        }
    }

    #[test]
    fn the_list_holds_each_edge_once_and_the_next_frame_clears_it() {
        let mut rng = ravs_tests::Rng(5);
        let (w, h) = (300, 97);
        // Sparse frames (listed, cleared pixel by pixel), a dense one (cleared whole), one with
        // no edges at all, in an order that has each follow the others.
        let frames = [(4, 100), (2, 100), (300, 100), (4, 100), (40, u32::MAX), (4, 100)];
        for threads in [1, 2, 3] {
            let bands = Bands::new(h, threads, 4);
            let (mut list, mut edges) = (EdgeList::default(), Plane::new(w, h));
            for (i, &(strong, high)) in frames.iter().enumerate() {
                let nms: Vec<u16> = (0..w * h)
                    .map(|_| match rng.below(1000) {
                        p if p < strong => 100 + rng.below(50) as u16,
                        p if p < strong + 60 => 40 + rng.below(60) as u16,
                        _ => 0,
                    })
                    .collect();
                let nms = Plane::from_vec(w, h, nms).unwrap();
                let t = Thresholds { low: 40, high };
                hysteresis_into(&nms, t, None, &bands, &mut list, &mut edges);
                let fresh = hysteresis(&nms, t);
                assert_eq!(edges.as_slice(), fresh.as_slice(), "frame {i}, {threads} threads");
                let want: Vec<u32> = (0..w * h).filter(|&p| fresh.as_slice()[p] != 0).map(|p| p as u32).collect();
                assert_eq!(list.len, Some(want.len()), "frame {i}, {threads} threads: the count");
                // Listed where few: a dense frame's list is read by nothing.
                if let Some(listed) = list.pixels() {
                    let mut listed = listed.to_vec();
                    listed.sort_unstable();
                    assert_eq!(listed, want, "frame {i}, {threads} threads: the list");
                }
                assert!(high == u32::MAX || !want.is_empty(), "frame {i}: no edges to list");
                // The sparse frames are the ones cleared pixel by pixel after them.
                assert_eq!(
                    want.len() <= w * h / SPARSE,
                    strong < 10 || high == u32::MAX,
                    "frame {i}: {} edges",
                    want.len()
                );
            }
        }
    }

    #[test]
    fn runs_mark_what_the_search_marks() {
        // Runs after a frame with more than 1/DENSE of its pixels on edges, or none listed.
        let pixels = 4096 * 2160;
        assert!(by_runs(None, pixels) && by_runs(Some(pixels / DENSE + 1), pixels));
        assert!(!by_runs(Some(pixels / DENSE), pixels) && !by_runs(Some(0), pixels));
        let mut rng = ravs_tests::Rng(17);
        // Widths around the 64-pixel mask words (runs across them, whole rows of candidates),
        // one narrower than a word; thresholds with high below low (a seed is one anyway).
        for (w, h) in [(64, 50), (200, 61), (129, 40), (37, 30), (1000, 23)] {
            for density in [5, 30, 70, 98] {
                let nms: Vec<u16> = (0..w * h)
                    .map(|i| match rng.below(100) {
                        // Rows 7 and 8 are candidates from end to end.
                        _ if i / w == 7 || i / w == 8 => 50,
                        0 | 1 => 100 + rng.below(50) as u16,
                        p if p < density + 2 => 40 + rng.below(60) as u16,
                        _ => rng.below(40) as u16,
                    })
                    .collect();
                let nms = Plane::from_vec(w, h, nms).unwrap();
                for t in [Thresholds { low: 40, high: 100 }, Thresholds { low: 60, high: 45 }] {
                    for threads in [1, 2, 3] {
                        let bands = Bands::new(h, threads, 4);
                        // A fresh list: runs; after a frame without edges: the search.
                        let run = |runs: bool| {
                            let (mut list, mut edges) = (EdgeList::default(), Plane::new(w, h));
                            if !runs {
                                hysteresis_into(&Plane::new(w, h), t, None, &bands, &mut list, &mut edges);
                            }
                            assert_eq!(by_runs(list.len, w * h), runs);
                            hysteresis_into(&nms, t, None, &bands, &mut list, &mut edges);
                            let mut listed = list.pixels().map(<[u32]>::to_vec);
                            if let Some(l) = listed.as_mut() {
                                l.sort_unstable();
                            }
                            (edges, (list.len, listed))
                        };
                        let (want, want_list) = run(false);
                        let (got, got_list) = run(true);
                        let case = format!("{w}x{h}, density {density}, {t:?}, {threads} threads");
                        assert!(want.as_slice().contains(&EDGE), "{case}: no edges");
                        assert_eq!(got.as_slice(), want.as_slice(), "{case}: the map");
                        assert_eq!(got_list, want_list, "{case}: the list");
                    }
                }
            }
        }
    }

    #[test]
    fn next_edge_finds_the_first_edge_at_or_after_any_start() {
        let mut rng = ravs_tests::Rng(0x5eed);
        // Lengths around the block's, sparse and dense maps, the other marks tracing uses.
        for len in [0, 1, 63, 64, 65, 130, 1000] {
            for density in [2, 40, 400] {
                let e: Vec<u8> = (0..len)
                    .map(|_| match rng.below(density) {
                        0 => EDGE,
                        1 => 254,
                        2 => 1,
                        _ => 0,
                    })
                    .collect();
                for from in 0..=len + 1 {
                    let want = (from..len).find(|&i| e[i] == EDGE);
                    assert_eq!(next_edge(&e, from), want, "length {len}, from {from}");
                }
            }
        }
    }

    #[test]
    fn the_radix_sort_orders_any_keys_below_its_bound() {
        let mut rng = ravs_tests::Rng(13);
        // Odd and even numbers of passes, empty and single lists, repeated keys.
        for (n, bits) in [(0, 8), (1, 24), (1000, 8), (5000, 24), (5000, 27), (777, 13), (3000, 32)] {
            let mut keys: Vec<u32> =
                (0..n).map(|i| if i % 5 == 0 { 7 } else { (rng.next_u64() >> (64 - bits)) as u32 }).collect();
            let mut want = keys.clone();
            want.sort_unstable();
            let mut scratch = vec![0; n];
            radix_sort(&mut keys, &mut scratch, bits);
            assert_eq!(keys, want, "{n} keys of {bits} bits");
        }
    }
}
