//! V4L2 devices: [`Webcam::open`] sets the configured format, size and rate and reads each
//! back (a refusal names the device, the setting and what the device offers), and
//! [`Webcam::next_frame`] hands out frames from memory-mapped buffers, Motion JPEG decoded,
//! frames the driver flags as damaged counted and dropped.

#![warn(missing_docs)]

mod mjpeg;

pub use mjpeg::decode;

use pixfmt::{Format, Grabbed, Next};
use rt_config::{V4l2Config, V4l2Format};
use std::path::PathBuf;
use v4l::buffer::{Flags, Type};
use v4l::io::traits::CaptureStream;
use v4l::prelude::MmapStream;
use v4l::video::Capture;
use v4l::{Device, FourCC};

/// A device that cannot be used as configured.
#[derive(Debug, thiserror::Error)]
pub enum WebcamError {
    /// The device node cannot be opened or queried.
    #[error("{device}: {what}: {source}")]
    Io {
        /// The device node.
        device: PathBuf,
        /// What was being done.
        what: &'static str,
        /// The system's error.
        source: std::io::Error,
    },
    /// The device took another value than the one asked for.
    #[error("{device}: {setting} = {value} refused: {why}")]
    Refused {
        /// The device node.
        device: PathBuf,
        /// The setting.
        setting: &'static str,
        /// The value asked for.
        value: String,
        /// What the device gave or offers.
        why: String,
    },
    /// A Motion JPEG frame that does not decode.
    #[error("{device}: a Motion JPEG frame: {message}")]
    Jpeg {
        /// The device node.
        device: PathBuf,
        /// The decoder's words.
        message: String,
    },
}

/// An open, streaming V4L2 device.
pub struct Webcam {
    device: PathBuf,
    format: V4l2Format,
    size: (usize, usize),
    stream: MmapStream<'static>,
    /// Decoded Motion JPEG frames (made once, at the frame's size).
    decoded: Vec<u8>,
    grey: bool,
}

impl Webcam {
    /// Opens `cfg.device` for `width` x `height` at `rate_hz`, sets and reads back the format
    /// and rate, and starts streaming. `grey`: decode Motion JPEG to grey instead of RGB.
    pub fn open(
        cfg: &V4l2Config,
        width: usize,
        height: usize,
        rate_hz: f64,
        grey: bool,
    ) -> Result<Webcam, WebcamError> {
        let device = cfg.device.clone();
        let io = |what| {
            let device = device.clone();
            move |source| WebcamError::Io { device: device.clone(), what, source }
        };
        let refused =
            |setting, value: String, why: String| WebcamError::Refused { device: device.clone(), setting, value, why };
        let dev = Device::with_path(&device).map_err(io("open"))?;
        let caps = dev.query_caps().map_err(io("VIDIOC_QUERYCAP"))?;
        let need = v4l::capability::Flags::VIDEO_CAPTURE | v4l::capability::Flags::STREAMING;
        if !caps.capabilities.contains(need) {
            return Err(refused(
                "capabilities",
                format!("{} ({})", caps.card, caps.driver),
                "not a streaming capture device".into(),
            ));
        }
        let fourcc = FourCC::new(&fourcc_bytes(cfg.pixel_format));
        let offered: Vec<String> =
            dev.enum_formats().map_err(io("VIDIOC_ENUM_FMT"))?.iter().map(|d| d.fourcc.to_string()).collect();
        if !offered.iter().any(|f| *f == fourcc.to_string()) {
            return Err(refused(
                "pixel_format",
                cfg.pixel_format.to_string(),
                format!("the device offers {}", offered.join(", ")),
            ));
        }
        let mut fmt = dev.format().map_err(io("VIDIOC_G_FMT"))?;
        (fmt.width, fmt.height, fmt.fourcc) = (width as u32, height as u32, fourcc);
        let got = dev.set_format(&fmt).map_err(io("VIDIOC_S_FMT"))?;
        if (got.width as usize, got.height as usize, got.fourcc) != (width, height, fourcc) {
            return Err(refused(
                "size",
                format!("{width}x{height} {fourcc}"),
                format!("the device gave {}x{} {} (camera.width/height)", got.width, got.height, got.fourcc),
            ));
        }
        let params = dev
            .set_params(&v4l::video::capture::Parameters::with_fps(rate_hz.round() as u32))
            .map_err(io("VIDIOC_S_PARM"))?;
        let got_rate = params.interval.denominator as f64 / params.interval.numerator.max(1) as f64;
        if (got_rate - rate_hz).abs() > 0.5 {
            return Err(refused(
                "rate_hz",
                rate_hz.to_string(),
                format!("the device runs at {got_rate:.2} Hz at this size"),
            ));
        }
        let mut stream =
            MmapStream::with_buffers(&dev, Type::VideoCapture, cfg.buffers).map_err(io("VIDIOC_REQBUFS"))?;
        stream.set_timeout(std::time::Duration::from_millis(cfg.timeout_ms));
        tracing::info!(device = %device.display(), card = %caps.card, width, height, fourcc = %fourcc, rate_hz = got_rate, "V4L2 device streaming");
        let decoded = if cfg.pixel_format == V4l2Format::Mjpeg {
            vec![0; width * height * if grey { 1 } else { 3 }]
        } else {
            Vec::new()
        };
        Ok(Webcam { device, format: cfg.pixel_format, size: (width, height), stream, decoded, grey })
    }

    /// Waits up to the timeout for the next frame.
    pub fn next_frame(&mut self) -> Result<Next<'_>, WebcamError> {
        let (w, h) = self.size;
        let (data, meta) = match self.stream.next() {
            Ok(f) => f,
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => return Ok(Next::Timeout),
            Err(source) => return Err(WebcamError::Io { device: self.device.clone(), what: "VIDIOC_DQBUF", source }),
        };
        if meta.flags.contains(Flags::ERROR) {
            return Ok(Next::Incomplete("the driver flagged the buffer damaged"));
        }
        let camera_ns = meta.timestamp.sec as u64 * 1_000_000_000 + meta.timestamp.usec as u64 * 1000;
        let frame_id = meta.sequence as u64;
        let used = &data[..(meta.bytesused as usize).min(data.len())];
        let (data, format, stride) = match self.format {
            V4l2Format::Yuyv => (used, Format::Yuyv, 2 * w),
            V4l2Format::Grey => (used, Format::Mono8, w),
            V4l2Format::Mjpeg => {
                if let Err(message) = decode(used, w, h, self.grey, &mut self.decoded) {
                    return Err(WebcamError::Jpeg { device: self.device.clone(), message });
                }
                let (f, bpp) = if self.grey { (Format::Mono8, 1) } else { (Format::Rgb8, 3) };
                (&self.decoded[..], f, bpp * w)
            }
        };
        Ok(Next::Frame(Grabbed { data, width: w, height: h, stride, format, camera_ns, frame_id }))
    }

    /// Whether the device node is still there.
    pub fn answers(&self) -> bool {
        self.device.exists()
    }
}

fn fourcc_bytes(f: V4l2Format) -> [u8; 4] {
    match f {
        V4l2Format::Yuyv => *b"YUYV",
        V4l2Format::Mjpeg => *b"MJPG",
        V4l2Format::Grey => *b"GREY",
    }
}
