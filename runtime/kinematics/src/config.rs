//! The cell file's `[robot]` section as a kinematic chain.

use crate::chain::{Chain, DhLink};
use crate::error::KinematicsError;
use crate::limits::JointLimits;
use rt_config::RobotConfig;

/// The arm a `[robot]` section describes.
pub trait RobotChain {
    /// The kinematic chain with the camera as its tool.
    fn chain(&self) -> Result<Chain, KinematicsError>;
}

impl RobotChain for RobotConfig {
    fn chain(&self) -> Result<Chain, KinematicsError> {
        let links = std::array::from_fn(|i| {
            let j = &self.joints[i];
            DhLink { a: j.a_m, alpha: j.alpha_deg.to_radians(), d: j.d_m, offset: j.offset_deg.to_radians() }
        });
        let limits = std::array::from_fn(|i| {
            let j = &self.joints[i];
            JointLimits {
                min: j.min_deg.to_radians(),
                max: j.max_deg.to_radians(),
                velocity: j.velocity_dps.to_radians(),
                acceleration: j.acceleration_dps2.to_radians(),
            }
        });
        Chain::new(links, limits, self.base.isometry(), self.hand_eye.isometry())
    }
}
