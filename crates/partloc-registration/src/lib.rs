//! # partloc-registration
//!
//! Rigid registration of point clouds: global RANSAC on feature correspondences, local ICP
//! refinement, and the scores used to compare poses. Nearest-neighbour queries in 3-D go through
//! [`partloc_core::knn::NearestNeighbors`] (pass the kd-tree of `partloc-cloud`, built over the
//! target points).
//!
//! ## Entry points
//! - [`ransac_on_features`]: Open3D's `registration_ransac_based_on_feature_matching`: match
//!   descriptors (e.g. 33-D FPFH) source -> target, optionally mutually filtered, then RANSAC.
//! - [`ransac_feature_matching`]: RANSAC over given [`Correspondence`]s ([`RansacConfig`],
//!   [`RansacResult`]).
//! - [`match_features`]: exact nearest-descriptor correspondences, top-k and mutual filter
//!   ([`FeatureMatchConfig`]; [`features::nearest_descriptors`] for raw neighbours).
//! - [`icp()`]: point-to-point, point-to-plane (on the target's or the source's normals),
//!   symmetric or plane-to-plane GICP refinement with robust kernels ([`IcpConfig`],
//!   [`IcpMethod`], [`RobustKernel`], [`IcpResult`]); [`icp_clouds`] takes two `PointCloud`s,
//!   [`icp_with_normal_field`] target normals computed on demand ([`NormalField`]).
//! - [`icp_with_options`]: the same with [`IcpOptions`]: a one-sided plane constraint on the
//!   source in the same Gauss–Newton system ([`HalfSpacePenalty`], e.g. a part kept out of the
//!   table it rests on) and the rejection of pairs whose normals disagree.
//! - [`ppf_match`] (cargo feature `ppf`, on by default; and [`ppf_match_top`], with a chosen
//!   number of pose clusters): global
//!   alignment by point pair feature voting (Drost 2010) against a
//!   [`PpfModel`] table ([`PpfConfig`], [`PpfHypothesis`]); needs only oriented points, so a CAD
//!   model's full surface matches a one-sided scan. [`PpfModel::to_parts`] /
//!   [`PpfModel::from_parts`] ([`PpfParts`]) save and reload a table exactly.
//! - [`evaluate_registration`]: fitness / inlier RMSE of a pose ([`RegistrationScore`]).
//! - [`rigid_from_correspondences`]: closed-form weighted rigid fit (Kabsch / Umeyama).
//! - [`se3::exp_se3`]: the SE(3) exponential used for the Gauss–Newton steps.
//!
//! A typical localisation: downsample both clouds, estimate normals and FPFH, run
//! [`ransac_on_features`] with a threshold of ~1.5 voxels, then [`icp()`] from its pose with a
//! threshold of ~0.5-1 voxel, and accept on the final fitness and RMSE.
//!
//! ## Conventions
//! - Transforms are named `target_from_source`: `p_target = target_from_source * p_source`.
//!   Every entry point takes the source first and returns `target_from_source`.
//! - Units are metres (points, thresholds, RMSE) and radians (angles, rotation tolerances).
//! - Points and normals are `f32` storage; all estimation is done in `f64`.
//! - Scores (Open3D's semantics, shared by ICP, RANSAC and [`evaluate_registration`], which
//!   agree exactly for the same pose and threshold `d`):
//!   - *fitness*: fraction of the (finite) source points whose nearest target point, after
//!     transforming the source point, is within `d`; in `[0, 1]`, higher is better;
//!   - *inlier RMSE*: root mean square of those nearest-neighbour distances, in metres;
//!   - *number of correspondences*: the count of such inlier source points;
//!   - RANSAC additionally reports `num_inliers`, the number of input correspondences that the
//!     pose maps within `d`.
//! - Determinism: the same input (and `seed`) gives bit-identical output on any number of rayon
//!   threads: sums run over fixed-size chunks combined in order, RANSAC samples are drawn from a
//!   seeded `Pcg64` before being evaluated in parallel, ties break towards the lowest index.
//! - Errors: [`RegistrationError`] for inconsistent input (lengths, missing normals, bad
//!   configuration). A registration that fails to converge or finds nothing is a normal result
//!   (`converged = false`, fitness 0), never a panic.

pub mod error;
pub mod features;
pub mod icp;
pub mod kabsch;
#[cfg(feature = "ppf")]
pub mod ppf;
pub mod ransac;
mod reduce;
pub mod score;
pub mod se3;

pub use error::RegistrationError;
pub use features::{Correspondence, FeatureMatchConfig, match_features};
pub use icp::{
    HalfSpacePenalty, IcpConfig, IcpMethod, IcpOptions, IcpResult, NormalField, RobustKernel, icp,
    icp_clouds, icp_with_normal_field, icp_with_options,
};
pub use kabsch::rigid_from_correspondences;
#[cfg(feature = "ppf")]
pub use ppf::{PpfConfig, PpfHypothesis, PpfModel, PpfParts, ppf_match, ppf_match_top};
pub use ransac::{RansacConfig, RansacResult, ransac_feature_matching, ransac_on_features};
pub use score::{RegistrationScore, evaluate_registration};
