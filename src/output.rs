//! JSON and text reports of `locate`.

use partloc_core::Isometry3;
use partloc_core::transform::{rows, wxyz};
use partloc_locate::{Candidate, LocateResult, Timings};
use serde::Serialize;
use serde::ser::SerializeMap;

/// A pose as the JSON report writes it.
#[derive(Debug, Serialize)]
pub struct PoseJson {
    /// 4x4 row-major homogeneous matrix, metres.
    pub matrix: [[f64; 4]; 4],
    /// Translation, metres.
    pub translation_m: [f64; 3],
    /// Rotation as a unit quaternion, w first, w >= 0.
    pub quaternion_wxyz: [f64; 4],
}

impl PoseJson {
    pub fn new(t: &Isometry3) -> Self {
        let v = t.translation.vector;
        PoseJson {
            matrix: rows(t),
            translation_m: [v.x, v.y, v.z],
            quaternion_wxyz: wxyz(&t.rotation),
        }
    }
}

/// Stage timings serialized as an ordered JSON object.
#[derive(Debug)]
pub struct TimingsJson(pub Timings);

impl Serialize for TimingsJson {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(self.0.0.len() + 1))?;
        for (k, v) in &self.0.0 {
            m.serialize_entry(k, &((v * 1000.0).round() / 1000.0))?;
        }
        m.serialize_entry("total", &((self.0.total() * 1000.0).round() / 1000.0))?;
        m.end()
    }
}

/// One candidate in the report.
#[derive(Debug, Serialize)]
pub struct CandidateJson {
    pub model: String,
    pub accepted: bool,
    pub fitness: f64,
    pub fitness_all_points: f64,
    pub rmse_m: Option<f64>,
    pub correspondences: usize,
    pub visible_points: usize,
    pub model_points: usize,
    pub see_through: f64,
    /// CAD meshes: the share of the outline where the scene continues the part's surface.
    pub continuation: Option<f64>,
    pub under_table: f64,
    /// The share of the model's points inside another object (behind a scene surface the model
    /// does not explain).
    pub embedded: Option<f64>,
    /// CAD meshes: the share of the rays through the model's holes along which the scan has a
    /// surface at the rim's level (where the part claims free space).
    pub filled_holes: Option<f64>,
    /// CAD meshes: the largest linked group of model points the sensor saw through.
    pub seen_through_group: Option<usize>,
    /// CAD meshes: another pose explains the scene as well.
    pub ambiguous: bool,
    /// Range of the model's centroid from the sensor, the scan's depth noise there, the inlier
    /// distance the fit used, and the inlier RMSE in units of that noise.
    pub range_m: f64,
    pub noise_sigma_m: f64,
    pub inlier_distance_m: f64,
    pub rmse_in_noise: Option<f64>,
    pub pose: PoseJson,
    /// The tests that refused the pose (evidence names of `checks`); empty when accepted.
    pub refused_by: Vec<&'static str>,
    /// Every test made, in order: evidence, value, limit (its configuration key), outcome.
    pub checks: Vec<CheckJson>,
    /// An ambiguous pose's rival: the other pose that explains the scan nearly as well.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rival: Option<RivalJson>,
}

/// One test of the decision in the report.
#[derive(Debug, Serialize)]
pub struct CheckJson {
    pub evidence: &'static str,
    pub value: f64,
    pub limit: f64,
    pub key: &'static str,
    pub passed: bool,
}

/// The rival of an ambiguous pose in the report.
#[derive(Debug, Serialize)]
pub struct RivalJson {
    pub pose: PoseJson,
    pub fitness: f64,
    /// Its chamfer cost over the chosen pose's.
    pub cost_ratio: f64,
    pub rotation_deg: f64,
    pub translation_m: f64,
}

impl CandidateJson {
    pub fn new(c: &Candidate) -> Self {
        CandidateJson {
            model: c.model_name.clone(),
            accepted: c.accepted,
            fitness: c.fitness,
            fitness_all_points: c.fitness_all,
            rmse_m: c.rmse.is_finite().then_some(c.rmse),
            correspondences: c.correspondences,
            visible_points: c.visible_points,
            model_points: c.model_points,
            see_through: c.see_through,
            continuation: c.continuation,
            under_table: c.under_table,
            embedded: c.embedded,
            filled_holes: c.filled_holes,
            seen_through_group: c.seen_through_group,
            ambiguous: c.ambiguous,
            range_m: c.range_m,
            noise_sigma_m: c.noise_sigma_m,
            inlier_distance_m: c.inlier_distance_m,
            rmse_in_noise: (c.rmse.is_finite() && c.noise_sigma_m > 0.0)
                .then(|| c.rmse / c.noise_sigma_m),
            pose: PoseJson::new(&c.scene_from_model),
            refused_by: c.refused_by(),
            checks: c
                .checks
                .iter()
                .map(|k| CheckJson {
                    evidence: k.evidence,
                    value: k.value,
                    limit: k.limit,
                    key: k.key,
                    passed: k.passed,
                })
                .collect(),
            rival: c.rival.as_ref().map(|r| RivalJson {
                pose: PoseJson::new(&r.scene_from_model),
                fitness: r.fitness,
                cost_ratio: r.cost_ratio,
                rotation_deg: r.rotation_deg,
                translation_m: r.translation_m,
            }),
        }
    }
}

/// The whole `locate --json` report.
#[derive(Debug, Serialize)]
pub struct LocateJson {
    pub found: bool,
    /// `found`, `ambiguous` (two poses explain the scan: see the best candidate's `rival`) or
    /// `not_found`.
    pub verdict: &'static str,
    /// For `not_found`: the tests that refused the best candidate (its `refused_by`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub reasons: Vec<&'static str>,
    /// The winning model (when found) or the best rejected one.
    pub model: Option<String>,
    /// `scene_from_model` when found; null otherwise.
    pub pose: Option<PoseJson>,
    /// `base_from_model` when a camera pose was given and the scene is in the camera frame.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pose_base: Option<PoseJson>,
    pub fitness: f64,
    pub rmse_m: Option<f64>,
    pub scene_units: String,
    pub model_units: Vec<String>,
    pub viewpoint: [f64; 3],
    pub viewpoint_source: String,
    /// The scan's angular resolution measured from its planar patches (focal length, pixels),
    /// and the pixel spacing it gives at the reported part's range (millimetres).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scan_focal_px: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub footprint_mm_at_part: Option<f64>,
    /// Why the sensor position is doubtful or unknown (then nothing is found), when it is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub viewpoint_warning: Option<String>,
    /// The scan's depth noise model and the distances the decision derived from it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scan_noise: Option<ScanNoiseJson>,
    pub candidates: Vec<CandidateJson>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub timings_ms: Option<TimingsJson>,
}

/// What `locate --trace FILE` writes: the scan as prepared and every hypothesis refined and
/// scored, with all its evidence.
#[derive(Debug, Serialize)]
pub struct TraceJson {
    pub scene: String,
    pub viewpoint: [f64; 3],
    pub viewpoint_source: String,
    pub voxel_m: f64,
    pub scene_points: usize,
    pub points_off_table: usize,
    pub table_band_m: f64,
    pub scan_noise: ScanNoiseJson,
    pub verdict: &'static str,
    pub hypotheses: Vec<CandidateJson>,
}

impl TraceJson {
    pub fn new(scene_name: String, scene: &partloc_locate::Scene, result: &LocateResult) -> Self {
        TraceJson {
            scene: scene_name,
            viewpoint: [scene.viewpoint.x, scene.viewpoint.y, scene.viewpoint.z],
            viewpoint_source: scene.viewpoint_source.to_string(),
            voxel_m: scene.voxel,
            scene_points: scene.dense_points.len(),
            points_off_table: scene.object_points.len(),
            table_band_m: scene.plane_band,
            scan_noise: ScanNoiseJson::new(scene, result.best()),
            verdict: result.verdict().name(),
            hypotheses: result.hypotheses.iter().map(CandidateJson::new).collect(),
        }
    }
}

/// The scan's depth noise (see `partloc_locate::noise`) in a report.
#[derive(Debug, Serialize)]
pub struct ScanNoiseJson {
    /// How the model was obtained, in words.
    pub source: String,
    /// The sensor profile whose shape it has.
    pub profile: &'static str,
    /// The measured factor on the profile (1: not measured).
    pub scale: f64,
    /// `sigma(z) = a + b z^2` along the viewing ray.
    pub sigma_a_m: f64,
    pub sigma_b_per_m: f64,
    /// Table points measured, and their median range.
    pub table_points: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub table_range_m: Option<f64>,
    /// At the best candidate: its range, the noise there and the inlier distance the decision
    /// used (`decision.noise_inlier_factor` x sigma, at least `refine.fine_distance`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub range_at_part_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sigma_at_part_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub inlier_distance_m: Option<f64>,
}

impl ScanNoiseJson {
    pub fn new(scene: &partloc_locate::Scene, best: Option<&Candidate>) -> Self {
        let n = &scene.noise;
        let range = best.map(|c| c.range_m);
        // The noise the fit used (at the pose it was refined from).
        let sigma = best.map(|c| c.noise_sigma_m);
        ScanNoiseJson {
            source: n.source(),
            profile: n.profile.name(),
            scale: n.scale,
            sigma_a_m: n.model.sigma_a_m,
            sigma_b_per_m: n.model.sigma_b_per_m,
            table_points: n.table_points,
            table_range_m: n.table_range_m,
            range_at_part_m: range,
            sigma_at_part_m: sigma,
            inlier_distance_m: best.map(|c| c.inlier_distance_m),
        }
    }
}

impl LocateJson {
    pub fn new(result: &LocateResult, timings: Option<Timings>) -> Self {
        let best = result.found.as_ref().or_else(|| result.best());
        let verdict = result.verdict();
        LocateJson {
            found: result.found.is_some(),
            verdict: verdict.name(),
            reasons: match verdict {
                partloc_locate::Verdict::NotFound { reasons, .. } => reasons,
                _ => Vec::new(),
            },
            model: best.map(|c| c.model_name.clone()),
            pose: result
                .found
                .as_ref()
                .map(|c| PoseJson::new(&c.scene_from_model)),
            pose_base: None,
            fitness: best.map_or(0.0, |c| c.fitness),
            rmse_m: best.and_then(|c| c.rmse.is_finite().then_some(c.rmse)),
            scene_units: String::new(),
            model_units: Vec::new(),
            viewpoint: [0.0; 3],
            viewpoint_source: String::new(),
            viewpoint_warning: None,
            scan_focal_px: None,
            footprint_mm_at_part: None,
            scan_noise: None,
            candidates: result.candidates.iter().map(CandidateJson::new).collect(),
            timings_ms: timings.map(TimingsJson),
        }
    }
}
