//! The device choice and the CPU fallback: a lost device or a frame the GPU cannot run goes to
//! the CPU path, with the same output, and is counted.

use vision::{DetectorParams, EdgeDetector, Frame, GreyView, RgbView};
use vision_gpu::{Detector, DeviceChoice};

#[test]
fn a_lost_device_hands_the_next_frames_to_the_cpu_with_the_same_output() {
    let (w, h) = (160, 120);
    let img = ravs_tests::scene(w, h, 11);
    let frame = Frame::Grey(GreyView::new(&img, w, h, w).unwrap());
    let params = DetectorParams::default();
    let mut reference = EdgeDetector::new(params, 1).unwrap();
    let want = reference.detect(frame).unwrap();
    let (want_edges, want_corners) = (want.edges.as_slice().to_vec(), want.corners.to_vec());
    assert!(want_edges.iter().any(|&e| e > 0) && !want_corners.is_empty(), "the scene has edges and corners");

    let mut d = Detector::new(params, 1, DeviceChoice::Gpu).expect("a wgpu adapter (lavapipe in CI)");
    assert!(d.on_gpu() && d.device().starts_with("gpu: "), "{}", d.device());
    let f = d.detect(frame).unwrap();
    assert!(f.suppressed.is_none(), "this frame ran on the GPU");
    assert_eq!((f.edges.as_slice(), f.corners), (&want_edges[..], &want_corners[..]));
    assert_eq!(d.counts(), (1, 0, 0));

    d.gpu().unwrap().gpu().destroy();
    let f = d.detect(frame).unwrap();
    assert!(f.suppressed.is_some(), "the CPU path took the frame");
    assert_eq!((f.edges.as_slice(), f.corners), (&want_edges[..], &want_corners[..]));
    assert_eq!(d.counts(), (1, 1, 1));
    assert!(d.last_error().unwrap().contains("lost"), "{:?}", d.last_error());
    assert_eq!(d.device(), "cpu");
    d.detect(frame).unwrap();
    assert_eq!(d.counts(), (1, 2, 1), "a lost device is not retried frame after frame");
}

#[test]
fn a_frame_the_gpu_does_not_run_goes_to_the_cpu_and_the_next_one_back() {
    let (w, h) = (96, 64);
    let grey = ravs_tests::scene(w, h, 12);
    let rgb: Vec<u8> = grey.iter().flat_map(|&v| [v, v / 2, 255 - v]).collect();
    // Colour on: Di Zenzo's gradient is CPU-only, so RGB frames fall back, grey ones do not.
    let mut d = Detector::new(DetectorParams::default(), 1, DeviceChoice::Gpu).unwrap();
    let f = d.detect(Frame::Rgb(RgbView::new(&rgb, w, h, 3 * w).unwrap())).unwrap();
    assert!(f.suppressed.is_some());
    assert!(d.last_error().unwrap().contains("colour gradient"), "{:?}", d.last_error());
    d.detect(Frame::Grey(GreyView::new(&grey, w, h, w).unwrap())).unwrap();
    assert_eq!(d.counts(), (1, 1, 1));
    assert!(d.on_gpu());
}

#[test]
fn cpu_choice_never_opens_a_device() {
    let mut d = Detector::new(DetectorParams::default(), 1, DeviceChoice::Cpu).unwrap();
    assert_eq!(d.device(), "cpu");
    let img = ravs_tests::scene(32, 32, 13);
    d.detect(Frame::Grey(GreyView::new(&img, 32, 32, 32).unwrap())).unwrap();
    assert_eq!(d.counts(), (0, 1, 0));
}
