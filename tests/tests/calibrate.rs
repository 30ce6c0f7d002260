//! `ravs calibrate` end to end on rendered views with known truth.

use ravs_tests::{ravs, scratch, text};

fn toml_value(text: &str, key: &str) -> f64 {
    text.lines()
        .find_map(|l| l.strip_prefix(&format!("{key} = ")).and_then(|v| v.trim().parse().ok()))
        .unwrap_or_else(|| panic!("no {key} in {text}"))
}

fn array(text: &str, key: &str) -> Vec<f64> {
    let line = text.lines().find(|l| l.starts_with(&format!("{key} = "))).unwrap_or_else(|| panic!("no {key}"));
    line.split_once('[').unwrap().1.trim_end_matches(']').split(',').map(|v| v.trim().parse().unwrap()).collect()
}

#[test]
fn render_calibrate_and_hand_eye_recover_the_truth() {
    let d = scratch("calibrate");
    let views = d.join("views");
    let o = ravs(&["calibrate", "render", "--out", views.to_str().unwrap(), "--views", "15"]);
    assert!(o.status.success(), "{:?}", text(&o));
    let (cam, yaml, overlay) = (d.join("camera.toml"), d.join("camera.yaml"), d.join("overlay"));
    let o = ravs(&[
        "calibrate",
        "camera",
        "--images",
        views.to_str().unwrap(),
        "--out",
        cam.to_str().unwrap(),
        "--opencv",
        yaml.to_str().unwrap(),
        "--overlay",
        overlay.to_str().unwrap(),
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(out.contains("view_01.png") && out.contains("15 views, RMS"), "{out}");
    let truth = std::fs::read_to_string(views.join("truth.toml")).unwrap();
    let got = std::fs::read_to_string(&cam).unwrap();
    for k in ["fx", "fy"] {
        let (t, g) = (toml_value(&truth, k), toml_value(&got, k));
        assert!((g / t - 1.0).abs() < 0.002, "{k} {g} for {t}");
    }
    for k in ["cx", "cy"] {
        let (t, g) = (toml_value(&truth, k), toml_value(&got, k));
        assert!((g - t).abs() < 1.0, "{k} {g} for {t}");
    }
    assert!(toml_value(&got, "rms_px") < 0.2);
    assert!(std::fs::read_to_string(&yaml).unwrap().contains("camera_matrix: !!opencv-matrix"));
    assert_eq!(std::fs::read_dir(&overlay).unwrap().count(), 15);
    let flat = d.join("undistorted");
    let o = ravs(&[
        "calibrate",
        "undistort",
        "--camera",
        cam.to_str().unwrap(),
        "--images",
        views.to_str().unwrap(),
        "--out",
        flat.to_str().unwrap(),
    ]);
    assert!(o.status.success() && text(&o).0.contains("undistorted 15 of 15 images"), "{:?}", text(&o));
    // A cell file can point at the camera file instead of repeating the intrinsics.
    let cell = d.join("cell.toml");
    let demo = rt_config::DEMO.replacen(
        "intrinsics = { fx = 800.0, fy = 800.0, cx = 319.5, cy = 239.5 }",
        "calibration = \"camera.toml\"",
        1,
    );
    std::fs::write(&cell, &demo).unwrap();
    let loaded = rt_config::load(&cell).unwrap();
    assert_eq!(loaded.camera.intrinsics.fx, toml_value(&got, "fx"));
    assert!(ravs(&["config", "check", cell.to_str().unwrap()]).status.success());
    std::fs::write(&cell, demo.replacen("width = 640", "width = 320", 1).replacen("height = 480", "height = 240", 1))
        .unwrap();
    let e = rt_config::load(&cell).unwrap_err().to_string();
    assert!(
        e.contains("`camera.calibration`") && e.contains("for 640x480") && e.contains("the configured 320x240 image"),
        "{e}"
    );
    let he_truth = std::fs::read_to_string(views.join("hand_eye_truth.toml")).unwrap();
    let (tt, tr) = (array(&he_truth, "translation_m"), array(&he_truth, "theta_u_deg"));
    for (method, camera_file) in [("tsai", &cam), ("park", &yaml), ("daniilidis", &cam)] {
        let he = d.join(format!("he-{method}.toml"));
        let o = ravs(&[
            "calibrate",
            "hand-eye",
            "--poses",
            views.join("poses.csv").to_str().unwrap(),
            "--images",
            views.to_str().unwrap(),
            "--camera",
            camera_file.to_str().unwrap(),
            "--method",
            method,
            "--out",
            he.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{method}: {:?}", text(&o));
        let got = std::fs::read_to_string(&he).unwrap();
        let (t, r) = (array(&got, "translation_m"), array(&got, "theta_u_deg"));
        let dt = ((t[0] - tt[0]).powi(2) + (t[1] - tt[1]).powi(2) + (t[2] - tt[2]).powi(2)).sqrt();
        let a =
            nalgebra::UnitQuaternion::from_scaled_axis(nalgebra::Vector3::new(r[0], r[1], r[2]).map(f64::to_radians));
        let b = nalgebra::UnitQuaternion::from_scaled_axis(
            nalgebra::Vector3::new(tr[0], tr[1], tr[2]).map(f64::to_radians),
        );
        assert!(dt < 0.002 && a.angle_to(&b).to_degrees() < 0.2, "{method}: {dt} m, {}°", a.angle_to(&b).to_degrees());
    }
}

#[test]
fn unusable_views_are_listed_and_too_few_refused() {
    let d = scratch("calibrate-bad");
    let views = d.join("views");
    assert!(ravs(&["calibrate", "render", "--out", views.to_str().unwrap(), "--views", "3"]).status.success());
    std::fs::write(views.join("view_02.png"), b"not a png").unwrap();
    image::save_buffer(views.join("view_04.png"), &vec![128u8; 640 * 480], 640, 480, image::ExtendedColorType::L8)
        .unwrap();
    let o = ravs(&[
        "calibrate",
        "camera",
        "--images",
        views.to_str().unwrap(),
        "--out",
        d.join("c.toml").to_str().unwrap(),
    ]);
    let (_, err) = text(&o);
    assert!(!o.status.success());
    assert!(err.contains("skipped view_02.png: unreadable image"), "{err}");
    assert!(err.contains("skipped view_04.png: board not found: 0 chessboard corners found"), "{err}");
    assert!(err.contains("2 usable views of 4 (need at least 3"), "{err}");
    // One pose too many for the images.
    let o = ravs(&[
        "calibrate",
        "hand-eye",
        "--poses",
        views.join("poses.csv").to_str().unwrap(),
        "--images",
        d.to_str().unwrap(),
        "--camera",
        views.join("truth.toml").to_str().unwrap(),
        "--out",
        d.join("he.toml").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(text(&o).1.contains("no image files (.png, .jpg, .jpeg"), "{:?}", text(&o));
    std::fs::remove_file(views.join("view_04.png")).unwrap();
    std::fs::remove_file(views.join("view_02.png")).unwrap();
    let o = ravs(&[
        "calibrate",
        "hand-eye",
        "--poses",
        views.join("poses.csv").to_str().unwrap(),
        "--images",
        views.to_str().unwrap(),
        "--camera",
        views.join("truth.toml").to_str().unwrap(),
        "--out",
        d.join("he.toml").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(text(&o).1.contains("3 poses in") && text(&o).1.contains("for 2 images"), "{:?}", text(&o));
}
