//! The real cameras' settings: `[camera.genicam]` (GigE Vision and USB3 Vision through
//! Aravis) and `[camera.v4l2]` (webcams).

use serde::Deserialize;
use serde::de::{self, Deserializer, Visitor};

named_enum! {
    /// The pixel format the camera sends (`camera.genicam.pixel_format`), by its GenICam PFNC
    /// name.
    SensorFormat {
        /// 8-bit grey.
        #[default]
        Mono8 = "Mono8",
        /// 10-bit grey in 16-bit little-endian words.
        Mono10 = "Mono10",
        /// 12-bit grey in 16-bit little-endian words.
        Mono12 = "Mono12",
        /// 16-bit grey.
        Mono16 = "Mono16",
        /// 10-bit grey, PFNC packed: four pixels in five bytes, least significant bit first.
        Mono10p = "Mono10p",
        /// 12-bit grey, PFNC packed: two pixels in three bytes, least significant bit first.
        Mono12p = "Mono12p",
        /// 10-bit grey, GigE Vision packed: two pixels in three bytes, high bits whole.
        Mono10Packed = "Mono10Packed",
        /// 12-bit grey, GigE Vision packed: two pixels in three bytes, high bits whole.
        Mono12Packed = "Mono12Packed",
        /// 8-bit Bayer, red first on even rows.
        BayerRG8 = "BayerRG8",
        /// 8-bit Bayer, green then blue on even rows.
        BayerGB8 = "BayerGB8",
        /// 8-bit Bayer, green then red on even rows.
        BayerGR8 = "BayerGR8",
        /// 8-bit Bayer, blue first on even rows.
        BayerBG8 = "BayerBG8",
        /// 8-bit RGB, interleaved.
        Rgb8 = "RGB8",
    }
}

named_enum! {
    /// What starts a frame (`camera.genicam.trigger`).
    Trigger {
        /// Free running at `camera.rate_hz`.
        #[default]
        Free = "free",
        /// A software trigger per frame, at `camera.rate_hz`.
        Software = "software",
        /// Hardware input line 0.
        Line0 = "line0",
        /// Hardware input line 1.
        Line1 = "line1",
        /// Hardware input line 2.
        Line2 = "line2",
        /// Hardware input line 3.
        Line3 = "line3",
    }
}

named_enum! {
    /// Which edge of a hardware line triggers (`camera.genicam.trigger_edge`).
    TriggerEdge {
        /// Low to high.
        #[default]
        Rising = "rising",
        /// High to low.
        Falling = "falling",
    }
}

/// A setting the camera can run itself (`"auto"`) or that is given as a number.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Auto {
    /// The camera's own control loop.
    Auto,
    /// This value (the unit is the key's).
    Value(f64),
}

impl<'de> Deserialize<'de> for Auto {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = Auto;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("\"auto\" or a number")
            }
            fn visit_str<E: de::Error>(self, s: &str) -> Result<Auto, E> {
                if s == "auto" { Ok(Auto::Auto) } else { Err(E::invalid_value(de::Unexpected::Str(s), &self)) }
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Auto, E> {
                Ok(Auto::Value(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Auto, E> {
                Ok(Auto::Value(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Auto, E> {
                Ok(Auto::Value(v as f64))
            }
        }
        d.deserialize_any(V)
    }
}

impl std::fmt::Display for Auto {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Auto::Auto => f.write_str("auto"),
            Auto::Value(v) => write!(f, "{v}"),
        }
    }
}

/// A GenICam camera (`camera.source = "genicam"`). The frame size is `camera.width` x
/// `camera.height` (the region of interest), the rate `camera.rate_hz`; the frames go out as
/// `camera.format`, converted from `pixel_format`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GenicamConfig {
    /// The camera as Aravis names it ("Vendor-Model-Serial", or its address), or its serial
    /// number alone.
    pub id: String,
    /// What the camera sends.
    #[serde(default)]
    pub pixel_format: SensorFormat,
    /// Exposure time, µs, or "auto" (unset: the camera keeps its own).
    #[serde(default)]
    pub exposure_us: Option<Auto>,
    /// Gain, dB (or the camera's raw steps where it has only `GainRaw`), or "auto" (unset: the
    /// camera keeps its own).
    #[serde(default)]
    pub gain_db: Option<Auto>,
    /// What starts a frame.
    #[serde(default)]
    pub trigger: Trigger,
    /// The edge of a hardware trigger line.
    #[serde(default)]
    pub trigger_edge: TriggerEdge,
    /// The region of interest's left column on the sensor.
    #[serde(default)]
    pub offset_x: u32,
    /// The region of interest's top row on the sensor.
    #[serde(default)]
    pub offset_y: u32,
    /// Horizontal and vertical binning.
    #[serde(default = "one_one")]
    pub binning: [u32; 2],
    /// GigE Vision stream packet size, bytes (unset: Aravis negotiates the largest the path
    /// carries).
    #[serde(default)]
    pub packet_size: Option<u32>,
    /// GigE Vision inter-packet delay, ns (spreads a frame's packets for a shared link).
    #[serde(default)]
    pub packet_delay_ns: Option<u64>,
    /// Stream buffers queued to the camera.
    #[serde(default = "default_buffers")]
    pub buffers: usize,
    /// How long the camera may be silent before it counts as gone, ms.
    #[serde(default = "default_timeout")]
    pub timeout_ms: u64,
}

impl GenicamConfig {
    /// The camera `id` with every setting left as the camera holds it (free run).
    pub fn keep(id: impl Into<String>) -> Self {
        GenicamConfig {
            id: id.into(),
            pixel_format: SensorFormat::default(),
            exposure_us: None,
            gain_db: None,
            trigger: Trigger::Free,
            trigger_edge: TriggerEdge::Rising,
            offset_x: 0,
            offset_y: 0,
            binning: one_one(),
            packet_size: None,
            packet_delay_ns: None,
            buffers: default_buffers(),
            timeout_ms: default_timeout(),
        }
    }
}

fn one_one() -> [u32; 2] {
    [1, 1]
}
fn default_buffers() -> usize {
    8
}
fn default_timeout() -> u64 {
    1000
}

named_enum! {
    /// What a V4L2 device sends (`camera.v4l2.pixel_format`), by its FourCC.
    V4l2Format {
        /// YUV 4:2:2, Y0 U Y1 V: what most webcams send uncompressed.
        #[default]
        Yuyv = "YUYV",
        /// Motion JPEG: what webcams send at their larger sizes and rates.
        Mjpeg = "MJPG",
        /// 8-bit grey.
        Grey = "GREY",
    }
}

/// A V4L2 device (`camera.source = "v4l2"`): a webcam or a capture card. The size is
/// `camera.width` x `camera.height`, the rate `camera.rate_hz`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct V4l2Config {
    /// The device node.
    #[serde(default = "default_device")]
    pub device: std::path::PathBuf,
    /// What the device sends.
    #[serde(default)]
    pub pixel_format: V4l2Format,
    /// Memory-mapped stream buffers.
    #[serde(default = "default_v4l2_buffers")]
    pub buffers: u32,
    /// How long the device may be silent before it counts as gone, ms.
    #[serde(default = "default_timeout")]
    pub timeout_ms: u64,
}

fn default_device() -> std::path::PathBuf {
    "/dev/video0".into()
}
fn default_v4l2_buffers() -> u32 {
    4
}
