//! Camera pixel formats to the frames vision takes: 8-bit grey or RGB, and 16-bit grey for
//! files. Each conversion reads whole rows of the source (with its own stride), writes a
//! tightly packed destination, allocates nothing, and refuses a buffer too short for the
//! frame it is said to hold.
//!
//! ```
//! use pixfmt::{Format, convert, Output};
//! // Two Mono12p pixels (0xABC, 0x123) in three bytes, least significant bits first.
//! let src = [0xBC, 0x3A, 0x12];
//! let mut grey = [0u8; 2];
//! convert(Format::Mono12p, &src, 2, 1, 3, Output::Grey8(&mut grey)).unwrap();
//! assert_eq!(grey, [0xAB, 0x12]);
//! ```

#![warn(missing_docs)]

mod bayer;
mod format;
mod mono;

pub use bayer::{BayerOrder, demosaic_row};
pub use format::Format;

/// BT.601 luma in 8-bit fixed point: (77 R + 150 G + 29 B + 128) >> 8 (vision's grey from RGB
/// too: `vision::colour::luma` is this).
#[inline]
pub fn luma(r: u8, g: u8, b: u8) -> u8 {
    ((77 * r as u32 + 150 * g as u32 + 29 * b as u32 + 128) >> 8) as u8
}

/// One complete frame as a camera delivered it, valid until the camera's next frame.
pub struct Grabbed<'a> {
    /// The bytes as the camera sent them.
    pub data: &'a [u8],
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Bytes from one row to the next.
    pub stride: usize,
    /// Its pixel format.
    pub format: Format,
    /// The camera's own timestamp, ns (0 where it has none).
    pub camera_ns: u64,
    /// The camera's frame id (GigE Vision block id, V4L2 sequence).
    pub frame_id: u64,
}

/// What one wait on a camera's stream gave.
pub enum Next<'a> {
    /// A complete frame.
    Frame(Grabbed<'a>),
    /// A frame that arrived incomplete, dropped (why).
    Incomplete(&'static str),
    /// Nothing within the timeout.
    Timeout,
}

/// Where a conversion writes, tightly packed (width x height).
pub enum Output<'a> {
    /// 8-bit grey: mono formats scaled to their top 8 bits, colour ones as BT.601 luma, YUYV
    /// its Y as sent.
    Grey8(&'a mut [u8]),
    /// 8-bit RGB: mono formats repeated in each channel, Bayer demosaiced bilinearly.
    Rgb8(&'a mut [u8]),
    /// 16-bit grey, the value's top bit at bit 15 (Mono12 0xABC is 0xABC0).
    Grey16(&'a mut [u16]),
}

impl Output<'_> {
    fn len(&self) -> usize {
        match self {
            Output::Grey8(d) => d.len(),
            Output::Rgb8(d) => d.len(),
            Output::Grey16(d) => d.len(),
        }
    }

    fn channels(&self) -> usize {
        if matches!(self, Output::Rgb8(_)) { 3 } else { 1 }
    }
}

/// A frame that cannot be converted as asked.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum PixError {
    /// The source is shorter than the frame it is said to hold.
    #[error("{format} {width}x{height} with a stride of {stride} bytes needs {need} bytes, the buffer has {got}")]
    ShortSource {
        /// The source format.
        format: Format,
        /// Width, pixels.
        width: usize,
        /// Height, pixels.
        height: usize,
        /// Bytes from one row to the next.
        stride: usize,
        /// Bytes needed.
        need: usize,
        /// Bytes given.
        got: usize,
    },
    /// The stride is shorter than one row.
    #[error("{format} {width} pixels wide needs rows of {row} bytes, the stride is {stride}")]
    ShortStride {
        /// The source format.
        format: Format,
        /// Width, pixels.
        width: usize,
        /// Bytes in one row.
        row: usize,
        /// Bytes from one row to the next.
        stride: usize,
    },
    /// The destination does not hold exactly one frame.
    #[error("the destination holds {got} values, a {width}x{height} frame of {channels} channel(s) is {need}")]
    Destination {
        /// Width, pixels.
        width: usize,
        /// Height, pixels.
        height: usize,
        /// Channels of the output.
        channels: usize,
        /// Values needed.
        need: usize,
        /// Values given.
        got: usize,
    },
    /// An empty frame, a Bayer frame under 2x2, or YUYV of odd width.
    #[error("{format} {width}x{height}: too small a frame")]
    Size {
        /// The source format.
        format: Format,
        /// Width, pixels.
        width: usize,
        /// Height, pixels.
        height: usize,
    },
}

/// Converts a `width` x `height` frame of `format`, rows `stride` bytes apart in `src`, into
/// `out`.
pub fn convert(
    format: Format,
    src: &[u8],
    width: usize,
    height: usize,
    stride: usize,
    out: Output<'_>,
) -> Result<(), PixError> {
    check(format, src, width, height, stride, &out)?;
    let row = |y: usize| &src[y * stride..y * stride + format.row_bytes(width)];
    // Each output row from source row `y`, for the outputs of one and of three channels.
    let rows1 = |d: &mut [u8], f: &mut dyn FnMut(usize, &mut [u8])| {
        d.chunks_exact_mut(width).enumerate().for_each(|(y, o)| f(y, o))
    };
    let rows3 = |d: &mut [u8], f: &mut dyn FnMut(usize, &mut [u8])| {
        d.chunks_exact_mut(3 * width).enumerate().for_each(|(y, o)| f(y, o))
    };
    let rows16 = |d: &mut [u16], f: &mut dyn FnMut(usize, &mut [u16])| {
        d.chunks_exact_mut(width).enumerate().for_each(|(y, o)| f(y, o))
    };
    // Mirrored at the borders (row -1 is row 1), which keeps a Bayer pattern's colours.
    let around =
        |y: usize| [row(if y == 0 { 1 } else { y - 1 }), row(y), row(if y + 1 == height { y - 1 } else { y + 1 })];
    let rgb_luma = |px: &[u8]| luma(px[0], px[1], px[2]);
    match (format, out) {
        (Format::Bayer(order), Output::Rgb8(d)) => rows3(d, &mut |y, o| demosaic_row(order, y, around(y), o)),
        (Format::Bayer(order), Output::Grey8(d)) => rows1(d, &mut |y, o| bayer::luma_row(order, y, around(y), o)),
        (Format::Bayer(order), Output::Grey16(d)) => rows16(d, &mut |y, o| bayer::luma16_row(order, y, around(y), o)),
        (Format::Rgb8, Output::Rgb8(d)) => rows3(d, &mut |y, o| o.copy_from_slice(row(y))),
        (Format::Rgb8, Output::Grey8(d)) => rows1(d, &mut |y, o| {
            o.iter_mut().zip(row(y).chunks_exact(3)).for_each(|(g, p)| *g = rgb_luma(p));
        }),
        (Format::Rgb8, Output::Grey16(d)) => rows16(d, &mut |y, o| {
            o.iter_mut().zip(row(y).chunks_exact(3)).for_each(|(g, p)| *g = rgb_luma(p) as u16 * 257);
        }),
        (Format::Yuyv, Output::Rgb8(d)) => rows3(d, &mut |y, o| yuyv_row_to_rgb(row(y), o)),
        // Grey formats, and YUYV's Y.
        (_, Output::Grey8(d)) => rows1(d, &mut |y, o| mono::row_to_8(format, row(y), o)),
        (_, Output::Rgb8(d)) => rows3(d, &mut |y, o| mono::row_to_8_rgb(format, row(y), o)),
        (_, Output::Grey16(d)) => rows16(d, &mut |y, o| mono::row_to_16(format, row(y), o)),
    }
    Ok(())
}

/// One YUYV row to RGB: BT.601 with video levels (Y 16-235, U and V 16-240), in the
/// usual 8-bit fixed point.
fn yuyv_row_to_rgb(row: &[u8], out: &mut [u8]) {
    let clip = |v: i32| (v >> 8).clamp(0, 255) as u8;
    for (x, o) in out.chunks_exact_mut(3).enumerate() {
        let pair = &row[x / 2 * 4..x / 2 * 4 + 4];
        let (c, d, e) = (pair[(x % 2) * 2] as i32 - 16, pair[1] as i32 - 128, pair[3] as i32 - 128);
        o[0] = clip(298 * c + 409 * e + 128);
        o[1] = clip(298 * c - 100 * d - 208 * e + 128);
        o[2] = clip(298 * c + 516 * d + 128);
    }
}

/// Whether `src_len` bytes hold a `width` x `height` frame of `format` with rows `stride`
/// apart: what [`convert`] checks of its source, for a caller that must know before it
/// commits to the destination.
pub fn fits(format: Format, src_len: usize, width: usize, height: usize, stride: usize) -> Result<(), PixError> {
    let bayer = matches!(format, Format::Bayer(_));
    let odd_yuyv = format == Format::Yuyv && width % 2 == 1;
    if width == 0 || height == 0 || (bayer && (width < 2 || height < 2)) || odd_yuyv {
        return Err(PixError::Size { format, width, height });
    }
    let row = format.row_bytes(width);
    if stride < row {
        return Err(PixError::ShortStride { format, width, row, stride });
    }
    let need = stride * (height - 1) + row;
    if src_len < need {
        return Err(PixError::ShortSource { format, width, height, stride, need, got: src_len });
    }
    Ok(())
}

fn check(
    format: Format,
    src: &[u8],
    width: usize,
    height: usize,
    stride: usize,
    out: &Output<'_>,
) -> Result<(), PixError> {
    fits(format, src.len(), width, height, stride)?;
    let channels = out.channels();
    if out.len() != width * height * channels {
        return Err(PixError::Destination { width, height, channels, need: width * height * channels, got: out.len() });
    }
    Ok(())
}
