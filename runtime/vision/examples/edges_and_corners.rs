//! Edges and corners of one grey image, as a program embedding the detector does it:
//! `cargo run --release -p vision --example edges_and_corners [IMAGE.png]` (without an image it
//! draws a square). Prints the thresholds, the chains and the strongest corners.

use vision::{DetectorParams, EdgeDetector, Frame, GreyView};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (w, h, pixels) = match std::env::args().nth(1) {
        Some(path) => {
            let img = image::open(&path)?.into_luma8();
            (img.width() as usize, img.height() as usize, img.into_raw())
        }
        None => {
            // A dark square on a light ground.
            let (w, h) = (320, 240);
            let square = |x: usize, y: usize| (100..220).contains(&x) && (60..180).contains(&y);
            (w, h, (0..w * h).map(|i| if square(i % w, i / w) { 40 } else { 200 }).collect())
        }
    };
    // One detector per stream of frames: its buffers are sized once and reused.
    let mut detector = EdgeDetector::new(DetectorParams::default(), 0)?;
    detector.prepare(w, h);
    let features = detector.detect(Frame::Grey(GreyView::new(&pixels, w, h, w)?))?;
    println!(
        "{w}x{h}: thresholds {:.1} / {:.1}, {} chains of {} points, {} corners",
        features.thresholds.low,
        features.thresholds.high,
        features.chains.len(),
        features.points.len(),
        features.corners.len()
    );
    for c in features.corners.iter().take(8) {
        println!("  corner at ({:.2}, {:.2}), response {:.1}", c.x, c.y, c.response);
    }
    Ok(())
}
