//! The plane-to-image homography by the normalised DLT (Hartley): both point sets are moved to
//! their centroid and scaled to a mean distance of √2, the null vector of the stacked
//! constraints is taken from their 9x9 normal matrix (any number of points, no allocation),
//! and the normalisations are undone.

use crate::error::{ServoError, bad};
use nalgebra::{Matrix3, Point2, SMatrix, SVector, Vector2};

fn normaliser(p: &[Point2<f64>]) -> Matrix3<f64> {
    let n = p.len() as f64;
    let c = p.iter().fold(Vector2::zeros(), |a, q| a + q.coords) / n;
    let d = p.iter().map(|q| (q.coords - c).norm()).sum::<f64>() / n;
    let s = if d > 0.0 { std::f64::consts::SQRT_2 / d } else { 1.0 };
    Matrix3::new(s, 0.0, -s * c.x, 0.0, s, -s * c.y, 0.0, 0.0, 1.0)
}

/// H with image ~ H · (plane, 1), scaled so that H[(2, 2)] = 1. Needs at least 4 pairs, not
/// three on a line.
pub fn homography(plane: &[Point2<f64>], image: &[Point2<f64>]) -> Result<Matrix3<f64>, ServoError> {
    if plane.len() < 4 || image.len() != plane.len() {
        return Err(bad("homography points", plane.len() as f64, "at least 4 plane points and as many image points"));
    }
    let (tp, ti) = (normaliser(plane), normaliser(image));
    let mut ata = SMatrix::<f64, 9, 9>::zeros();
    for (p, q) in plane.iter().zip(image) {
        let (p, q) = (tp * p.to_homogeneous(), ti * q.to_homogeneous());
        let (x, y, u, v) = (p.x, p.y, q.x, q.y);
        for r in [
            SVector::<f64, 9>::from_column_slice(&[x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, -u]),
            SVector::<f64, 9>::from_column_slice(&[0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y, -v]),
        ] {
            ata += r * r.transpose();
        }
    }
    let eig = ata.symmetric_eigen();
    let mut order = [0usize, 1, 2, 3, 4, 5, 6, 7, 8];
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    // A second null direction: the points do not fix a homography (collinear, repeated).
    if eig.eigenvalues[order[1]] <= 1e-12 * eig.eigenvalues[order[8]] {
        return Err(bad(
            "homography points",
            plane.len() as f64,
            "points that fix a homography (not three on one line)",
        ));
    }
    let h = eig.eigenvectors.column(order[0]);
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let h = ti.try_inverse().expect("a scaling with translation is invertible") * hn * tp;
    Ok(h / h[(2, 2)])
}
