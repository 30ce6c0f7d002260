//! Forward kinematics, Jacobians, damped least squares, the singularity guard and the limits.

use kinematics::dls::{joint_limit_avoidance, solve, solve_at, with_null_space};
use kinematics::{
    Chain, DhLink, DlsParams, JointLimits, Joints, KinematicsError, LimitState, Limiter, SingularityState, Twist, kr16,
};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use ravs_tests::Rng;

/// Random joint positions within the chain's limits (and ±3 rad), `margin` inside.
fn joints_within(rng: &mut Rng, c: &Chain, margin: f64) -> Joints {
    Joints::from_fn(|i, _| {
        let l = c.limits()[i];
        let (lo, hi) = (l.min.max(-3.0) + margin, l.max.min(3.0) - margin);
        lo + (hi - lo) * rng.unit()
    })
}

fn camera_tool() -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::new(0.05, -0.02, 0.1), UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3))
}

#[test]
fn zero_pose_matches_the_kr16_description() {
    let c = kr16::chain();
    let f = c.flange(&Joints::zeros());
    assert!((f.translation.vector - Vector3::new(1.768, 0.0, 0.640)).norm() < 1e-12, "{}", f.translation.vector);
    assert!((f.rotation * Vector3::z() - Vector3::x()).norm() < 1e-12, "flange z along x");
    // KUKA's home, A2 = -90°, A3 = +90°: upper arm up, forearm forward, the 35 mm offset down.
    let home = Joints::new(0.0, -90f64.to_radians(), 90f64.to_radians(), 0.0, 0.0, 0.0);
    let p = c.flange(&home).translation.vector;
    assert!((p - Vector3::new(0.26 + 0.67 + 0.158, 0.0, 0.675 + 0.68 - 0.035)).norm() < 1e-12, "{p}");
}

#[test]
fn jacobian_equals_finite_differences_of_forward_kinematics() {
    let c = kr16::chain().with_tool(camera_tool());
    let mut rng = Rng(42);
    let h = 1e-6;
    for _ in 0..200 {
        let q = joints_within(&mut rng, &c, 0.1);
        let j = c.jacobian(&q);
        for i in 0..6 {
            let mut qp = q;
            let mut qm = q;
            qp[i] += h;
            qm[i] -= h;
            let (tp, tm) = (c.forward(&qp), c.forward(&qm));
            let v = (tp.translation.vector - tm.translation.vector) / (2.0 * h);
            let w = (tp.rotation * tm.rotation.inverse()).scaled_axis() / (2.0 * h);
            assert!((j.fixed_view::<3, 1>(0, i) - v).norm() < 1e-6, "linear column {i} at {q}");
            assert!((j.fixed_view::<3, 1>(3, i) - w).norm() < 1e-6, "angular column {i} at {q}");
        }
        // Tool-frame Jacobian: the same twist expressed in the tool frame.
        let qd = joints_within(&mut rng, &c, 0.0) * 0.1;
        let world = j * qd;
        let r = c.forward(&q).rotation;
        let tool = c.tool_twist(&q, &qd);
        assert!((r * tool.fixed_rows::<3>(0) - world.fixed_rows::<3>(0)).norm() < 1e-12);
        assert!((r * tool.fixed_rows::<3>(3) - world.fixed_rows::<3>(3)).norm() < 1e-12);
    }
}

#[test]
fn dls_is_exact_away_from_singularities() {
    let c = kr16::chain();
    let mut rng = Rng(7);
    let mut checked = 0;
    for _ in 0..200 {
        let q = joints_within(&mut rng, &c, 0.2);
        let j = c.jacobian(&q);
        let twist = Twist::from_fn(|_, _| rng.unit() - 0.5);
        let s = solve(&j, &twist, &DlsParams::default());
        if s.state == SingularityState::Clear && s.damping == 0.0 {
            assert!((j * s.qd - twist).norm() < 1e-9 * twist.norm().max(1.0));
            checked += 1;
        }
    }
    assert!(checked > 100, "only {checked} well-conditioned samples");
}

#[test]
fn guard_slows_and_stops_before_the_wrist_singularity() {
    // A5 = 0 aligns A4 and A6: a wrist singularity. Drive A5 towards it by asking for the tool
    // rotation that A5 alone makes, and integrate.
    let c = kr16::chain();
    let p = DlsParams::default();
    let mut q = Joints::new(0.3, -1.2, 1.4, 0.4, 0.6, 0.2);
    let dt = 0.001;
    let mut slowed = false;
    for _ in 0..20000 {
        let j = c.jacobian(&q);
        let towards = -j.column(4) * q[4].signum();
        let s = solve(&j, &Twist::from_iterator(towards.iter().copied()), &p);
        slowed |= s.state == SingularityState::Slowing;
        assert!(s.condition < p.stop_condition + 1.0 || s.qd.norm() == 0.0, "moving at condition {}", s.condition);
        if s.state == SingularityState::Stopped {
            break;
        }
        q += s.qd * dt;
    }
    let s = solve(&c.jacobian(&q), &Twist::zeros(), &p);
    assert!(slowed, "it slowed down first");
    assert!(q[4].abs() > 1e-3, "stopped short of A5 = 0 (at {})", q[4]);
    assert!(s.condition >= p.slowdown_condition, "it came close: condition {}", s.condition);
    // Stopped towards the singularity, the arm can still be driven out of it.
    let towards = Twist::from_iterator((-c.jacobian(&q).column(4) * q[4].signum()).iter().copied());
    let away = Twist::from_iterator((c.jacobian(&q).column(4) * q[4].signum()).iter().copied());
    assert!(solve_at(&c, &q, &towards, &p).qd.norm() < 1e-9, "still creeping towards it");
    let out = solve_at(&c, &q, &away, &p);
    assert!(out.qd.norm() > 0.1, "{out:?}");
    assert!(out.qd[4] * q[4] > 0.0, "moving A5 away from zero");
}

#[test]
fn limiter_never_exceeds_any_limit() {
    let c = kr16::chain();
    let lim = Limiter::new(*c.limits(), 0.001).unwrap();
    let mut rng = Rng(99);
    let mut q = Joints::new(0.0, -1.0, 1.0, 0.0, 0.5, 0.0);
    let mut prev = Joints::zeros();
    let mut seen = [false; 3];
    for step in 0..40000 {
        // Random bursts of large commands, often pushing into a limit.
        let desired = if step % 500 < 250 {
            Joints::from_fn(|i, _| (rng.unit() - 0.3) * 3.0 * c.limits()[i].velocity)
        } else {
            prev * 1.5
        };
        let (qd, state) = lim.limit(&q, &prev, &desired);
        match state {
            LimitState::Velocity { .. } => seen[0] = true,
            LimitState::Position { .. } => seen[1] = true,
            LimitState::Acceleration { .. } => seen[2] = true,
            LimitState::Free => {}
        }
        for (i, l) in c.limits().iter().enumerate() {
            assert!(qd[i].abs() <= l.velocity * (1.0 + 1e-12), "joint {i} speed {}", qd[i]);
            assert!((qd[i] - prev[i]).abs() <= l.acceleration * 0.001 * (1.0 + 1e-9), "joint {i} acceleration");
        }
        q += qd * 0.001;
        for (i, l) in c.limits().iter().enumerate() {
            assert!(
                q[i] >= l.min - 1e-9 && q[i] <= l.max + 1e-9,
                "joint {i} at {} outside [{}, {}]",
                q[i],
                l.min,
                l.max
            );
        }
        prev = qd;
    }
    assert_eq!(seen, [true, true, true], "every limit was exercised");
}

#[test]
fn the_limiter_keeps_the_direction_the_law_asks_for_while_it_ramps_up() {
    let c = kr16::chain();
    let lim = Limiter::new(*c.limits(), 0.001).unwrap();
    let q = Joints::new(0.0, -1.0, 1.0, 0.0, 0.5, 0.0);
    // Joints with very different accelerations, asked for at once from rest.
    let desired = Joints::new(0.5, -0.3, 0.4, 1.5, -1.0, 2.0);
    let mut prev = Joints::zeros();
    let mut cycles = 0;
    while (prev - desired).norm() > 1e-12 {
        let (qd, state) = lim.limit(&q, &prev, &desired);
        assert!(matches!(state, LimitState::Acceleration { .. } | LimitState::Free), "{state:?}");
        // Parallel to the command: no joint ahead of or behind the others.
        let cos = qd.dot(&desired) / (qd.norm() * desired.norm());
        assert!((1.0 - cos).abs() < 1e-12, "cycle {cycles}: direction off by {}", cos.acos());
        for (i, l) in c.limits().iter().enumerate() {
            assert!((qd[i] - prev[i]).abs() <= l.acceleration * 0.001 * (1.0 + 1e-9), "joint {i} acceleration");
        }
        prev = qd;
        cycles += 1;
        assert!(cycles < 10_000, "never reached the command");
    }
    // The slowest joint to get there sets the pace for all of them.
    let slowest = (0..6).map(|i| desired[i].abs() / c.limits()[i].acceleration).fold(0.0, f64::max);
    assert!((cycles as f64 - slowest / 0.001).abs() <= 2.0, "{cycles} cycles against {}", slowest / 0.001);
}

#[test]
fn null_space_task_leaves_the_tool_motion_alone() {
    let c = kr16::chain();
    let q = Joints::new(0.2, -1.0, 1.1, 0.3, 0.9, -0.4);
    let j = c.jacobian(&q);
    let twist = Twist::new(0.01, 0.0, -0.02, 0.0, 0.05, 0.0);
    let p = DlsParams::default();
    let primary = solve(&j, &twist, &p).qd;
    let secondary = joint_limit_avoidance(&q, c.limits(), 0.5);
    let both = with_null_space(&j, &primary, &secondary, &p);
    // A 6-joint arm away from singularities has no null space: the tool twist is unchanged.
    assert!((j * both - twist).norm() < 1e-9);
    // The avoidance gradient points towards mid-range.
    for (i, l) in c.limits().iter().enumerate() {
        let mid = 0.5 * (l.min + l.max);
        assert!(secondary[i] * (mid - q[i]) >= 0.0);
    }
}

#[test]
fn bad_descriptions_are_refused_with_the_joint_named() {
    let mut links = kr16::links();
    links[2] = DhLink { d: f64::NAN, ..links[2] };
    let e = Chain::new(links, kr16::limits(), Isometry3::identity(), Isometry3::identity()).unwrap_err();
    assert!(matches!(e, KinematicsError::NotFinite { joint: 3, name: "d", value } if value.is_nan()), "{e:?}");
    assert_eq!(e.to_string(), "joint 3: DH parameter `d` = NaN is not finite");
    let mut limits = kr16::limits();
    limits[4] = JointLimits { min: 1.0, max: -1.0, ..limits[4] };
    let e = Chain::new(kr16::links(), limits, Isometry3::identity(), Isometry3::identity()).unwrap_err().to_string();
    assert!(e.starts_with("joint 5: position range [1, -1]"), "{e}");
    let e = Limiter::new(kr16::limits(), 0.0).unwrap_err().to_string();
    assert!(e.contains("`dt` = 0"), "{e}");
    let e = DlsParams { stop_condition: 10.0, ..Default::default() }.validate().unwrap_err().to_string();
    assert!(e.contains("stop_condition"), "{e}");
}

#[test]
fn a_tool_frame_twist_is_produced_by_the_tool_solver() {
    use kinematics::dls::solve_tool_at;
    let chain = kinematics::kr16::chain().with_tool(nalgebra::Isometry3::new(
        nalgebra::Vector3::new(0.0, 0.0, 0.1),
        nalgebra::Vector3::new(0.0, 0.2, 0.0),
    ));
    let q = kinematics::Joints::new(0.2, -1.2, 1.4, 0.3, 0.7, -0.4);
    let twist = kinematics::Twist::new(0.02, -0.01, 0.03, 0.05, -0.02, 0.04);
    let s = solve_tool_at(&chain, &q, &twist, &kinematics::DlsParams::default());
    // Far from singularities the joints make exactly that twist, seen in the tool frame.
    let made = chain.tool_twist(&q, &s.qd);
    assert!((made - twist).norm() < 1e-9, "{made} for {twist}");
}

#[test]
fn a_task_on_the_error_norm_leaves_five_directions_and_keeps_the_norms_rate() {
    use kinematics::dls::on_error_norm;
    let c = kr16::chain();
    let q = Joints::new(0.2, -1.0, 1.1, 0.3, 0.9, -0.4);
    let gradient = Joints::new(0.3, -0.1, 0.05, 0.2, 0.0, -0.4);
    let secondary = joint_limit_avoidance(&q, c.limits(), 0.5);
    let projected = on_error_norm(&gradient, &secondary);
    // Nothing along the gradient: the error norm's rate is the primary task's alone.
    assert!(gradient.dot(&projected).abs() < 1e-15, "{}", gradient.dot(&projected));
    // Everything across it passes unchanged (a projector: applied twice, the same).
    assert!((on_error_norm(&gradient, &projected) - projected).norm() < 1e-15);
    let across = Joints::new(0.0, 0.0, 0.0, 0.0, 1.0, 0.0);
    assert_eq!(on_error_norm(&gradient, &across), across);
    // At the goal (no gradient), no secondary motion at all.
    assert_eq!(on_error_norm(&Joints::zeros(), &secondary), Joints::zeros());
}
