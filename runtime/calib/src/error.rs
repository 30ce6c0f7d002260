//! Calibration errors.

use thiserror::Error;

/// Why a calibration was refused.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum CalibError {
    /// Not enough data.
    #[error("{what}: {got}, need {need}")]
    TooFew {
        /// What there is too little of (views, corners).
        what: &'static str,
        /// How many there are.
        got: usize,
        /// How many the method needs.
        need: usize,
    },
    /// The data does not determine the answer.
    #[error("degenerate input: {0}")]
    Degenerate(String),
    /// The board was not found in a view.
    #[error("board not found: {0}")]
    NotFound(String),
    /// Inputs that do not belong together.
    #[error("inconsistent input: {0}")]
    Inconsistent(String),
}
