//! The pinhole camera with radial and tangential distortion (the Brown-Conrady model OpenCV
//! uses: k1, k2, k3 radial, p1, p2 tangential).

use crate::error::{ServoError, bad};
use nalgebra::{Point2, Point3};

/// Intrinsics and distortion of a camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PinholeCamera {
    /// Focal length in pixels along x.
    pub fx: f64,
    /// Focal length in pixels along y.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
    /// Skew, pixels: a pixel's x gains `skew` per unit of normalised y (0: rectangular pixels).
    pub skew: f64,
    /// Radial distortion.
    pub k1: f64,
    /// Radial distortion.
    pub k2: f64,
    /// Tangential distortion.
    pub p1: f64,
    /// Tangential distortion.
    pub p2: f64,
    /// Radial distortion, sixth order.
    pub k3: f64,
}

impl PinholeCamera {
    /// A camera without distortion.
    pub fn ideal(fx: f64, fy: f64, cx: f64, cy: f64) -> Result<Self, ServoError> {
        let c = Self { fx, fy, cx, cy, skew: 0.0, k1: 0.0, k2: 0.0, p1: 0.0, p2: 0.0, k3: 0.0 };
        c.validate()?;
        Ok(c)
    }

    /// Checks that every parameter is finite and the focal lengths positive.
    pub fn validate(&self) -> Result<(), ServoError> {
        for (name, v) in [("fx", self.fx), ("fy", self.fy)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(name, v, "a positive focal length in pixels"));
            }
        }
        for (name, v) in [
            ("cx", self.cx),
            ("cy", self.cy),
            ("skew", self.skew),
            ("k1", self.k1),
            ("k2", self.k2),
            ("p1", self.p1),
            ("p2", self.p2),
            ("k3", self.k3),
        ] {
            if !v.is_finite() {
                return Err(bad(name, v, "a finite number"));
            }
        }
        Ok(())
    }

    /// Applies distortion to normalised coordinates.
    pub fn distort(&self, n: Point2<f64>) -> Point2<f64> {
        let (x, y) = (n.x, n.y);
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        Point2::new(
            x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x),
            y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y,
        )
    }

    /// Removes distortion from normalised coordinates (fixed-point iteration, as OpenCV does).
    pub fn undistort(&self, d: Point2<f64>) -> Point2<f64> {
        let mut n = d;
        for _ in 0..20 {
            let e = self.distort(n) - d;
            if e.norm() < 1e-14 {
                break;
            }
            n -= e;
        }
        n
    }

    /// K⁻¹ of a pixel: its normalised coordinates as distorted (distortion not removed).
    pub fn unapply_k(&self, pixel: Point2<f64>) -> Point2<f64> {
        let y = (pixel.y - self.cy) / self.fy;
        Point2::new((pixel.x - self.cx - self.skew * y) / self.fx, y)
    }

    /// K of normalised coordinates: the pixel, distortion not applied.
    pub fn apply_k(&self, n: Point2<f64>) -> Point2<f64> {
        Point2::new(self.fx * n.x + self.skew * n.y + self.cx, self.fy * n.y + self.cy)
    }

    /// Normalised (undistorted) coordinates of a pixel.
    pub fn normalise(&self, pixel: Point2<f64>) -> Point2<f64> {
        self.undistort(self.unapply_k(pixel))
    }

    /// The pixel of normalised (undistorted) coordinates.
    pub fn pixel(&self, n: Point2<f64>) -> Point2<f64> {
        self.apply_k(self.distort(n))
    }

    /// The pixel where a point in the camera frame appears; `None` behind the camera.
    pub fn project(&self, p: &Point3<f64>) -> Option<Point2<f64>> {
        (p.z > 0.0).then(|| self.pixel(Point2::new(p.x / p.z, p.y / p.z)))
    }
}
