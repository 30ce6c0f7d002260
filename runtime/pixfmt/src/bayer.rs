//! Bayer mosaics: bilinear demosaicing to RGB, and its BT.601 luma.

/// Which colour the 2x2 cell's top-left pixel has, and the rest by the PFNC name: `Rg` is
/// R G on even rows, G B on odd ones.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BayerOrder {
    /// R G / G B.
    Rg,
    /// G B / R G.
    Gb,
    /// G R / B G.
    Gr,
    /// B G / G R.
    Bg,
}

/// 0 red, 1 green, 2 blue.
type Channel = usize;

impl BayerOrder {
    /// The colour of pixel (x, y).
    #[inline]
    pub fn channel(self, x: usize, y: usize) -> Channel {
        let cell = match self {
            BayerOrder::Rg => [[0, 1], [1, 2]],
            BayerOrder::Gb => [[1, 2], [0, 1]],
            BayerOrder::Gr => [[1, 0], [2, 1]],
            BayerOrder::Bg => [[2, 1], [1, 0]],
        };
        cell[y % 2][x % 2]
    }
}

/// Pixel x's R, G and B from the rows above, at and below it (mirrored at the frame's
/// edges): its own value, and the mean of its nearest neighbours of each other colour.
#[inline]
fn rgb_at(order: BayerOrder, y: usize, [n, c, s]: [&[u8]; 3], x: usize) -> [u8; 3] {
    let w = c.len();
    let (l, r) = (if x == 0 { 1 } else { x - 1 }, if x + 1 == w { x - 1 } else { x + 1 });
    let mean2 = |a: u8, b: u8| (a as u16 + b as u16).div_ceil(2) as u8;
    let mean4 = |a: u8, b: u8, c: u8, d: u8| ((a as u16 + b as u16 + c as u16 + d as u16 + 2) / 4) as u8;
    let mut px = [0; 3];
    match order.channel(x, y) {
        1 => {
            // Green: the row's other colour left and right, the column's above and below.
            let row_colour = order.channel(x ^ 1, y);
            px[1] = c[x];
            px[row_colour] = mean2(c[l], c[r]);
            px[2 - row_colour] = mean2(n[x], s[x]);
        }
        own => {
            px[own] = c[x];
            px[1] = mean4(n[x], s[x], c[l], c[r]);
            px[2 - own] = mean4(n[l], n[r], s[l], s[r]);
        }
    }
    px
}

/// Demosaics row `y` (`rows`: the rows above, at and below it) into interleaved RGB.
///
/// ```
/// use pixfmt::{BayerOrder, demosaic_row};
/// // A flat grey-green field: every pixel of every colour reads 100.
/// let row = [100u8; 4];
/// let mut rgb = [0u8; 12];
/// demosaic_row(BayerOrder::Rg, 0, [&row, &row, &row], &mut rgb);
/// assert_eq!(rgb, [100; 12]);
/// ```
pub fn demosaic_row(order: BayerOrder, y: usize, rows: [&[u8]; 3], out: &mut [u8]) {
    for (x, o) in out.chunks_exact_mut(3).enumerate() {
        o.copy_from_slice(&rgb_at(order, y, rows, x));
    }
}

/// Row `y` demosaiced and turned to BT.601 luma.
pub(crate) fn luma_row(order: BayerOrder, y: usize, rows: [&[u8]; 3], out: &mut [u8]) {
    for (x, o) in out.iter_mut().enumerate() {
        let [r, g, b] = rgb_at(order, y, rows, x);
        *o = crate::luma(r, g, b);
    }
}

/// As [`luma_row`], in 16 bits.
pub(crate) fn luma16_row(order: BayerOrder, y: usize, rows: [&[u8]; 3], out: &mut [u16]) {
    for (x, o) in out.iter_mut().enumerate() {
        let [r, g, b] = rgb_at(order, y, rows, x);
        *o = crate::luma(r, g, b) as u16 * 257;
    }
}
