//! The control gain: constant, or adaptive, λ(x) = λ∞ + (λ0 − λ∞) e^(−s x) of the error's
//! infinity norm x, with the decay s set by the slope at zero, |λ'(0)| = s |λ0 − λ∞|.
//!
//! ViSP's usual choice has λ0 > λ∞: a low gain far from the goal keeps velocities moderate and
//! a high gain near it shortens the slow exponential tail. λ0 < λ∞ (fast far away, gentle at
//! the goal) is accepted too.

use crate::error::{ServoError, bad};

/// The gain λ of the control law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Gain {
    /// The same λ everywhere.
    Constant(f64),
    /// λ goes from `at_zero` (error 0) to `at_infinity`, with slope of size `slope_at_zero` at 0.
    Adaptive {
        /// λ at zero error.
        at_zero: f64,
        /// λ far from the goal.
        at_infinity: f64,
        /// The size of λ's slope at zero error.
        slope_at_zero: f64,
    },
}

impl Gain {
    /// Checks signs.
    pub fn validate(&self) -> Result<(), ServoError> {
        match *self {
            Gain::Constant(l) if !(l.is_finite() && l > 0.0) => Err(bad("gain", l, "a positive number")),
            Gain::Adaptive { at_zero, at_infinity, slope_at_zero } => {
                for (name, v) in [
                    ("gain.at_zero", at_zero),
                    ("gain.at_infinity", at_infinity),
                    ("gain.slope_at_zero", slope_at_zero),
                ] {
                    if !(v.is_finite() && v > 0.0) {
                        return Err(bad(name, v, "a positive number"));
                    }
                }
                Ok(())
            }
            Gain::Constant(_) => Ok(()),
        }
    }

    /// λ for an error of infinity norm `x`.
    pub fn value(&self, x: f64) -> f64 {
        match *self {
            Gain::Constant(l) => l,
            Gain::Adaptive { at_zero, at_infinity, slope_at_zero } => {
                let a = at_zero - at_infinity;
                if a == 0.0 {
                    return at_zero;
                }
                at_infinity + a * (-slope_at_zero / a.abs() * x).exp()
            }
        }
    }
}
