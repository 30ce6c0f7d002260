//! BFS-Canny edge detection and Harris corners on the CPU, with the paper's edge-continuity
//! measures.
//!
//! The pipeline is the one of Yan & Mokri (2025): separable Gaussian smoothing, Sobel gradients,
//! non-maximum suppression with four quantised directions, dual thresholds from a three-class
//! Otsu, hysteresis by breadth-first search, edge chains with sub-pixel positions, and Harris (or
//! Shi-Tomasi) corners on the same gradients. [`EdgeDetector`] owns every buffer it needs, so a
//! frame after the first of a given size allocates nothing.
//!
//! Fixed-point conventions, chosen so that another implementation (the GPU path) can reproduce
//! the results bit for bit: the smoothed image is `u16` in 1/16 grey level, gradients are `i16`
//! in the same unit, magnitudes are `u16` in that unit too.

#![warn(missing_docs)]

// First: its `simd_form!` serves the modules below.
#[macro_use]
mod simd;

pub mod beetle;
pub mod chains;
pub mod colour;
pub mod config;
pub mod detector;
pub mod error;
pub mod gaussian;
pub mod gradient;
pub mod harris;
pub mod hysteresis;
pub mod image;
pub mod metrics;
pub mod nms;
pub mod otsu;
pub mod preset;
pub mod pyramid;
mod runs;
pub mod segments;
pub mod subpixel;
pub mod thresholds;

mod bands;
mod bitmap;
mod fused;

pub use chains::{Chain, EdgePoint};
pub use colour::Colour;
pub use config::DetectorConfig;
pub use detector::{DetectorParams, EdgeDetector, Features, StageTimes};
pub use error::VisionError;
pub use gradient::{GradientOperator, Norm};
pub use harris::{Corner, CornerParams, CornerResponse};
pub use image::{Frame, GreyView, MAX_SIDE, MIN_SIDE, Plane, RgbView, View};
pub use preset::Preset;
pub use pyramid::EdgeSupport;
pub use simd::{SimdLevel, cap as cap_simd, level as simd_level};
#[cfg(target_arch = "x86_64")]
use simd::{avx2, avx512};
pub use thresholds::{OtsuScale, ThresholdMode, Thresholds};

/// Scale of the fixed-point smoothed image and gradients: one grey level is this many units.
pub const SUBLEVELS: u32 = 16;
