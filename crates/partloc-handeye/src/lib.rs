//! # partloc-handeye
//!
//! Robot-camera calibration: PnP, hand-eye solvers (AX=XB, AX=ZB), joint refinement, frames.
