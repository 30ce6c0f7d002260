//! Linked edges as ordered pixel chains, with sub-pixel positions from a parabola fitted to the
//! magnitude across the edge.

use crate::gradient::Gradients;
use crate::hysteresis::{EDGE, next_edge};
use crate::image::Plane;
use crate::nms::SECTOR_STEP;
use crate::simd::prefetch;
use crate::subpixel::parabola_peak;

/// Marks pixels already put on a chain while tracing; restored to [`EDGE`] afterwards.
const TRACED: u8 = 254;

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

/// Follows untraced edge pixels from (x, y), appending them to `points`; `ahead(i)` is told
/// the pixel the chain will likely reach a few steps on, to fetch what `point` will read there.
fn walk(
    edges: &mut [u8],
    (w, h): (isize, isize),
    point: &impl Fn(usize, usize) -> EdgePoint,
    ahead: &impl Fn(usize),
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
                    ahead(a);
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
    match sorted {
        Some(list) => {
            let mut next = 0;
            // The first listed pixel at or after `from` still untraced: the scan's answer.
            let starts = |e: &[u8], from: usize| {
                while next < list.len() && (list[next] < from as u32 || e[list[next] as usize] != EDGE) {
                    next += 1;
                }
                list.get(next).map(|&p| p as usize)
            };
            trace_from(edges, starts, |x, y| point(g, x, y), &|i| fetch(g, i), points, chains)
        }
        None => trace_from(edges, next_edge, |x, y| point(g, x, y), &|i| fetch(g, i), points, chains),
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
    trace_from(edges, next_edge, point, &|_| {}, points, chains)
}

/// Fetches the magnitudes `point` reads around pixel `i` (the rows above and below too) and
/// its direction.
fn fetch(g: &Gradients, i: usize) {
    let (m, w) = (g.mag.as_slice(), g.mag.width());
    prefetch(g.dir.as_slice(), i);
    prefetch(m, i);
    prefetch(m, i.wrapping_sub(w));
    prefetch(m, i + w);
}

/// [`trace_with`], with `next(e, from)` giving the first [`EDGE`] pixel at or after `from`.
fn trace_from(
    edges: &mut Plane<u8>,
    mut next: impl FnMut(&[u8], usize) -> Option<usize>,
    point: impl Fn(usize, usize) -> EdgePoint,
    ahead: &impl Fn(usize),
    points: &mut Vec<EdgePoint>,
    chains: &mut Vec<Chain>,
) {
    points.clear();
    chains.clear();
    let (w, h) = (edges.width(), edges.height());
    let size = (w as isize, h as isize);
    let e = edges.as_mut_slice();
    let mut from = 0;
    while let Some(p) = next(e, from) {
        from = p + 1;
        let (x, y) = (p % w, p / w);
        let start = points.len();
        e[p] = TRACED;
        points.push(point(x, y));
        walk(e, size, &point, ahead, (x, y), points);
        let forward = points.len() - start;
        walk(e, size, &point, ahead, (x, y), points);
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
        e[pt.py as usize * w + pt.px as usize] = EDGE;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chains_from_the_list_equal_chains_from_the_scan() {
        let mut rng = ravs_tests::Rng(21);
        let (w, h) = (257, 131);
        let mut g = Gradients::default();
        g.resize(w, h);
        for v in g.mag.as_mut_slice() {
            *v = rng.below(4000) as u16;
        }
        for d in g.dir.as_mut_slice() {
            *d = rng.below(4) as u8;
        }
        // Random walks of edge pixels, crossing each other, sparse enough to be listed; inside
        // the frame's border, as suppression leaves them.
        let mut edges = Plane::<u8>::new(w, h);
        for _ in 0..12 {
            let (mut x, mut y) = (1 + rng.below(w as u64 - 2) as isize, 1 + rng.below(h as u64 - 2) as isize);
            for _ in 0..60 {
                edges.set(x as usize, y as usize, EDGE);
                x = (x + rng.below(3) as isize - 1).clamp(1, w as isize - 2);
                y = (y + rng.below(3) as isize - 1).clamp(1, h as isize - 2);
            }
        }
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
}
