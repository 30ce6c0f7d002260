//! A reader for MATLAB level-5 `.mat` files (the format of the BSDS500 ground truth): numeric
//! and logical arrays, char arrays, cells and structs, compressed or not, either byte order.
//!
//! Every error names the byte offset and what was found there against what was expected, and
//! no input, however malformed, makes the reader panic or allocate without bound.

#![warn(missing_docs)]

mod error;
mod reader;
mod value;

pub use error::MatError;
pub use reader::{MAX_DECOMPRESSED, MatFile, parse, read_file};
pub use value::{Class, NumericArray, StructArray, Value};

#[cfg(test)]
mod tests;
