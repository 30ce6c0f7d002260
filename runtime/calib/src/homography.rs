//! The plane-to-image homography by the normalised DLT (Hartley): both point sets are moved to
//! their centroid and scaled to a mean distance of √2 before the null vector is taken.

use crate::error::CalibError;
use nalgebra::{DMatrix, Matrix3, Point2};

fn normaliser(p: &[Point2<f64>]) -> Matrix3<f64> {
    let n = p.len() as f64;
    let c = p.iter().fold(nalgebra::Vector2::zeros(), |a, q| a + q.coords) / n;
    let d = p.iter().map(|q| (q.coords - c).norm()).sum::<f64>() / n;
    let s = if d > 0.0 { std::f64::consts::SQRT_2 / d } else { 1.0 };
    Matrix3::new(s, 0.0, -s * c.x, 0.0, s, -s * c.y, 0.0, 0.0, 1.0)
}

/// H with image ~ H · (plane, 1), normalised so that H[(2, 2)] = 1.
pub fn homography(plane: &[Point2<f64>], image: &[Point2<f64>]) -> Result<Matrix3<f64>, CalibError> {
    if plane.len() != image.len() {
        return Err(CalibError::Inconsistent(format!("{} plane points for {} image points", plane.len(), image.len())));
    }
    if plane.len() < 4 {
        return Err(CalibError::TooFew { what: "point pairs for a homography", got: plane.len(), need: 4 });
    }
    let (tp, ti) = (normaliser(plane), normaliser(image));
    let mut a = DMatrix::<f64>::zeros(2 * plane.len(), 9);
    for (k, (p, q)) in plane.iter().zip(image).enumerate() {
        let p = tp * p.to_homogeneous();
        let q = ti * q.to_homogeneous();
        let (x, y, u, v) = (p.x, p.y, q.x, q.y);
        a.row_mut(2 * k).copy_from_slice(&[x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, -u]);
        a.row_mut(2 * k + 1).copy_from_slice(&[0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y, -v]);
    }
    let svd = (a.transpose() * &a).symmetric_eigen();
    let (i, _) = svd.eigenvalues.iter().enumerate().fold((0, f64::MAX), |b, (i, &v)| if v < b.1 { (i, v) } else { b });
    let mut sorted: Vec<f64> = svd.eigenvalues.iter().copied().collect();
    sorted.sort_by(f64::total_cmp);
    if sorted[1] <= 1e-12 * sorted[8] {
        return Err(CalibError::Degenerate("the points do not fix a homography (collinear or repeated)".into()));
    }
    let h = svd.eigenvectors.column(i);
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let h = ti.try_inverse().expect("scaling is invertible") * hn * tp;
    Ok(h / h[(2, 2)])
}
