//! Hand-eye calibration, eye in hand: the camera's pose X on the flange from flange poses
//! (base frame) and board poses (camera frame). The board is fixed, so for views i, j the
//! flange motion A = Fⱼ⁻¹ Fᵢ and the camera motion B = Cⱼ Cᵢ⁻¹ satisfy AX = XB; every pair of
//! views gives one equation.

use crate::error::CalibError;
use nalgebra::{DMatrix, Isometry3, Matrix3, Quaternion, Rotation3, Translation3, UnitQuaternion, Vector3};

/// The solver.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HandEyeMethod {
    /// Tsai & Lenz (1989): rotation from modified Rodrigues vectors, then translation.
    Tsai,
    /// Park & Martin (1994): rotation from the logarithms on SO(3), then translation.
    Park,
    /// Daniilidis (1999): rotation and translation at once with dual quaternions.
    Daniilidis,
}

/// The camera on the flange and how well it explains the motions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandEyeResult {
    /// The camera frame in the flange frame (fTc).
    pub transform: Isometry3<f64>,
    /// RMS over the motion pairs of the rotation left in A X (X B)⁻¹, degrees.
    pub rotation_residual_deg: f64,
    /// RMS of its translation, m.
    pub translation_residual_m: f64,
}

fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Solves AX = XB for `flange` poses (bTf) and `board` poses (cTb), one per view.
pub fn hand_eye(
    flange: &[Isometry3<f64>],
    board: &[Isometry3<f64>],
    method: HandEyeMethod,
) -> Result<HandEyeResult, CalibError> {
    if flange.len() != board.len() {
        return Err(CalibError::Inconsistent(format!("{} flange poses for {} board poses", flange.len(), board.len())));
    }
    if flange.len() < 3 {
        return Err(CalibError::TooFew { what: "poses", got: flange.len(), need: 3 });
    }
    let mut motions = Vec::new();
    for i in 0..flange.len() {
        for j in i + 1..flange.len() {
            let a = flange[j].inverse() * flange[i];
            let b = board[j] * board[i].inverse();
            if a.rotation.angle() > 1e-3 {
                motions.push((a, b));
            }
        }
    }
    // Rotations about one axis leave the translation along it (and more) undetermined.
    let axes: Vec<Vector3<f64>> =
        motions.iter().filter_map(|(a, _)| a.rotation.axis().map(|x| x.into_inner())).collect();
    let m = DMatrix::from_fn(axes.len().max(1), 3, |r, c| axes.get(r).map_or(0.0, |a| a[c]));
    let sv = m.svd(false, false).singular_values;
    if axes.len() < 2 || sv[1] < 0.05 * sv[0] {
        return Err(CalibError::Degenerate(
            "the flange turns about one axis only (or not at all): turn it about at least two different axes".into(),
        ));
    }
    let rotation = match method {
        HandEyeMethod::Tsai => tsai_rotation(&motions)?,
        HandEyeMethod::Park => park_rotation(&motions)?,
        HandEyeMethod::Daniilidis => return finish(daniilidis(&motions)?, &motions),
    };
    let t = translation(&motions, &rotation)?;
    finish(Isometry3::from_parts(Translation3::from(t), rotation), &motions)
}

fn finish(x: Isometry3<f64>, motions: &[(Isometry3<f64>, Isometry3<f64>)]) -> Result<HandEyeResult, CalibError> {
    let (mut r2, mut t2) = (0.0, 0.0);
    for (a, b) in motions {
        let e = (a * x) * (x * b).inverse();
        r2 += e.rotation.angle().powi(2);
        t2 += e.translation.vector.norm_squared();
    }
    let n = motions.len() as f64;
    Ok(HandEyeResult {
        transform: x,
        rotation_residual_deg: (r2 / n).sqrt().to_degrees(),
        translation_residual_m: (t2 / n).sqrt(),
    })
}

fn least_squares(a: DMatrix<f64>, b: nalgebra::DVector<f64>) -> Result<Vector3<f64>, CalibError> {
    let x = a.svd(true, true).solve(&b, 1e-12).map_err(|e| CalibError::Degenerate(e.to_string()))?;
    Ok(Vector3::new(x[0], x[1], x[2]))
}

fn tsai_rotation(motions: &[(Isometry3<f64>, Isometry3<f64>)]) -> Result<UnitQuaternion<f64>, CalibError> {
    // Modified Rodrigues vectors P = 2 sin(θ/2) n.
    let p =
        |q: &UnitQuaternion<f64>| q.axis().map_or(Vector3::zeros(), |n| n.into_inner() * 2.0 * (q.angle() / 2.0).sin());
    let mut a = DMatrix::zeros(3 * motions.len(), 3);
    let mut b = nalgebra::DVector::zeros(3 * motions.len());
    for (k, (ma, mb)) in motions.iter().enumerate() {
        let (pa, pb) = (p(&ma.rotation), p(&mb.rotation));
        a.fixed_view_mut::<3, 3>(3 * k, 0).copy_from(&skew(&(pa + pb)));
        b.fixed_rows_mut::<3>(3 * k).copy_from(&(pb - pa));
    }
    let pp = least_squares(a, b)?;
    let px = pp * 2.0 / (1.0 + pp.norm_squared()).sqrt();
    let n2 = px.norm_squared();
    let r =
        Matrix3::identity() * (1.0 - n2 / 2.0) + (px * px.transpose() + skew(&px) * (4.0 - n2).max(0.0).sqrt()) * 0.5;
    Ok(UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(&r)))
}

fn park_rotation(motions: &[(Isometry3<f64>, Isometry3<f64>)]) -> Result<UnitQuaternion<f64>, CalibError> {
    // R = (MᵀM)^(-1/2) Mᵀ with M = Σ β αᵀ, α = log R_A, β = log R_B.
    let mut m = Matrix3::zeros();
    for (a, b) in motions {
        m += b.rotation.scaled_axis() * a.rotation.scaled_axis().transpose();
    }
    let e = (m.transpose() * m).symmetric_eigen();
    if e.eigenvalues.min() <= 1e-12 * e.eigenvalues.max() {
        return Err(CalibError::Degenerate("the rotations do not fix the camera's orientation".into()));
    }
    let inv_sqrt =
        e.eigenvectors * Matrix3::from_diagonal(&e.eigenvalues.map(|l| 1.0 / l.sqrt())) * e.eigenvectors.transpose();
    Ok(UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(&(inv_sqrt * m.transpose()))))
}

/// (R_A − I) t = R_X t_B − t_A, stacked, by least squares.
fn translation(
    motions: &[(Isometry3<f64>, Isometry3<f64>)],
    rx: &UnitQuaternion<f64>,
) -> Result<Vector3<f64>, CalibError> {
    let mut a = DMatrix::zeros(3 * motions.len(), 3);
    let mut b = nalgebra::DVector::zeros(3 * motions.len());
    for (k, (ma, mb)) in motions.iter().enumerate() {
        a.fixed_view_mut::<3, 3>(3 * k, 0)
            .copy_from(&(ma.rotation.to_rotation_matrix().into_inner() - Matrix3::identity()));
        b.fixed_rows_mut::<3>(3 * k).copy_from(&(rx * mb.translation.vector - ma.translation.vector));
    }
    least_squares(a, b)
}

fn daniilidis(motions: &[(Isometry3<f64>, Isometry3<f64>)]) -> Result<Isometry3<f64>, CalibError> {
    // Dual quaternion (q, q') of a motion: q its rotation, q' = ½ (0, t) q.
    let dq = |m: &Isometry3<f64>| {
        let mut q = *m.rotation.quaternion();
        if q.w < 0.0 {
            q = -q;
        }
        let t = Quaternion::new(0.0, m.translation.x, m.translation.y, m.translation.z);
        (q, t * q * 0.5)
    };
    let mut s = DMatrix::zeros(6 * motions.len(), 8);
    for (k, (a, b)) in motions.iter().enumerate() {
        let ((qa, da), (qb, db)) = (dq(a), dq(b));
        let (av, bv, adv, bdv) = (qa.imag(), qb.imag(), da.imag(), db.imag());
        let r = 6 * k;
        s.fixed_view_mut::<3, 1>(r, 0).copy_from(&(av - bv));
        s.fixed_view_mut::<3, 3>(r, 1).copy_from(&skew(&(av + bv)));
        s.fixed_view_mut::<3, 1>(r + 3, 0).copy_from(&(adv - bdv));
        s.fixed_view_mut::<3, 3>(r + 3, 1).copy_from(&skew(&(adv + bdv)));
        s.fixed_view_mut::<3, 1>(r + 3, 4).copy_from(&(av - bv));
        s.fixed_view_mut::<3, 3>(r + 3, 5).copy_from(&skew(&(av + bv)));
    }
    // The two right singular vectors of the smallest singular values span the solution.
    let e = (s.transpose() * &s).symmetric_eigen();
    let mut order: Vec<usize> = (0..8).collect();
    order.sort_by(|&i, &j| e.eigenvalues[i].total_cmp(&e.eigenvalues[j]));
    let (v7, v8) = (e.eigenvectors.column(order[0]).into_owned(), e.eigenvectors.column(order[1]).into_owned());
    let (u1, w1, u2, w2) = (v7.rows(0, 4), v7.rows(4, 4), v8.rows(0, 4), v8.rows(4, 4));
    // λ1 v7 + λ2 v8 with q·q' = 0 and |q| = 1: a quadratic in s = λ1 / λ2.
    let (a, b, c) = (u1.dot(&w1), u1.dot(&w2) + u2.dot(&w1), u2.dot(&w2));
    let roots: Vec<f64> = if a.abs() < 1e-15 {
        vec![-c / b]
    } else {
        let d = b * b - 4.0 * a * c;
        if d < 0.0 {
            return Err(CalibError::Degenerate(
                "no real dual-quaternion solution (noisy or inconsistent poses)".into(),
            ));
        }
        vec![(-b + d.sqrt()) / (2.0 * a), (-b - d.sqrt()) / (2.0 * a)]
    };
    let norm = |s: f64| s * s * u1.dot(&u1) + 2.0 * s * u1.dot(&u2) + u2.dot(&u2);
    let s_best = roots
        .into_iter()
        .filter(|s| s.is_finite())
        .max_by(|x, y| norm(*x).total_cmp(&norm(*y)))
        .ok_or_else(|| CalibError::Degenerate("no dual-quaternion solution".into()))?;
    let l2 = 1.0 / norm(s_best).sqrt();
    let l1 = s_best * l2;
    let x = v7 * l1 + v8 * l2;
    let q = Quaternion::new(x[0], x[1], x[2], x[3]);
    let qd = Quaternion::new(x[4], x[5], x[6], x[7]);
    let t = qd * q.conjugate() * 2.0;
    Ok(Isometry3::from_parts(Translation3::new(t.i, t.j, t.k), UnitQuaternion::from_quaternion(q)))
}
