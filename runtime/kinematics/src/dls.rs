//! Inverse differential kinematics by damped least squares, with a singularity guard.
//!
//! q̇ = Σ σᵢ / (σᵢ² + λ²) vᵢ uᵢᵀ ẋ over the singular values of J. The damping λ is zero while the
//! smallest singular value is above `sigma_threshold` and grows to `damping_max` as it falls to
//! zero (Nakamura & Hanafusa), so the joints never race near a singularity. On top, as MoveIt
//! Servo does, the condition number scales the command down linearly from `slowdown_condition`
//! and to zero at `stop_condition`: the arm slows and then stops before a singularity.

use crate::error::KinematicsError;
use crate::{Joints, Twist};
use nalgebra::Matrix6;

/// Parameters of the solver.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DlsParams {
    /// Largest damping λ.
    pub damping_max: f64,
    /// Damping starts when the smallest singular value falls below this.
    pub sigma_threshold: f64,
    /// Condition number where slowing down starts.
    pub slowdown_condition: f64,
    /// Condition number where the command reaches zero.
    pub stop_condition: f64,
}

impl Default for DlsParams {
    fn default() -> Self {
        Self { damping_max: 0.05, sigma_threshold: 0.05, slowdown_condition: 40.0, stop_condition: 80.0 }
    }
}

impl DlsParams {
    /// The same damping without the guard (condition thresholds out of reach).
    pub fn unguarded(&self) -> Self {
        Self { slowdown_condition: f64::MAX / 2.0, stop_condition: f64::MAX, ..*self }
    }

    /// Checks ranges.
    pub fn validate(&self) -> Result<(), KinematicsError> {
        let bad = |name, value, expected| Err(KinematicsError::BadParameter { name, value, expected });
        if !(self.damping_max.is_finite() && self.damping_max >= 0.0) {
            return bad("damping_max", self.damping_max, "a number >= 0");
        }
        if !(self.sigma_threshold.is_finite() && self.sigma_threshold > 0.0) {
            return bad("sigma_threshold", self.sigma_threshold, "a number > 0");
        }
        if !(self.slowdown_condition.is_finite() && self.slowdown_condition >= 1.0) {
            return bad("slowdown_condition", self.slowdown_condition, "a condition number >= 1");
        }
        if !(self.stop_condition.is_finite() && self.stop_condition > self.slowdown_condition) {
            return bad("stop_condition", self.stop_condition, "a condition number above slowdown_condition");
        }
        Ok(())
    }
}

/// Where the arm stands with respect to singularities.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SingularityState {
    /// Far from any singularity.
    Clear,
    /// Slowing down: the condition number is between the two thresholds.
    Slowing,
    /// Stopped: at or beyond the stop threshold.
    Stopped,
}

/// A solution with what shaped it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DlsSolution {
    /// Joint velocities.
    pub qd: Joints,
    /// Condition number σmax / σmin of the Jacobian (infinite at a singularity).
    pub condition: f64,
    /// Damping λ applied.
    pub damping: f64,
    /// Factor the guard applied to the command (1: none, 0: stopped).
    pub scale: f64,
    /// The guard's state.
    pub state: SingularityState,
}

/// Joint velocities that best produce `twist` with Jacobian `j` (the twist in the same frame
/// as the Jacobian).
pub fn solve(j: &Matrix6<f64>, twist: &Twist, p: &DlsParams) -> DlsSolution {
    let svd = j.svd(true, true);
    let (u, vt) = (svd.u.expect("requested"), svd.v_t.expect("requested"));
    let s = svd.singular_values;
    let (smax, smin) = (s.max(), s.min());
    let condition = if smin > 0.0 { smax / smin } else { f64::INFINITY };
    let damping = if smin < p.sigma_threshold {
        let r = smin / p.sigma_threshold;
        p.damping_max * (1.0 - r * r).sqrt()
    } else {
        0.0
    };
    let ut_x = u.transpose() * twist;
    let mut qd = Joints::zeros();
    for i in 0..6 {
        let g = s[i] / (s[i] * s[i] + damping * damping);
        if g.is_finite() {
            qd += vt.row(i).transpose() * (g * ut_x[i]);
        }
    }
    let (scale, state) = if condition <= p.slowdown_condition {
        (1.0, SingularityState::Clear)
    } else if condition < p.stop_condition {
        (
            1.0 - (condition - p.slowdown_condition) / (p.stop_condition - p.slowdown_condition),
            SingularityState::Slowing,
        )
    } else {
        (0.0, SingularityState::Stopped)
    };
    DlsSolution { qd: qd * scale, condition, damping, scale, state }
}

/// Adds a secondary task in the null space of the primary one: joint velocities `secondary`
/// projected by (I - J⁺J), with J⁺ the damped pseudo-inverse. Used to keep joints away from
/// their limits without disturbing the tool's motion.
pub fn with_null_space(j: &Matrix6<f64>, primary: &Joints, secondary: &Joints, p: &DlsParams) -> Joints {
    // (I - J⁺J) s = s - J⁺(J s): one more solve, no explicit pseudo-inverse.
    let back = solve(j, &(j * secondary), &p.unguarded());
    primary + (secondary - back.qd)
}

/// The part of `secondary` that leaves the error norm of the primary task alone, to first
/// order: projected by I − ∇∇ᵀ/‖∇‖², ∇ the norm's gradient over the joints (the large
/// projection operator of Marey and Chaumette, "A new large projection operator for the
/// redundancy framework", ICRA 2010). A full-rank task of six rows on six joints leaves no
/// null space of its own; the one of ‖e‖ has five dimensions until the error vanishes. Zero
/// when the gradient does.
pub fn on_error_norm(gradient: &Joints, secondary: &Joints) -> Joints {
    let g2 = gradient.norm_squared();
    if g2 <= f64::MIN_POSITIVE {
        return Joints::zeros();
    }
    secondary - gradient * (gradient.dot(secondary) / g2)
}

/// Gradient step away from joint limits: −k ∂/∂q Σ ((q − mid) / range)², a common secondary task.
pub fn joint_limit_avoidance(q: &Joints, limits: &[crate::JointLimits; crate::DOF], gain: f64) -> Joints {
    Joints::from_fn(|i, _| {
        let l = &limits[i];
        let (mid, range) = (0.5 * (l.min + l.max), l.max - l.min);
        -gain * 2.0 * (q[i] - mid) / (range * range)
    })
}

/// Like [`solve`] for the chain at `q`, but a command that leads away from the singularity
/// (the condition number falls along it) is not slowed: the guard holds back only motion
/// towards it, so the arm can always be driven out again.
pub fn solve_at(chain: &crate::Chain, q: &Joints, twist: &Twist, p: &DlsParams) -> DlsSolution {
    let j = chain.jacobian(q);
    let s = solve(&j, twist, p);
    if s.state == SingularityState::Clear {
        return s;
    }
    let free = p.unguarded();
    let unguarded = solve(&j, twist, &free);
    // Probe a small step along the unguarded command (1 ms of it, at least 1e-4 rad).
    let step = 1e-3f64.max(1e-4 / unguarded.qd.amax().max(1e-12));
    let ahead = solve(&chain.jacobian(&(q + unguarded.qd * step)), &Twist::zeros(), &free).condition;
    if ahead < s.condition { DlsSolution { scale: 1.0, ..unguarded } } else { s }
}

/// [`solve_at`] for a twist given in the tool frame (a camera twist from the servo law).
pub fn solve_tool_at(chain: &crate::Chain, q: &Joints, tool_twist: &Twist, p: &DlsParams) -> DlsSolution {
    let r = chain.forward(q).rotation;
    let (v, w) = (r * tool_twist.fixed_rows::<3>(0), r * tool_twist.fixed_rows::<3>(3));
    solve_at(chain, q, &Twist::new(v.x, v.y, v.z, w.x, w.y, w.z), p)
}
