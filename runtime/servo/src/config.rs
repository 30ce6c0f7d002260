//! The cell file's camera and `[servo]` sections as this crate's types.

use crate::camera::PinholeCamera;
use crate::gain::Gain;
use crate::path::Approach;
use crate::task::InteractionAt;
use rt_config::{CameraConfig, GainConfig, Interaction, Intrinsics, PathConfig, ServoConfig};

/// The camera model of a camera's configuration.
pub trait CameraModel {
    /// The pinhole model with its distortion.
    fn model(&self) -> PinholeCamera;
}

impl CameraModel for Intrinsics {
    fn model(&self) -> PinholeCamera {
        PinholeCamera {
            fx: self.fx,
            fy: self.fy,
            cx: self.cx,
            cy: self.cy,
            skew: self.skew,
            k1: self.k1,
            k2: self.k2,
            p1: self.p1,
            p2: self.p2,
            k3: self.k3,
        }
    }
}

impl CameraModel for CameraConfig {
    fn model(&self) -> PinholeCamera {
        self.intrinsics.model()
    }
}

/// The law's settings of a `[servo]` section.
pub trait ServoSettings {
    /// The gain.
    fn gain(&self) -> Gain;
    /// Where the interaction matrix is evaluated.
    fn interaction_at(&self) -> InteractionAt;
    /// How the desired features approach their goal.
    fn approach(&self) -> Approach;
}

impl ServoSettings for ServoConfig {
    fn gain(&self) -> Gain {
        match self.gain {
            GainConfig::Constant { value } => Gain::Constant(value),
            GainConfig::Adaptive { at_zero, at_infinity, slope_at_zero } => {
                Gain::Adaptive { at_zero, at_infinity, slope_at_zero }
            }
        }
    }

    fn interaction_at(&self) -> InteractionAt {
        match self.interaction {
            Interaction::Current => InteractionAt::Current,
            Interaction::Desired => InteractionAt::Desired,
            Interaction::Mean => InteractionAt::Mean,
        }
    }

    fn approach(&self) -> Approach {
        match self.path {
            PathConfig::Direct => Approach::Direct,
            PathConfig::Straight { duration_s } => Approach::Straight { duration_s },
        }
    }
}
