//! Configuration errors.

use thiserror::Error;

/// Why a configuration was refused.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{file}: cannot read: {message}")]
    Io {
        /// The file.
        file: String,
        /// What went wrong.
        message: String,
    },
    /// Not valid TOML, an unknown key, a missing key or a value of the wrong type.
    #[error("{file}: {message}")]
    Parse {
        /// The file.
        file: String,
        /// What went wrong.
        message: String,
    },
    /// A value outside its allowed range.
    #[error("{file}: `{key}` = {value}: expected {expected}")]
    Invalid {
        /// The file.
        file: String,
        /// The dotted key.
        key: String,
        /// The value found.
        value: String,
        /// What was expected.
        expected: String,
    },
}
