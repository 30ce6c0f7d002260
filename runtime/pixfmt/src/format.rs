//! The source formats, by their GenICam PFNC names and codes.

use crate::BayerOrder;

/// A camera's pixel format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Format {
    /// 8-bit grey.
    Mono8,
    /// 10-bit grey in 16-bit little-endian words.
    Mono10,
    /// 12-bit grey in 16-bit little-endian words.
    Mono12,
    /// 16-bit grey, little-endian.
    Mono16,
    /// 10-bit grey, PFNC packed: four pixels in five bytes, least significant bit first.
    Mono10p,
    /// 12-bit grey, PFNC packed: two pixels in three bytes, least significant bit first.
    Mono12p,
    /// 10-bit grey, GigE Vision packed: two pixels in three bytes, each pixel's high 8 bits in
    /// its own byte, the low bits of both in the middle one.
    Mono10Packed,
    /// 12-bit grey, GigE Vision packed, as [`Format::Mono10Packed`] with 4 low bits each.
    Mono12Packed,
    /// 8-bit Bayer mosaic.
    Bayer(BayerOrder),
    /// 8-bit RGB, interleaved.
    Rgb8,
    /// YUV 4:2:2 as Y0 U Y1 V (V4L2's YUYV; GenICam's YUV422_8).
    Yuyv,
}

impl Format {
    /// Every format, as listed in errors.
    pub const ALL: [Format; 14] = [
        Format::Mono8,
        Format::Mono10,
        Format::Mono12,
        Format::Mono16,
        Format::Mono10p,
        Format::Mono12p,
        Format::Mono10Packed,
        Format::Mono12Packed,
        Format::Bayer(BayerOrder::Rg),
        Format::Bayer(BayerOrder::Gb),
        Format::Bayer(BayerOrder::Gr),
        Format::Bayer(BayerOrder::Bg),
        Format::Rgb8,
        Format::Yuyv,
    ];

    /// Significant bits per pixel value.
    pub fn bits(self) -> u32 {
        match self {
            Format::Mono10 | Format::Mono10p | Format::Mono10Packed => 10,
            Format::Mono12 | Format::Mono12p | Format::Mono12Packed => 12,
            Format::Mono16 => 16,
            _ => 8,
        }
    }

    /// Bytes in one row of `width` pixels (a packed row's last byte may be part filled).
    pub fn row_bytes(self, width: usize) -> usize {
        match self {
            Format::Mono8 | Format::Bayer(_) => width,
            Format::Mono10 | Format::Mono12 | Format::Mono16 | Format::Yuyv => 2 * width,
            Format::Mono10p => (10 * width).div_ceil(8),
            Format::Mono12p | Format::Mono10Packed | Format::Mono12Packed => (12 * width).div_ceil(8),
            Format::Rgb8 => 3 * width,
        }
    }

    /// Whether it holds colour.
    pub fn colour(self) -> bool {
        matches!(self, Format::Bayer(_) | Format::Rgb8)
    }

    /// Its GenICam PFNC name (`Yuyv` is `YUV422_8`).
    pub fn name(self) -> &'static str {
        match self {
            Format::Mono8 => "Mono8",
            Format::Mono10 => "Mono10",
            Format::Mono12 => "Mono12",
            Format::Mono16 => "Mono16",
            Format::Mono10p => "Mono10p",
            Format::Mono12p => "Mono12p",
            Format::Mono10Packed => "Mono10Packed",
            Format::Mono12Packed => "Mono12Packed",
            Format::Bayer(BayerOrder::Rg) => "BayerRG8",
            Format::Bayer(BayerOrder::Gb) => "BayerGB8",
            Format::Bayer(BayerOrder::Gr) => "BayerGR8",
            Format::Bayer(BayerOrder::Bg) => "BayerBG8",
            Format::Rgb8 => "RGB8",
            Format::Yuyv => "YUV422_8",
        }
    }

    /// The format named `name` in PFNC (or GigE Vision's older "RGB8Packed").
    pub fn from_name(name: &str) -> Option<Format> {
        match name {
            "RGB8Packed" => Some(Format::Rgb8),
            "YUV422_8" | "YUV422Packed" | "YUYV" => Some(Format::Yuyv),
            _ => Format::ALL.into_iter().find(|f| f.name() == name),
        }
    }

    /// Its 32-bit PFNC code, as a GenICam camera's `PixelFormat` and a stream buffer report it.
    pub fn pfnc(self) -> u32 {
        match self {
            Format::Mono8 => 0x0108_0001,
            Format::Mono10 => 0x0110_0003,
            Format::Mono10Packed => 0x010C_0004,
            Format::Mono12 => 0x0110_0005,
            Format::Mono12Packed => 0x010C_0006,
            Format::Mono16 => 0x0110_0007,
            Format::Bayer(BayerOrder::Gr) => 0x0108_0008,
            Format::Bayer(BayerOrder::Rg) => 0x0108_0009,
            Format::Bayer(BayerOrder::Gb) => 0x0108_000A,
            Format::Bayer(BayerOrder::Bg) => 0x0108_000B,
            Format::Rgb8 => 0x0218_0014,
            Format::Yuyv => 0x0210_0032,
            Format::Mono10p => 0x010A_0046,
            Format::Mono12p => 0x010C_0047,
        }
    }

    /// The format with PFNC code `code`.
    pub fn from_pfnc(code: u32) -> Option<Format> {
        Format::ALL.into_iter().find(|f| f.pfnc() == code)
    }
}

impl std::fmt::Display for Format {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
