//! EDPS's pyramid support: an edge of the full frame is kept only where every coarser level of
//! a mean pyramid sees an edge too, so that texture and noise, which averaging removes, do not
//! reach hysteresis while the edges that survive keep the full frame's position.
//!
//! Source: R. Wang, "Edge detection with image pyramid", lecture notes of E161 (Harvey Mudd
//! College), <https://pages.hmc.edu/ruye/e161/lectures/edge_detection/node2.html>: build a
//! pyramid of 2x2 averages; at a level where noise is suppressed but the major edges remain,
//! take the pixels whose gradient exceeds that level's threshold, and recursively check their
//! four children on the next finer level against its threshold, down to the full frame. The
//! EDPS baseline of Yan & Mokri (2025) is "edge detection based on a pyramid structure"; its own
//! description is not published in more detail. What is chosen here, and why:
//! - the gradient on every level is the Sobel magnitude |gx| + |gy| of the level's means (the
//!   averaging is the smoothing), and each level's threshold is Otsu's two-class split of its
//!   magnitudes, as no threshold rule is given;
//! - a child is checked when its parent or one of the parent's eight neighbours is an edge: an
//!   edge falling on the border between two parents would otherwise be lost to the 2x2 grid;
//! - on the full frame the edges are BFS-Canny's (non-maximum suppression and hysteresis with its
//!   thresholds), restricted to the pyramid's support, so that edges are one pixel thin and
//!   chains can be traced as for every other detector;
//! - [`DEFAULT_LEVELS`] levels above the frame (a quarter of its resolution at the top), fewer
//!   where the top would be under 8 pixels on a side.

use crate::gradient::{Norm, magnitude, sobel_at};
use crate::image::{Frame, Plane};
use crate::otsu::otsu2;
use rayon::prelude::*;

/// Which of the frame's suppressed edges hysteresis may take.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum EdgeSupport {
    /// All of them (every detector but EDPS).
    #[default]
    All,
    /// Those a mean pyramid of `levels` levels above the frame supports (EDPS).
    Pyramid {
        /// Levels above the frame, 1 to [`MAX_LEVELS`].
        levels: u8,
    },
}

impl EdgeSupport {
    /// Checks the level count.
    pub fn validate(self) -> Result<(), crate::VisionError> {
        match self {
            EdgeSupport::Pyramid { levels } if !(1..=MAX_LEVELS).contains(&levels) => {
                Err(crate::error::invalid("pyramid levels", levels, "1 to 6"))
            }
            _ => Ok(()),
        }
    }
}

/// Levels above the frame by default.
pub const DEFAULT_LEVELS: u8 = 2;
/// The most levels above the frame.
pub const MAX_LEVELS: u8 = 6;
/// The smallest side of the top level, pixels.
const MIN_TOP_SIDE: usize = 8;
/// Sobel |gx| + |gy| of 8-bit means stays below this.
const MAG_BINS: usize = 2048;

/// The pyramid's buffers, kept from frame to frame (a frame of the same size allocates nothing).
#[derive(Default)]
pub struct Pyramid {
    /// Means of level 1, 2, ... (index 0 is level 1).
    means: Vec<Plane<u8>>,
    /// Sobel magnitudes of each level.
    mags: Vec<Plane<u16>>,
    /// Edge support of each level (1 where supported).
    on: Vec<Plane<u8>>,
}

impl Pyramid {
    /// Levels above a `w` x `h` frame that fit, at most `levels`.
    pub fn levels_for(w: usize, h: usize, levels: u8) -> usize {
        (1..=levels.min(MAX_LEVELS) as usize).take_while(|&k| (w >> k).min(h >> k) >= MIN_TOP_SIDE).count()
    }

    /// Sizes the buffers for `levels` levels above a `w` x `h` frame.
    pub fn prepare(&mut self, w: usize, h: usize, levels: u8) {
        let n = Self::levels_for(w, h, levels);
        self.means.resize_with(n, Plane::default);
        self.mags.resize_with(n, Plane::default);
        self.on.resize_with(n, Plane::default);
        for k in 0..n {
            let (lw, lh) = (w >> (k + 1), h >> (k + 1));
            self.means[k].resize(lw, lh);
            self.mags[k].resize(lw, lh);
            self.on[k].resize(lw, lh);
        }
    }

    /// Builds the pyramid of `frame` (grey, as `colour::grey`, for RGB) and its support, then zeroes the magnitudes
    /// in `suppressed` (the frame's non-maximum suppression) that no coarser level supports.
    /// Returns the levels used (0: the frame is too small for one, nothing is removed).
    pub fn restrict(&mut self, frame: Frame<'_>, levels: u8, suppressed: &mut Plane<u16>) -> usize {
        let (w, h) = frame.size();
        self.prepare(w, h, levels);
        let n = self.means.len();
        if n == 0 {
            return 0;
        }
        halve_frame(frame, &mut self.means[0]);
        for k in 1..n {
            let (fine, coarse) = self.means.split_at_mut(k);
            halve(&fine[k - 1], &mut coarse[0]);
        }
        // Each level's threshold: a magnitude above it is an edge there.
        let mut thresholds = [0u16; MAX_LEVELS as usize];
        for ((means, mags), t) in self.means.iter().zip(&mut self.mags).zip(&mut thresholds) {
            sobel(means, mags);
            *t = otsu_threshold(mags);
        }
        // From the top down: an edge on a level is one above its threshold under a supported
        // parent (the top has no parent).
        for k in (0..n).rev() {
            let t = thresholds[k];
            let (finer, coarser) = self.on.split_at_mut(k + 1);
            let on = &mut finer[k];
            let mag = &self.mags[k];
            let parent = coarser.first();
            let lw = on.width();
            on.as_mut_slice().par_chunks_mut(lw).enumerate().for_each(|(y, row)| {
                let m = mag.row(y);
                for (x, o) in row.iter_mut().enumerate() {
                    *o = u8::from(m[x] > t && parent.is_none_or(|p| near(p, x / 2, y / 2)));
                }
            });
        }
        let top = &self.on[0];
        let w = suppressed.width();
        suppressed.as_mut_slice().par_chunks_mut(w).enumerate().for_each(|(y, row)| {
            for (x, v) in row.iter_mut().enumerate() {
                if *v != 0 && !near(top, x / 2, y / 2) {
                    *v = 0;
                }
            }
        });
        n
    }
}

/// Whether `p` holds a supported pixel at (x, y) or one of its eight neighbours (coordinates
/// past the plane's end are its last row or column: a frame of odd size has one more).
fn near(p: &Plane<u8>, x: usize, y: usize) -> bool {
    let (w, h) = (p.width(), p.height());
    let (x, y) = (x.min(w - 1), y.min(h - 1));
    (y.saturating_sub(1)..=(y + 1).min(h - 1))
        .any(|yy| p.row(yy)[x.saturating_sub(1)..=(x + 1).min(w - 1)].iter().any(|&v| v != 0))
}

/// The means of 2x2 blocks of the frame (grey of RGB, as `colour::grey`) into `out` (sized already).
fn halve_frame(frame: Frame<'_>, out: &mut Plane<u8>) {
    let w = out.width();
    let lightness = crate::colour::lightness_table();
    out.as_mut_slice().par_chunks_mut(w).enumerate().for_each(|(y, row)| match frame {
        Frame::Grey(v) => mean_row(v.row(2 * y), v.row(2 * y + 1), row, level),
        Frame::Rgb(v) => mean_row(v.row(2 * y), v.row(2 * y + 1), row, |r, x| {
            crate::colour::grey_in(lightness, r[3 * x], r[3 * x + 1], r[3 * x + 2]) as u32
        }),
    });
}

/// The means of 2x2 blocks of `src` into `out` (sized already).
fn halve(src: &Plane<u8>, out: &mut Plane<u8>) {
    let w = out.width();
    out.as_mut_slice()
        .par_chunks_mut(w)
        .enumerate()
        .for_each(|(y, row)| mean_row(src.row(2 * y), src.row(2 * y + 1), row, level));
}

/// Pixel `x` of a grey row.
fn level(r: &[u8], x: usize) -> u32 {
    r[x] as u32
}

/// A row of means of 2x2 blocks from rows `a` and `b`, `value(r, x)` the level of pixel `x` of
/// row `r`.
fn mean_row(a: &[u8], b: &[u8], row: &mut [u8], value: impl Fn(&[u8], usize) -> u32) {
    for (x, o) in row.iter_mut().enumerate() {
        let s = value(a, 2 * x) + value(a, 2 * x + 1) + value(b, 2 * x) + value(b, 2 * x + 1);
        *o = ((s + 2) / 4) as u8;
    }
}

/// Sobel |gx| + |gy| of `src` into `out` (sized already); the one-pixel frame is 0.
fn sobel(src: &Plane<u8>, out: &mut Plane<u16>) {
    let (w, h) = (src.width(), src.height());
    out.as_mut_slice().par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        row.fill(0);
        if y == 0 || y + 1 == h {
            return;
        }
        let (a, b, c) = (src.row(y - 1), src.row(y), src.row(y + 1));
        for (x, o) in row.iter_mut().enumerate().take(w - 1).skip(1) {
            let (gx, gy) = sobel_at(a, b, c, x);
            *o = magnitude(gx, gy, Norm::L1);
        }
    });
}

/// Otsu's two-class threshold of a level's magnitudes (edges are above it); above every
/// magnitude when the level is flat.
fn otsu_threshold(mags: &Plane<u16>) -> u16 {
    let mut counts = [0u32; MAG_BINS];
    for &m in mags.as_slice() {
        counts[(m as usize).min(MAG_BINS - 1)] += 1;
    }
    otsu2(&counts).map_or(u16::MAX, |t| t as u16)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::GreyView;

    #[test]
    fn a_step_is_supported_on_every_level_and_texture_away_from_it_is_not() {
        // A vertical step at x = 64 on the left half, fine checkerboard texture on the right
        // quarter (2x2 squares: averaged away at level 1).
        let (w, h) = (160usize, 96usize);
        let px: Vec<u8> = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                if x >= 120 {
                    if (x / 2 + y / 2) % 2 == 0 { 60 } else { 190 }
                } else if x < 64 {
                    50
                } else {
                    200
                }
            })
            .collect();
        let frame = Frame::Grey(GreyView::new(&px, w, h, w).unwrap());
        let mut s = Plane::<u16>::new(w, h);
        // Everything "survived" suppression: what the support keeps is what it supports.
        s.as_mut_slice().fill(1);
        let mut p = Pyramid::default();
        assert_eq!(p.restrict(frame, 2, &mut s), 2);
        let kept = |x: usize| (1..h - 1).all(|y| s.get(x, y) != 0);
        assert!(kept(63) && kept(64), "the step's pixels are kept");
        assert!((130..150).all(|x| (8..h - 8).all(|y| s.get(x, y) == 0)), "the texture is removed");
        assert!((10..50).all(|x| s.get(x, 40) == 0), "the flat part is removed");
        // A flat frame has no support; a level needs 8 pixels a side.
        let flat = vec![0u8; 20 * 20];
        let mut t = Plane::<u16>::new(20, 20);
        t.as_mut_slice().fill(1);
        assert_eq!(p.restrict(Frame::Grey(GreyView::new(&flat, 20, 20, 20).unwrap()), 2, &mut t), 1);
        assert!(t.as_slice().iter().all(|&v| v == 0));
        assert_eq!(Pyramid::levels_for(15, 40, 2), 0);
        assert_eq!(Pyramid::levels_for(4096, 2160, 6), 6);
        assert_eq!(Pyramid::levels_for(100, 40, 6), 2);
    }
}
