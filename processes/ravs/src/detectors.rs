//! The detectors the command line offers, by name, and the options that adjust them.

use clap::builder::{PossibleValuesParser, TypedValueParser};
use vision::{Colour, DetectorParams, Preset, ThresholdMode};

/// Parses a detector name into its preset (clap lists the possible names).
pub fn detector_parser() -> impl TypedValueParser<Value = Preset> {
    PossibleValuesParser::new(Preset::ALL.map(|(_, n)| n))
        .map(|n| Preset::from_name(&n).expect("clap checked the name"))
}

/// Parses a device name: auto, gpu or cpu.
pub fn device_parser() -> impl TypedValueParser<Value = vision_gpu::DeviceChoice> {
    PossibleValuesParser::new(vision_gpu::DeviceChoice::ALL.map(|(_, n)| n))
        .map(|n| vision_gpu::DeviceChoice::from_name(&n).expect("clap checked the name"))
}

/// Options that adjust a named detector.
#[derive(clap::Args, Clone, Debug, Default)]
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
    /// What colour images' gradient is taken on: grey (the lightness of luma), or Di Zenzo's
    /// gradient of rgb or lab (CIELAB, the default).
    #[arg(long, value_parser = PossibleValuesParser::new(Colour::NAMES))]
    pub colour: Option<String>,
    /// Seed of `iboa-canny`'s threshold search (default: vision::preset::IBOA_SEED).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Bins of Otsu's histogram from its upper boundary up to the high threshold of
    /// `bfs-canny`, `edps` (1/16 octave each; default 8) and `bfs-canny-linear` (default 0).
    #[arg(long, value_parser = clap::value_parser!(u8).range(0..=vision::thresholds::MAX_RAISE as i64))]
    pub raise: Option<u8>,
    /// With `--colour lab`: the weight of a chroma difference against the same one in L*
    /// (default 2).
    #[arg(long)]
    pub chroma: Option<f32>,
}

impl Tuning {
    /// The colour handling these options ask for, the detector's default where they are silent.
    pub fn colour(&self) -> Colour {
        let chroma = self.chroma.unwrap_or(vision::colour::DEFAULT_CHROMA);
        let name = self.colour.as_deref().unwrap_or(Colour::default().name());
        Colour::from_name(name, chroma).expect("clap checked the name")
    }
}

/// The parameters of `preset` with the adjustments of `t`.
pub fn params(preset: Preset, t: &Tuning) -> DetectorParams {
    let mut p = preset.params();
    if let ThresholdMode::Fixed { low, high } = &mut p.thresholds {
        *low = t.low.unwrap_or(*low);
        *high = t.high.unwrap_or(*high);
    }
    if let (ThresholdMode::Beetle { seed }, Some(s)) = (&mut p.thresholds, t.seed) {
        *seed = s;
    }
    if let (ThresholdMode::Otsu3 { raise, .. }, Some(r)) = (&mut p.thresholds, t.raise) {
        *raise = r;
    }
    if let Some(s) = t.sigma {
        p.sigma = s;
    }
    if let Some(m) = t.min_component {
        p.min_component = m;
    }
    p.colour = t.colour();
    p
}
