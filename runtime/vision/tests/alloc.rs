//! The detector allocates nothing per frame after the first frame of a size.

use vision::{Colour, DetectorParams, EdgeDetector, EdgeSupport, Frame, GreyView, OtsuScale, RgbView, ThresholdMode};

#[global_allocator]
static GLOBAL: ravs_tests::Counting = ravs_tests::Counting;

#[test]
fn no_allocation_per_frame_after_the_first() {
    let (w, h) = (640, 480);
    let img = ravs_tests::scene(w, h, 8);
    let rgb: Vec<u8> = img.iter().flat_map(|&v| [v, v / 2, 255 - v]).collect();
    let modes = [
        ThresholdMode::Otsu3 { scale: OtsuScale::Log, raise: vision::thresholds::OTSU_RAISE },
        ThresholdMode::Otsu3 { scale: OtsuScale::Linear, raise: 0 },
        ThresholdMode::Otsu3Grey,
        ThresholdMode::Adaptive { non_edge_fraction: 0.7, low_ratio: 0.4 },
        ThresholdMode::Beetle { seed: 3 },
    ];
    // Every threshold rule on both colour paths, and EDPS's pyramid on both.
    let pyramid = EdgeSupport::Pyramid { levels: 3 };
    let cases: Vec<(ThresholdMode, Colour, EdgeSupport)> = modes
        .into_iter()
        .flat_map(|t| [(t, Colour::default(), EdgeSupport::All), (t, Colour::Rgb, EdgeSupport::All)])
        .chain([(modes[0], Colour::Grey, pyramid), (modes[0], Colour::Rgb, pyramid)])
        .collect();
    // Small components dropped (the edge list then serves as scratch, and hysteresis runs by
    // runs) or kept (the list predicts the method: here the search).
    for (threads, min_component) in [(1, 10), (2, 10), (2, 0)] {
        for &(thresholds, colour, support) in &cases {
            let params = DetectorParams { thresholds, colour, support, min_component, ..Default::default() };
            let mut d = EdgeDetector::new(params, threads).unwrap();
            let grey = Frame::Grey(GreyView::new(&img, w, h, w).unwrap());
            let colour = Frame::Rgb(RgbView::new(&rgb, w, h, 3 * w).unwrap());
            let mut edges = 0;
            for frame in [grey, colour] {
                d.detect(frame).unwrap();
            }
            let before = ravs_tests::allocations();
            for frame in [grey, colour, grey, colour] {
                let f = d.detect(frame).unwrap();
                edges += f.points.len() + f.corners.len();
            }
            let after = ravs_tests::allocations();
            assert!(edges > 0);
            assert_eq!(
                after - before,
                0,
                "{threads} threads, min component {min_component}, {thresholds:?}, {colour:?}, {support:?}: {} allocations in 4 frames",
                after - before
            );
        }
    }
}
