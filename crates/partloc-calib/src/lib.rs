//! # partloc-calib
//!
//! Intrinsic calibration: checkerboard detection, subpixel corners, Zhang initialisation,
//! Levenberg-Marquardt refinement.

pub mod board;
mod bundle;
pub mod calibrate;
pub mod detect;
pub mod pictures;
pub mod synthetic;
pub mod zhang;

pub use board::BoardSpec;
pub use calibrate::{
    Calibration, CalibrationError, CalibrationOptions, CalibrationReport, View, calibrate,
    calibrate_images, detect_all,
};
pub use detect::{BoardDetection, DetectOptions, Rejection, detect_board};
pub use pictures::{calibration_coverage, coverage_picture, draw_detection};
