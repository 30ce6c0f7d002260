//! Correspondence of detected corners to model points, and the target-motion estimator.

use nalgebra::{Point2, Rotation2, Vector2};
use ravs_tests::Rng;
use servo::{
    Correspondence, DepthMode, Gain, InteractionAt, MatchState, MotionNoise, PointFeature, TargetMotion, Task,
    interaction_matrix,
};

fn square(centre: Point2<f64>, half: f64, angle: f64) -> Vec<Point2<f64>> {
    let r = Rotation2::new(angle);
    [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
        .iter()
        .map(|&(x, y)| centre + r * Vector2::new(x, y) * half)
        .collect()
}

#[test]
fn tracks_keep_their_identity_through_a_full_turn_among_outliers() {
    let mut rng = Rng(11);
    let mut c = Correspondence::new(4, 20.0, 64);
    c.acquire(&square(Point2::new(320.0, 240.0), 80.0, 0.0));
    let mut out = vec![Point2::origin(); 4];
    // 3° a frame (a point 113 px from the centre moves 6 px), with detection noise, 10 outliers
    // anywhere, and the corners in shuffled order.
    for k in 1..=120 {
        let truth = square(Point2::new(320.0 + k as f64 * 0.5, 240.0), 80.0, (3.0 * k as f64).to_radians());
        let mut corners: Vec<Point2<f64>> =
            truth.iter().map(|p| p + Vector2::new(rng.unit() - 0.5, rng.unit() - 0.5) * 0.4).collect();
        for _ in 0..10 {
            // Outliers keep out of every gate, as real ones far from the target do.
            loop {
                let o = Point2::new(rng.unit() * 640.0, rng.unit() * 480.0);
                if truth.iter().all(|t| (t - o).norm() > 45.0) {
                    corners.push(o);
                    break;
                }
            }
        }
        for i in (1..corners.len()).rev() {
            corners.swap(i, rng.below(i as u64 + 1) as usize);
        }
        assert_eq!(c.update(&corners, &mut out), MatchState::Matched, "frame {k}");
        for (o, t) in out.iter().zip(&truth) {
            assert!((o - t).norm() < 0.5, "frame {k}: matched {o} for {t}");
        }
    }
}

#[test]
fn a_missing_point_is_a_loss_and_the_tracks_wait_where_they_were() {
    let mut c = Correspondence::new(4, 10.0, 16);
    let start = square(Point2::new(100.0, 100.0), 30.0, 0.0);
    let mut out = vec![Point2::origin(); 4];
    assert_eq!(c.update(&start, &mut out), MatchState::NotAcquired);
    c.acquire(&start);
    assert_eq!(c.update(&start[..3], &mut out), MatchState::Missing { count: 1 });
    assert_eq!(c.positions(), &start[..]);
    // Found again where it was lost.
    assert_eq!(c.update(&start, &mut out), MatchState::Matched);
    // A point outside its gate is as good as missing.
    let mut far = start.clone();
    far[2] += Vector2::new(12.0, 0.0);
    assert_eq!(c.update(&far, &mut out), MatchState::Missing { count: 1 });
}

#[test]
fn a_mirrored_assignment_is_refused() {
    // The third point shows up on the other side of the first two: matching it would mirror
    // the target (a wrong target, or a view through a mirror), which no rigid motion does.
    let mut c = Correspondence::new(3, 50.0, 16);
    c.acquire(&[Point2::new(0.0, 0.0), Point2::new(10.0, 0.0), Point2::new(0.0, 10.0)]);
    let mut out = vec![Point2::origin(); 3];
    assert_eq!(
        c.update(&[Point2::new(0.0, 0.0), Point2::new(10.0, 0.0), Point2::new(0.0, -10.0)], &mut out),
        MatchState::Flipped
    );
    assert_eq!(
        c.update(&[Point2::new(0.5, 0.0), Point2::new(10.0, 0.5), Point2::new(0.0, 9.0)], &mut out),
        MatchState::Matched
    );
}

#[test]
fn the_estimator_finds_a_constant_target_rate_under_noise() {
    let mut rng = Rng(5);
    let noise = MotionNoise { measurement: 2e-4, acceleration_change: 0.001 };
    let mut m = TargetMotion::new(2, noise);
    let rate = [Vector2::new(0.02, -0.01), Vector2::new(0.015, 0.0)];
    let camera = [Vector2::new(-0.005, 0.002), Vector2::new(0.001, 0.003)];
    let dt = 1.0 / 110.0;
    let mut e = [Vector2::new(0.01, 0.0), Vector2::new(-0.02, 0.01)];
    for _ in 0..880 {
        for i in 0..2 {
            e[i] += (rate[i] + camera[i]) * dt;
        }
        let measured: Vec<Vector2<f64>> =
            e.iter().map(|v| v + Vector2::new(rng.unit() - 0.5, rng.unit() - 0.5) * 2e-4 * 3f64.sqrt() * 2.0).collect();
        m.update(&measured, &camera, dt);
    }
    for (i, rate) in rate.iter().enumerate() {
        // 1e-3 normalised units per second: under 1 px/s at f = 800 px, against rates of 12 to 18 px/s.
        assert!((m.rate()[i] - rate).norm() < 1e-3, "estimated {} for {}", m.rate()[i], rate);
    }
    m.reset();
    assert!(m.rate().iter().all(|r| r.norm() == 0.0));
}

#[test]
fn the_feedforward_term_cancels_the_target_rate_in_the_error_dynamics() {
    let desired: Vec<PointFeature> = [(-0.1, -0.1), (0.1, -0.1), (0.1, 0.1), (-0.1, 0.1)]
        .iter()
        .map(|&(x, y)| PointFeature { n: Point2::new(x, y), z: 0.5 })
        .collect();
    let task = Task::new(desired.clone(), Gain::Constant(1.0), InteractionAt::Current, DepthMode::Current).unwrap();
    // At the goal (no error), a target translating sideways: ∂e/∂t of each point.
    let target_twist = nalgebra::Vector6::new(0.02, -0.01, 0.0, 0.0, 0.0, 0.0);
    let rates: Vec<Vector2<f64>> =
        desired.iter().map(|f| -interaction_matrix(f.n.x, f.n.y, f.z) * target_twist).collect();
    let out = task.compute_with_feedforward(&desired, Some(&rates)).unwrap();
    for (f, r) in desired.iter().zip(&rates) {
        let de = interaction_matrix(f.n.x, f.n.y, f.z) * out.twist + r;
        assert!(de.norm() < 1e-12, "the error still moves: {de}");
    }
    assert_eq!(task.compute(&desired).unwrap().twist.norm(), 0.0);
    assert!(task.compute_with_feedforward(&desired, Some(&rates[..3])).is_err());
}

#[test]
fn planar_depths_match_the_pose_and_degrade_gently_with_noise() {
    use nalgebra::{Isometry3, Vector3};
    let mut rng = Rng(21);
    let model = [
        Point2::new(-0.05, -0.05),
        Point2::new(0.05, -0.05),
        Point2::new(0.05, 0.05),
        Point2::new(-0.05, 0.05),
        Point2::new(0.0, 0.02),
    ];
    let mut depth = [0.0; 5];
    for trial in 0..200 {
        let pose = Isometry3::new(
            Vector3::new(rng.unit() * 0.2 - 0.1, rng.unit() * 0.2 - 0.1, 0.3 + rng.unit()),
            Vector3::new(rng.unit() - 0.5, rng.unit() - 0.5, rng.unit() * 6.0 - 3.0) * 0.8,
        );
        let n = if trial % 2 == 0 { 4 } else { 5 };
        let truth: Vec<f64> = model[..n].iter().map(|m| (pose * nalgebra::Point3::new(m.x, m.y, 0.0)).z).collect();
        let image: Vec<Point2<f64>> = model[..n]
            .iter()
            .map(|m| {
                let c = pose * nalgebra::Point3::new(m.x, m.y, 0.0);
                Point2::new(c.x / c.z, c.y / c.z)
            })
            .collect();
        servo::planar_depths(&model[..n], &image, &mut depth[..n]).unwrap();
        for (d, t) in depth[..n].iter().zip(&truth) {
            assert!((d - t).abs() < 1e-9 * t, "trial {trial}: {d} for {t}");
        }
        // 0.1 px of noise at f = 800: within 2% of the depth.
        let noisy: Vec<Point2<f64>> =
            image.iter().map(|p| p + Vector2::new(rng.unit() - 0.5, rng.unit() - 0.5) * (0.2 / 800.0)).collect();
        servo::planar_depths(&model[..n], &noisy, &mut depth[..n]).unwrap();
        for (d, t) in depth[..n].iter().zip(&truth) {
            assert!((d - t).abs() < 0.02 * t, "trial {trial} with noise: {d} for {t}");
        }
    }
    let line = [Point2::new(0.0, 0.0), Point2::new(0.1, 0.0), Point2::new(0.2, 0.0), Point2::new(0.3, 0.0)];
    assert!(
        servo::planar_depths(&line, &line, &mut [0.0; 4]).unwrap_err().to_string().contains("not three on one line")
    );
    assert!(servo::planar_depths(&line[..3], &line[..3], &mut [0.0; 3]).is_err());
}

#[test]
fn features_that_flicker_back_do_not_restart_the_servo() {
    let mut guard = servo::LossGuard::new(10);
    assert!(guard.update(true), "acting while tracked");
    assert!(!guard.update(false), "stops at the first frame without them");
    // Back for one or two frames at a time: never enough to act.
    for pattern in [[true, false], [true, true], [false, true]].iter().cycle().take(30) {
        for m in pattern {
            assert!(!guard.update(*m));
        }
    }
    assert!(!guard.update(false));
    let mut acted = 0;
    for k in 1..=12 {
        if guard.update(true) {
            acted = acted.max(1);
            assert!(k >= 10, "acted after only {k} frames in a row");
        }
    }
    assert_eq!(acted, 1, "resumes after ten frames in a row");
    assert!(guard.lost_frames() > 20);
}
