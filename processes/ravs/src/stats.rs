//! Summary statistics of timed samples, as the benchmarks report them.

use serde::Serialize;
use std::time::Duration;

/// Microsecond statistics of one part of the cycle.
#[derive(Serialize)]
pub(crate) struct MicroStat {
    pub(crate) median_us: f64,
    pub(crate) p99_us: f64,
    pub(crate) max_us: f64,
}

/// Median, p99 and maximum of `v` in microseconds.
pub(crate) fn micro(v: Vec<Duration>) -> MicroStat {
    let [median, p99, max] = percentiles(v).map(|d| d.as_secs_f64() * 1e6);
    MicroStat { median_us: median, p99_us: p99, max_us: max }
}

/// Millisecond statistics of one stage of the pipeline.
#[derive(Serialize, Clone, Copy)]
pub(crate) struct MilliStat {
    pub(crate) median_ms: f64,
    pub(crate) p99_ms: f64,
    pub(crate) max_ms: f64,
}

/// Median, p99 and maximum of `v` in milliseconds.
pub(crate) fn milli(v: Vec<Duration>) -> MilliStat {
    let [median, p99, max] = percentiles(v).map(|d| d.as_secs_f64() * 1e3);
    MilliStat { median_ms: median, p99_ms: p99, max_ms: max }
}

/// Median, 99th percentile (nearest rank) and maximum of a non-empty set of durations.
pub(crate) fn percentiles(mut v: Vec<Duration>) -> [Duration; 3] {
    v.sort();
    let rank = ((0.99 * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1;
    [v[v.len() / 2], v[rank], v[v.len() - 1]]
}
