//! What the gradient of a colour frame is taken on, and the conversions that give its planes:
//! grey (the lightness of BT.601 luma), the R, G, B channels, or CIELAB.

use crate::error::{VisionError, invalid};
use crate::image::{Plane, RgbView};
use rayon::prelude::*;
use std::sync::LazyLock;

/// The planes an RGB frame's gradient is taken on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Colour {
    /// Lightness only: the frame becomes one grey plane (see [`grey`]).
    Grey,
    /// Di Zenzo's gradient of the R, G and B channels.
    Rgb,
    /// Di Zenzo's gradient of CIELAB (D65): lightness, and the chroma axes a*, b* with their
    /// differences weighted `chroma` times a lightness difference.
    Lab {
        /// Weight of a chroma difference against the same difference in L*.
        chroma: f32,
    },
}

impl Default for Colour {
    /// CIELAB with chroma weighted [`DEFAULT_CHROMA`].
    fn default() -> Self {
        Colour::Lab { chroma: DEFAULT_CHROMA }
    }
}

/// The default chroma weight: the best of the BSDS500 benchmark (see `bench/RESULTS.md`).
pub const DEFAULT_CHROMA: f32 = 2.0;

impl Colour {
    /// Every kind with its name, as users spell it.
    pub const NAMES: [&'static str; 3] = ["grey", "rgb", "lab"];

    /// The kind called `name`, Lab with `chroma`.
    pub fn from_name(name: &str, chroma: f32) -> Option<Colour> {
        match name {
            "grey" => Some(Colour::Grey),
            "rgb" => Some(Colour::Rgb),
            "lab" => Some(Colour::Lab { chroma }),
            _ => None,
        }
    }

    /// The kind's name.
    pub fn name(self) -> &'static str {
        match self {
            Colour::Grey => "grey",
            Colour::Rgb => "rgb",
            Colour::Lab { .. } => "lab",
        }
    }

    /// Checks the chroma weight.
    pub fn validate(self) -> Result<(), VisionError> {
        match self {
            Colour::Lab { chroma } if !(0.0..=MAX_CHROMA).contains(&chroma) => Err(invalid("chroma", chroma, "0 to 8")),
            _ => Ok(()),
        }
    }

    /// How Di Zenzo's tensor weighs the three planes (`None` for grey).
    pub(crate) fn weights(self) -> Option<ChannelWeights> {
        match self {
            Colour::Grey => None,
            // A grey image (R = G = B) keeps its grey magnitude.
            Colour::Rgb => Some(ChannelWeights { w: [1.0; 3], divisor: 3.0 }),
            // The planes' units: 1/2.55 of L*, one of a* and of b*.
            Colour::Lab { chroma } => {
                let k = (chroma * LIGHTNESS_SCALE) * (chroma * LIGHTNESS_SCALE);
                Some(ChannelWeights { w: [1.0, k, k], divisor: 1.0 })
            }
        }
    }
}

/// The largest chroma weight accepted.
pub const MAX_CHROMA: f32 = 8.0;

/// Di Zenzo's tensor Σ_c w_c ∇I_c ∇I_cᵀ over three planes; the magnitude is sqrt(λ / divisor).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ChannelWeights {
    /// Weight of each plane.
    pub w: [f32; 3],
    /// Divides the largest eigenvalue before its root.
    pub divisor: f32,
}

/// BT.601 luma in 8-bit fixed point, the one the camera's conversions use too.
pub use pixfmt::luma;

/// 8-bit L* (2.55 L*, as [`lab`]) of each sRGB grey level.
static LIGHTNESS: LazyLock<[u8; 256]> = LazyLock::new(|| std::array::from_fn(|v| lab([v as u8; 3])[0]));

/// The CIE lightness of each grey level read as an sRGB grey: 8-bit L* (2.55 L*), the table
/// [`grey`] looks luma up in (the GPU path uploads it).
pub fn lightness_table() -> &'static [u8; 256] {
    &LIGHTNESS
}

/// The grey an RGB pixel becomes: the CIE lightness L* of its BT.601 luma, 8-bit (2.55 L*).
/// Lightness spaces visible contrast evenly, dark or bright: on BSDS500 (`bench/bsds.sh`) it
/// scores ODS 0.603 where luma scored 0.599, both halves of the set alike. L* of the luma
/// rather than of the luminance (0.604) so that it is one table lookup, on the GPU too. A
/// grey frame's levels are taken as they come: the camera's gamma decides them.
///
/// ```
/// use vision::colour::{grey, lab};
/// assert_eq!(grey(0, 0, 0), 0);
/// assert_eq!(grey(255, 255, 255), 255);
/// // A grey pixel becomes its lightness.
/// assert_eq!(grey(100, 100, 100), lab([100; 3])[0]);
/// ```
#[inline]
pub fn grey(r: u8, g: u8, b: u8) -> u8 {
    grey_in(&LIGHTNESS, r, g, b)
}

/// [`grey`] with the [`lightness_table`] at hand: loops over a frame take the table once,
/// not through its lazy initialisation's check at every pixel.
#[inline(always)]
pub(crate) fn grey_in(lightness: &[u8; 256], r: u8, g: u8, b: u8) -> u8 {
    lightness[luma(r, g, b) as usize]
}

/// Converts an RGB view to grey (see [`grey`]) into `out` (resized to the view's size), rows
/// in parallel.
pub fn rgb_to_grey(src: &RgbView<'_>, out: &mut Plane<u8>) {
    out.resize(src.width(), src.height());
    let w = src.width();
    let lightness = lightness_table();
    out.as_mut_slice().par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (o, px) in row.iter_mut().zip(src.row(y).chunks_exact(3)) {
            *o = grey_in(lightness, px[0], px[1], px[2]);
        }
    });
}

/// Sizes three planes to `src` and fills them a row at a time, rows in parallel:
/// `fill(y, p, q, r)` writes row y of each.
fn fill_planes(
    src: &RgbView<'_>,
    out: &mut [Plane<u8>; 3],
    fill: impl Fn(usize, &mut [u8], &mut [u8], &mut [u8]) + Sync,
) {
    let (w, h) = (src.width(), src.height());
    let [p, q, r] = out;
    for plane in [&mut *p, &mut *q, &mut *r] {
        plane.resize(w, h);
    }
    p.as_mut_slice()
        .par_chunks_mut(w)
        .zip(q.as_mut_slice().par_chunks_mut(w))
        .zip(r.as_mut_slice().par_chunks_mut(w))
        .enumerate()
        .for_each(|(y, ((p, q), r))| fill(y, p, q, r));
}

/// Splits an RGB view into three grey planes, rows in parallel.
pub fn split_channels(src: &RgbView<'_>, out: &mut [Plane<u8>; 3]) {
    fill_planes(src, out, |y, r, g, b| {
        for (x, px) in src.row(y).chunks_exact(3).enumerate() {
            (r[x], g[x], b[x]) = (px[0], px[1], px[2]);
        }
    });
}

/// 8-bit L* is L* times this (0 to 255).
pub const LIGHTNESS_SCALE: f32 = 2.55;
/// 8-bit a* and b* are a* and b* plus this (sRGB's gamut spans a* -86.2 to 98.3, b* -107.9 to
/// 94.5).
pub const CHROMA_OFFSET: f32 = 128.0;

/// sRGB's 8-bit values, linearised (IEC 61966-2-1).
static LINEAR: LazyLock<[f32; 256]> = LazyLock::new(|| {
    std::array::from_fn(|v| {
        let c = v as f64 / 255.0;
        (if c <= 0.04045 { c / 12.92 } else { ((c + 0.055) / 1.055).powf(2.4) }) as f32
    })
});

/// Linear sRGB to XYZ (D65), each row divided by the white point's value, so white is (1, 1, 1).
const TO_XYZ_WHITE: [[f32; 3]; 3] = [
    [0.412_456_4 / 0.950_47, 0.357_576_1 / 0.950_47, 0.180_437_5 / 0.950_47],
    [0.212_672_9, 0.715_152_2, 0.072_175],
    [0.019_333_9 / 1.088_83, 0.119_192 / 1.088_83, 0.950_304_1 / 1.088_83],
];

/// The cube root of x in [(6/29)³, 2], within 2e-6 of it (a hundredth of an 8-bit level): a
/// first guess from the exponent (within 4%), then two Newton steps, each squaring the relative
/// error; branch-free so that a block of pixels vectorises.
#[inline]
fn cbrt(x: f32) -> f32 {
    let mut y = f32::from_bits(x.to_bits() / 3 + 0x2a50_8935);
    for _ in 0..2 {
        y = (2.0 * y + x / (y * y)) * (1.0 / 3.0);
    }
    y
}

/// CIELAB's f(t): the cube root above (6/29)³, a line below it.
#[inline]
fn lab_f(t: f32) -> f32 {
    const EPSILON: f32 = 216.0 / 24389.0;
    let line = t * (841.0 / 108.0) + 4.0 / 29.0;
    // The root of the clamped value: a t of 0 would divide by zero in the Newton step.
    let root = cbrt(t.max(EPSILON));
    if t > EPSILON { root } else { line }
}

/// 8-bit CIELAB of a linear sRGB colour (see [`lab`]).
#[inline]
fn lab_of_linear(c: [f32; 3]) -> [u8; 3] {
    let [fx, fy, fz] = TO_XYZ_WHITE.map(|row| lab_f(row[0] * c[0] + row[1] * c[1] + row[2] * c[2]));
    // Rounded by the float adder: 1.5·2^23 leaves the integer nearest to v (ties to even) in the
    // low bits. Saturating casts do not vectorise; this does.
    let to_u8 = |v: f32| (v.clamp(0.0, 255.0) + 12_582_912.0).to_bits() as u8;
    [
        to_u8((116.0 * fy - 16.0) * LIGHTNESS_SCALE),
        to_u8(500.0 * (fx - fy) + CHROMA_OFFSET),
        to_u8(200.0 * (fy - fz) + CHROMA_OFFSET),
    ]
}

/// 8-bit CIELAB (D65) of an 8-bit sRGB colour, as image libraries store it: 2.55 L*, a* + 128,
/// b* + 128, rounded and clamped to 0..=255.
#[inline]
pub fn lab(rgb: [u8; 3]) -> [u8; 3] {
    lab_of_linear(rgb.map(|v| LINEAR[v as usize]))
}

/// Pixels converted together: the table lookups first, then the arithmetic, free of lookups,
/// over whole arrays, so that it can vectorise.
const LAB_BLOCK: usize = 64;

/// Converts an RGB view to three 8-bit CIELAB planes (see [`lab`]), rows in parallel.
pub fn rgb_to_lab(src: &RgbView<'_>, out: &mut [Plane<u8>; 3]) {
    let lin = &*LINEAR;
    fill_planes(src, out, |y, l, a, b| {
        #[cfg(target_arch = "x86_64")]
        if crate::avx512() {
            // SAFETY: the CPU has AVX-512 F and BW (checked just above).
            return unsafe { lab_row_512(lin, src.row(y), l, a, b) };
        } else if crate::avx2() {
            // SAFETY: the CPU has the features `crate::avx2` checks (just above).
            return unsafe { lab_row_256(lin, src.row(y), l, a, b) };
        }
        lab_row(lin, src.row(y), l, a, b)
    });
}

simd_form!(
    fn(lin: &[f32; 256], px: &[u8], l: &mut [u8], a: &mut [u8], b: &mut [u8]) = lab_row;
    /// [`lab_row`] in 16-lane vectors. Every operation is IEEE's, lane by lane, whatever the
    /// width, so the bytes are the same.
    avx512 lab_row_512,
    /// [`lab_row`] in 8-lane vectors (AVX2), the same bytes.
    avx2 lab_row_256
);

/// One row of [`rgb_to_lab`]: interleaved 8-bit RGB `px` into the rows of L*, a* and b*.
#[inline(always)]
fn lab_row(lin: &[f32; 256], px: &[u8], l: &mut [u8], a: &mut [u8], b: &mut [u8]) {
    let (mut r, mut g, mut bl) = ([0f32; LAB_BLOCK], [0f32; LAB_BLOCK], [0f32; LAB_BLOCK]);
    let blocks =
        px.chunks(3 * LAB_BLOCK).zip(l.chunks_mut(LAB_BLOCK)).zip(a.chunks_mut(LAB_BLOCK)).zip(b.chunks_mut(LAB_BLOCK));
    for (((px, l), a), b) in blocks {
        for (((px, r), g), bl) in px.chunks_exact(3).zip(&mut r).zip(&mut g).zip(&mut bl) {
            (*r, *g, *bl) = (lin[px[0] as usize], lin[px[1] as usize], lin[px[2] as usize]);
        }
        for (((l, a), b), ((&r, &g), &bl)) in l.iter_mut().zip(a).zip(b).zip(r.iter().zip(&g).zip(&bl)) {
            [*l, *a, *b] = lab_of_linear([r, g, bl]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cube_root_is_within_two_millionths_over_its_range() {
        let mut x = 216.0f32 / 24389.0;
        while x <= 2.0 {
            let exact = (x as f64).cbrt();
            let got = cbrt(x) as f64;
            assert!((got - exact).abs() <= 2e-6 * exact, "cbrt({x}) = {got}, exact {exact}");
            x = f32::from_bits(x.to_bits() + 997);
        }
    }

    #[test]
    fn planes_of_a_frame_are_the_lab_of_each_pixel() {
        let mut rng = ravs_tests::Rng(3);
        // Rows of whole blocks, a ragged last block, and shorter than one block.
        for (w, h) in [(128, 16), (201, 17), (17, 16)] {
            let px: Vec<u8> = (0..3 * w * h).map(|_| rng.below(256) as u8).collect();
            let mut out: [Plane<u8>; 3] = Default::default();
            rgb_to_lab(&RgbView::new(&px, w, h, 3 * w).unwrap(), &mut out);
            for (i, rgb) in px.chunks_exact(3).enumerate() {
                let got = [0, 1, 2].map(|c| out[c].as_slice()[i]);
                assert_eq!(got, lab([rgb[0], rgb[1], rgb[2]]), "{w}x{h}, pixel {i}");
            }
        }
    }
}
