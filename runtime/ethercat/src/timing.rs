//! Per-cycle timing: wake-up latency, bus round trip and compute time in histograms that are
//! allocated once (recording allocates nothing), and the overrun count.

use hdrhistogram::Histogram;

/// Percentiles of one measure, µs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Summary {
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Largest.
    pub max: f64,
}

/// The cycle's histograms.
pub struct Timing {
    /// Wake-up latency: how late the cycle thread woke, ns.
    pub wakeup: Histogram<u64>,
    /// Send to receive of the process data, ns.
    pub roundtrip: Histogram<u64>,
    /// The cycle's own work, ns.
    pub compute: Histogram<u64>,
    /// Cycles that ended after the next one should have started.
    pub overruns: u64,
}

impl Default for Timing {
    fn default() -> Self {
        Self::new()
    }
}

impl Timing {
    /// Empty histograms.
    pub fn new() -> Self {
        Self { wakeup: Self::histogram(), roundtrip: Self::histogram(), compute: Self::histogram(), overruns: 0 }
    }

    /// One empty histogram, 1 ns to 10 s at 3 significant digits.
    pub fn histogram() -> Histogram<u64> {
        Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("valid histogram bounds")
    }

    /// Records one value, ns (saturating at the histogram's range).
    pub fn record(h: &mut Histogram<u64>, ns: u64) {
        h.saturating_record(ns.max(1));
    }

    /// Percentiles of `h`, µs.
    pub fn summary(h: &Histogram<u64>) -> Summary {
        if h.is_empty() {
            return Summary::default();
        }
        let us = |v: u64| v as f64 / 1000.0;
        Summary {
            p50: us(h.value_at_quantile(0.5)),
            p99: us(h.value_at_quantile(0.99)),
            p999: us(h.value_at_quantile(0.999)),
            max: us(h.max()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summaries_read_back_what_was_recorded() {
        let mut t = Timing::new();
        for i in 1..=1000u64 {
            Timing::record(&mut t.wakeup, i * 1000);
        }
        let s = Timing::summary(&t.wakeup);
        assert!((s.p50 - 500.0).abs() < 1.0 && (s.p99 - 990.0).abs() < 1.5 && (s.max - 1000.0).abs() < 1.0, "{s:?}");
        assert_eq!(Timing::summary(&t.roundtrip), Summary::default());
    }
}
