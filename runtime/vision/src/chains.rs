//! Linked edges as ordered pixel chains, with sub-pixel positions from a parabola fitted to the
//! magnitude across the edge.
//!
//! Tracing is serial by definition (each chain starts at the first pixel no earlier chain
//! took), but a chain only ever meets pixels of its own 8-connected component, so the chains
//! of one component are those of tracing that component alone. [`BandTracer`] uses this: the
//! components inside a band of rows are traced band by band in parallel, the few that cross a
//! band's edge after them, and the chains are merged in order of their starts: the chains of
//! the serial trace, exactly.

use crate::bands::Bands;
use crate::gradient::Gradients;
use crate::hysteresis::{EDGE, next_edge};
use crate::image::Plane;
use crate::nms::SECTOR_STEP;
use crate::simd::prefetch;
use crate::subpixel::parabola_peak;

/// Marks pixels already put on a chain while tracing; restored to [`EDGE`] afterwards.
const TRACED: u8 = 254;

/// Marks, while bands are traced, the pixels of components that cross a band's edge; restored
/// to [`EDGE`] afterwards.
const CROSSING: u8 = 252;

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

/// Edge pixel (x, y) as a point at the pixel, for [`refine_points`] to refine.
fn pixel(x: usize, y: usize) -> EdgePoint {
    EdgePoint { x: x as f32, y: y as f32, px: x as u16, py: y as u16 }
}

/// Points traced at their pixels, each refined to its sub-pixel [`point`], in parallel: the
/// trace is serial at the bands' seams and waits on its map's loads, while this pass shares
/// out among the threads (on a detailed frame it is about half of the chains' work).
fn refine_points(g: &Gradients, points: &mut [EdgePoint]) {
    use rayon::prelude::*;
    let (w, fetch) = (g.mag.width(), Fetch::of(Some(g), false));
    points.par_chunks_mut(REFINE_CHUNK).for_each(|chunk| {
        for i in 0..chunk.len() {
            // What a point a few on reads, fetched now: chains jump between rows.
            if let Some(a) = chunk.get(i + REFINE_AHEAD) {
                fetch.pixel(a.py as usize * w + a.px as usize);
            }
            let p = &mut chunk[i];
            *p = point(g, p.px as usize, p.py as usize);
        }
    });
}

/// Points a task of [`refine_points`] refines.
const REFINE_CHUNK: usize = 8192;

/// Points ahead whose planes [`refine_points`] fetches.
const REFINE_AHEAD: usize = 16;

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

/// Pixels ahead along a chain's last step whose rows tracing fetches before it gets there.
const AHEAD: isize = 12;

/// Follows untraced edge pixels from (x, y), appending them to `points`; `fetch` is told the
/// pixel the chain will likely reach a few steps on, to fetch what `point` will read there.
fn walk(
    edges: &mut [u8],
    (w, h): (isize, isize),
    point: &impl Fn(usize, usize) -> EdgePoint,
    fetch: Fetch<'_>,
    (mut x, mut y): (usize, usize),
    points: &mut Vec<EdgePoint>,
) {
    'outer: loop {
        for (dx, dy) in NEIGHBOURS {
            let (nx, ny) = (x as isize + dx, y as isize + dy);
            if nx < 0 || ny < 0 || nx >= w || ny >= h {
                continue;
            }
            let q = (ny * w + nx) as usize;
            if edges[q] == EDGE {
                edges[q] = TRACED;
                (x, y) = (nx as usize, ny as usize);
                // The chain likely goes on this way: fetch the rows it will reach.
                let (ax, ay) = (nx + AHEAD * dx, ny + AHEAD * dy);
                if ax >= 0 && ay >= 0 && ax < w && ay < h {
                    let a = (ay * w + ax) as usize;
                    prefetch(edges, a);
                    fetch.pixel(a);
                }
                points.push(point(x, y));
                continue 'outer;
            }
        }
        return;
    }
}

/// Traces every edge pixel of `edges` onto exactly one chain, in raster order of chain starts.
/// `sorted`, where given, holds every edge pixel once (as `y * width + x`) in raster order:
/// the chains start from it rather than from a scan of the map.
pub(crate) fn trace_into(
    edges: &mut Plane<u8>,
    sorted: Option<&[u32]>,
    g: &Gradients,
    points: &mut Vec<EdgePoint>,
    chains: &mut Vec<Chain>,
) {
    let (w, h) = (edges.width(), edges.height());
    let e = edges.as_mut_slice();
    let (point, fetch) = (|x, y| point(g, x, y), Fetch::of(Some(g), sorted.is_none()));
    match sorted {
        Some(list) => trace_from(e, (w, h, 0), listed(list, 0), point, fetch, |_| {}, points, chains),
        None => trace_from(e, (w, h, 0), next_edge, point, fetch, |_| {}, points, chains),
    }
}

/// The start finder of a trace from `list` (edge pixels in raster order, as `offset` plus the
/// traced slice's index): the first listed pixel at or after `from` still untraced, as a scan
/// would find it.
fn listed(list: &[u32], offset: usize) -> impl FnMut(&[u8], usize) -> Option<usize> + '_ {
    let mut next = 0;
    move |e: &[u8], from: usize| {
        while next < list.len() && (list[next] as usize - offset < from || e[list[next] as usize - offset] != EDGE) {
            next += 1;
        }
        list.get(next).map(|&p| p as usize - offset)
    }
}

/// Scratch of [`trace_bands`] for one band (and one for the crossing components).
#[derive(Default)]
struct BandChains {
    points: Vec<EdgePoint>,
    chains: Vec<Chain>,
    /// Each chain's start pixel, as `y * width + x`.
    starts: Vec<u32>,
    /// The band's pixels on components that cross its edges, in raster order once traced.
    crossing: Vec<u32>,
    /// The crossing chains that start in the band's rows (indices into the crossing scratch).
    across: std::ops::Range<usize>,
    /// Where the band's stretch of the merged output starts in the points, and its numbers of
    /// points and chains.
    out: (usize, usize, usize),
}

/// Chain tracing by bands of rows in parallel on the current rayon pool (see the module's
/// doc), with its scratch kept from frame to frame: the points and chains of [`trace_with`].
#[derive(Default)]
pub struct BandTracer {
    /// Per band, and one for the components that cross a band's edge.
    scratch: Vec<BandChains>,
}

impl BandTracer {
    /// [`trace_with`] by bands on the current rayon pool (serially on one thread or a frame of
    /// one band): the same points and chains. The edge map holds only 0 and [`EDGE`], none on
    /// the frame's border.
    pub fn trace(
        &mut self,
        edges: &mut Plane<u8>,
        point: impl Fn(usize, usize) -> EdgePoint + Sync,
        points: &mut Vec<EdgePoint>,
        chains: &mut Vec<Chain>,
    ) {
        match self.bands(edges.height()) {
            Some(bands) => trace_bands(edges, None, &point, Fetch::NONE, &bands, &mut self.scratch, points, chains),
            None => trace_with(edges, point, points, chains),
        }
    }

    /// [`trace_into`] by bands on the current rayon pool: the same points and chains. The
    /// bands trace pixels only, and the sub-pixel points follow in parallel (see
    /// [`refine_points`]).
    pub(crate) fn trace_gradients(
        &mut self,
        edges: &mut Plane<u8>,
        sorted: Option<&[u32]>,
        g: &Gradients,
        points: &mut Vec<EdgePoint>,
        chains: &mut Vec<Chain>,
    ) {
        match self.bands(edges.height()) {
            Some(bands) => {
                let fetch = Fetch::of(None, sorted.is_none());
                trace_bands(edges, sorted, &pixel, fetch, &bands, &mut self.scratch, points, chains);
                refine_points(g, points);
            }
            None => trace_into(edges, sorted, g, points, chains),
        }
    }

    /// The bands of a frame `height` rows high for the current pool, with the scratch sized
    /// for them; none where tracing is serial.
    fn bands(&mut self, height: usize) -> Option<Bands> {
        let threads = rayon::current_num_threads();
        // Two a thread, not the four of the other stages: every seam puts more components
        // across a band's edge, and those are traced serially (a detailed 4K frame: 4.6% of
        // its edge pixels in 8 bands, 21% in 32, 41% in 64). At 2 threads 4 and 8 bands
        // trace alike.
        let bands = Bands::new(height, threads, 2);
        (threads > 1 && bands.count > 1).then(|| {
            self.scratch.resize_with(bands.count + 1, BandChains::default);
            bands
        })
    }
}

/// [`trace_with`] over `bands` in parallel, with `scratch` (one more than the bands), `point`
/// and `fetch` as [`trace_from`] takes them: the same points and chains. The edge map holds
/// only 0 and [`EDGE`].
#[allow(clippy::too_many_arguments)]
fn trace_bands(
    edges: &mut Plane<u8>,
    sorted: Option<&[u32]>,
    point: &(impl Fn(usize, usize) -> EdgePoint + Sync),
    fetch: Fetch<'_>,
    bands: &Bands,
    scratch: &mut [BandChains],
    points: &mut Vec<EdgePoint>,
    chains: &mut Vec<Chain>,
) {
    use rayon::prelude::*;
    let (w, h) = (edges.width(), edges.height());
    let e = edges.as_mut_slice();
    mark_seams(e, w, bands);
    let (per_band, rest) = scratch.split_at_mut(bands.count);
    let across = &mut rest[0];
    // The components inside each band, in parallel; each band's pixels stay its own.
    e.par_chunks_mut(bands.rows * w).zip(per_band.par_iter_mut()).enumerate().for_each(|(b, (rows, s))| {
        let y0 = b * bands.rows;
        let (n, base) = (rows.len() / w, y0 * w);
        find_crossing(rows, w, n, &mut s.crossing);
        let BandChains { points, chains, starts, .. } = s;
        let point = |x: usize, y: usize| point(x, y + y0);
        let fetch = fetch.rows_from(y0);
        starts.clear();
        let start = |p: usize| starts.push((p + base) as u32);
        match sorted {
            Some(list) => {
                let band = &list[list.partition_point(|&p| (p as usize) < base)
                    ..list.partition_point(|&p| (p as usize) < base + rows.len())];
                trace_from(rows, (w, n, y0), listed(band, base), point, fetch, start, points, chains)
            }
            None => trace_from(rows, (w, n, y0), next_edge, point, fetch, start, points, chains),
        }
        for p in s.crossing.iter_mut() {
            rows[*p as usize] = EDGE;
            *p += base as u32;
        }
        s.crossing.sort_unstable();
    });
    // The components that cross a band's edge, over the whole frame, from their pixels.
    across.crossing.clear();
    for s in per_band.iter() {
        across.crossing.extend_from_slice(&s.crossing);
    }
    let BandChains { points: xp, chains: xc, starts: xs, crossing, .. } = across;
    xs.clear();
    trace_from(e, (w, h, 0), listed(crossing, 0), point, fetch.pixels_only(), |p| xs.push(p as u32), xp, xc);
    merge(bands, w, per_band, across, points, chains);
}

/// Marks [`CROSSING`] the edge pixels on either side of each seam between bands that have an
/// 8-neighbour across it.
fn mark_seams(e: &mut [u8], w: usize, bands: &Bands) {
    let is_edge = |v: u8| v == EDGE || v == CROSSING;
    for b in 1..bands.count {
        let y = bands.range(b).start;
        for x in 0..w {
            let near = |e: &[u8], row: usize| (x.saturating_sub(1)..(x + 2).min(w)).any(|nx| is_edge(e[row * w + nx]));
            if is_edge(e[(y - 1) * w + x]) && near(e, y) {
                e[(y - 1) * w + x] = CROSSING;
            }
            if is_edge(e[y * w + x]) && near(e, y - 1) {
                e[y * w + x] = CROSSING;
            }
        }
    }
}

/// Finds the band's pixels (its `n` rows of `w` in `rows`) 8-connected within the band to a
/// [`CROSSING`] pixel of its first or last row, marks them [`CROSSING`] too, and lists all of
/// them in `out` (band indices, unordered).
fn find_crossing(rows: &mut [u8], w: usize, n: usize, out: &mut Vec<u32>) {
    out.clear();
    let edge_rows = if n > 1 { [0, n - 1] } else { [0, usize::MAX] };
    for y in edge_rows.into_iter().filter(|&y| y < n) {
        out.extend((y * w..(y + 1) * w).filter(|&i| rows[i] == CROSSING).map(|i| i as u32));
    }
    let mut next = 0;
    while next < out.len() {
        let p = out[next] as usize;
        next += 1;
        let (x, y) = (p % w, p / w);
        for (dx, dy) in NEIGHBOURS {
            let (nx, ny) = (x as isize + dx, y as isize + dy);
            if nx < 0 || ny < 0 || nx >= w as isize || ny >= n as isize {
                continue;
            }
            let q = ny as usize * w + nx as usize;
            if rows[q] == EDGE {
                rows[q] = CROSSING;
                out.push(q as u32);
            }
        }
    }
}

/// Merges the bands' chains and the crossing ones (`across`) into `points` and `chains` in
/// order of their start pixels (the serial trace's order), bands in parallel: the chains that
/// start in a band's rows fill one stretch of the output.
fn merge(
    bands: &Bands,
    w: usize,
    per_band: &mut [BandChains],
    across: &BandChains,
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
    merge_stretches(per_band, across, points, chains);
}

/// Fills the stretches of `points` and `chains` that `per_band` starts with, halving the
/// bands across threads.
fn merge_stretches(per_band: &[BandChains], across: &BandChains, points: &mut [EdgePoint], chains: &mut [Chain]) {
    if per_band.len() > 1 {
        let (left, right) = per_band.split_at(per_band.len() / 2);
        let (np, nc) = left.iter().fold((0, 0), |(p, c), s| (p + s.out.1, c + s.out.2));
        let ((pl, pr), (cl, cr)) = (points.split_at_mut(np), chains.split_at_mut(nc));
        rayon::join(|| merge_stretches(left, across, pl, cl), || merge_stretches(right, across, pr, cr));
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
        points[at..at + len].copy_from_slice(&src[from..from + len]);
        *out = Chain { start: (s.out.0 + at) as u32, ..chain };
        at += len;
    }
}

/// Traces every edge pixel of `edges` onto exactly one chain, in raster order of chain starts,
/// with `point` giving each pixel's sub-pixel point.
pub fn trace_with(
    edges: &mut Plane<u8>,
    point: impl Fn(usize, usize) -> EdgePoint,
    points: &mut Vec<EdgePoint>,
    chains: &mut Vec<Chain>,
) {
    let (w, h) = (edges.width(), edges.height());
    trace_from(edges.as_mut_slice(), (w, h, 0), next_edge, point, Fetch::NONE, |_| {}, points, chains)
}

/// Rows ahead of the chains' starts that tracing fetches where it scans a dense map: a chain
/// mostly runs down from its start, and its steps are too short and too few to hide a wait on
/// memory each (a detailed 4K frame's chains about 0.8x).
const LEAD_ROWS: usize = 16;

/// What tracing fetches of the planes `point` reads before it gets there: nothing, or the
/// gradients' magnitudes and directions (rows from `row0` of the frame on, where the traced
/// map's rows count from), and `lead` rows below each chain's start.
#[derive(Clone, Copy)]
struct Fetch<'a> {
    g: Option<&'a Gradients>,
    row0: usize,
    lead: usize,
}

impl<'a> Fetch<'a> {
    /// Fetches nothing (`point` reads no plane).
    const NONE: Self = Self { g: None, row0: 0, lead: 0 };

    /// Fetches what [`point`] reads of `g` (where given), and where `dense` (the map is
    /// scanned for starts, not listed, so its edges fill most rows) whole rows below the
    /// starts too: on a sparse map most of those rows would hold no edge.
    fn of(g: Option<&'a Gradients>, dense: bool) -> Self {
        Self { g, row0: 0, lead: if dense { LEAD_ROWS } else { 0 } }
    }

    /// The same for a map whose rows start at row `y0` of this one's.
    fn rows_from(self, y0: usize) -> Self {
        Self { row0: self.row0 + y0, ..self }
    }

    /// The same without the rows: for starts that jump (the crossing chains').
    fn pixels_only(self) -> Self {
        Self { lead: 0, ..self }
    }

    /// The magnitudes [`point`] reads around pixel `i` of the map (the rows above and below
    /// too) and its direction.
    #[inline(always)]
    fn pixel(self, i: usize) {
        if let Some(g) = self.g {
            let (m, w) = (g.mag.as_slice(), g.mag.width());
            let i = i + self.row0 * w;
            prefetch(g.dir.as_slice(), i);
            prefetch(m, i);
            prefetch(m, i.wrapping_sub(w));
            prefetch(m, i + w);
        }
    }

    /// Row `y` of the map's magnitudes and directions, a cache line at a time.
    fn row(self, y: usize) {
        if let Some(g) = self.g {
            let y = y + self.row0;
            fetch_row(g.mag.row(y));
            fetch_row(g.dir.row(y));
        }
    }
}

/// Fetches the cache lines of `row`.
fn fetch_row<T>(row: &[T]) {
    let step = (64 / std::mem::size_of::<T>()).max(1);
    for i in (0..row.len()).step_by(step) {
        prefetch(row, i);
    }
}

/// [`trace_with`] on the `w` x `h` map `e` (rows from `row0` of the frame, where `point`'s
/// rows count from), with `next(e, from)` giving the first [`EDGE`] pixel at or after `from`,
/// and `started` told each chain's start pixel.
#[allow(clippy::too_many_arguments)]
fn trace_from(
    e: &mut [u8],
    (w, h, row0): (usize, usize, usize),
    mut next: impl FnMut(&[u8], usize) -> Option<usize>,
    point: impl Fn(usize, usize) -> EdgePoint,
    fetch: Fetch<'_>,
    mut started: impl FnMut(usize),
    points: &mut Vec<EdgePoint>,
    chains: &mut Vec<Chain>,
) {
    points.clear();
    chains.clear();
    let size = (w as isize, h as isize);
    let mut from = 0;
    // The next row to fetch: the rows from above the start's to `fetch.lead` below it are
    // fetched as the starts move down.
    let mut fetched = 0;
    while let Some(p) = next(e, from) {
        from = p + 1;
        started(p);
        let (x, y) = (p % w, p / w);
        if fetch.lead > 0 {
            fetched = fetched.max(y.saturating_sub(1));
            while fetched < (y + fetch.lead + 1).min(h) {
                fetch_row(&e[fetched * w..(fetched + 1) * w]);
                fetch.row(fetched);
                fetched += 1;
            }
        }
        let start = points.len();
        e[p] = TRACED;
        points.push(point(x, y));
        walk(e, size, &point, fetch, (x, y), points);
        let forward = points.len() - start;
        walk(e, size, &point, fetch, (x, y), points);
        // [start, forward part, backward part] -> [reversed backward part, start, forward part].
        let chain = &mut points[start..];
        let len = chain.len();
        chain.reverse();
        chain[len - forward..].reverse();
        let (a, b) = (chain[0], chain[len - 1]);
        let closed = len >= 3 && (a.px as i32 - b.px as i32).abs() <= 1 && (a.py as i32 - b.py as i32).abs() <= 1;
        chains.push(Chain { start: start as u32, len: len as u32, closed });
    }
    for pt in points.iter() {
        e[(pt.py as usize - row0) * w + pt.px as usize] = EDGE;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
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

    /// `walks` random walks of `steps` edge pixels, crossing each other; inside the frame's
    /// border, as suppression leaves them.
    fn walks(rng: &mut Rng, w: usize, h: usize, walks: usize, steps: usize) -> Plane<u8> {
        let mut edges = Plane::<u8>::new(w, h);
        for _ in 0..walks {
            let (mut x, mut y) = (1 + rng.below(w as u64 - 2) as isize, 1 + rng.below(h as u64 - 2) as isize);
            for _ in 0..steps {
                edges.set(x as usize, y as usize, EDGE);
                x = (x + rng.below(3) as isize - 1).clamp(1, w as isize - 2);
                y = (y + rng.below(3) as isize - 1).clamp(1, h as isize - 2);
            }
        }
        edges
    }

    #[test]
    fn chains_from_the_list_equal_chains_from_the_scan() {
        let mut rng = Rng(21);
        let (w, h) = (257, 131);
        let g = gradients(&mut rng, w, h);
        // Sparse enough to be listed.
        let mut edges = walks(&mut rng, w, h, 12, 60);
        let list: Vec<u32> = (0..w * h).filter(|&p| edges.as_slice()[p] == EDGE).map(|p| p as u32).collect();
        assert!(list.len() > 100 && list.len() < w * h / 16, "{} edge pixels", list.len());
        let before = edges.as_slice().to_vec();
        let (mut points, mut chains) = (Vec::new(), Vec::new());
        trace_into(&mut edges, None, &g, &mut points, &mut chains);
        let (mut listed_points, mut listed_chains) = (Vec::new(), Vec::new());
        trace_into(&mut edges, Some(&list), &g, &mut listed_points, &mut listed_chains);
        assert!(chains.len() > 1);
        assert_eq!(listed_chains, chains);
        assert_eq!(listed_points, points);
        assert_eq!(edges.as_slice(), before, "the map is restored");
    }

    #[test]
    fn chains_traced_by_bands_equal_the_serial_trace() {
        let mut rng = Rng(0xba2d5);
        let (w, h) = (203, 97);
        let g = gradients(&mut rng, w, h);
        for trial in 0..6 {
            // Walks long enough to cross several bands, and on the last trials a full row and
            // a full column: a component that crosses every seam.
            let mut edges = walks(&mut rng, w, h, 10 + 10 * trial, 80);
            if trial >= 4 {
                (1..w - 1).for_each(|x| edges.set(x, h / 2, EDGE));
                (1..h - 1).for_each(|y| edges.set(w / 3, y, EDGE));
            }
            let list: Vec<u32> = (0..w * h).filter(|&p| edges.as_slice()[p] == EDGE).map(|p| p as u32).collect();
            let before = edges.as_slice().to_vec();
            let (mut want_points, mut want_chains) = (Vec::new(), Vec::new());
            trace_into(&mut edges, None, &g, &mut want_points, &mut want_chains);
            assert!(want_chains.len() > 5);
            for rows in [1, 2, 3, 7, 16, 40, h] {
                let bands = Bands { rows, count: h.div_ceil(rows), height: h };
                let mut scratch: Vec<BandChains> = (0..=bands.count).map(|_| BandChains::default()).collect();
                for sorted in [None, Some(&list[..])] {
                    let (mut points, mut chains) = (vec![EdgePoint::default(); 3], vec![Chain::default(); 2]);
                    trace_bands(
                        &mut edges,
                        sorted,
                        &pixel,
                        Fetch::of(None, sorted.is_none()),
                        &bands,
                        &mut scratch,
                        &mut points,
                        &mut chains,
                    );
                    refine_points(&g, &mut points);
                    let case = format!("trial {trial}, bands of {rows} rows, listed {}", sorted.is_some());
                    assert_eq!(chains, want_chains, "{case}");
                    assert_eq!(points, want_points, "{case}");
                    assert_eq!(edges.as_slice(), before, "{case}: the map is restored");
                }
            }
        }
    }
}
