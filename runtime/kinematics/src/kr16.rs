//! The default arm: a KUKA KR 16-2.
//!
//! Geometry (m): a1 0.260, d1 0.675, a2 0.680, a3 0.035, d4 0.670, d6 0.158, as the issue and
//! KUKA's drawings give; the DH frames here reproduce the joint axes and zero pose of the
//! KR 16-2 description in ROS-Industrial's `kuka_experimental` (package `kuka_kr16_support`):
//! at q = 0 the arm stretches forward along x with the flange at (1.768, 0, 0.640) and its z
//! axis along x. Its axes A1, A4 and A6 turn the other way round from these DH axes
//! (A1 = −q1, A4 = −q4, A6 = −q6; A2, A3, A5 as q). Ranges and speeds are those of the KR 16-2
//! specification (as transcribed in that package): A1 ±185°, A2 −155°..+35°, A3 −130°..+154°,
//! A4 ±350°, A5 ±130°, A6 ±350°; 156, 156, 156, 330, 330 and 615 °/s. The specification gives
//! no joint accelerations: the ones here (the speed reached in 0.5 s) are a conservative choice
//! of ours, to be replaced by the cell's.

use crate::chain::{Chain, DhLink};
use crate::limits::JointLimits;
use nalgebra::Isometry3;
use std::f64::consts::FRAC_PI_2;

/// The KR 16-2's DH links.
pub fn links() -> [DhLink; 6] {
    [
        DhLink { a: 0.260, alpha: -FRAC_PI_2, d: 0.675, offset: 0.0 },
        DhLink { a: 0.680, alpha: 0.0, d: 0.0, offset: 0.0 },
        DhLink { a: 0.035, alpha: FRAC_PI_2, d: 0.0, offset: FRAC_PI_2 },
        DhLink { a: 0.0, alpha: -FRAC_PI_2, d: 0.670, offset: 0.0 },
        DhLink { a: 0.0, alpha: FRAC_PI_2, d: 0.0, offset: 0.0 },
        DhLink { a: 0.0, alpha: 0.0, d: 0.158, offset: 0.0 },
    ]
}

/// The KR 16-2's joint limits in DH joint space (A2's range, asymmetric, maps as is).
pub fn limits() -> [JointLimits; 6] {
    let deg = |v: f64| v.to_radians();
    let j = |min: f64, max: f64, speed: f64| JointLimits {
        min: deg(min),
        max: deg(max),
        velocity: deg(speed),
        acceleration: deg(speed) / 0.5,
    };
    [
        j(-185.0, 185.0, 156.0),
        j(-155.0, 35.0, 156.0),
        j(-130.0, 154.0, 156.0),
        j(-350.0, 350.0, 330.0),
        j(-130.0, 130.0, 330.0),
        j(-350.0, 350.0, 615.0),
    ]
}

/// The KR 16-2 on a base at the world origin, no tool.
pub fn chain() -> Chain {
    Chain::new(links(), limits(), Isometry3::identity(), Isometry3::identity()).expect("static parameters are valid")
}
