//! Kinematics of a 6-axis arm described by Denavit-Hartenberg parameters: forward kinematics,
//! the geometric Jacobian in the base and tool frames, and inverse differential kinematics by
//! damped least squares with a singularity guard and joint position, velocity and acceleration
//! limits. Everything works on stack-allocated nalgebra types, so the 1 kHz cycle can call it
//! without allocating.

#![warn(missing_docs)]
pub mod chain;
pub mod config;
pub mod dls;
pub mod error;
pub mod kr16;
pub mod limits;
pub mod secondary;

pub use chain::{Chain, DOF, DhLink};
pub use config::RobotChain;
pub use dls::{DlsParams, DlsSolution, SingularityState};
pub use error::KinematicsError;
pub use limits::{JointLimits, LimitState, Limiter};
pub use secondary::{Secondary, SecondaryTask};

/// Joint positions or velocities of the arm.
pub type Joints = nalgebra::Vector6<f64>;
/// A spatial velocity: linear (m/s) then angular (rad/s).
pub type Twist = nalgebra::Vector6<f64>;
