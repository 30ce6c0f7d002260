//! Camera model, interaction matrix, gain and the closed loop on ideal features.

use nalgebra::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector3};
use servo::{DepthMode, Gain, InteractionAt, PinholeCamera, PointFeature, ServoError, Task, Twist, interaction_matrix};

use ravs_tests::Rng;

/// The camera frame after moving with twist `v` (camera frame) for `dt`: c'Mo = exp(v dt)⁻¹ cMo.
fn moved(c_m_o: &Isometry3<f64>, v: &Twist, dt: f64) -> Isometry3<f64> {
    let step = Isometry3::from_parts(
        Translation3::from(Vector3::new(v[0], v[1], v[2]) * dt),
        UnitQuaternion::from_scaled_axis(Vector3::new(v[3], v[4], v[5]) * dt),
    );
    step.inverse() * c_m_o
}

fn features(c_m_o: &Isometry3<f64>, model: &[Point3<f64>]) -> Vec<PointFeature> {
    model
        .iter()
        .map(|p| {
            let c = c_m_o * p;
            PointFeature { n: Point2::new(c.x / c.z, c.y / c.z), z: c.z }
        })
        .collect()
}

#[test]
fn interaction_matrix_equals_finite_differences_of_the_projection() {
    let mut rng = Rng(3);
    for _ in 0..500 {
        let p = Point3::new(rng.unit() - 0.5, rng.unit() - 0.5, 0.3 + 2.0 * rng.unit());
        let v = Twist::from_fn(|_, _| rng.unit() - 0.5);
        let h = 1e-6;
        let s = |c: &Isometry3<f64>| {
            let q = c * p;
            Point2::new(q.x / q.z, q.y / q.z)
        };
        let id = Isometry3::identity();
        let ds = (s(&moved(&id, &v, h)) - s(&moved(&id, &v, -h))) / (2.0 * h);
        let l = interaction_matrix(p.x / p.z, p.y / p.z, p.z) * v;
        assert!((ds - l).norm() < 1e-6 * (1.0 + l.norm()), "{ds} vs {l}");
    }
}

#[test]
fn camera_distortion_round_trips() {
    let cam = PinholeCamera {
        fx: 900.0,
        fy: 905.0,
        cx: 640.5,
        cy: 360.2,
        skew: 1.5,
        k1: -0.21,
        k2: 0.08,
        p1: 0.001,
        p2: -0.0007,
        k3: -0.01,
    };
    let mut rng = Rng(8);
    for _ in 0..1000 {
        let n = Point2::new(rng.unit() - 0.5, (rng.unit() - 0.5) * 0.6);
        let px = cam.pixel(n);
        assert!((cam.normalise(px) - n).norm() < 1e-10);
    }
    let ideal = PinholeCamera::ideal(800.0, 800.0, 320.0, 240.0).unwrap();
    assert_eq!(ideal.project(&Point3::new(0.1, -0.2, 2.0)), Some(Point2::new(360.0, 160.0)));
    assert_eq!(ideal.project(&Point3::new(0.1, -0.2, -1.0)), None);
    // Skew shears x by y: (0.05, -0.1) lands 2 px left of where rectangular pixels put it.
    let skewed = PinholeCamera { skew: 20.0, ..ideal };
    assert_eq!(skewed.project(&Point3::new(0.1, -0.2, 2.0)), Some(Point2::new(358.0, 160.0)));
    assert!(PinholeCamera::ideal(0.0, 800.0, 1.0, 1.0).unwrap_err().to_string().contains("`fx` = 0"));
}

#[test]
fn adaptive_gain_has_its_end_values_and_slope() {
    for (zero, inf) in [(4.0, 0.4), (0.4, 4.0)] {
        let g = Gain::Adaptive { at_zero: zero, at_infinity: inf, slope_at_zero: 30.0 };
        g.validate().unwrap();
        assert!((g.value(0.0) - zero).abs() < 1e-12);
        assert!((g.value(1e3) - inf).abs() < 1e-9);
        let slope = (g.value(1e-7) - g.value(0.0)) / 1e-7;
        assert!((slope.abs() - 30.0).abs() < 1e-3, "{slope}");
    }
    assert!(Gain::Constant(-1.0).validate().is_err());
}

/// ViSP's four-point case: a 0.2 m square, from cMo = (0.15, -0.1, 1.0) with θu = (10°, -10°,
/// 50°) to (0, 0, 0.75) unrotated.
fn visp_4pts() -> (Vec<Point3<f64>>, Isometry3<f64>, Isometry3<f64>) {
    let model = vec![
        Point3::new(-0.1, -0.1, 0.0),
        Point3::new(0.1, -0.1, 0.0),
        Point3::new(0.1, 0.1, 0.0),
        Point3::new(-0.1, 0.1, 0.0),
    ];
    let start = Isometry3::from_parts(
        Translation3::new(0.15, -0.1, 1.0),
        UnitQuaternion::from_scaled_axis(Vector3::new(10f64, -10.0, 50.0).map(f64::to_radians)),
    );
    let goal = Isometry3::translation(0.0, 0.0, 0.75);
    (model, start, goal)
}

#[test]
fn four_points_converge_and_the_error_never_exceeds_its_start() {
    let (model, start, goal) = visp_4pts();
    let desired = features(&goal, &model);
    let fx = 800.0;
    for at in [InteractionAt::Current, InteractionAt::Desired, InteractionAt::Mean] {
        let task = Task::new(desired.clone(), Gain::Constant(0.5), at, DepthMode::Current).unwrap();
        let mut pose = start;
        let dt = 0.01;
        let mut first = None;
        let mut last = f64::MAX;
        for _ in 0..5000 {
            let out = task.compute(&features(&pose, &model)).unwrap();
            assert_eq!(out.rank, 6);
            let err_px = out.error_inf * fx;
            let init = *first.get_or_insert(err_px);
            assert!(err_px <= init * (1.0 + 1e-9), "{at:?}: error grew to {err_px} px from {init}");
            last = err_px;
            if err_px < 0.01 {
                break;
            }
            pose = moved(&pose, &out.twist, dt);
        }
        assert!(last < 0.01, "{at:?}: {last} px left");
        let final_pose = pose * goal.inverse();
        assert!(
            final_pose.translation.vector.norm() < 1e-4 && final_pose.rotation.angle() < 1e-4,
            "{at:?}: pose off by {final_pose}"
        );
    }
}

#[test]
fn near_the_goal_the_error_decays_exponentially_at_the_gain() {
    let (model, start, goal) = visp_4pts();
    let task =
        Task::new(features(&goal, &model), Gain::Constant(0.8), InteractionAt::Mean, DepthMode::Current).unwrap();
    let (mut pose, dt) = (start, 0.001);
    let mut prev = f64::MAX;
    for k in 0..20000 {
        let out = task.compute(&features(&pose, &model)).unwrap();
        if k > 10000 {
            // ė = -λ e: one step shrinks the error by 1 - λ dt.
            let ratio = out.error_norm / prev;
            assert!((ratio - (1.0 - 0.8 * dt)).abs() < 1e-4, "step {k}: ratio {ratio}");
        }
        prev = out.error_norm;
        pose = moved(&pose, &out.twist, dt);
    }
}

#[test]
fn mismatched_or_impossible_features_are_errors() {
    let (model, _, goal) = visp_4pts();
    let desired = features(&goal, &model);
    let task = Task::new(desired.clone(), Gain::Constant(0.5), InteractionAt::Mean, DepthMode::Current).unwrap();
    assert_eq!(task.compute(&desired[..3]).unwrap_err(), ServoError::FeatureCount { current: 3, desired: 4 });
    let mut behind = desired.clone();
    behind[2].z = -0.5;
    assert_eq!(task.compute(&behind).unwrap_err(), ServoError::BehindCamera { index: 2, depth: -0.5 });
    assert!(Task::new(desired[..2].to_vec(), Gain::Constant(0.5), InteractionAt::Mean, DepthMode::Current).is_err());
    // At the goal the law commands nothing, whichever depth it uses.
    let d = Task::new(desired.clone(), Gain::Constant(0.5), InteractionAt::Current, DepthMode::Desired).unwrap();
    assert_eq!(d.compute(&desired).unwrap().twist.norm(), 0.0);
}
