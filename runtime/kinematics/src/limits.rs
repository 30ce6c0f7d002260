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
    Velocity { joint: usize },
    /// Slowed so that a joint stops at its position limit.
    Position { joint: usize },
    /// The change from the previous command was cut to respect an acceleration limit.
    Acceleration { joint: usize },
}

/// Turns desired joint velocities into ones every limit allows, for a cycle of `dt` seconds.
///
/// Velocity and position limits scale all joints by one factor, so the motion keeps its
/// direction in joint space (and so the tool its direction in space) while it slows; the
/// acceleration limit then acts joint by joint, which keeps every joint able to brake.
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
            // Towards a limit, no faster than what can still stop there when slowing by c = a·dt
            // a cycle. Braking from v in whole cycles covers at most v²/2a + v·dt/2 + c·dt/8
            // (the last, partial step adds up to c·dt/8 to the continuous v² <= 2·a·distance).
            let room = (if v > 0.0 { l.max - q[i] } else { q[i] - l.min }).max(0.0);
            if v != 0.0 {
                let c = l.acceleration * self.dt;
                let usable = (room - c * self.dt / 8.0).max(0.0);
                let allowed = (-0.5 * c + (0.25 * c * c + 2.0 * l.acceleration * usable).sqrt()).min(room / self.dt);
                if v.abs() > allowed {
                    tighten(allowed / v.abs(), LimitState::Position { joint: i + 1 }, &mut scale);
                }
            }
        }
        let target = desired * scale;
        // Acceleration, joint by joint: a braking joint must always be able to shed a·dt, whatever
        // the others ask for, or it could overrun its position limit.
        let mut out = target;
        for (i, l) in self.limits.iter().enumerate() {
            let max = l.acceleration * self.dt;
            let dv = target[i] - prev[i];
            if dv.abs() > max {
                out[i] = prev[i] + max.copysign(dv);
                if state == LimitState::Free || matches!(state, LimitState::Acceleration { .. }) {
                    state = LimitState::Acceleration { joint: i + 1 };
                }
            }
        }
        (out, state)
    }
}
