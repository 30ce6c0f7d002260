//! Errors of the servo library.

use thiserror::Error;

/// A camera, gain or task that cannot be used.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ServoError {
    /// A parameter is out of range.
    #[error("parameter `{name}` = {value}: expected {expected}")]
    BadParameter {
        /// The parameter.
        name: &'static str,
        /// The value found.
        value: f64,
        /// What was expected.
        expected: &'static str,
    },
    /// Current and desired features do not pair up.
    #[error("{current} current features for {desired} desired ones: they must pair up one to one")]
    FeatureCount {
        /// How many current features.
        current: usize,
        /// How many desired features.
        desired: usize,
    },
    /// A feature lies at or behind the camera.
    #[error("feature {index} has depth {depth} m: points must lie in front of the camera")]
    BehindCamera {
        /// The feature, from 0.
        index: usize,
        /// Its depth, m.
        depth: f64,
    },
}

pub(crate) fn bad(name: &'static str, value: f64, expected: &'static str) -> ServoError {
    ServoError::BadParameter { name, value, expected }
}
