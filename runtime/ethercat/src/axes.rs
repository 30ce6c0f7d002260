//! Joint radians and encoder counts: counts per joint radian are counts per motor revolution
//! times the gear ratio over 2π (a negative ratio turns the motor the other way).

use crate::error::BusError;
use kinematics::JointLimits;
use kinematics::RobotChain;
use rt_config::CellConfig;

/// One joint's conversion and limits, in radians.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Axis {
    /// Encoder counts per joint radian.
    pub counts_per_rad: f64,
    /// Position, velocity and acceleration limits.
    pub limits: JointLimits,
}

impl Axis {
    /// Counts for `q` radians (saturating at the i32 range a CiA 402 position has).
    pub fn counts(&self, q: f64) -> i32 {
        (q * self.counts_per_rad).round().clamp(i32::MIN as f64, i32::MAX as f64) as i32
    }

    /// Radians for `counts`.
    pub fn radians(&self, counts: i32) -> f64 {
        counts as f64 / self.counts_per_rad
    }
}

/// The six axes of the cell's arm, with the limits of its kinematic chain.
pub fn from_cell(cell: &CellConfig) -> Result<[Axis; 6], BusError> {
    let limits = *cell.robot.chain().map_err(|e| BusError::Config(e.to_string()))?.limits();
    let mut axes = [Axis { counts_per_rad: 1.0, limits: limits[0] }; 6];
    for (i, a) in axes.iter_mut().enumerate() {
        let counts_per_rad = cell.bus.counts_per_rev[i] as f64 * cell.bus.gear_ratio[i] / std::f64::consts::TAU;
        if !(counts_per_rad.is_finite() && counts_per_rad != 0.0) {
            return Err(BusError::Config(format!("joint {}: counts_per_rev x gear_ratio must be non-zero", i + 1)));
        }
        // A position must fit the drive's 32-bit counter over the whole joint range.
        let l = limits[i];
        let reach = l.min.abs().max(l.max.abs()) * counts_per_rad.abs();
        if reach > i32::MAX as f64 {
            return Err(BusError::Config(format!(
                "joint {}: ±{:.0}° is {reach:.0} counts, beyond the drive's 32-bit position",
                i + 1,
                l.min.abs().max(l.max.abs()).to_degrees()
            )));
        }
        *a = Axis { counts_per_rad, limits: l };
    }
    Ok(axes)
}

/// The encoder counts of the cell's home pose (where a mock bus's drives start).
pub fn home_counts(cell: &CellConfig) -> Result<[i32; 6], BusError> {
    let axes = from_cell(cell)?;
    Ok(std::array::from_fn(|i| axes[i].counts(cell.robot.home_deg[i].to_radians())))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_round_trip_within_one_count() {
        let a = Axis {
            counts_per_rad: 1_048_576.0 * -121.0 / std::f64::consts::TAU,
            limits: JointLimits { min: -3.0, max: 3.0, velocity: 1.0, acceleration: 1.0 },
        };
        for q in [-2.9, -0.1, 0.0, 1e-6, 1.234] {
            let c = a.counts(q);
            assert!((a.radians(c) - q).abs() <= 1.0 / a.counts_per_rad.abs(), "{q}");
        }
        assert!(a.counts(1.0) < 0, "a negative ratio reverses the motor");
    }
}
