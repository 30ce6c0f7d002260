//! Errors of the `.mat` reader.

use thiserror::Error;

/// Why a `.mat` file could not be read.
#[derive(Debug, Error)]
pub enum MatError {
    /// The file could not be read from disk.
    #[error("cannot read file: {0}")]
    Io(#[from] std::io::Error),
    /// The 128-byte header is missing or not a MATLAB 5 header.
    #[error("not a MATLAB 5 .mat file: {0}")]
    NotMat(&'static str),
    /// An element runs past the end of its container.
    #[error("at byte {offset}: element of {needed} bytes runs past the end ({available} bytes left)")]
    Truncated {
        /// Byte offset in the file.
        offset: usize,
        /// Bytes needed.
        needed: usize,
        /// Bytes there are.
        available: usize,
    },
    /// A data type the format does not define, or one not allowed here.
    #[error("at byte {offset}: unexpected data type {found} ({context})")]
    BadType {
        /// Byte offset in the file.
        offset: usize,
        /// What was found.
        found: u32,
        /// Where in the file.
        context: &'static str,
    },
    /// An array class this reader does not support.
    #[error("at byte {offset}: array class {class} ({name}) is not supported")]
    Unsupported {
        /// Byte offset in the file.
        offset: usize,
        /// The MAT-file class.
        class: u8,
        /// The class name.
        name: &'static str,
    },
    /// A compressed element could not be inflated.
    #[error("at byte {offset}: cannot decompress: {reason}")]
    Decompress {
        /// Byte offset in the file.
        offset: usize,
        /// Why it failed.
        reason: String,
    },
    /// Fields of an array disagree with each other.
    #[error("at byte {offset}: {what}")]
    Malformed {
        /// Byte offset in the file.
        offset: usize,
        /// What it concerns.
        what: String,
    },
}
