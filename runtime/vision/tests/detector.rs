//! The whole detector: determinism across threads and layouts, chains, corners, bad input.

use ravs_tests::{Rng, render, scene};
use vision::colour::lab;
use vision::harris::CornerResponse;
use vision::metrics::edge_measures;
use vision::{Colour, DetectorParams, EdgeDetector, Frame, GreyView, OtsuScale, RgbView, ThresholdMode, VisionError};

fn run(
    params: DetectorParams,
    threads: usize,
    frame: Frame<'_>,
) -> (Vec<u8>, Vec<vision::EdgePoint>, Vec<vision::Chain>, Vec<vision::Corner>) {
    let mut d = EdgeDetector::new(params, threads).unwrap();
    let f = d.detect(frame).unwrap();
    (f.edges.as_slice().to_vec(), f.points.to_vec(), f.chains.to_vec(), f.corners.to_vec())
}

#[test]
fn results_do_not_depend_on_thread_count() {
    let (w, h) = (301, 211);
    let img = scene(w, h, 1);
    let v = GreyView::new(&img, w, h, w).unwrap();
    let one = run(DetectorParams::default(), 1, Frame::Grey(v));
    assert!(one.0.iter().filter(|&&e| e != 0).count() > 500);
    assert!(one.3.len() >= 8);
    for threads in [2, 3, 7] {
        assert_eq!(run(DetectorParams::default(), threads, Frame::Grey(v)), one, "{threads} threads");
    }
}

#[test]
fn a_detector_reused_over_changing_frames_gives_each_frame_its_own_result() {
    // Sparse edges (the next frame clears them pixel by pixel) and dense ones (cleared whole),
    // moved, gone, and the frame's size changed.
    let rect = |x0: f64, y0: f64| move |x: f64, y: f64| (x0..x0 + 60.0).contains(&x) && (y0..y0 + 40.0).contains(&y);
    let diamond = |x: f64, y: f64| (x - 150.0).abs() + (y - 100.0).abs() < 40.0;
    let frames: Vec<(usize, usize, Vec<u8>)> = vec![
        (320, 240, render(320, 240, 200.0, 60.0, rect(30.0, 40.0))),
        (320, 240, render(320, 240, 200.0, 60.0, rect(180.0, 150.0))),
        (320, 240, scene(320, 240, 3)),
        (320, 240, render(320, 240, 190.0, 50.0, diamond)),
        (320, 240, vec![128; 320 * 240]),
        (320, 240, render(320, 240, 200.0, 60.0, rect(100.0, 90.0))),
        (240, 320, render(240, 320, 200.0, 60.0, rect(20.0, 200.0))),
        (320, 240, render(320, 240, 200.0, 60.0, rect(30.0, 40.0))),
    ];
    // Dropping small components uses the list's queue as scratch: the detector forgets the
    // list, and the frame after clears the whole map.
    for params in [DetectorParams::default(), DetectorParams { min_component: 20, ..Default::default() }] {
        let mut reused = EdgeDetector::new(params, 2).unwrap();
        for (i, (w, h, img)) in frames.iter().enumerate() {
            let v = GreyView::new(img, *w, *h, *w).unwrap();
            let f = reused.detect(Frame::Grey(v)).unwrap();
            let got = (f.edges.as_slice().to_vec(), f.points.to_vec(), f.chains.to_vec(), f.corners.to_vec());
            let want = run(params, 2, Frame::Grey(v));
            assert!(i == 4 || want.1.len() > 100, "frame {i}: {} edge points", want.1.len());
            assert_eq!(got, want, "frame {i}, min_component {}", params.min_component);
        }
    }
}

#[test]
fn a_clean_disc_has_its_whole_rim_as_one_closed_chain() {
    // Noiseless, so every maximum on the rim has nearly one magnitude: too few for three
    // classes, yet all edges. A step of one grey level stays below the floor.
    for (radius, fg, bg, threads) in [(30.0, 190.0, 50.0, 1), (60.0, 190.0, 50.0, 2), (30.0, 120.0, 100.0, 2)] {
        let disc = |x: f64, y: f64| (x - 150.0).powi(2) + (y - 120.0).powi(2) < radius * radius;
        let img = render(320, 240, fg, bg, disc);
        let (edges, points, chains, _) =
            run(DetectorParams::default(), threads, Frame::Grey(GreyView::new(&img, 320, 240, 320).unwrap()));
        let n = edges.iter().filter(|&&e| e != 0).count();
        // A thin 8-connected digital circle has about 4·sqrt(2)·r pixels, a 4-connected one 8·r.
        assert!(n as f64 > 5.5 * radius && (n as f64) < 8.5 * radius, "radius {radius}, {fg}/{bg}: {n} edge pixels");
        assert_eq!(chains.len(), 1, "radius {radius}, {fg}/{bg}");
        assert!(chains[0].closed && chains[0].len as usize == n);
        assert!(
            points.iter().all(|p| ((p.x as f64 + 0.5 - 150.0).hypot(p.y as f64 + 0.5 - 120.0) - radius).abs() < 1.0)
        );
    }
    let faint = render(320, 240, 101.0, 100.0, |x, _| x > 160.0);
    let (edges, ..) = run(DetectorParams::default(), 2, Frame::Grey(GreyView::new(&faint, 320, 240, 320).unwrap()));
    assert!(edges.iter().all(|&e| e == 0), "a step of one grey level");
}

#[test]
fn stride_and_colour_as_grey_give_the_grey_result() {
    let (w, h) = (97, 64);
    let img = scene(w, h, 2);
    let grey = DetectorParams { colour: Colour::Grey, ..Default::default() };
    let want = run(grey, 2, Frame::Grey(GreyView::new(&img, w, h, w).unwrap()));
    let stride = w + 13;
    let mut padded = vec![7u8; stride * h];
    for y in 0..h {
        padded[y * stride..y * stride + w].copy_from_slice(&img[y * w..(y + 1) * w]);
    }
    assert_eq!(run(grey, 2, Frame::Grey(GreyView::new(&padded, w, h, stride).unwrap())), want);
    let rgb: Vec<u8> = img.iter().flat_map(|&v| [v, v, v]).collect();
    // An RGB frame's grey is the lightness of its luma: where R = G = B, of the level itself.
    let lightness: Vec<u8> = img.iter().map(|&v| lab([v; 3])[0]).collect();
    let want_lightness = run(grey, 2, Frame::Grey(GreyView::new(&lightness, w, h, w).unwrap()));
    assert_ne!(want_lightness, want, "lightness moves some edges of this scene");
    assert_eq!(run(grey, 2, Frame::Rgb(RgbView::new(&rgb, w, h, 3 * w).unwrap())), want_lightness);
    // Di Zenzo's gradient of R = G = B is the grey gradient up to rounding.
    let frame = Frame::Rgb(RgbView::new(&rgb, w, h, 3 * w).unwrap());
    let colour = run(DetectorParams { colour: Colour::Rgb, ..Default::default() }, 2, frame);
    let agree = |a: &[u8], b: &[u8]| a.iter().zip(b).filter(|(a, b)| a == b).count() as f64 / a.len() as f64;
    assert!(agree(&colour.0, &want.0) >= 0.995, "rgb: {} of the pixels agree", agree(&colour.0, &want.0));
}

/// The strongest suppressed magnitude of an RGB frame of two colours side by side.
fn step_magnitude(a: [u8; 3], b: [u8; 3], colour: Colour) -> u16 {
    let (w, h) = (64, 48);
    let rgb: Vec<u8> = (0..w * h).flat_map(|i| if i % w < w / 2 { a } else { b }).collect();
    let mut det = EdgeDetector::new(DetectorParams { colour, ..Default::default() }, 1).unwrap();
    let f = det.detect(Frame::Rgb(RgbView::new(&rgb, w, h, 3 * w).unwrap())).unwrap();
    *f.suppressed.unwrap().as_slice().iter().max().unwrap()
}

#[test]
fn lab_of_a_grey_image_is_the_grey_result_of_its_lightness() {
    let (w, h) = (97, 64);
    let img = scene(w, h, 2);
    let rgb: Vec<u8> = img.iter().flat_map(|&v| [v, v, v]).collect();
    // Fixed thresholds, so that a wrong weight or divisor (a scaled magnitude) shows.
    let fixed = ThresholdMode::Fixed { low: 20.0, high: 50.0 };
    let lightness: Vec<u8> = img.iter().map(|&v| lab([v; 3])[0]).collect();
    let want = run(
        DetectorParams { colour: Colour::Grey, thresholds: fixed, ..Default::default() },
        2,
        Frame::Grey(GreyView::new(&lightness, w, h, w).unwrap()),
    );
    assert!(want.0.iter().filter(|&&e| e != 0).count() > 100);
    let got = run(
        DetectorParams { thresholds: fixed, ..Default::default() },
        2,
        Frame::Rgb(RgbView::new(&rgb, w, h, 3 * w).unwrap()),
    );
    let same = got.0.iter().zip(&want.0).filter(|(a, b)| a == b).count();
    assert!(same as f64 >= 0.995 * want.0.len() as f64, "{same} of {} pixels agree", want.0.len());
}

#[test]
fn lab_weighs_chroma_and_saturates_beyond_the_grey_range() {
    // L* 47.47 against 47.45, a* 57.7 against -50.9: a boundary in chroma only.
    let (a, b) = ([200u8, 60, 100], [19u8, 131, 0]);
    let m = |chroma| step_magnitude(a, b, Colour::Lab { chroma }) as f64;
    assert!((m(2.0) / m(1.0) - 2.0).abs() < 0.01, "chroma 2 / 1: {:.4}", m(2.0) / m(1.0));
    assert_eq!(m(0.0), 0.0);
    assert_eq!(m(8.0), 23_080.0);
}

#[test]
fn colour_gradient_sees_an_isoluminant_boundary() {
    let (w, h) = (80, 60);
    // Red-purple against green of (almost) the same BT.601 luma: 106.6 and 106.3 grey levels.
    let (a, b) = ([200u8, 60, 100], [20u8, 148, 120]);
    let rgb: Vec<u8> = (0..w * h).flat_map(|i| if i % w < 40 { a } else { b }).collect();
    let frame = Frame::Rgb(RgbView::new(&rgb, w, h, 3 * w).unwrap());
    let fixed = ThresholdMode::Fixed { low: 10.0, high: 30.0 };
    let edges = |colour| {
        run(DetectorParams { colour, thresholds: fixed, ..Default::default() }, 1, frame)
            .0
            .iter()
            .filter(|&&e| e != 0)
            .count()
    };
    for colour in [Colour::Rgb, Colour::Lab { chroma: 1.0 }, Colour::default()] {
        assert!(edges(colour) >= h - 2, "{colour:?}: {} edge pixels", edges(colour));
    }
    assert_eq!(edges(Colour::Grey), 0);
}

#[test]
fn chains_cover_every_edge_pixel_once_in_connected_order() {
    let (w, h) = (200, 150);
    let img = scene(w, h, 3);
    let mut d = EdgeDetector::new(DetectorParams::default(), 2).unwrap();
    let f = d.detect(Frame::Grey(GreyView::new(&img, w, h, w).unwrap())).unwrap();
    let mut seen = vec![0u8; w * h];
    for c in f.chains {
        let pts = f.chain_points(c);
        assert!(!pts.is_empty());
        for pair in pts.windows(2) {
            let (a, b) = (pair[0], pair[1]);
            assert!((a.px as i32 - b.px as i32).abs() <= 1 && (a.py as i32 - b.py as i32).abs() <= 1, "{a:?} -> {b:?}");
        }
        for p in pts {
            seen[p.py as usize * w + p.px as usize] += 1;
            assert!((p.x - p.px as f32).abs() <= 0.5 && (p.y - p.py as f32).abs() <= 0.5);
        }
    }
    for (i, &e) in f.edges.as_slice().iter().enumerate() {
        assert_eq!(seen[i], u8::from(e != 0), "pixel {i}");
    }
    assert!(f.chains.iter().any(|c| c.closed), "the disc gives a closed chain");
}

#[test]
fn sub_pixel_points_lie_on_a_circle() {
    let (w, h, cx, cy, r) = (200, 180, 100.37, 90.81, 40.3);
    // Pixel (i, j) covers [i, i+1) x [j, j+1): its centre is (i + 0.5, j + 0.5).
    let img = render(w, h, 200.0, 50.0, |x, y| (x - cx).powi(2) + (y - cy).powi(2) < r * r);
    let mut d = EdgeDetector::new(DetectorParams { sigma: 1.4, ..Default::default() }, 1).unwrap();
    let f = d.detect(Frame::Grey(GreyView::new(&img, w, h, w).unwrap())).unwrap();
    let err = |x: f32, y: f32| (((x as f64 + 0.5 - cx).powi(2) + (y as f64 + 0.5 - cy).powi(2)).sqrt() - r).abs();
    let n = f.points.len() as f64;
    assert!(n > 200.0);
    let sub: f64 = f.points.iter().map(|p| err(p.x, p.y)).sum::<f64>() / n;
    let pix: f64 = f.points.iter().map(|p| err(p.px as f32, p.py as f32)).sum::<f64>() / n;
    assert!(sub < 0.12, "mean sub-pixel error {sub}");
    assert!(sub < 0.6 * pix, "sub-pixel {sub} vs pixel {pix}");
}

#[test]
fn a_square_has_four_corners_just_inside_it() {
    let (w, h) = (120, 100);
    let (x0, y0, x1, y1) = (30.3, 25.6, 85.8, 70.2);
    let img = render(w, h, 210.0, 40.0, |x, y| x > x0 && x < x1 && y > y0 && y < y1);
    for response in [CornerResponse::Harris { k: 0.04 }, CornerResponse::ShiTomasi] {
        let mut p = DetectorParams { sigma: 2.0, ..Default::default() };
        p.corners.response = response;
        p.corners.quality = 0.1;
        let mut d = EdgeDetector::new(p, 2).unwrap();
        let f = d.detect(Frame::Grey(GreyView::new(&img, w, h, w).unwrap())).unwrap();
        assert_eq!(f.corners.len(), 4, "{response:?}: {:?}", f.corners);
        // An L-corner's response peaks a little inside the shape (the classic Harris bias).
        for (tx, ty) in [(x0, y0), (x1, y0), (x0, y1), (x1, y1)] {
            let c = f.corners.iter().min_by(|a, b| {
                let d = |c: &&vision::Corner| (c.x as f64 + 0.5 - tx).hypot(c.y as f64 + 0.5 - ty);
                d(a).total_cmp(&d(b))
            });
            let c = c.unwrap();
            let (cx, cy) = (c.x as f64 + 0.5, c.y as f64 + 0.5);
            assert!((cx - tx).hypot(cy - ty) < 3.0, "{response:?}: ({tx}, {ty}) found at ({cx:.2}, {cy:.2})");
            assert!(cx > x0 && cx < x1 && cy > y0 && cy < y1, "{response:?}: ({cx:.2}, {cy:.2}) outside");
        }
        assert!(f.corners.windows(2).all(|c| c[0].response >= c[1].response), "strongest first");
    }
}

#[test]
fn chequerboard_saddles_are_found_to_a_tenth_of_a_pixel() {
    let (w, h) = (160, 120);
    let (ox, oy, sq) = (20.37, 15.82, 20.0);
    let img = render(w, h, 220.0, 30.0, |x, y| {
        let (i, j) = (((x - ox) / sq).floor() as i64, ((y - oy) / sq).floor() as i64);
        (i + j).rem_euclid(2) == 0
    });
    // An X-junction has one response peak only when the window is wider than the smoothing;
    // narrower, the peak splits in four around the saddle.
    let mut p = DetectorParams { sigma: 1.4, ..Default::default() };
    p.corners.window_sigma = 3.0;
    p.corners.quality = 0.2;
    let mut d = EdgeDetector::new(p, 2).unwrap();
    let f = d.detect(Frame::Grey(GreyView::new(&img, w, h, w).unwrap())).unwrap();
    let mut worst = 0f64;
    for i in 1..7 {
        for j in 1..5 {
            let (tx, ty) = (ox + i as f64 * sq, oy + j as f64 * sq);
            let best =
                f.corners.iter().map(|c| (c.x as f64 + 0.5 - tx).hypot(c.y as f64 + 0.5 - ty)).fold(f64::MAX, f64::min);
            worst = worst.max(best);
        }
    }
    assert!(worst < 0.15, "worst grid corner off by {worst:.3} px");
    assert_eq!(f.corners.iter().filter(|c| c.x > 30.0 && c.x < 150.0 && c.y > 25.0 && c.y < 105.0).count(), 24);
}

#[test]
fn thresholds_are_ordered_and_respected() {
    let (w, h) = (160, 120);
    let img = scene(w, h, 4);
    for mode in [
        ThresholdMode::Otsu3 { scale: OtsuScale::Log, raise: vision::thresholds::OTSU_RAISE },
        ThresholdMode::Otsu3 { scale: OtsuScale::Linear, raise: 0 },
        ThresholdMode::Otsu3Grey,
        ThresholdMode::Adaptive { non_edge_fraction: 0.8, low_ratio: 0.4 },
        ThresholdMode::Fixed { low: 10.0, high: 30.0 },
    ] {
        let mut d =
            EdgeDetector::new(DetectorParams { thresholds: mode, sigma: 2.0, ..Default::default() }, 2).unwrap();
        let f = d.detect(Frame::Grey(GreyView::new(&img, w, h, w).unwrap())).unwrap();
        let t = f.thresholds;
        assert!(t.low > 0 && t.low <= t.high, "{mode:?}: {t:?}");
        assert!(f.edges.as_slice().iter().any(|&e| e != 0), "{mode:?} finds edges");
        for (&e, &m) in f.edges.as_slice().iter().zip(f.suppressed.unwrap().as_slice()) {
            if e != 0 {
                assert!(m as u32 >= t.low, "{mode:?}: edge below the low threshold");
            }
        }
    }
}

#[test]
fn small_components_are_dropped() {
    let (w, h) = (100, 80);
    let img = scene(w, h, 6);
    let v = GreyView::new(&img, w, h, w).unwrap();
    let p = DetectorParams { sigma: 2.0, ..Default::default() };
    let mut all = EdgeDetector::new(p, 1).unwrap();
    let full = all.detect(Frame::Grey(v)).unwrap().edges.clone();
    let mut filtered = EdgeDetector::new(DetectorParams { min_component: 30, ..p }, 1).unwrap();
    let kept = filtered.detect(Frame::Grey(v)).unwrap().edges.clone();
    let a = edge_measures(&full);
    let b = edge_measures(&kept);
    assert!(b.ecd < a.ecd && b.ep < a.ep, "{a:?} -> {b:?}");
    // What survives is a subset, and every surviving component has at least 30 pixels.
    assert!(kept.as_slice().iter().zip(full.as_slice()).all(|(&k, &f)| k == 0 || f != 0));
    assert!(b.ep >= 30 * b.ecd);
}

#[test]
fn flat_and_tiny_frames_are_handled() {
    let flat = vec![128u8; 16 * 16];
    let mut d = EdgeDetector::new(DetectorParams::default(), 2).unwrap();
    let f = d.detect(Frame::Grey(GreyView::new(&flat, 16, 16, 16).unwrap())).unwrap();
    assert!(f.edges.as_slice().iter().all(|&e| e == 0));
    assert!(f.corners.is_empty() && f.chains.is_empty());
    let mut rng = Rng(9);
    let noise: Vec<u8> = (0..16 * 16).map(|_| rng.below(256) as u8).collect();
    let f = d.detect(Frame::Grey(GreyView::new(&noise, 16, 16, 16).unwrap())).unwrap();
    assert_eq!(f.edges.width(), 16);
}

#[test]
fn bad_layouts_and_parameters_are_refused_precisely() {
    let buf = vec![0u8; 100 * 100];
    assert_eq!(
        GreyView::new(&buf, 15, 16, 15).unwrap_err(),
        VisionError::SizeOutOfRange { width: 15, height: 16, min: 16, max: 8192 }
    );
    assert!(matches!(GreyView::new(&buf, 8193, 1, 8193), Err(VisionError::SizeOutOfRange { .. })));
    assert_eq!(GreyView::new(&buf, 50, 20, 40).unwrap_err(), VisionError::StrideTooSmall { stride: 40, row_bytes: 50 });
    let e = GreyView::new(&buf, 100, 100, 101).unwrap_err();
    assert_eq!(e.to_string(), "pixel buffer holds 10000 bytes, but 100x100 at stride 101 needs 10099");
    assert!(matches!(RgbView::new(&buf, 50, 50, 100), Err(VisionError::StrideTooSmall { .. })));
    let bad = |p: DetectorParams| EdgeDetector::new(p, 1).err().map(|e| e.to_string()).unwrap_or_default();
    assert!(bad(DetectorParams { sigma: 0.0, ..Default::default() }).contains("`sigma` = 0"));
    assert!(
        bad(DetectorParams { thresholds: ThresholdMode::Fixed { low: 5.0, high: 1.0 }, ..Default::default() })
            .contains("0 <= low <= high")
    );
    let mut p = DetectorParams::default();
    p.corners.quality = 1.5;
    assert!(bad(p).contains("`quality` = 1.5"));
}

#[test]
fn the_fused_pass_equals_smoothing_gradients_and_suppression_one_by_one() {
    use vision::gaussian::gaussian_blur;
    use vision::gradient::{GradientOperator, Norm, gradients};
    use vision::nms::suppress;
    let mut rng = Rng(21);
    // Heights that split into bands of uneven size, and thread counts that move the seams.
    for (w, h) in [(40, 16), (67, 53), (130, 97)] {
        let img: Vec<u8> = (0..w * h).map(|i| ((i % w) * 3 + (i / w) * 5) as u8 ^ rng.below(40) as u8).collect();
        let view = GreyView::new(&img, w, h, w).unwrap();
        for (operator, norm, sigma) in [
            (GradientOperator::Sobel, Norm::L2, 1.5),
            (GradientOperator::Sobel, Norm::L1, 0.8),
            (GradientOperator::Kirsch, Norm::L2, 2.0),
        ] {
            let want = suppress(&gradients(&gaussian_blur(&view, sigma).unwrap(), operator, norm));
            for threads in [1, 2, 3] {
                let params = DetectorParams { operator, norm, sigma, ..DetectorParams::default() };
                let mut d = EdgeDetector::new(params, threads).unwrap();
                let f = d.detect(Frame::Grey(view)).unwrap();
                assert_eq!(
                    f.suppressed.unwrap().as_slice(),
                    want.as_slice(),
                    "{w}x{h} {operator:?} {norm:?} on {threads} threads"
                );
            }
        }
    }
}
