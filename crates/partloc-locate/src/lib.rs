//! # partloc-locate
//!
//! The localization pipeline of partloc: given one or more models of a part (partial-view
//! templates or CAD meshes) and a scene cloud, return the part's 6-DoF pose, its scores and
//! whether it is there at all.
//!
//! ## Entry points
//! - [`LocateConfig`]: every parameter, with defaults (`config/locate.toml` lists them).
//! - [`Model::from_cloud`] / [`Model::from_mesh`]: model preparation (sampling, normals, FPFH).
//! - [`Model::to_bytes`] / [`Model::from_bytes`]: a prepared model saved and loaded (versioned
//!   binary format, see [`model_file`]).
//! - [`SensorViewpoint::of`]: where the sensor was (configured, the file's record, the
//!   recorder's invalid point, or the origin of a camera-frame cloud; else unknown).
//! - [`Scene::prepare`]: scene clean-up, table removal, features; [`Scene::resolution`]: the
//!   scan's angular resolution measured from it.
//! - [`locate`]: global alignment and refinement of every model, best one by score, decision;
//!   [`LocateResult::verdict`]: found, ambiguous (with the rival pose) or not found (with the
//!   tests that refused it).
//! - [`noise::measure_on_table`]: the scan's depth noise ([`ScanNoise`], in a
//!   [`partloc_core::sensor`] profile's shape), which sets the fit's distances
//!   ([`LocateConfig::fit_at_noise`]); [`Scene::noise`] holds it.
//! - [`LocateResult::hypotheses`]: every hypothesis refined and scored, with all its evidence
//!   (`partloc locate --trace`).
//!
//! Cargo feature `ppf` (default): point pair voting (Drost 2010, patented; see the README);
//! without it the hypotheses come from RANSAC on FPFH correspondences.
//!
//! ## Stages
//! 1. Scene clean-up: drop the repeated invalid point (the recorder's camera origin), points beyond
//!    `scene.max_range` from the sensor, and outside the optional crop box. Without a known
//!    sensor position ([`SensorViewpoint`]) no pose is reported.
//! 2. Voxel grid (centroid) at a voxel derived from the model's diameter.
//! 3. RANSAC plane (the table) removed for the search, with a band of three times the table's own
//!    scatter; kept for scoring. The scan's depth noise measured on it ([`noise`]): every
//!    inlier distance of the fit is set through the noise at the part
//!    ([`LocateConfig::fit_at_noise`]).
//! 4. Normals (oriented to the sensor); Euclidean clusters of the points off the table.
//! 5. Hypotheses: point pair voting (Drost 2010, the default) on the neighbourhood of each
//!    part-sized cluster, or RANSAC on FPFH correspondences (`global.method = "fpfh"`, the
//!    thesis's). Hypotheses that sink the part into the table are dropped; the rest are ranked by
//!    the fitness of the points expected to be visible.
//! 6. Point-to-plane ICP: coarse on the voxel clouds (CAD: the expected-visible points), fine on
//!    the full-resolution model against the full-resolution scene around the pose (a second pass
//!    when the first moved it); CAD meshes' fine ICP with the symmetric objective (their exact
//!    normals with the scan's, [`FineObjective`]).
//! 7. CAD meshes: candidates compared by a truncated chamfer cost over the scene around them;
//!    near-symmetric alternatives (turns about a symmetry axis, half and quarter turns about the
//!    principal axes) tried; two different poses that explain the scene equally well are reported
//!    as ambiguous.
//! 8. Scores and decision (see [`Candidate`] and [`DecisionConfig`]): fitness of the
//!    expected-visible points not hidden by other objects (CAD: without the silhouette band and
//!    the pixels the sensor dropped), inlier RMSE, see-through, unoccluded fraction, outline
//!    continuation (CAD), the fraction below the table and the fraction embedded in another
//!    object (a body sunk into a distractor, see [`plausibility`]); for CAD meshes also the scan
//!    inside the model's holes at the rim's level ([`plausibility::filled_holes`]) and the
//!    largest linked group of seen-through model points ([`plausibility::largest_group`]),
//!    its limit scaled with the scan's footprint beyond the validated one
//!    ([`DecisionConfig::seen_through_group_limit`]). Every test made is recorded in
//!    [`Candidate::checks`] ([`Check`]: evidence, value, limit, configuration key, outcome;
//!    [`Candidate::refused_by`]); an ambiguous candidate carries its [`Rival`].
//!
//! ## Conventions
//! - Metres inside; poses are `scene_from_model`.
//! - Deterministic: the same inputs and seed give bit-identical poses and scores on any number of
//!   threads.

// Without point pair voting, the ranking of its hypotheses and the resting-pose sweep that joins
// them are unused.
#![cfg_attr(not(feature = "ppf"), allow(dead_code))]

mod cluster;
mod config;
mod matching;
mod model;
pub mod model_file;
pub mod noise;
mod pipeline;
pub mod plausibility;
pub mod resting;
mod scene;
pub mod symmetry;
pub mod visibility;

pub use config::{
    AutoLength, DecisionConfig, FeatureConfig, FineObjective, FitDistances, GlobalConfig,
    GlobalMethod, LocateConfig, PlaneConfig, RefineConfig, RestingConfig, SceneConfig,
    SensorSetting,
};
pub use model::{Model, ModelKind};
pub use model_file::{MODEL_FILE_MAGIC, MODEL_FILE_VERSION};
pub use noise::ScanNoise;
pub use pipeline::{
    Candidate, Check, LocateResult, Rival, Timings, Verdict, chamfer_terms, evaluate_pose, locate,
};
pub use scene::{
    MAX_COARSENESS, MAX_VIEW_HALF_ANGLE_DEG, Scene, SensorViewpoint, TABLE_MIN_WIDTH_VOXELS,
    VALIDATED_FOOTPRINT_M, view_spread_about_deg, view_spread_deg,
};

/// Errors of the pipeline (the inputs cannot be used).
#[derive(Debug, thiserror::Error)]
pub enum LocateError {
    /// The scene has no usable point after clean-up.
    #[error("scene has no valid point after clean-up ({0})")]
    EmptyScene(String),
    /// The model has too few points.
    #[error("model '{name}' is unusable: {reason}")]
    BadModel {
        /// Model name (usually its path).
        name: String,
        /// What is wrong.
        reason: String,
    },
    /// The model does not fit in the scene (a unit mismatch, usually).
    #[error(
        "model '{name}' ({model_size:.3} m across) is larger than the scene ({scene_size:.3} m across): are model and scene in the same unit?"
    )]
    ModelLargerThanScene {
        /// Model name.
        name: String,
        /// Model diameter, metres.
        model_size: f64,
        /// Scene diameter, metres.
        scene_size: f64,
    },
    /// A prepared model's bytes are malformed (see [`model_file`]).
    #[error("prepared model file is malformed: {0}")]
    BadModelFile(String),
    /// A prepared model was prepared with other values of keys its data depends on.
    #[error(
        "prepared model '{name}' was prepared with {key} = {prepared}, the configuration has {current}: prepare it again with this configuration"
    )]
    PreparedWithOtherConfig {
        /// Model name stored in the file.
        name: String,
        /// The configuration key (e.g. `features.voxel_size`).
        key: &'static str,
        /// Its value at preparation.
        prepared: String,
        /// Its value now.
        current: String,
    },
    /// No model given.
    #[error("no model given")]
    NoModel,
    /// A lower-level failure.
    #[error("{0}")]
    Other(String),
}
