//! Desired features from a pose: the target's model points seen from the camera, each one
//! checked to be in front of it and inside the image, so that a goal the camera cannot see is
//! refused before it is taken.

use crate::camera::PinholeCamera;
use crate::feature::PointFeature;
use nalgebra::{Isometry3, Point2, Point3};

/// Why a goal cannot be seen.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
pub enum Invisible {
    /// Model point `index` (from 0) lies at depth `depth` m, at or behind the camera.
    #[error("point {} of the target would be at depth {depth:.3} m, behind the camera", index + 1)]
    Behind {
        /// The model point, from 0.
        index: usize,
        /// Its depth in the camera frame, m.
        depth: f64,
    },
    /// Model point `index` would appear at `pixel`, outside the image less the margin.
    #[error(
        "point {} of the target would be at ({:.1}, {:.1}) px, outside the {width}x{height} image less its {margin} px margin",
        index + 1, pixel.x, pixel.y
    )]
    Outside {
        /// The model point, from 0.
        index: usize,
        /// Where it would appear, px.
        pixel: Point2<f64>,
        /// The image width, px.
        width: usize,
        /// The image height, px.
        height: usize,
        /// The margin kept clear at the borders, px.
        margin: f64,
    },
}

/// Projects `model` (target frame) seen at `pose` (target in the camera frame) into `pixels`
/// and `features` (normalised, with depth), one per model point; refused when a point is
/// behind the camera or within `margin` px of the `width` x `height` image's border. Nothing
/// allocates; `pixels` and `features` must be as long as `model`.
///
/// ```
/// use nalgebra::{Isometry3, Point2, Point3, Vector3};
/// use servo::{PinholeCamera, PointFeature, visibility::{project_visible, Invisible}};
/// let camera = PinholeCamera::ideal(800.0, 800.0, 319.5, 239.5).unwrap();
/// let model = [Point3::new(-0.05, -0.05, 0.0), Point3::new(0.05, 0.05, 0.0)];
/// let (mut px, mut f) = ([Point2::origin(); 2], [PointFeature { n: Point2::origin(), z: 1.0 }; 2]);
/// let ahead = Isometry3::translation(0.0, 0.0, 0.4);
/// project_visible(&camera, &model, &ahead, 640, 480, 10.0, &mut px, &mut f).unwrap();
/// assert!((px[1].x - 419.5).abs() < 1e-9 && (f[1].z - 0.4).abs() < 1e-12);
/// let aside = Isometry3::translation(0.3, 0.0, 0.4);
/// assert!(matches!(project_visible(&camera, &model, &aside, 640, 480, 10.0, &mut px, &mut f), Err(Invisible::Outside { .. })));
/// ```
#[allow(clippy::too_many_arguments)]
pub fn project_visible(
    camera: &PinholeCamera,
    model: &[Point3<f64>],
    pose: &Isometry3<f64>,
    width: usize,
    height: usize,
    margin: f64,
    pixels: &mut [Point2<f64>],
    features: &mut [PointFeature],
) -> Result<(), Invisible> {
    for (index, m) in model.iter().enumerate() {
        let p = pose * m;
        if !(p.z.is_finite() && p.z > 0.0) {
            return Err(Invisible::Behind { index, depth: p.z });
        }
        let n = Point2::new(p.x / p.z, p.y / p.z);
        let pixel = camera.pixel(n);
        if !in_image(pixel, width, height, margin) {
            return Err(Invisible::Outside { index, pixel, width, height, margin });
        }
        pixels[index] = pixel;
        features[index] = PointFeature { n, z: p.z };
    }
    Ok(())
}

/// Whether `pixel` lies in a `width` x `height` image at least `margin` px from its border
/// (pixel centres at integers, so the last column is `width - 1`).
pub fn in_image(pixel: Point2<f64>, width: usize, height: usize, margin: f64) -> bool {
    let inside = |v: f64, size: usize| v.is_finite() && v >= margin && v <= size as f64 - 1.0 - margin;
    inside(pixel.x, width) && inside(pixel.y, height)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_point_behind_the_camera_is_named() {
        let camera = PinholeCamera::ideal(800.0, 800.0, 319.5, 239.5).unwrap();
        let model = [Point3::new(0.0, 0.0, 0.0), Point3::new(0.0, 0.0, 0.5)];
        let (mut px, mut f) = ([Point2::origin(); 2], [PointFeature { n: Point2::origin(), z: 1.0 }; 2]);
        // Point 2 lies 0.5 m along the target's z, which faces the camera: 0.1 m behind it.
        let pose =
            Isometry3::translation(0.0, 0.0, 0.4) * Isometry3::rotation(nalgebra::Vector3::y() * std::f64::consts::PI);
        let e = project_visible(&camera, &model, &pose, 640, 480, 0.0, &mut px, &mut f).unwrap_err();
        assert!(matches!(e, Invisible::Behind { index: 1, depth } if (depth + 0.1).abs() < 1e-9), "{e:?}");
        assert_eq!(e.to_string(), "point 2 of the target would be at depth -0.100 m, behind the camera");
    }
}
