//! Global alignment, refinement, scoring and the found / not-found decision.

use crate::model::{Model, ModelKind};
use crate::scene::Scene;
use crate::visibility::visible_points;
use crate::{LocateConfig, LocateError};
use partloc_cloud::KdTree;
use partloc_core::knn::NearestNeighbors;
use partloc_core::{Isometry3, Point3f, Vector3f};
use rayon::prelude::*;
use std::time::Instant;

/// Wall time per stage, in order, milliseconds.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Timings(pub Vec<(String, f64)>);

impl Timings {
    /// Adds a stage (summed with an earlier stage of the same name).
    pub fn push(&mut self, stage: &str, ms: f64) {
        if let Some(e) = self.0.iter_mut().find(|(s, _)| s == stage) {
            e.1 += ms;
        } else {
            self.0.push((stage.to_string(), ms));
        }
    }

    /// Adds every stage of another set.
    pub fn extend(&mut self, other: &Timings) {
        for (s, ms) in &other.0 {
            self.push(s, *ms);
        }
    }

    /// Sum of all stages.
    pub fn total(&self) -> f64 {
        self.0.iter().map(|(_, ms)| ms).sum()
    }
}

/// Lap timer.
#[derive(Debug)]
pub(crate) struct Stopwatch(Instant);

impl Stopwatch {
    pub(crate) fn start() -> Self {
        Stopwatch(Instant::now())
    }
    /// Milliseconds since the last lap.
    pub(crate) fn lap(&mut self) -> f64 {
        let now = Instant::now();
        let ms = (now - self.0).as_secs_f64() * 1e3;
        self.0 = now;
        ms
    }
}

/// One model's best pose and its scores.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    /// Index of the model in the list given to [`locate`].
    pub model_index: usize,
    /// The model's name.
    pub model_name: String,
    /// Pose of the model in the scene frame.
    pub scene_from_model: Isometry3,
    /// Fraction of the expected-visible model points with a scene point within
    /// `refine.fine_distance`.
    pub fitness: f64,
    /// Fraction of all model points with a scene point within `refine.fine_distance`.
    pub fitness_all: f64,
    /// RMS distance of those inlier pairs (metres).
    pub rmse: f64,
    /// Number of inlier pairs.
    pub correspondences: usize,
    /// Number of model points expected to be visible at this pose.
    pub visible_points: usize,
    /// Number of model points.
    pub model_points: usize,
    /// Fraction of the expected-visible model points that lie in space the sensor saw through
    /// (free-space violations): a scene surface behind them on their ray within the pose's
    /// bounding ball; for CAD candidates that pass the other thresholds, anywhere in the scan
    /// (see [`crate::plausibility::far_see_through`]).
    pub see_through: f64,
    /// Fraction of the model's outline where the scene continues at its depth (CAD meshes;
    /// `None` where it was not computed: a test before it refused the pose).
    pub continuation: Option<f64>,
    /// Fraction of the model's points more than the table band and a voxel below the table
    /// plane: a part cannot rest inside the table, so a pose that sinks it there (a plate
    /// fitted onto the table top) is not accepted.
    pub under_table: f64,
    /// Model points (hidden sides included) inside another object, as a fraction of the
    /// self-visible ones: behind a scene surface the model does not explain, at less than
    /// `decision.embedded_depth` (CAD meshes; `None` where it was not computed: a test before it
    /// refused the pose; see [`crate::plausibility`]).
    pub embedded: Option<f64>,
    /// Fraction of the rays through the model's holes (CAD meshes) along which the scan has a
    /// surface at the level of the hole's rim, where the part claims free space (`None` where it
    /// was not computed: a test before it refused the pose; see
    /// [`crate::plausibility::filled_holes`]).
    pub filled_holes: Option<f64>,
    /// The largest group of linked seen-through model points (CAD meshes; `None` where it was
    /// not computed: a test before it refused the pose; see
    /// [`crate::plausibility::largest_group`]).
    pub seen_through_group: Option<usize>,
    /// Two different poses explain the scene equally well (CAD models): not accepted.
    pub ambiguous: bool,
    /// Passed the fitness, RMSE, local see-through, occlusion and table checks and was refused
    /// by the see-through along the whole scan (CAD models): it still explains the scan's
    /// surface as well as its chamfer cost says, and counts as a rival in the ambiguity test.
    pub seen_through_far: bool,
    /// Range of the model's centroid from the sensor at this pose (metres).
    pub range_m: f64,
    /// The inlier distance the fitness and the distance tests were made with: the scan's
    /// depth noise at `range_m` times `decision.noise_inlier_factor`, at least
    /// `refine.fine_distance` (see [`crate::LocateConfig::fit_at_noise`]).
    pub inlier_distance_m: f64,
    /// The scan's depth noise at `range_m` (metres; see [`crate::noise`]).
    pub noise_sigma_m: f64,
    /// RANSAC iterations used.
    pub ransac_iterations: usize,
    /// True when the scores pass the decision thresholds.
    pub accepted: bool,
    /// Every test of the decision that was made, in order, with its evidence, limit and
    /// outcome. A test that is not listed was not made (a test beyond the fit is made only for a
    /// pose that passes the ones before it, and the CAD tests only for meshes).
    pub checks: Vec<Check>,
    /// For an ambiguous candidate: the other pose that explains the scan nearly as well.
    pub rival: Option<Rival>,
}

impl Candidate {
    /// The tests that refused the pose (their evidence names); empty for an accepted one.
    pub fn refused_by(&self) -> Vec<&'static str> {
        self.checks
            .iter()
            .filter(|c| !c.passed)
            .map(|c| c.evidence)
            .collect()
    }
}

/// One test of the found / not-found decision.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    /// What was measured (the score's name in the JSON report, e.g. `fitness`).
    pub evidence: &'static str,
    /// The configuration key holding the limit (e.g. `decision.min_fitness_cad`).
    pub key: &'static str,
    /// The measured value, in the unit of the limit.
    pub value: f64,
    /// The limit.
    pub limit: f64,
    /// Whether the pose passed.
    pub passed: bool,
}

/// Records a test in `checks` and returns whether it passed.
fn check(
    checks: &mut Vec<Check>,
    evidence: &'static str,
    key: &'static str,
    value: f64,
    limit: f64,
    passed: bool,
) -> bool {
    checks.push(Check {
        evidence,
        key,
        value,
        limit,
        passed,
    });
    passed
}

/// The pose that makes a candidate ambiguous.
#[derive(Debug, Clone, PartialEq)]
pub struct Rival {
    /// Its pose in the scene frame.
    pub scene_from_model: Isometry3,
    /// Its fitness.
    pub fitness: f64,
    /// Its chamfer cost over the chosen pose's, both over the scene around the two (1 = equal;
    /// within `1 + decision.ambiguity_margin` the scan cannot tell them apart).
    pub cost_ratio: f64,
    /// Rotation between the two poses (degrees).
    pub rotation_deg: f64,
    /// Distance between the two poses' origins (metres).
    pub translation_m: f64,
}

/// Every refined hypothesis of a [`locate`] call, gathered from the threads that refine them.
#[derive(Debug, Default)]
struct Trace(std::sync::Mutex<Vec<Candidate>>);

impl Trace {
    fn record(&self, c: &Candidate) {
        // A poisoned lock means a panic elsewhere, reported there; the trace goes without.
        if let Ok(mut v) = self.0.lock() {
            v.push(c.clone());
        }
    }

    /// The hypotheses in an order that does not depend on the threads' timing: by model, then
    /// by [`rank`], then by pose.
    fn into_sorted(self) -> Vec<Candidate> {
        let mut v = self.0.into_inner().unwrap_or_else(|e| e.into_inner());
        v.sort_by(|a, b| {
            a.model_index
                .cmp(&b.model_index)
                .then_with(|| rank(a, b))
                .then_with(|| pose_key(&a.scene_from_model).cmp(&pose_key(&b.scene_from_model)))
        });
        v.dedup_by(|a, b| {
            a.model_index == b.model_index && a.scene_from_model == b.scene_from_model
        });
        v
    }
}

/// A total order on poses (their bits), for sorting only.
fn pose_key(p: &Isometry3) -> [u64; 7] {
    let t = p.translation.vector;
    let q = p.rotation.coords;
    [t.x, t.y, t.z, q.x, q.y, q.z, q.w].map(f64::to_bits)
}

/// The answer of [`locate`].
#[derive(Debug, Clone)]
pub struct LocateResult {
    /// The best accepted candidate, if any: the part is there.
    pub found: Option<Candidate>,
    /// Every model's best candidate, in model order.
    pub candidates: Vec<Candidate>,
    /// Every hypothesis refined and scored, with all its evidence, as scored (before the choice
    /// between them that marks a candidate ambiguous): by model, best first (`locate --trace`).
    pub hypotheses: Vec<Candidate>,
    /// Stage timings of the matching (scene preparation timings are in [`Scene::timings`]).
    pub timings: Timings,
}

impl LocateResult {
    /// The best candidate whether accepted or not (by acceptance, fitness, then RMSE).
    pub fn best(&self) -> Option<&Candidate> {
        self.candidates.iter().min_by(|a, b| rank(a, b))
    }

    /// The answer with its reasons: found, ambiguous (two poses explain the scan nearly as
    /// well: turn the part or look again), or not found with the tests that refused the best
    /// candidate.
    pub fn verdict(&self) -> Verdict<'_> {
        if let Some(c) = &self.found {
            return Verdict::Found(c);
        }
        match self.best() {
            Some(best) => match &best.rival {
                Some(rival) if best.ambiguous => Verdict::Ambiguous { best, rival },
                _ => Verdict::NotFound {
                    best: Some(best),
                    reasons: best.refused_by(),
                },
            },
            None => Verdict::NotFound {
                best: None,
                reasons: Vec::new(),
            },
        }
    }
}

/// What [`LocateResult::verdict`] says.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict<'a> {
    /// The part is there, at this candidate's pose.
    Found(&'a Candidate),
    /// Two poses explain the scan within the ambiguity margin: the best and its rival.
    Ambiguous {
        /// The better of the two by the chamfer cost.
        best: &'a Candidate,
        /// The other.
        rival: &'a Rival,
    },
    /// Not found: the best attempt (none when no model gave a hypothesis) and the evidence
    /// names of the tests that refused it.
    NotFound {
        /// The best candidate, refused.
        best: Option<&'a Candidate>,
        /// The tests that refused it.
        reasons: Vec<&'static str>,
    },
}

impl Verdict<'_> {
    /// `found`, `ambiguous` or `not_found`.
    pub fn name(&self) -> &'static str {
        match self {
            Verdict::Found(_) => "found",
            Verdict::Ambiguous { .. } => "ambiguous",
            Verdict::NotFound { .. } => "not_found",
        }
    }
}

/// Orders candidates best first: accepted, then higher fitness, lower RMSE, lower index.
fn rank(a: &Candidate, b: &Candidate) -> std::cmp::Ordering {
    b.accepted
        .cmp(&a.accepted)
        .then(b.fitness.total_cmp(&a.fitness))
        .then(a.rmse.total_cmp(&b.rmse))
        .then(a.model_index.cmp(&b.model_index))
}

/// Scores of a pose.
struct Score {
    fitness: f64,
    fitness_all: f64,
    rmse: f64,
    inliers: usize,
    visible: usize,
}

fn score(
    model: &Model,
    local: &LocalScene,
    scene_from_model: &Isometry3,
    max_distance: f64,
    visible: &[usize],
) -> Score {
    let t = scene_from_model.cast::<f32>();
    let max_d2 = (max_distance * max_distance) as f32;
    let dists: Vec<Option<f32>> = model
        .dense_points
        .iter()
        .map(|p| {
            local
                .index
                .as_ref()
                .and_then(|ix| ix.nearest_within(&(t * p), max_d2))
                .map(|n| n.dist2)
        })
        .collect();
    let all_inliers = dists.iter().filter(|d| d.is_some()).count();
    let mut sum = 0.0f64;
    let mut inliers = 0usize;
    for &i in visible {
        if let Some(d2) = dists[i] {
            sum += d2 as f64;
            inliers += 1;
        }
    }
    Score {
        fitness: if visible.is_empty() {
            0.0
        } else {
            inliers as f64 / visible.len() as f64
        },
        fitness_all: all_inliers as f64 / model.dense_points.len().max(1) as f64,
        rmse: if inliers > 0 {
            (sum / inliers as f64).sqrt()
        } else {
            f64::INFINITY
        },
        inliers,
        visible: visible.len(),
    }
}

fn expected_visible(model: &Model, scene: &Scene, scene_from_model: &Isometry3) -> Vec<usize> {
    match model.kind {
        ModelKind::PartialView => (0..model.dense_points.len()).collect(),
        ModelKind::Surface => visible_points(
            &model.dense_points,
            &model.dense_normals,
            scene_from_model,
            &scene.viewpoint,
            model.voxel / 3.0,
        ),
    }
}

/// The dense scene points around the model at a pose: all of them within the model's bounding
/// sphere (for the ray checks), and the shell near the model's surface with normals towards the
/// sensor (for ICP and the scores).
struct LocalScene<'r> {
    /// Every dense scene point within the bounding sphere (plus margin).
    around: Vec<Point3f>,
    /// Those within `2 x voxel` of the model's surface at the pose.
    points: Vec<Point3f>,
    /// Their normals, towards the sensor, each computed when ICP first pairs with its point (it
    /// pairs with a fraction of the shell); see [`LocalScene::normal`].
    normals: ShellNormals<'r>,
    index: Option<KdTree>,
    viewpoint: Point3f,
}

/// Where the shell's normals come from.
enum ShellNormals<'r> {
    /// PCA of the 12 nearest shell points, cached per point.
    Own(Vec<std::sync::OnceLock<Vector3f>>),
    /// The search's dense region's cache (PCA of the 12 nearest dense points): `ids[j]` is shell
    /// point `j` in the region.
    Region {
        region: &'r ChamferCost<'r>,
        ids: Vec<usize>,
    },
}

impl LocalScene<'_> {
    /// The normal of shell point `j`, oriented towards the sensor ((0, 0, 1) where its
    /// neighbourhood is degenerate, as [`partloc_cloud::estimate_normals`]).
    fn normal(&self, j: usize) -> Vector3f {
        match &self.normals {
            ShellNormals::Region { region, ids } => region.normal(ids[j]),
            ShellNormals::Own(cache) => *cache[j].get_or_init(|| match &self.index {
                Some(index) => knn_normal(&self.points, index, j, self.viewpoint),
                None => Vector3f::z(),
            }),
        }
    }
}

/// The normal of `points[j]` by PCA of its 12 nearest points in `index` (built over `points`),
/// oriented towards `viewpoint`; (0, 0, 1) where the neighbourhood is degenerate.
fn knn_normal(points: &[Point3f], index: &KdTree, j: usize, viewpoint: Point3f) -> Vector3f {
    let p = points[j];
    let mut nb = Vec::with_capacity(12);
    index.knn(&p, 12, &mut nb);
    let ids: Vec<u32> = nb.iter().map(|n| n.index as u32).collect();
    let n = partloc_cloud::normals::pca_normal(points, &ids)
        .map_or(Vector3f::z(), |(n, _)| n.cast::<f32>());
    if n.dot(&(viewpoint - p)) < 0.0 { -n } else { n }
}

impl partloc_registration::NormalField for LocalScene<'_> {
    fn len(&self) -> usize {
        self.points.len()
    }
    fn normal(&self, i: usize) -> Vector3f {
        LocalScene::normal(self, i)
    }
}

fn local_scene<'r>(
    scene: &Scene,
    model: &Model,
    model_index: &KdTree,
    scene_from_model: &Isometry3,
    region: Option<&'r ChamferCost<'r>>,
) -> LocalScene<'r> {
    let centre = model
        .points
        .iter()
        .fold(Vector3f::zeros(), |a, p| a + p.coords)
        / model.points.len().max(1) as f32;
    let c = scene_from_model.cast::<f32>() * Point3f::from(centre);
    let radius = (model.diameter * 0.5 + 3.0 * model.voxel) as f32;
    let r2 = radius * radius;
    // The search's dense region (with its cached normals) when it holds the ball.
    if let Some(region) = region
        && let Some(ball) = region.ball(&c, radius)
    {
        return local_scene_in_region(region, model, model_index, scene_from_model, &ball);
    }
    // A linear scan is cheaper than indexing the whole dense scene for one query. (In parallel;
    // rayon's collect keeps the order.)
    let around: Vec<Point3f> = scene
        .dense_points
        .par_iter()
        .filter(|p| (*p - c).norm_squared() <= r2)
        .copied()
        .collect();
    let in_shell = shell_test(model, model_index, scene_from_model);
    let points: Vec<Point3f> = around.par_iter().filter(|p| in_shell(p)).copied().collect();
    // Normals from the 12 nearest shell points: a bounded search (a radius search would gather
    // every point of the dense scan in the ball); enough for point-to-plane residuals.
    LocalScene {
        around,
        index: KdTree::new_built(&points).ok(),
        normals: ShellNormals::Own(
            (0..points.len())
                .map(|_| std::sync::OnceLock::new())
                .collect(),
        ),
        points,
        viewpoint: scene.viewpoint.cast::<f32>(),
    }
}

/// Whether a scene point lies within `2 x voxel` of the model at `scene_from_model` (the shell
/// of [`LocalScene::points`]). Most points of the ball (the table around the part) are outside
/// the model's box grown by the shell: a box test spares them the nearest-neighbour query.
fn shell_test<'a>(
    model: &'a Model,
    model_index: &'a KdTree,
    scene_from_model: &Isometry3,
) -> impl Fn(&Point3f) -> bool + Sync + 'a {
    let model_from_scene = scene_from_model.inverse().cast::<f32>();
    let shell = 2.0 * model.voxel as f32;
    let shell2 = shell * shell;
    let bounds = partloc_core::cloud::Aabb::from_points(model.points.iter());
    move |p: &Point3f| {
        let q = model_from_scene * p;
        let in_box = bounds
            .as_ref()
            .is_none_or(|b| (0..3).all(|k| q[k] >= b.min[k] - shell && q[k] <= b.max[k] + shell));
        in_box && model_index.any_within(&q, shell2)
    }
}

/// [`local_scene`] from the search's dense region: `ball` are the region's points within the
/// model's bounding sphere; the shell's normals come from the region's cache (PCA of the 12
/// nearest dense points, where the plain local scene takes the 12 nearest shell points).
fn local_scene_in_region<'r>(
    region: &'r ChamferCost<'r>,
    model: &Model,
    model_index: &KdTree,
    scene_from_model: &Isometry3,
    ball: &[usize],
) -> LocalScene<'r> {
    let in_shell = shell_test(model, model_index, scene_from_model);
    let shell_ids: Vec<usize> = ball
        .par_iter()
        .copied()
        .filter(|&i| in_shell(&region.dense[i]))
        .collect();
    let points: Vec<Point3f> = shell_ids.iter().map(|&i| region.dense[i]).collect();
    LocalScene {
        around: ball.iter().map(|&i| region.dense[i]).collect(),
        index: KdTree::new_built(&points).ok(),
        points,
        normals: ShellNormals::Region {
            region,
            ids: shell_ids,
        },
        viewpoint: region.viewpoint.cast::<f32>(),
    }
}

fn icp_config(max_distance: f64, iterations: usize) -> partloc_registration::IcpConfig {
    partloc_registration::IcpConfig {
        method: partloc_registration::IcpMethod::PointToPlane,
        max_correspondence_distance: max_distance,
        max_iterations: iterations,
        ..Default::default()
    }
}

/// A global hypothesis after the coarse ICP, with its coarse score.
struct Coarse {
    pose: Isometry3,
    fitness: f64,
    rmse: f64,
    iterations: usize,
    /// Order of refinement, highest first (the fitness, or minus the chamfer cost).
    rank: f64,
}

/// Aligns one model to the scene.
///
/// Global hypotheses come from RANSAC runs with successive seeds (each run returns its best
/// pose); each is refined by a coarse point-to-plane ICP on the voxel clouds and scored there.
/// The best distinct ones (`refine.fine_candidates`) are refined on the full-resolution model
/// against the full-resolution scene around them and scored; the best by fitness, then RMSE,
/// is the model's candidate.
fn align_model(
    model_index: usize,
    model: &Model,
    scene: &Scene,
    config: &LocateConfig,
    trace: &Trace,
    timings: &mut Timings,
) -> Result<Candidate, LocateError> {
    let mut sw = Stopwatch::start();
    let voxel = model.voxel;
    let coarse_cfg = icp_config(
        voxel * config.refine.coarse_distance_factor,
        config.refine.max_iterations,
    );
    #[cfg(feature = "ppf")]
    if let Some(ppf) = &model.ppf {
        let targets = neighbourhood_targets(model, scene, config);
        let model_tree = model
            .points_index()
            .ok_or_else(|| LocateError::Other("model too large to index".into()))?;
        // The chamfer cost tells a CAD part from its near-symmetric turns; a recorded view is
        // ranked by its fitness (it holds only what the sensor saw, table bits included). Its
        // index is built while the votes are counted: it is needed only to rank their poses.
        let mut coarse_timings = Timings::default();
        let (chamfer, coarse) = rayon::join(
            || {
                let mut sw0 = Stopwatch::start();
                let chamfer = (model.kind == ModelKind::Surface)
                    .then(|| {
                        // The rays' coverage too: every refined CAD pose asks for it.
                        let _ = scene.coverage();
                        ChamferCost::new(model, scene, &target_centres(model, scene, &targets))
                    })
                    .flatten();
                (chamfer, sw0.lap())
            },
            || {
                ppf_coarse(
                    model,
                    ppf,
                    scene,
                    &targets,
                    config,
                    &coarse_cfg,
                    &mut coarse_timings,
                )
            },
        );
        let (chamfer, chamfer_ms) = chamfer;
        // Side by side with the voting: the stage times overlap.
        timings.push("chamfer_index", chamfer_ms);
        timings.extend(&coarse_timings);
        let coarse = order_by_chamfer(model, chamfer.as_ref(), coarse?, timings);
        return best_refined(
            model_index,
            model,
            chamfer.as_ref(),
            model_tree,
            scene,
            config,
            coarse,
            Vec::new(),
            trace,
            timings,
            &mut sw,
        );
    }
    let targets = search_targets(model, scene, config);
    let per_target = config.global.hypotheses.div_ceil(targets.len()).max(2);
    let mut needed = vec![false; scene.object_points.len()];
    for (_, t) in &targets {
        for &i in t {
            needed[i] = true;
        }
    }
    let distances =
        crate::matching::DescriptorDistances::new(&model.features, &scene.object_features, &needed);
    timings.push("feature_matching", sw.lap());
    let model_tree = model
        .points_index()
        .ok_or_else(|| LocateError::Other("model too large to index".into()))?;
    let mut coarse: Vec<Coarse> = Vec::new();
    let mut raw: Vec<Isometry3> = Vec::new();
    let mut refined: Vec<(Isometry3, Candidate)> = Vec::new();
    for (ti, (_, target)) in targets.iter().enumerate() {
        let t_points: Vec<Point3f> = target.iter().map(|&i| scene.object_points[i]).collect();
        let t_normals: Vec<Vector3f> = target.iter().map(|&i| scene.object_normals[i]).collect();
        let Ok(t_index) = KdTree::new_built(&t_points) else {
            continue;
        };
        // Two correspondence sets: mutual nearest descriptors (few, mostly right) and every
        // model point's nearest descriptor (more, noisier); attempts alternate between them.
        let min_mutual = 3 * config.global.ransac_n;
        let sets = [
            distances.correspondences(target, true, min_mutual),
            distances.correspondences(target, false, min_mutual),
        ];
        timings.push("feature_matching", sw.lap());
        for attempt in 0..per_target {
            let corr = &sets[attempt % 2];
            let ransac_cfg = partloc_registration::ransac::RansacConfig {
                max_correspondence_distance: voxel * config.global.distance_factor,
                ransac_n: config.global.ransac_n,
                edge_length_ratio: Some(config.global.edge_length_ratio),
                max_iterations: config.global.max_iterations,
                confidence: config.global.confidence,
                seed: config.seed.wrapping_add((ti * 1000 + attempt) as u64),
                mutual_filter: attempt % 2 == 0,
                distance_check: true,
                normal_angle: None,
            };
            let global = partloc_registration::ransac::ransac_feature_matching(
                &model.points,
                &t_points,
                Some(&model.normals),
                Some(&t_normals),
                corr,
                &t_index,
                &ransac_cfg,
            );
            timings.push("global", sw.lap());
            let Ok(global) = global else { continue };
            tracing::debug!(
                model = %model.name,
                target = ti,
                target_points = t_points.len(),
                attempt,
                correspondences = corr.len(),
                iterations = global.iterations,
                inliers = global.num_inliers,
                fitness = global.fitness,
                "global"
            );
            if global.num_inliers < config.global.ransac_n {
                continue;
            }
            // Runs often return the same pose: refine each distinct one once.
            let seen = raw
                .iter()
                .any(|p| near_duplicate(&global.target_from_source, p, voxel));
            if seen {
                continue;
            }
            raw.push(global.target_from_source);
            // Coarse ICP against everything off the table: the part may reach past its cluster.
            let refined = partloc_registration::icp(
                &model.points,
                Some(&model.normals),
                &scene.object_points,
                Some(&scene.object_normals),
                &scene.object_index,
                &global.target_from_source,
                &coarse_cfg,
            );
            timings.push("coarse_icp", sw.lap());
            if let Ok(r) = refined {
                coarse.push(Coarse {
                    pose: r.target_from_source,
                    fitness: r.fitness,
                    rmse: r.inlier_rmse,
                    iterations: global.iterations,
                    rank: r.fitness,
                });
            }
        }
        // Early exit: the best hypothesis so far, refined, is a clear match.
        if let Some(c) = coarse.iter().max_by(|a, b| {
            a.fitness
                .total_cmp(&b.fitness)
                .then(b.rmse.total_cmp(&a.rmse))
        }) && ti + 1 < targets.len()
            && !refined.iter().any(|(p, _)| *p == c.pose)
        {
            let cand = refine_and_score(
                model_index,
                model,
                model_tree,
                scene,
                None,
                config,
                &c.pose,
                c.iterations,
                trace,
                timings,
            );
            sw.lap();
            let clear = cand.accepted && cand.fitness >= config.decision.early_accept_fitness;
            refined.push((c.pose, cand));
            if clear {
                break;
            }
        }
    }
    // The chamfer cost serves CAD surfaces only on this path (choice and near symmetries).
    let chamfer = (model.kind == ModelKind::Surface)
        .then(|| ChamferCost::new(model, scene, &target_centres(model, scene, &targets)))
        .flatten();
    best_refined(
        model_index,
        model,
        chamfer.as_ref(),
        model_tree,
        scene,
        config,
        coarse,
        refined,
        trace,
        timings,
        &mut sw,
    )
}

/// Among refined CAD candidates: the accepted one that best explains the scene by the
/// [`ChamferCost`]. Two candidates on the same object are compared over the scene around both (a
/// pose that leaves part of the scene unexplained pays for it even where that part lies outside
/// its own reach); candidates on different objects each over its own neighbourhood.
/// When another candidate (accepted, or refused but fitting the scan: see the rivals below), at
/// a different pose (over 10 degrees or two voxels away, and
/// not a rotation about the model's symmetry axis, which is the same pose for the part) explains
/// the scene within `decision.ambiguity_margin` (10 %) of the chosen one's cost, the scan cannot
/// tell them apart (a box-like part seen on its narrow side, turned end for end): the choice is
/// marked ambiguous and not accepted. `None` when no candidate is accepted.
fn choose_by_chamfer(
    model: &Model,
    chamfer: &ChamferCost,
    pool: &[(Candidate, f64)],
    config: &LocateConfig,
) -> Option<Candidate> {
    // The candidates that fit the scan: the accepted ones, and those refused only by the tests
    // that look beyond the fit (see-through, continuation, embedded, outline). Only accepted ones
    // can be chosen; the others can still be a rival on the same object (below).
    let d = &config.decision;
    let fits = |c: &Candidate| {
        c.accepted
            || (c.fitness >= d.min_fitness_cad
                && c.rmse <= config.fit_at_noise(c.noise_sigma_m).max_rmse_m
                && c.under_table <= d.max_under_table)
    };
    // Polishing only matters where poses are compared (with one, there is nothing to compare),
    // and not about a symmetry axis, whose rotation the cost cannot see.
    let fitting = pool.iter().filter(|(c, _)| fits(c)).count();
    let polish_iterations = if fitting < 2 || model.symmetry_axis.is_some() {
        0
    } else {
        d.polish_iterations
    };
    let polished: Vec<(&Candidate, f64, Isometry3)> = pool
        .par_iter()
        .filter(|(c, _)| fits(c))
        .map(|(c, cost)| {
            if polish_iterations == 0 {
                return (c, *cost, c.scene_from_model);
            }
            let region = chamfer.region(&[&c.scene_from_model]);
            let p = chamfer.polish(&c.scene_from_model, &region, polish_iterations);
            let region_p = chamfer.region(&[&p]);
            let cost_p = chamfer.cost_over(&p, &region_p);
            tracing::debug!(before = *cost, after = cost_p, "chamfer polish");
            if cost_p < *cost {
                (c, cost_p, p)
            } else {
                (c, *cost, c.scene_from_model)
            }
        })
        .collect();
    let mut accepted: Vec<&(&Candidate, f64, Isometry3)> = polished.iter().collect();
    // Each candidate's own cost (over the scene near itself) orders the tournament.
    accepted.sort_by(|a, b| a.1.total_cmp(&b.1));
    // The model side does not depend on the region: once per candidate.
    let model_sides: Vec<f64> = accepted
        .par_iter()
        .map(|(_, _, pose)| chamfer.model_side(pose).0)
        .collect();
    let pair = |a: usize, b: usize| {
        let (pa, pb) = (&accepted[a].2, &accepted[b].2);
        // Poses on different objects (centres over half a diameter apart: a distractor, another
        // part) are compared each over its own neighbourhood. Over a shared one, the pose that
        // covers a face of the larger object would win by leaving fewer of the union's points
        // unexplained, however well the other explains its own object.
        let centre_a = pa.cast::<f32>() * chamfer.model_centre;
        let centre_b = pb.cast::<f32>() * chamfer.model_centre;
        if f64::from((centre_a - centre_b).norm()) >= 0.5 * model.diameter {
            return (accepted[a].1, accepted[b].1);
        }
        let region = chamfer.region(&[pa, pb]);
        (
            model_sides[a] + chamfer.scene_side(pa, &region),
            model_sides[b] + chamfer.scene_side(pb, &region),
        )
    };
    let mut best_i = accepted.iter().position(|a| a.0.accepted)?;
    for c in best_i + 1..accepted.len() {
        if !accepted[c].0.accepted {
            continue;
        }
        let (k_best, k_c) = pair(best_i, c);
        tracing::debug!(best_i, c, k_best, k_c, "chamfer comparison");
        if k_c < k_best {
            best_i = c;
        }
    }
    let best: &Candidate = accepted[best_i].0;
    let best_pose = &accepted[best_i].2;
    let same_part_pose = |a: &Isometry3, b: &Isometry3| {
        let (dr, dt) = partloc_core::transform::pose_error(a, b);
        if dr < 10f64.to_radians() && dt < 2.0 * model.voxel {
            return true;
        }
        model.symmetry_axis.is_some_and(|axis| {
            // b = a * R: R a rotation about the axis when it keeps the axis' point and the
            // rotation's own axis is the symmetry axis.
            let r = a.inverse() * b;
            let moved = (r * axis.point - axis.point).norm();
            let along = r
                .rotation
                .axis()
                .is_none_or(|ax| ax.dot(&axis.direction).abs() > 0.99);
            moved < 2.0 * model.voxel && along
        })
    };
    let mut chosen = best.clone();
    // A rival: another accepted pose, or a refused one that fits the scan on the same object
    // (centres within half a diameter): the part turned end for end on the object it lies on.
    // The tests beyond the fit judge the part's surroundings, which its two ends share: a right
    // pose of a noisy relay was refused at embedded 0.042 (threshold 0.04) and its end-for-end
    // twin, alone accepted, was reported (generator seed 102, image 5). A pose refused only by
    // the see-through along the whole scan is a rival wherever it is: one that explains the
    // scan's surface as well as the winner still says the surface does not fix the pose (the
    // part absent, a plain box in its place fitted both ways: absent seed 6 image 20).
    let best_centre = best_pose.cast::<f32>() * chamfer.model_centre;
    let rival = (0..accepted.len()).find_map(|c| {
        let near = || {
            let centre = accepted[c].2.cast::<f32>() * chamfer.model_centre;
            f64::from((centre - best_centre).norm()) < 0.5 * model.diameter
        };
        if c == best_i
            || !(accepted[c].0.accepted || accepted[c].0.seen_through_far || near())
            || same_part_pose(&accepted[c].2, best_pose)
        {
            return None;
        }
        let (k_best, k_c) = pair(best_i, c);
        (k_c <= k_best * (1.0 + d.ambiguity_margin)).then_some((c, k_best, k_c))
    });
    if let Some((c, k_best, k_c)) = rival {
        let (dr, dt) = partloc_core::transform::pose_error(&accepted[c].2, best_pose);
        tracing::debug!(
            model = %model.name,
            best = k_best,
            rival = k_c,
            rival_deg = dr.to_degrees(),
            rival_mm = dt * 1e3,
            "ambiguous: two poses explain the scene"
        );
        chosen.accepted = false;
        chosen.ambiguous = true;
        check(
            &mut chosen.checks,
            "rival_cost_excess",
            "decision.ambiguity_margin",
            k_c / k_best - 1.0,
            d.ambiguity_margin,
            false,
        );
        chosen.rival = Some(Rival {
            scene_from_model: accepted[c].0.scene_from_model,
            fitness: accepted[c].0.fitness,
            cost_ratio: k_c / k_best,
            rotation_deg: dr.to_degrees(),
            translation_m: dt,
        });
    }
    Some(chosen)
}

/// The best distinct coarse hypotheses (`refine.fine_candidates`) refined at full resolution
/// and scored; the best by [`rank`] is the model's candidate. `refined` holds the ones already
/// refined (by pose).
#[allow(clippy::too_many_arguments)]
fn best_refined(
    model_index: usize,
    model: &Model,
    chamfer: Option<&ChamferCost>,
    model_tree: &KdTree,
    scene: &Scene,
    config: &LocateConfig,
    mut coarse: Vec<Coarse>,
    refined: Vec<(Isometry3, Candidate)>,
    trace: &Trace,
    timings: &mut Timings,
    sw: &mut Stopwatch,
) -> Result<Candidate, LocateError> {
    let voxel = model.voxel;
    // Best coarse hypotheses first; drop near-duplicates (same pose within a voxel and 5 deg).
    // (The early exit above may have refined the best one already.)
    coarse.sort_by(|a, b| b.rank.total_cmp(&a.rank).then(a.rmse.total_cmp(&b.rmse)));
    let mut distinct: Vec<Coarse> = Vec::new();
    for c in coarse {
        if !distinct
            .iter()
            .any(|d| near_duplicate(&c.pose, &d.pose, voxel))
        {
            distinct.push(c);
        }
    }
    let surface = model.kind == ModelKind::Surface;
    let mut best: Option<Candidate> = None;
    // CAD surfaces: every refined candidate with its chamfer cost, to pick by it and to see
    // whether two different poses explain the scene equally well.
    let mut pool: Vec<(Candidate, f64)> = Vec::new();
    let chamfer_of =
        |c: &Candidate| chamfer.map_or(f64::INFINITY, |ch| ch.cost(&c.scene_from_model));
    let top_fitness = distinct.iter().map(|c| c.fitness).fold(0.0, f64::max);
    // A hypothesis far behind the best one at the coarse level is not worth refining.
    let worth: Vec<&Coarse> = distinct
        .iter()
        .take(config.refine.fine_candidates)
        .filter(|c| c.fitness >= 0.7 * top_fitness)
        .collect();
    let refine_at = |pose: &Isometry3, iterations: usize, timings: &mut Timings| {
        refine_and_score(
            model_index,
            model,
            model_tree,
            scene,
            chamfer,
            config,
            pose,
            iterations,
            trace,
            timings,
        )
    };
    let refine_one =
        |c: &Coarse, timings: &mut Timings| match refined.iter().find(|(p, _)| *p == c.pose) {
            Some((_, done)) => done.clone(),
            None => refine_at(&c.pose, c.iterations, timings),
        };
    // A CAD surface refines every hypothesis worth it, each on its own thread: one ICP's
    // parallel loops are too short to keep two cores busy (its stage times here are summed
    // over the hypotheses, so they may exceed the wall time). A recorded view stops at its
    // first clear match, so its hypotheses are refined in turn.
    let side_by_side: Vec<(Candidate, Timings)> = if surface {
        worth
            .par_iter()
            .map(|c| {
                let mut t = Timings::default();
                let cand = refine_one(c, &mut t);
                (cand, t)
            })
            .collect()
    } else {
        Vec::new()
    };
    let mut side_by_side = side_by_side.into_iter();
    for c in &worth {
        let cand = match side_by_side.next() {
            Some((cand, t)) => {
                timings.extend(&t);
                cand
            }
            None => refine_one(c, timings),
        };
        sw.lap();
        tracing::debug!(
            model = %model.name,
            coarse_fitness = c.fitness,
            fitness = cand.fitness,
            rmse = cand.rmse,
            accepted = cand.accepted,
            t = ?cand.scene_from_model.translation.vector.as_slice(),
            r = ?cand.scene_from_model.rotation.scaled_axis().as_slice(),
            "hypothesis"
        );
        let clear = cand.accepted && cand.fitness >= config.decision.early_accept_fitness;
        if surface {
            let cost = chamfer_of(&cand);
            pool.push((cand.clone(), cost));
        }
        if best
            .as_ref()
            .is_none_or(|b| rank(&cand, b) == std::cmp::Ordering::Less)
        {
            best = Some(cand);
        }
        // A clear match of a recorded view: the other hypotheses (ranked lower at the coarse
        // level) are not refined.
        if clear && !surface {
            break;
        }
    }
    timings.push("chamfer_choice", sw.lap());
    let alternative = match (&best, chamfer) {
        (Some(b), Some(ch)) => disambiguate(
            model,
            ch,
            &b.scene_from_model,
            config.decision.ambiguity_margin,
        ),
        _ => None,
    };
    timings.push("disambiguate", sw.lap());
    // A near twin within the margin is refined as a rival of the chosen pose (CAD meshes: the
    // chamfer choice below compares them): a mesh whose distinguishing feature the scan does
    // not show, or does not have (an older, thinner mesh of the relay turned end for end fits a
    // D415 scan within 3 % of the right way round), is then ambiguous, not a guess.
    if surface
        && let Some(b) = &best
        && let Some(Alternative::Rival(pose)) = &alternative
    {
        let cand = refine_at(pose, b.ransac_iterations, timings);
        sw.lap();
        let cost = chamfer_of(&cand);
        tracing::debug!(
            model = %model.name,
            fitness = cand.fitness,
            rmse = cand.rmse,
            cost,
            "near-symmetric rival"
        );
        pool.push((cand, cost));
    }
    if let Some(b) = &best
        && let Some(Alternative::Better(pose)) = alternative
    {
        let cand = refine_at(&pose, b.ransac_iterations, timings);
        sw.lap();
        tracing::debug!(
            model = %model.name,
            fitness = cand.fitness,
            rmse = cand.rmse,
            "near-symmetric alternative"
        );
        if surface {
            let cost = chamfer_of(&cand);
            pool.push((cand.clone(), cost));
        }
        if rank(&cand, b) == std::cmp::Ordering::Less {
            best = Some(cand);
        }
    }
    if surface
        && let Some(ch) = chamfer
        && let Some(chosen) = choose_by_chamfer(model, ch, &pool, config)
    {
        best = Some(chosen);
    }
    timings.push("chamfer_choice", sw.lap());
    best.ok_or_else(|| {
        LocateError::Other(format!(
            "global registration found no hypothesis for model '{}'",
            model.name
        ))
    })
}

/// Targets of the global search: clusters off the table of about the part's size (best size
/// match first), else everything off the table (a part touching something larger: other parts
/// in a bin). Each with its size mismatch `|ln(size / diameter)|`.
fn search_targets(model: &Model, scene: &Scene, config: &LocateConfig) -> Vec<(f64, Vec<usize>)> {
    let mut targets: Vec<(f64, Vec<usize>)> = scene
        .clusters
        .iter()
        .filter_map(|c| {
            let pts: Vec<Point3f> = c.iter().map(|&i| scene.object_points[i]).collect();
            let d = crate::model::bbox_diagonal(&pts);
            let plausible = d >= 0.4 * model.diameter
                && d <= 3.0 * model.diameter
                && c.len() * 5 >= model.points.len();
            plausible.then(|| ((d / model.diameter).ln().abs(), c.clone()))
        })
        .collect();
    targets.sort_by(|a, b| a.0.total_cmp(&b.0));
    targets.truncate(config.global.max_clusters);
    if targets.is_empty() {
        targets.push((f64::INFINITY, (0..scene.object_points.len()).collect()));
    }
    targets
}

/// Points that cover the search targets: one per cell of half the model's diameter (any target
/// point lies within about half a diameter of one of them, however large the target).
fn target_centres(model: &Model, scene: &Scene, targets: &[(f64, Vec<usize>)]) -> Vec<Point3f> {
    let mut centres = Vec::new();
    for (_, t) in targets {
        let reps = crate::model::grid_representatives(
            &scene.object_points,
            t.iter().copied(),
            0.5 * model.diameter,
        );
        centres.extend(reps.into_iter().map(|i| scene.object_points[i]));
    }
    centres
}

/// Targets of the point pair voting: the off-table points within `0.6 x diameter` of the centre
/// of each cluster no larger than `3 x diameter`. A part cut by the table band, or seen in pieces
/// through gaps, falls into several clusters; its neighbourhood holds all of them. A cluster whose
/// centre lies within `0.3 x diameter` of an earlier target's adds nothing and is skipped.
/// Clusters larger than the part (a pile, parts touching) are still covered: every cluster of
/// them seeds its own neighbourhood. Best size match first, at most `global.max_clusters`;
/// everything off the table when nothing qualifies.
fn neighbourhood_targets(
    model: &Model,
    scene: &Scene,
    config: &LocateConfig,
) -> Vec<(f64, Vec<usize>)> {
    let radius = (0.6 * model.diameter) as f32;
    let mut seeds: Vec<(f64, Point3f)> = scene
        .clusters
        .iter()
        .filter_map(|c| {
            let pts: Vec<Point3f> = c.iter().map(|&i| scene.object_points[i]).collect();
            let b = partloc_core::cloud::Aabb::from_points(pts.iter())?;
            let d = b.diagonal() as f64;
            (d <= 3.0 * model.diameter).then(|| {
                let centre = nalgebra::center(&b.min, &b.max);
                (c.len() as f64, centre)
            })
        })
        .collect();
    // Most points first: the part's main piece before its fragments.
    seeds.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut targets: Vec<(f64, Vec<usize>, Point3f)> = Vec::new();
    let mut near = Vec::new();
    for (_, centre) in seeds {
        let skip = (0.3 * model.diameter) as f32;
        if targets.iter().any(|t| (t.2 - centre).norm() < skip) {
            continue;
        }
        scene.object_index.within_radius(&centre, radius, &mut near);
        let mut idx: Vec<usize> = near.iter().map(|n| n.index).collect();
        idx.sort_unstable();
        if idx.len() * 5 < model.points.len() {
            continue;
        }
        let pts: Vec<Point3f> = idx.iter().map(|&i| scene.object_points[i]).collect();
        let d = crate::model::bbox_diagonal(&pts);
        targets.push(((d / model.diameter).ln().abs(), idx, centre));
    }
    targets.sort_by(|a, b| a.0.total_cmp(&b.0));
    targets.truncate(config.global.max_clusters);
    let mut out: Vec<(f64, Vec<usize>)> = targets.into_iter().map(|(m, i, _)| (m, i)).collect();
    if out.is_empty() {
        out.push((f64::INFINITY, (0..scene.object_points.len()).collect()));
    }
    out
}

/// Fraction of the model's voxel points expected visible at `pose` (facing the sensor, not hidden
/// by the part itself) that have a scene voxel point (table included: the table band hides the
/// part's lowest millimetres from the object points) within `max_distance`: a cheap score
/// that, unlike the fitness over all model points, tells a pose from its flip when the visible
/// side fits both.
fn front_fitness(model: &Model, scene: &Scene, pose: &Isometry3, max_distance: f64) -> f64 {
    let visible = match model.kind {
        ModelKind::PartialView => (0..model.points.len()).collect(),
        ModelKind::Surface => visible_points(
            &model.points,
            &model.normals,
            pose,
            &scene.viewpoint,
            model.voxel / 2.0,
        ),
    };
    if visible.is_empty() {
        return 0.0;
    }
    let t = pose.cast::<f32>();
    let max_d2 = (max_distance * max_distance) as f32;
    let hit = visible
        .iter()
        .filter(|&&i| {
            scene
                .points_index
                .any_within(&(t * model.points[i]), max_d2)
        })
        .count();
    hit as f64 / visible.len() as f64
}

/// Point pair voting on every target, the clusters of poses ranked by their front fitness, the
/// best `refine.fine_candidates * 3` refined by the coarse ICP and ranked again.
#[cfg(feature = "ppf")]
#[allow(clippy::too_many_arguments)]
fn ppf_coarse(
    model: &Model,
    ppf: &partloc_registration::PpfModel,
    scene: &Scene,
    targets: &[(f64, Vec<usize>)],
    config: &LocateConfig,
    coarse_cfg: &partloc_registration::IcpConfig,
    timings: &mut Timings,
) -> Result<Vec<Coarse>, LocateError> {
    let mut sw = Stopwatch::start();
    let step = ppf.config().distance_step;
    // Each hypothesis with the search target that voted for it.
    let mut hypotheses: Vec<(usize, Isometry3)> = Vec::new();
    for (ti, (_, target)) in targets.iter().enumerate() {
        let sub =
            crate::model::grid_representatives(&scene.object_points, target.iter().copied(), step);
        if sub.len() < 3 {
            continue;
        }
        let pts: Vec<Point3f> = sub.iter().map(|&i| scene.object_points[i]).collect();
        let nrm: Vec<Vector3f> = sub.iter().map(|&i| scene.object_normals[i]).collect();
        let index = KdTree::new_built(&pts).map_err(|e| LocateError::Other(e.to_string()))?;
        // A small target (a part seen edge-on, or mostly hidden) has few pairs: every point
        // votes as a reference there, which costs little and finds poses the thinned set misses,
        // and three times the pose clusters are verified (the right one may collect fewer votes
        // than a few wrong ones when little of the part shows).
        let all: Vec<usize> = (0..pts.len()).collect();
        let small = pts.len() < 150;
        let references = small.then_some(all.as_slice());
        let depth = ppf.config().max_hypotheses * if small { 3 } else { 1 };
        let found = partloc_registration::ppf_match_top(ppf, &pts, &nrm, &index, references, depth)
            .map_err(|e| LocateError::Other(e.to_string()))?;
        tracing::debug!(
            model = %model.name,
            scene_points = pts.len(),
            hypotheses = found.len(),
            best_votes = found.first().map(|h| h.votes),
            "point pair voting"
        );
        hypotheses.extend(found.into_iter().map(|h| (ti, h.target_from_source)));
    }
    timings.push("global", sw.lap());
    let coarse_distance = coarse_cfg.max_correspondence_distance;
    // Independent per hypothesis: scored in parallel, collected in order.
    // A hypothesis that sinks the part into the table is dropped before it takes a place among
    // the few that are refined.
    let max_under = config.decision.max_under_table;
    let mut ranked: Vec<(f64, usize, Isometry3)> = hypotheses
        .par_iter()
        .filter(|(_, p)| under_table(&model.points, scene, model.voxel, p) <= max_under)
        .map(|(ti, p)| (front_fitness(model, scene, p, coarse_distance), *ti, *p))
        .collect();
    // Stable: equal scores keep the voting's order.
    ranked.sort_by(|a, b| b.0.total_cmp(&a.0));
    timings.push("hypothesis_scoring", sw.lap());
    // The coarse ICPs are independent: run side by side (each is small, so this beats the
    // parallelism inside one), collected in rank order.
    // CAD parts on a table: placements in the part's resting poses join them (ranked by their own
    // sweep, not by the voting's score).
    let resting = if config.resting.enabled && model.kind == ModelKind::Surface {
        let settings = crate::resting::SweepSettings {
            yaw_step: config.resting.yaw_step_deg.to_radians(),
            hypotheses: config.resting.hypotheses,
            max_targets: config.resting.max_targets,
        };
        crate::resting::hypotheses(model, scene, targets, &settings)
    } else {
        Vec::new()
    };
    timings.push("resting", sw.lap());
    let top: Vec<&Isometry3> = coarse_selection(&ranked, config.refine.fine_candidates)
        .into_iter()
        .chain(&resting)
        .collect();
    let coarse: Vec<Coarse> = top
        .par_iter()
        .map(|pose| {
            // A CAD model's hidden side would pair with the front surface of a thin part (a
            // 6 mm plate is within the correspondence distance) and drag the pose: only the
            // points expected visible at the hypothesis take part.
            let (src, src_n): (Vec<Point3f>, Vec<Vector3f>) = match model.kind {
                ModelKind::PartialView => (model.points.clone(), model.normals.clone()),
                ModelKind::Surface => visible_points(
                    &model.points,
                    &model.normals,
                    pose,
                    &scene.viewpoint,
                    model.voxel / 2.0,
                )
                .into_iter()
                .map(|i| (model.points[i], model.normals[i]))
                .unzip(),
            };
            if src.len() < 3 {
                return None;
            }
            let r = partloc_registration::icp(
                &src,
                Some(&src_n),
                &scene.object_points,
                Some(&scene.object_normals),
                &scene.object_index,
                pose,
                coarse_cfg,
            )
            .ok()?;
            if under_table(&model.points, scene, model.voxel, &r.target_from_source) > max_under {
                return None;
            }
            let fitness = front_fitness(model, scene, &r.target_from_source, coarse_distance);
            Some(Coarse {
                pose: r.target_from_source,
                fitness,
                rmse: r.inlier_rmse,
                iterations: 0,
                rank: fitness,
            })
        })
        .collect::<Vec<Option<Coarse>>>()
        .into_iter()
        .flatten()
        .collect();
    // Hypotheses of one basin converge to one pose (within a fraction of a millimetre): the
    // refinement takes one of them anyway (see `best_refined`), so only the best by fitness of
    // each is ranked by the chamfer cost.
    let coarse = distinct_by_fitness(coarse, model.voxel);
    timings.push("coarse_icp", sw.lap());
    Ok(coarse)
}

/// The refinement order of the coarse hypotheses: by the chamfer cost, which (unlike the fitness
/// of the model side alone) tells a box-like part from the same part turned end for end; without
/// a chamfer cost (a recorded view) the rank stays the coarse fitness.
fn order_by_chamfer(
    model: &Model,
    chamfer: Option<&ChamferCost>,
    mut coarse: Vec<Coarse>,
    timings: &mut Timings,
) -> Vec<Coarse> {
    let mut sw = Stopwatch::start();
    let costs: Vec<f64> = coarse
        .par_iter()
        .map(|c| chamfer.map_or(f64::INFINITY, |ch| ch.cost(&c.pose)))
        .collect();
    for (c, cost) in coarse.iter_mut().zip(costs) {
        tracing::debug!(
            model = %model.name,
            fitness = c.fitness,
            cost,
            t = ?c.pose.translation.vector.as_slice(),
            r = ?c.pose.rotation.scaled_axis().as_slice(),
            "coarse"
        );
        if chamfer.is_some() {
            c.rank = -cost;
        }
    }
    timings.push("chamfer_order", sw.lap());
    coarse
}

/// Two hypotheses of one pose: within 5 degrees and `voxel` of each other.
fn near_duplicate(a: &Isometry3, b: &Isometry3, voxel: f64) -> bool {
    let (dr, dt) = partloc_core::transform::pose_error(a, b);
    dr < 5f64.to_radians() && dt < voxel
}

/// `coarse` without [`near_duplicate`]s, the higher coarse fitness kept (ties: the earlier), in
/// their order.
fn distinct_by_fitness(coarse: Vec<Coarse>, voxel: f64) -> Vec<Coarse> {
    let mut order: Vec<usize> = (0..coarse.len()).collect();
    order.sort_by(|&a, &b| coarse[b].fitness.total_cmp(&coarse[a].fitness));
    let mut keep = vec![false; coarse.len()];
    let mut kept: Vec<usize> = Vec::new();
    for i in order {
        if !kept
            .iter()
            .any(|&k| near_duplicate(&coarse[i].pose, &coarse[k].pose, voxel))
        {
            keep[i] = true;
            kept.push(i);
        }
    }
    coarse
        .into_iter()
        .zip(keep)
        .filter_map(|(c, k)| k.then_some(c))
        .collect()
}

/// The hypotheses that go on to the coarse ICP, from `ranked` (score, search target, pose; best
/// first): the best `3 x per_target` overall, and each target's best `per_target` among them.
/// Objects of about the part's size (distractors, other parts) fit one or two of their faces
/// as well as the part itself does at the coarse level; ranked together they may fill every
/// place, and the part's own target would never be refined. In rank order.
fn coarse_selection(ranked: &[(f64, usize, Isometry3)], per_target: usize) -> Vec<&Isometry3> {
    let mut taken: Vec<usize> = Vec::new();
    for (k, (_, ti, _)) in ranked.iter().enumerate() {
        let same_target = taken.iter().filter(|&&j| ranked[j].1 == *ti).count();
        if k < 3 * per_target || same_target < per_target {
            taken.push(k);
        }
    }
    taken.into_iter().map(|k| &ranked[k].2).collect()
}

/// A truncated chamfer distance between a model at a pose and the scene around it: the mean
/// squared distance, truncated at one voxel, from the model's dense points expected visible to
/// the full-resolution scene, plus the same from the off-table scene points around the part to
/// the model. Unlike the fitness, it sees what a near-symmetric part's small features say: a
/// misplaced tab, or a part turned end for end, leaves both the model's feature and the scene's
/// unexplained.
struct ChamferCost<'a> {
    model: &'a Model,
    viewpoint: nalgebra::Point3<f64>,
    /// Full-resolution scene points around every search target: within `region_radius` of one
    /// of `centres`.
    dense: Vec<Point3f>,
    centres: Vec<Point3f>,
    region_radius: f32,
    /// Index over `dense`.
    scene_index: KdTree,
    /// Normals of `dense` (towards the sensor, from the 12 nearest dense points), computed when
    /// a local scene first needs them: every refinement of the search shares them.
    dense_normals: Vec<std::sync::OnceLock<Vector3f>>,
    /// The off-table voxel points (the scene side of the cost takes those near the pose).
    object: &'a [Point3f],
    model_index: &'a KdTree,
    /// The model side's sample: the dense points thinned to half a voxel (a mean over them
    /// sees the same features at a fraction of the queries), with their normals.
    side_points: Vec<Point3f>,
    side_normals: Vec<Vector3f>,
    /// Centre of the model's dense points (model frame).
    model_centre: Point3f,
    tau2: f32,
}

impl<'a> ChamferCost<'a> {
    /// Indexes the scene around the search targets (their centres `centres`) once, for every
    /// pose the search will score: the model's reach (half its diameter and three voxels) plus a
    /// quarter diameter of slack for what the refinement moves.
    fn new(model: &'a Model, scene: &'a Scene, centres: &[Point3f]) -> Option<ChamferCost<'a>> {
        let model_centre = Point3f::from(
            model
                .dense_points
                .iter()
                .fold(Vector3f::zeros(), |a, p| a + p.coords)
                / model.dense_points.len().max(1) as f32,
        );
        let radius = (model.diameter * 0.75 + 3.0 * model.voxel) as f32;
        let r2 = radius * radius;
        let around: Vec<Point3f> = scene
            .dense_points
            .par_iter()
            .filter(|p| centres.iter().any(|c| (*p - c).norm_squared() <= r2))
            .copied()
            .collect();
        let scene_index = KdTree::new_built(&around).ok()?;
        let side = model.half_voxel_sample();
        Some(ChamferCost {
            model,
            viewpoint: scene.viewpoint,
            dense_normals: (0..around.len())
                .map(|_| std::sync::OnceLock::new())
                .collect(),
            dense: around,
            centres: centres.to_vec(),
            region_radius: radius,
            scene_index,
            object: &scene.object_points,
            model_index: model.dense_index()?,
            side_points: side.iter().map(|&i| model.dense_points[i]).collect(),
            side_normals: side.iter().map(|&i| model.dense_normal(i)).collect(),
            model_centre,
            tau2: (model.voxel * model.voxel) as f32,
        })
    }

    /// The indices into `dense` of the points within `radius` of `centre`, when the region holds
    /// the whole ball (else `None`: the caller scans the whole scene).
    fn ball(&self, centre: &Point3f, radius: f32) -> Option<Vec<usize>> {
        let covered = self
            .centres
            .iter()
            .any(|c| (centre - c).norm() + radius <= self.region_radius);
        if !covered {
            return None;
        }
        let r2 = radius * radius;
        Some(
            (0..self.dense.len())
                .into_par_iter()
                .filter(|&i| (self.dense[i] - centre).norm_squared() <= r2)
                .collect(),
        )
    }

    /// The normal of dense point `i`, towards the sensor: PCA of its 12 nearest dense points.
    fn normal(&self, i: usize) -> Vector3f {
        *self.dense_normals[i].get_or_init(|| {
            knn_normal(
                &self.dense,
                &self.scene_index,
                i,
                self.viewpoint.cast::<f32>(),
            )
        })
    }

    /// The cost of `pose` with the scene side over the off-table points near the pose itself
    /// (the ranking of hypotheses, each on its own).
    fn cost(&self, pose: &Isometry3) -> f64 {
        let region = self.region(&[pose]);
        self.cost_over(pose, &region)
    }

    /// The off-table scene points (indices into `object`) within the model's reach (half its
    /// diameter and three voxels) of the model centre at any of `poses`. Poses compared with each
    /// other are scored over one shared region: a pose turned end for end and shifted would
    /// otherwise leave the scene it fails to explain outside its own neighbourhood, unpenalized.
    fn region(&self, poses: &[&Isometry3]) -> Vec<usize> {
        let centres: Vec<Point3f> = poses
            .iter()
            .map(|p| p.cast::<f32>() * self.model_centre)
            .collect();
        let radius = (self.model.diameter * 0.5 + 3.0 * self.model.voxel) as f32;
        let r2 = radius * radius;
        (0..self.object.len())
            .filter(|&i| {
                let q = self.object[i];
                centres.iter().any(|c| (q - c).norm_squared() <= r2)
            })
            .collect()
    }

    /// Model side: the mean truncated squared distance from the model's dense points expected
    /// visible at `pose` to the scene. Scene side: the same from the `region` points to the model.
    fn cost_over(&self, pose: &Isometry3, region: &[usize]) -> f64 {
        let (model_side, scene_side, _) = self.terms(pose, region);
        model_side + scene_side
    }

    /// The two sides of [`ChamferCost::cost_over`] and the number of model points expected
    /// visible.
    fn terms(&self, pose: &Isometry3, region: &[usize]) -> (f64, f64, usize) {
        let (model_side, visible) = self.model_side(pose);
        (model_side, self.scene_side(pose, region), visible)
    }

    /// The mean truncated squared distance from the model's dense points expected visible at
    /// `pose` to the scene, and their number (infinite without any).
    fn model_side(&self, pose: &Isometry3) -> (f64, usize) {
        let m = self.model;
        let visible = visible_points(
            &self.side_points,
            &self.side_normals,
            pose,
            &self.viewpoint,
            m.voxel / 2.0,
        );
        if visible.is_empty() {
            return (f64::INFINITY, 0);
        }
        let t = pose.cast::<f32>();
        let sum: f64 = visible
            .iter()
            .map(|&i| self.truncated(&self.scene_index, &(t * self.side_points[i])))
            .sum();
        (sum / visible.len() as f64, visible.len())
    }

    /// The squared distance from `q` to its nearest point in `index`, truncated at one voxel.
    fn truncated(&self, index: &KdTree, q: &Point3f) -> f64 {
        index
            .nearest_within(q, self.tau2)
            .map_or(self.tau2, |n| n.dist2) as f64
    }

    /// `pose` moved to a local minimum of [`ChamferCost::cost_over`] by Gauss–Newton on both of
    /// its sides at once (point-to-point: the cost's own squared distances), at most
    /// `iterations` steps; each step's pairs are the nearest points within the truncation
    /// distance, as in the cost. The fine ICP pairs only the model with the scene: where few
    /// model points show and they lie on nearly one face, it stops degrees away from the pose
    /// that also covers the scene's points beyond them (a relay showing 260 points, 4.8 deg
    /// off), and a pose turned end for end may then explain the scene better than it.
    fn polish(&self, pose: &Isometry3, region: &[usize], iterations: usize) -> Isometry3 {
        use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};
        // The rows of one pair: `q` the moving point (scene frame), `r = q - target`;
        // `J = [-[q]_x  I]` (left perturbation, see partloc_registration::se3).
        fn add_pair(
            h: &mut Matrix6<f64>,
            g: &mut Vector6<f64>,
            q: &Vector3<f64>,
            r: &Vector3<f64>,
        ) {
            let qx = partloc_registration::se3::skew(q);
            let mut j = nalgebra::SMatrix::<f64, 3, 6>::zeros();
            j.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-qx));
            j.fixed_view_mut::<3, 3>(0, 3)
                .copy_from(&Matrix3::identity());
            let jt = j.transpose();
            *h += jt * j;
            *g += jt * r;
        }
        let mut t = *pose;
        for _ in 0..iterations {
            let mut h = Matrix6::<f64>::zeros();
            let mut g = Vector6::<f64>::zeros();
            let mut pairs = 0usize;
            let tf = t.cast::<f32>();
            // Model side: the expected-visible sample to its nearest dense scene point.
            let m = self.model;
            let visible = visible_points(
                &self.side_points,
                &self.side_normals,
                &t,
                &self.viewpoint,
                m.voxel / 2.0,
            );
            for &i in &visible {
                let q = tf * self.side_points[i];
                if let Some(nb) = self.scene_index.nearest_within(&q, self.tau2) {
                    let q = q.coords.cast::<f64>();
                    let r = q - self.dense[nb.index].coords.cast::<f64>();
                    add_pair(&mut h, &mut g, &q, &r);
                    pairs += 1;
                }
            }
            // Scene side: each region point to its nearest model point (moving with the pose).
            let inv = t.inverse().cast::<f32>();
            for &i in region {
                let o = self.object[i];
                if let Some(nb) = self.model_index.nearest_within(&(inv * o), self.tau2) {
                    let q = (tf * m.dense_points[nb.index]).coords.cast::<f64>();
                    let r = q - o.coords.cast::<f64>();
                    add_pair(&mut h, &mut g, &q, &r);
                    pairs += 1;
                }
            }
            if pairs < 6 {
                break;
            }
            let Some(xi) = h.cholesky().map(|c| -c.solve(&g)) else {
                break;
            };
            if !xi.iter().all(|v| v.is_finite()) {
                break;
            }
            t = partloc_registration::se3::exp_se3(&xi) * t;
            if xi.fixed_rows::<3>(0).norm() < 1e-5 && xi.fixed_rows::<3>(3).norm() < 1e-6 {
                break;
            }
        }
        t
    }

    /// The mean truncated squared distance from the `region` points to the model at `pose`.
    fn scene_side(&self, pose: &Isometry3, region: &[usize]) -> f64 {
        let inv = pose.inverse().cast::<f32>();
        let sum: f64 = region
            .iter()
            .map(|&i| self.truncated(self.model_index, &(inv * self.object[i])))
            .sum();
        sum / region.len().max(1) as f64
    }
}

/// Diagnosis: the truncated chamfer cost's terms for `pose` of `model` in `scene` (as the CAD
/// choice sees them, over the scene near the pose): model side and scene side (mean squared
/// metres, truncated at one voxel), model points expected visible, scene points in the region.
pub fn chamfer_terms(
    model: &Model,
    scene: &Scene,
    pose: &Isometry3,
) -> Option<(f64, f64, usize, usize)> {
    let centre = pose.cast::<f32>() * Point3f::origin();
    let chamfer = ChamferCost::new(model, scene, &[centre])?;
    let region = chamfer.region(&[pose]);
    let (m, s, v) = chamfer.terms(pose, &region);
    Some((m, s, v, region.len()))
}

/// The pose among `pose`'s near-symmetric alternatives that best explains the scene by the
/// [`ChamferCost`], when it is clearly (5 %) better than `pose` itself, or, for a model without
/// a symmetry axis, when it is within `ambiguity_margin` of it (a rival). Alternatives: for a model
/// with a near-symmetry axis, every rotation about it (each 5 degrees, then each degree around
/// the best); otherwise the model's own near self-symmetries (`Model::ambiguities`: half and
/// quarter turns about its principal axes that map it nearly onto itself, such as a box-like
/// part turned end for end).
fn disambiguate(
    model: &Model,
    chamfer: &ChamferCost,
    pose: &Isometry3,
    ambiguity_margin: f64,
) -> Option<Alternative> {
    if model.symmetry_axis.is_none() && model.ambiguities.is_empty() {
        return None;
    }
    // Every alternative is scored over one region: the scene around the pose and around each
    // alternative.
    let best_of = |poses: Vec<Isometry3>, region: &[usize]| {
        poses
            .into_par_iter()
            .map(|p| (chamfer.cost_over(&p, region), p))
            .collect::<Vec<_>>()
            .into_iter()
            .min_by(|a, b| a.0.total_cmp(&b.0))
    };
    let (own, best) = match &model.symmetry_axis {
        Some(axis) => {
            let step = 5f64.to_radians();
            let sweep: Vec<Isometry3> = (0..72)
                .map(|k| pose * axis.rotation(k as f64 * step))
                .collect();
            let mut all: Vec<&Isometry3> = sweep.iter().collect();
            all.push(pose);
            let region = chamfer.region(&all);
            let (_, coarse_best) = best_of(sweep, &region)?;
            // The finer steps around the best 5-degree one (which is one of them, j = 0).
            let fine: Vec<Isometry3> = (-4..=4)
                .map(|j| coarse_best * axis.rotation(j as f64 * 1f64.to_radians()))
                .collect();
            (chamfer.cost_over(pose, &region), best_of(fine, &region)?)
        }
        None => {
            let alternatives: Vec<Isometry3> = model.ambiguities.iter().map(|a| pose * a).collect();
            let mut all: Vec<&Isometry3> = alternatives.iter().collect();
            all.push(pose);
            let region = chamfer.region(&all);
            (
                chamfer.cost_over(pose, &region),
                best_of(alternatives, &region)?,
            )
        }
    };
    tracing::debug!(own, best = best.0, "disambiguation");
    if best.0 < 0.95 * own {
        return Some(Alternative::Better(best.1));
    }
    // A box-like part's twin (a turn that maps the model nearly, not exactly, onto itself) that
    // explains the scan about as well: the scan may not tell them apart. (About a symmetry axis
    // every rotation explains it alike: those are the same pose of the part.)
    (model.symmetry_axis.is_none() && best.0 <= (1.0 + ambiguity_margin) * own)
        .then_some(Alternative::Rival(best.1))
}

/// What [`disambiguate`] found among a pose's near-symmetric alternatives.
enum Alternative {
    /// One explains the scene clearly better: it replaces the pose if it scores better.
    Better(Isometry3),
    /// A near twin explains it within the ambiguity margin: a rival for the ambiguity test.
    Rival(Isometry3),
}

/// The centroid of the model's dense points, in the model's frame (a recorded view's frame is
/// the sensor's, far from the part).
fn model_centre(model: &Model) -> nalgebra::Point3<f64> {
    let n = model.dense_points.len().max(1) as f64;
    let sum = model
        .dense_points
        .iter()
        .fold(nalgebra::Vector3::zeros(), |acc, p| {
            acc + p.coords.cast::<f64>()
        });
    nalgebra::Point3::from(sum / n)
}

/// The value of the test `evidence` among `checks`, if it was made.
fn made(checks: &[Check], evidence: &str) -> Option<f64> {
    checks
        .iter()
        .find(|c| c.evidence == evidence)
        .map(|c| c.value)
}

/// Fine ICP of the dense model (its part expected visible) against the dense scene around the
/// pose, then the scores.
#[allow(clippy::too_many_arguments)]
fn refine_and_score(
    model_index: usize,
    model: &Model,
    model_tree: &KdTree,
    scene: &Scene,
    region: Option<&ChamferCost>,
    config: &LocateConfig,
    coarse: &Isometry3,
    ransac_iterations: usize,
    trace: &Trace,
    timings: &mut Timings,
) -> Candidate {
    let mut sw = Stopwatch::start();
    // The fit's distances in the scan's noise at the part (see `crate::noise`).
    let range = (coarse * model_centre(model) - scene.viewpoint).norm();
    let fit = config.fit_at_noise(scene.noise.sigma(range));
    let mut fine = *coarse;
    // The shell at the coarse pose, and the one at the latest pose when that differs.
    let first = local_scene(scene, model, model_tree, &fine, region);
    let mut moved: Option<LocalScene> = None;
    timings.push("refine_local_scene", sw.lap());
    // The expected-visible points and the scene shell depend on the pose: after a pass that
    // moved the pose noticeably, both are taken again at the new pose and ICP runs once more.
    for pass in 0..2 {
        let local = moved.as_ref().unwrap_or(&first);
        let visible = expected_visible(model, scene, &fine);
        let Some(local_index) = local.index.as_ref().filter(|_| !visible.is_empty()) else {
            break;
        };
        let src: Vec<Point3f> = visible.iter().map(|&i| model.dense_points[i]).collect();
        let src_n: Vec<Vector3f> = visible.iter().map(|&i| model.dense_normal(i)).collect();
        let options = partloc_registration::IcpOptions {
            half_space: table_penalty(model, model_tree, scene, config, local, &fine, src.len()),
            ..Default::default()
        };
        let mut fine_icp = icp_config(fit.inlier_m * 1.5, config.refine.max_iterations);
        // A CAD mesh's normals are exact where the scan's (PCA of a dozen noisy points) are
        // not, and bend at the part's edges: the symmetric objective uses both.
        if model.kind == ModelKind::Surface
            && config.refine.cad_fine_objective == crate::FineObjective::Symmetric
        {
            fine_icp.method = partloc_registration::IcpMethod::Symmetric;
        }
        let next = partloc_registration::icp_with_options(
            &src,
            Some(&src_n),
            &local.points,
            Some(local),
            local_index,
            &fine,
            &fine_icp,
            &options,
        )
        .map(|r| {
            tracing::debug!(
                pass,
                iterations = r.iterations,
                src = src.len(),
                shell = local.points.len(),
                "fine icp"
            );
            r.target_from_source
        })
        .unwrap_or(fine);
        let (dr, dt) = partloc_core::transform::pose_error(&next, &fine);
        fine = next;
        timings.push("refine_icp", sw.lap());
        if pass == 1 || (dr < 1f64.to_radians() && dt < 0.25 * model.voxel) {
            break;
        }
        moved = Some(local_scene(scene, model, model_tree, &fine, region));
        timings.push("refine_local_scene", sw.lap());
    }
    let local = moved.as_ref().unwrap_or(&first);
    let mut cand = score_candidate(
        model_index,
        model,
        model_tree,
        scene,
        config,
        &fit,
        local,
        fine,
        ransac_iterations,
        timings,
    );
    // The fine ICP minimises point-to-plane distances over every point expected visible, the
    // decision scores a trimmed set (the silhouette band, occluded points and dropped pixels
    // left out), and the two can disagree: the refinement may turn a pose that fits the trimmed
    // set into one that fits it worse (the relay on its end in the D415 scene_13: 0.960 before
    // the fine ICP, 0.843 after). Where the refined pose fails the fitness test, the pose before
    // it is scored too and the better of the two by the decision's ranking is kept. Only a
    // failed fitness: a refined pose that fits but is refused by a plausibility check (see-
    // through, outline continuation, table) makes the pose next to it a suspect as well.
    if config.refine.keep_better_coarse
        && model.kind == ModelKind::Surface
        && cand.fitness < config.decision.min_fitness_cad
        && fine != *coarse
    {
        let before = score_candidate(
            model_index,
            model,
            model_tree,
            scene,
            config,
            &fit,
            &first,
            *coarse,
            ransac_iterations,
            timings,
        );
        tracing::debug!(
            model = %model.name,
            refined = cand.fitness,
            before = before.fitness,
            accepted_before = before.accepted,
            "fine ICP lowered the fitness: the pose before it scored too"
        );
        if rank(&before, &cand) == std::cmp::Ordering::Less {
            cand = before;
        }
    }
    trace.record(&cand);
    cand
}

/// The scores of a pose and the found / not-found decision on them, with `local` the scene shell
/// around it.
#[allow(clippy::too_many_arguments)]
fn score_candidate(
    model_index: usize,
    model: &Model,
    model_tree: &KdTree,
    scene: &Scene,
    config: &LocateConfig,
    fit: &crate::FitDistances,
    local: &LocalScene,
    fine: Isometry3,
    ransac_iterations: usize,
    timings: &mut Timings,
) -> Candidate {
    let mut sw = Stopwatch::start();
    // Expected visible: facing the sensor, not hidden by the part itself, and not hidden by
    // other things in the scene (a scene surface in front of the point on its viewing ray).
    let self_visible = expected_visible(model, scene, &fine);
    let t = fine.cast::<f32>();
    let world: Vec<Point3f> = self_visible
        .iter()
        .map(|&i| t * model.dense_points[i])
        .collect();
    let dist = (fine.translation.vector - scene.viewpoint.coords)
        .norm()
        .max(0.05);
    let rays = crate::visibility::ray_check(
        &world,
        &local.around,
        &scene.viewpoint,
        (model.voxel / 2.0 / dist) as f32,
        (3.0 * config.refine.fine_distance) as f32,
    );
    timings.push("refine_rays", sw.lap());
    use crate::visibility::RayCheck;
    let see_through = rays.iter().filter(|&&r| r == RayCheck::SeeThrough).count() as f64
        / rays.len().max(1) as f64;
    let visible: Vec<usize> = self_visible
        .iter()
        .zip(&rays)
        .filter(|(_, r)| **r != RayCheck::Occluded)
        .map(|(&i, _)| i)
        .collect();
    let unoccluded = visible.len() as f64 / self_visible.len().max(1) as f64;
    // A ray with no scene data at all is a pixel the sensor dropped (stereo shadow beside a
    // part's edge, dark or steep surfaces): no evidence either way, so those points are left out
    // of the fitness, unless they are most of the part (then they count as misses). A ray that
    // is empty only in the local crop of the scene (a surface far behind) is a miss.
    let ray_radius = (model.voxel / 2.0 / dist) as f32;
    let observed: Vec<usize> = self_visible
        .iter()
        .zip(&world)
        .zip(&rays)
        .filter(|((_, p), r)| match r {
            RayCheck::Consistent | RayCheck::SeeThrough => true,
            RayCheck::Occluded => false,
            // Asked only for CAD surfaces (templates score every point they hold).
            RayCheck::Unknown => {
                model.kind == ModelKind::PartialView
                    || scene
                        .coverage()
                        .is_none_or(|c| c.has_data_near(p, ray_radius))
            }
        })
        .map(|((&i, _), _)| i)
        .collect();
    timings.push("refine_coverage", sw.lap());
    let visible = if model.kind == ModelKind::Surface && observed.len() * 2 >= visible.len() {
        observed
    } else {
        visible
    };
    // A CAD surface's outline is where a depth sensor loses pixels (edge dropout, mixed pixels
    // filtered out): the points within a voxel of the silhouette are not counted as expected.
    let visible = if model.kind == ModelKind::Surface {
        let keep = crate::visibility::interior_of_silhouette(
            &world,
            &scene.viewpoint,
            (model.voxel / dist) as f32,
        );
        let mut interior = vec![false; model.dense_points.len()];
        for (&i, &k) in self_visible.iter().zip(&keep) {
            interior[i] = k;
        }
        let v: Vec<usize> = visible.iter().copied().filter(|&i| interior[i]).collect();
        if v.len() * 4 >= visible.len() {
            v
        } else {
            visible
        }
    } else {
        visible
    };
    let s = score(model, local, &fine, fit.inlier_m, &visible);
    tracing::debug!(
        self_visible = self_visible.len(),
        occluded = rays.iter().filter(|&&r| r == RayCheck::Occluded).count(),
        unknown = rays.iter().filter(|&&r| r == RayCheck::Unknown).count(),
        scored = visible.len(),
        fitness = s.fitness,
        rmse = s.rmse,
        "visibility"
    );
    let min_fitness = match model.kind {
        ModelKind::Surface => config.decision.min_fitness_cad,
        ModelKind::PartialView => config.decision.min_fitness,
    };
    timings.push("refine_fit", sw.lap());
    // The refined pose: the band alone.
    let under = under_table(&model.dense_points, scene, 0.0, &fine);
    let d = &config.decision;
    let mut checks = Vec::new();
    let fitness_key = match model.kind {
        ModelKind::Surface => "decision.min_fitness_cad",
        ModelKind::PartialView => "decision.min_fitness",
    };
    let fit_checks = [
        check(
            &mut checks,
            "fitness",
            fitness_key,
            s.fitness,
            min_fitness,
            s.fitness >= min_fitness,
        ),
        check(
            &mut checks,
            "rmse_m",
            "decision.max_rmse",
            s.rmse,
            fit.max_rmse_m,
            s.rmse <= fit.max_rmse_m,
        ),
        check(
            &mut checks,
            "see_through",
            "decision.max_see_through",
            see_through,
            d.max_see_through,
            see_through <= d.max_see_through,
        ),
        check(
            &mut checks,
            "unoccluded",
            "decision.min_unoccluded",
            unoccluded,
            d.min_unoccluded,
            unoccluded >= d.min_unoccluded,
        ),
        check(
            &mut checks,
            "under_table",
            "decision.max_under_table",
            under,
            d.max_under_table,
            under <= d.max_under_table,
        ),
    ];
    let mut accepted = fit_checks.iter().all(|&b| b);
    // CAD surfaces that pass: the rays without data in the local crop followed through the whole
    // scan; a surface far behind a model point was seen through it just as well, where the
    // neighbouring rays (half a voxel away at the part) see through too (see
    // `plausibility::far_see_through`).
    let mut see_through = see_through;
    let mut seen_through_far = false;
    // The points seen through, for the group test below (CAD meshes).
    let mut seen: Vec<Point3f> = if model.kind == ModelKind::Surface {
        world
            .iter()
            .zip(&rays)
            .filter(|(_, r)| **r == RayCheck::SeeThrough)
            .map(|(p, _)| *p)
            .collect()
    } else {
        Vec::new()
    };
    if accepted && model.kind == ModelKind::Surface {
        let empty: Vec<Point3f> = world
            .iter()
            .zip(&rays)
            .filter(|(_, r)| **r == RayCheck::Unknown)
            .map(|(p, _)| *p)
            .collect();
        let far = crate::plausibility::far_see_through(
            &empty,
            &scene.dense_points,
            &scene.viewpoint,
            (model.voxel / 2.0 / dist) as f32,
            (3.0 * config.refine.fine_distance) as f32,
            1,
        );
        see_through += far.iter().filter(|&&b| b).count() as f64 / rays.len().max(1) as f64;
        seen.extend(empty.iter().zip(&far).filter(|(_, b)| **b).map(|(p, _)| *p));
        tracing::debug!(see_through, "see-through with the whole scan");
        // Decided after the outline and embedded checks: a pose refused by this alone is still
        // a rival in the ambiguity test (see `choose_by_chamfer`).
        seen_through_far = see_through > config.decision.max_see_through;
        check(
            &mut checks,
            "see_through_whole_scan",
            "decision.max_see_through",
            see_through,
            d.max_see_through,
            !seen_through_far,
        );
    }
    timings.push("refine_far_rays", sw.lap());
    // The normals of `world` (CAD meshes that pass the checks so far: the outline and hole
    // tests below).
    let world_normals: Vec<Vector3f> = if accepted && model.kind == ModelKind::Surface {
        self_visible
            .iter()
            .map(|&i| t.rotation * model.dense_normal(i))
            .collect()
    } else {
        Vec::new()
    };
    // CAD surfaces only: a recorded view carries the bits of table and clutter its segmentation
    // left around the part, which continue the scene at its outline by construction.
    if accepted && model.kind == ModelKind::Surface {
        let table = scene.plane;
        let band = scene.plane_band;
        let c = crate::visibility::silhouette_continuation(
            &world,
            &world_normals,
            &local.around,
            &scene.viewpoint,
            (model.voxel / dist) as f32,
            (1.5 * model.voxel) as f32,
            |p| table.is_some_and(|(n, d)| (n.dot(&p.coords.cast::<f64>()) + d).abs() <= band),
        );
        let continuation = c.fraction();
        tracing::debug!(
            continued = c.continued,
            edge = c.edge,
            ring = c.ring,
            fitness = s.fitness,
            "outline continuation"
        );
        accepted = check(
            &mut checks,
            "continuation",
            "decision.max_continuation",
            continuation,
            d.max_continuation,
            continuation <= d.max_continuation,
        );
    }
    timings.push("refine_outline", sw.lap());
    // CAD meshes only: a recorded view holds just the surface its sensor saw, so its points
    // behind a foreign surface are hidden by it, not inside it.
    if accepted && model.kind == ModelKind::Surface && config.decision.max_embedded < 1.0 {
        let embedded = embedded_fraction(
            model,
            model_tree,
            &local.around,
            scene,
            config,
            fit,
            &fine,
            dist,
        ) / self_visible.len().max(1) as f64;
        tracing::debug!(embedded, fitness = s.fitness, "embedded in another object");
        accepted = check(
            &mut checks,
            "embedded",
            "decision.max_embedded",
            embedded,
            d.max_embedded,
            embedded <= d.max_embedded,
        );
    }
    timings.push("refine_embedded", sw.lap());
    // CAD meshes only (a recorded view's holes are where its sensor lost data): the scan
    // inside the model's holes and recesses at the level of their rims, where the model claims
    // free space (see `plausibility::filled_holes`).
    if accepted && model.kind == ModelKind::Surface {
        let all: Vec<Point3f> = model.dense_points.iter().map(|p| t * p).collect();
        let cell_rad = (model.voxel / 2.0 / dist) as f32;
        let fill = crate::plausibility::filled_holes(
            &all,
            &world,
            &world_normals,
            &local.around,
            &scene.viewpoint,
            &crate::plausibility::HoleSettings {
                cell_rad,
                reach: (0.25 * model.diameter / dist / cell_rad as f64).ceil() as i64,
                tolerance: config.refine.fine_distance as f32,
                recess: true,
            },
        );
        let filled_holes = fill.fraction();
        tracing::debug!(
            holes = fill.holes,
            filled = fill.filled,
            fitness = s.fitness,
            "scan inside the model's holes"
        );
        accepted = check(
            &mut checks,
            "filled_holes",
            "decision.max_filled_holes",
            filled_holes,
            d.max_filled_holes,
            fill.filled < d.min_filled_hole_cells || filled_holes <= d.max_filled_holes,
        );
    }
    timings.push("refine_holes", sw.lap());
    // CAD meshes only: a compact group of the seen-through points is a feature of the part
    // (pins, a hub) predicted where the scan shows what lies behind it; the sensor's edge
    // dropout and a pose a voxel off leave thin strips along the outline instead (see
    // `plausibility::largest_group`). Linked at 1.5 dense spacings.
    if accepted && model.kind == ModelKind::Surface {
        let seen_through_group =
            crate::plausibility::largest_group(&seen, (1.5 * model.voxel / 2.5) as f32);
        tracing::debug!(
            seen_through_group,
            fitness = s.fitness,
            "seen-through group"
        );
        // A scan coarser at the part than the ones the limit was validated on drops pixels
        // along edges over more of the model's surface: the limit, an area, is judged in units
        // of its footprint (see `Scene::coarseness`; measured only for a group over the limit).
        let mut limit = d.max_seen_through_group;
        if seen_through_group > limit && d.scale_to_footprint {
            limit = d.seen_through_group_limit(scene.coarseness(dist));
        }
        accepted = check(
            &mut checks,
            "seen_through_group",
            "decision.max_seen_through_group",
            seen_through_group as f64,
            limit as f64,
            seen_through_group <= limit,
        );
    }
    timings.push("refine_seen_group", sw.lap());
    let seen_through_far = accepted && seen_through_far;
    let accepted = accepted && !seen_through_far;
    Candidate {
        model_index,
        model_name: model.name.clone(),
        scene_from_model: fine,
        fitness: s.fitness,
        fitness_all: s.fitness_all,
        rmse: s.rmse,
        correspondences: s.inliers,
        visible_points: s.visible,
        model_points: model.dense_points.len(),
        see_through,
        continuation: made(&checks, "continuation"),
        under_table: under,
        embedded: made(&checks, "embedded"),
        filled_holes: made(&checks, "filled_holes"),
        seen_through_group: made(&checks, "seen_through_group").map(|v| v as usize),
        ambiguous: false,
        seen_through_far,
        range_m: (fine * model_centre(model) - scene.viewpoint).norm(),
        inlier_distance_m: fit.inlier_m,
        noise_sigma_m: fit.sigma_m,
        ransac_iterations,
        accepted,
        checks,
        rival: None,
    }
}

/// The number of the model's dense points (all of them, hidden sides included) that `pose` puts
/// inside another object ([`crate::plausibility::embedded_count`]): behind a scene point of
/// `around` that no model point lies within the explained distance of, by more than it and less
/// than `decision.embedded_depth`. The explained distance is four times the scan's depth noise
/// at the pose, at least two fine distances (four times the D415's noise at 0.75 m). `dist`: the
/// pose's distance from the sensor (the depth image's cell is half a voxel there).
#[allow(clippy::too_many_arguments)]
fn embedded_fraction(
    model: &Model,
    model_tree: &KdTree,
    around: &[Point3f],
    scene: &Scene,
    config: &LocateConfig,
    fit: &crate::FitDistances,
    pose: &Isometry3,
    dist: f64,
) -> f64 {
    let t = pose.cast::<f32>();
    let world: Vec<Point3f> = model.dense_points.iter().map(|p| t * p).collect();
    let model_from_scene = pose.inverse().cast::<f32>();
    let explained_d = (2.0 * config.refine.fine_distance).max(4.0 * fit.sigma_m);
    let explained_d2 = (explained_d * explained_d) as f32;
    // The voxel model is within half a voxel of every dense point: a scene point within the
    // distance of a dense point is within it and half a voxel of a voxel point.
    let reach = explained_d + 0.5 * model.voxel;
    let reach2 = (reach * reach) as f32;
    let dense = model.dense_index();
    let explained = |p: &Point3f| {
        let q = model_from_scene * p;
        match dense {
            Some(ix) => ix.any_within(&q, explained_d2),
            None => model_tree.any_within(&q, reach2),
        }
    };
    let settings = crate::plausibility::EmbeddedSettings {
        cell_rad: (model.voxel / 2.0 / dist) as f32,
        tolerance: explained_d as f32,
        depth: config.decision.embedded_depth as f32,
    };
    crate::plausibility::embedded_count(&world, around, &scene.viewpoint, &settings, explained)
        as f64
}

/// The fine ICP's table constraint (`refine.table_weight`, CAD surfaces on a table): the model's
/// dense points kept above the table's level next to the part, with the penalty's total weight
/// `table_weight` times that of the `correspondences` source points. A part cannot rest inside
/// the table, yet point-to-plane ICP sinks one whose visible faces leave its height weakly
/// determined (the D415 x sweep: its lowest point ends 0.8 mm below the table next to it).
fn table_penalty<'m>(
    model: &'m Model,
    model_tree: &KdTree,
    scene: &Scene,
    config: &LocateConfig,
    local: &LocalScene,
    pose: &Isometry3,
    correspondences: usize,
) -> Option<partloc_registration::HalfSpacePenalty<'m>> {
    let weight = config.refine.table_weight;
    if weight <= 0.0 || model.kind != ModelKind::Surface || model.dense_points.is_empty() {
        return None;
    }
    let (n, d) = scene.plane?;
    // The table next to the part, not the part's own points within the table band.
    let in_shell = shell_test(model, model_tree, pose);
    let level = local_table_level(scene, &local.around, |p| !in_shell(p))?;
    Some(partloc_registration::HalfSpacePenalty {
        points: &model.dense_points,
        normal: n,
        offset: d - level,
        weight: weight * correspondences as f64 / model.dense_points.len() as f64,
    })
}

/// The table's level (signed distance along the plane normal from the fitted plane, metres) next
/// to the part: the median over the points of `around` (the scene near the part) that pass
/// `off_part` and lie within the table band. The fitted plane holds the whole table; next to
/// the part the table may sit a millimetre or two off it (a tilted table, the depth error
/// across the image). `None` without a table or with under 20 table points near the part.
fn local_table_level(
    scene: &Scene,
    around: &[Point3f],
    off_part: impl Fn(&Point3f) -> bool,
) -> Option<f64> {
    let (n, d) = scene.plane?;
    let band = scene.plane_band;
    let mut h: Vec<f64> = around
        .iter()
        .filter(|p| off_part(p))
        .map(|p| n.dot(&p.coords.cast::<f64>()) + d)
        .filter(|h| h.abs() <= band)
        .collect();
    if h.len() < 20 {
        return None;
    }
    let mid = h.len() / 2;
    h.select_nth_unstable_by(mid, f64::total_cmp);
    Some(h[mid])
}

/// The fraction of `points` (model frame) that `scene_from_model` puts below the table plane by
/// more than the table's band (three times the scatter of single table points about the plane)
/// plus `margin` (for a pose that is not refined yet). The plane is fitted to thousands of
/// points and a refined pose to hundreds, so a part resting on the table reaches into it by far
/// less than the band (measured on parts_single_v1 at the ground-truth poses: at most 0.45
/// band); a part whose flange or plate was fitted onto the table top, the rest of it sunk into
/// the table, reaches a band or more. 0 when the scene has no table.
pub(crate) fn under_table(
    points: &[Point3f],
    scene: &Scene,
    margin: f64,
    scene_from_model: &Isometry3,
) -> f64 {
    let Some((n, d)) = scene.plane else {
        return 0.0;
    };
    if points.is_empty() {
        return 0.0;
    }
    let depth = (scene.plane_band + margin) as f32;
    let t = scene_from_model.cast::<f32>();
    let n = n.cast::<f32>();
    let d = d as f32;
    let below = points
        .iter()
        .filter(|p| n.dot(&(t * **p).coords) + d < -depth)
        .count();
    below as f64 / points.len() as f64
}

/// Localizes the best of `models` in `scene`.
///
/// Every model is aligned; the answer is the best candidate by (accepted, fitness, RMSE, model
/// order). When no candidate passes the decision thresholds, the part is reported as not found.
pub fn locate(
    scene: &Scene,
    models: &[Model],
    config: &LocateConfig,
) -> Result<LocateResult, LocateError> {
    if models.is_empty() {
        return Err(LocateError::NoModel);
    }
    let mut timings = Timings::default();
    let mut candidates = Vec::new();
    let trace = Trace::default();
    for (i, model) in models.iter().enumerate() {
        if model.diameter > scene.diameter * 1.5 {
            return Err(LocateError::ModelLargerThanScene {
                name: model.name.clone(),
                model_size: model.diameter,
                scene_size: scene.diameter,
            });
        }
        match align_model(i, model, scene, config, &trace, &mut timings) {
            Ok(c) => candidates.push(c),
            Err(e) => tracing::info!("{e}"),
        }
    }
    // Without the sensor's position the free-space and visibility evidence was computed from a
    // guess: no pose is reported as found (the candidates keep their scores for inspection).
    let mut hypotheses = trace.into_sorted();
    if !scene.viewpoint_known {
        for c in candidates.iter_mut().chain(hypotheses.iter_mut()) {
            c.accepted = false;
            check(
                &mut c.checks,
                "viewpoint_known",
                "scene.viewpoint",
                0.0,
                1.0,
                false,
            );
        }
    }
    let found = candidates
        .iter()
        .filter(|c| c.accepted)
        .min_by(|a, b| rank(a, b))
        .cloned();
    Ok(LocateResult {
        found,
        candidates,
        hypotheses,
        timings,
    })
}

/// Open3D's `evaluate_registration` scores of a pose: the fraction of all dense model points with a
/// scene point within `max_distance`, and the RMS distance of those pairs (metres).
pub fn evaluate_pose(
    model: &Model,
    scene: &Scene,
    scene_from_model: &Isometry3,
    max_distance: f64,
) -> (f64, f64) {
    let all: Vec<usize> = (0..model.dense_points.len()).collect();
    let Some(model_tree) = model.points_index() else {
        return (0.0, f64::INFINITY);
    };
    let local = local_scene(scene, model, model_tree, scene_from_model, None);
    let s = score(model, &local, scene_from_model, max_distance, &all);
    (s.fitness, s.rmse)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A flat table (z = 0, seen from 0.6 m above) with a 4 cm box standing on it.
    fn table_scene() -> Scene {
        let mut pts = Vec::new();
        for i in -75..=75 {
            for j in -75..=75 {
                pts.push(Point3f::new(i as f32 * 0.002, j as f32 * 0.002, 0.0));
            }
        }
        for i in 0..=20 {
            for j in 0..=20 {
                let (x, y) = (-0.02 + i as f32 * 0.002, -0.02 + j as f32 * 0.002);
                pts.push(Point3f::new(x + 0.1, y, 0.04));
            }
        }
        let mut config = LocateConfig::default();
        config.scene.viewpoint = Some([0.0, 0.0, 0.6]);
        Scene::prepare(&partloc_core::PointCloud::from_points(pts), 0.004, &config).unwrap()
    }

    /// A 3 x 3 cm plate, 6 mm thick, its bottom at z = 0 (model frame).
    fn plate() -> Vec<Point3f> {
        let mut pts = Vec::new();
        for i in 0..=15 {
            for j in 0..=15 {
                for k in 0..=3 {
                    pts.push(Point3f::new(
                        i as f32 * 0.002,
                        j as f32 * 0.002,
                        k as f32 * 0.002,
                    ));
                }
            }
        }
        pts
    }

    /// The chamfer polish's Gauss–Newton (both sides, left perturbation) brings a pose turned
    /// 2 deg and shifted 1.6 mm back onto a scene made of the model's own surface, lowering the
    /// cost; from the truth it stays near it.
    #[test]
    fn chamfer_polish_returns_a_perturbed_pose_to_the_scene() {
        let config = LocateConfig::default();
        let mesh = partloc_core::shapes::demo_part();
        let model = Model::from_mesh("demo", &mesh, &config).unwrap();
        let truth = Isometry3::new(
            nalgebra::Vector3::new(0.02, -0.01, 0.55),
            nalgebra::Vector3::new(0.4, -0.3, 0.2),
        );
        let pts: Vec<Point3f> = model
            .dense_points
            .iter()
            .map(|p| truth.cast::<f32>() * p)
            .collect();
        let mut scene_config = config.clone();
        scene_config.scene.viewpoint = Some([0.0, 0.0, 0.0]);
        scene_config.plane.enabled = false;
        let scene = Scene::prepare(
            &partloc_core::PointCloud::from_points(pts),
            model.voxel,
            &scene_config,
        )
        .unwrap();
        let centre = truth.cast::<f32>() * Point3f::origin();
        let chamfer = ChamferCost::new(&model, &scene, &[centre]).unwrap();
        // Turned about a point of the part (the model origin), then shifted.
        let off = truth
            * Isometry3::new(
                nalgebra::Vector3::new(0.0015, 0.0, -0.0005),
                nalgebra::Vector3::new(0.0, 2f64.to_radians(), 0.0),
            );
        let region = chamfer.region(&[&off]);
        let polished = chamfer.polish(&off, &region, 30);
        let (dr, dt) = partloc_core::transform::pose_error(&polished, &truth);
        assert!(
            dr.to_degrees() < 0.3 && dt < 3e-4,
            "{} deg {} mm",
            dr.to_degrees(),
            dt * 1e3
        );
        assert!(chamfer.cost_over(&polished, &region) < chamfer.cost_over(&off, &region));
        let region = chamfer.region(&[&truth]);
        let (dr, dt) =
            partloc_core::transform::pose_error(&chamfer.polish(&truth, &region, 30), &truth);
        // Its minimum is near the truth but not at it: the scene side's voxel centroids lie a
        // little inside the part's edges (0.15 deg, 0.1 mm here).
        assert!(
            dr.to_degrees() < 0.3 && dt < 3e-4,
            "{} deg {} mm",
            dr.to_degrees(),
            dt * 1e3
        );
    }

    /// Distractors of the part's size fitted at the coarse level took every place of the coarse
    /// ICP (seen on a peer-generated parts set with two distractors per image): each search
    /// target keeps its best `per_target` hypotheses besides the best overall.
    #[test]
    fn regression_distractor_hypotheses_took_every_coarse_place() {
        let pose = |x: f64| Isometry3::translation(x, 0.0, 0.0);
        // Target 1 (a distractor) scores best eight times; target 0 (the part) after it.
        let mut ranked: Vec<(f64, usize, Isometry3)> = (0..8)
            .map(|k| (1.0 - 0.01 * k as f64, 1, pose(k as f64)))
            .collect();
        ranked.extend((0..3).map(|k| (0.5 - 0.01 * k as f64, 0, pose(10.0 + k as f64))));
        let xs: Vec<f64> = coarse_selection(&ranked, 2)
            .iter()
            .map(|p| p.translation.x)
            .collect();
        assert_eq!(xs, vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 10.0, 11.0]);
        // One target: the best 3 x per_target, in rank order, as before.
        let one: Vec<_> = ranked.iter().filter(|r| r.1 == 1).copied().collect();
        assert_eq!(coarse_selection(&one, 2).len(), 6);
        // Fewer hypotheses than places: all of them.
        assert_eq!(coarse_selection(&ranked[..3], 2).len(), 3);
    }

    #[test]
    fn distinct_by_fitness_keeps_the_fittest_of_each_basin_in_order() {
        let c = |x: f64, yaw_deg: f64, fitness: f64| Coarse {
            pose: Isometry3::new(
                nalgebra::Vector3::new(x, 0.0, 0.0),
                nalgebra::Vector3::z() * yaw_deg.to_radians(),
            ),
            fitness,
            rmse: 0.001,
            iterations: 0,
            rank: fitness,
        };
        let voxel = 0.004;
        let kept = distinct_by_fitness(
            vec![
                c(0.0, 0.0, 0.90),
                c(0.001, 1.0, 0.95), // same basin as the first, fitter: kept instead
                c(0.05, 0.0, 0.80),  // another place
                c(0.0, 90.0, 0.70),  // same place, turned
                c(0.0005, 0.5, 0.95), // tie with the second: the earlier stays
            ],
            voxel,
        );
        let got: Vec<(f64, f64)> = kept
            .iter()
            .map(|k| (k.pose.translation.x, k.fitness))
            .collect();
        assert_eq!(got, vec![(0.001, 0.95), (0.05, 0.80), (0.0, 0.70)]);
    }

    /// The L-bracket of parts_single_v1 was reported found with its plate fitted onto the table
    /// top, the part itself inside the table: such a pose is below the table.
    #[test]
    fn regression_plate_fitted_onto_the_table_top_is_under_the_table() {
        let scene = table_scene();
        assert!(scene.plane.is_some());
        let plate = plate();
        let at = |z: f64| Isometry3::translation(-0.05, -0.05, z);
        // Resting on the table, or a little into it (noise, pose error): nothing below.
        assert_eq!(under_table(&plate, &scene, 0.004, &at(0.0)), 0.0);
        assert_eq!(under_table(&plate, &scene, 0.004, &at(-0.003)), 0.0);
        // Its top face at the table top: the whole plate is inside the table.
        assert_eq!(under_table(&plate, &scene, 0.004, &at(-0.026)), 1.0);
        // Half of its thickness beyond the band and a voxel.
        let band = scene.plane_band + 0.004;
        let f = under_table(&plate, &scene, 0.004, &at(-0.006 - band + 0.001));
        assert!(f > 0.2 && f < 0.8, "{f}");
    }

    /// The flanged bushing of parts_single_v1 was reported found on a plain cylinder with its
    /// 6 mm flange sunk into the table (6 mm below the plane, 1.5 table bands), the flange's top
    /// then within the fine distance of the table: a refined pose is judged by the band alone.
    #[test]
    fn regression_flange_sunk_a_band_into_the_table_is_under_the_table() {
        let scene = table_scene();
        let band = scene.plane_band;
        assert!(band > 0.0);
        let plate = plate();
        let at = |z: f64| Isometry3::translation(-0.05, -0.05, z);
        // Half a band into the table (the plane's and the pose's own error): nothing below.
        assert_eq!(under_table(&plate, &scene, 0.0, &at(-0.5 * band)), 0.0);
        // Its lower half more than a band below: rejected by the refined test, not by the
        // coarse one (whose margin is a voxel).
        let sunk = at(-band - 0.003);
        assert!(under_table(&plate, &scene, 0.0, &sunk) > 0.2);
        assert_eq!(under_table(&plate, &scene, 0.004, &sunk), 0.0);
    }

    /// The table's level next to a part: the median height of the table points around it,
    /// leaving out the part's own points within the table band (the lower millimetres of a part
    /// standing on the table) and everything beyond the band.
    #[test]
    fn table_level_next_to_the_part_leaves_the_part_out() {
        let scene = table_scene();
        let band = scene.plane_band;
        assert!(band >= 0.001, "{band}");
        let mut around = Vec::new();
        // The table next to the part 0.4 band below the fitted plane, a part (x > 0.05) with
        // points from 0.8 band up, and a point far above the band.
        for i in 0..30 {
            let x = i as f32 * 0.001;
            around.push(Point3f::new(x, 0.0, (-0.4 * band) as f32));
            around.push(Point3f::new(0.06 + x, 0.0, (0.8 * band) as f32));
            around.push(Point3f::new(0.06 + x, 0.01, (0.9 * band) as f32));
        }
        around.push(Point3f::new(0.0, 0.0, 0.05));
        let off_part = |p: &Point3f| p.x < 0.05;
        let level = local_table_level(&scene, &around, off_part).unwrap();
        assert!((level + 0.4 * band).abs() < 1e-6, "{level}");
        // With the part's points counted, its 60 points within the band outvote the table's 30.
        let biased = local_table_level(&scene, &around, |_| true).unwrap();
        assert!(biased > 0.5 * band, "{biased}");
        // Too few table points next to the part: no level.
        assert!(local_table_level(&scene, &around[..30], off_part).is_none());
    }
}
