//! Errors of the kinematics library.

use thiserror::Error;

/// A chain or limit description that cannot be used.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum KinematicsError {
    /// A DH parameter is not a finite number.
    #[error("joint {joint}: DH parameter `{name}` = {value} is not finite")]
    NotFinite {
        /// The joint, from 1.
        joint: usize,
        /// The parameter.
        name: &'static str,
        /// The value found.
        value: f64,
    },
    /// A joint limit is out of range.
    #[error("joint {joint}: {what}")]
    BadLimit {
        /// The joint, from 1.
        joint: usize,
        /// What is wrong.
        what: String,
    },
    /// A solver parameter is out of range.
    #[error("parameter `{name}` = {value}: expected {expected}")]
    BadParameter {
        /// The parameter.
        name: &'static str,
        /// The value found.
        value: f64,
        /// What was expected.
        expected: &'static str,
    },
}
