//! # partloc-cloud
//!
//! Point cloud processing: kd-tree, crop, voxel grid, outlier removal, plane segmentation,
//! normals, FPFH, mesh sampling.
//!
//! ## Entry points
//! - [`KdTree`]: kiddo-backed index implementing [`partloc_core::knn::NearestNeighbors`]
//!   with results identical to [`partloc_core::knn::BruteForce`] (ties included).
//!
//! ## Conventions
//! - Units: metres (and radians) everywhere; squared distances are in square metres.
//! - Non-finite points are never returned by a search and are dropped by every filter.
//! - Deterministic: the same input (and seed) gives bit-identical output on any thread count.
//!   Parallel stages work on fixed-size chunks whose results are combined in chunk order.
//! - Neighbour lists are sorted by (squared distance, index), like `BruteForce`.

pub mod batch;
mod eigen3;
pub mod filter;
pub mod fpfh;
pub mod kdtree;
pub mod normals;
pub mod plane;
mod radix;
pub mod sample;

pub use batch::{BatchNeighbors, NeighborLists, Search};
pub use fpfh::{Fpfh, compute_fpfh, compute_fpfh_for};
pub use kdtree::KdTree;
pub use normals::{
    NormalSearch, estimate_normals, estimate_normals_with_curvature, orient_normals_towards,
};
pub use plane::{Plane, PlaneFit, PlaneOptions, segment_plane, segment_plane_with};
pub use sample::{sample_mesh_poisson_disk, sample_mesh_uniform, sample_mesh_with_spacing};

/// Errors of the cloud-processing functions.
#[derive(Debug, thiserror::Error)]
pub enum CloudError {
    /// The kd-tree could not be built.
    #[error("kd-tree construction failed for {points} points: {message}")]
    KdTreeBuild {
        /// Number of points given.
        points: usize,
        /// What kiddo reported.
        message: String,
    },
    /// A parameter is out of its valid range.
    #[error("invalid parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// Value given (formatted).
        value: String,
        /// Why it was rejected.
        reason: &'static str,
    },
    /// Attribute lengths of a cloud do not match its points.
    #[error("invalid cloud: {0}")]
    InvalidCloud(String),
}
