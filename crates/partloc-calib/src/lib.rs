//! # partloc-calib
//!
//! Intrinsic calibration: checkerboard detection, subpixel corners, Zhang initialisation, Levenberg-Marquardt refinement.
