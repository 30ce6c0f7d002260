//! The fast render: a camera's rate at a camera's size. The paper and its noise are copied
//! from a few precomputed rows, and only the target is drawn, at a cost that grows with its
//! outline rather than its area:
//!
//! - the target's edges are projected into the image as short chords;
//! - the image is cut into tiles; a tile that no chord comes near lies wholly on one side of
//!   every edge, and each connected set of such tiles is classified by one corner's test;
//! - in the tiles along the edges, each pixel corner is classified by where the chords cross
//!   its row (even-odd), and only the corners close to a chord, where a chord and the true
//!   (distorted) edge might disagree, by their ray's hit on the plane as [`Renderer::render`]
//!   does.
//!
//! So each corner's class is the one `render` gives it, and where the noise is off the two
//! images are equal to the byte.

use super::{INK, PAPER, PlaneMap, Ray, Renderer, pixel_value};
use crate::target::Target;
use nalgebra::{Isometry3, Point2, Point3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::Distribution;
use rayon::prelude::*;

/// Pixels per side of a tile.
const TILE: usize = 8;
/// Corners per side of a tile.
const CORNERS: usize = TILE + 1;
/// How far (pixels) a chord marks the tiles around it as edge tiles: more than [`NEAR`].
const EDGE_MARGIN: f64 = 1.0;
/// How close (pixels) to a chord a corner is classified by its ray: far more than a 4-pixel
/// chord's sagitta under any plausible distortion (hundredths of a pixel), the rays' single
/// precision (10⁻⁴) or the camera's projection against its inverse (10⁻¹⁰).
const NEAR: f64 = 0.25;
/// The longest chord (pixels) of a projected edge.
const CHORD: f64 = 4.0;
/// The most chords one row of corners can cross or come near; a row with more is classified
/// corner by corner.
const ROW_CHORDS: usize = 32;
/// About how many bytes of rows the backdrop holds (a row at least).
const BACKDROP_BYTES: usize = 1 << 20;

/// What the fast render keeps from frame to frame (allocation-free once warm).
#[derive(Default)]
pub(super) struct Fast {
    /// The precomputed paper, made on the first frame.
    backdrop: Option<Backdrop>,
    /// The target's projected outline as image chords.
    chords: Vec<[Point2<f64>; 2]>,
    /// The tiles around that outline.
    tiles: Tiles,
}

/// Rows of plain paper with their noise, copied into each frame in a random order of its own
/// (so the noise differs from frame to frame) before the target is drawn. They are few enough
/// to stay in the cache: copying a 4096x2160 frame from another frame as large costs three
/// times as much.
struct Backdrop {
    /// The paper's grey level these rows are of.
    paper: u8,
    /// The ink's grey level.
    ink: u8,
    /// `round(paper · shade(x))` of each column: a row's pixel less this is its noise.
    base: Vec<u8>,
    /// `round(ink · shade(x))` of each column.
    ink_base: Vec<u8>,
    /// [`Backdrop::rows`] rows of paper and noise.
    pool: Vec<u8>,
    /// How many rows `pool` holds: a power of two.
    rows: usize,
    /// Picks each frame's order of rows.
    rng: ChaCha8Rng,
}

/// What a tile of [`TILE`] x [`TILE`] pixels holds.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Tile {
    /// Not classified yet.
    Open,
    /// Only paper: the backdrop as it is.
    Paper,
    /// Only ink.
    Ink,
    /// Near an edge: classified corner by corner.
    Edge,
}

/// The tiles of the image around the target's outline, row-major; tiles outside are paper.
#[derive(Default)]
struct Tiles {
    cols: std::ops::Range<usize>,
    rows: std::ops::Range<usize>,
    states: Vec<Tile>,
    /// The flood fill's stack of tiles to visit.
    flood: Vec<usize>,
    /// The chords near each tile row (a band of pixel rows), band by band: those of tile row
    /// `rows.start + i` are `band_chords[band_start[i]..band_start[i + 1]]`.
    band_chords: Vec<u32>,
    band_start: Vec<usize>,
}

impl Tiles {
    /// The states of tile row `ty` (within `rows`).
    fn row(&self, ty: usize) -> &[Tile] {
        let n = self.cols.len();
        &self.states[(ty - self.rows.start) * n..][..n]
    }

    /// The chords near tile row `ty` (within `rows`).
    fn chords_near(&self, ty: usize) -> &[u32] {
        let i = ty - self.rows.start;
        &self.band_chords[self.band_start[i]..self.band_start[i + 1]]
    }
}

/// The runs of tiles in one state along a tile row, as pixel columns.
#[derive(Clone)]
struct Runs<'a> {
    /// The row's states, from tile column `first`.
    states: &'a [Tile],
    first: usize,
    /// Image width.
    w: usize,
}

impl Iterator for Runs<'_> {
    type Item = (Tile, std::ops::Range<usize>);

    fn next(&mut self) -> Option<Self::Item> {
        let state = *self.states.first()?;
        let run = self.states.iter().take_while(|&&s| s == state).count();
        let xs = self.first * TILE..((self.first + run) * TILE).min(self.w);
        (self.states, self.first) = (&self.states[run..], self.first + run);
        Some((state, xs))
    }
}

/// Image coordinate `c` in tiles (corner u sits at pixel coordinate u − ½, tile t holds pixels
/// [t·TILE, (t+1)·TILE), so c lies in tile ⌊(c + ½)/TILE⌋), clamped to an image of `n` pixels.
fn tile_of(c: f64, n: usize) -> usize {
    ((c + 0.5) / TILE as f64).floor().clamp(0.0, ((n - 1) / TILE) as f64) as usize
}

impl Renderer {
    /// Renders like [`Renderer::render`], for a camera at the rate of a real one (see the
    /// module): where the noise is off, the image is `render`'s to the byte; with noise, the
    /// target's pixels have that of the copied paper, rounded to whole grey levels. Where the
    /// plane does not fill the view (its horizon in the image) or the target is not wholly in
    /// front of the camera, it renders as `render` does. Returns whether the fast path ran.
    pub fn render_fast(&mut self, target: &Target, c_m_o: &Isometry3<f64>, out: &mut [u8]) -> bool {
        assert_eq!(out.len(), self.width * self.height, "output buffer of the rendered size");
        let (w, h) = (self.width, self.height);
        let stride = w + 1;
        let map = PlaneMap::of(c_m_o);
        // The plane fills the view when the rays of the image's corners and edge midpoints
        // all meet it in front of the camera.
        let probes = [(0, 0), (w / 2, 0), (w, 0), (0, h / 2), (w, h / 2), (0, h), (w / 2, h), (w, h)];
        let fills = probes.iter().all(|&(u, v)| map.hit(&self.rays[v * stride + u]).is_some());
        if !(fills && self.outline(target, c_m_o)) {
            self.render(target, c_m_o, out);
            return false;
        }
        if self.fast.backdrop.as_ref().is_none_or(|b| (b.paper, b.ink) != (target.paper, target.ink)) {
            self.fast.backdrop = Some(self.make_backdrop(target.paper, target.ink));
        }
        self.classify_tiles(target, &map);
        let backdrop = self.fast.backdrop.as_mut().expect("made above");
        // Row y is pool row (a·y + b) mod rows: with `a` odd, a permutation within every
        // `rows` consecutive rows.
        let mask = backdrop.rows - 1;
        let (a, b) = (backdrop.rng.next_u64() as usize | 1, backdrop.rng.next_u64() as usize);
        let backdrop = self.fast.backdrop.as_ref().expect("made above");
        let pool_row = |y: usize| {
            let src = (y.wrapping_mul(a).wrapping_add(b) & mask) * w;
            &backdrop.pool[src..src + w]
        };
        let (tiles, chords) = (&self.fast.tiles, &self.fast.chords[..]);
        let edges = EdgeTiles { target, map: &map, rays: &self.rays, stride, lighting: self.lighting, w };
        // The columns the target's tiles span.
        let span = (tiles.cols.start * TILE).min(w)..(tiles.cols.end * TILE).min(w);
        out.par_chunks_mut(w * TILE).enumerate().for_each(|(ty, band)| {
            let stream = crate::stream::Stream::new();
            if !tiles.rows.contains(&ty) {
                for (j, row) in band.chunks_exact_mut(w).enumerate() {
                    stream.copy(row, pool_row(ty * TILE + j));
                }
                return;
            }
            // Each pixel written once: paper streamed, ink computed from the paper's noise,
            // edge tiles copied the usual way (they are drawn over next).
            let (base, ink) = (&backdrop.base, &backdrop.ink_base);
            let runs = Runs { states: tiles.row(ty), first: tiles.cols.start, w };
            for (j, row) in band.chunks_exact_mut(w).enumerate() {
                let frame = pool_row(ty * TILE + j);
                stream.copy(&mut row[..span.start], &frame[..span.start]);
                stream.copy(&mut row[span.end..], &frame[span.end..]);
                for (state, xs) in runs.clone() {
                    let (row, frame) = (&mut row[xs.clone()], &frame[xs.clone()]);
                    match state {
                        Tile::Open | Tile::Paper => stream.copy(row, frame),
                        Tile::Ink => {
                            for (((px, &f), &b), &i) in row.iter_mut().zip(frame).zip(&base[xs.clone()]).zip(&ink[xs]) {
                                *px = (i as i16 + f as i16 - b as i16).clamp(0, 255) as u8;
                            }
                        }
                        Tile::Edge => row.copy_from_slice(frame),
                    }
                }
            }
            // The band's streamed stores fenced before this task ends.
            drop(stream);
            let rows = band.len() / w;
            // Where the chords cross each row of the band's corners.
            let mut scans = [RowScan::EMPTY; CORNERS];
            for (j, scan) in scans.iter_mut().enumerate().take(rows + 1) {
                *scan = RowScan::of(chords, tiles.chords_near(ty), (ty * TILE + j) as f64 - 0.5);
            }
            for (_, run) in runs.filter(|(s, _)| *s == Tile::Edge) {
                for x0 in run.step_by(TILE) {
                    let (xs, v0) = (x0..(x0 + TILE).min(w), ty * TILE);
                    let mut corners = edges.classify(&scans[..=rows], xs.clone(), v0);
                    for (j, row) in band.chunks_exact_mut(w).enumerate() {
                        let noise = (pool_row(v0 + j), &base[..], &ink[..]);
                        edges.draw_row(&mut corners, j, xs.clone(), row, noise);
                    }
                }
            }
        });
        self.frame += 1;
        true
    }

    /// Projects every polygon edge at `c_m_o` as a polyline of short chords (distortion bends
    /// a straight edge) into the outline; false when part of the target is not in front of the
    /// camera.
    fn outline(&mut self, target: &Target, c_m_o: &Isometry3<f64>) -> bool {
        let chords = &mut self.fast.chords;
        chords.clear();
        for p in target.polygons() {
            for (i, a) in p.iter().enumerate() {
                let b = p[(i + 1) % p.len()];
                let project = |t: f64| {
                    let q = a + (b - a) * t;
                    self.camera.project(&(c_m_o * Point3::new(q.x, q.y, 0.0)))
                };
                let (Some(pa), Some(pb)) = (project(0.0), project(1.0)) else { return false };
                let steps = ((pb - pa).norm() / CHORD).ceil().clamp(1.0, 1e5) as usize;
                let mut from = pa;
                for s in 1..=steps {
                    let Some(to) = project(s as f64 / steps as f64) else { return false };
                    chords.push([from, to]);
                    from = to;
                }
            }
        }
        true
    }

    /// Classifies the tiles around the outline at the plane `map`: edge tiles near a chord
    /// (with the chords near each band of them), the others by one corner per connected set.
    fn classify_tiles(&mut self, target: &Target, map: &PlaneMap) {
        let (w, h) = (self.width, self.height);
        let Fast { chords, tiles, .. } = &mut self.fast;
        let (mut lo, mut hi) = ((f64::MAX, f64::MAX), (f64::MIN, f64::MIN));
        for [a, b] in chords.iter() {
            lo = (lo.0.min(a.x.min(b.x)), lo.1.min(a.y.min(b.y)));
            hi = (hi.0.max(a.x.max(b.x)), hi.1.max(a.y.max(b.y)));
        }
        let m = EDGE_MARGIN;
        let cols = tile_of(lo.0 - m, w)..tile_of(hi.0 + m, w) + 1;
        let rows = tile_of(lo.1 - m, h)..tile_of(hi.1 + m, h) + 1;
        tiles.states.clear();
        tiles.states.resize(cols.len() * rows.len(), Tile::Open);
        tiles.cols = cols.clone();
        tiles.rows = rows.clone();
        for [a, b] in chords.iter() {
            for ty in tile_of(a.y.min(b.y) - m, h)..=tile_of(a.y.max(b.y) + m, h) {
                for tx in tile_of(a.x.min(b.x) - m, w)..=tile_of(a.x.max(b.x) + m, w) {
                    tiles.states[(ty - rows.start) * cols.len() + tx - cols.start] = Tile::Edge;
                }
            }
        }
        // The chords near each band, by a counting sort. A band's last row of corners is the
        // next band's first: a chord near it belongs to both.
        let bands = |[a, b]: &[Point2<f64>; 2]| {
            let (y0, y1) = (a.y.min(b.y) - NEAR, a.y.max(b.y) + NEAR);
            tile_of(y0 - 1.0, h).max(rows.start)..=tile_of(y1, h).min(rows.end - 1)
        };
        tiles.band_start.clear();
        tiles.band_start.resize(rows.len() + 1, 0);
        for c in chords.iter() {
            for ty in bands(c) {
                tiles.band_start[ty - rows.start + 1] += 1;
            }
        }
        for i in 1..tiles.band_start.len() {
            tiles.band_start[i] += tiles.band_start[i - 1];
        }
        tiles.band_chords.clear();
        tiles.band_chords.resize(tiles.band_start[rows.len()], 0);
        let mut fill = std::mem::take(&mut tiles.flood);
        fill.clear();
        fill.extend_from_slice(&tiles.band_start[..rows.len()]);
        for (i, c) in chords.iter().enumerate() {
            for ty in bands(c) {
                tiles.band_chords[fill[ty - rows.start]] = i as u32;
                fill[ty - rows.start] += 1;
            }
        }
        tiles.flood = fill;
        // Tiles away from every edge that touch each other lie in one region between the
        // edges, so one corner's test classifies each connected set of them.
        let (stride, n) = (w + 1, cols.len());
        for start in 0..tiles.states.len() {
            if tiles.states[start] != Tile::Open {
                continue;
            }
            let (u, v) = ((cols.start + start % n) * TILE, (rows.start + start / n) * TILE);
            let inked = map.hit(&self.rays[v * stride + u]).is_some_and(|p| target.inked(p.x, p.y));
            let class = if inked { Tile::Ink } else { Tile::Paper };
            tiles.states[start] = class;
            tiles.flood.clear();
            tiles.flood.push(start);
            while let Some(i) = tiles.flood.pop() {
                let (x, y) = (i % n, i / n);
                let around = [
                    (x > 0).then(|| i - 1),
                    (x + 1 < n).then_some(i + 1),
                    (y > 0).then(|| i - n),
                    (y + 1 < rows.len()).then_some(i + n),
                ];
                for j in around.into_iter().flatten() {
                    if tiles.states[j] == Tile::Open {
                        tiles.states[j] = class;
                        tiles.flood.push(j);
                    }
                }
            }
        }
    }

    /// Rows of plain paper at grey level `paper`, shaded and with the lighting's noise, and
    /// the shaded `ink`.
    fn make_backdrop(&self, paper: u8, ink: u8) -> Backdrop {
        let (w, h, l) = (self.width, self.height, self.lighting);
        let shaded = |g: u8| (0..w).map(|x| (g as f64 * l.shade(x, w)).round().clamp(0.0, 255.0) as u8).collect();
        let base: Vec<u8> = shaded(paper);
        // Enough rows that a frame's rows are distinct when it is at most this tall.
        let rows = (BACKDROP_BYTES / w).clamp(1, h.next_power_of_two()).next_power_of_two();
        let mut pool = vec![0u8; rows * w];
        pool.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
            let mut rng = ChaCha8Rng::seed_from_u64(l.seed ^ (y as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
            for (x, px) in row.iter_mut().enumerate() {
                let n = if l.noise_sigma > 0.0 { self.noise.sample(&mut rng).round() } else { 0.0 };
                *px = (base[x] as f64 + n).clamp(0.0, 255.0) as u8;
            }
        });
        let rng = ChaCha8Rng::seed_from_u64(l.seed ^ 0xBAC4_D409);
        Backdrop { paper, ink, ink_base: shaded(ink), base, pool, rows, rng }
    }
}

/// Where the projected outline crosses one row of pixel corners (image row `y`), and the
/// stretches of it that pass close by.
#[derive(Clone, Copy)]
struct RowScan {
    /// The columns where chords cross the row, in order.
    crossings: [f64; ROW_CHORDS],
    crossed: usize,
    /// Column ranges within [`NEAR`] of a chord.
    near: [(f64, f64); ROW_CHORDS],
    nears: usize,
    /// More chords than the arrays hold: every corner of the row is tested by its ray.
    crowded: bool,
}

impl RowScan {
    const EMPTY: RowScan =
        RowScan { crossings: [0.0; ROW_CHORDS], crossed: 0, near: [(0.0, 0.0); ROW_CHORDS], nears: 0, crowded: false };

    /// The scan of row `y` over the chords `near` (indices into `chords`), which hold every
    /// chord that crosses or comes within [`NEAR`] of it.
    fn of(chords: &[[Point2<f64>; 2]], near: &[u32], y: f64) -> Self {
        let mut s = Self::EMPTY;
        for &i in near {
            let [a, b] = chords[i as usize];
            let d = b - a;
            // Half-open in y, as the point test's crossing rule: a vertex on the row counts
            // once for the two chords meeting there.
            if (a.y > y) != (b.y > y) {
                if s.crossed == ROW_CHORDS {
                    s.crowded = true;
                    return s;
                }
                s.crossings[s.crossed] = a.x + (y - a.y) * d.x / d.y;
                s.crossed += 1;
            }
            if a.y.min(b.y) - NEAR <= y && y <= a.y.max(b.y) + NEAR {
                // The part of the chord within NEAR of the row in y, widened by NEAR in x:
                // every point of the row within NEAR of the chord lies in it.
                let (t0, t1) = if d.y.abs() < 1e-12 {
                    (0.0, 1.0)
                } else {
                    let (ta, tb) = ((y - NEAR - a.y) / d.y, (y + NEAR - a.y) / d.y);
                    (ta.min(tb).max(0.0), ta.max(tb).min(1.0))
                };
                let (x0, x1) = (a.x + d.x * t0, a.x + d.x * t1);
                if s.nears == ROW_CHORDS {
                    s.crowded = true;
                    return s;
                }
                s.near[s.nears] = (x0.min(x1) - NEAR, x0.max(x1) + NEAR);
                s.nears += 1;
            }
        }
        s.crossings[..s.crossed].sort_unstable_by(f64::total_cmp);
        s
    }

    /// The classes of the corners at columns x0, x0 + 1, ... (as many as `out` holds) by the
    /// chords, [`NEAR_CHORD`] where a chord is near.
    fn classes(&self, x0: f64, out: &mut [u8]) {
        if self.crowded {
            out.fill(NEAR_CHORD);
            return;
        }
        let crossings = &self.crossings[..self.crossed];
        // Crossings left of the corner: sorted, so a cursor that only moves right.
        let mut left = crossings.partition_point(|&c| c < x0);
        for (i, class) in out.iter_mut().enumerate() {
            let x = x0 + i as f64;
            while left < crossings.len() && crossings[left] < x {
                left += 1;
            }
            *class = if self.near[..self.nears].iter().any(|&(a, b)| a <= x && x <= b) {
                NEAR_CHORD
            } else if left % 2 == 1 {
                INK
            } else {
                PAPER
            };
        }
    }
}

/// A corner's class while it is yet to be tested by its ray.
const NEAR_CHORD: u8 = 0xFF;

/// The corners of one edge tile: their class, and their plane point where it was needed.
struct Corners {
    class: [u8; CORNERS * CORNERS],
    hits: [Point2<f64>; CORNERS * CORNERS],
    /// The tile's first corner, (column, row).
    origin: (usize, usize),
}

/// What drawing an edge tile needs.
struct EdgeTiles<'a> {
    target: &'a Target,
    map: &'a PlaneMap,
    rays: &'a [Ray],
    stride: usize,
    lighting: super::Lighting,
    w: usize,
}

impl EdgeTiles<'_> {
    /// The ray of corner `k` of the tile `c`.
    fn ray(&self, c: &Corners, k: usize) -> &Ray {
        &self.rays[(c.origin.1 + k / CORNERS) * self.stride + c.origin.0 + k % CORNERS]
    }

    /// Classifies the corners of the tile over pixel columns `xs` and rows from `v0` (as many
    /// as `scans`, one per row of corners).
    #[inline(never)]
    fn classify(&self, scans: &[RowScan], xs: std::ops::Range<usize>, v0: usize) -> Corners {
        const N: usize = CORNERS;
        let mut c = Corners { class: [PAPER; N * N], hits: [Point2::origin(); N * N], origin: (xs.start, v0) };
        for (j, scan) in scans.iter().enumerate() {
            let row = &mut c.class[j * N..][..xs.len() + 1];
            scan.classes(xs.start as f64 - 0.5, row);
            for i in 0..row.len() {
                if row[i] == NEAR_CHORD {
                    // As the exact render does: the ray's hit on the plane, tested.
                    row[i] = match self.map.hit(&self.rays[(v0 + j) * self.stride + xs.start + i]) {
                        Some(p) if self.target.inked(p.x, p.y) => INK,
                        Some(_) => PAPER,
                        None => super::MISS,
                    };
                }
            }
        }
        c
    }

    /// Draws row `j` of the tile over columns `xs` into image row `row`, with the noise of
    /// backdrop row `frame` (`base` its noiseless paper, `ink` the noiseless ink).
    #[inline(never)]
    fn draw_row(
        &self,
        c: &mut Corners,
        j: usize,
        xs: std::ops::Range<usize>,
        row: &mut [u8],
        (frame, base, ink): (&[u8], &[u8], &[u8]),
    ) {
        const N: usize = CORNERS;
        for (i, x) in xs.enumerate() {
            let (top, bottom) = (j * N + i, (j + 1) * N + i);
            let four = [top, top + 1, bottom, bottom + 1];
            let classes = four.map(|k| c.class[k]);
            if classes == [PAPER; 4] {
                // Plain paper: the backdrop's pixel as it is.
                continue;
            }
            if classes == [INK; 4] {
                row[x] = (ink[x] as i16 + frame[x] as i16 - base[x] as i16).clamp(0, 255) as u8;
                continue;
            }
            for k in four {
                c.hits[k] = self.map.hit(self.ray(c, k)).unwrap_or_else(Point2::origin);
            }
            let value = pixel_value(self.target, self.lighting.sky, &c.class, &c.hits, top, bottom);
            let noise = frame[x] as f64 - base[x] as f64;
            row[x] = ((value * self.lighting.shade(x, self.w)).round() + noise).clamp(0.0, 255.0) as u8;
        }
    }
}
