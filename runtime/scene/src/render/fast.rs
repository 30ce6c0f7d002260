//! The fast render: a camera's rate at a camera's size. The paper and its noise are copied
//! from a few precomputed rows, and only the target is drawn, a row at a time, at a cost that
//! grows with its outline rather than its area:
//!
//! - the target's edges are projected into the image as short chords;
//! - along each row of pixels, the chords that pass through it (or within [`NEAR`] of it)
//!   mark the pixels that may be on an edge; between those stretches every pixel is ink or
//!   paper whole, by the even-odd count of the chords crossing the row to its left;
//! - in the marked stretches each pixel corner is classified by that count as well, and only
//!   the corners within [`NEAR`] of a chord, where a chord and the true (distorted) edge
//!   might disagree, by their ray's hit on the plane as [`Renderer::render`] does.
//!
//! So each corner's class is the one `render` gives it, and where the noise is off the two
//! images are equal to the byte.

use super::{INK, PAPER, PlaneMap, Ray, Renderer, class_of, pixel_value};
use crate::target::Target;
use nalgebra::{Isometry3, Point2, Point3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::Distribution;
use rayon::prelude::*;

/// Rows of pixels in one parallel task, and in one bucket of chords.
const BAND: usize = 8;
/// How close (pixels) to a chord a corner is classified by its ray: far more than a 4-pixel
/// chord's sagitta under any plausible distortion (hundredths of a pixel), the rays' single
/// precision (10⁻⁴) or the camera's projection against its inverse (10⁻¹⁰).
const NEAR: f64 = 0.25;
/// The longest chord (pixels) of a projected edge.
const CHORD: f64 = 4.0;
/// The most chords one row can cross or pass near; a row with more is classified corner by
/// corner over the whole outline.
const ROW_CHORDS: usize = 32;
/// Corners classified in one go along a stretch of edge pixels.
const STRETCH: usize = 64;
/// About how many bytes of rows the backdrop holds (a row at least).
const BACKDROP_BYTES: usize = 1 << 20;

/// What the fast render keeps from frame to frame (allocation-free once warm).
#[derive(Default)]
pub(super) struct Fast {
    /// The precomputed paper, made on the first frame.
    backdrop: Option<Backdrop>,
    /// The target's projected outline as image chords.
    chords: Vec<[Point2<f64>; 2]>,
    /// The chords near each band of rows.
    bands: Bands,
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

/// The chords near each band of [`BAND`] rows that the outline reaches, by a counting sort:
/// those of band `first + i` are `chords[start[i]..start[i + 1]]`.
#[derive(Default)]
struct Bands {
    first: usize,
    start: Vec<usize>,
    chords: Vec<u32>,
    /// The outline's columns, widened by a pixel.
    cols: (f64, f64),
}

impl Bands {
    /// The chords near band `b`; none outside the outline's bands.
    fn near(&self, b: usize) -> &[u32] {
        match b.checked_sub(self.first) {
            Some(i) if i + 1 < self.start.len() => &self.chords[self.start[i]..self.start[i + 1]],
            _ => &[],
        }
    }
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
        self.bucket_chords();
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
        let (bands, chords) = (&self.fast.bands, &self.fast.chords[..]);
        let rows = Rows { target, map: &map, rays: &self.rays, stride, lighting: self.lighting, w, backdrop };
        out.par_chunks_mut(w * BAND).enumerate().for_each(|(band, pixels)| {
            let stream = crate::stream::Stream::new();
            let near = bands.near(band);
            if near.is_empty() {
                // No chord near the band: paper only.
                for (j, row) in pixels.chunks_exact_mut(w).enumerate() {
                    stream.copy(row, pool_row(band * BAND + j));
                }
                return;
            }
            let mut below = Scan::of(chords, near, (band * BAND) as f64 - 0.5);
            for (j, row) in pixels.chunks_exact_mut(w).enumerate() {
                let y = band * BAND + j;
                let frame = pool_row(y);
                let above = below;
                below = Scan::of(chords, near, y as f64 + 0.5);
                let edges = Marks::of(chords, near, y as f64 - 0.5, y as f64 + 0.5, bands.cols);
                rows.draw(row, y, (&above, &below), &edges, frame, &stream);
            }
            // The band's streamed stores fenced before this task ends.
            drop(stream);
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

    /// Sorts the outline's chords into the bands of rows they cross or pass within [`NEAR`]
    /// of (a band's rows of corners run from its first row's top to its last row's bottom).
    fn bucket_chords(&mut self) {
        let h = self.height;
        let Fast { chords, bands, .. } = &mut self.fast;
        let (mut lo, mut hi) = ((f64::MAX, f64::MAX), (f64::MIN, f64::MIN));
        for [a, b] in chords.iter() {
            lo = (lo.0.min(a.x.min(b.x)), lo.1.min(a.y.min(b.y)));
            hi = (hi.0.max(a.x.max(b.x)), hi.1.max(a.y.max(b.y)));
        }
        // Band of image coordinate y (corner row v sits at y = v − ½), within the image.
        let band_of = |y: f64| ((y + 0.5) / BAND as f64).floor().clamp(0.0, ((h - 1) / BAND) as f64) as usize;
        let span = |[a, b]: &[Point2<f64>; 2]| {
            // A band's last row of corners is the next band's first: widened by a row.
            band_of(a.y.min(b.y) - NEAR - 1.0)..=band_of(a.y.max(b.y) + NEAR)
        };
        let (first, last) = (band_of(lo.1 - NEAR - 1.0), band_of(hi.1 + NEAR));
        bands.first = first;
        bands.cols = (lo.0 - 1.0, hi.0 + 1.0);
        bands.start.clear();
        bands.start.resize(last - first + 2, 0);
        for c in chords.iter() {
            for b in span(c) {
                bands.start[b - first + 1] += 1;
            }
        }
        for i in 1..bands.start.len() {
            bands.start[i] += bands.start[i - 1];
        }
        bands.chords.clear();
        bands.chords.resize(bands.start[last - first + 1], 0);
        // Each band's fill position, kept in its own start until the end (then shifted back).
        for (i, c) in chords.iter().enumerate() {
            for b in span(c) {
                let at = &mut bands.start[b - first];
                bands.chords[*at] = i as u32;
                *at += 1;
            }
        }
        for i in (1..bands.start.len()).rev() {
            bands.start[i] = bands.start[i - 1];
        }
        bands.start[0] = 0;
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

/// Column ranges, sorted and merged.
#[derive(Clone, Copy)]
struct Ranges {
    r: [(f64, f64); ROW_CHORDS],
    n: usize,
}

impl Ranges {
    const EMPTY: Ranges = Ranges { r: [(0.0, 0.0); ROW_CHORDS], n: 0 };

    /// The columns within [`NEAR`] of the chords `near` where they run between rows `y0` and
    /// `y1` (widened by [`NEAR`]); None when more than [`ROW_CHORDS`] chords do.
    fn of(chords: &[[Point2<f64>; 2]], near: &[u32], y0: f64, y1: f64) -> Option<Self> {
        let mut s = Self::EMPTY;
        let (y0, y1) = (y0 - NEAR, y1 + NEAR);
        for &i in near {
            let [a, b] = chords[i as usize];
            if a.y.max(b.y) < y0 || a.y.min(b.y) > y1 {
                continue;
            }
            let d = b - a;
            // The part of the chord between the rows; every point of them within NEAR of the
            // chord lies within NEAR of that part's columns.
            let (t0, t1) = if d.y.abs() < 1e-12 {
                (0.0, 1.0)
            } else {
                let (ta, tb) = ((y0 - a.y) / d.y, (y1 - a.y) / d.y);
                (ta.min(tb).max(0.0), ta.max(tb).min(1.0))
            };
            let (x0, x1) = (a.x + d.x * t0, a.x + d.x * t1);
            if s.n == ROW_CHORDS {
                return None;
            }
            s.r[s.n] = (x0.min(x1) - NEAR, x0.max(x1) + NEAR);
            s.n += 1;
        }
        let r = &mut s.r[..s.n];
        r.sort_unstable_by(|p, q| p.0.total_cmp(&q.0));
        let mut k = 0;
        for i in 0..s.n {
            if k > 0 && s.r[i].0 <= s.r[k - 1].1 {
                s.r[k - 1].1 = s.r[k - 1].1.max(s.r[i].1);
            } else {
                s.r[k] = s.r[i];
                k += 1;
            }
        }
        s.n = k;
        Some(s)
    }

    /// The ranges.
    fn all(&self) -> &[(f64, f64)] {
        &self.r[..self.n]
    }
}

/// One row of pixel corners (image row `y`): where the chords cross it, in order, and the
/// columns within [`NEAR`] of a chord; None near: too many chords, every corner by its ray.
#[derive(Clone, Copy)]
struct Scan {
    crossings: [f64; ROW_CHORDS],
    crossed: usize,
    near: Option<Ranges>,
}

impl Scan {
    /// The scan of row `y` over the chords `near` (indices into `chords`), which hold every
    /// chord that crosses or comes within [`NEAR`] of it.
    fn of(chords: &[[Point2<f64>; 2]], near: &[u32], y: f64) -> Self {
        let mut s = Scan { crossings: [0.0; ROW_CHORDS], crossed: 0, near: Ranges::of(chords, near, y, y) };
        for &i in near {
            let [a, b] = chords[i as usize];
            // Half-open in y, as the point test's crossing rule: a vertex on the row counts
            // once for the two chords meeting there.
            if (a.y > y) != (b.y > y) {
                if s.crossed == ROW_CHORDS {
                    s.near = None;
                    break;
                }
                s.crossings[s.crossed] = a.x + (y - a.y) * (b.x - a.x) / (b.y - a.y);
                s.crossed += 1;
            }
        }
        s.crossings[..s.crossed].sort_unstable_by(f64::total_cmp);
        s
    }

    /// The class of everything at column `x` by the chords: ink where an odd number of them
    /// cross the row to its left.
    fn parity(&self, x: f64) -> u8 {
        if self.crossings[..self.crossed].partition_point(|&c| c < x) % 2 == 1 { INK } else { PAPER }
    }

    /// The classes of the corners at columns x0, x0 + 1, ... (as many as `out` holds) by the
    /// chords, [`NEAR_CHORD`] where a chord is near.
    fn classes(&self, x0: f64, out: &mut [u8]) {
        let Some(near) = &self.near else {
            out.fill(NEAR_CHORD);
            return;
        };
        let crossings = &self.crossings[..self.crossed];
        // Crossings left of the corner: sorted, so a cursor that only moves right.
        let mut left = crossings.partition_point(|&c| c < x0);
        for (i, class) in out.iter_mut().enumerate() {
            let x = x0 + i as f64;
            while left < crossings.len() && crossings[left] < x {
                left += 1;
            }
            *class = if near.all().iter().any(|&(a, b)| a <= x && x <= b) {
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

/// The stretches of one row of pixels that may hold an edge, as pixel ranges.
struct Marks {
    r: [(usize, usize); ROW_CHORDS],
    n: usize,
}

impl Marks {
    /// The pixels of the row between image rows `y0` and `y1` that a chord of `near` passes
    /// through or within [`NEAR`] of; the outline's whole width `cols` when too many do.
    fn of(chords: &[[Point2<f64>; 2]], near: &[u32], y0: f64, y1: f64, cols: (f64, f64)) -> Self {
        let mut m = Marks { r: [(0, 0); ROW_CHORDS], n: 0 };
        let mut add = |(x0, x1): (f64, f64)| {
            // Pixel x covers columns [x − ½, x + ½].
            let (p0, p1) = ((x0 + 0.5).floor().max(0.0), (x1 + 0.5).floor());
            if p1 >= p0 {
                m.r[m.n] = (p0 as usize, p1 as usize);
                m.n += 1;
            }
        };
        match Ranges::of(chords, near, y0, y1) {
            Some(r) => r.all().iter().for_each(|&x| add(x)),
            None => add(cols),
        }
        m
    }
}

/// What drawing a row needs.
struct Rows<'a> {
    target: &'a Target,
    map: &'a PlaneMap,
    rays: &'a [Ray],
    stride: usize,
    lighting: super::Lighting,
    w: usize,
    backdrop: &'a Backdrop,
}

impl Rows<'_> {
    /// Draws pixel row `y` into `row` from the scans of its top and bottom corners and the
    /// stretches that may hold an edge, over the paper row `frame`.
    #[inline(never)]
    fn draw(
        &self,
        row: &mut [u8],
        y: usize,
        scans: (&Scan, &Scan),
        edges: &Marks,
        frame: &[u8],
        stream: &crate::stream::Stream,
    ) {
        let w = self.w;
        let (base, ink) = (&self.backdrop.base, &self.backdrop.ink_base);
        let mut x = 0;
        for &(p0, p1) in &edges.r[..edges.n] {
            let p1 = p1.min(w - 1);
            if p0 > p1 || p1 < x {
                continue;
            }
            let p0 = p0.max(x);
            // Between the stretches every pixel is whole: no chord passes through them.
            self.whole(&mut row[x..p0], x, scans.0, &frame[x..p0], stream);
            let mut s = p0;
            while s <= p1 {
                let e = (s + STRETCH - 1).min(p1);
                self.stretch(&mut row[s..=e], s, y, scans, frame, (base, ink));
                s = e + 1;
            }
            x = p1 + 1;
        }
        if x < w {
            self.whole(&mut row[x..], x, scans.0, &frame[x..], stream);
        }
    }

    /// Pixels from column `x0` that no chord passes through: ink or paper whole, as the
    /// chords crossing their top row to the left say.
    fn whole(&self, row: &mut [u8], x0: usize, top: &Scan, frame: &[u8], stream: &crate::stream::Stream) {
        if row.is_empty() {
            return;
        }
        if top.parity(x0 as f64 - 0.5) == INK {
            let xs = x0..x0 + row.len();
            let (base, ink) = (&self.backdrop.base[xs.clone()], &self.backdrop.ink_base[xs]);
            for (((px, &f), &b), &i) in row.iter_mut().zip(frame).zip(base).zip(ink) {
                *px = (i as i16 + f as i16 - b as i16).clamp(0, 255) as u8;
            }
        } else {
            stream.copy(row, frame);
        }
    }

    /// Pixels from column `x0` of row `y` that may be on an edge (at most [`STRETCH`]): their
    /// corners classified, then each drawn as `render` draws it.
    fn stretch(
        &self,
        row: &mut [u8],
        x0: usize,
        y: usize,
        (top, bottom): (&Scan, &Scan),
        frame: &[u8],
        (base, ink): (&[u8], &[u8]),
    ) {
        let n = row.len() + 1;
        let mut class = [[PAPER; STRETCH + 1]; 2];
        for (r, scan) in [top, bottom].into_iter().enumerate() {
            scan.classes(x0 as f64 - 0.5, &mut class[r][..n]);
            for (i, c) in class[r][..n].iter_mut().enumerate() {
                if *c == NEAR_CHORD {
                    // As the exact render does: the ray's hit on the plane, tested.
                    *c = class_of(self.target, self.map.hit(&self.rays[(y + r) * self.stride + x0 + i]));
                }
            }
        }
        for (i, px) in row.iter_mut().enumerate() {
            let x = x0 + i;
            let four = [class[0][i], class[0][i + 1], class[1][i], class[1][i + 1]];
            let noise = frame[x] as i16 - base[x] as i16;
            if four == [PAPER; 4] {
                *px = frame[x];
            } else if four == [INK; 4] {
                *px = (ink[x] as i16 + noise).clamp(0, 255) as u8;
            } else {
                let hit =
                    |u: usize, v: usize| self.map.hit(&self.rays[v * self.stride + u]).unwrap_or_else(Point2::origin);
                let hits = [hit(x, y), hit(x + 1, y), hit(x, y + 1), hit(x + 1, y + 1)];
                let value = pixel_value(self.target, self.lighting.sky, &four, &hits, 0, 2);
                *px = ((value * self.lighting.shade(x, self.w)).round() + noise as f64).clamp(0.0, 255.0) as u8;
            }
        }
    }
}
