//! The pipeline's parameters, with defaults that work on the D415 recordings without tuning.
//!
//! `config/locate.toml` in the repository lists every key with its default and a comment.

use serde::{Deserialize, Serialize};

/// A length that is either given or derived from the model's size.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(untagged)]
pub enum AutoLength {
    /// Derived from the model (see [`FeatureConfig::voxel_size`]).
    #[default]
    #[serde(with = "auto_str")]
    Auto,
    /// Given in metres.
    Metres(f64),
}

mod auto_str {
    use serde::{Deserialize, Deserializer, Serializer};
    pub fn serialize<S: Serializer>(s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str("auto")
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<(), D::Error> {
        let s = String::deserialize(d)?;
        if s == "auto" {
            Ok(())
        } else {
            Err(serde::de::Error::custom(format!(
                "expected \"auto\" or a length in metres, got \"{s}\""
            )))
        }
    }
}

/// Everything `locate` needs to know.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LocateConfig {
    /// Seed of every randomized step.
    pub seed: u64,
    /// Scene clean-up.
    pub scene: SceneConfig,
    /// Support-plane removal.
    pub plane: PlaneConfig,
    /// Sampling and descriptors.
    pub features: FeatureConfig,
    /// Global alignment.
    pub global: GlobalConfig,
    /// Hypotheses from the part's resting poses on the table (CAD meshes).
    pub resting: RestingConfig,
    /// ICP refinement.
    pub refine: RefineConfig,
    /// The found / not-found decision.
    pub decision: DecisionConfig,
}

impl Default for LocateConfig {
    fn default() -> Self {
        LocateConfig {
            seed: 42,
            scene: SceneConfig::default(),
            plane: PlaneConfig::default(),
            features: FeatureConfig::default(),
            global: GlobalConfig::default(),
            resting: RestingConfig::default(),
            refine: RefineConfig::default(),
            decision: DecisionConfig::default(),
        }
    }
}

/// Scene clean-up before anything else.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SceneConfig {
    /// Points farther than this from the sensor are dropped (metres).
    pub max_range: f64,
    /// Optional crop box minimum corner (scene frame, metres, inclusive).
    pub crop_min: Option<[f64; 3]>,
    /// Optional crop box maximum corner.
    pub crop_max: Option<[f64; 3]>,
    /// Detect and remove a point repeated for many pixels (invalid depth written as one
    /// position, the camera origin, by the thesis recorder); it becomes the viewpoint.
    pub remove_repeated_point: bool,
    /// Sensor position in the scene frame when it is known (otherwise detected or the origin).
    pub viewpoint: Option<[f64; 3]>,
    /// The depth camera: the shape of its noise model, scaled to the noise measured on the
    /// scan's table, and the model as it is where there is no table (see [`crate::noise`]).
    pub sensor: SensorSetting,
}

/// Which sensor profile shapes the scan's noise model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SensorSetting {
    /// Measured on the table in the D415's shape; the D415's noise without a table.
    #[default]
    Auto,
    /// Intel RealSense D415.
    D415,
    /// Intel RealSense D435.
    D435,
    /// Orbbec Astra.
    Astra,
}

impl SensorSetting {
    /// The profile whose shape the noise model takes.
    pub fn profile(self) -> partloc_core::sensor::SensorKind {
        use partloc_core::sensor::SensorKind;
        match self {
            SensorSetting::Auto | SensorSetting::D415 => SensorKind::D415,
            SensorSetting::D435 => SensorKind::D435,
            SensorSetting::Astra => SensorKind::Astra,
        }
    }
}

impl Default for SceneConfig {
    fn default() -> Self {
        SceneConfig {
            max_range: 1.5,
            crop_min: None,
            crop_max: None,
            remove_repeated_point: true,
            viewpoint: None,
            sensor: SensorSetting::Auto,
        }
    }
}

/// Removal of the support plane.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlaneConfig {
    /// Remove the dominant plane before feature matching.
    pub enabled: bool,
    /// Inlier distance of the plane (metres).
    pub distance_threshold: f64,
    /// RANSAC iterations.
    pub iterations: usize,
}

impl Default for PlaneConfig {
    fn default() -> Self {
        PlaneConfig {
            enabled: true,
            distance_threshold: 0.008,
            iterations: 400,
        }
    }
}

/// Sampling density and descriptor radii.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FeatureConfig {
    /// Voxel size; `auto` = model diameter / 28, clamped to [2 mm, 10 mm].
    pub voxel_size: AutoLength,
    /// Normal radius = factor x voxel (at most 30 neighbours).
    pub normal_radius_factor: f64,
    /// FPFH radius = factor x voxel (at most 100 neighbours).
    pub fpfh_radius_factor: f64,
}

impl Default for FeatureConfig {
    fn default() -> Self {
        FeatureConfig {
            voxel_size: AutoLength::Auto,
            normal_radius_factor: 2.5,
            fpfh_radius_factor: 5.0,
        }
    }
}

impl FeatureConfig {
    /// The voxel size for a model of the given diameter (metres).
    pub fn voxel_for_diameter(&self, diameter: f64) -> f64 {
        match self.voxel_size {
            AutoLength::Metres(v) => v,
            AutoLength::Auto => (diameter / 28.0).clamp(0.002, 0.010),
        }
    }
}

/// How the global alignment draws its hypotheses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum GlobalMethod {
    /// Point pair feature voting (Drost 2010): works for CAD surfaces, whose local descriptors
    /// differ from a one-sided scan's, and for recorded views alike.
    #[default]
    Ppf,
    /// RANSAC on FPFH correspondences (the thesis's method; Open3D's
    /// `registration_ransac_based_on_feature_matching`).
    Fpfh,
}

/// Global alignment by RANSAC on feature correspondences or by point pair voting.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GlobalConfig {
    /// `ppf` or `fpfh`.
    pub method: GlobalMethod,
    /// Point pair sampling step and distance bin = factor x model diameter.
    pub ppf_step_factor: f64,
    /// Every n-th sampled scene point is a voting reference.
    pub ppf_reference_stride: usize,
    /// Pose clusters of the voting verified (coarse score, then ICP on the best).
    pub ppf_hypotheses: usize,
    /// Point pair feature bins holding more than this factor times the mean non-empty bin are
    /// dropped: frequent features (a box's right angles) cost most votes and say least (0 keeps
    /// all).
    pub ppf_max_bucket_factor: f64,
    /// Inlier distance = factor x voxel.
    pub distance_factor: f64,
    /// Correspondences per sample (3 or 4).
    pub ransac_n: usize,
    /// Edge-length pre-check ratio (Open3D's CorrespondenceCheckerBasedOnEdgeLength).
    pub edge_length_ratio: f64,
    /// Iteration cap.
    pub max_iterations: usize,
    /// Stop when this confidence of having drawn an all-inlier sample is reached.
    pub confidence: f64,
    /// Number of distinct best hypotheses refined by ICP.
    pub hypotheses: usize,
    /// Candidate descriptors per model point.
    pub top_k: usize,
    /// Clusters off the table (of about the part's size) searched separately.
    pub max_clusters: usize,
}

impl Default for GlobalConfig {
    fn default() -> Self {
        GlobalConfig {
            // Point pair voting where it is built in (cargo feature `ppf`).
            method: if cfg!(feature = "ppf") {
                GlobalMethod::Ppf
            } else {
                GlobalMethod::Fpfh
            },
            ppf_step_factor: 0.05,
            ppf_reference_stride: 5,
            ppf_hypotheses: 16,
            ppf_max_bucket_factor: 2.0,
            distance_factor: 1.5,
            ransac_n: 3,
            edge_length_ratio: 0.9,
            max_iterations: 100_000,
            confidence: 0.999,
            hypotheses: 8,
            top_k: 1,
            max_clusters: 6,
        }
    }
}

/// Hypotheses from a CAD part's stable resting poses (faces of its convex hull that hold the
/// centre of mass; see `partloc_locate::resting`): each put onto the scene's table over each
/// search target and swept about the table normal. They join the point pair voting's
/// hypotheses in the coarse ICP; the refinement and the decision treat them alike. They find a
/// part that shows the sensor only a thin face (a relay standing on its narrow end), which the
/// voting misses.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RestingConfig {
    /// Generate them (CAD meshes in a scene with a table plane). On by default: they find the
    /// L-bracket seen edge-on that the voting misses (parts_single_v1 60 of 60, 59 without), for
    /// a sweep of about 5 ms per image (relay_single_v1 median 0.086 s with and without them in
    /// the same run, alternating).
    pub enabled: bool,
    /// Step of the sweep about the table normal (degrees); the best placements are then refined
    /// by halving steps three times (to an eighth of it).
    pub yaw_step_deg: f64,
    /// Best distinct placements (over all targets) handed to the coarse ICP.
    pub hypotheses: usize,
    /// Search targets swept, best size match first.
    pub max_targets: usize,
}

impl Default for RestingConfig {
    fn default() -> Self {
        RestingConfig {
            enabled: true,
            yaw_step_deg: 15.0,
            hypotheses: 2,
            max_targets: 2,
        }
    }
}

/// ICP refinement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RefineConfig {
    /// Coarse stage correspondence distance = factor x voxel.
    pub coarse_distance_factor: f64,
    /// Fine stage correspondence distance (metres).
    pub fine_distance: f64,
    /// Iterations per stage.
    pub max_iterations: usize,
    /// Best distinct coarse hypotheses refined at full resolution.
    pub fine_candidates: usize,
    /// CAD surfaces on a table: weight of a one-sided constraint in the fine ICP that keeps the
    /// part's points out of the table (see `partloc_registration::HalfSpacePenalty`), as the
    /// penalty's total weight over the correspondences' (the same weight spread over the
    /// model's dense points); 0 switches it off.
    pub table_weight: f64,
    /// CAD surfaces: when the fine ICP leaves a pose below `decision.min_fitness_cad`, the pose
    /// before it is scored too, and the better of the two (by the decision's ranking) is kept.
    pub keep_better_coarse: bool,
    /// CAD surfaces: the residual the fine ICP minimises (recorded views always use
    /// point-to-plane). See [`FineObjective`].
    pub cad_fine_objective: FineObjective,
}

/// The residual of the fine ICP for CAD surfaces.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum FineObjective {
    /// `n_scene . (T m - s)`: the scan's normal alone (PCA of 12 scan points, noisy, and
    /// bent at the part's edges).
    PointToPlane,
    /// `(R n_model + n_scene) . (T m - s)`: Rusinkiewicz's symmetric objective (2019, "A
    /// symmetric objective function for ICP", eq. 6), the CAD mesh's exact normal with the
    /// scan's. Against point-to-plane: median rotation error relay_single_v1 0.12 -> 0.04 deg,
    /// parts_single_v1 0.35 -> 0.24, relay_noisy_s102 0.36 -> 0.21, relay99 0.29 -> 0.23; on
    /// twelve synthetic sets no fewer right poses (5 deg / 5 mm) on any, three more in all; on
    /// three relay sets (relay_noisy_s102, relay_noisy_s104, relay99) over four seeds 218 right
    /// poses against 209, two wrong ones reported against two. In the D415 x sweep the CAD pose
    /// within 0.5-1.8 deg of the template pose (point-to-plane 1.0-2.3).
    #[default]
    Symmetric,
}

impl Default for RefineConfig {
    fn default() -> Self {
        RefineConfig {
            coarse_distance_factor: 2.0,
            fine_distance: 0.003,
            max_iterations: 30,
            fine_candidates: 2,
            table_weight: 0.0,
            keep_better_coarse: true,
            cad_fine_objective: FineObjective::Symmetric,
        }
    }
}

/// The distances of the fit at one pose, set through the scan's noise there (see
/// [`LocateConfig::fit_at_noise`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitDistances {
    /// The scan's depth noise at the pose (metres).
    pub sigma_m: f64,
    /// A model point with a scene point within this distance is an inlier (metres).
    pub inlier_m: f64,
    /// The largest inlier RMSE of an accepted pose (metres).
    pub max_rmse_m: f64,
}

/// When a pose counts as found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DecisionConfig {
    /// Minimum inlier fraction of the model points expected to be visible (recorded views).
    pub min_fitness: f64,
    /// The same for CAD surfaces, whose expected-visible points leave out a voxel along the
    /// silhouette (where depth sensors drop pixels), so that the fraction is higher for a right
    /// pose and the bar can be too.
    pub min_fitness_cad: f64,
    /// Maximum inlier RMSE (metres).
    pub max_rmse: f64,
    /// Maximum fraction of expected-visible model points in space the sensor saw through.
    pub max_see_through: f64,
    /// Minimum fraction of the self-visible model points not hidden by other objects.
    pub min_unoccluded: f64,
    /// Maximum fraction of the model's outline where the scene surface continues the model's
    /// surface (a pose fitted onto a face of something larger; see
    /// `visibility::silhouette_continuation`).
    pub max_continuation: f64,
    /// Maximum fraction of the model's points below the table (by more than the table band; a
    /// voxel more for unrefined hypotheses): parts rest on the table, not inside it.
    pub max_under_table: f64,
    /// Maximum number of model points embedded in another object, as a fraction of the
    /// self-visible ones: points that lie behind a scene surface the model does not explain, by
    /// more than two fine distances (the noise) and less than `embedded_depth` (a part whose
    /// body is sunk into a distractor; see `plausibility`). 1 turns the check off.
    pub max_embedded: f64,
    /// The thickness every object is assumed to have behind its visible surface (metres): a
    /// model point closer than this behind a foreign surface is inside that object.
    pub embedded_depth: f64,
    /// CAD meshes: the largest fraction of the rays through the model's holes (or into its
    /// recesses) along which the scan may show a surface at the level of the hole's rim
    /// (inside the hole, where the part claims free space; see `plausibility::filled_holes`),
    /// when at least `min_filled_hole_cells` rays do. 1 turns the check off. Measured
    /// at the 441 found poses of the recall sets (parts_single_v1, relay_single_v1, the
    /// generator sets parts_s2, parts_s5, parts_distractors_s3, parts_noise2x_s4,
    /// other_parts_s31 and the four relay sets): at most 3 filled rays (of 29, 0.10), and where
    /// the fraction passes 0.3 at most 1; the 29 poses on absent parts of seeds 5-16: 10 of
    /// them 8 to 23 filled at fractions 0.39 to 1 (the L-bracket's plate on a box top, the
    /// flanged cylinder's bore flush with a distractor's top).
    pub max_filled_holes: f64,
    /// The number of filled hole rays (half-voxel cells) below which the check above says
    /// nothing: a mixed pixel or two at the rim of a small hole, or a rim shifted by a cell
    /// by the pose's error (right poses: at most 3).
    pub min_filled_hole_cells: usize,
    /// CAD meshes: the largest group of seen-through expected-visible model points (linked at
    /// 1.5 dense spacings) a pose may have: a larger one is a feature of the part (pins, a
    /// hub) where the scan shows what lies behind it (see `plausibility::largest_group`).
    /// Measured at the 441 found poses of the recall sets (parts_single_v1,
    /// relay_single_v1, the generator sets parts_s2, parts_s5, parts_distractors_s3,
    /// parts_noise2x_s4, other_parts_s31 and the four relay sets): at most 12 points; the poses on
    /// absent parts (seeds 5-16, 29 poses) 0 to 44 (over the bound: the flanged cylinder 44,
    /// the box part with its pins over the table 23, the L-bracket 19; next below: 14, 11, 11).
    /// The bound is 1.5 times the right poses' largest.
    pub max_seen_through_group: usize,
    /// CAD meshes: a pose is ambiguous (reported not found) when another accepted pose, not the
    /// same pose of the part, explains the scene within this fraction of its chamfer cost (a
    /// box-like part seen on its narrow side, turned end for end).
    pub ambiguity_margin: f64,
    /// CAD meshes: Gauss–Newton steps that move each accepted pose to the nearest minimum of the
    /// chamfer cost (both sides: the model's visible points to the scene and the scene near the
    /// pose to the model) before the poses are compared by it (0 = off). The comparison and the
    /// ambiguity test see each pose at its best; the reported pose stays the fine ICP's. Not run
    /// for a model with a symmetry axis (the rotation about it is unobservable).
    pub polish_iterations: usize,
    /// The inlier distance in units of the scan's depth noise at the part (see
    /// [`crate::noise`] and [`LocateConfig::fit_at_noise`]); `refine.fine_distance` is its
    /// floor.
    pub noise_inlier_factor: f64,
    /// Stop searching further clusters once an accepted pose reaches this fitness.
    pub early_accept_fitness: f64,
    /// CAD meshes: judge a pose in a scan coarser at the part than the validated footprint
    /// ([`crate::VALIDATED_FOOTPRINT_M`]) with the seen-through group's size scaled to its
    /// footprint ([`DecisionConfig::seen_through_group_limit`]); false keeps the configured
    /// limits everywhere.
    pub scale_to_footprint: bool,
}

impl DecisionConfig {
    /// The seen-through group's largest size for a scan `coarseness` times coarser at the part
    /// than the validated footprint ([`crate::VALIDATED_FOOTPRINT_M`]): the group is an area of
    /// the model's surface that the sensor's edge dropout covers in pixels, so the limit grows
    /// with the footprint's square. The distances stay as configured: scaled too, they raised
    /// the recall of a synthetic Astra-like relay set (`partloc synth --sensor astra`, seed 201)
    /// from 12 to 19 of 20, but let 4 poses through in 300 searches of absent parts (seed 203,
    /// none without), the box part fitted onto boxes of its size.
    pub fn seen_through_group_limit(&self, coarseness: f64) -> usize {
        let scaled = self.max_seen_through_group as f64 * coarseness * coarseness;
        scaled.floor() as usize
    }
}

impl Default for DecisionConfig {
    fn default() -> Self {
        DecisionConfig {
            min_fitness: 0.92,
            min_fitness_cad: 0.95,
            max_rmse: 0.0025,
            max_see_through: 0.05,
            min_unoccluded: 0.3,
            max_continuation: 0.15,
            max_under_table: 0.05,
            max_embedded: 0.04,
            embedded_depth: 0.04,
            max_filled_holes: 0.3,
            min_filled_hole_cells: 4,
            max_seen_through_group: 18,
            ambiguity_margin: 0.10,
            polish_iterations: 30,
            noise_inlier_factor: 2.5,
            early_accept_fitness: 0.95,
            scale_to_footprint: true,
        }
    }
}

impl LocateConfig {
    /// The fit's distances for a pose where the scan's depth noise is `sigma` (metres): the
    /// inlier distance is `decision.noise_inlier_factor x sigma`, at least
    /// `refine.fine_distance` (the mesh's and the pose's own error, which the noise does not
    /// cover); the RMSE bound keeps its ratio to it. The free-space tests' tolerances stay
    /// derived from `refine.fine_distance`: they are several noise widths already, and grown
    /// with the noise they let poses of the part through on objects of its size.
    pub fn fit_at_noise(&self, sigma: f64) -> FitDistances {
        let floor = self.refine.fine_distance;
        let wanted = self.decision.noise_inlier_factor * sigma;
        let inlier_m = if wanted.is_finite() && wanted > floor {
            wanted
        } else {
            floor
        };
        FitDistances {
            sigma_m: sigma,
            inlier_m,
            max_rmse_m: self.decision.max_rmse * inlier_m / floor.max(f64::MIN_POSITIVE),
        }
    }

    /// Parses a TOML configuration; missing keys keep their defaults, unknown keys are errors.
    pub fn from_toml(text: &str) -> Result<Self, String> {
        let cfg: LocateConfig = toml::from_str(text).map_err(|e| e.to_string())?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Checks ranges.
    pub fn validate(&self) -> Result<(), String> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("{name} must be a positive number, got {v}"))
            }
        };
        pos("scene.max_range", self.scene.max_range)?;
        pos("plane.distance_threshold", self.plane.distance_threshold)?;
        pos(
            "features.normal_radius_factor",
            self.features.normal_radius_factor,
        )?;
        pos(
            "features.fpfh_radius_factor",
            self.features.fpfh_radius_factor,
        )?;
        if let AutoLength::Metres(v) = self.features.voxel_size {
            pos("features.voxel_size", v)?;
        }
        pos("global.distance_factor", self.global.distance_factor)?;
        let k = self.decision.noise_inlier_factor;
        if !(k.is_finite() && k >= 0.0) {
            return Err(format!(
                "decision.noise_inlier_factor must be a number >= 0 (0 keeps refine.fine_distance), got {k}"
            ));
        }
        if !(3..=4).contains(&self.global.ransac_n) {
            return Err(format!(
                "global.ransac_n must be 3 or 4, got {}",
                self.global.ransac_n
            ));
        }
        if !(self.global.confidence > 0.0 && self.global.confidence < 1.0) {
            return Err("global.confidence must be in (0, 1)".into());
        }
        if !(self.global.edge_length_ratio > 0.0 && self.global.edge_length_ratio < 1.0) {
            return Err("global.edge_length_ratio must be in (0, 1)".into());
        }
        if self.global.method == GlobalMethod::Ppf && !cfg!(feature = "ppf") {
            return Err(
                "global.method = \"ppf\": this partloc was built without the `ppf` feature (see the README's Patents section); use \"fpfh\"".into(),
            );
        }
        pos("global.ppf_step_factor", self.global.ppf_step_factor)?;
        if self.global.ppf_max_bucket_factor.is_nan() || self.global.ppf_max_bucket_factor < 0.0 {
            return Err("global.ppf_max_bucket_factor must be >= 0".into());
        }
        if self.global.ppf_reference_stride == 0 || self.global.ppf_hypotheses == 0 {
            return Err(
                "global.ppf_reference_stride and global.ppf_hypotheses must be at least 1".into(),
            );
        }
        if self.global.hypotheses == 0 {
            return Err("global.hypotheses must be at least 1".into());
        }
        pos("resting.yaw_step_deg", self.resting.yaw_step_deg)?;
        pos(
            "refine.coarse_distance_factor",
            self.refine.coarse_distance_factor,
        )?;
        pos("refine.fine_distance", self.refine.fine_distance)?;
        if !(self.refine.table_weight.is_finite() && self.refine.table_weight >= 0.0) {
            return Err(format!(
                "refine.table_weight must be a finite number >= 0, got {}",
                self.refine.table_weight
            ));
        }
        if !(0.0..=1.0).contains(&self.decision.min_fitness)
            || !(0.0..=1.0).contains(&self.decision.min_fitness_cad)
        {
            return Err("decision.min_fitness and min_fitness_cad must be in [0, 1]".into());
        }
        pos("decision.max_rmse", self.decision.max_rmse)?;
        pos("decision.embedded_depth", self.decision.embedded_depth)?;
        if self.decision.ambiguity_margin.is_nan() || self.decision.ambiguity_margin < 0.0 {
            return Err("decision.ambiguity_margin must be >= 0".into());
        }
        if self.decision.max_embedded.is_nan() || self.decision.max_embedded < 0.0 {
            return Err("decision.max_embedded must be >= 0".into());
        }
        if self.decision.max_filled_holes.is_nan() || self.decision.max_filled_holes < 0.0 {
            return Err("decision.max_filled_holes must be >= 0".into());
        }
        if let (Some(a), Some(b)) = (self.scene.crop_min, self.scene.crop_max)
            && (0..3).any(|k| a[k] > b[k])
        {
            return Err("scene.crop_min must be <= scene.crop_max on every axis".into());
        }
        if self.scene.crop_min.is_some() != self.scene.crop_max.is_some() {
            return Err("scene.crop_min and scene.crop_max must be given together".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // The file names the default method, point pair voting.
    #[cfg(feature = "ppf")]
    #[test]
    fn repo_config_file_equals_defaults() {
        let text = include_str!("../../../config/locate.toml");
        let cfg = LocateConfig::from_toml(text).unwrap();
        assert_eq!(cfg, LocateConfig::default());
    }

    #[test]
    fn unknown_key_is_named() {
        let err = LocateConfig::from_toml("[plane]\nthreshold = 0.01\n").unwrap_err();
        assert!(err.contains("threshold"), "{err}");
    }

    #[test]
    fn explicit_voxel_parses() {
        let cfg = LocateConfig::from_toml("[features]\nvoxel_size = 0.004\n").unwrap();
        assert_eq!(cfg.features.voxel_size, AutoLength::Metres(0.004));
        assert!(LocateConfig::from_toml("[features]\nvoxel_size = \"big\"\n").is_err());
    }

    /// Built without point pair voting, the default is FPFH and asking for point pairs is a
    /// clear error naming the key.
    #[cfg(not(feature = "ppf"))]
    #[test]
    fn without_the_ppf_feature_point_pairs_are_refused() {
        assert_eq!(LocateConfig::default().global.method, GlobalMethod::Fpfh);
        let e = LocateConfig::from_toml("[global]\nmethod = \"ppf\"\n").unwrap_err();
        assert!(e.contains("global.method") && e.contains("ppf"), "{e}");
    }
}
