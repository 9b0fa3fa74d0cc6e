//! # partloc-cloud
//!
//! Point cloud processing for part localization: kd-tree, crop box, voxel grid, outlier
//! removal, RANSAC plane segmentation, normals, FPFH features and mesh sampling.
//!
//! ## Entry points
//! - [`KdTree::new`]`(&[Point3f]) -> Result<KdTree, CloudError>`: an exact one-pass kd-tree of
//!   partloc's own (built on first use; kiddo 6 kept as the measured baseline of the benches)
//!   implementing [`partloc_core::knn::NearestNeighbors`] (`nearest`, `knn`, `within_radius`,
//!   `hybrid`) with results *identical* to [`partloc_core::knn::BruteForce`], ties included;
//!   non-finite points are skipped; it also implements [`BatchNeighbors`] (a cell-list engine
//!   for many radius / hybrid queries at once, same results); [`KdTree::radius_grid`] keeps
//!   such a cell list for repeated batches ([`RadiusGrid::nearest_within`] for ICP
//!   correspondences). [`KdTree::new_built`] builds the search tree at once, on rayon's
//!   threads (the same tree), for a tree that parallel loops will query first.
//! - [`filter::crop_box`]`(cloud, min, max) -> PointCloud` (inclusive limits; PCL
//!   `PassThrough` on x, y, z) and [`filter::crop_box_indices`];
//!   [`filter::remove_points_at`]`(cloud, p, tol)` (drops the D415 invalid points at the camera
//!   origin); [`filter::voxel_downsample`]`(cloud, voxel) -> Result<PointCloud, _>` (Open3D
//!   `voxel_down_sample`, output sorted by voxel);
//!   [`filter::statistical_outlier_removal`] and [`filter::radius_outlier_removal`]
//!   `-> Result<(PointCloud, Vec<usize>), _>` (PCL semantics).
//! - [`segment_plane`]`(cloud, threshold, ransac_n, max_iterations, seed) -> Option<PlaneFit>`
//!   and [`segment_plane_with`]`(cloud, &PlaneOptions)` (early stop, axis constraint):
//!   RANSAC + least-squares refinement; [`Plane`] `{ normal, d }`, [`PlaneFit`]
//!   `{ plane, inliers }`.
//! - [`estimate_normals`]`(cloud, index, NormalSearch) -> Vec<Vector3f>`,
//!   [`estimate_normals_with_curvature`], [`orient_normals_towards`]`(points, normals,
//!   viewpoint)`; [`NormalSearch`] is [`Search`]: `Knn(k)`, `Radius(r)`,
//!   `Hybrid { radius, max_nn }`.
//! - [`compute_fpfh`]`(points, normals, index, radius, max_nn) -> Vec<[f32; 33]>` and
//!   [`compute_fpfh_for`] (a subset of query points, neighbourhoods from the full cloud).
//! - [`scan_resolution`]`(points, viewpoint, max_range) -> Option<ScanResolution>`: the scan's
//!   angular resolution (focal length in pixels) from the density of its planar patches;
//!   [`ScanResolution::footprint`]`(range)`, the pixel spacing on a surface at that range.
//! - [`sample_mesh_uniform`]`(mesh, n, seed)`, [`sample_mesh_poisson_disk`]`(mesh, n, seed)`,
//!   [`sample_mesh_with_spacing`]`(mesh, spacing, seed)` `-> Result<PointCloud, _>`, with
//!   triangle normals.
//!
//! A typical scene pipeline: `crop_box` -> `remove_points_at` -> `voxel_downsample` ->
//! `KdTree::new` -> `segment_plane` (remove the table) -> `estimate_normals` +
//! `orient_normals_towards(camera)` -> `compute_fpfh`.
//!
//! ## Conventions
//! - Units: metres (and radians) everywhere; squared distances in square metres. Points are
//!   `f32`; estimation (centroids, covariances, planes) is done in `f64`.
//! - Non-finite points are never returned by a search and are dropped by every filter; outputs
//!   of filters are unorganized clouds keeping all attributes.
//! - Deterministic: the same input and seed give bit-identical output on any thread count.
//!   Parallel stages work on fixed-size chunks whose results are combined in chunk order; no
//!   parallel float reductions. RANSAC draws its hypotheses from `rand_pcg::Pcg64` seeded by
//!   the caller, in fixed batches.
//! - Neighbour lists are sorted by (squared distance, index), exactly like `BruteForce`;
//!   the point itself is part of its own neighbourhood (as in PCL and Open3D) unless a
//!   function says otherwise (FPFH and the outlier filters exclude it).
//! - Semantics follow PCL / Open3D; every function documents its reference and any
//!   difference (ordering is always deterministic here, where the libraries' is not).
//! - Errors are [`CloudError`]; invalid input never panics.
//!
//! ## Performance
//! `cargo bench -p partloc-cloud` (divan, `benches/cloud.rs`) times every stage on the real
//! D415 scene `clouds/d415_template_scenes/scene_0_base_link.pcd` under `PARTLOC_DATA` and
//! the kd-tree on 100k synthetic points. Per-point passes are parallel over fixed chunks;
//! normals, FPFH, the outlier filters and [`BatchNeighbors`] queries use a cell list (grid of
//! cells no smaller than the radius) whose results equal the kd-tree's per-query answers.

pub mod batch;
mod eigen3;
pub mod filter;
pub mod fpfh;
pub mod kdtree;
pub mod normals;
pub mod plane;
mod radix;
pub mod resolution;
pub mod sample;

pub use batch::{BatchNeighbors, NeighborLists, RadiusGrid, Search};
pub use fpfh::{Fpfh, compute_fpfh, compute_fpfh_for};
pub use kdtree::KdTree;
pub use normals::{
    NormalSearch, estimate_normals, estimate_normals_with_curvature, orient_normals_towards,
};
pub use plane::{Plane, PlaneFit, PlaneOptions, segment_plane, segment_plane_with};
pub use resolution::{ScanResolution, scan_resolution};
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
