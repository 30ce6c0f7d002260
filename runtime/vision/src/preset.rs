//! The named detectors users choose from (command line, configuration).

use crate::detector::DetectorParams;
use crate::gradient::GradientOperator;
use crate::pyramid::EdgeSupport;
use crate::thresholds::{OtsuScale, ThresholdMode};

/// A named detector: its gradient operator and threshold rule.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Preset {
    /// The paper's BFS-Canny: three-class Otsu on the log of the suppressed magnitudes, the
    /// high threshold [`OTSU_RAISE`](crate::thresholds::OTSU_RAISE) bins above Otsu's.
    #[default]
    BfsCanny,
    /// BFS-Canny, three-class Otsu on the suppressed magnitudes on a linear axis (no raise).
    BfsCannyLinear,
    /// BFS-Canny with the paper's literal thresholds: three-class Otsu on grey levels.
    BfsCannyGrey,
    /// Canny with fixed thresholds (FT), low 20 and high 50 unless given.
    Ft,
    /// Canny with adaptive thresholds from the magnitude distribution (AT).
    At,
    /// Kirsch compass operator with high and low thresholds (KCHLDT).
    Kirsch,
    /// Edge detection on a pyramid structure (EDPS): BFS-Canny's edges where every level of a
    /// mean pyramid sees an edge too (module [`pyramid`](crate::pyramid)).
    Edps,
    /// IBOA-Canny: Canny whose thresholds an improved beetle antennae search finds, maximising
    /// Kapur's entropy (module [`beetle`](crate::beetle)), seeded with [`IBOA_SEED`].
    IboaCanny,
}

/// The seed of IBOA-Canny's search unless another is given.
pub const IBOA_SEED: u64 = 2025;

impl Preset {
    /// Every preset with its name, as users spell it.
    pub const ALL: [(Preset, &'static str); 8] = [
        (Preset::BfsCanny, "bfs-canny"),
        (Preset::BfsCannyLinear, "bfs-canny-linear"),
        (Preset::BfsCannyGrey, "bfs-canny-grey"),
        (Preset::Ft, "ft"),
        (Preset::At, "at"),
        (Preset::Kirsch, "kirsch"),
        (Preset::Edps, "edps"),
        (Preset::IboaCanny, "iboa-canny"),
    ];

    /// The preset called `name`.
    pub fn from_name(name: &str) -> Option<Preset> {
        Self::ALL.iter().find(|(_, n)| *n == name).map(|(p, _)| *p)
    }

    /// The preset's name.
    pub fn name(self) -> &'static str {
        Self::ALL.iter().find(|(p, _)| *p == self).map(|(_, n)| *n).expect("every preset is listed")
    }

    /// The names, comma separated, for messages.
    pub fn names() -> String {
        Self::ALL.map(|(_, n)| n).join(", ")
    }

    /// The detector parameters of this preset (defaults for everything else).
    pub fn params(self) -> DetectorParams {
        let adaptive = ThresholdMode::Adaptive { non_edge_fraction: 0.7, low_ratio: 0.4 };
        let mut p = DetectorParams::default();
        match self {
            Preset::BfsCanny => {}
            Preset::BfsCannyLinear => p.thresholds = ThresholdMode::Otsu3 { scale: OtsuScale::Linear, raise: 0 },
            Preset::BfsCannyGrey => p.thresholds = ThresholdMode::Otsu3Grey,
            Preset::Ft => p.thresholds = ThresholdMode::Fixed { low: 20.0, high: 50.0 },
            Preset::At => p.thresholds = adaptive,
            Preset::Kirsch => {
                p.operator = GradientOperator::Kirsch;
                p.thresholds = adaptive;
            }
            Preset::Edps => p.support = EdgeSupport::Pyramid { levels: crate::pyramid::DEFAULT_LEVELS },
            Preset::IboaCanny => p.thresholds = ThresholdMode::Beetle { seed: IBOA_SEED },
        }
        p
    }
}
