//! The renderer: each pixel is the area-weighted mix of ink and paper over its footprint on the
//! target plane. The plane is intersected at every pixel corner (rays are precomputed once per
//! camera); pixels whose four corners agree are flat, the few on an edge are supersampled 16x16 (edges placed to 1/32 px).

use crate::target::{SceneError, Target, bad};
use nalgebra::{Isometry3, Point2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use servo::PinholeCamera;
use std::ops::RangeInclusive;

/// Samples per side in an edge pixel.
const SUPERSAMPLE: usize = 16;
const MISS: u8 = 0;
const PAPER: u8 = 1;
const INK: u8 = 2;

/// Lighting and sensor effects.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lighting {
    /// Brightness change from the left to the right image border, as a fraction (0.3: the left
    /// border 15% darker, the right one 15% brighter).
    pub gradient: f64,
    /// Standard deviation of additive Gaussian noise, grey levels.
    pub noise_sigma: f64,
    /// Seed of the noise.
    pub seed: u64,
    /// Grey level where a ray misses the plane.
    pub sky: u8,
}

impl Lighting {
    /// The brightness factor of column `x` of a `width`-pixel image.
    fn shade(&self, x: usize, width: usize) -> f64 {
        1.0 + self.gradient * (x as f64 / width as f64 - 0.5)
    }
}

/// Where a ray through the camera meets the target's plane: a ray r meets the plane z = 0 of
/// the target at t = (n·p)/(n·r) (n its normal, p its origin, in the camera frame); in target
/// coordinates the hit is (m0·r, m1·r) / (n·r): one homography for the whole image.
struct PlaneMap {
    normal: Vector3<f64>,
    np: f64,
    m0: Vector3<f64>,
    m1: Vector3<f64>,
}

impl PlaneMap {
    /// The map for the target at pose `c_m_o` (its frame in the camera frame).
    fn of(c_m_o: &Isometry3<f64>) -> Self {
        let o_m_c = c_m_o.inverse();
        let normal = c_m_o.rotation * Vector3::z();
        let np = normal.dot(&c_m_o.translation.vector);
        let r = o_m_c.rotation.to_rotation_matrix().into_inner();
        let tr = o_m_c.translation.vector;
        Self {
            normal,
            np,
            m0: r.row(0).transpose() * np + normal * tr.x,
            m1: r.row(1).transpose() * np + normal * tr.y,
        }
    }

    /// Where `ray` meets the plane in target coordinates; None when it misses it (parallel,
    /// or behind the camera).
    fn hit(&self, ray: &Vector3<f64>) -> Option<Point2<f64>> {
        let nd = self.normal.dot(ray);
        (nd.abs() > 1e-12 && self.np / nd > 0.0).then(|| Point2::new(self.m0.dot(ray) / nd, self.m1.dot(ray) / nd))
    }
}

/// The grey level of the pixel whose corners start at `top` and `bottom` (indices of its
/// top-left and bottom-left corner): `sky` where a corner misses the plane, ink or paper where
/// all four agree, their mix by coverage on an edge. Before shading and noise.
fn pixel_value(target: &Target, sky: u8, class: &[u8], hits: &[Point2<f64>], top: usize, bottom: usize) -> f64 {
    let c = [class[top], class[top + 1], class[bottom], class[bottom + 1]];
    let (ink, paper) = (target.ink as f64, target.paper as f64);
    if c.contains(&MISS) {
        sky as f64
    } else if c == [c[0]; 4] {
        if c[0] == INK { ink } else { paper }
    } else {
        paper + (ink - paper) * coverage(target, hits[top], hits[top + 1], hits[bottom], hits[bottom + 1])
    }
}

impl Default for Lighting {
    fn default() -> Self {
        Self { gradient: 0.0, noise_sigma: 0.0, seed: 1, sky: 128 }
    }
}

/// Renders a target into 8-bit grey images of one size, allocation-free after construction.
pub struct Renderer {
    camera: PinholeCamera,
    width: usize,
    height: usize,
    lighting: Lighting,
    /// Normalised ray (x, y, 1) through each pixel corner, (width + 1) x (height + 1).
    rays: Vec<Vector3<f64>>,
    /// Where each corner's ray meets the plane, in target coordinates.
    hits: Vec<Point2<f64>>,
    /// Whether each corner's ray misses the plane, or meets it on paper or ink.
    class: Vec<u8>,
    frame: u64,
    noise: Normal<f64>,
    /// The precomputed paper of [`Renderer::render_fast`], made on its first call.
    backdrop: Option<Backdrop>,
}

/// Frames of plain paper with their noise, which [`Renderer::render_fast`] copies (shifted by
/// a random number of rows, so the noise differs from frame to frame) before it redraws the
/// target's own pixels.
struct Backdrop {
    /// The paper's grey level these frames are of.
    paper: u8,
    /// `round(paper · shade(x))` of each column: a frame's pixel less this is its noise.
    base: Vec<u8>,
    /// [`BACKDROP_FRAMES`] frames of paper and noise.
    frames: Vec<Vec<u8>>,
    /// Picks the frame and its row shift.
    rng: ChaCha8Rng,
}

/// Distinct noise frames of the backdrop (each also shifted by a random number of rows).
const BACKDROP_FRAMES: usize = 4;

impl Renderer {
    /// A renderer for `camera` at `width` x `height` pixels.
    pub fn new(camera: PinholeCamera, width: usize, height: usize, lighting: Lighting) -> Result<Self, SceneError> {
        camera.validate().map_err(|e| bad("camera", e, "valid intrinsics"))?;
        if !(1..=8192).contains(&width) || !(1..=8192).contains(&height) {
            return Err(bad("size", format!("{width}x{height}"), "1 to 8192 pixels a side"));
        }
        if !(lighting.gradient.is_finite() && lighting.gradient.abs() <= 1.0) {
            return Err(bad("gradient", lighting.gradient, "a fraction in [-1, 1]"));
        }
        let sigma_ok = lighting.noise_sigma.is_finite() && lighting.noise_sigma >= 0.0;
        let noise = Normal::new(0.0, lighting.noise_sigma)
            .ok()
            .filter(|_| sigma_ok)
            .ok_or_else(|| bad("noise_sigma", lighting.noise_sigma, "a standard deviation >= 0 in grey levels"))?;
        // Pixel centres sit at integer coordinates (as in the detector and OpenCV): pixel i
        // covers [i − ½, i + ½].
        let mut rays = Vec::with_capacity((width + 1) * (height + 1));
        for v in 0..=height {
            for u in 0..=width {
                let n = camera.normalise(Point2::new(u as f64 - 0.5, v as f64 - 0.5));
                rays.push(Vector3::new(n.x, n.y, 1.0));
            }
        }
        let (hits, class) = (vec![Point2::origin(); rays.len()], vec![MISS; rays.len()]);
        Ok(Self { camera, width, height, lighting, rays, hits, class, frame: 0, noise, backdrop: None })
    }

    /// The camera.
    pub fn camera(&self) -> &PinholeCamera {
        &self.camera
    }

    /// Image width and height.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Renders `target` at pose `c_m_o` (the target frame in the camera frame) into `out`
    /// (`width * height` bytes, rows packed). Rows are shared among the rayon pool; the noise
    /// of each row has its own stream, so the image does not depend on the thread count.
    pub fn render(&mut self, target: &Target, c_m_o: &Isometry3<f64>, out: &mut [u8]) {
        assert_eq!(out.len(), self.width * self.height, "output buffer of the rendered size");
        let w = self.width;
        let stride = w + 1;
        self.intersect(target, &PlaneMap::of(c_m_o), 0..=w, 0..=self.height);
        let lighting = self.lighting;
        let (hits, class, noise) = (&self.hits, &self.class, self.noise);
        let frame = self.frame;
        self.frame += 1;
        out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
            let mut rng = (lighting.noise_sigma > 0.0).then(|| {
                ChaCha8Rng::seed_from_u64(lighting.seed ^ (frame << 20 | y as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15))
            });
            let (top, bottom) = (y * stride, (y + 1) * stride);
            for (x, px) in row.iter_mut().enumerate() {
                let value = pixel_value(target, lighting.sky, class, hits, top + x, bottom + x);
                let n = rng.as_mut().map_or(0.0, |r| noise.sample(r));
                *px = (value * lighting.shade(x, w) + n).round().clamp(0.0, 255.0) as u8;
            }
        });
    }

    /// Classifies the pixel corners in columns `cols` and rows `rows` at the plane `map`:
    /// where each one's ray meets the target plane, and whether that is ink, paper or a miss.
    fn intersect(&mut self, target: &Target, map: &PlaneMap, cols: RangeInclusive<usize>, rows: RangeInclusive<usize>) {
        let stride = self.width + 1;
        let rays = &self.rays;
        self.hits
            .par_chunks_mut(stride)
            .zip(self.class.par_chunks_mut(stride))
            .enumerate()
            .filter(|(v, _)| rows.contains(v))
            .for_each(|(v, (hits, class))| {
                for u in cols.clone() {
                    class[u] = match map.hit(&rays[v * stride + u]) {
                        Some(p) => {
                            hits[u] = p;
                            if target.inked(p.x, p.y) { INK } else { PAPER }
                        }
                        None => MISS,
                    };
                }
            });
    }

    /// Renders like [`Renderer::render`], for a camera at the rate of a real one: the paper
    /// and its noise come from precomputed frames (copied, shifted by a random number of rows),
    /// and only the pixels within the target's projected bounds are rendered; their noise is
    /// that of the copied frame, rounded to whole grey levels. Where the plane does not fill
    /// the view (its horizon in the image) or the target is not wholly in front of the camera,
    /// it renders as `render` does. Returns whether the fast path ran.
    pub fn render_fast(&mut self, target: &Target, c_m_o: &Isometry3<f64>, out: &mut [u8]) -> bool {
        assert_eq!(out.len(), self.width * self.height, "output buffer of the rendered size");
        let (w, h) = (self.width, self.height);
        let stride = w + 1;
        let map = PlaneMap::of(c_m_o);
        // The plane fills the view when the rays of the image's corners and edge midpoints
        // all meet it in front of the camera.
        let probes = [(0, 0), (w / 2, 0), (w, 0), (0, h / 2), (w, h / 2), (0, h), (w / 2, h), (w, h)];
        let fills = probes.iter().all(|&(u, v)| map.hit(&self.rays[v * stride + u]).is_some());
        let Some((x0, y0, x1, y1)) = fills.then(|| self.target_bounds(target, c_m_o)).flatten() else {
            self.render(target, c_m_o, out);
            return false;
        };
        if self.backdrop.as_ref().is_none_or(|b| b.paper != target.paper) {
            self.backdrop = Some(self.make_backdrop(target.paper));
        }
        let rng = &mut self.backdrop.as_mut().expect("just made").rng;
        let k = (rng.next_u64() % BACKDROP_FRAMES as u64) as usize;
        let shift = (rng.next_u64() % h as u64) as usize;
        // The corners of the target's pixels; then the paper copied, and those pixels drawn.
        self.intersect(target, &map, x0..=x1 + 1, y0..=y1 + 1);
        let lighting = self.lighting;
        let backdrop = self.backdrop.as_ref().expect("made above");
        let (frame, base, hits, class) = (&backdrop.frames[k], &backdrop.base, &self.hits, &self.class);
        out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
            let src = (y + shift) % h * w;
            row.copy_from_slice(&frame[src..src + w]);
        });
        out.par_chunks_mut(w).enumerate().filter(|(y, _)| (y0..=y1).contains(y)).for_each(|(y, row)| {
            let (top, bottom) = (y * stride, (y + 1) * stride);
            let src = (y + shift) % h * w;
            for x in x0..=x1 {
                if [class[top + x], class[top + x + 1], class[bottom + x], class[bottom + x + 1]] == [PAPER; 4] {
                    // Plain paper: the backdrop's pixel as it is.
                    continue;
                }
                let value = pixel_value(target, lighting.sky, class, hits, top + x, bottom + x);
                let noise = frame[src + x] as f64 - base[x] as f64;
                row[x] = ((value * lighting.shade(x, w)).round() + noise).clamp(0.0, 255.0) as u8;
            }
        });
        self.frame += 1;
        true
    }

    /// The pixels (inclusive bounds) the target's ink can touch at `c_m_o`, two pixels of
    /// margin added; None when part of it is not in front of the camera.
    fn target_bounds(&self, target: &Target, c_m_o: &Isometry3<f64>) -> Option<(usize, usize, usize, usize)> {
        let [bx0, by0, bx1, by1] = target.bounds();
        // Points along the bounding box's sides: with distortion a straight side bows.
        const STEPS: usize = 16;
        let (mut lo, mut hi) = (Point2::new(f64::MAX, f64::MAX), Point2::new(f64::MIN, f64::MIN));
        for i in 0..=STEPS {
            let t = i as f64 / STEPS as f64;
            let (x, y) = (bx0 + (bx1 - bx0) * t, by0 + (by1 - by0) * t);
            for p in [(x, by0), (x, by1), (bx0, y), (bx1, y)] {
                let px = self.camera.project(&(c_m_o * nalgebra::Point3::new(p.0, p.1, 0.0)))?;
                lo = Point2::new(lo.x.min(px.x), lo.y.min(px.y));
                hi = Point2::new(hi.x.max(px.x), hi.y.max(px.y));
            }
        }
        let clamp = |v: f64, size: usize| (v.max(0.0) as usize).min(size - 1);
        let (x0, y0) = (clamp((lo.x - 2.0).floor(), self.width), clamp((lo.y - 2.0).floor(), self.height));
        let (x1, y1) = (clamp((hi.x + 2.0).ceil(), self.width), clamp((hi.y + 2.0).ceil(), self.height));
        (x0 <= x1 && y0 <= y1).then_some((x0, y0, x1, y1))
    }

    /// Frames of plain paper at grey level `paper`, shaded and with the lighting's noise.
    fn make_backdrop(&self, paper: u8) -> Backdrop {
        let (w, h, l) = (self.width, self.height, self.lighting);
        let base: Vec<u8> = (0..w).map(|x| (paper as f64 * l.shade(x, w)).round().clamp(0.0, 255.0) as u8).collect();
        let frames = (0..BACKDROP_FRAMES as u64)
            .map(|k| {
                let mut f = vec![0u8; w * h];
                f.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
                    let mut rng =
                        ChaCha8Rng::seed_from_u64(l.seed ^ (k << 40 | y as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
                    for (x, px) in row.iter_mut().enumerate() {
                        let n = if l.noise_sigma > 0.0 { self.noise.sample(&mut rng).round() } else { 0.0 };
                        *px = (base[x] as f64 + n).clamp(0.0, 255.0) as u8;
                    }
                });
                f
            })
            .collect();
        Backdrop { paper, base, frames, rng: ChaCha8Rng::seed_from_u64(l.seed ^ 0xBAC4_D409) }
    }

    /// The pixel where a target point appears at pose `c_m_o`; None behind the camera.
    pub fn project(&self, c_m_o: &Isometry3<f64>, p: &nalgebra::Point3<f64>) -> Option<Point2<f64>> {
        self.camera.project(&(c_m_o * p))
    }
}

/// Fraction of a pixel that is inked: samples on a regular grid, their plane points
/// interpolated bilinearly between the corners' (exact to far below a sample within one pixel).
fn coverage(target: &Target, tl: Point2<f64>, tr: Point2<f64>, bl: Point2<f64>, br: Point2<f64>) -> f64 {
    let mut hits = 0;
    for sy in 0..SUPERSAMPLE {
        let fy = (sy as f64 + 0.5) / SUPERSAMPLE as f64;
        let (l, r) = (tl + (bl - tl) * fy, tr + (br - tr) * fy);
        for sx in 0..SUPERSAMPLE {
            let fx = (sx as f64 + 0.5) / SUPERSAMPLE as f64;
            let p = l + (r - l) * fx;
            hits += target.inked(p.x, p.y) as u32;
        }
    }
    hits as f64 / (SUPERSAMPLE * SUPERSAMPLE) as f64
}
