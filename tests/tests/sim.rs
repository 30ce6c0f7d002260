//! `ravs sim` as a user runs it.

use ravs_tests::{ravs, scratch, text};

#[test]
fn sim_json_has_the_documented_keys_and_plots_are_written() {
    let d = scratch("sim-cli");
    let o = ravs(&["sim", "visp-4pts", "--ideal-features", "--json", "--plot", d.to_str().unwrap()]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    let m: serde_json::Value = serde_json::from_str(&out).unwrap();
    for key in [
        "converged",
        "iterations",
        "final_error_px",
        "overshoot_px",
        "max_path_deviation_px",
        "min_border_distance_px",
        "steady_state_rms_px",
    ] {
        assert!(m.get(key).is_some(), "no {key} in {out}");
    }
    assert_eq!(m["converged"], true);
    assert!(m["final_error_px"].as_f64().unwrap() < 0.1);
    assert!(m["iterations"].as_u64().unwrap() > 10);
    for f in ["error.png", "joints.png", "paths.png", "velocity.png"] {
        assert!(d.join(f).metadata().unwrap().len() > 1000, "{f}");
    }
}

#[test]
fn sim_lists_scenarios_and_runs_a_file() {
    let o = ravs(&["sim", "--list"]);
    let (out, _) = text(&o);
    for name in ["A", "B", "C", "visp-4pts", "track-line", "track-sine"] {
        assert!(out.lines().any(|l| l.starts_with(name)), "{name} not in {out}");
    }
    let d = scratch("sim-file");
    let f = d.join("mine.toml");
    let a = sim::Scenario::built_in_text("A")
        .replace("name = \"A\"", "name = \"mine\"")
        .replace("duration_s = 6.0", "duration_s = 0.2");
    std::fs::write(&f, a).unwrap();
    // The positional form and the flag name the same scenario.
    for args in [vec!["sim", f.to_str().unwrap()], vec!["sim", "--scenario", f.to_str().unwrap()]] {
        let o = ravs(&[&args[..], &["--ideal-features"]].concat());
        let (out, err) = text(&o);
        assert!(o.status.success(), "{args:?}: {err}");
        assert!(out.starts_with("scenario               mine (ideal features, compensation off)"), "{out}");
        assert!(out.contains("converged              false"), "0.2 s is too short to converge: {out}");
    }
    let o = ravs(&["sim", "A", "--scenario", "B"]);
    assert!(!o.status.success(), "two scenarios at once must be refused");
}

#[test]
fn sim_refuses_unknown_scenarios_and_bad_files() {
    let o = ravs(&["sim", "Z"]);
    let (_, err) = text(&o);
    assert!(!o.status.success());
    assert!(err.contains("no scenario \"Z\": expected one of A, B, C, visp-4pts, track-line, track-sine"), "{err}");
    let d = scratch("sim-bad");
    let f = d.join("bad.toml");
    std::fs::write(
        &f,
        sim::Scenario::built_in_text("A").replace("vision_hz", "vison_hz").replace("[run]", "[run]\nvison_hz = 3"),
    )
    .unwrap();
    let o = ravs(&["sim", f.to_str().unwrap()]);
    let (_, err) = text(&o);
    assert!(!o.status.success());
    assert!(err.contains("bad.toml") && err.contains("unknown field `vison_hz`"), "{err}");
}
