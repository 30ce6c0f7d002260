//! Depth of the points of a planar target from one image, for the interaction matrix when no
//! sensor measures it.
//!
//! With normalised image coordinates, a plane point (X, Y) of the target appears at
//! s·(x, y, 1) = [r1 r2 t]·(X, Y, 1): a homography H = μ [r1 r2 t]. With H fitted
//! ([`crate::homography`]), μ = ‖h1‖ (= ‖h2‖ for a rotation), its sign puts the target in
//! front of the camera, and the depth of point i is the third row of (H/μ)·(X, Y, 1).

use crate::error::{ServoError, bad};
use crate::homography::homography;
use nalgebra::Point2;

/// Depths (m) of the model points `model` (target plane coordinates, m) seen at the normalised
/// image points `image`, into `depth`. Needs at least 4 points, not three on a line.
pub fn planar_depths(model: &[Point2<f64>], image: &[Point2<f64>], depth: &mut [f64]) -> Result<(), ServoError> {
    if depth.len() != model.len() {
        return Err(bad("planar depth slots", depth.len() as f64, "one per model point"));
    }
    let h = homography(model, image)?;
    let (h1, h2, h3) = (h.column(0), h.column(1), h.column(2));
    let mu = 0.5 * (h1.norm() + h2.norm());
    // The target is in front: the depth of its origin, t_z = h3.z / μ, is positive.
    let mu = if h3.z < 0.0 { -mu } else { mu };
    for (index, (d, m)) in depth.iter_mut().zip(model).enumerate() {
        *d = (h1.z * m.x + h2.z * m.y + h3.z) / mu;
        if !(d.is_finite() && *d > 0.0) {
            return Err(ServoError::BehindCamera { index, depth: *d });
        }
    }
    Ok(())
}
