//! Calibration in pure Rust: the camera's intrinsics and distortion from views of a planar
//! board (Zhang's closed form from per-view homographies (servo's DLT), then Levenberg-Marquardt over every
//! parameter), and the camera's pose on the flange from robot and board poses (AX = XB by
//! Tsai-Lenz, Park-Martin or Daniilidis). Degenerate inputs are errors, not silent solutions.

#![warn(missing_docs)]
pub mod board;
pub mod chessboard;
pub mod error;
pub mod files;
pub mod handeye;
pub mod plane;
pub mod synthetic;
pub mod undistort;
pub mod zhang;

pub use board::Board;
pub use chessboard::find_chessboard;
pub use error::CalibError;
pub use files::CameraFile;
pub use handeye::{HandEyeMethod, HandEyeResult, hand_eye};
pub use plane::{board_poses_in_board_plane, calibrate_in_board_plane};
pub use undistort::Remap;
pub use zhang::{Calibration, CalibrationOptions, board_poses, calibrate};
