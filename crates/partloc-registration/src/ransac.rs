//! Global registration by RANSAC on feature correspondences (Fischler & Bolles 1981), with the
//! cheap pre-checks of Open3D's `registration_ransac_based_on_feature_matching` (Zhou, Park &
//! Koltun, "Fast Global Registration", 2016, §3 uses the same edge-length test).
//!
//! Per hypothesis: draw `ransac_n` distinct correspondences; reject early by the edge-length
//! check (the sample must be congruent: `|s_a - s_b|` and `|t_a - t_b|` agree within the ratio);
//! fit `T` by Kabsch; reject unless every sampled pair lands within `max_correspondence_distance`
//! (and their normals agree, if asked); then count the correspondences `(i, j)` with
//! `|T s_i - t_j| <= d`. This count over the correspondence set is the cheap score that ranks
//! hypotheses; only the few best are refitted on their inliers and scored against the whole
//! target cloud (fitness and RMSE, as [`crate::evaluate_registration`]).
//!
//! Parallel and deterministic: hypotheses are drawn from a seeded Pcg64 in fixed-size batches
//! BEFORE being evaluated in parallel, the best is chosen by (inliers desc, RMSE asc, draw index
//! asc), and the stopping rule only sees whole batches. The number of draws needed for
//! `confidence` p is `k = log(1 - p) / log(1 - w^n)` (Hartley & Zisserman, *Multiple View
//! Geometry*, 2nd ed., eq. 4.18) with `w` the inlier ratio of the correspondence set under the
//! best hypothesis so far.

use crate::error::{RegistrationError, check_len, check_positive};
use crate::features::{Correspondence, FeatureMatchConfig, match_features};
use crate::kabsch::rigid_from_weighted_pairs;
use crate::score::score_sums;
use nalgebra::Vector3;
use partloc_core::knn::NearestNeighbors;
use partloc_core::{Isometry3, Point3f, Vector3f};
use rand::{RngExt, SeedableRng};
use rayon::prelude::*;

/// Hypotheses drawn and evaluated per parallel batch (fixed: it decides which draws are made
/// before the stopping rule is checked, so it must not depend on the thread count).
const BATCH: usize = 512;
/// Hypotheses, ranked by inlier correspondences, that are refitted and scored on the full clouds.
const CANDIDATES: usize = 5;
/// Refit rounds on the inlier set (each recomputes the inliers with the refitted pose).
const REFIT_ROUNDS: usize = 2;

/// RANSAC settings. Defaults follow Open3D's tutorial pipeline for clouds downsampled to a
/// voxel of ~5 mm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RansacConfig {
    /// Inlier threshold in metres, for the correspondence count, the distance check and the
    /// final fitness. Default 0.0075 m (1.5 voxels of 5 mm, as Open3D's tutorial).
    pub max_correspondence_distance: f64,
    /// Correspondences per hypothesis, >= 3. Default 3 (fewest draws; 4 rejects more
    /// degenerate samples at the price of `1/w` times more draws).
    pub ransac_n: usize,
    /// Used by [`ransac_on_features`] only: keep mutual nearest descriptors (falling back to
    /// all matches when fewer than `3 * ransac_n` survive, as Open3D). Default true.
    pub mutual_filter: bool,
    /// Edge-length check ratio in `(0, 1]`, `None` to skip. Default `Some(0.9)`.
    pub edge_length_ratio: Option<f64>,
    /// Reject a hypothesis unless each sampled pair is within `max_correspondence_distance`
    /// after the fit. Default true.
    pub distance_check: bool,
    /// Reject a hypothesis unless each sampled pair's normals agree within this angle (radians)
    /// after the fit; needs both normal sets. Default `None`.
    pub normal_angle: Option<f64>,
    /// Cap on the number of drawn hypotheses. Default 100 000 (Open3D).
    pub max_iterations: usize,
    /// Probability that an all-inlier sample was drawn when stopping early. Default 0.999.
    pub confidence: f64,
    /// Seed of the Pcg64 sample generator. Default 0.
    pub seed: u64,
}

impl Default for RansacConfig {
    fn default() -> Self {
        RansacConfig {
            max_correspondence_distance: 0.0075,
            ransac_n: 3,
            mutual_filter: true,
            edge_length_ratio: Some(0.9),
            distance_check: true,
            normal_angle: None,
            max_iterations: 100_000,
            confidence: 0.999,
            seed: 0,
        }
    }
}

impl RansacConfig {
    /// Checks that every field is in range.
    pub fn validate(&self) -> Result<(), RegistrationError> {
        check_positive(
            "max_correspondence_distance",
            self.max_correspondence_distance,
        )?;
        let invalid = |field, value: String, reason| {
            Err(RegistrationError::InvalidConfig {
                field,
                value,
                reason,
            })
        };
        if self.ransac_n < 3 {
            return invalid("ransac_n", self.ransac_n.to_string(), "must be >= 3");
        }
        if let Some(r) = self.edge_length_ratio
            && !(r > 0.0 && r <= 1.0)
        {
            return invalid("edge_length_ratio", r.to_string(), "must be in (0, 1]");
        }
        if let Some(a) = self.normal_angle
            && !(a.is_finite() && a >= 0.0)
        {
            return invalid(
                "normal_angle",
                a.to_string(),
                "must be a finite angle >= 0 (rad)",
            );
        }
        if !(self.confidence > 0.0 && self.confidence < 1.0) {
            return invalid(
                "confidence",
                self.confidence.to_string(),
                "must be in (0, 1)",
            );
        }
        Ok(())
    }
}

/// Outcome of RANSAC. When no hypothesis passed the checks, the pose is the identity and every
/// score is 0: check `fitness` (or `num_inliers`) before trusting the pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RansacResult {
    /// The best pose, refitted on its inlier correspondences.
    pub target_from_source: Isometry3,
    /// Fitness of that pose over the whole source cloud (see
    /// [`crate::RegistrationScore::fitness`]).
    pub fitness: f64,
    /// Inlier RMSE of that pose over the whole source cloud, metres.
    pub inlier_rmse: f64,
    /// Correspondences `(i, j)` of the input set with `|T s_i - t_j| <= d` at that pose.
    pub num_inliers: usize,
    /// Hypotheses drawn (including those the checks rejected).
    pub iterations: usize,
}

/// A surviving hypothesis with its cheap score.
#[derive(Debug, Clone, Copy)]
struct Hypothesis {
    target_from_source: Isometry3,
    inliers: usize,
    sum_dist2: f64,
    draw: usize,
}

impl Hypothesis {
    /// Ranking: more inliers, then smaller mean squared distance, then earlier draw.
    fn better_than(&self, other: &Hypothesis) -> bool {
        let (a, b) = (self.inliers, other.inliers);
        if a != b {
            return a > b;
        }
        // Compare sum_a / a with sum_b / b without dividing (a == b here).
        if self.sum_dist2 != other.sum_dist2 {
            return self.sum_dist2 < other.sum_dist2;
        }
        self.draw < other.draw
    }
}

/// Correspondences resolved to f64 coordinates (non-finite pairs dropped).
struct Pairs {
    src: Vec<Vector3<f64>>,
    dst: Vec<Vector3<f64>>,
    src_normal: Option<Vec<Vector3<f64>>>,
    dst_normal: Option<Vec<Vector3<f64>>>,
}

struct Evaluator<'a> {
    pairs: &'a Pairs,
    config: &'a RansacConfig,
    max_d2: f64,
    cos_normal: Option<f64>,
}

impl Evaluator<'_> {
    fn edge_lengths_agree(&self, sample: &[usize]) -> bool {
        let Some(ratio) = self.config.edge_length_ratio else {
            return true;
        };
        for a in 0..sample.len() {
            for b in a + 1..sample.len() {
                let (i, j) = (sample[a], sample[b]);
                let ds = (self.pairs.src[i] - self.pairs.src[j]).norm();
                let dt = (self.pairs.dst[i] - self.pairs.dst[j]).norm();
                if ds < ratio * dt || dt < ratio * ds {
                    return false;
                }
            }
        }
        true
    }

    fn fit(&self, members: impl Iterator<Item = usize> + Clone) -> Option<Isometry3> {
        rigid_from_weighted_pairs(members.map(|i| (self.pairs.src[i], self.pairs.dst[i], 1.0)))
    }

    /// Squared residual of pair `i` under `t`.
    #[inline]
    fn residual2(&self, t: &Isometry3, i: usize) -> f64 {
        (t.rotation * self.pairs.src[i] + t.translation.vector - self.pairs.dst[i]).norm_squared()
    }

    fn sample_passes_after_fit(&self, t: &Isometry3, sample: &[usize]) -> bool {
        if self.config.distance_check && sample.iter().any(|&i| self.residual2(t, i) > self.max_d2)
        {
            return false;
        }
        if let (Some(cos), Some(ns), Some(nt)) = (
            self.cos_normal,
            &self.pairs.src_normal,
            &self.pairs.dst_normal,
        ) {
            return sample
                .iter()
                .all(|&i| (t.rotation * ns[i]).dot(&nt[i]) >= cos);
        }
        true
    }

    /// Inlier count and sum of squared residuals over all pairs; `None` as soon as the count can
    /// no longer reach `at_least` (a bound fixed for the whole batch, so this stays
    /// deterministic).
    fn count_inliers(&self, t: &Isometry3, at_least: usize) -> Option<(usize, f64)> {
        let m = self.pairs.src.len();
        let mut inliers = 0;
        let mut sum = 0.0;
        for i in 0..m {
            let r2 = self.residual2(t, i);
            if r2 <= self.max_d2 {
                inliers += 1;
                sum += r2;
            } else if inliers + (m - i - 1) < at_least {
                return None;
            }
        }
        Some((inliers, sum))
    }

    fn evaluate(&self, sample: &[usize], draw: usize, at_least: usize) -> Option<Hypothesis> {
        if !self.edge_lengths_agree(sample) {
            return None;
        }
        let t = self.fit(sample.iter().copied())?;
        if !self.sample_passes_after_fit(&t, sample) {
            return None;
        }
        let (inliers, sum_dist2) = self.count_inliers(&t, at_least)?;
        Some(Hypothesis {
            target_from_source: t,
            inliers,
            sum_dist2,
            draw,
        })
    }

    /// Refit on the inliers of `t` (a few rounds), keeping the last pose that had >= 3 inliers.
    fn refit(&self, mut t: Isometry3) -> Isometry3 {
        for _ in 0..REFIT_ROUNDS {
            let inliers =
                (0..self.pairs.src.len()).filter(|&i| self.residual2(&t, i) <= self.max_d2);
            match self.fit(inliers) {
                Some(next) => t = next,
                None => break,
            }
        }
        t
    }
}

/// Draws `n` distinct positions in `0..m` (rejection of repeats; `m >= n`).
fn draw_sample(rng: &mut rand_pcg::Pcg64, m: usize, n: usize, out: &mut Vec<usize>) {
    out.clear();
    while out.len() < n {
        let k = rng.random_range(0..m);
        if !out.contains(&k) {
            out.push(k);
        }
    }
}

/// Hypotheses needed for `confidence` with inlier ratio `w` and sample size `n` (eq. 4.18).
fn needed_iterations(confidence: f64, w: f64, n: usize) -> f64 {
    let wn = w.powi(n as i32);
    if wn <= 0.0 {
        return f64::INFINITY;
    }
    if wn >= 1.0 {
        return 0.0;
    }
    (1.0 - confidence).ln() / (1.0 - wn).ln()
}

/// RANSAC over given correspondences (see the module doc). `target_index` must be built over
/// `target_points`; normals are needed only for `normal_angle`.
pub fn ransac_feature_matching<N: NearestNeighbors>(
    source_points: &[Point3f],
    target_points: &[Point3f],
    source_normals: Option<&[Vector3f]>,
    target_normals: Option<&[Vector3f]>,
    correspondences: &[Correspondence],
    target_index: &N,
    config: &RansacConfig,
) -> Result<RansacResult, RegistrationError> {
    config.validate()?;
    if source_points.is_empty() {
        return Err(RegistrationError::Empty("source_points"));
    }
    if target_index.len() != target_points.len() {
        return Err(RegistrationError::IndexMismatch {
            index: target_index.len(),
            points: target_points.len(),
        });
    }
    if let Some(n) = source_normals {
        check_len("source_normals", n.len(), source_points.len())?;
    }
    if let Some(n) = target_normals {
        check_len("target_normals", n.len(), target_points.len())?;
    }
    let normals = match (config.normal_angle, source_normals, target_normals) {
        (None, _, _) => None,
        (Some(_), Some(s), Some(t)) => Some((s, t)),
        (Some(_), None, _) => {
            return Err(RegistrationError::MissingNormals {
                method: "RANSAC normal_angle check",
                what: "source_normals",
            });
        }
        (Some(_), _, None) => {
            return Err(RegistrationError::MissingNormals {
                method: "RANSAC normal_angle check",
                what: "target_normals",
            });
        }
    };

    // Resolve the correspondences once.
    let finite = |p: &Point3f| p.x.is_finite() && p.y.is_finite() && p.z.is_finite();
    let mut pairs = Pairs {
        src: Vec::with_capacity(correspondences.len()),
        dst: Vec::with_capacity(correspondences.len()),
        src_normal: normals.map(|_| Vec::with_capacity(correspondences.len())),
        dst_normal: normals.map(|_| Vec::with_capacity(correspondences.len())),
    };
    for (position, c) in correspondences.iter().enumerate() {
        if c.source >= source_points.len() || c.target >= target_points.len() {
            return Err(RegistrationError::CorrespondenceOutOfRange {
                position,
                source_index: c.source,
                target_index: c.target,
                num_source: source_points.len(),
                num_target: target_points.len(),
            });
        }
        let (s, t) = (&source_points[c.source], &target_points[c.target]);
        if !finite(s) || !finite(t) {
            continue;
        }
        pairs.src.push(s.coords.cast::<f64>());
        pairs.dst.push(t.coords.cast::<f64>());
        if let (Some((ns, nt)), Some(vs), Some(vt)) = (
            normals,
            pairs.src_normal.as_mut(),
            pairs.dst_normal.as_mut(),
        ) {
            vs.push(ns[c.source].cast::<f64>());
            vt.push(nt[c.target].cast::<f64>());
        }
    }
    let m = pairs.src.len();
    if m < config.ransac_n {
        return Err(RegistrationError::TooFew {
            what: "finite correspondences",
            got: m,
            needed: config.ransac_n,
        });
    }

    let d = config.max_correspondence_distance;
    let evaluator = Evaluator {
        pairs: &pairs,
        config,
        max_d2: d * d,
        cos_normal: config.normal_angle.map(f64::cos),
    };
    let n = config.ransac_n;
    let mut rng = rand_pcg::Pcg64::seed_from_u64(config.seed);
    // Best hypotheses so far, best first, at most CANDIDATES.
    let mut ranked: Vec<Hypothesis> = Vec::with_capacity(CANDIDATES + BATCH);
    let mut drawn = 0usize;
    let mut bound = config.max_iterations as f64;
    let mut samples = Vec::with_capacity(BATCH * n);
    let mut one = Vec::with_capacity(n);
    while (drawn as f64) < bound.min(config.max_iterations as f64) {
        let batch = BATCH.min(config.max_iterations - drawn);
        samples.clear();
        for _ in 0..batch {
            draw_sample(&mut rng, m, n, &mut one);
            samples.extend_from_slice(&one);
        }
        // A hypothesis that cannot enter the candidate list is abandoned early.
        let at_least = if ranked.len() == CANDIDATES {
            ranked[CANDIDATES - 1].inliers
        } else {
            0
        };
        let first_draw = drawn;
        let results: Vec<Option<Hypothesis>> = samples
            .par_chunks(n)
            .enumerate()
            .map(|(k, sample)| evaluator.evaluate(sample, first_draw + k, at_least))
            .collect();
        drawn += batch;
        for h in results.into_iter().flatten() {
            let pos = ranked.partition_point(|r| r.better_than(&h));
            if pos < CANDIDATES {
                ranked.insert(pos, h);
                ranked.truncate(CANDIDATES);
            }
        }
        if let Some(best) = ranked.first() {
            bound = needed_iterations(config.confidence, best.inliers as f64 / m as f64, n);
        }
    }

    // Refit the candidates and score them on the full clouds.
    let mut best: Option<(RansacResult, usize)> = None;
    for (rank, h) in ranked.iter().enumerate() {
        let t = evaluator.refit(h.target_from_source);
        let s = score_sums(source_points, target_index, &t, d).score();
        let num_inliers = (0..m)
            .filter(|&i| evaluator.residual2(&t, i) <= evaluator.max_d2)
            .count();
        let result = RansacResult {
            target_from_source: t,
            fitness: s.fitness,
            inlier_rmse: s.inlier_rmse,
            num_inliers,
            iterations: drawn,
        };
        let better = match &best {
            None => true,
            Some((b, _)) => {
                result.fitness > b.fitness
                    || (result.fitness == b.fitness && result.inlier_rmse < b.inlier_rmse)
            }
        };
        if better {
            best = Some((result, rank));
        }
    }
    Ok(best.map(|(r, _)| r).unwrap_or(RansacResult {
        target_from_source: Isometry3::identity(),
        fitness: 0.0,
        inlier_rmse: 0.0,
        num_inliers: 0,
        iterations: drawn,
    }))
}

/// Open3D's `registration_ransac_based_on_feature_matching`: nearest-descriptor correspondences
/// (mutually filtered when `config.mutual_filter`, falling back to all matches when fewer than
/// `3 * ransac_n` survive), then [`ransac_feature_matching`].
pub fn ransac_on_features<N: NearestNeighbors, const D: usize>(
    source_points: &[Point3f],
    target_points: &[Point3f],
    source_normals: Option<&[Vector3f]>,
    target_normals: Option<&[Vector3f]>,
    source_features: &[[f32; D]],
    target_features: &[[f32; D]],
    target_index: &N,
    config: &RansacConfig,
) -> Result<RansacResult, RegistrationError> {
    check_len(
        "source_features",
        source_features.len(),
        source_points.len(),
    )?;
    check_len(
        "target_features",
        target_features.len(),
        target_points.len(),
    )?;
    let mut correspondences = match_features(
        source_features,
        target_features,
        &FeatureMatchConfig {
            top_k: 1,
            mutual_filter: config.mutual_filter,
        },
    )?;
    if config.mutual_filter && correspondences.len() < 3 * config.ransac_n {
        correspondences = match_features(
            source_features,
            target_features,
            &FeatureMatchConfig::default(),
        )?;
    }
    ransac_feature_matching(
        source_points,
        target_points,
        source_normals,
        target_normals,
        &correspondences,
        target_index,
        config,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iteration_bound() {
        // w = 0.5, n = 3: 1 - 0.125 per draw; 0.999 needs ln(0.001)/ln(0.875) = 51.7 draws.
        assert!((needed_iterations(0.999, 0.5, 3) - 51.73).abs() < 0.01);
        assert_eq!(needed_iterations(0.999, 0.0, 3), f64::INFINITY);
        assert_eq!(needed_iterations(0.999, 1.0, 3), 0.0);
    }

    #[test]
    fn samples_are_distinct() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(1);
        let mut s = Vec::new();
        for _ in 0..1000 {
            draw_sample(&mut rng, 4, 4, &mut s);
            let mut t = s.clone();
            t.sort_unstable();
            t.dedup();
            assert_eq!(t.len(), 4);
        }
    }

    #[test]
    fn config_validation() {
        assert!(RansacConfig::default().validate().is_ok());
        let bad = [
            RansacConfig {
                ransac_n: 2,
                ..Default::default()
            },
            RansacConfig {
                edge_length_ratio: Some(1.5),
                ..Default::default()
            },
            RansacConfig {
                confidence: 1.0,
                ..Default::default()
            },
            RansacConfig {
                max_correspondence_distance: 0.0,
                ..Default::default()
            },
        ];
        for b in bad {
            assert!(b.validate().is_err(), "{b:?}");
        }
    }
}
