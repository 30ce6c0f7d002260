//! The renderer: each pixel is the area-weighted mix of ink and paper over its footprint on the
//! target plane. The plane is intersected at every pixel corner (rays are precomputed once per
//! camera); pixels whose four corners agree are flat, the few on an edge take the exact share
//! of their footprint on the ink's side of it, and those holding a polygon vertex are
//! supersampled 16x16.

use crate::target::{SceneError, Target, bad};
use nalgebra::{Isometry3, Point2, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use servo::PinholeCamera;

mod fast;

/// Samples per side in a pixel holding a polygon vertex.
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

/// A ray (x, y, 1) in normalised camera coordinates, stored as (x, y).
type Ray = [f32; 2];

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
    fn hit(&self, &[x, y]: &Ray) -> Option<Point2<f64>> {
        let ray = Vector3::new(x as f64, y as f64, 1.0);
        let nd = self.normal.dot(&ray);
        let inv = 1.0 / nd;
        (nd.abs() > 1e-12 && self.np * inv > 0.0).then(|| Point2::new(self.m0.dot(&ray) * inv, self.m1.dot(&ray) * inv))
    }
}

/// A pixel corner's class from where its ray meets the plane (None: it misses it).
fn class_of(target: &Target, hit: Option<Point2<f64>>) -> u8 {
    match hit {
        Some(p) if target.inked(p.x, p.y) => INK,
        Some(_) => PAPER,
        None => MISS,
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
        paper + (ink - paper) * target.coverage([hits[top], hits[top + 1], hits[bottom], hits[bottom + 1]], SUPERSAMPLE)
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
    /// Normalised ray (x, y, 1) through each pixel corner as (x, y), (width + 1) x (height + 1):
    /// single precision (2·10⁻⁴ px at 4096 wide) keeps the table, read from memory by the
    /// fast render, a third of the size.
    rays: Vec<Ray>,
    /// Where each corner's ray meets the plane, in target coordinates.
    hits: Vec<Point2<f64>>,
    /// Whether each corner's ray misses the plane, or meets it on paper or ink.
    class: Vec<u8>,
    frame: u64,
    noise: Normal<f64>,
    /// What [`Renderer::render_fast`] keeps from frame to frame.
    fast: fast::Fast,
}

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
                rays.push([n.x as f32, n.y as f32]);
            }
        }
        let (hits, class) = (vec![Point2::origin(); rays.len()], vec![MISS; rays.len()]);
        Ok(Self { camera, width, height, lighting, rays, hits, class, frame: 0, noise, fast: fast::Fast::default() })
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
        self.intersect(target, &PlaneMap::of(c_m_o));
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

    /// Classifies every pixel corner at the plane `map`: where its ray meets the target plane,
    /// and whether that is ink, paper or a miss.
    fn intersect(&mut self, target: &Target, map: &PlaneMap) {
        let stride = self.width + 1;
        let rays = &self.rays;
        self.hits.par_chunks_mut(stride).zip(self.class.par_chunks_mut(stride)).zip(rays.par_chunks(stride)).for_each(
            |((hits, class), rays)| {
                for ((hit, class), ray) in hits.iter_mut().zip(class.iter_mut()).zip(rays) {
                    let p = map.hit(ray);
                    *class = class_of(target, p);
                    if let Some(p) = p {
                        *hit = p;
                    }
                }
            },
        );
    }

    /// The pixel where a target point appears at pose `c_m_o`; None behind the camera.
    pub fn project(&self, c_m_o: &Isometry3<f64>, p: &nalgebra::Point3<f64>) -> Option<Point2<f64>> {
        self.camera.project(&(c_m_o * p))
    }
}
