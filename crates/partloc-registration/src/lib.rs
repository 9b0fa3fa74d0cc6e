//! # partloc-registration
//!
//! Registration: RANSAC on feature correspondences, ICP (point-to-point, point-to-plane) over one optimizer, scores.
