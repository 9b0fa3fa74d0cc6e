//! # partloc-calib
//!
//! Intrinsic calibration: checkerboard detection, subpixel corners, Zhang initialisation,
//! Levenberg-Marquardt refinement.

pub mod board;
pub mod detect;
pub mod synthetic;

pub use board::BoardSpec;
pub use detect::{BoardDetection, DetectOptions, Rejection, detect_board};
