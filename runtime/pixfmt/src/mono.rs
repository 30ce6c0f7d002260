//! Grey formats: unpacking, and scaling to 8 or 16 bits.

use crate::Format;

/// The values of one row of a grey format, each as read (`bits` significant), in order.
#[inline]
fn values(format: Format, row: &[u8], width: usize, mut each: impl FnMut(usize, u16)) {
    match format {
        Format::Mono8 => row[..width].iter().enumerate().for_each(|(x, &v)| each(x, v as u16)),
        // YUYV's grey is its luma, every other byte.
        Format::Yuyv => row[..2 * width].chunks_exact(2).enumerate().for_each(|(x, p)| each(x, p[0] as u16)),
        Format::Mono10 | Format::Mono12 | Format::Mono16 => {
            let mask = ((1u32 << format.bits()) - 1) as u16;
            row[..2 * width]
                .chunks_exact(2)
                .enumerate()
                .for_each(|(x, p)| each(x, u16::from_le_bytes([p[0], p[1]]) & mask))
        }
        Format::Mono12p => {
            for x in 0..width {
                let b = &row[x / 2 * 3..];
                let v = if x % 2 == 0 {
                    b[0] as u16 | (b[1] as u16 & 0x0F) << 8
                } else {
                    (b[1] >> 4) as u16 | (b[2] as u16) << 4
                };
                each(x, v);
            }
        }
        Format::Mono10p => {
            // A little-endian bit stream: pixel x is bits 10x .. 10x + 9.
            for x in 0..width {
                let bit = 10 * x;
                let (i, s) = (bit / 8, bit % 8);
                let two = row[i] as u16 | (row.get(i + 1).copied().unwrap_or(0) as u16) << 8;
                each(x, (two >> s) & 0x3FF);
            }
        }
        Format::Mono10Packed | Format::Mono12Packed => {
            let low = format.bits() - 8;
            let mask = (1u16 << low) - 1;
            for x in 0..width {
                let b = &row[x / 2 * 3..];
                let (high, lows) = if x % 2 == 0 { (b[0], b[1] & 0x0F) } else { (b[2], b[1] >> 4) };
                each(x, (high as u16) << low | (lows as u16 & mask));
            }
        }
        Format::Bayer(_) | Format::Rgb8 => unreachable!("colour formats convert in their own modules"),
    }
}

/// A grey row scaled to its top 8 bits.
pub(crate) fn row_to_8(format: Format, row: &[u8], out: &mut [u8]) {
    if format == Format::Mono8 {
        out.copy_from_slice(&row[..out.len()]);
        return;
    }
    let shift = format.bits() - 8;
    values(format, row, out.len(), |x, v| out[x] = (v >> shift) as u8);
}

/// A grey row scaled to its top 8 bits, repeated in R, G and B.
pub(crate) fn row_to_8_rgb(format: Format, row: &[u8], out: &mut [u8]) {
    let shift = format.bits() - 8;
    values(format, row, out.len() / 3, |x, v| out[3 * x..3 * x + 3].fill((v >> shift) as u8));
}

/// A grey row with its top bit at bit 15, the low bits repeating the high ones (so that
/// black is 0 and white 0xFFFF at every depth).
pub(crate) fn row_to_16(format: Format, row: &[u8], out: &mut [u16]) {
    let bits = format.bits();
    values(format, row, out.len(), |x, v| {
        let mut w = (v as u32) << (16 - bits);
        let mut filled = bits;
        while filled < 16 {
            w |= w >> filled;
            filled *= 2;
        }
        out[x] = w as u16;
    });
}
