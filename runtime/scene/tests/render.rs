//! The renderer against geometry it must reproduce.

use nalgebra::{Isometry3, Point2, Point3, Vector3};
use scene::{Lighting, Renderer, Target};
use servo::PinholeCamera;

fn camera() -> PinholeCamera {
    PinholeCamera::ideal(800.0, 800.0, 319.5, 239.5).unwrap()
}

fn ink_fraction(img: &[u8], t: &Target) -> Vec<f64> {
    img.iter().map(|&v| (t.paper as f64 - v as f64) / (t.paper as f64 - t.ink as f64)).collect()
}

#[test]
fn ink_area_and_centroid_match_the_projection() {
    let target = Target::square(0.1).unwrap();
    let mut r = Renderer::new(camera(), 640, 480, Lighting::default()).unwrap();
    let mut img = vec![0u8; 640 * 480];
    // Fronto-parallel at 0.5 m, shifted: the square spans 160 px, its centre projects to
    // (319.5 + 40.3, 239.5 - 23.1).
    let pose = Isometry3::translation(40.3 / 1600.0, -23.1 / 1600.0, 0.5);
    r.render(&target, &pose, &mut img);
    let f = ink_fraction(&img, &target);
    let area: f64 = f.iter().sum();
    let (mut cx, mut cy) = (0.0, 0.0);
    for (i, a) in f.iter().enumerate() {
        cx += a * (i % 640) as f64;
        cy += a * (i / 640) as f64;
    }
    let side = 0.1 / 0.5 * 800.0;
    // Edge pixels are sampled 16x16 and grey levels rounded: each pixel's coverage is known to 1/180 (= 1/(paper − ink)).
    assert!((area - side * side).abs() < 0.002 * side * side, "ink area {area} vs {}", side * side);
    assert!(
        (cx / area - (319.5 + 40.3)).abs() < 0.04 && (cy / area - (239.5 - 23.1)).abs() < 0.04,
        "centroid ({}, {})",
        cx / area,
        cy / area
    );
}

#[test]
fn detected_corners_of_a_centred_square_average_to_its_projected_centre() {
    // By symmetry the detector's inward bias cancels in the mean: what remains is any
    // disagreement between the renderer's and the detector's pixel conventions.
    let target = Target::square(0.1).unwrap();
    let mut r = Renderer::new(camera(), 640, 480, Lighting::default()).unwrap();
    let mut img = vec![0u8; 640 * 480];
    let pose = Isometry3::translation(40.3 / 1600.0, -23.1 / 1600.0, 0.5);
    r.render(&target, &pose, &mut img);
    let mut d =
        vision::EdgeDetector::new(vision::DetectorParams { sigma: 1.5, ..vision::DetectorParams::default() }, 1)
            .unwrap();
    let f = d.detect(vision::Frame::Grey(vision::GreyView::new(&img, 640, 480, 640).unwrap())).unwrap();
    assert_eq!(f.corners.len(), 4);
    let (mx, my) = f.corners.iter().fold((0.0, 0.0), |(x, y), c| (x + c.x as f64 / 4.0, y + c.y as f64 / 4.0));
    assert!((mx - 359.8).abs() < 0.05 && (my - 216.4).abs() < 0.05, "mean corner ({mx:.3}, {my:.3})");
}

#[test]
fn vision_finds_the_vertices_where_the_camera_projects_them() {
    let target = Target::polygon(vec![
        Point2::new(-0.05, -0.04),
        Point2::new(0.06, -0.05),
        Point2::new(0.05, 0.05),
        Point2::new(-0.04, 0.03),
    ])
    .unwrap();
    let cam = camera();
    let mut r = Renderer::new(cam, 640, 480, Lighting::default()).unwrap();
    let mut img = vec![0u8; 640 * 480];
    let pose = Isometry3::new(Vector3::new(0.01, 0.02, 0.45), Vector3::new(0.2, -0.15, 0.4));
    r.render(&target, &pose, &mut img);
    let mut params = vision::DetectorParams { sigma: 1.0, ..vision::DetectorParams::default() };
    params.corners.window_sigma = 1.5;
    let mut d = vision::EdgeDetector::new(params, 1).unwrap();
    let f = d.detect(vision::Frame::Grey(vision::GreyView::new(&img, 640, 480, 640).unwrap())).unwrap();
    assert_eq!(f.corners.len(), 4, "only the four vertices are corners: {:?}", f.corners);
    for p in target.points() {
        let px = r.project(&pose, &p).unwrap();
        let nearest = f.corners.iter().map(|c| (c.x as f64 - px.x).hypot(c.y as f64 - px.y)).fold(f64::MAX, f64::min);
        // Harris on a blurred corner sits inside it by about 2σ.
        assert!(nearest < 2.5, "vertex at {px} has no corner within 2.5 px ({nearest:.2})");
    }
}

#[test]
fn distortion_bends_straight_edges_as_the_camera_model_says() {
    let cam = PinholeCamera { k1: -0.3, k2: 0.1, ..camera() };
    let target = Target::square(0.3).unwrap();
    let mut r = Renderer::new(cam, 640, 480, Lighting::default()).unwrap();
    let mut img = vec![0u8; 640 * 480];
    let pose = Isometry3::translation(0.0, 0.0, 0.5);
    r.render(&target, &pose, &mut img);
    // Along the top edge (y = −0.15 m), the edge's row in each column is where the model puts it.
    for x in [0.1f64, 0.0, -0.1] {
        let px = cam.project(&(pose * Point3::new(x, -0.15, 0.0))).unwrap();
        let col = px.x.round() as usize;
        // Ink fraction down the column crosses one half at the edge.
        let f: Vec<f64> = (0..480)
            .map(|y| (target.paper as f64 - img[y * 640 + col] as f64) / (target.paper as f64 - target.ink as f64))
            .collect();
        let y = (1..480).find(|&y| f[y - 1] < 0.5 && f[y] >= 0.5).unwrap();
        let edge = y as f64 - 1.0 + (0.5 - f[y - 1]) / (f[y] - f[y - 1]) + 0.5 - 0.5;
        assert!((edge - px.y).abs() < 0.6, "edge at column {col}: row {edge:.2}, model {:.2}", px.y);
    }
}

#[test]
fn noise_is_seeded_independent_of_threads_and_of_the_requested_spread() {
    let target = Target::square(0.1).unwrap();
    let lighting = Lighting { noise_sigma: 2.0, seed: 7, ..Lighting::default() };
    let pose = Isometry3::translation(0.0, 0.0, 0.5);
    let render = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let mut r = Renderer::new(camera(), 320, 240, lighting).unwrap();
            let mut a = vec![0u8; 320 * 240];
            let mut b = a.clone();
            r.render(&target, &pose, &mut a);
            r.render(&target, &pose, &mut b);
            (a, b)
        })
    };
    let (a1, b1) = render(1);
    let (a2, b2) = render(2);
    assert_eq!(a1, a2, "same seed, same image, whatever the thread count");
    assert_eq!(b1, b2);
    assert_ne!(a1, b1, "each frame has fresh noise");
    // Paper corners of the image (far from the square): noise around the paper level.
    let paper: Vec<f64> =
        (0..40).flat_map(|y| (0..40).map(move |x| (y, x))).map(|(y, x)| a1[y * 320 + x] as f64).collect();
    let mean = paper.iter().sum::<f64>() / paper.len() as f64;
    let sd = (paper.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (paper.len() - 1) as f64).sqrt();
    assert!((mean - target.paper as f64).abs() < 0.2, "mean {mean}");
    assert!((sd - 2.0).abs() < 0.15, "standard deviation {sd}");
}

#[test]
fn rays_that_miss_the_plane_see_the_sky() {
    let target = Target::square(0.1).unwrap();
    let lighting = Lighting { sky: 77, ..Lighting::default() };
    let mut r = Renderer::new(PinholeCamera::ideal(800.0, 800.0, 31.5, 23.5).unwrap(), 64, 48, lighting).unwrap();
    let mut img = vec![0u8; 64 * 48];
    // The plane turned edge-on and behind: nothing of it in view.
    r.render(&target, &Isometry3::new(Vector3::new(0.0, 0.0, -0.5), Vector3::zeros()), &mut img);
    assert!(img.iter().all(|&v| v == 77));
    // Tilted 89.5° about x: the horizon (0.5° off the axis, inside the ±1.7° of view) crosses the image, sky above it, plane below.
    r.render(
        &target,
        &Isometry3::new(Vector3::new(0.0, 0.0, 0.5), Vector3::new(89.5f64.to_radians(), 0.0, 0.0)),
        &mut img,
    );
    // Below the horizon row (23.5 + 800 · cot 89.5° ≈ 30.5) the rays point away from the plane.
    assert!(img[..30 * 64].iter().all(|&v| v != 77) && img[31 * 64..].iter().all(|&v| v == 77));
}

#[test]
fn bad_targets_and_renderers_are_refused_with_the_reason() {
    let err = |r: Result<Target, scene::SceneError>| r.unwrap_err().to_string();
    assert!(err(Target::polygon(vec![Point2::new(0.0, 0.0), Point2::new(1.0, 0.0)])).contains("at least 3 vertices"));
    assert!(
        err(Target::polygon(vec![Point2::new(0.0, 0.0), Point2::new(1.0, 0.0), Point2::new(2.0, 0.0)]))
            .contains("non-zero area")
    );
    assert!(
        err(Target::polygon(vec![
            Point2::new(0.0, 0.0),
            Point2::new(1.0, 0.0),
            Point2::new(1.0, 0.0),
            Point2::new(0.0, 1.0)
        ]))
        .contains("distinct vertices")
    );
    assert!(
        err(Target::polygon(vec![Point2::new(f64::NAN, 0.0), Point2::new(1.0, 0.0), Point2::new(0.0, 1.0)]))
            .contains("finite")
    );
    assert!(err(Target::square(-1.0)).contains("`side` = -1"));
    let bad = |w, h, l| Renderer::new(camera(), w, h, l).err().unwrap().to_string();
    assert!(bad(0, 10, Lighting::default()).contains("0x10"));
    assert!(bad(10, 10, Lighting { noise_sigma: -1.0, ..Lighting::default() }).contains("noise_sigma"));
    assert!(bad(10, 10, Lighting { gradient: 3.0, ..Lighting::default() }).contains("gradient"));
}

#[test]
fn the_fast_render_is_the_exact_one_where_it_applies_and_falls_back_where_not() {
    let square = Target::square(0.1).unwrap();
    // Several polygons, one non-convex, one a hole in another, one thinner than a pixel.
    let many = Target::new(vec![
        vec![Point2::new(-0.06, -0.05), Point2::new(0.05, -0.04), Point2::new(0.0, 0.0), Point2::new(0.04, 0.05)],
        vec![Point2::new(-0.03, -0.03), Point2::new(0.0, -0.03), Point2::new(-0.02, 0.0)],
        vec![Point2::new(0.06, -0.05), Point2::new(0.0605, -0.05), Point2::new(0.0603, 0.05)],
    ])
    .unwrap();
    let mut cam = camera();
    cam.k1 = -0.2;
    cam.k2 = 0.05;
    let lighting = Lighting { gradient: 0.3, ..Lighting::default() };
    let mut exact = Renderer::new(cam, 640, 480, lighting).unwrap();
    let mut fast = Renderer::new(cam, 640, 480, lighting).unwrap();
    let (mut a, mut b) = (vec![0u8; 640 * 480], vec![0u8; 640 * 480]);
    let poses = [
        Isometry3::translation(0.0, 0.0, 0.5),
        Isometry3::new(Vector3::new(0.05, -0.03, 0.45), Vector3::new(0.2, -0.3, 0.5)),
        // Partly outside the image: the bounds are clamped.
        Isometry3::new(Vector3::new(0.19, 0.1, 0.4), Vector3::new(0.0, 0.1, 1.0)),
        // Near, so the distortion bends the edges over many chords.
        Isometry3::new(Vector3::new(0.0, 0.01, 0.15), Vector3::new(0.1, 0.0, 0.3)),
    ];
    for target in [&square, &many] {
        for pose in poses {
            exact.render(target, &pose, &mut a);
            assert!(fast.render_fast(target, &pose, &mut b), "fast path for {pose}");
            // Without noise the two agree to the byte: the same corners, the same coverage.
            let differ = a.iter().zip(&b).filter(|(x, y)| x != y).count();
            assert_eq!(differ, 0, "{differ} pixels differ at {pose}");
        }
    }
    let target = square;
    // Tilted until the plane's horizon is in view: the exact path renders it (with its sky).
    let tilted = Isometry3::new(Vector3::new(0.0, 0.0, 0.5), Vector3::new(1.45, 0.0, 0.0));
    exact.render(&target, &tilted, &mut a);
    assert!(!fast.render_fast(&target, &tilted, &mut b));
    assert_eq!(a, b);
}

#[test]
fn the_fast_render_has_the_noise_asked_for_and_it_changes_from_frame_to_frame() {
    let target = Target::square(0.1).unwrap();
    let lighting = Lighting { noise_sigma: 2.0, ..Lighting::default() };
    let mut fast = Renderer::new(camera(), 320, 240, lighting).unwrap();
    let pose = Isometry3::translation(0.0, 0.0, 1.0);
    let mut frames = Vec::new();
    for _ in 0..6 {
        let mut img = vec![0u8; 320 * 240];
        assert!(fast.render_fast(&target, &pose, &mut img));
        frames.push(img);
    }
    // Paper far from the target: its grey level is the paper's, with σ 2 of noise.
    let paper: Vec<f64> = frames[0][..320 * 40].iter().map(|&v| v as f64 - target.paper as f64).collect();
    let mean = paper.iter().sum::<f64>() / paper.len() as f64;
    let sd = (paper.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / paper.len() as f64).sqrt();
    assert!(mean.abs() < 0.1 && (sd - 2.0).abs() < 0.15, "mean {mean}, σ {sd}");
    // No two frames alike, and the target's pixels stay where the exact render puts them.
    for i in 1..frames.len() {
        assert_ne!(frames[i], frames[i - 1], "frame {i} repeats the one before");
    }
    let mut exact = Renderer::new(camera(), 320, 240, Lighting::default()).unwrap();
    let mut clean = vec![0u8; 320 * 240];
    exact.render(&target, &pose, &mut clean);
    let diff = frames[0].iter().zip(&clean).map(|(&a, &b)| (a as i32 - b as i32).abs()).max().unwrap();
    assert!(diff <= 10, "at most 5σ from the clean render, found {diff}");
}
