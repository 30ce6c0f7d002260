//! The detectors the command line offers, by name, and the options that adjust them.

use clap::builder::{PossibleValuesParser, TypedValueParser};
use vision::{DetectorParams, Preset, ThresholdMode};

/// Parses a detector name into its preset (clap lists the possible names).
pub fn detector_parser() -> impl TypedValueParser<Value = Preset> {
    PossibleValuesParser::new(Preset::ALL.map(|(_, n)| n)).map(|n| Preset::from_name(&n).expect("clap checked the name"))
}

/// Parses a device name: auto, gpu or cpu.
pub fn device_parser() -> impl TypedValueParser<Value = vision_gpu::DeviceChoice> {
    PossibleValuesParser::new(vision_gpu::DeviceChoice::ALL.map(|(_, n)| n)).map(|n| vision_gpu::DeviceChoice::from_name(&n).expect("clap checked the name"))
}

/// Options that adjust a named detector.
#[derive(clap::Args, Clone, Copy, Debug, Default)]
pub struct Tuning {
    /// Gaussian σ in pixels (default: the detector's).
    #[arg(long)]
    pub sigma: Option<f32>,
    /// Drop edge components smaller than this many pixels (default: the detector's).
    #[arg(long)]
    pub min_component: Option<usize>,
    /// Low threshold of `ft`, in Sobel units of grey levels (default 20).
    #[arg(long)]
    pub low: Option<f32>,
    /// High threshold of `ft`, in Sobel units of grey levels (default 50).
    #[arg(long)]
    pub high: Option<f32>,
    /// Work on grey even for colour images (no Di Zenzo colour gradient).
    #[arg(long)]
    pub grey: bool,
}

/// The parameters of `preset` with the adjustments of `t`.
pub fn params(preset: Preset, t: Tuning) -> DetectorParams {
    let mut p = preset.params();
    if let ThresholdMode::Fixed { low, high } = &mut p.thresholds {
        *low = t.low.unwrap_or(*low);
        *high = t.high.unwrap_or(*high);
    }
    if let Some(s) = t.sigma {
        p.sigma = s;
    }
    if let Some(m) = t.min_component {
        p.min_component = m;
    }
    p.colour = !t.grey;
    p
}
