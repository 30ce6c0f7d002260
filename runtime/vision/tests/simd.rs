//! Every kernel form gives the same features, bit for bit: a frame detected with the kernels
//! capped at each level this CPU has. A file of its own, as the cap holds for the process.

use ravs_tests::{Rng, scene};
use vision::{DetectorParams, EdgeDetector, Frame, GreyView, SimdLevel, Thresholds};

#[test]
fn every_level_detects_the_same_features() {
    // Odd sizes, so that every form's ragged ends run.
    let (w, h) = (643, 419);
    let img = scene(w, h, 7);
    // The scene under strong noise: a detailed frame, most survivors above the lowest bins.
    let mut rng = Rng(0x51d);
    let noisy: Vec<u8> = img.iter().map(|&v| (v as i32 + rng.below(121) as i32 - 60).clamp(0, 255) as u8).collect();
    for img in [img, noisy] {
        same_features_at_every_level(&img, w, h);
    }
}

/// Detects `img` (`w` x `h`) with the kernels capped at each level this CPU has and checks
/// that every level gives the same features.
fn same_features_at_every_level(img: &[u8], w: usize, h: usize) {
    let v = GreyView::new(img, w, h, w).unwrap();
    type Result = (SimdLevel, Vec<u8>, (Vec<vision::EdgePoint>, Vec<vision::Chain>), Vec<vision::Corner>, Thresholds);
    let mut results: Vec<Result> = Vec::new();
    for level in SimdLevel::ALL.into_iter().rev() {
        vision::cap_simd(level);
        let got = vision::simd_level();
        assert!(got <= level, "capped at {level}, ran {got}");
        if results.iter().any(|(l, ..)| *l == got) {
            continue;
        }
        let mut det = EdgeDetector::new(DetectorParams::default(), 2).unwrap();
        let f = det.detect(Frame::Grey(v)).unwrap();
        results.push((
            got,
            f.edges.as_slice().to_vec(),
            (f.points.to_vec(), f.chains.to_vec()),
            f.corners.to_vec(),
            f.thresholds,
        ));
    }
    assert_eq!(results.last().map(|r| r.0), Some(SimdLevel::Portable), "capped at portable, it runs");
    let (first, rest) = results.split_first().unwrap();
    assert!(first.1.iter().filter(|&&e| e != 0).count() > 1000, "a frame with edges");
    for r in rest {
        assert!(r.1 == first.1, "edge map: {} differs from {}", r.0, first.0);
        assert!(r.2 == first.2, "chains and their points: {} differ from {}", r.0, first.0);
        assert!(r.3 == first.3, "corners: {} differ from {}", r.0, first.0);
        assert!(r.4 == first.4, "thresholds: {} differ from {}", r.0, first.0);
    }
}
