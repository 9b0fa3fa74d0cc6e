//! # partloc-registration
//!
//! Rigid registration of point clouds: global RANSAC on feature correspondences, then local ICP
//! refinement, and the scores used to compare poses.
//!
//! ## Entry points
//! - [`kabsch::rigid_from_correspondences`]: closed-form weighted rigid fit (Kabsch / Umeyama).
//! - [`kabsch::rigid_from_correspondences`]: closed-form weighted rigid fit.
//!
//! ## Conventions
//! - Transforms are named `target_from_source`: `p_target = target_from_source * p_source`.
//! - Units are metres (distances, thresholds) and radians (angles).
//! - Points are `f32` storage; all estimation is done in `f64`.
//! - Results are deterministic: the same input (and seed) gives bit-identical output on any
//!   number of rayon threads.

pub mod error;
pub mod features;
pub mod icp;
pub mod kabsch;
pub mod ransac;
mod reduce;
pub mod score;
pub mod se3;

pub use error::RegistrationError;
pub use features::{Correspondence, FeatureMatchConfig, match_features};
pub use icp::{IcpConfig, IcpMethod, IcpResult, RobustKernel, icp};
pub use kabsch::rigid_from_correspondences;
pub use ransac::{RansacConfig, RansacResult, ransac_feature_matching, ransac_on_features};
pub use score::{RegistrationScore, evaluate_registration};
