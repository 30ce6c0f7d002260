//! Camera and hand-eye calibration against known truth.

use calib::{Board, CalibError, CalibrationOptions, HandEyeMethod, calibrate, hand_eye};
use nalgebra::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector3};
use ravs_tests::Rng;
use servo::PinholeCamera;

fn gauss(rng: &mut Rng) -> f64 {
    // Box-Muller.
    let (u, v) = (rng.unit().max(1e-12), rng.unit());
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// Board poses in the camera frame that keep the whole board in a `w` x `h` image.
#[allow(clippy::too_many_arguments)]
fn views(
    camera: &PinholeCamera,
    board: &Board,
    w: f64,
    h: f64,
    count: usize,
    noise: f64,
    rng: &mut Rng,
    margin: f64,
) -> (Vec<Isometry3<f64>>, Vec<Vec<Point2<f64>>>) {
    let plane = board.corners();
    let centre =
        Vector3::new((board.cols - 1) as f64 * board.square / 2.0, (board.rows - 1) as f64 * board.square / 2.0, 0.0);
    let (mut poses, mut seen) = (Vec::new(), Vec::new());
    while poses.len() < count {
        let tilt = Vector3::new(rng.unit() - 0.5, rng.unit() - 0.5, (rng.unit() - 0.5) * 0.6) * 1.2;
        let rot = UnitQuaternion::from_scaled_axis(tilt);
        let t =
            Vector3::new((rng.unit() - 0.5) * 0.1, (rng.unit() - 0.5) * 0.08, 0.22 + rng.unit() * 0.2) - rot * centre;
        let pose = Isometry3::from_parts(Translation3::from(t), rot);
        let px: Vec<Option<Point2<f64>>> =
            plane.iter().map(|m| camera.project(&(pose * Point3::new(m.x, m.y, 0.0)))).collect();
        if px.iter().all(|p| p.is_some_and(|p| p.x > margin && p.y > margin && p.x < w - margin && p.y < h - margin)) {
            poses.push(pose);
            seen.push(
                px.into_iter().map(|p| p.unwrap() + nalgebra::Vector2::new(gauss(rng), gauss(rng)) * noise).collect(),
            );
        }
    }
    (poses, seen)
}

#[test]
fn zhang_recovers_intrinsics_and_distortion_at_two_sizes() {
    for (w, h, f) in [(640.0, 480.0, 800.0), (2048.0, 1536.0, 2400.0)] {
        let truth = PinholeCamera {
            fx: f,
            fy: f * 1.004,
            cx: w / 2.0 + 3.2,
            cy: h / 2.0 - 2.1,
            skew: 0.0,
            k1: -0.21,
            k2: 0.06,
            p1: 0.0008,
            p2: -0.0005,
            k3: 0.0,
        };
        let board = Board::new(9, 6, 0.025).unwrap();
        let mut rng = Rng(w as u64);
        let noise = 0.1;
        let (_, seen) = views(&truth, &board, w, h, 15, noise, &mut rng, 5.0);
        let c = calibrate(&board, &seen, &CalibrationOptions::default()).unwrap();
        let k = c.camera;
        assert!(
            (k.fx / truth.fx - 1.0).abs() < 0.002 && (k.fy / truth.fy - 1.0).abs() < 0.002,
            "{w}x{h}: fx {} fy {} for {} {}",
            k.fx,
            k.fy,
            truth.fx,
            truth.fy
        );
        assert!(
            (k.cx - truth.cx).abs() < 1.0 && (k.cy - truth.cy).abs() < 1.0,
            "{w}x{h}: principal point ({}, {}) σ {:?} p {} {}",
            k.cx,
            k.cy,
            c.std_dev,
            k.p1,
            k.p2
        );
        assert!((k.k1 - truth.k1).abs() < 0.01, "k1 {}", k.k1);
        // The noise floor: RMS of 2-D noise of σ per axis is σ√2, less what the fit absorbs.
        let floor = noise * 2f64.sqrt();
        assert!((c.rms - floor).abs() < 0.1 * floor + 0.01, "{w}x{h}: RMS {} for a floor of {floor}", c.rms);
        assert!(c.std_dev[0] > 0.0 && c.std_dev[0] < 0.002 * k.fx, "σ(fx) = {}", c.std_dev[0]);
        assert_eq!(c.std_dev[8], 0.0, "k3 is fixed by default");
        assert_eq!((k.skew, c.std_dev[9]), (0.0, 0.0), "skew is fixed by default");
        assert!(c.outliers.is_empty(), "{:?}", c.view_rms);
    }
}

#[test]
fn skew_is_estimated_when_asked_and_fixed_at_zero_otherwise() {
    let (w, h, f) = (640.0, 480.0, 800.0);
    let truth = PinholeCamera {
        fx: f,
        fy: f * 1.004,
        cx: w / 2.0 + 3.2,
        cy: h / 2.0 - 2.1,
        skew: 4.0,
        k1: -0.21,
        k2: 0.06,
        p1: 0.0008,
        p2: -0.0005,
        k3: 0.0,
    };
    let board = Board::new(9, 6, 0.025).unwrap();
    let mut rng = Rng(31);
    let noise = 0.1;
    let (_, seen) = views(&truth, &board, w, h, 15, noise, &mut rng, 5.0);
    let with = calibrate(&board, &seen, &CalibrationOptions { skew: true, ..CalibrationOptions::default() }).unwrap();
    let k = with.camera;
    assert!(
        (k.skew - truth.skew).abs() < 3.0 * with.std_dev[9] + 0.05 && with.std_dev[9] > 0.0 && with.std_dev[9] < 0.5,
        "skew {} ± {}",
        k.skew,
        with.std_dev[9]
    );
    assert!(
        (k.fx / truth.fx - 1.0).abs() < 0.002 && (k.cx - truth.cx).abs() < 1.0 && (k.cy - truth.cy).abs() < 1.0,
        "{k:?}"
    );
    let floor = noise * 2f64.sqrt();
    assert!((with.rms - floor).abs() < 0.1 * floor + 0.01, "RMS {} for a floor of {floor}", with.rms);
    // Without the term the fit cannot absorb the shear: zero skew, a larger error.
    let without = calibrate(&board, &seen, &CalibrationOptions::default()).unwrap();
    eprintln!(
        "skew {:.3} ± {:.3} (truth {}), RMS {:.4} with, {:.4} without",
        k.skew, with.std_dev[9], truth.skew, with.rms, without.rms
    );
    assert_eq!(without.camera.skew, 0.0);
    assert!(without.rms > with.rms * 1.3, "RMS {} without skew, {} with", without.rms, with.rms);
}

#[test]
fn a_bad_view_is_flagged_and_bad_input_refused() {
    let truth = PinholeCamera::ideal(800.0, 800.0, 320.0, 240.0).unwrap();
    let board = Board::new(9, 6, 0.025).unwrap();
    let mut rng = Rng(9);
    let (_, mut seen) = views(&truth, &board, 640.0, 480.0, 12, 0.1, &mut rng, 5.0);
    for p in seen[4].iter_mut() {
        *p += nalgebra::Vector2::new(gauss(&mut rng), gauss(&mut rng)) * 3.0;
    }
    let c = calibrate(&board, &seen, &CalibrationOptions::default()).unwrap();
    assert_eq!(c.outliers, vec![4], "{:?}", c.view_rms);
    assert!(matches!(
        calibrate(&board, &seen[..2], &CalibrationOptions::default()),
        Err(CalibError::TooFew { got: 2, need: 3, .. })
    ));
    let mut short = seen.clone();
    short[1].pop();
    let e = calibrate(&board, &short, &CalibrationOptions::default()).unwrap_err().to_string();
    assert!(e.contains("view 2 has 53 corners, the 9x6 board 54"), "{e}");
    assert!(Board::new(2, 6, 0.02).is_err() && Board::new(9, 6, 0.0).is_err());
    // The board-plane refinement refuses pixels that do not fill the view's size.
    let pixels = vec![0u8; 640 * 480];
    let mut plane_views: Vec<calib::plane::View<'_>> =
        seen.iter().map(|c| calib::plane::View { pixels: &pixels, width: 640, height: 480, corners: c }).collect();
    plane_views[2].pixels = &pixels[..1000];
    let e = calib::calibrate_in_board_plane(&board, &plane_views, &CalibrationOptions::default(), 1)
        .unwrap_err()
        .to_string();
    assert!(e.contains("view 3: 1000 pixels for 640x480"), "{e}");
    let e = calib::board_poses_in_board_plane(&truth, &board, &plane_views, 1).unwrap_err().to_string();
    assert!(e.contains("view 3: 1000 pixels for 640x480"), "{e}");
}

fn perturb(p: &Isometry3<f64>, deg: f64, m: f64, rng: &mut Rng) -> Isometry3<f64> {
    let r = UnitQuaternion::from_scaled_axis(Vector3::new(gauss(rng), gauss(rng), gauss(rng)) * deg.to_radians());
    let t = Translation3::from(Vector3::new(gauss(rng), gauss(rng), gauss(rng)) * m);
    // In the pose's own frame, so a rotation error does not also move the origin.
    p * Isometry3::from_parts(t, r)
}

#[test]
fn hand_eye_methods_recover_the_camera_on_the_flange_under_pose_noise() {
    let x = Isometry3::new(Vector3::new(0.03, -0.02, 0.1), Vector3::new(0.1, -0.2, 0.3));
    let board_in_base = Isometry3::new(Vector3::new(1.2, 0.1, 0.0), Vector3::new(3.1, 0.0, 0.2));
    let mut rng = Rng(4);
    let (mut flange, mut board) = (Vec::new(), Vec::new());
    for _ in 0..20 {
        let f = Isometry3::new(
            Vector3::new(1.2 + (rng.unit() - 0.5) * 0.3, 0.1 + (rng.unit() - 0.5) * 0.3, 0.6 + rng.unit() * 0.2),
            Vector3::new(3.1 + (rng.unit() - 0.5) * 1.2, (rng.unit() - 0.5) * 1.2, (rng.unit() - 0.5) * 1.6),
        );
        let c_t_b = (f * x).inverse() * board_in_base;
        // The robot's poses carry 0.1° and 1 mm of noise (per axis); the board poses are as
        // the camera calibration gives them.
        flange.push(perturb(&f, 0.1, 0.001, &mut rng));
        board.push(c_t_b);
    }
    for method in [HandEyeMethod::Tsai, HandEyeMethod::Park, HandEyeMethod::Daniilidis] {
        let r = hand_eye(&flange, &board, method).unwrap();
        let e = r.transform.inverse() * x;
        assert!(
            e.rotation.angle().to_degrees() < 0.2,
            "{method:?}: rotation off by {}°",
            e.rotation.angle().to_degrees()
        );
        assert!(
            (r.transform.translation.vector - x.translation.vector).norm() < 0.002,
            "{method:?}: translation off by {} m",
            (r.transform.translation.vector - x.translation.vector).norm()
        );
        assert!(r.rotation_residual_deg < 1.0 && r.translation_residual_m < 0.01);
    }
}

#[test]
fn degenerate_hand_eye_inputs_are_reported() {
    let x = Isometry3::new(Vector3::new(0.03, -0.02, 0.1), Vector3::new(0.1, -0.2, 0.3));
    let board_in_base = Isometry3::new(Vector3::new(1.0, 0.0, 0.0), Vector3::zeros());
    // The flange only turns about its z axis.
    let flange: Vec<Isometry3<f64>> = (0..6)
        .map(|i| Isometry3::new(Vector3::new(0.8, 0.0, 0.5 + 0.01 * i as f64), Vector3::new(0.0, 0.0, 0.3 * i as f64)))
        .collect();
    let board: Vec<Isometry3<f64>> = flange.iter().map(|f| (f * x).inverse() * board_in_base).collect();
    let e = hand_eye(&flange, &board, HandEyeMethod::Tsai).unwrap_err().to_string();
    assert!(e.contains("about one axis only"), "{e}");
    assert!(matches!(
        hand_eye(&flange[..2], &board[..2], HandEyeMethod::Park),
        Err(CalibError::TooFew { got: 2, need: 3, .. })
    ));
    assert!(
        hand_eye(&flange, &board[..5], HandEyeMethod::Park)
            .unwrap_err()
            .to_string()
            .contains("6 flange poses for 5 board poses")
    );
}

#[test]
fn rendered_views_are_detected_and_calibrate_to_the_truth() {
    use calib::synthetic::render_view;
    use scene::Lighting;
    for (w, h, f) in [(640usize, 480usize, 800.0), (2048, 1536, 2400.0)] {
        let truth = PinholeCamera {
            fx: f,
            fy: f * 1.004,
            cx: w as f64 / 2.0 + 3.2,
            cy: h as f64 / 2.0 - 2.1,
            skew: 0.0,
            k1: -0.21,
            k2: 0.06,
            p1: 0.0008,
            p2: -0.0005,
            k3: 0.0,
        };
        let board = Board::new(9, 6, 0.025).unwrap();
        let mut rng = Rng(w as u64 + 1);
        let (poses, exact) = views(&truth, &board, w as f64, h as f64, 15, 0.0, &mut rng, 30.0);
        let (mut detected, mut images) = (Vec::new(), Vec::new());
        for (k, pose) in poses.iter().enumerate() {
            let lighting = Lighting { gradient: 0.3, noise_sigma: 2.0, seed: k as u64, ..Lighting::default() };
            let img = render_view(truth, w, h, &board, pose, lighting, 0.8).unwrap();
            let corners =
                calib::find_chessboard(&img, w, h, &board).unwrap_or_else(|e| panic!("{w}x{h} view {k}: {e}"));
            let worst = corners.iter().zip(&exact[k]).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
            assert!(worst < 0.5, "{w}x{h} view {k}: a corner {worst:.2} px from the truth (wrong order?)");
            detected.push(corners);
            images.push(img);
        }
        let c = calibrate(&board, &detected, &CalibrationOptions::default()).unwrap();
        let k = c.camera;
        assert!(
            (k.fx / truth.fx - 1.0).abs() < 0.002 && (k.fy / truth.fy - 1.0).abs() < 0.002,
            "{w}x{h}: fx {} fy {}",
            k.fx,
            k.fy
        );
        assert!((k.cx - truth.cx).abs() < 1.0 && (k.cy - truth.cy).abs() < 1.0, "{w}x{h}: ({}, {})", k.cx, k.cy);
        eprintln!("{w}x{h}: rms {:.3} px, fx {:.2} fy {:.2} cx {:.2} cy {:.2}", c.rms, k.fx, k.fy, k.cx, k.cy);
        // Re-found in the board plane, the corners come closer to the truth, and so does the
        // calibration.
        let plane_views: Vec<calib::plane::View<'_>> = images
            .iter()
            .zip(&detected)
            .map(|(img, c)| calib::plane::View { pixels: img, width: w, height: h, corners: c })
            .collect();
        let (refined, corners) =
            calib::calibrate_in_board_plane(&board, &plane_views, &CalibrationOptions::default(), 2).unwrap();
        let mean_error = |views: &[Vec<Point2<f64>>]| {
            let d: Vec<f64> =
                views.iter().zip(&exact).flat_map(|(v, e)| v.iter().zip(e).map(|(a, b)| (a - b).norm())).collect();
            d.iter().sum::<f64>() / d.len() as f64
        };
        let (before, after) = (mean_error(&detected), mean_error(&corners));
        assert!(after < 0.9 * before, "{w}x{h}: corners {before:.4} px from the truth detected, {after:.4} re-found");
        let r = refined.camera;
        // Worse by half again, beyond 0.05 px: a first estimate that lands within hundredths
        // of a pixel of the truth by luck leaves no room to be "no worse" in ratio alone.
        let worse = |a: f64, b: f64| a.abs() > b.abs() * 1.5 + 0.05;
        assert!(
            !worse(r.fx - truth.fx, k.fx - truth.fx)
                && !worse(r.cx - truth.cx, k.cx - truth.cx)
                && !worse(r.cy - truth.cy, k.cy - truth.cy),
            "{w}x{h}: refined {r:?} against {k:?}"
        );
        eprintln!(
            "{w}x{h}: corners {before:.4} -> {after:.4} px from the truth; rms {:.3} px, fx {:.2} fy {:.2} cx {:.2} cy {:.2}",
            refined.rms, r.fx, r.fy, r.cx, r.cy
        );
    }
}

#[test]
fn views_without_the_whole_board_are_refused_with_the_reason() {
    use calib::synthetic::render_view;
    use scene::Lighting;
    let camera = PinholeCamera::ideal(800.0, 800.0, 319.5, 239.5).unwrap();
    let board = Board::new(9, 6, 0.025).unwrap();
    // The board half out of the image on the right.
    let pose = Isometry3::translation(0.12, -0.06, 0.35);
    let img = render_view(camera, 640, 480, &board, &pose, Lighting::default(), 0.8).unwrap();
    let e = calib::find_chessboard(&img, 640, 480, &board).unwrap_err().to_string();
    assert!(e.starts_with("board not found: ") && e.contains("the 9x6 board has 54"), "{e}");
    // A plain image.
    let e = calib::find_chessboard(&vec![128u8; 640 * 480], 640, 480, &board).unwrap_err().to_string();
    assert!(e.contains("0 chessboard corners found"), "{e}");
}

#[test]
fn camera_files_round_trip_through_toml_and_opencv_yaml() {
    use calib::CameraFile;
    let camera = PinholeCamera {
        fx: 801.5,
        fy: 799.25,
        cx: 321.0,
        cy: 239.75,
        skew: 0.75,
        k1: -0.2,
        k2: 0.05,
        p1: 0.001,
        p2: -0.0002,
        k3: 0.01,
    };
    let f = CameraFile::new(&camera, 640, 480);
    assert_eq!(CameraFile::from_toml(&f.to_toml(), "c.toml").unwrap(), f);
    let yaml = f.to_opencv_yaml();
    assert_eq!(CameraFile::from_opencv_yaml(&yaml, "c.yaml").unwrap().camera().unwrap(), camera);
    // OpenCV writes its data over several lines and sometimes only four coefficients.
    let opencv = "%YAML:1.0\n---\nimage_width: 1280\nimage_height: 720\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 9.1e+02, 0., 6.4e+02, 0.,\n       9.2e+02, 3.6e+02, 0., 0., 1. ]\ndistortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 4\n   dt: d\n   data: [ -0.1, 0.02, 0., 0. ]\n";
    let c = CameraFile::from_opencv_yaml(opencv, "cv.yaml").unwrap();
    assert_eq!((c.width, c.height, c.intrinsics.fx, c.intrinsics.cy, c.intrinsics.k3), (1280, 720, 910.0, 360.0, 0.0));
    let err = |t: &str| CameraFile::from_opencv_yaml(t, "cv.yaml").unwrap_err().to_string();
    assert!(
        err(&opencv.replace("data: [ -0.1, 0.02, 0., 0. ]", "data: [ -0.1, 0.02 ]"))
            .contains("cv.yaml: distortion_coefficients has 2 values")
    );
    assert_eq!(
        CameraFile::from_opencv_yaml(&opencv.replace("9.1e+02, 0.,", "9.1e+02, 0.5,"), "cv.yaml")
            .unwrap()
            .intrinsics
            .skew,
        0.5
    );
    assert!(
        err(&opencv.replace("0., 0., 1. ]", "0., 0.1, 1. ]")).contains("camera_matrix's last row is [0.0, 0.1, 1.0]")
    );
    assert!(err(&opencv.replace("image_width: 1280\n", "")).contains("no `image_width`"));
    assert!(
        CameraFile::from_toml(
            "width = 640\nheight = 480\n[intrinsics]\nfx = -1.0\nfy = 1.0\ncx = 1.0\ncy = 1.0\n",
            "c.toml"
        )
        .unwrap_err()
        .to_string()
        .contains("c.toml")
    );
}

#[test]
fn the_remap_straightens_what_distortion_bends() {
    use calib::synthetic::render_view;
    use scene::Lighting;
    let distorted = PinholeCamera { k1: -0.3, k2: 0.1, ..PinholeCamera::ideal(800.0, 800.0, 319.5, 239.5).unwrap() };
    let ideal = PinholeCamera { k1: 0.0, k2: 0.0, ..distorted };
    let board = Board::new(9, 6, 0.03).unwrap();
    let pose = Isometry3::from_parts(
        Translation3::new(-0.12, -0.075, 0.42),
        UnitQuaternion::from_scaled_axis(Vector3::new(0.1, -0.1, 0.05)),
    );
    let seen = render_view(distorted, 640, 480, &board, &pose, Lighting::default(), 0.0).unwrap();
    let truth = render_view(ideal, 640, 480, &board, &pose, Lighting::default(), 0.0).unwrap();
    let mut fixed = vec![0u8; 640 * 480];
    calib::Remap::new(&distorted, 640, 480).apply(&seen, &mut fixed, 0);
    // Corners found in the undistorted image are where the ideal camera puts them.
    let a = calib::find_chessboard(&fixed, 640, 480, &board).unwrap();
    let b = calib::find_chessboard(&truth, 640, 480, &board).unwrap();
    let worst = a.iter().zip(&b).map(|(p, q)| (p - q).norm()).fold(0.0, f64::max);
    assert!(worst < 0.3, "undistorted corners {worst:.3} px from the ideal camera's");
    let bent = calib::find_chessboard(&seen, 640, 480, &board).unwrap();
    assert!(
        bent.iter().zip(&b).map(|(p, q)| (p - q).norm()).fold(0.0, f64::max) > 5.0,
        "the test needs real distortion"
    );
}

#[test]
fn the_grid_is_found_among_clutter_and_occluders_around_the_board() {
    use calib::synthetic::render_view;
    use scene::Lighting;
    // A wide view, so the board leaves room around it for clutter.
    let (w, h) = (1280usize, 960usize);
    let camera = PinholeCamera {
        fx: 800.0,
        fy: 800.0,
        cx: 639.5,
        cy: 479.5,
        skew: 0.0,
        k1: -0.1,
        k2: 0.0,
        p1: 0.0,
        p2: 0.0,
        k3: 0.0,
    };
    let board = Board::new(9, 6, 0.025).unwrap();
    let mut rng = Rng(77);
    let (poses, exact) = views(&camera, &board, w as f64, h as f64, 6, 0.0, &mut rng, 60.0);
    let mut found = 0;
    for (k, pose) in poses.iter().enumerate() {
        let lighting = Lighting { gradient: 0.3, noise_sigma: 2.0, seed: 100 + k as u64, ..Lighting::default() };
        let mut img = render_view(camera, w, h, &board, pose, lighting, 0.8).unwrap();
        // The board's extent in the image: the inner corners plus one square all round.
        let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
        for p in &exact[k] {
            (x0, y0, x1, y1) = (x0.min(p.x), y0.min(p.y), x1.max(p.x), y1.max(p.y));
        }
        let square = ((x1 - x0) / 8.0).min((y1 - y0) / 5.0);
        let inside = |x: f64, y: f64| {
            x > x0 - 1.6 * square && x < x1 + 1.6 * square && y > y0 - 1.6 * square && y < y1 + 1.6 * square
        };
        let mut painted = 0usize;
        let mut paint = |x: usize, y: usize, v: u8| {
            if !inside(x as f64, y as f64) {
                img[y * w + x] = v;
                painted += 1;
            }
        };
        // A second, small checker pattern (saddle points that are not the board's), and dark
        // objects cutting into the space around the board from two sides.
        let cell = 24usize;
        let (cx, cy) = if x0 > w as f64 / 2.0 { (10usize, 10usize) } else { (w - 4 * cell - 10, h - 4 * cell - 10) };
        for y in 0..4 * cell {
            for x in 0..4 * cell {
                paint(cx + x, cy + y, if (x / cell + y / cell).is_multiple_of(2) { 20 } else { 230 });
            }
        }
        let mid = ((y0 + y1) / 2.0) as usize;
        for y in mid.saturating_sub(40)..(mid + 40).min(h) {
            for x in 0..w {
                paint(x, y, 15);
            }
        }
        assert!(painted > 4 * cell * 4 * cell, "view {k}: only {painted} pixels of clutter");
        match calib::find_chessboard(&img, w, h, &board) {
            Ok(corners) => {
                let worst = corners.iter().zip(&exact[k]).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
                assert!(
                    worst < 0.5,
                    "view {k}: a corner {worst:.2} px from the truth among the clutter (wrong order?)"
                );
                found += 1;
            }
            Err(e) => eprintln!("view {k}: {e}"),
        }
    }
    assert_eq!(found, poses.len(), "views found among clutter");
}
