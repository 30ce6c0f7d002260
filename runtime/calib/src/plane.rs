//! Corners re-found in the board's own plane (Datta, Kim and Kanade, "Accurate camera
//! calibration using iterative refinement of control points", 2009).
//!
//! In the image a corner's neighbourhood is foreshortened and, away from the centre, bent by
//! the lens, so the sub-pixel criterion (every gradient orthogonal to the direction towards
//! the corner) only holds in a small window, which leaves the noise little to average. With a
//! calibration in hand, each corner's neighbourhood is resampled as the board itself looks:
//! fronto-parallel, undistorted, the square's edges straight and on the axes. There the
//! criterion holds over a third of a square, the corner is found again, mapped back into the
//! image through the same calibration, and the camera calibrated again. A few rounds converge.

use crate::board::Board;
use crate::chessboard::{MAX_HALF, bilinear, refine_with};
use crate::error::CalibError;
use crate::zhang::{Calibration, CalibrationOptions, board_poses, calibrate};
use nalgebra::{Isometry3, Point2, Point3};
use rayon::prelude::*;
use servo::PinholeCamera;

/// Fewest and most resampled pixels per board square. Within them a square gets half as many
/// as it has in the image, each the mean of the 2x2 (or more) samples over its area: measured
/// on rendered views (8 seeds at 640x480, 4 at 4096x2160), halving beat the image's own
/// resolution (the noise averages) and a fixed 24 (a wide square's edges became steps).
const PER_SQUARE: (f64, f64) = (16.0, 3.0 * MAX_HALF as f64);

/// Most samples per resampled pixel along each axis.
const MAX_SUPERSAMPLE: usize = 8;

/// Margin of the resampled patch around the window: the central differences and room to move.
const MARGIN: usize = 6;

/// Side of the largest resampled patch (the widest window and its margin).
const SIDE: usize = 2 * (MAX_HALF + MARGIN) + 1;

/// One view as the refinement needs it: its grey pixels (`width` x `height`) and its corners.
#[derive(Clone, Copy, Debug)]
pub struct View<'a> {
    /// Grey pixels, rows packed.
    pub pixels: &'a [u8],
    /// Image width.
    pub width: usize,
    /// Image height.
    pub height: usize,
    /// The detected corners, in [`Board::corners`] order.
    pub corners: &'a [Point2<f64>],
}

/// The corner at board point `m`, re-found in the board plane of `view` as `camera` and
/// `pose` (cTb) show it; `None` where the resampled patch leaves the image or the refinement
/// does not settle.
fn refind(
    view: &View<'_>,
    camera: &PinholeCamera,
    pose: &Isometry3<f64>,
    m: Point2<f64>,
    step: f64,
    half: i32,
    supersample: usize,
) -> Option<Point2<f64>> {
    // The patch spans this window and its margin only.
    let side = 2 * (half.clamp(1, MAX_HALF as i32) as usize + MARGIN) + 1;
    let centre = (side / 2) as f64;
    let to_image = |u: f64, v: f64| {
        camera.project(&(pose * Point3::new(m.x + (u - centre) * step, m.y + (v - centre) * step, 0.0)))
    };
    let inside =
        |p: Point2<f64>| p.x >= 0.0 && p.y >= 0.0 && p.x <= (view.width - 1) as f64 && p.y <= (view.height - 1) as f64;
    // The centre of every resampled pixel, projected; one more row and column for the local
    // steps between them.
    const GRID: usize = SIDE + 1;
    let grid = side + 1;
    let mut centres = [Point2::origin(); GRID * GRID];
    for (k, row) in centres.chunks_exact_mut(grid).take(grid).enumerate() {
        for (l, c) in row.iter_mut().enumerate() {
            *c = to_image(l as f64, k as f64).filter(|&p| inside(p))?;
        }
    }
    // Each resampled pixel is the mean of supersample² samples over its area, so that a
    // square many pixels wide in the image is reduced without aliasing its noise. Within a
    // pixel the mapping is affine to well below a hundredth of a pixel.
    let n = supersample.clamp(1, MAX_SUPERSAMPLE);
    let offsets: [f64; MAX_SUPERSAMPLE] = std::array::from_fn(|i| (i as f64 + 0.5) / n as f64 - 0.5);
    let sub = &offsets[..n];
    let mut patch = [0f64; SIDE * SIDE];
    for (k, row) in patch.chunks_exact_mut(side).take(side).enumerate() {
        for (l, px) in row.iter_mut().enumerate() {
            let c = centres[k * grid + l];
            let (du, dv) = (centres[k * grid + l + 1] - c, centres[(k + 1) * grid + l] - c);
            let mut sum = 0.0;
            for &b in sub {
                for &a in sub {
                    sum += bilinear(view.pixels, view.width, view.height, c + du * a + dv * b);
                }
            }
            *px = sum / (n * n) as f64;
        }
    }
    let patch = &patch[..side * side];
    let found = refine_with(&|p| bilinear(patch, side, side, p), Point2::new(centre, centre), half);
    let moved = (found - Point2::new(centre, centre)).norm();
    if !(moved.is_finite() && moved < half as f64 / 2.0) {
        return None;
    }
    to_image(found.x, found.y)
}

/// Every view's pixels fill its size (at least 2x2); the corner counts are the calibration's
/// own check.
fn check(views: &[View<'_>]) -> Result<(), CalibError> {
    match views.iter().enumerate().find(|(_, v)| v.width < 2 || v.height < 2 || v.pixels.len() != v.width * v.height) {
        Some((i, v)) => Err(CalibError::Inconsistent(format!(
            "view {}: {} pixels for {}x{} (expected width x height, at least 2x2)",
            i + 1,
            v.pixels.len(),
            v.width,
            v.height
        ))),
        None => Ok(()),
    }
}

/// Image pixels per board square in a view: the mean distance of neighbouring corners.
fn square_px(board: &Board, corners: &[Point2<f64>]) -> f64 {
    let (mut sum, mut n) = (0.0, 0);
    for r in 0..board.rows {
        for c in 0..board.cols {
            let i = r * board.cols + c;
            if c + 1 < board.cols {
                sum += (corners[i + 1] - corners[i]).norm();
                n += 1;
            }
            if r + 1 < board.rows {
                sum += (corners[i + board.cols] - corners[i]).norm();
                n += 1;
            }
        }
    }
    sum / n.max(1) as f64
}

/// Every corner of every view re-found in the board plane that `camera` and `poses` (cTb per
/// view) give; a corner that cannot be re-found keeps its detected position.
fn refind_all(
    board: &Board,
    views: &[View<'_>],
    camera: &PinholeCamera,
    poses: &[Isometry3<f64>],
) -> Vec<Vec<Point2<f64>>> {
    let plane = board.corners();
    views
        .par_iter()
        .zip(poses)
        .map(|(v, pose)| {
            // The window spans a third of a square.
            let px = square_px(board, v.corners);
            let per = (px / 2.0).clamp(PER_SQUARE.0, PER_SQUARE.1);
            let (step, half) = (board.square / per, (per / 3.0).round() as i32);
            let supersample = (px / per).ceil().clamp(1.0, MAX_SUPERSAMPLE as f64) as usize;
            plane
                .iter()
                .zip(v.corners)
                .map(|(m, detected)| refind(v, camera, pose, *m, step, half, supersample).unwrap_or(*detected))
                .collect()
        })
        .collect()
}

/// The corners of each view.
pub type Corners = Vec<Vec<Point2<f64>>>;

/// Calibrates from `views`, then `rounds` times re-finds every corner in the board plane of
/// the last calibration and calibrates again (see the module). Returns the last calibration and
/// the corners it used.
pub fn calibrate_in_board_plane(
    board: &Board,
    views: &[View<'_>],
    options: &CalibrationOptions,
    rounds: usize,
) -> Result<(Calibration, Corners), CalibError> {
    check(views)?;
    let mut corners: Vec<Vec<Point2<f64>>> = views.iter().map(|v| v.corners.to_vec()).collect();
    let mut c = calibrate(board, &corners, options)?;
    for _ in 0..rounds {
        corners = refind_all(board, views, &c.camera, &c.poses);
        c = calibrate(board, &corners, options)?;
    }
    Ok((c, corners))
}

/// The board's pose in each view (cTb) through a known `camera`, its corners re-found in the
/// board plane of the last poses `rounds` times.
pub fn board_poses_in_board_plane(
    camera: &PinholeCamera,
    board: &Board,
    views: &[View<'_>],
    rounds: usize,
) -> Result<Vec<Isometry3<f64>>, CalibError> {
    check(views)?;
    let detected: Vec<Vec<Point2<f64>>> = views.iter().map(|v| v.corners.to_vec()).collect();
    let mut poses = board_poses(camera, board, &detected)?;
    for _ in 0..rounds {
        poses = board_poses(camera, board, &refind_all(board, views, camera, &poses))?;
    }
    Ok(poses)
}
