//! The dual thresholds of hysteresis: fixed (FT), adaptive (AT), from Otsu's three classes, or
//! from Kapur's three-class entropy by a beetle search (IBOA-Canny).

use crate::SUBLEVELS;
use crate::error::{VisionError, invalid};
use crate::otsu::{BINS, Histogram, otsu3};

/// How the low and high hysteresis thresholds are chosen for each frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ThresholdMode {
    /// Fixed thresholds in Sobel units of grey levels (a step of h levels has magnitude 4h).
    Fixed {
        /// Low threshold.
        low: f32,
        /// High threshold.
        high: f32,
    },
    /// MATLAB-style adaptive thresholds: `high` leaves `non_edge_fraction` of all pixels'
    /// magnitudes below it, `low = low_ratio * high`.
    Adaptive {
        /// Fraction of pixels taken as non-edges.
        non_edge_fraction: f32,
        /// Low threshold as a fraction of the high one.
        low_ratio: f32,
    },
    /// Three-class Otsu on the histogram of the magnitudes that survive non-maximum suppression,
    /// on a linear or a logarithmic magnitude axis; the high threshold `raise` bins of that
    /// histogram above Otsu's upper boundary (never above the strongest survivors' bin).
    Otsu3 {
        /// The axis Otsu runs on.
        scale: OtsuScale,
        /// Bins (on the log axis, 1/16 octave each) from Otsu's upper boundary up to the high
        /// threshold: [`OTSU_RAISE`] for BFS-Canny.
        raise: u8,
    },
    /// The paper's literal variant: three-class Otsu on the smoothed grey levels, the two grey
    /// thresholds taken as magnitude thresholds.
    Otsu3Grey,
    /// IBOA-Canny: the pair maximising Kapur's three-class entropy of the same histogram as
    /// `Otsu3 { scale: Log, .. }`, found by the improved beetle antennae search of module
    /// [`beetle`](crate::beetle) started from `seed`.
    Beetle {
        /// Seed of the beetles' starting places and directions.
        seed: u64,
    },
}

/// The magnitude axis of the Otsu histogram.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum OtsuScale {
    /// Magnitudes as they are.
    Linear,
    /// log2 of the magnitudes, 16 bins per octave: edge strengths are heavy-tailed, and on a
    /// linear axis the many weak responses dominate the class variances.
    #[default]
    Log,
}

/// BFS-Canny's raise of the high threshold above Otsu's upper boundary on the log axis: half
/// an octave. Otsu splits the survivors into noise, weak and strong by their spread alone;
/// seeding hysteresis half an octave higher drops the texture that its strong class still
/// holds. On the BSDS500 validation set F rises from 0.620 to 0.638 in CIELAB and from 0.588
/// to 0.599 on grey, and each half of the set picks about the same raise as the other
/// (`bench/bsds-halves.sh`).
pub const OTSU_RAISE: u8 = 8;

/// The largest raise a detector accepts: 4 octaves on the log axis.
pub const MAX_RAISE: u8 = 64;

impl Default for ThresholdMode {
    fn default() -> Self {
        ThresholdMode::Otsu3 { scale: OtsuScale::Log, raise: OTSU_RAISE }
    }
}

impl ThresholdMode {
    /// Checks the parameters' ranges.
    pub fn validate(&self) -> Result<(), VisionError> {
        match *self {
            ThresholdMode::Fixed { low, high } => {
                if !(low.is_finite() && high.is_finite() && 0.0 <= low && low <= high) {
                    return Err(invalid("thresholds", format!("low {low}, high {high}"), "0 <= low <= high, finite"));
                }
            }
            ThresholdMode::Adaptive { non_edge_fraction, low_ratio } => {
                if !(0.0 < non_edge_fraction && non_edge_fraction < 1.0) {
                    return Err(invalid("non_edge_fraction", non_edge_fraction, "a fraction in (0, 1)"));
                }
                if !(0.0 < low_ratio && low_ratio <= 1.0) {
                    return Err(invalid("low_ratio", low_ratio, "a ratio in (0, 1]"));
                }
            }
            ThresholdMode::Otsu3 { raise, .. } => {
                // The message names the limit: it must change with it.
                const _: () = assert!(MAX_RAISE == 64, "the message below says 64 bins");
                if raise > MAX_RAISE {
                    return Err(invalid("raise", raise, "at most 64 bins (4 octaves on the log axis)"));
                }
            }
            ThresholdMode::Otsu3Grey | ThresholdMode::Beetle { .. } => {}
        }
        Ok(())
    }
}

/// The thresholds applied to one frame, in the pipeline's magnitude units (1/16 Sobel unit).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Thresholds {
    /// Magnitudes at or above this are weak edge candidates.
    pub low: u32,
    /// Magnitudes at or above this are strong edges (BFS seeds).
    pub high: u32,
}

impl Thresholds {
    /// Above every magnitude: no edges.
    pub const NONE: Self = Self { low: u32::MAX, high: u32::MAX };

    /// Low threshold in Sobel units of grey levels.
    pub fn low_levels(&self) -> f32 {
        self.low as f32 / SUBLEVELS as f32
    }

    /// High threshold in Sobel units of grey levels.
    pub fn high_levels(&self) -> f32 {
        self.high as f32 / SUBLEVELS as f32
    }
}

/// Histograms a frame offers to the threshold choice.
pub struct ThresholdInputs<'a> {
    /// Every pixel's magnitude.
    pub all: &'a Histogram,
    /// Magnitudes surviving non-maximum suppression.
    pub survivors: &'a Histogram,
    /// Smoothed grey levels.
    pub grey: &'a Histogram,
}

/// Thresholds for one frame. A frame with no structure (no survivor of at least a two-grey-level
/// step) gets thresholds above every magnitude, so it has no edges.
pub fn choose(mode: ThresholdMode, h: ThresholdInputs<'_>) -> Thresholds {
    match mode {
        ThresholdMode::Fixed { low, high } => {
            Thresholds { low: (low * SUBLEVELS as f32).round() as u32, high: (high * SUBLEVELS as f32).round() as u32 }
        }
        ThresholdMode::Adaptive { non_edge_fraction, low_ratio } => {
            if h.all.total() == 0 {
                return Thresholds::NONE;
            }
            let high = h.all.quantile(non_edge_fraction as f64).max(1);
            Thresholds { low: ((high as f32 * low_ratio).round() as u32).max(1), high }
        }
        ThresholdMode::Otsu3 { scale: OtsuScale::Linear, raise } => {
            let counts = h.survivors.counts();
            match otsu3(counts) {
                Some((t1, t2)) => Thresholds {
                    low: h.survivors.bin_start(t1 + 1),
                    high: h.survivors.bin_start(raised(counts, t2 + 1, raise)),
                },
                None => few_classes(h.survivors),
            }
        }
        // Both on the log axis: Otsu's pair, or the beetles' search for Kapur's.
        ThresholdMode::Otsu3 { scale: OtsuScale::Log, raise } => on_log_axis(h.survivors, otsu3, raise),
        ThresholdMode::Beetle { seed } => on_log_axis(h.survivors, |log| crate::beetle::thresholds(log, seed), 0),
        ThresholdMode::Otsu3Grey => match otsu3(h.grey.counts()) {
            // Grey bins are whole grey levels; as magnitudes they are Sobel units of grey levels.
            Some((t1, t2)) => Thresholds { low: (t1 as u32 + 1) * SUBLEVELS, high: (t2 as u32 + 1) * SUBLEVELS },
            None => Thresholds::NONE,
        },
    }
}

/// Thresholds from the class boundaries `pair` picks on the log histogram of `survivors`, the
/// high one raised by `raise` bins.
fn on_log_axis(survivors: &Histogram, pair: impl Fn(&[u32]) -> Option<(usize, usize)>, raise: u8) -> Thresholds {
    let (log, edges) = log_histogram(survivors);
    match pair(&log) {
        Some((t1, t2)) => Thresholds { low: edges[t1 + 1], high: edges[raised(&log, t2 + 1, raise)] },
        None => few_classes(survivors),
    }
}

/// Bin `from` raised by `raise` bins of `counts`, but never past the highest occupied one, so
/// the strongest survivors always seed.
fn raised(counts: &[u32], from: usize, raise: u8) -> usize {
    let top = counts.iter().rposition(|&c| c > 0).unwrap_or(0);
    from.max((from + raise as usize).min(top))
}

/// Thresholds where the survivors fill too few bins for three classes, as the maxima of a
/// clean, noiseless image do (a disc's rim has one magnitude all round): with no class of noise
/// to set apart, they are all edges, the top bin seeding the rest. The lowest bin (under a
/// step of two grey levels) never counts, so that rounding ripples in a flat frame stay quiet.
fn few_classes(survivors: &Histogram) -> Thresholds {
    let counts = survivors.counts();
    let mut occupied = (1..counts.len()).filter(|&i| counts[i] > 0);
    match (occupied.next(), occupied.next_back()) {
        (Some(first), last) => {
            Thresholds { low: survivors.bin_start(first), high: survivors.bin_start(last.unwrap_or(first)) }
        }
        (None, _) => Thresholds::NONE,
    }
}

/// Log-scale bins per octave of magnitude.
const LOG_BINS_PER_OCTAVE: f64 = 16.0;

/// Re-bins a magnitude histogram on a log scale; also gives the lowest magnitude of each log bin
/// (one past the end included).
fn log_histogram(h: &Histogram) -> ([u32; BINS], [u32; BINS + 1]) {
    let mut log = [0u32; BINS];
    let bin_of = |i: usize| ((((i + 1) as f64).log2() * LOG_BINS_PER_OCTAVE) as usize).min(BINS - 1);
    for (i, &c) in h.counts().iter().enumerate() {
        log[bin_of(i)] += c;
    }
    let mut edges = [u32::MAX; BINS + 1];
    for i in (0..BINS).rev() {
        edges[bin_of(i)] = h.bin_start(i);
    }
    for k in (0..BINS).rev() {
        if edges[k] == u32::MAX {
            edges[k] = edges[k + 1];
        }
    }
    (log, edges)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ravs_tests::Rng;

    /// The strongest survivor of [`survivors`].
    const STRONGEST: u16 = 8000;

    /// Survivors in three log-normal-like clusters (noise, weak, strong), seeded, up to
    /// [`STRONGEST`].
    fn survivors() -> Histogram {
        let mut rng = Rng(23);
        let mut h = Histogram::default();
        for (centre, n) in [(40u16, 6000), (400, 2000), (STRONGEST / 2, 500)] {
            for _ in 0..n {
                h.add((centre as u64 + rng.below(centre as u64 / 2 + 1)) as u16);
            }
        }
        h.add(STRONGEST);
        h
    }

    fn pick(h: &Histogram, raise: u8) -> Thresholds {
        let empty = Histogram::default();
        let mode = ThresholdMode::Otsu3 { scale: OtsuScale::Log, raise };
        choose(mode, ThresholdInputs { all: &empty, survivors: h, grey: &empty })
    }

    #[test]
    fn the_raise_lifts_only_the_high_threshold_by_its_bins_on_the_log_axis() {
        let h = survivors();
        let (otsu, raised) = (pick(&h, 0), pick(&h, OTSU_RAISE));
        assert_eq!(raised.low, otsu.low);
        // Half an octave: sqrt 2, within the bins' rounding to whole magnitudes.
        let ratio = raised.high as f64 / otsu.high as f64;
        assert!((ratio - 2f64.sqrt()).abs() < 0.05, "{otsu:?} -> {raised:?}");
    }

    #[test]
    fn the_raise_never_passes_the_strongest_survivors() {
        let h = survivors();
        let top = pick(&h, MAX_RAISE);
        assert!(top.high <= STRONGEST as u32, "{top:?}");
        assert!(top.high > pick(&h, OTSU_RAISE).high);
        assert!(ThresholdMode::Otsu3 { scale: OtsuScale::Log, raise: MAX_RAISE + 1 }.validate().is_err());
    }
}
