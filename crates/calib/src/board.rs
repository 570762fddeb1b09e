//! The chessboard: inner-corner grid, its object points and its 180° symmetry.
//!
//! Corners are ordered as OpenCV's `findChessboardCorners` returns them: row by row, `cols`
//! corners per row. Corner `i = r * cols + c` sits at `(c * square, r * square, 0)` in the board
//! frame (metres, z = 0 on the board plane).
//!
//! A grid of `cols x rows` corners with `cols != rows` looks the same after a 180° turn about
//! its centre: the reversed corner list is the image of the same grid. A detector (or two
//! detectors in two modalities, e.g. a thermal image of inverted polarity) may therefore number
//! the corners either way. Reversing the list maps board point `p` to `2 c - p` (`c` the grid
//! centre), so the board pose changes from `cam_from_board` to `cam_from_board * flip()`;
//! [`Board::flip`] is that transform. Square grids (`cols == rows`) are also ambiguous under
//! 90° turns and are rejected.

use crate::error::{CalibError, Result};
use nalgebra::{Point3, Translation3, UnitQuaternion, Vector3};
use rdh_core::Pose;

/// A planar chessboard described by its inner corners.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Board {
    /// Inner corners per row (OpenCV's pattern width).
    pub cols: usize,
    /// Inner corners per column (OpenCV's pattern height).
    pub rows: usize,
    /// Side of a square, metres.
    pub square: f64,
}

impl Board {
    /// A board of `cols x rows` inner corners and squares of `square` metres.
    pub fn new(cols: usize, rows: usize, square: f64) -> Result<Board> {
        if cols < 2 || rows < 2 {
            return Err(CalibError::BadBoard(format!(
                "{cols}x{rows} inner corners: need at least 2 in each direction"
            )));
        }
        if cols == rows {
            return Err(CalibError::BadBoard(format!(
                "{cols}x{rows} inner corners: a square grid is ambiguous under 90° turns, use a board with different counts"
            )));
        }
        if !(square.is_finite() && square > 0.0) {
            return Err(CalibError::BadBoard(format!(
                "square size {square} m must be positive"
            )));
        }
        Ok(Board { cols, rows, square })
    }

    /// The paper's heated hollow board: 7x4 squares of 30 mm, i.e. 6x3 inner corners.
    pub fn paper() -> Board {
        Board {
            cols: 6,
            rows: 3,
            square: 0.030,
        }
    }

    /// Number of inner corners.
    pub fn len(&self) -> usize {
        self.cols * self.rows
    }

    /// Always false: a board has at least 2x2 corners (here for clippy's `len` rule).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The corners in the board frame, in detection order (metres).
    pub fn object_points(&self) -> Vec<Point3<f64>> {
        (0..self.rows)
            .flat_map(|r| {
                (0..self.cols)
                    .map(move |c| Point3::new(c as f64 * self.square, r as f64 * self.square, 0.0))
            })
            .collect()
    }

    /// The centre of the corner grid in the board frame.
    pub fn centre(&self) -> Point3<f64> {
        Point3::new(
            (self.cols - 1) as f64 * self.square / 2.0,
            (self.rows - 1) as f64 * self.square / 2.0,
            0.0,
        )
    }

    /// The board-frame transform of reversing the corner order: a 180° turn about the grid
    /// centre's normal, `p -> 2 c - p` in the plane.
    pub fn flip(&self) -> Pose {
        let c = self.centre();
        Pose::from_parts(
            Translation3::new(2.0 * c.x, 2.0 * c.y, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI),
        )
    }

    /// Corners in the other of the two valid orders (the list reversed).
    pub fn reversed<T: Clone>(&self, corners: &[T]) -> Vec<T> {
        corners.iter().rev().cloned().collect()
    }

    /// OpenCV's pattern size (points per row, points per column).
    pub fn pattern_size(&self) -> opencv::core::Size {
        opencv::core::Size::new(self.cols as i32, self.rows as i32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn object_points_are_row_major() {
        let b = Board::paper();
        let p = b.object_points();
        assert_eq!(p.len(), 18);
        assert_eq!(p[1], Point3::new(0.03, 0.0, 0.0));
        assert_eq!(p[6], Point3::new(0.0, 0.03, 0.0));
        assert!((p[17] - Point3::new(0.15, 0.06, 0.0)).norm() < 1e-15);
        assert!((b.centre() - Point3::new(0.075, 0.03, 0.0)).norm() < 1e-15);
    }

    #[test]
    fn flip_maps_each_corner_onto_the_reversed_one() {
        let b = Board::new(9, 6, 0.025).unwrap();
        let p = b.object_points();
        let f = b.flip();
        for (i, q) in p.iter().enumerate() {
            assert!((f * q - p[p.len() - 1 - i]).norm() < 1e-12);
        }
        let r = b.reversed(&p);
        assert_eq!(r[0], p[53]);
    }

    #[test]
    fn bad_boards_are_rejected_with_a_reason() {
        assert!(Board::new(1, 5, 0.03)
            .unwrap_err()
            .to_string()
            .contains("at least 2"));
        assert!(Board::new(4, 4, 0.03)
            .unwrap_err()
            .to_string()
            .contains("square grid"));
        assert!(Board::new(6, 3, 0.0).is_err());
        assert!(Board::new(6, 3, f64::NAN).is_err());
    }
}
