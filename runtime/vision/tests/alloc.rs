//! The detector allocates nothing per frame after the first frame of a size.

use vision::{Colour, DetectorParams, EdgeDetector, Frame, GreyView, OtsuScale, RgbView, ThresholdMode};

#[global_allocator]
static GLOBAL: ravs_tests::Counting = ravs_tests::Counting;

#[test]
fn no_allocation_per_frame_after_the_first() {
    let (w, h) = (640, 480);
    let img = ravs_tests::scene(w, h, 8);
    let rgb: Vec<u8> = img.iter().flat_map(|&v| [v, v / 2, 255 - v]).collect();
    let modes = [
        ThresholdMode::Otsu3 { scale: OtsuScale::Log },
        ThresholdMode::Otsu3 { scale: OtsuScale::Linear },
        ThresholdMode::Otsu3Grey,
        ThresholdMode::Adaptive { non_edge_fraction: 0.7, low_ratio: 0.4 },
    ];
    for threads in [1, 2] {
        for (thresholds, colour) in modes.into_iter().flat_map(|t| [(t, Colour::default()), (t, Colour::Rgb)]) {
            let params = DetectorParams { thresholds, colour, min_component: 10, ..Default::default() };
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
                "{threads} threads, {thresholds:?}, {colour:?}: {} allocations in 4 frames",
                after - before
            );
        }
    }
}
