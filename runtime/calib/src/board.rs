//! The chessboard: its inner-corner grid in the board plane.

use crate::error::CalibError;
use nalgebra::Point2;

/// A chessboard with `cols` x `rows` inner corners `square` metres apart.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Board {
    /// Inner corners per row.
    pub cols: usize,
    /// Inner corners per column.
    pub rows: usize,
    /// Side of a square, m.
    pub square: f64,
}

impl Board {
    /// Checks the sizes (at least 3x3 inner corners, a positive square).
    pub fn new(cols: usize, rows: usize, square: f64) -> Result<Self, CalibError> {
        if cols < 3 || rows < 3 {
            return Err(CalibError::TooFew { what: "inner corners per side", got: cols.min(rows), need: 3 });
        }
        if !(square.is_finite() && square > 0.0) {
            return Err(CalibError::Inconsistent(format!("square size {square} m must be positive")));
        }
        Ok(Self { cols, rows, square })
    }

    /// The inner corners in the board plane (z = 0), row by row.
    pub fn corners(&self) -> Vec<Point2<f64>> {
        (0..self.rows)
            .flat_map(|r| (0..self.cols).map(move |c| Point2::new(c as f64 * self.square, r as f64 * self.square)))
            .collect()
    }
}
