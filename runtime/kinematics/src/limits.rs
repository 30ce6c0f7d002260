//! Joint limits and their enforcement on velocity commands.

use crate::error::KinematicsError;
use crate::{DOF, Joints};

/// Limits of one joint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits {
    /// Lowest position, radians.
    pub min: f64,
    /// Highest position, radians.
    pub max: f64,
    /// Largest speed, rad/s.
    pub velocity: f64,
    /// Largest acceleration, rad/s².
    pub acceleration: f64,
}

impl JointLimits {
    /// Checks ordering and signs; `joint` (1-based) names the joint in the message.
    pub fn validate(&self, joint: usize) -> Result<(), KinematicsError> {
        let bad = |what: String| Err(KinematicsError::BadLimit { joint, what });
        if !(self.min.is_finite() && self.max.is_finite() && self.min < self.max) {
            return bad(format!("position range [{}, {}] must be finite with min < max", self.min, self.max));
        }
        if !(self.velocity.is_finite() && self.velocity > 0.0) {
            return bad(format!("velocity limit {} must be a positive number", self.velocity));
        }
        if !(self.acceleration.is_finite() && self.acceleration > 0.0) {
            return bad(format!("acceleration limit {} must be a positive number", self.acceleration));
        }
        Ok(())
    }
}

/// Which limit shaped the last command (the most restrictive one).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum LimitState {
    /// The command passed unchanged.
    #[default]
    Free,
    /// Scaled down to respect a joint's velocity limit.
    Velocity {
        /// The joint, from 1.
        joint: usize,
    },
    /// Slowed so that a joint stops at its position limit.
    Position {
        /// The joint, from 1.
        joint: usize,
    },
    /// The change from the previous command was cut to respect an acceleration limit.
    Acceleration {
        /// The joint, from 1.
        joint: usize,
    },
}

/// Turns desired joint velocities into ones every limit allows, for a cycle of `dt` seconds.
///
/// Every limit scales all joints by one factor, so the motion keeps its direction in joint
/// space (and so the tool its direction in space) while it slows or speeds up; only a joint
/// that must brake for its position limit may brake harder than the common factor allows.
#[derive(Clone, Debug)]
pub struct Limiter {
    limits: [JointLimits; DOF],
    dt: f64,
}

impl Limiter {
    /// A limiter for cycles of `dt` seconds.
    pub fn new(limits: [JointLimits; DOF], dt: f64) -> Result<Self, KinematicsError> {
        if !(dt.is_finite() && dt > 0.0 && dt <= 1.0) {
            return Err(KinematicsError::BadParameter { name: "dt", value: dt, expected: "a cycle time in (0, 1] s" });
        }
        for (j, l) in limits.iter().enumerate() {
            l.validate(j + 1)?;
        }
        Ok(Self { limits, dt })
    }

    /// The cycle time.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Whether joint `i` at `q`, moving at `v`, is faster than it may be to still stop at its
    /// position limit (the bound of [`Limiter::limit`]).
    fn needs_braking(&self, i: usize, q: f64, v: f64) -> bool {
        let l = &self.limits[i];
        let room = (if v > 0.0 { l.max - q } else { q - l.min }).max(0.0);
        v.abs() > self.stoppable(l, room)
    }

    /// The fastest speed from which joint `l` stops within `room`, braking by a·dt a cycle.
    fn stoppable(&self, l: &JointLimits, room: f64) -> f64 {
        // Braking from v in whole cycles covers at most v²/2a + v·dt/2 + c·dt/8 (the last,
        // partial step adds up to c·dt/8 to the continuous v² <= 2·a·distance).
        let c = l.acceleration * self.dt;
        let usable = (room - c * self.dt / 8.0).max(0.0);
        (-0.5 * c + (0.25 * c * c + 2.0 * l.acceleration * usable).sqrt()).min(room / self.dt)
    }

    /// The velocities to command at position `q`, having commanded `prev` one cycle ago.
    pub fn limit(&self, q: &Joints, prev: &Joints, desired: &Joints) -> (Joints, LimitState) {
        let mut state = LimitState::Free;
        let mut scale = 1.0f64;
        let mut tighten = |s: f64, st: LimitState, scale: &mut f64| {
            if s < *scale {
                *scale = s.max(0.0);
                state = st;
            }
        };
        for (i, l) in self.limits.iter().enumerate() {
            let v = desired[i];
            if v.abs() > l.velocity {
                tighten(l.velocity / v.abs(), LimitState::Velocity { joint: i + 1 }, &mut scale);
            }
            // Towards a limit, no faster than what can still stop there when slowing by a·dt.
            let room = (if v > 0.0 { l.max - q[i] } else { q[i] - l.min }).max(0.0);
            if v != 0.0 {
                let allowed = self.stoppable(l, room);
                if v.abs() > allowed {
                    tighten(allowed / v.abs(), LimitState::Position { joint: i + 1 }, &mut scale);
                }
            }
        }
        let target = desired * scale;
        // Acceleration: the whole change of the command is scaled by one factor, so the arm
        // goes the way the law asks for, also while it speeds up (each joint cut on its own
        // would turn the joint velocity vector, and the tool's path with it).
        let change = target - prev;
        let mut along = 1.0f64;
        for (i, l) in self.limits.iter().enumerate() {
            let max = l.acceleration * self.dt;
            if change[i].abs() > max && max / change[i].abs() < along {
                along = max / change[i].abs();
                if state == LimitState::Free || matches!(state, LimitState::Acceleration { .. }) {
                    state = LimitState::Acceleration { joint: i + 1 };
                }
            }
        }
        let mut out = prev + change * along;
        // Except for braking: a joint that would go faster towards its position limit than it
        // can still stop from takes its own step, the largest change a·dt allows towards what
        // is asked, whatever the others do; or it could overrun the limit.
        for (i, l) in self.limits.iter().enumerate() {
            if out[i] != 0.0 && self.needs_braking(i, q[i], out[i]) {
                let max = l.acceleration * self.dt;
                out[i] = prev[i] + change[i].clamp(-max, max);
            }
        }
        (out, state)
    }
}
