//! Motion JPEG against the `image` crate's decoder, refusals naming the device, and a real
//! device where one exists (these machines have none: the test says so and returns).

use rt_config::{V4l2Config, V4l2Format};
use webcam::{Webcam, WebcamError};

fn config(device: &str, pixel_format: V4l2Format) -> V4l2Config {
    let text = format!("device = {device:?}\npixel_format = \"{pixel_format}\"\n");
    toml::from_str(&text).unwrap()
}

/// A frame with structure: a gradient with a bright rectangle.
fn picture(w: u32, h: u32) -> image::RgbImage {
    image::RgbImage::from_fn(w, h, |x, y| {
        let inside = (20..50).contains(&x) && (10..30).contains(&y);
        if inside { image::Rgb([250, 240, 30]) } else { image::Rgb([(x * 3) as u8, (y * 5) as u8, 90]) }
    })
}

#[test]
fn motion_jpeg_decodes_as_the_image_crate_decodes_it() {
    let (w, h) = (64u32, 48u32);
    let mut jpeg = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 90).encode_image(&picture(w, h)).unwrap();
    let reference = image::load_from_memory(&jpeg).unwrap();
    let mut rgb = vec![0; (w * h * 3) as usize];
    webcam::decode(&jpeg, w as usize, h as usize, false, &mut rgb).unwrap();
    let want = reference.to_rgb8().into_raw();
    let worst = rgb.iter().zip(&want).map(|(a, b)| a.abs_diff(*b)).max().unwrap();
    assert!(worst <= 2, "RGB differs by up to {worst}");
    let mut grey = vec![0; (w * h) as usize];
    webcam::decode(&jpeg, w as usize, h as usize, true, &mut grey).unwrap();
    // The JPEG's own luma plane against BT.601 of the decoded RGB: within rounding.
    let luma: Vec<u8> = want.chunks(3).map(|p| pixfmt::luma(p[0], p[1], p[2])).collect();
    let worst = grey.iter().zip(&luma).map(|(a, b)| a.abs_diff(*b)).max().unwrap();
    assert!(worst <= 3, "grey differs by up to {worst}");
    // A frame of another size than the device was set to, and a buffer of the wrong size.
    let e = webcam::decode(&jpeg, 32, 48, true, &mut grey).unwrap_err();
    assert!(e.contains("64x48, not the 32x48"), "{e}");
    let e = webcam::decode(&jpeg, 64, 48, false, &mut grey).unwrap_err();
    assert!(e.contains("3072 bytes for a frame of 9216"), "{e}");
}

#[test]
fn a_missing_device_or_one_that_is_not_a_camera_is_refused_naming_it() {
    let e = Webcam::open(&config("/dev/video-none", V4l2Format::Yuyv), 640, 480, 30.0, true).err().unwrap();
    assert!(matches!(e, WebcamError::Io { what: "open", .. }), "{e:?}");
    assert!(e.to_string().starts_with("/dev/video-none: open: "), "{e}");
    let e = Webcam::open(&config("/dev/null", V4l2Format::Yuyv), 640, 480, 30.0, true).err().unwrap();
    assert!(e.to_string().starts_with("/dev/null: VIDIOC_QUERYCAP: "), "{e}");
}

#[test]
fn a_real_device_streams_where_one_exists() {
    let Some(dev) = (0..8).map(|i| format!("/dev/video{i}")).find(|p| std::path::Path::new(p).exists()) else {
        eprintln!("NOT RUN: no /dev/video* on this machine; the V4L2 device test runs where one exists");
        return;
    };
    let mut cam = match Webcam::open(&config(&dev, V4l2Format::Yuyv), 640, 480, 30.0, true) {
        Ok(c) => c,
        // A device without YUYV at 640x480 30 Hz says which it offers: that is a result too.
        Err(e @ WebcamError::Refused { .. }) => {
            eprintln!("{dev}: {e}");
            return;
        }
        Err(e) => panic!("{e}"),
    };
    let mut frames = 0;
    for _ in 0..30 {
        if let pixfmt::Next::Frame(f) = cam.next_frame().unwrap() {
            assert_eq!((f.width, f.height, f.format), (640, 480, pixfmt::Format::Yuyv));
            frames += 1;
        }
    }
    assert!(frames >= 3, "{dev}: {frames} frames in 30 waits");
}
