//! Image-based visual servoing (IBVS) in ViSP's vocabulary: a camera model, point features in
//! normalised coordinates, their interaction matrix, and the task whose control law
//! v = −λ L⁺ e turns the feature error into a camera twist. Nothing here allocates: the law
//! accumulates LᵀL and Lᵀe point by point, for any number of points.

#![warn(missing_docs)]
pub mod camera;
pub mod config;
pub mod correspondence;
pub mod depth;
pub mod error;
pub mod feature;
pub mod feedforward;
pub mod gain;
pub mod homography;
pub mod path;
pub mod refine;
pub mod task;
pub mod visibility;

pub use camera::PinholeCamera;
pub use config::{CameraModel, ServoSettings};
pub use correspondence::{Correspondence, LossGuard, MatchState};
pub use depth::planar_depths;
pub use error::ServoError;
pub use feature::{PointFeature, interaction_matrix};
pub use feedforward::{MotionNoise, TargetMotion};
pub use gain::Gain;
pub use homography::homography;
pub use path::{Approach, PathTask, StraightPath};
pub use task::{DepthMode, InteractionAt, Task, TaskOutput};
pub use visibility::{Invisible, project_visible};

/// A camera twist: linear velocity (m/s) then angular (rad/s), in the camera frame.
pub type Twist = nalgebra::Vector6<f64>;
