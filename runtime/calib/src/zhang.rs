//! Zhang's method: per-view homographies, the closed-form intrinsics from their constraints
//! on the image of the absolute conic, the extrinsics, then Levenberg-Marquardt over the
//! intrinsics, the distortion and every view's pose, minimising the reprojection error.

use crate::board::Board;
use crate::error::CalibError;
use nalgebra::{
    Cholesky, Const, DMatrix, DVector, Dyn, Isometry3, Matrix3, Matrix6, OMatrix, Point2, Point3, Rotation3, SMatrix,
    SVector, Translation3, UnitQuaternion, Vector3, Vector6,
};
use servo::PinholeCamera;

/// Which distortion terms are estimated (the others stay 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalibrationOptions {
    /// Tangential p1, p2.
    pub tangential: bool,
    /// Sixth-order radial k3.
    pub k3: bool,
    /// Skew (the angle between the pixel axes is not 90°; almost never so in a modern sensor).
    pub skew: bool,
    /// A view whose RMS exceeds this many times the median view RMS is flagged an outlier.
    pub outlier_factor: f64,
}

impl Default for CalibrationOptions {
    fn default() -> Self {
        Self { tangential: true, k3: false, skew: false, outlier_factor: 3.0 }
    }
}

/// The result.
#[derive(Clone, Debug, PartialEq)]
pub struct Calibration {
    /// Intrinsics and distortion.
    pub camera: PinholeCamera,
    /// Pose of the board in the camera frame, per view (cTb).
    pub poses: Vec<Isometry3<f64>>,
    /// RMS reprojection error over all points, px.
    pub rms: f64,
    /// RMS per view, px.
    pub view_rms: Vec<f64>,
    /// Standard deviations of fx, fy, cx, cy, k1, k2, p1, p2, k3, skew (0 for fixed terms).
    pub std_dev: [f64; INTRINSICS],
    /// Views whose error is out of line with the others.
    pub outliers: Vec<usize>,
    /// Levenberg-Marquardt iterations.
    pub iterations: usize,
}

/// Intrinsic parameters in the fit, in [`Calibration::std_dev`]'s order.
pub const INTRINSICS: usize = 10;

fn camera_of(p: &[f64]) -> PinholeCamera {
    PinholeCamera {
        fx: p[0],
        fy: p[1],
        cx: p[2],
        cy: p[3],
        k1: p[4],
        k2: p[5],
        p1: p[6],
        p2: p[7],
        k3: p[8],
        skew: p[9],
    }
}

fn parameters_of(c: &PinholeCamera) -> [f64; INTRINSICS] {
    [c.fx, c.fy, c.cx, c.cy, c.k1, c.k2, c.p1, c.p2, c.k3, c.skew]
}

fn pose_of(p: &[f64]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p[3], p[4], p[5]),
        UnitQuaternion::from_scaled_axis(Vector3::new(p[0], p[1], p[2])),
    )
}

fn view_residuals(
    camera: &PinholeCamera,
    pose: &Isometry3<f64>,
    plane: &[Point2<f64>],
    image: &[Point2<f64>],
    out: &mut [f64],
) {
    for (k, (m, q)) in plane.iter().zip(image).enumerate() {
        let c = pose * Point3::new(m.x, m.y, 0.0);
        let p = camera.project(&c).unwrap_or(Point2::new(1e6, 1e6));
        out[2 * k] = p.x - q.x;
        out[2 * k + 1] = p.y - q.y;
    }
}

/// The homography of a view; a view that does not fix one is a degenerate input.
fn homography(plane: &[Point2<f64>], image: &[Point2<f64>]) -> Result<Matrix3<f64>, CalibError> {
    servo::homography(plane, image).map_err(|e| CalibError::Degenerate(e.to_string()))
}

/// Calibrates from `views`: the board's inner corners as seen in each image (px, in
/// [`Board::corners`] order). At least three views.
pub fn calibrate(
    board: &Board,
    views: &[Vec<Point2<f64>>],
    options: &CalibrationOptions,
) -> Result<Calibration, CalibError> {
    if views.len() < 3 {
        return Err(CalibError::TooFew { what: "usable views", got: views.len(), need: 3 });
    }
    let plane = board.corners();
    if let Some((i, v)) = views.iter().enumerate().find(|(_, v)| v.len() != plane.len()) {
        return Err(CalibError::Inconsistent(format!(
            "view {} has {} corners, the {}x{} board {}",
            i + 1,
            v.len(),
            board.cols,
            board.rows,
            plane.len()
        )));
    }
    let hs: Vec<Matrix3<f64>> = views.iter().map(|v| homography(&plane, v)).collect::<Result<_, _>>()?;
    let k = closed_form_intrinsics(&hs, options.skew)?;
    let k_inv = k.try_inverse().ok_or_else(|| CalibError::Degenerate("singular intrinsic matrix".into()))?;
    // Parameters: the intrinsics, then 6 per view (θu, t).
    let n = INTRINSICS + 6 * views.len();
    let mut p = DVector::<f64>::zeros(n);
    p[0] = k[(0, 0)];
    p[1] = k[(1, 1)];
    p[2] = k[(0, 2)];
    p[3] = k[(1, 2)];
    p[9] = k[(0, 1)];
    for (i, h) in hs.iter().enumerate() {
        let pose = extrinsics(&k_inv, h);
        let r = pose.rotation.scaled_axis();
        p.fixed_rows_mut::<6>(INTRINSICS + 6 * i).copy_from(&Vector6::new(
            r.x,
            r.y,
            r.z,
            pose.translation.x,
            pose.translation.y,
            pose.translation.z,
        ));
    }
    let mut free = [true; INTRINSICS];
    free[6] = options.tangential;
    free[7] = options.tangential;
    free[8] = options.k3;
    free[9] = options.skew;
    let (p, r, cost, iterations) = levenberg_marquardt(p, &free, views, &plane);
    let m = r.len();
    let camera = camera_of(&p.as_slice()[..INTRINSICS]);
    let poses: Vec<Isometry3<f64>> =
        (0..views.len()).map(|i| pose_of(&p.as_slice()[INTRINSICS + 6 * i..INTRINSICS + 6 * i + 6])).collect();
    let per = 2 * plane.len();
    let view_rms: Vec<f64> =
        (0..views.len()).map(|i| (r.rows(i * per, per).norm_squared() / plane.len() as f64).sqrt()).collect();
    let rms = (cost / (plane.len() * views.len()) as f64).sqrt();
    // Standard deviations from the covariance s² (JᵀJ)⁻¹ of the free parameters; its
    // intrinsics block is the inverse of the Schur complement of the poses.
    let mut jac = Jacobian::new(views.len(), plane.len());
    jac.evaluate(&p, &free, views, &plane);
    let dof = m.saturating_sub(n).max(1) as f64;
    let s2 = cost / dof;
    let mut std_dev = [0.0; INTRINSICS];
    let normal = Normal::of(&jac, &r, &free);
    if let Some(cov) = normal.reduced(0.0).map(|(s, _, _)| s).and_then(|s| s.try_inverse()) {
        for d in 0..INTRINSICS {
            std_dev[d] = if free[d] { (s2 * cov[(d, d)]).max(0.0).sqrt() } else { 0.0 };
        }
    }
    let mut sorted = view_rms.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    let outliers = view_rms
        .iter()
        .enumerate()
        .filter(|(_, e)| **e > options.outlier_factor * median.max(1e-9))
        .map(|(i, _)| i)
        .collect();
    Ok(Calibration { camera, poses, rms, view_rms, std_dev, outliers, iterations })
}

/// A view's rows of the residual Jacobian: the columns of the intrinsics and of its own pose
/// (every other column is zero there).
type ViewRows = (OMatrix<f64, Dyn, Const<INTRINSICS>>, OMatrix<f64, Dyn, Const<6>>);

/// The residual Jacobian, view by view.
struct Jacobian {
    views: Vec<ViewRows>,
}

/// The normal equations JᵀJ δ = -Jᵀr in blocks: intrinsics (U), intrinsics × pose i (W_i),
/// pose i (V_i), and the gradients.
struct Normal {
    u: SMatrix<f64, INTRINSICS, INTRINSICS>,
    w: Vec<SMatrix<f64, INTRINSICS, 6>>,
    v: Vec<Matrix6<f64>>,
    gc: SVector<f64, INTRINSICS>,
    gp: Vec<Vector6<f64>>,
    free: [bool; INTRINSICS],
}

impl Normal {
    fn of(jac: &Jacobian, r: &DVector<f64>, free: &[bool; INTRINSICS]) -> Self {
        let mut n = Normal {
            u: SMatrix::zeros(),
            w: Vec::new(),
            v: Vec::new(),
            gc: SVector::zeros(),
            gp: Vec::new(),
            free: *free,
        };
        let mut row = 0;
        for (c, p) in &jac.views {
            let ri = r.rows(row, c.nrows());
            row += c.nrows();
            n.u += c.tr_mul(c);
            n.gc += c.tr_mul(&ri);
            n.w.push(c.tr_mul(p));
            n.v.push(p.tr_mul(p));
            n.gp.push(p.tr_mul(&ri));
        }
        n
    }

    /// The damped system reduced to the intrinsics: the Schur complement
    /// S = U* - Σ W_i V_i*⁻¹ W_iᵀ and the right-hand side -gc + Σ W_i V_i*⁻¹ gp_i, with the
    /// damped poses' factors; `None` if a pose block is singular. Fixed intrinsics get a unit
    /// row, so their step is 0.
    #[allow(clippy::type_complexity)]
    fn reduced(
        &self,
        lambda: f64,
    ) -> Option<(SMatrix<f64, INTRINSICS, INTRINSICS>, SVector<f64, INTRINSICS>, Vec<Cholesky<f64, Const<6>>>)> {
        let mut s = self.u;
        for d in 0..INTRINSICS {
            s[(d, d)] += lambda * self.u[(d, d)].max(1e-12);
        }
        let mut rhs = -self.gc;
        let mut factors = Vec::with_capacity(self.v.len());
        for ((w, v), gp) in self.w.iter().zip(&self.v).zip(&self.gp) {
            let mut vd = *v;
            for d in 0..6 {
                vd[(d, d)] += lambda * v[(d, d)].max(1e-12);
            }
            let f = vd.cholesky()?;
            let vinv_wt = f.solve(&w.transpose());
            s -= w * vinv_wt;
            rhs += vinv_wt.tr_mul(gp);
            factors.push(f);
        }
        for d in (0..INTRINSICS).filter(|d| !self.free[*d]) {
            s.row_mut(d).fill(0.0);
            s.column_mut(d).fill(0.0);
            s[(d, d)] = 1.0;
            rhs[d] = 0.0;
        }
        Some((s, rhs, factors))
    }

    /// The damped step (intrinsics, then each pose), or `None` if the system is singular.
    fn step(&self, lambda: f64) -> Option<DVector<f64>> {
        let (s, rhs, factors) = self.reduced(lambda)?;
        let dc = s.cholesky()?.solve(&rhs);
        let mut step = DVector::zeros(INTRINSICS + 6 * factors.len());
        step.fixed_rows_mut::<INTRINSICS>(0).copy_from(&dc);
        for (i, (f, (w, gp))) in factors.iter().zip(self.w.iter().zip(&self.gp)).enumerate() {
            step.fixed_rows_mut::<6>(INTRINSICS + 6 * i).copy_from(&f.solve(&(-gp - w.tr_mul(&dc))));
        }
        Some(step)
    }
}

/// Minimises the reprojection error over the free intrinsics and every view's pose.
/// Levenberg-Marquardt on the block structure: each pose moves only its own view, so the
/// normal equations reduce to the intrinsics (a Schur complement), linear in the view count.
fn levenberg_marquardt(
    mut p: DVector<f64>,
    free: &[bool; INTRINSICS],
    views: &[Vec<Point2<f64>>],
    plane: &[Point2<f64>],
) -> (DVector<f64>, DVector<f64>, f64, usize) {
    let m = 2 * plane.len() * views.len();
    let residuals = |p: &DVector<f64>, out: &mut DVector<f64>| {
        let cam = camera_of(&p.as_slice()[..INTRINSICS]);
        for (i, v) in views.iter().enumerate() {
            let pose = pose_of(&p.as_slice()[INTRINSICS + 6 * i..INTRINSICS + 6 * i + 6]);
            let r = 2 * plane.len();
            view_residuals(&cam, &pose, plane, v, &mut out.as_mut_slice()[i * r..(i + 1) * r]);
        }
    };
    let mut r = DVector::<f64>::zeros(m);
    residuals(&p, &mut r);
    let mut cost = r.norm_squared();
    let mut lambda = 1e-3;
    let mut iterations = 0;
    let mut jac = Jacobian::new(views.len(), plane.len());
    let mut rt = DVector::<f64>::zeros(m);
    for _ in 0..200 {
        iterations += 1;
        jac.evaluate(&p, free, views, plane);
        let normal = Normal::of(&jac, &r, free);
        let mut improved = false;
        for _ in 0..20 {
            let Some(step) = normal.step(lambda) else {
                lambda *= 10.0;
                continue;
            };
            let trial = &p + &step;
            residuals(&trial, &mut rt);
            let ct = rt.norm_squared();
            if ct < cost {
                let gain = (cost - ct) / cost.max(1e-300);
                p = trial;
                std::mem::swap(&mut r, &mut rt);
                cost = ct;
                lambda = (lambda / 3.0).max(1e-12);
                improved = gain > 1e-12;
                break;
            }
            lambda *= 4.0;
        }
        if !improved {
            break;
        }
    }
    (p, r, cost, iterations)
}

/// The board's pose in each view for a known camera (intrinsics fixed): normalised-image
/// homographies give the start, Levenberg-Marquardt the fit.
pub fn board_poses(
    camera: &PinholeCamera,
    board: &Board,
    views: &[Vec<Point2<f64>>],
) -> Result<Vec<Isometry3<f64>>, CalibError> {
    let plane = board.corners();
    let mut p = DVector::<f64>::zeros(INTRINSICS + 6 * views.len());
    p.as_mut_slice()[..INTRINSICS].copy_from_slice(&parameters_of(camera));
    for (i, v) in views.iter().enumerate() {
        if v.len() != plane.len() {
            return Err(CalibError::Inconsistent(format!(
                "view {} has {} corners, the {}x{} board {}",
                i + 1,
                v.len(),
                board.cols,
                board.rows,
                plane.len()
            )));
        }
        let normalised: Vec<Point2<f64>> = v.iter().map(|px| camera.normalise(*px)).collect();
        let pose = extrinsics(&Matrix3::identity(), &homography(&plane, &normalised)?);
        let r = pose.rotation.scaled_axis();
        p.fixed_rows_mut::<6>(INTRINSICS + 6 * i).copy_from(&Vector6::new(
            r.x,
            r.y,
            r.z,
            pose.translation.x,
            pose.translation.y,
            pose.translation.z,
        ));
    }
    let (p, _, _, _) = levenberg_marquardt(p, &[false; INTRINSICS], views, &plane);
    Ok((0..views.len()).map(|i| pose_of(&p.as_slice()[INTRINSICS + 6 * i..INTRINSICS + 6 * i + 6])).collect())
}

impl Jacobian {
    fn new(views: usize, points: usize) -> Self {
        Self {
            views: (0..views)
                .map(|_| {
                    (OMatrix::zeros_generic(Dyn(2 * points), Const), OMatrix::zeros_generic(Dyn(2 * points), Const))
                })
                .collect(),
        }
    }

    /// Central differences at `p`; fixed intrinsics get zero columns.
    fn evaluate(
        &mut self,
        p: &DVector<f64>,
        free: &[bool; INTRINSICS],
        views: &[Vec<Point2<f64>>],
        plane: &[Point2<f64>],
    ) {
        let per = 2 * plane.len();
        let (mut plus, mut minus) = (vec![0.0; per], vec![0.0; per]);
        let intrinsics: [f64; INTRINSICS] = p.as_slice()[..INTRINSICS].try_into().expect("intrinsics");
        let base = camera_of(&intrinsics);
        for (i, (v, (jc, jp))) in views.iter().zip(&mut self.views).enumerate() {
            let pv: [f64; 6] = p.as_slice()[INTRINSICS + 6 * i..INTRINSICS + 6 * i + 6].try_into().expect("pose");
            let pose = pose_of(&pv);
            jc.fill(0.0);
            for d in (0..INTRINSICS).filter(|d| free[*d]) {
                let mut q = intrinsics;
                let h = 1e-6 * q[d].abs().max(1e-3);
                q[d] += h;
                view_residuals(&camera_of(&q), &pose, plane, v, &mut plus);
                q[d] -= 2.0 * h;
                view_residuals(&camera_of(&q), &pose, plane, v, &mut minus);
                for k in 0..per {
                    jc[(k, d)] = (plus[k] - minus[k]) / (2.0 * h);
                }
            }
            for d in 0..6 {
                let mut q = pv;
                let h = 1e-7 * q[d].abs().max(1e-2);
                q[d] += h;
                view_residuals(&base, &pose_of(&q), plane, v, &mut plus);
                q[d] -= 2.0 * h;
                view_residuals(&base, &pose_of(&q), plane, v, &mut minus);
                for k in 0..per {
                    jp[(k, d)] = (plus[k] - minus[k]) / (2.0 * h);
                }
            }
        }
    }
}

/// K from the homographies, by the constraints h1ᵀ B h2 = 0 and h1ᵀ B h1 = h2ᵀ B h2; without
/// `skew`, also B12 = 0.
fn closed_form_intrinsics(hs: &[Matrix3<f64>], skew: bool) -> Result<Matrix3<f64>, CalibError> {
    let v = |h: &Matrix3<f64>, i: usize, j: usize| {
        let (a, b) = (h.column(i), h.column(j));
        [
            a[0] * b[0],
            a[0] * b[1] + a[1] * b[0],
            a[1] * b[1],
            a[2] * b[0] + a[0] * b[2],
            a[2] * b[1] + a[1] * b[2],
            a[2] * b[2],
        ]
    };
    // Zero skew is a third kind of row (B12 = 0), so two views would do; with skew, three.
    let mut a = DMatrix::<f64>::zeros(2 * hs.len() + usize::from(!skew), 6);
    for (k, h) in hs.iter().enumerate() {
        let (v12, v11, v22) = (v(h, 0, 1), v(h, 0, 0), v(h, 1, 1));
        for c in 0..6 {
            a[(2 * k, c)] = v12[c];
            a[(2 * k + 1, c)] = v11[c] - v22[c];
        }
    }
    if !skew {
        a[(2 * hs.len(), 1)] = 1.0;
    }
    let e = (a.transpose() * &a).symmetric_eigen();
    let (i, _) = e.eigenvalues.iter().enumerate().fold((0, f64::MAX), |b, (i, &x)| if x < b.1 { (i, x) } else { b });
    let b = e.eigenvectors.column(i);
    let (b11, b12, b22, b13, b23, b33) = (b[0], b[1], b[2], b[3], b[4], b[5]);
    let den = b11 * b22 - b12 * b12;
    let v0 = (b12 * b13 - b11 * b23) / den;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    let alpha = (lambda / b11).sqrt();
    let beta = (lambda * b11 / den).sqrt();
    // B12 is only approximately 0 without skew (one more least-squares row): then γ is 0.
    let gamma = if skew { -b12 * alpha * alpha * beta / lambda } else { 0.0 };
    let u0 = gamma * v0 / beta - b13 * alpha * alpha / lambda;
    if !(alpha.is_finite()
        && beta.is_finite()
        && gamma.is_finite()
        && u0.is_finite()
        && v0.is_finite()
        && alpha > 0.0
        && beta > 0.0)
    {
        return Err(CalibError::Degenerate(
            "the views do not determine the intrinsics (tilt the board between views)".into(),
        ));
    }
    Ok(Matrix3::new(alpha, gamma, u0, 0.0, beta, v0, 0.0, 0.0, 1.0))
}

/// The board pose from its homography and K⁻¹, the rotation made orthonormal.
fn extrinsics(k_inv: &Matrix3<f64>, h: &Matrix3<f64>) -> Isometry3<f64> {
    let (a1, a2, a3) = (k_inv * h.column(0), k_inv * h.column(1), k_inv * h.column(2));
    let mut s = 1.0 / a1.norm();
    if (a3 * s).z < 0.0 {
        s = -s;
    }
    let (r1, r2) = (a1 * s, a2 * s);
    let r3 = r1.cross(&r2);
    let m = Matrix3::from_columns(&[r1, r2, r3]);
    let svd = m.svd(true, true);
    let mut r = svd.u.expect("u") * svd.v_t.expect("v_t");
    if r.determinant() < 0.0 {
        r = -r;
    }
    Isometry3::from_parts(
        Translation3::from(a3 * s),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)),
    )
}
