//! The closed-loop simulator: a KR 16-class arm from the cell configuration, a camera on its
//! flange, a planar target rendered by [`scene`], the real vision pipeline on every rendered
//! frame (or exact projections with `ideal_features`), the correspondence, the IBVS law and the
//! joint limiter, stepped in simulated time: vision at its rate (110 Hz by default), joint
//! integration at the cycle rate (1 kHz). Deterministic: a scenario and a seed give one result.

#![warn(missing_docs)]
pub mod metrics;
pub mod plot;
pub mod run;
pub mod scenario;

pub use metrics::Metrics;
pub use run::{Options, Sample, SimError, Trace, simulate, simulate_with};
pub use scenario::{BUILT_IN, Motion, Scenario};
