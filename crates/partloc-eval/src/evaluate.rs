//! Matching estimates to targets and recall, as the reference `bop_eval.py` (BOP 2019 rules).
//!
//! - Targets: the dataset's targets file when present, else every ground-truth instance. Of a
//!   target `(scene, image, object)` only the instances with a visible fraction of at least
//!   `min_visib` count (all when there are no visibility statistics); a target whose instances
//!   are all below it is dropped.
//! - Per target, the `inst_count` estimates with the highest score are used (ties: earlier in
//!   the results file first); the others are ignored. A target without estimate counts as a
//!   failure for every recall.
//! - For each metric and threshold, the estimates (by decreasing score) are matched greedily to
//!   the unmatched instance with the lowest error below the threshold (strictly below).
//! - Recalls: ADD < 0.1 d, ADD-S < 0.1 d, `max(rot/a, trans/b) < 1` for (a deg, b mm) in
//!   (2, 2), (5, 5), (10, 10); AR_MSSD over 0.05 d .. 0.5 d and AR_MSPD over 5 .. 50 px scaled by
//!   width/640. The rotation error includes the symmetries, the translation error does not.
//! - Medians over the estimates assigned one per instance (by score, lowest ADD-S); median time
//!   over the images of the results file (first time given per image, negative = unknown).

use crate::EvalError;
use crate::metrics::{Intrinsics, ModelIndex, Pose, PoseErrors, pose_errors};
use crate::model::{EvalModel, MeshF64, ModelPoints};
use partloc_io::bop::{BopDataset, BopResult};
use rayon::prelude::*;
use serde::Serialize;
use std::collections::BTreeMap;

/// MSSD thresholds as fractions of the diameter.
fn mssd_thresholds() -> Vec<f64> {
    (1..=10).map(|i| 0.05 * i as f64).collect()
}

/// MSPD thresholds in pixels at 640 px width.
fn mspd_thresholds() -> Vec<f64> {
    (1..=10).map(|i| 5.0 * i as f64).collect()
}

/// Rotation (deg) / translation (mm) thresholds.
pub const RT_THRESHOLDS: [(f64, f64); 3] = [(2.0, 2.0), (5.0, 5.0), (10.0, 10.0)];

/// Options of [`evaluate`].
#[derive(Debug, Clone, PartialEq)]
pub struct EvalOptions {
    /// Model points (default: 2000 surface samples, seed 0, like `bop_eval.py`).
    pub points: ModelPoints,
    /// Minimum visible fraction of a ground-truth instance to be a target (0.1).
    pub min_visib: f64,
    /// Image width for the MSPD threshold scale; `None`: the first image's camera width
    /// (`bop_eval.py` uses `camera.json`, else 640).
    pub width: Option<u32>,
    /// Compute VSD (renders every estimate and ground truth, reads the depth images); adds
    /// AR_VSD and AR_BOP.
    pub vsd: bool,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions {
            points: ModelPoints::default(),
            min_visib: 0.1,
            width: None,
            vsd: false,
        }
    }
}

/// Errors of the estimate assigned to one ground-truth instance.
#[derive(Debug, Clone, Serialize)]
pub struct TargetRecord {
    /// Scene id.
    pub scene_id: u32,
    /// Image id.
    pub im_id: u32,
    /// Object id.
    pub obj_id: u32,
    /// Index of the instance in the image's ground truth.
    pub gt_idx: usize,
    /// Score of the estimate.
    pub score: f64,
    /// Errors.
    #[serde(flatten)]
    pub errors: PoseErrors,
    /// Object diameter, mm.
    pub diameter_mm: f64,
    /// Time given for the image, s.
    pub time_s: f64,
    /// VSD cost at tau = 0.2 (when VSD is computed).
    #[serde(rename = "vsd_tau0.2", skip_serializing_if = "Option::is_none")]
    pub vsd_tau02: Option<f64>,
}

/// Recall figures of a set of targets (one object or all).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Summary {
    /// Ground-truth instances to find.
    pub targets: usize,
    /// Instances that got an estimate.
    pub estimated: usize,
    /// Average recall of MSSD over its thresholds (`None` without targets).
    #[serde(rename = "AR_MSSD")]
    pub ar_mssd: Option<f64>,
    /// Average recall of MSPD.
    #[serde(rename = "AR_MSPD")]
    pub ar_mspd: Option<f64>,
    /// Average recall of VSD over tau and theta (when computed).
    #[serde(rename = "AR_VSD", skip_serializing_if = "Option::is_none")]
    pub ar_vsd: Option<f64>,
    /// Mean of AR_VSD, AR_MSSD and AR_MSPD (when VSD is computed).
    #[serde(rename = "AR_BOP", skip_serializing_if = "Option::is_none")]
    pub ar_bop: Option<f64>,
    /// Recall at ADD < 0.1 d.
    #[serde(rename = "recall_ADD_0.1d")]
    pub recall_add: Option<f64>,
    /// Recall at ADD-S < 0.1 d.
    #[serde(rename = "recall_ADDS_0.1d")]
    pub recall_adds: Option<f64>,
    /// Recall at 2 deg and 2 mm.
    #[serde(rename = "recall_2deg_2mm")]
    pub recall_2deg_2mm: Option<f64>,
    /// Recall at 5 deg and 5 mm.
    #[serde(rename = "recall_5deg_5mm")]
    pub recall_5deg_5mm: Option<f64>,
    /// Recall at 10 deg and 10 mm.
    #[serde(rename = "recall_10deg_10mm")]
    pub recall_10deg_10mm: Option<f64>,
    /// Recall per MSSD threshold (`"0.05d"` ...).
    #[serde(rename = "recall_MSSD_by_th")]
    pub recall_mssd_by_th: BTreeMap<String, f64>,
    /// Recall per MSPD threshold (`"5px"` ...).
    #[serde(rename = "recall_MSPD_by_th")]
    pub recall_mspd_by_th: BTreeMap<String, f64>,
    /// Median rotation error, degrees (over estimated instances).
    pub median_rot_deg: Option<f64>,
    /// Median translation error, mm.
    pub median_trans_mm: Option<f64>,
    /// Median ADD, mm.
    pub median_add_mm: Option<f64>,
    /// Median ADD-S, mm.
    pub median_adds_mm: Option<f64>,
    /// Median MSSD, mm.
    pub median_mssd_mm: Option<f64>,
    /// Median MSPD, px.
    pub median_mspd_px: Option<f64>,
}

/// The evaluation of one results list.
#[derive(Debug, Clone, Serialize)]
pub struct EvalReport {
    /// All targets.
    pub overall: Summary,
    /// Per object id.
    pub per_object: BTreeMap<u32, Summary>,
    /// Estimates in the results list (all, not only those used).
    pub n_estimates: usize,
    /// Median time per image over the images with a known time, s.
    pub median_time_per_image_s: Option<f64>,
    /// Images with a known time.
    pub n_images_timed: usize,
    /// Model points used.
    pub points: ModelPoints,
    /// One record per instance that got an estimate, in target order.
    pub per_target: Vec<TargetRecord>,
}

/// Match counts of one group of targets.
#[derive(Debug, Clone)]
struct Counts {
    targets: usize,
    mssd: Vec<usize>,
    mspd: Vec<usize>,
    add: usize,
    adds: usize,
    rt: [usize; 3],
    /// VSD matches per (tau, theta), `tau * 10 + theta`; empty without VSD.
    vsd: Vec<usize>,
    records: Vec<TargetRecord>,
}

impl Default for Counts {
    fn default() -> Self {
        Counts {
            targets: 0,
            mssd: vec![0; 10],
            mspd: vec![0; 10],
            add: 0,
            adds: 0,
            rt: [0; 3],
            vsd: Vec::new(),
            records: Vec::new(),
        }
    }
}

impl Counts {
    fn new() -> Self {
        Self::default()
    }

    fn add_group(&mut self, g: &GroupResult) {
        self.targets += g.targets;
        for k in 0..10 {
            self.mssd[k] += g.counts.mssd[k];
            self.mspd[k] += g.counts.mspd[k];
        }
        self.add += g.counts.add;
        self.adds += g.counts.adds;
        for k in 0..3 {
            self.rt[k] += g.counts.rt[k];
        }
        if !g.counts.vsd.is_empty() {
            self.vsd.resize(g.counts.vsd.len(), 0);
            for (a, b) in self.vsd.iter_mut().zip(&g.counts.vsd) {
                *a += b;
            }
        }
        self.records.extend(g.records.iter().cloned());
    }
}

/// `np.median`: mean of the two middle values for an even count.
pub fn median(values: &[f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

fn summarize(c: &Counts) -> Summary {
    let n = c.targets as f64;
    let recall = |k: usize| (c.targets > 0).then(|| k as f64 / n);
    let mean = |v: &[usize]| {
        (c.targets > 0).then(|| v.iter().map(|&k| k as f64 / n).sum::<f64>() / v.len() as f64)
    };
    let med = |f: fn(&PoseErrors) -> f64| {
        median(&c.records.iter().map(|r| f(&r.errors)).collect::<Vec<_>>())
    };
    let mut recall_mssd_by_th = BTreeMap::new();
    let mut recall_mspd_by_th = BTreeMap::new();
    if c.targets > 0 {
        for (t, k) in mssd_thresholds().iter().zip(&c.mssd) {
            recall_mssd_by_th.insert(format!("{t:.2}d"), *k as f64 / n);
        }
        for (t, k) in mspd_thresholds().iter().zip(&c.mspd) {
            recall_mspd_by_th.insert(format!("{t}px"), *k as f64 / n);
        }
    }
    let has = c.targets > 0;
    let ar_vsd = if c.vsd.is_empty() { None } else { mean(&c.vsd) };
    let ar_bop = match (ar_vsd, mean(&c.mssd), mean(&c.mspd)) {
        (Some(v), Some(s), Some(p)) => Some((v + s + p) / 3.0),
        _ => None,
    };
    let gate = |v: Option<f64>| if has { v } else { None };
    Summary {
        targets: c.targets,
        estimated: c.records.len(),
        ar_mssd: mean(&c.mssd),
        ar_mspd: mean(&c.mspd),
        ar_vsd,
        ar_bop,
        recall_add: recall(c.add),
        recall_adds: recall(c.adds),
        recall_2deg_2mm: recall(c.rt[0]),
        recall_5deg_5mm: recall(c.rt[1]),
        recall_10deg_10mm: recall(c.rt[2]),
        recall_mssd_by_th,
        recall_mspd_by_th,
        median_rot_deg: gate(med(|e| e.rot_deg)),
        median_trans_mm: gate(med(|e| e.trans_mm)),
        median_add_mm: gate(med(|e| e.add_mm)),
        median_adds_mm: gate(med(|e| e.adds_mm)),
        median_mssd_mm: gate(med(|e| e.mssd_mm)),
        median_mspd_px: gate(med(|e| e.mspd_px)),
    }
}

/// Greedy matching: estimates in order, each to the unmatched instance with the lowest error
/// strictly below `th` (first on ties). Returns the number of matched instances.
pub fn greedy_match(err: &[Vec<f64>], n_gt: usize, th: f64) -> usize {
    let mut used = vec![false; n_gt];
    let mut n = 0;
    for row in err {
        let mut best: Option<usize> = None;
        for j in 0..n_gt {
            if !used[j] && row[j] < th && best.is_none_or(|b| row[j] < row[b]) {
                best = Some(j);
            }
        }
        if let Some(b) = best {
            used[b] = true;
            n += 1;
        }
    }
    n
}

/// One target group `(scene, image, object)`.
struct Group {
    scene_id: u32,
    im_id: u32,
    obj_id: u32,
    /// Indices into the image's ground truth.
    gt_idx: Vec<usize>,
    inst_count: usize,
}

struct GroupResult {
    obj_id: u32,
    targets: usize,
    counts: Counts,
    records: Vec<TargetRecord>,
}

/// Loads the models of `obj_ids` from the dataset in double precision.
///
/// This is the only file access of the crate: `partloc_io`'s mesh reader keeps `f32`, which
/// is not enough to agree with the reference to 1e-6 (see [`crate::model`]).
pub fn load_models(
    dataset: &BopDataset,
    obj_ids: &[u32],
    points: ModelPoints,
) -> Result<BTreeMap<u32, EvalModel>, EvalError> {
    let mut out = BTreeMap::new();
    for &id in obj_ids {
        let info = dataset
            .model_info(id)
            .ok_or(EvalError::MissingModelInfo { obj_id: id })?;
        let path = dataset.model_path(id);
        let bytes = std::fs::read(&path).map_err(|source| EvalError::Io {
            path: path.clone(),
            source,
        })?;
        let mesh: MeshF64 =
            crate::model::parse_ply_f64(&bytes).map_err(|source| EvalError::Format {
                path: path.clone(),
                source,
            })?;
        out.insert(id, EvalModel::new(info, &mesh, points)?);
    }
    Ok(out)
}

/// The target groups of the dataset, in `(scene, image, object)` order.
fn target_groups(dataset: &BopDataset, min_visib: f64) -> Vec<Group> {
    let want: Option<BTreeMap<(u32, u32, u32), u32>> = dataset.targets.as_ref().map(|t| {
        t.iter()
            .map(|t| ((t.scene_id, t.im_id, t.obj_id), t.inst_count))
            .collect()
    });
    let mut groups: BTreeMap<(u32, u32, u32), Vec<usize>> = BTreeMap::new();
    for s in &dataset.scenes {
        for im in &s.images {
            for (gi, g) in im.gt.iter().enumerate() {
                let key = (s.scene_id, im.im_id, g.obj_id);
                if let Some(w) = &want
                    && !w.contains_key(&key)
                {
                    continue;
                }
                let vf = im.gt_info.get(gi).map_or(1.0, |i| i.visib_fract);
                if vf < min_visib {
                    continue;
                }
                groups.entry(key).or_default().push(gi);
            }
        }
    }
    groups
        .into_iter()
        .map(|((scene_id, im_id, obj_id), gt_idx)| {
            let inst_count = match &want {
                Some(w) => w.get(&(scene_id, im_id, obj_id)).copied().unwrap_or(0) as usize,
                None => gt_idx.len(),
            };
            Group {
                scene_id,
                im_id,
                obj_id,
                gt_idx,
                inst_count,
            }
        })
        .collect()
}

/// Evaluates `results` against the dataset's ground truth: reads the models (double
/// precision) and runs [`evaluate_with_models`].
pub fn evaluate(
    dataset: &BopDataset,
    results: &[BopResult],
    options: &EvalOptions,
) -> Result<EvalReport, EvalError> {
    let groups = target_groups(dataset, options.min_visib);
    let mut ids: Vec<u32> = groups.iter().map(|g| g.obj_id).collect();
    ids.sort_unstable();
    ids.dedup();
    let models = load_models(dataset, &ids, options.points)?;
    evaluate_with_models(dataset, &models, results, options)
}

/// Evaluates `results` with models already built (see [`load_models`]).
pub fn evaluate_with_models(
    dataset: &BopDataset,
    models: &BTreeMap<u32, EvalModel>,
    results: &[BopResult],
    options: &EvalOptions,
) -> Result<EvalReport, EvalError> {
    let groups = target_groups(dataset, options.min_visib);
    let width = options
        .width
        .or_else(|| {
            dataset
                .scenes
                .iter()
                .flat_map(|s| s.images.first())
                .map(|im| im.camera.width)
                .next()
        })
        .unwrap_or(640);
    let mut indices = BTreeMap::new();
    for (id, m) in models {
        indices.insert(*id, ModelIndex::new(m)?);
    }
    let mut by_key: BTreeMap<(u32, u32, u32), Vec<usize>> = BTreeMap::new();
    let mut times: BTreeMap<(u32, u32), f64> = BTreeMap::new();
    for (i, r) in results.iter().enumerate() {
        by_key
            .entry((r.scene_id, r.im_id, r.obj_id))
            .or_default()
            .push(i);
        times.entry((r.scene_id, r.im_id)).or_insert(r.time_s);
    }
    let mspd_scale = width as f64 / 640.0;
    let group_results: Vec<Result<GroupResult, EvalError>> = groups
        .par_iter()
        .map(|g| {
            let model = models
                .get(&g.obj_id)
                .ok_or(EvalError::MissingModelInfo { obj_id: g.obj_id })?;
            let index = &indices[&g.obj_id];
            let image = dataset
                .scene(g.scene_id)
                .and_then(|s| s.images.iter().find(|im| im.im_id == g.im_id))
                .ok_or(EvalError::MissingImage {
                    scene_id: g.scene_id,
                    im_id: g.im_id,
                })?;
            let k = Intrinsics {
                fx: image.camera.fx,
                fy: image.camera.fy,
                cx: image.camera.cx,
                cy: image.camera.cy,
            };
            let mut est: Vec<usize> = by_key
                .get(&(g.scene_id, g.im_id, g.obj_id))
                .cloned()
                .unwrap_or_default();
            // Highest score first, file order on ties (a stable sort keeps it).
            est.sort_by(|&a, &b| results[b].score.total_cmp(&results[a].score));
            est.truncate(g.inst_count);
            let gts: Vec<Pose> = g
                .gt_idx
                .iter()
                .map(|&i| Pose::from(&image.gt[i].camera_from_model))
                .collect();
            let errs: Vec<Vec<PoseErrors>> = est
                .iter()
                .map(|&e| {
                    let pe = Pose::from(&results[e].camera_from_model);
                    gts.iter()
                        .map(|pg| pose_errors(model, index, &k, &pe, pg))
                        .collect()
                })
                .collect();
            let ng = gts.len();
            // VSD costs [estimate][instance][tau].
            let vsd: Option<Vec<Vec<Vec<f64>>>> = if options.vsd {
                let depth = image.read_depth().map_err(EvalError::Read)?;
                let scale = image.depth_scale_mm;
                let test = |x: usize, y: usize| depth.get(x, y) as f64 * scale;
                let (w, h) = (image.camera.width as usize, image.camera.height as usize);
                let r_gt: Vec<_> = gts
                    .iter()
                    .map(|p| crate::vsd::render_depth(&model.mesh_mm, p, &k, w, h))
                    .collect();
                Some(
                    est.iter()
                        .map(|&e| {
                            let pe = Pose::from(&results[e].camera_from_model);
                            let r_e = crate::vsd::render_depth(&model.mesh_mm, &pe, &k, w, h);
                            r_gt.iter()
                                .map(|rg| {
                                    crate::vsd::vsd_costs(
                                        &test,
                                        &r_e,
                                        rg,
                                        &k,
                                        model.diameter_m * 1e3,
                                    )
                                })
                                .collect()
                        })
                        .collect(),
                )
            } else {
                None
            };
            let table = |f: &dyn Fn(&PoseErrors) -> f64| -> Vec<Vec<f64>> {
                errs.iter().map(|row| row.iter().map(f).collect()).collect()
            };
            let d_mm = model.diameter_m * 1e3;
            let mut c = Counts::new();
            let mssd = table(&|e| e.mssd_mm);
            for (k, th) in mssd_thresholds().iter().enumerate() {
                c.mssd[k] = greedy_match(&mssd, ng, th * d_mm);
            }
            let mspd = table(&|e| e.mspd_px);
            for (k, th) in mspd_thresholds().iter().enumerate() {
                c.mspd[k] = greedy_match(&mspd, ng, th * mspd_scale);
            }
            c.add = greedy_match(&table(&|e| e.add_mm), ng, 0.1 * d_mm);
            let adds = table(&|e| e.adds_mm);
            c.adds = greedy_match(&adds, ng, 0.1 * d_mm);
            for (k, (a, b)) in RT_THRESHOLDS.iter().enumerate() {
                let comb = table(&|e| (e.rot_deg / a).max(e.trans_mm / b));
                c.rt[k] = greedy_match(&comb, ng, 1.0);
            }
            if let Some(v) = &vsd {
                let thetas = crate::vsd::thetas();
                c.vsd = vec![0; crate::vsd::taus().len() * thetas.len()];
                for a in 0..crate::vsd::taus().len() {
                    let t: Vec<Vec<f64>> = v
                        .iter()
                        .map(|row| row.iter().map(|c| c[a]).collect())
                        .collect();
                    for (b, th) in thetas.iter().enumerate() {
                        c.vsd[a * thetas.len() + b] = greedy_match(&t, ng, *th);
                    }
                }
            }
            // One estimate per instance for the medians: by score, the lowest ADD-S.
            let mut used = vec![false; ng];
            let mut records = Vec::new();
            for (i, &e) in est.iter().enumerate() {
                let mut best: Option<usize> = None;
                for j in 0..ng {
                    if !used[j] && best.is_none_or(|b| adds[i][j] < adds[i][b]) {
                        best = Some(j);
                    }
                }
                let Some(j) = best else { break };
                used[j] = true;
                records.push(TargetRecord {
                    scene_id: g.scene_id,
                    im_id: g.im_id,
                    obj_id: g.obj_id,
                    gt_idx: g.gt_idx[j],
                    score: results[e].score,
                    errors: errs[i][j],
                    diameter_mm: d_mm,
                    time_s: results[e].time_s,
                    vsd_tau02: vsd.as_ref().map(|v| v[i][j][3]),
                });
            }
            Ok(GroupResult {
                obj_id: g.obj_id,
                targets: ng,
                counts: c,
                records,
            })
        })
        .collect();
    let mut overall = Counts::new();
    let mut per_obj: BTreeMap<u32, Counts> = BTreeMap::new();
    for g in group_results {
        let g = g?;
        overall.add_group(&g);
        per_obj.entry(g.obj_id).or_default().add_group(&g);
    }
    let timed: Vec<f64> = times.values().copied().filter(|&t| t >= 0.0).collect();
    Ok(EvalReport {
        overall: summarize(&overall),
        per_object: per_obj.iter().map(|(k, c)| (*k, summarize(c))).collect(),
        n_estimates: results.len(),
        median_time_per_image_s: median(&timed),
        n_images_timed: timed.len(),
        points: options.points,
        per_target: overall.records,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn greedy_match_takes_the_lowest_unmatched_error_below_threshold() {
        // Estimate 0 grabs instance 1 (its lowest); estimate 1 then gets instance 0.
        let err = vec![vec![0.5, 0.2], vec![0.3, 0.1]];
        assert_eq!(greedy_match(&err, 2, 1.0), 2);
        // With threshold 0.4, estimate 1's only candidate left is 0 (0.3 < 0.4).
        assert_eq!(greedy_match(&err, 2, 0.4), 2);
        assert_eq!(greedy_match(&err, 2, 0.25), 1);
        // Strictly below.
        assert_eq!(greedy_match(&[vec![1.0]], 1, 1.0), 0);
        assert_eq!(greedy_match(&[], 3, 1.0), 0);
    }

    #[test]
    fn median_like_numpy() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), Some(2.5));
        assert_eq!(median(&[]), None);
    }
}
