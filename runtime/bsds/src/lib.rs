//! The BSDS500 boundary benchmark (Arbeláez et al., TPAMI 2011), ported from its MATLAB/C++
//! code: thresholds, morphological thinning, one-to-one correspondence of machine and human
//! boundary pixels within a fraction of the image diagonal, accumulation over annotators, and
//! precision/recall/F at the optimal dataset scale (ODS), optimal image scale (OIS) and AP.

#![warn(missing_docs)]
pub mod correspond;
pub mod evaluate;
pub mod groundtruth;
pub mod map;
pub mod thin;

pub use correspond::{Correspondence, correspond};
pub use evaluate::{ImageCounts, ImageScore, Summary, ThresholdScore, collect, evaluate_image, thresholds};
pub use groundtruth::{GroundTruthError, load_ground_truth};
pub use map::BinaryMap;

/// The official matching tolerance: 0.75% of the image diagonal.
pub const MAX_DIST: f64 = 0.0075;
