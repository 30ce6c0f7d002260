//! Linked edges as ordered pixel chains, with sub-pixel positions from a parabola fitted to the
//! magnitude across the edge.
//!
//! Tracing is serial by definition (each chain starts at the first pixel no earlier chain
//! took), but a chain only ever meets pixels of its own 8-connected component, so the chains
//! of one component are those of tracing that component alone. [`BandTracer`] uses this: the
//! components inside a band of rows are traced band by band in parallel, the few that cross a
//! band's edge after them, and the chains are merged in order of their starts: the chains of
//! the serial trace, exactly. Tracing reads the edge map once, into bits (`bitmap::EdgeBits`), and
//! steps through those; each chain's sub-pixel points are made as the chains merge, bands in
//! parallel.

use crate::bands::Bands;
use crate::bitmap::{EdgeBits, raster, row_bits, row_words};
use crate::gradient::Gradients;
use crate::image::Plane;
use crate::nms::SECTOR_STEP;
use crate::simd::prefetch;
use crate::subpixel::parabola_peak;
use rayon::prelude::*;

/// One edge point of a chain.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EdgePoint {
    /// Sub-pixel column.
    pub x: f32,
    /// Sub-pixel row.
    pub y: f32,
    /// The pixel's column.
    pub px: u16,
    /// The pixel's row.
    pub py: u16,
}

/// A chain: `len` consecutive points from `start` in the point list, each an 8-neighbour of the
/// previous one.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Chain {
    /// Index of the first point.
    pub start: u32,
    /// Number of points.
    pub len: u32,
    /// The last point is an 8-neighbour of the first (and the chain has at least 3 points).
    pub closed: bool,
}

/// Neighbours in the order tracing tries them: 4-neighbours first so a chain skips no pixel.
const NEIGHBOURS: [(isize, isize); 8] = [(1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (-1, 1), (-1, -1), (1, -1)];

/// Edge pixel (x, y) as a point at the pixel, for a [`Finish`] to make its point.
fn pixel(x: usize, y: usize) -> EdgePoint {
    EdgePoint { x: x as f32, y: y as f32, px: x as u16, py: y as u16 }
}

/// The first `out.len()` points of `traced` (at their pixels) refined to their sub-pixel
/// [`point`]s in `out`. Chains jump between rows, so the planes a point [`REFINE_AHEAD`] on
/// reads are fetched now, past the chain's end where `traced` goes on (the next chain).
fn refine(g: &Gradients, traced: &[EdgePoint], out: &mut [EdgePoint]) {
    let w = g.mag.width();
    let (m, dir) = (g.mag.as_slice(), g.dir.as_slice());
    for (i, o) in out.iter_mut().enumerate() {
        if let Some(a) = traced.get(i + REFINE_AHEAD) {
            let i = a.py as usize * w + a.px as usize;
            prefetch(dir, i);
            prefetch(m, i);
            prefetch(m, i.wrapping_sub(w));
            prefetch(m, i + w);
        }
        let p = traced[i];
        *o = point(g, p.px as usize, p.py as usize);
    }
}

/// Points ahead whose planes [`refine`] fetches.
const REFINE_AHEAD: usize = 16;

/// What makes a chain's points from its pixels as the bands' chains merge: given the traced
/// points from the chain's first on (pixels only; the next chains' may follow) and the chain's
/// stretch of the output, fills the stretch. Done there, where each band's chains are copied
/// out anyway, rather than in a pass of its own over every point.
trait Finish: Fn(&[EdgePoint], &mut [EdgePoint]) + Sync {}

impl<F: Fn(&[EdgePoint], &mut [EdgePoint]) + Sync> Finish for F {}

fn point(g: &Gradients, x: usize, y: usize) -> EdgePoint {
    let w = g.mag.width();
    let sector = g.dir.get(x, y);
    let (dx, dy) = SECTOR_STEP[sector as usize];
    let i = y * w + x;
    let step = dy * w as isize + dx;
    let m = g.mag.as_slice();
    edge_point(x, y, sector, [m[(i as isize - step) as usize], m[i], m[(i as isize + step) as usize]])
}

/// The sub-pixel point of edge pixel (x, y) of direction `sector`, from the magnitudes behind it,
/// at it and ahead of it along that direction.
pub fn edge_point(x: usize, y: usize, sector: u8, m: [u16; 3]) -> EdgePoint {
    let (dx, dy) = SECTOR_STEP[sector as usize];
    let t = parabola_peak(m[0] as f32, m[1] as f32, m[2] as f32);
    EdgePoint { x: x as f32 + t * dx as f32, y: y as f32 + t * dy as f32, px: x as u16, py: y as u16 }
}

/// Follows untraced edge pixels of `bits` from (x, y), clearing them and appending them to
/// `points` (rows counted from `y0`, where the stretch starts in the frame). Each step tries
/// the neighbours in [`NEIGHBOURS`]'s order, reading a row's bits only once a neighbour in it
/// is next: along a smooth edge the first or second row read has the step.
fn walk(bits: &mut EdgeBits<'_>, y0: usize, (mut x, mut y): (usize, usize), points: &mut Vec<EdgePoint>) {
    const _: () = assert!(
        matches!(NEIGHBOURS, [(1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (-1, 1), (-1, -1), (1, -1)]),
        "the order the steps are tried in below"
    );
    // Bits of `EdgeBits::three`: pixels x - 1, x, x + 1.
    const LEFT: u32 = 1;
    const MIDDLE: u32 = 2;
    const RIGHT: u32 = 4;
    loop {
        let row = bits.three(x, y);
        let step = if row & RIGHT != 0 {
            (1, 0)
        } else {
            let below = bits.three(x, y + 1);
            if below & MIDDLE != 0 {
                (0, 1)
            } else if row & LEFT != 0 {
                (-1, 0)
            } else {
                let above = bits.three(x, y.wrapping_sub(1));
                if above & MIDDLE != 0 {
                    (0, -1)
                } else if below & RIGHT != 0 {
                    (1, 1)
                } else if below & LEFT != 0 {
                    (-1, 1)
                } else if above & LEFT != 0 {
                    (-1, -1)
                } else if above & RIGHT != 0 {
                    (1, -1)
                } else {
                    return;
                }
            }
        };
        (x, y) = (x.wrapping_add_signed(step.0), y.wrapping_add_signed(step.1));
        bits.take(x, y);
        points.push(pixel(x, y + y0));
    }
}

/// Traces every pixel of `bits` (rows from `y0` of the frame) onto exactly one chain, in
/// raster order of chain starts, clearing them; `started` is told each chain's start pixel.
/// Pixels are `y * width + x` in the stretch's rows. `listed`, where given, holds every pixel
/// of `bits` in raster order (and may hold others), as `y * width + x` plus its second item
/// (the stretch's first pixel in the frame): the starts are taken from it rather than from a
/// scan of the bits.
fn trace_bits(
    bits: &mut EdgeBits<'_>,
    y0: usize,
    listed: Option<(&[u32], usize)>,
    mut started: impl FnMut(usize),
    points: &mut Vec<EdgePoint>,
    chains: &mut Vec<Chain>,
) {
    points.clear();
    chains.clear();
    let w = bits.width();
    // The chain that starts at (x, y), taken out of `bits` already.
    let mut chain = |bits: &mut EdgeBits<'_>, x: usize, y: usize| {
        started(y * w + x);
        let start = points.len();
        points.push(pixel(x, y + y0));
        walk(bits, y0, (x, y), points);
        let forward = points.len() - start;
        walk(bits, y0, (x, y), points);
        // [start, forward part, backward part] -> [reversed backward part, start, forward part].
        let chain = &mut points[start..];
        let len = chain.len();
        chain.reverse();
        chain[len - forward..].reverse();
        let (a, b) = (chain[0], chain[len - 1]);
        let closed = len >= 3 && (a.px as i32 - b.px as i32).abs() <= 1 && (a.py as i32 - b.py as i32).abs() <= 1;
        chains.push(Chain { start: start as u32, len: len as u32, closed });
    };
    if let Some((list, base)) = listed {
        for (x, y) in raster(list, w, base) {
            if bits.take(x, y) {
                chain(bits, x, y);
            }
        }
        return;
    }
    for y in 0..bits.rows() {
        for j in 0..bits.stride() {
            // The walks clear pixels of this word too: the next start is its lowest pixel left.
            loop {
                let word = bits.word_mut(y, j);
                if *word == 0 {
                    break;
                }
                let x = j * 64 + word.trailing_zeros() as usize - 1;
                *word &= *word - 1;
                chain(bits, x, y);
            }
        }
    }
}

/// Scratch of [`BandTracer::trace_bands`] for one band (and one for the crossing components).
#[derive(Default)]
struct BandChains {
    points: Vec<EdgePoint>,
    chains: Vec<Chain>,
    /// Each chain's start pixel, as `y * width + x`.
    starts: Vec<u32>,
    /// The band's pixels on components that cross its edges (band indices; unordered until
    /// they are traced).
    crossing: Vec<u32>,
    /// The crossing chains that start in the band's rows (indices into the crossing scratch).
    across: std::ops::Range<usize>,
    /// Where the band's stretch of the merged output starts in the points, and its numbers of
    /// points and chains.
    out: (usize, usize, usize),
}

/// Chain tracing by bands of rows in parallel on the current rayon pool (see the module's
/// doc), with its scratch kept from frame to frame.
#[derive(Default)]
pub struct BandTracer {
    /// Per band, and one for the components that cross a band's edge.
    scratch: Vec<BandChains>,
    /// The two rows either side of a seam, as bits.
    seam: Vec<u64>,
    /// The frame's edge pixels not yet traced, as bits ([`EdgeBits`]): all clear between
    /// frames.
    bits: Vec<u64>,
}

impl BandTracer {
    /// Every edge pixel of `edges` (which holds only 0 and [`crate::hysteresis::EDGE`]) onto
    /// exactly one chain, in raster order of chain starts, with `point` giving each pixel's
    /// point; by bands on the current rayon pool (serially on one thread or a frame of one
    /// band): the same points and chains either way.
    pub fn trace(
        &mut self,
        edges: &Plane<u8>,
        point: impl Fn(usize, usize) -> EdgePoint + Sync,
        points: &mut Vec<EdgePoint>,
        chains: &mut Vec<Chain>,
    ) {
        let finish = |traced: &[EdgePoint], out: &mut [EdgePoint]| {
            for (o, p) in out.iter_mut().zip(traced) {
                *o = point(p.px as usize, p.py as usize);
            }
        };
        self.trace_pixels(edges, None, &finish, points, chains);
    }

    /// [`Self::trace`] with the sub-pixel points of the gradients' magnitudes. `sorted`,
    /// where given, holds every edge pixel once (as `y * width + x`) in raster order: the
    /// bits are made from it rather than from the map.
    pub(crate) fn trace_gradients(
        &mut self,
        edges: &Plane<u8>,
        sorted: Option<&[u32]>,
        g: &Gradients,
        points: &mut Vec<EdgePoint>,
        chains: &mut Vec<Chain>,
    ) {
        self.trace_pixels(edges, sorted, &|traced, out| refine(g, traced, out), points, chains);
    }

    /// The chains, each pixel's point made by `finish` (see [`Finish`]).
    fn trace_pixels(
        &mut self,
        edges: &Plane<u8>,
        sorted: Option<&[u32]>,
        finish: &impl Finish,
        points: &mut Vec<EdgePoint>,
        chains: &mut Vec<Chain>,
    ) {
        let threads = rayon::current_num_threads();
        // Two a thread, not the four of the other stages: every seam puts more components
        // across a band's edge, and those are traced serially (a detailed 4K frame: 4.6% of
        // its edge pixels in 8 bands, 21% in 32, 41% in 64). At 2 threads 4 and 8 bands
        // trace alike.
        let bands = Bands::new(edges.height(), threads, if threads > 1 { 2 } else { 1 });
        self.trace_bands(edges, sorted, &bands, finish, points, chains);
    }

    /// The chains of `edges` traced over `bands` in parallel: the same points and chains as a
    /// serial trace, each point made by `finish` from its pixel as the bands' chains merge.
    fn trace_bands(
        &mut self,
        edges: &Plane<u8>,
        sorted: Option<&[u32]>,
        bands: &Bands,
        finish: &impl Finish,
        points: &mut Vec<EdgePoint>,
        chains: &mut Vec<Chain>,
    ) {
        let (w, h) = (edges.width(), edges.height());
        self.scratch.resize_with(bands.count + 1, BandChains::default);
        // Clear already, as tracing leaves them, whatever the frame's shape was.
        self.bits.resize(row_words(w) * h, 0);
        let (per_band, rest) = self.scratch.split_at_mut(bands.count);
        let across = &mut rest[0];
        mark_seams(edges, bands, per_band, &mut self.seam);
        // The components inside each band, in parallel, each band on its own rows' bits.
        let band_bits = self.bits.par_chunks_mut(bands.rows * row_words(w));
        band_bits.zip(per_band.par_iter_mut()).enumerate().for_each(|(b, (words, s))| {
            let rows = bands.range(b);
            let (y0, base) = (rows.start, rows.start * w);
            let mut bits = EdgeBits::new(words, w);
            // The band's stretch of the frame's list, where it has one.
            let listed = sorted.map(|list| {
                &list[list.partition_point(|&p| (p as usize) < base)
                    ..list.partition_point(|&p| (p as usize) < rows.end * w)]
            });
            match listed {
                Some(list) => bits.fill_listed(list, base),
                None => bits.fill(&edges.as_slice()[base..rows.end * w]),
            }
            find_crossing(&mut bits, &mut s.crossing);
            s.crossing.sort_unstable();
            let BandChains { points, chains, starts, .. } = s;
            starts.clear();
            let listed = listed.map(|list| (list, base));
            trace_bits(&mut bits, y0, listed, |p| starts.push((p + base) as u32), points, chains);
        });
        // The components that cross a band's edge, over the whole frame, from their pixels in
        // raster order: the bands' bits are clear now, and their lines still at hand.
        let BandChains { points: xp, chains: xc, starts: xs, crossing, .. } = across;
        crossing.clear();
        for (b, s) in per_band.iter().enumerate() {
            let base = (bands.range(b).start * w) as u32;
            crossing.extend(s.crossing.iter().map(|&p| p + base));
        }
        let mut bits = EdgeBits::new(&mut self.bits, w);
        debug_assert!(bits.is_clear(), "the bands' tracing left pixels");
        bits.fill_listed(crossing, 0);
        xs.clear();
        trace_bits(&mut bits, 0, Some((crossing, 0)), |p| xs.push(p as u32), xp, xc);
        debug_assert!(bits.is_clear(), "the crossing tracing left pixels");
        merge(bands, w, per_band, across, finish, points, chains);
    }
}

/// Lists in each band's `crossing` (cleared first) the edge pixels of `edges` on either side
/// of each seam between `bands` that have an 8-neighbour across it (band indices; a pixel of
/// a band one row high may be listed twice, once for each of its seams), with `seam` as the
/// two rows' bits.
fn mark_seams(edges: &Plane<u8>, bands: &Bands, per_band: &mut [BandChains], seam: &mut Vec<u64>) {
    let w = edges.width();
    let n = row_words(w);
    seam.resize(2 * n, 0);
    let (above, below) = seam.split_at_mut(n);
    // A row's pixels widened by one each way, as bits.
    let widened = |r: &[u64], j: usize| {
        let at = |j: usize| r.get(j).copied().unwrap_or(0);
        r[j] | r[j] << 1 | r[j] >> 1 | at(j.wrapping_sub(1)) >> 63 | at(j + 1) << 63
    };
    for s in per_band.iter_mut() {
        s.crossing.clear();
    }
    for b in 1..bands.count {
        let y = bands.range(b).start;
        row_bits(edges.row(y - 1), above);
        row_bits(edges.row(y), below);
        let last = (y - 1 - bands.range(b - 1).start) * w;
        for j in 0..n {
            let up = above[j] & widened(below, j);
            let down = below[j] & widened(above, j);
            for (mask, row, s) in [(up, last, b - 1), (down, 0, b)] {
                let mut m = mask;
                while m != 0 {
                    let x = j * 64 + m.trailing_zeros() as usize - 1;
                    per_band[s].crossing.push((row + x) as u32);
                    m &= m - 1;
                }
            }
        }
    }
}

/// Takes out of `bits` the pixels listed in `crossing` and every pixel 8-connected to them in
/// the band, and lists them all in `crossing` (band indices, unordered, each once).
fn find_crossing(bits: &mut EdgeBits<'_>, crossing: &mut Vec<u32>) {
    let w = bits.width();
    // The seams' pixels, once each.
    crossing.retain(|&p| bits.take(p as usize % w, p as usize / w));
    let mut next = 0;
    while next < crossing.len() {
        let p = crossing[next] as usize;
        next += 1;
        let (x, y) = (p % w, p / w);
        for (dx, dy) in NEIGHBOURS {
            let (nx, ny) = (x.wrapping_add_signed(dx), y.wrapping_add_signed(dy));
            if bits.take(nx, ny) {
                crossing.push((ny * w + nx) as u32);
            }
        }
    }
}

/// Merges the bands' chains and the crossing ones (`across`) into `points` and `chains` in
/// order of their start pixels (the serial trace's order), bands in parallel: the chains that
/// start in a band's rows fill one stretch of the output, their points made by `finish`.
fn merge(
    bands: &Bands,
    w: usize,
    per_band: &mut [BandChains],
    across: &BandChains,
    finish: &impl Finish,
    points: &mut Vec<EdgePoint>,
    chains: &mut Vec<Chain>,
) {
    // The crossing chains that start in a band are a stretch of `across`, as its starts rise.
    let first = |b: usize| across.starts.partition_point(|&p| (p as usize) < bands.range(b).start * w);
    let (mut n_points, mut n_chains) = (0, 0);
    for (b, s) in per_band.iter_mut().enumerate() {
        s.across = first(b)..first(b + 1);
        let extra: usize = across.chains[s.across.clone()].iter().map(|c| c.len as usize).sum();
        s.out = (n_points, s.points.len() + extra, s.chains.len() + s.across.len());
        (n_points, n_chains) = (n_points + s.out.1, n_chains + s.out.2);
    }
    crate::image::grow(points, n_points, EdgePoint::default());
    crate::image::grow(chains, n_chains, Chain::default());
    merge_stretches(per_band, across, finish, points, chains);
}

/// Fills the stretches of `points` and `chains` that `per_band` starts with, halving the
/// bands across threads.
fn merge_stretches(
    per_band: &[BandChains],
    across: &BandChains,
    finish: &impl Finish,
    points: &mut [EdgePoint],
    chains: &mut [Chain],
) {
    if per_band.len() > 1 {
        let (left, right) = per_band.split_at(per_band.len() / 2);
        let (np, nc) = left.iter().fold((0, 0), |(p, c), s| (p + s.out.1, c + s.out.2));
        let ((pl, pr), (cl, cr)) = (points.split_at_mut(np), chains.split_at_mut(nc));
        rayon::join(
            || merge_stretches(left, across, finish, pl, cl),
            || merge_stretches(right, across, finish, pr, cr),
        );
        return;
    }
    let Some(s) = per_band.first() else { return };
    let (mut i, mut j, mut at) = (0, s.across.start, 0);
    for out in chains.iter_mut() {
        // The next chain by start: the band's own, or a crossing one that starts before it.
        let own = i < s.chains.len() && (j >= s.across.end || s.starts[i] < across.starts[j]);
        let (src, chain) = if own { (&s.points, s.chains[i]) } else { (&across.points, across.chains[j]) };
        if own {
            i += 1;
        } else {
            j += 1;
        }
        let (from, len) = (chain.start as usize, chain.len as usize);
        finish(&src[from..], &mut points[at..at + len]);
        *out = Chain { start: (s.out.0 + at) as u32, ..chain };
        at += len;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hysteresis::EDGE;
    use ravs_tests::Rng;

    /// Random magnitudes and directions.
    fn gradients(rng: &mut Rng, w: usize, h: usize) -> Gradients {
        let mut g = Gradients::default();
        g.resize(w, h);
        for v in g.mag.as_mut_slice() {
            *v = rng.below(4000) as u16;
        }
        for d in g.dir.as_mut_slice() {
            *d = rng.below(4) as u8;
        }
        g
    }

    /// `walks` random walks of `steps` edge pixels, crossing each other, at least `margin`
    /// pixels inside the frame's border (1: as suppression leaves them, where the sub-pixel
    /// points read the magnitudes around each pixel).
    fn walks(rng: &mut Rng, (w, h): (usize, usize), walks: usize, steps: usize, margin: usize) -> Plane<u8> {
        let mut edges = Plane::<u8>::new(w, h);
        let (lo, hi) = (margin as isize, ((w - margin) as isize - 1, (h - margin) as isize - 1));
        for _ in 0..walks {
            let (mut x, mut y) =
                (lo + rng.below((hi.0 - lo + 1) as u64) as isize, lo + rng.below((hi.1 - lo + 1) as u64) as isize);
            for _ in 0..steps {
                edges.set(x as usize, y as usize, EDGE);
                x = (x + rng.below(3) as isize - 1).clamp(lo, hi.0);
                y = (y + rng.below(3) as isize - 1).clamp(lo, hi.1);
            }
        }
        edges
    }

    /// The serial trace as the module's doc defines it, on the map itself: chains start at the
    /// first untaken pixel in raster order, walk forward, then backward from the start, each
    /// step to the first untaken neighbour in [`NEIGHBOURS`]'s order.
    fn reference(edges: &Plane<u8>, point: impl Fn(usize, usize) -> EdgePoint) -> (Vec<EdgePoint>, Vec<Chain>) {
        let (w, h) = (edges.width() as isize, edges.height() as isize);
        let mut taken: Vec<bool> = edges.as_slice().iter().map(|&v| v != EDGE).collect();
        let (mut points, mut chains) = (Vec::new(), Vec::new());
        for p in 0..taken.len() {
            if taken[p] {
                continue;
            }
            taken[p] = true;
            // The pixels one walk from the start takes, in order.
            let mut half = || {
                let (mut x, mut y) = (p as isize % w, p as isize / w);
                let mut part = Vec::new();
                let free = |taken: &[bool], (nx, ny): (isize, isize)| {
                    (0..w).contains(&nx) && (0..h).contains(&ny) && !taken[(ny * w + nx) as usize]
                };
                while let Some((nx, ny)) =
                    NEIGHBOURS.iter().map(|&(dx, dy)| (x + dx, y + dy)).find(|&q| free(&taken, q))
                {
                    taken[(ny * w + nx) as usize] = true;
                    (x, y) = (nx, ny);
                    part.push(point(x as usize, y as usize));
                }
                part
            };
            let forward = half();
            let backward = half();
            let start = points.len();
            points.extend(backward.into_iter().rev());
            points.push(point(p % w as usize, p / w as usize));
            points.extend(forward);
            let (a, b) = (points[start], points[points.len() - 1]);
            let len = points.len() - start;
            let closed = len >= 3 && (a.px as i32 - b.px as i32).abs() <= 1 && (a.py as i32 - b.py as i32).abs() <= 1;
            chains.push(Chain { start: start as u32, len: len as u32, closed });
        }
        (points, chains)
    }

    #[test]
    fn chains_traced_by_bands_equal_the_serial_trace() {
        let mut rng = Rng(0xba2d5);
        let (w, h) = (203, 97);
        let g = gradients(&mut rng, w, h);
        for trial in 0..6 {
            // Walks long enough to cross several bands, and on the last trials a full row and
            // a full column: a component that crosses every seam.
            let mut edges = walks(&mut rng, (w, h), 10 + 10 * trial, 80, 1);
            if trial >= 4 {
                (1..w - 1).for_each(|x| edges.set(x, h / 2, EDGE));
                (1..h - 1).for_each(|y| edges.set(w / 3, y, EDGE));
            }
            let list: Vec<u32> = (0..w * h).filter(|&p| edges.as_slice()[p] == EDGE).map(|p| p as u32).collect();
            let before = edges.as_slice().to_vec();
            let (want_points, want_chains) = reference(&edges, |x, y| point(&g, x, y));
            assert!(want_chains.len() > 5);
            for rows in [1, 2, 3, 7, 16, 40, h] {
                let bands = Bands { rows, count: h.div_ceil(rows), height: h };
                let mut tracer = BandTracer::default();
                for sorted in [None, Some(&list[..])] {
                    let (mut points, mut chains) = (vec![EdgePoint::default(); 3], vec![Chain::default(); 2]);
                    tracer.trace_bands(&edges, sorted, &bands, &|t, o| refine(&g, t, o), &mut points, &mut chains);
                    let case = format!("trial {trial}, bands of {rows} rows, listed {}", sorted.is_some());
                    assert_eq!(chains, want_chains, "{case}");
                    assert_eq!(points, want_points, "{case}");
                    assert_eq!(edges.as_slice(), before, "{case}: the map is only read");
                }
            }
        }
    }

    #[test]
    fn the_tracer_gives_the_serial_chains_on_any_pool_and_with_any_point() {
        let mut rng = Rng(0x7a3c);
        let (w, h) = (131, 257);
        let g = gradients(&mut rng, w, h);
        let edges = walks(&mut rng, (w, h), 40, 120, 1);
        let list: Vec<u32> = (0..w * h).filter(|&p| edges.as_slice()[p] == EDGE).map(|p| p as u32).collect();
        let (want_points, want_chains) = reference(&edges, |x, y| point(&g, x, y));
        let mut tracer = BandTracer::default();
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            // The same tracer frame after frame, as the detector keeps it.
            for sorted in [Some(&list[..]), None, Some(&list[..])] {
                let (mut points, mut chains) = (Vec::new(), Vec::new());
                pool.install(|| tracer.trace_gradients(&edges, sorted, &g, &mut points, &mut chains));
                assert_eq!((&points, &chains), (&want_points, &want_chains), "{threads} threads");
                let (mut by_point, mut by_point_chains) = (Vec::new(), Vec::new());
                pool.install(|| tracer.trace(&edges, |x, y| point(&g, x, y), &mut by_point, &mut by_point_chains));
                assert_eq!((&by_point, &by_point_chains), (&want_points, &want_chains), "{threads} threads, trace");
            }
        }
    }

    #[test]
    fn chains_run_along_the_frames_border_as_anywhere_else() {
        let mut rng = Rng(0xb0d3);
        let (w, h) = (70, 45);
        let mut edges = walks(&mut rng, (w, h), 30, 90, 0);
        // Every border pixel: chains around the frame, crossing every seam.
        for x in 0..w {
            edges.set(x, 0, EDGE);
            edges.set(x, h - 1, EDGE);
        }
        for y in 0..h {
            edges.set(0, y, EDGE);
            edges.set(w - 1, y, EDGE);
        }
        let (want_points, want_chains) = reference(&edges, pixel);
        assert!(want_chains.len() > 3 && want_chains[0].len as usize > w, "{:?}", &want_chains[..1]);
        let pool = rayon::ThreadPoolBuilder::new().num_threads(3).build().unwrap();
        let (mut points, mut chains) = (Vec::new(), Vec::new());
        pool.install(|| BandTracer::default().trace(&edges, pixel, &mut points, &mut chains));
        assert_eq!((points, chains), (want_points, want_chains));
    }
}
