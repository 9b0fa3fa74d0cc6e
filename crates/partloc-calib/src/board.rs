//! The planar checkerboard target and its corner numbering.

use nalgebra::Point3;
use serde::{Deserialize, Serialize};

/// A checkerboard described by its *inner* corners (OpenCV `patternSize`): `cols` corners per
/// row, `rows` rows, squares of `square` metres.
///
/// Corner `i = r * cols + c` sits at board coordinates `(c * square, r * square, 0)`. The board
/// frame is right-handed with z pointing into the board (away from a camera that sees its printed
/// side), so a camera looking at the board has `camera_from_board` with a positive z translation.
/// The square between corners `0, 1, cols, cols + 1` is the dark one (see
/// [`crate::detect`] for how this fixes the origin when `cols + rows` is odd).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BoardSpec {
    /// Inner corners per row (along board x).
    pub cols: usize,
    /// Rows of inner corners (along board y).
    pub rows: usize,
    /// Side of one square in metres.
    pub square: f64,
}

impl BoardSpec {
    /// A board of `cols x rows` inner corners and `square` metres squares.
    pub fn new(cols: usize, rows: usize, square: f64) -> Self {
        BoardSpec { cols, rows, square }
    }

    /// Number of inner corners.
    pub fn num_corners(&self) -> usize {
        self.cols * self.rows
    }

    /// Board coordinates of every inner corner, in corner order.
    pub fn object_points(&self) -> Vec<Point3<f64>> {
        let mut out = Vec::with_capacity(self.num_corners());
        for r in 0..self.rows {
            for c in 0..self.cols {
                out.push(Point3::new(
                    c as f64 * self.square,
                    r as f64 * self.square,
                    0.0,
                ));
            }
        }
        out
    }

    /// True when the origin can be told from the colours alone (`cols + rows` odd: the board has
    /// an odd number of squares along one side and an even number along the other, so it is not
    /// symmetric under a half turn).
    pub fn origin_from_colour(&self) -> bool {
        (self.cols + self.rows) % 2 == 1
    }
}
