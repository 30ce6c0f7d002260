//! Undistortion of whole images by a precomputed remap: for every pixel of the undistorted
//! image (the same intrinsics, no distortion), where to sample the distorted one. Built once
//! per camera; applying it allocates nothing. Points are undistorted by
//! [`servo::PinholeCamera::normalise`].

use servo::PinholeCamera;

/// A precomputed undistortion map.
pub struct Remap {
    width: usize,
    height: usize,
    /// Source position (x, y) per destination pixel, row by row.
    map: Vec<(f32, f32)>,
}

impl Remap {
    /// The map for `camera` at `width` x `height`.
    pub fn new(camera: &PinholeCamera, width: usize, height: usize) -> Self {
        let mut map = Vec::with_capacity(width * height);
        for v in 0..height {
            for u in 0..width {
                let p = camera.pixel(camera.unapply_k(nalgebra::Point2::new(u as f64, v as f64)));
                map.push((p.x as f32, p.y as f32));
            }
        }
        Self { width, height, map }
    }

    /// Undistorts the grey image `src` into `dst` (both `width * height`), bilinearly; pixels
    /// whose source lies outside the image become `fill`.
    pub fn apply(&self, src: &[u8], dst: &mut [u8], fill: u8) {
        let (w, h) = (self.width, self.height);
        assert!(src.len() == w * h && dst.len() == w * h, "images of the map's size");
        for (d, &(x, y)) in dst.iter_mut().zip(&self.map) {
            if !(x >= 0.0 && y >= 0.0 && x <= (w - 1) as f32 && y <= (h - 1) as f32) {
                *d = fill;
                continue;
            }
            let (x0, y0) = (x as usize, y as usize);
            let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
            let (fx, fy) = (x - x0 as f32, y - y0 as f32);
            let at = |xx: usize, yy: usize| src[yy * w + xx] as f32;
            let top = at(x0, y0) + (at(x1, y0) - at(x0, y0)) * fx;
            let bottom = at(x0, y1) + (at(x1, y1) - at(x0, y1)) * fx;
            *d = (top + (bottom - top) * fy).round() as u8;
        }
    }
}
