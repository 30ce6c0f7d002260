//! Depth of the points of a planar target from one image, for the interaction matrix when no
//! sensor measures it.
//!
//! With normalised image coordinates, a plane point (X, Y) of the target appears at
//! s·(x, y, 1) = [r1 r2 t]·(X, Y, 1): a homography H = μ [r1 r2 t]. It is fitted by the DLT
//! (the null vector of the stacked constraints, from the 9x9 normal matrix so that any number
//! of points works without allocating); μ = ‖h1‖ (= ‖h2‖ for a rotation), its sign puts the
//! target in front of the camera; the depth of point i is then the third row of
//! (H/μ)·(X, Y, 1).

use crate::error::{bad, ServoError};
use nalgebra::{Point2, SMatrix, SVector};

/// Depths (m) of the model points `model` (target plane coordinates, m) seen at the normalised
/// image points `image`, into `depth`. Needs at least 4 points, not three on a line.
pub fn planar_depths(model: &[Point2<f64>], image: &[Point2<f64>], depth: &mut [f64]) -> Result<(), ServoError> {
    let n = model.len();
    if n < 4 || image.len() != n || depth.len() != n {
        return Err(bad("planar depth points", n as f64, "at least 4 model points, as many image points and depth slots"));
    }
    // Model coordinates scaled to about unit size for conditioning (image ones already are).
    let scale = model.iter().map(|p| p.coords.norm()).fold(0.0, f64::max).max(1e-12);
    let mut ata = SMatrix::<f64, 9, 9>::zeros();
    for (m, p) in model.iter().zip(image) {
        let (x, y) = (m.x / scale, m.y / scale);
        let rows = [
            SVector::<f64, 9>::from_column_slice(&[x, y, 1.0, 0.0, 0.0, 0.0, -p.x * x, -p.x * y, -p.x]),
            SVector::<f64, 9>::from_column_slice(&[0.0, 0.0, 0.0, x, y, 1.0, -p.y * x, -p.y * y, -p.y]),
        ];
        for r in rows {
            ata += r * r.transpose();
        }
    }
    let eig = ata.symmetric_eigen();
    let (mut min, mut second) = (0, 1);
    if eig.eigenvalues[second] < eig.eigenvalues[min] {
        std::mem::swap(&mut min, &mut second);
    }
    for i in 2..9 {
        if eig.eigenvalues[i] < eig.eigenvalues[min] {
            second = min;
            min = i;
        } else if eig.eigenvalues[i] < eig.eigenvalues[second] {
            second = i;
        }
    }
    // A second null direction: the points do not fix a homography (collinear, repeated).
    if eig.eigenvalues[second] <= 1e-12 * eig.eigenvalues.max() {
        return Err(bad("planar depth points", n as f64, "points that fix a homography (not three on one line)"));
    }
    let h = eig.eigenvectors.column(min);
    // Undo the model scaling: columns 1 and 2 multiply X/scale and Y/scale.
    let (h1, h2) = (nalgebra::Vector3::new(h[0], h[3], h[6]) / scale, nalgebra::Vector3::new(h[1], h[4], h[7]) / scale);
    let h3 = nalgebra::Vector3::new(h[2], h[5], h[8]);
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
