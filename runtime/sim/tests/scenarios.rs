//! The paper's scenarios in closed loop, with exact and with detected features.

use kinematics::RobotChain;
use sim::{Metrics, Options, Scenario, simulate, simulate_with};

fn run(name: &str, ideal: bool, compensation: Option<bool>) -> Metrics {
    let s = Scenario::built_in(name).unwrap();
    Metrics::of(
        &simulate(&s, &rt_config::demo(), &Options { ideal_features: ideal, compensation, threads: 1 }).unwrap(),
    )
}

fn converges(m: &Metrics, limit: f64) {
    assert!(m.converged, "{}", m.table());
    assert!(m.final_error_px < limit && m.final_true_error_px < limit, "{}", m.table());
    assert_eq!(m.lost_frames, 0, "{}", m.table());
}

#[test]
fn a_b_and_visp_converge_below_a_tenth_of_a_pixel_with_exact_features() {
    for name in ["A", "B", "visp-4pts"] {
        let m = run(name, true, None);
        converges(&m, 0.1);
        assert!(m.final_translation_error_mm < 0.1 && m.final_rotation_error_deg < 0.01, "{}", m.table());
        assert!(m.overshoot_px < 0.01 && m.bounds_exceeded.is_empty(), "{}", m.table());
    }
}

#[test]
fn scenario_a_converges_with_detected_corners_without_overshoot() {
    let m = run("A", false, None);
    converges(&m, 0.5);
    assert!(m.overshoot_px < 0.25, "{}", m.table());
    assert!(m.final_translation_error_mm < 1.0 && m.final_rotation_error_deg < 0.5, "{}", m.table());
}

#[test]
fn scenario_b_converges_with_detected_corners_without_overshoot() {
    let m = run("B", false, None);
    converges(&m, 0.5);
    assert!(m.overshoot_px < 0.25, "{}", m.table());
}

#[test]
fn visp_four_points_converge_along_straight_lines_with_detected_corners() {
    let m = run("visp-4pts", false, None);
    converges(&m, 0.5);
    // Plain IBVS under the arm's limits bends a point's path by 29 px, a textbook one by 21.
    assert!(m.max_path_deviation_px <= 15.0 && m.bounds_exceeded.is_empty(), "{}", m.table());
    assert!(m.overshoot_px <= 0.01, "{}", m.table());
}

#[test]
fn a_and_b_paths_are_at_most_a_fifth_longer_than_straight_lines() {
    for name in ["A", "B"] {
        let m = run(name, false, None);
        assert!(m.path_length_ratio.iter().flatten().all(|&r| r <= 1.2), "{}", m.table());
        assert!(m.bounds_exceeded.is_empty(), "{}", m.table());
    }
}

#[test]
fn a_run_beyond_its_scenarios_bound_is_reported() {
    let text = Scenario::built_in_text("visp-4pts")
        .replace("path = { kind = \"straight\", duration_s = 3.0 }", "path = { kind = \"direct\" }");
    let s = Scenario::parse(&text, "visp-4pts, direct").unwrap();
    let m = Metrics::of(&simulate(&s, &rt_config::demo(), &Options::default()).unwrap());
    converges(&m, 0.5);
    assert!(m.max_path_deviation_px > 15.0, "{}", m.table());
    assert_eq!(m.bounds_exceeded.len(), 1, "{}", m.table());
    assert!(m.bounds_exceeded[0].contains("(bound 15 px)"), "{:?}", m.bounds_exceeded);
    assert!(m.table().contains("BOUND EXCEEDED"));
}

#[test]
fn scenario_c_keeps_every_feature_inside_the_image() {
    for ideal in [true, false] {
        let m = run("C", ideal, None);
        converges(&m, if ideal { 0.1 } else { 0.5 });
        assert!(m.min_border_distance_px > 0.0, "{}", m.table());
    }
}

#[test]
fn feedforward_follows_a_line_to_1_percent_and_a_sine_to_5_percent_of_the_error_without() {
    for (name, share) in [("track-line", 0.01), ("track-sine", 0.05)] {
        let off = run(name, false, Some(false));
        let on = run(name, false, Some(true));
        // Without compensation the law lags by ė/λ: several pixels.
        assert!(off.steady_state_rms_px > 2.0, "{}", off.table());
        assert!(on.steady_state_rms_px <= share * off.steady_state_rms_px, "{}\n{}", on.table(), off.table());
        assert_eq!(on.lost_frames + off.lost_frames, 0);
    }
}

#[test]
fn losing_the_features_ramps_the_arm_to_a_stop_and_holds() {
    // The target runs sideways faster than the law can follow and leaves the image (features
    // that flicker back for a frame or two restart nothing: servo's LossGuard test).
    for speed in ["0.6", "0.4", "0.8"] {
        let text = Scenario::built_in_text("track-line")
            .replace("velocity_mps = [0.02, 0.01, 0.0]", &format!("velocity_mps = [{speed}, 0.0, 0.0]"));
        let s = Scenario::parse(&text, "fast.toml").unwrap();
        let cell = rt_config::demo();
        let trace =
            simulate(&s, &cell, &Options { ideal_features: true, compensation: Some(false), threads: 1 }).unwrap();
        let first_loss = trace.samples.iter().position(|x| !x.matched).expect("the target leaves the image");
        for x in &trace.samples[first_loss..] {
            assert!(x.active || x.twist.norm() == 0.0, "{speed} m/s: a command while lost at {:.3} s", x.t);
            assert!(x.matched || !x.active);
        }
        assert!(trace.samples[first_loss..].iter().all(|x| !x.active), "{speed} m/s: the arm restarted");
        // The joints slow down within their acceleration limits: no jump in velocity.
        let chain = cell.robot.chain().unwrap();
        let w = &trace.samples;
        for k in 1..w.len() - 1 {
            let (h0, h1) = (w[k].t - w[k - 1].t, w[k + 1].t - w[k].t);
            let acc = ((w[k + 1].q - w[k].q) / h1 - (w[k].q - w[k - 1].q) / h0) * (2.0 / (h0 + h1));
            for (j, l) in chain.limits().iter().enumerate() {
                assert!(
                    acc[j].abs() <= 1.02 * l.acceleration,
                    "{speed} m/s: joint {} at {:.3} s: {:.2} rad/s² over {:.2}",
                    j + 1,
                    w[k].t,
                    acc[j],
                    l.acceleration
                );
            }
        }
        // And then hold: the last second does not move.
        let last = w.last().unwrap();
        let a_second_before = w.iter().find(|x| x.t >= last.t - 1.0).unwrap();
        assert!((last.q - a_second_before.q).amax() < 1e-9, "{speed} m/s: still moving after the loss");
        assert!(w[first_loss].t > 0.3 && w[first_loss].t < 3.0, "{speed} m/s: loss at {}", w[first_loss].t);
    }
}

#[test]
fn runs_are_deterministic() {
    let text = Scenario::built_in_text("B").replace("duration_s = 6.0", "duration_s = 0.3");
    let s = Scenario::parse(&text, "short.toml").unwrap();
    let a = simulate(&s, &rt_config::demo(), &Options::default()).unwrap();
    let b = simulate(&s, &rt_config::demo(), &Options { threads: 2, ..Options::default() }).unwrap();
    assert_eq!(a.samples, b.samples);
}

#[test]
fn plots_are_written_as_png() {
    let text = Scenario::built_in_text("A").replace("duration_s = 6.0", "duration_s = 0.5");
    let trace = simulate(
        &Scenario::parse(&text, "short.toml").unwrap(),
        &rt_config::demo(),
        &Options { ideal_features: true, ..Options::default() },
    )
    .unwrap();
    let dir = ravs_tests::scratch("sim-plots");
    let files = sim::plot::write_all(&trace, &Metrics::of(&trace), &dir).unwrap();
    let names: Vec<String> = files.iter().map(|f| f.file_name().unwrap().to_string_lossy().into_owned()).collect();
    assert_eq!(names, ["error.png", "joints.png", "paths.png", "velocity.png"]);
    for f in files {
        let img = image::open(&f).unwrap();
        assert_eq!((img.width(), img.height()), (1000, 600));
        // Not blank: curves and text in more than white.
        assert!(img.to_luma8().pixels().filter(|p| p.0[0] < 128).count() > 2000, "{} looks empty", f.display());
    }
}

#[test]
fn bad_scenarios_get_precise_errors() {
    let a = Scenario::built_in_text("A");
    let err = |text: String| Scenario::parse(&text, "bad.toml").unwrap_err().to_string();
    assert!(
        err(a.replace("duration_s = 6.0", "duration_s = -1.0"))
            .contains("bad.toml: `run.duration_s` = -1: expected seconds in [0.01, 3600]")
    );
    assert!(
        err(a.replace("square_m = 0.08", "square_m = 0.08\npolygon_m = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]"))
            .contains("exactly one of target.square_m and target.polygon_m")
    );
    assert!(err(a.replace("square_m = 0.08", "polygon_m = [[0.0, 0.0], [1.0, 0.0]]")).contains("at least 3 vertices"));
    assert!(
        err(a.replace("translation_m = [0.0, 0.0, 0.2]", "translation_m = [0.0, 0.0, -0.2]"))
            .contains("`goal.translation_m[2]` = -0.2: expected a target in front of the camera")
    );
    assert!(
        err(a.replace("noise_sigma = 1.0", "noise_sigma = 1.0\nshininess = 3")).contains("unknown field `shininess`")
    );
    assert!(
        err(a.replace("at_zero = 4.0", "at_zero = 0.0"))
            .contains("`servo.gain.at_zero` = 0: expected a positive number")
    );
    assert!(err(a.replace("cx = 319.5", "cx = 900.0")).contains("`camera.intrinsics.cx` = 900"));
    assert!(err(a.replace("[goal]", "[motion]\nkind = \"spiral\"\n\n[goal]")).contains("spiral"));
    let missing = Scenario::load(std::path::Path::new("/nonexistent/scenario.toml")).unwrap_err().to_string();
    assert!(missing.starts_with("/nonexistent/scenario.toml: cannot read"), "{missing}");
    // A goal the camera cannot see is refused before the run.
    let unseen =
        Scenario::parse(&a.replace("translation_m = [0.0, 0.0, 0.2]", "translation_m = [0.5, 0.0, 0.2]"), "bad.toml")
            .unwrap();
    let e = simulate(&unseen, &rt_config::demo(), &Options::default()).unwrap_err().to_string();
    assert!(
        e.contains("at the goal pose target point 1 projects to") && e.contains("outside the 640x480 image"),
        "{e}"
    );
}

#[test]
fn depth_estimated_from_the_image_converges_like_known_depth() {
    for name in ["A", "visp-4pts"] {
        let text = Scenario::built_in_text(name).replace("[run]", "[run]\ndepth = \"estimated\"");
        let s = Scenario::parse(&text, "estimated.toml").unwrap();
        let m = Metrics::of(
            &simulate(&s, &rt_config::demo(), &Options { ideal_features: true, ..Options::default() }).unwrap(),
        );
        converges(&m, 0.1);
    }
    let bad = Scenario::parse(&Scenario::built_in_text("A").replace("[run]", "[run]\ndepth = \"guessed\""), "bad.toml")
        .unwrap_err()
        .to_string();
    assert!(bad.contains("`run.depth` = \"guessed\": expected \"current\", \"estimated\" or \"desired\""), "{bad}");
}

#[test]
fn joint_limit_avoidance_keeps_every_joint_as_far_from_its_limit_as_it_started() {
    // The four-point case by plain IBVS, with the shoulder (joint 2) starting 8° above its
    // lower limit: the motion takes it 0.7° closer unless the pull keeps it off.
    let mut cell = rt_config::demo();
    cell.robot.joints[1].min_deg = cell.robot.home_deg[1] - 8.0;
    let direct = Scenario::built_in_text("visp-4pts")
        .replace("path = { kind = \"straight\", duration_s = 3.0 }", "path = { kind = \"direct\" }")
        .replace("max_path_deviation_px = 15.0", "")
        .replace(
            "gain = { kind = \"constant\", value = 1.5 }",
            "gain = { kind = \"adaptive\", at_zero = 4.0, at_infinity = 1.0, slope_at_zero = 30.0 }",
        );
    let avoiding =
        direct.replace("interaction = \"mean\"", "interaction = \"mean\"\njoint_limit_avoidance = { gain = 0.5 }");
    let run = |text: &str| {
        let s = Scenario::parse(text, "visp-4pts near a limit").unwrap();
        Metrics::of(&simulate(&s, &cell, &Options::default()).unwrap())
    };
    let (without, with) = (run(&direct), run(&avoiding));
    converges(&without, 0.5);
    assert!(without.joint_limit_margin_deg < 7.5, "{}", without.table());
    converges(&with, 0.5);
    assert!(with.joint_limit_margin_deg >= 8.0 - 1e-6, "{}", with.table());
}

#[test]
fn a_secondary_task_of_ones_own_moves_the_arm_beside_the_task_and_the_task_still_converges() {
    use kinematics::{Chain, Joints, Secondary, SecondaryTask};
    /// Turns the base (joint 1) at 0.2 rad/s, counting its calls.
    struct Base(std::sync::Arc<std::sync::atomic::AtomicUsize>);
    impl SecondaryTask for Base {
        fn name(&self) -> &str {
            "base"
        }
        fn joint_velocity(&mut self, _: &Chain, _: &Joints) -> Joints {
            self.0.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            Joints::new(0.2, 0.0, 0.0, 0.0, 0.0, 0.0)
        }
    }
    let (s, cell) = (Scenario::built_in("A").unwrap(), rt_config::demo());
    let options = Options { ideal_features: true, ..Options::default() };
    let calls = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let plain = simulate(&s, &cell, &options).unwrap();
    let pulled = simulate_with(&s, &cell, &options, Secondary::new(20.0).with(Base(calls.clone()))).unwrap();
    let base = |t: &sim::Trace| t.samples.iter().map(|x| x.q[0]).fold(f64::NEG_INFINITY, f64::max);
    assert!(calls.load(std::sync::atomic::Ordering::Relaxed) > 100);
    assert!(base(&pulled) > base(&plain) + 1e-3, "{} against {}", base(&pulled), base(&plain));
    let (m, p) = (Metrics::of(&pulled), Metrics::of(&plain));
    converges(&m, 0.1);
    // The error norm's decrease is left alone to first order: convergence takes hardly longer.
    assert!(m.time_to_converge_s <= p.time_to_converge_s.map(|t| t * 1.05), "{} against {}", m.table(), p.table());
}
