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
pub mod segments;
pub mod subpixel;
pub mod thresholds;

mod bands;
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
pub use thresholds::{OtsuScale, ThresholdMode, Thresholds};

/// Scale of the fixed-point smoothed image and gradients: one grey level is this many units.
pub const SUBLEVELS: u32 = 16;

/// Whether the CPU runs AVX2 and FMA with the bit-manipulation instructions every AVX2 CPU
/// has (BMI1/2, LZCNT, POPCNT: x86-64-v3 less F16C and MOVBE, which the kernels do not use).
/// The build assumes plain x86-64 (SSE2), so the AVX2 forms are chosen at run time (the check
/// is a few cached loads).
#[cfg(target_arch = "x86_64")]
fn avx2() -> bool {
    use std::arch::is_x86_feature_detected as has;
    has!("avx2") && has!("fma") && has!("bmi1") && has!("bmi2") && has!("lzcnt") && has!("popcnt")
}

/// The widest kernels this CPU runs, chosen at run time: "avx-512", "avx2" or "portable".
///
/// ```
/// assert!(["avx-512", "avx2", "portable"].contains(&vision::simd_level()));
/// ```
pub fn simd_level() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    if avx512() {
        return "avx-512";
    } else if avx2() {
        return "avx2";
    }
    "portable"
}

/// Whether the CPU runs AVX-512 (F and BW) besides what [`avx2`] checks, chosen at run time
/// the same way.
#[cfg(target_arch = "x86_64")]
fn avx512() -> bool {
    avx2() && std::arch::is_x86_feature_detected!("avx512f") && std::arch::is_x86_feature_detected!("avx512bw")
}
