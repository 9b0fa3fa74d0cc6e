//! Point pair features: global alignment of a model to a scene by voting (Drost, Ulrich, Navab,
//! Ilic, "Model Globally, Match Locally: Efficient and Robust 3D Object Recognition", CVPR 2010),
//! with the neighbour-bin spreading of Hinterstoisser et al., "Going Further with Point Pair
//! Features", ECCV 2016.
//!
//! Why pairs and not local descriptors: a CAD model's local descriptors (FPFH) are computed on
//! the whole closed surface, while a sensor sees one side of the part; near every edge the two
//! neighbourhoods differ and descriptor matches fail. A point pair feature needs only two
//! surface points and their normals, which the sensor's view and the CAD surface share.
//!
//! For two oriented points `(m1, n1)`, `(m2, n2)` with `d = m2 - m1` the feature is
//! (Drost eq. 1)
//! `F(m1, m2) = (|d|, angle(n1, d), angle(n2, d), angle(n1, n2))`,
//! quantized by [`PpfConfig::distance_step`] and [`PpfConfig::angle_bins`]. The model's table maps
//! each quantized feature to the model pairs that have it, with the pair's angle `alpha_m`: the
//! rotation about the x axis that brings `m2` into the half plane `y > 0, z = 0` once `m1` is at
//! the origin and `n1` along +x. A scene pair `(s_r, s_i)` with the same feature votes for
//! the model reference point `m1` and the rotation `alpha = alpha_s - alpha_m`
//! (Drost eq. 2: `s_i = T_sg^-1 R_x(alpha) T_mg m_i`); the peak of a reference point's
//! accumulator is a pose. Poses of all reference points are clustered (Drost section 3.4) and the
//! clusters, ranked by their summed votes, are the hypotheses.

use crate::RegistrationError;
use partloc_core::knn::{NearestNeighbors, Neighbor};
use partloc_core::{Isometry3, Point3f, Vector3f};
use rayon::prelude::*;
use std::f32::consts::PI;

/// Parameters of the point pair voting.
#[derive(Debug, Clone, PartialEq)]
pub struct PpfConfig {
    /// Quantization of the pair distance (metres). Also the spacing the model and scene points
    /// should be sampled at (Drost: 0.05 of the model diameter).
    pub distance_step: f64,
    /// Bins over `[0, pi]` for each of the three feature angles (15: 12 degrees).
    pub angle_bins: usize,
    /// Bins over `[-pi, pi)` for the rotation about the normal (30: 12 degrees).
    pub rotation_bins: usize,
    /// Vote the nearer neighbouring bin of every feature dimension too (16 look-ups per scene
    /// pair instead of 1): noise near a bin border then still finds the model pair.
    pub spread_votes: bool,
    /// Pairs on one plane within this angle (radians) are not stored or voted: normals parallel
    /// and both perpendicular to the pair's offset. Such a pair says only "a plane", which
    /// every flat face of the part, of its neighbours and of a bin says too; on a boxy part they
    /// are most of the pairs and would cost most of the voting. `None` keeps them.
    pub coplanar_tolerance: Option<f64>,
    /// Feature bins holding more model pairs than this factor times the mean of the non-empty
    /// bins are dropped from the table (`None` keeps all). A feature that many pairs share says
    /// little about the pose (the right angles between the faces of a box-like part), while each
    /// look-up of it casts that many votes: the frequent bins are most of the voting time and
    /// little of its information, like stop words in a text index.
    pub max_bucket_factor: Option<f64>,
    /// Every `reference_stride`-th scene point (in the given order) is a reference point.
    pub reference_stride: usize,
    /// Peaks kept per reference point.
    pub peaks_per_reference: usize,
    /// Poses closer than this rotation (radians) and ...
    pub cluster_rotation: f64,
    /// ... this translation (metres) fall into one cluster.
    pub cluster_translation: f64,
    /// Clusters returned, best first.
    pub max_hypotheses: usize,
}

impl PpfConfig {
    /// The defaults of Drost et al. for a model of `diameter` metres: distance step 0.05 d,
    /// 12 degree angle bins, one reference point in five, clusters of 2 bins and 0.1 d.
    pub fn for_diameter(diameter: f64) -> PpfConfig {
        PpfConfig {
            distance_step: 0.05 * diameter,
            angle_bins: 15,
            rotation_bins: 30,
            spread_votes: true,
            coplanar_tolerance: Some(12f64.to_radians()),
            max_bucket_factor: Some(2.0),
            reference_stride: 5,
            peaks_per_reference: 3,
            cluster_rotation: 24f64.to_radians(),
            cluster_translation: 0.1 * diameter,
            max_hypotheses: 16,
        }
    }

    fn validate(&self) -> Result<(), RegistrationError> {
        let bad = |field: &'static str, value: f64, reason: &'static str| {
            Err(RegistrationError::InvalidConfig {
                field,
                value: value.to_string(),
                reason,
            })
        };
        if !(self.distance_step.is_finite() && self.distance_step > 0.0) {
            return bad("distance_step", self.distance_step, "must be > 0");
        }
        if !(2..=255).contains(&self.angle_bins) {
            return bad("angle_bins", self.angle_bins as f64, "must be in 2..=255");
        }
        if !(2..=1024).contains(&self.rotation_bins) {
            return bad(
                "rotation_bins",
                self.rotation_bins as f64,
                "must be in 2..=1024",
            );
        }
        if self.reference_stride == 0 {
            return bad("reference_stride", 0.0, "must be >= 1");
        }
        if self.peaks_per_reference == 0 {
            return bad("peaks_per_reference", 0.0, "must be >= 1");
        }
        if let Some(f) = self.max_bucket_factor
            && !(f.is_finite() && f > 0.0)
        {
            return bad("max_bucket_factor", f, "must be > 0");
        }
        if !(self.cluster_rotation >= 0.0 && self.cluster_translation >= 0.0) {
            return bad("cluster_rotation", self.cluster_rotation, "must be >= 0");
        }
        Ok(())
    }
}

/// One global hypothesis: a pose and its support.
#[derive(Debug, Clone, PartialEq)]
pub struct PpfHypothesis {
    /// Pose of the model in the scene frame.
    pub target_from_source: Isometry3,
    /// Summed votes of the poses in its cluster.
    pub votes: u32,
    /// Number of reference-point poses in its cluster.
    pub members: usize,
}

/// A model's pair table, built once.
#[derive(Debug, Clone)]
pub struct PpfModel {
    config: PpfConfig,
    points: Vec<Point3f>,
    normals: Vec<Vector3f>,
    /// Largest pair distance stored (the model's diameter), metres.
    max_distance: f32,
    distance_bins: usize,
    /// `offsets[k]..offsets[k + 1]` are the entries of quantized feature `k`.
    offsets: Vec<u32>,
    /// (model reference index, alpha_m) per pair, grouped by feature.
    entries: Vec<(u32, f32)>,
    /// `entries` packed for voting: the reference index in the high 16 bits, alpha_m in
    /// [`alpha_fixed`] units in the low 16 (see [`pack_votes`]).
    votes: Vec<u32>,
}

/// Most model points a table holds (the voting packs a reference index into 16 bits).
const MAX_MODEL_POINTS: usize = 20_000;

/// An angle in [-pi, pi] as a fixed-point fraction of the full turn, `(a + pi) / 2 pi` in units
/// of 2^-16 (pi maps to 0 like -pi: the same angle). The voting subtracts two of them modulo
/// 2^16, which is the wrap of Drost's `alpha = alpha_s - alpha_m` into one turn without branches;
/// a unit is 9.6e-5 rad, three orders of magnitude under a rotation bin.
fn alpha_fixed(a: f32) -> u32 {
    const UNITS_PER_RADIAN: f32 = 65536.0 / (2.0 * PI);
    (((a + PI) * UNITS_PER_RADIAN) as i64).rem_euclid(65536) as u32
}

/// The voting's form of the entries: `index << 16 | alpha_fixed(alpha_m)` (indices are under
/// [`MAX_MODEL_POINTS`]).
fn pack_votes(entries: &[(u32, f32)]) -> Vec<u32> {
    entries
        .iter()
        .map(|&(m, alpha_m)| (m << 16) | alpha_fixed(alpha_m))
        .collect()
}

/// The stored parts of a [`PpfModel`], for saving a prepared table and loading it back
/// exactly ([`PpfModel::to_parts`], [`PpfModel::from_parts`]).
#[derive(Debug, Clone, PartialEq)]
pub struct PpfParts {
    /// The configuration the table was built with.
    pub config: PpfConfig,
    /// Model points (metres).
    pub points: Vec<Point3f>,
    /// Their unit normals.
    pub normals: Vec<Vector3f>,
    /// Largest pair distance (metres).
    pub max_distance: f32,
    /// Number of distance bins: `floor(max_distance / distance_step) + 1`.
    pub distance_bins: usize,
    /// `offsets[k]..offsets[k + 1]` index the entries of quantized feature `k`;
    /// `distance_bins * angle_bins^3 + 1` values, non-decreasing, from 0 to `entries.len()`.
    pub offsets: Vec<u32>,
    /// (model reference index, alpha_m) per stored pair, grouped by feature.
    pub entries: Vec<(u32, f32)>,
}

/// The rotation (and translation) that moves `p` to the origin and `n` onto +x.
fn to_reference_frame(p: &Point3f, n: &Vector3f) -> (nalgebra::Rotation3<f32>, Vector3f) {
    let x = Vector3f::x();
    let rot = nalgebra::Rotation3::rotation_between(n, &x).unwrap_or_else(|| {
        // n is (anti)parallel to x: a half turn about y maps -x onto x.
        if n.x >= 0.0 {
            nalgebra::Rotation3::identity()
        } else {
            nalgebra::Rotation3::from_axis_angle(&Vector3f::y_axis(), PI)
        }
    });
    let t = -(rot * p.coords);
    (rot, t)
}

/// Angle of `q` about the x axis, from +y towards +z.
fn alpha_of(q: &Vector3f) -> f32 {
    q.z.atan2(q.y)
}

fn angle(a: &Vector3f, b: &Vector3f) -> f32 {
    // atan2 of |a x b| and a . b: accurate near 0 and pi, unlike acos.
    a.cross(b).norm().atan2(a.dot(b))
}

/// The four feature values (distance and three angles) of an oriented pair.
/// `None` for coincident points and, with `coplanar_tolerance`, for pairs on one plane.
fn feature(
    p1: &Point3f,
    n1: &Vector3f,
    p2: &Point3f,
    n2: &Vector3f,
    coplanar_tolerance: Option<f32>,
) -> Option<[f32; 4]> {
    let d = p2 - p1;
    let len = d.norm();
    if len <= 0.0 || !len.is_finite() {
        return None;
    }
    let f = [len, angle(n1, &d), angle(n2, &d), angle(n1, n2)];
    if let Some(tol) = coplanar_tolerance {
        let right = PI / 2.0;
        if f[3] < tol && (f[1] - right).abs() < tol && (f[2] - right).abs() < tol {
            return None;
        }
    }
    Some(f)
}

impl PpfModel {
    /// Builds the table of every ordered pair of the model's oriented points (sampled at about
    /// `config.distance_step`; unit normals, pointing out of the part).
    pub fn new(
        points: &[Point3f],
        normals: &[Vector3f],
        config: &PpfConfig,
    ) -> Result<PpfModel, RegistrationError> {
        config.validate()?;
        if points.len() < 2 {
            return Err(RegistrationError::Empty("points"));
        }
        if normals.len() != points.len() {
            return Err(RegistrationError::LengthMismatch {
                what: "normals",
                got: normals.len(),
                expected: points.len(),
            });
        }
        if points.len() > MAX_MODEL_POINTS {
            return Err(RegistrationError::InvalidConfig {
                field: "points",
                value: points.len().to_string(),
                reason: "more than 20000 model points: sample the model at distance_step first",
            });
        }
        let mut max_d2 = 0.0f32;
        for (i, a) in points.iter().enumerate() {
            for b in &points[i + 1..] {
                max_d2 = max_d2.max((b - a).norm_squared());
            }
        }
        let max_distance = max_d2.sqrt();
        let step = config.distance_step as f32;
        let distance_bins = (max_distance / step).floor() as usize + 1;
        let mut model = PpfModel {
            config: config.clone(),
            points: points.to_vec(),
            normals: normals.to_vec(),
            max_distance,
            distance_bins,
            offsets: Vec::new(),
            entries: Vec::new(),
            votes: Vec::new(),
        };
        let keys = model.key_count();
        let coplanar = config.coplanar_tolerance.map(|t| t as f32);
        // Pairs of each reference point, computed in parallel, concatenated in reference order.
        let per_ref: Vec<Vec<(u32, u32, f32)>> = (0..points.len())
            .into_par_iter()
            .map(|i| {
                let (rot, t) = to_reference_frame(&points[i], &normals[i]);
                let mut out = Vec::with_capacity(points.len());
                for j in 0..points.len() {
                    if j == i {
                        continue;
                    }
                    let Some(f) =
                        feature(&points[i], &normals[i], &points[j], &normals[j], coplanar)
                    else {
                        continue;
                    };
                    let Some(key) = model.key(&model.bins(&f)) else {
                        continue;
                    };
                    let q = rot * points[j].coords + t;
                    out.push((key, i as u32, alpha_of(&q)));
                }
                out
            })
            .collect();
        // Counting sort by key: stable, so entries of a key stay in reference order.
        let mut counts = vec![0u32; keys + 1];
        for e in per_ref.iter().flatten() {
            counts[e.0 as usize + 1] += 1;
        }
        if let Some(factor) = config.max_bucket_factor {
            let total: u64 = counts.iter().map(|&c| c as u64).sum();
            let occupied = counts.iter().filter(|&&c| c > 0).count().max(1);
            let cap = (factor * total as f64 / occupied as f64).ceil() as usize;
            for c in counts.iter_mut() {
                if *c as usize > cap {
                    *c = 0;
                }
            }
        }
        let kept: Vec<bool> = counts[1..].iter().map(|&c| c > 0).collect();
        for k in 0..keys {
            counts[k + 1] += counts[k];
        }
        let mut fill = counts.clone();
        let mut entries = vec![(0u32, 0f32); counts[keys] as usize];
        for &(key, i, a) in per_ref.iter().flatten() {
            if !kept[key as usize] {
                continue;
            }
            let slot = &mut fill[key as usize];
            entries[*slot as usize] = (i, a);
            *slot += 1;
        }
        model.offsets = counts;
        model.votes = pack_votes(&entries);
        model.entries = entries;
        Ok(model)
    }

    /// Number of model points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True without points (never, once built).
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Number of stored pairs.
    pub fn pair_count(&self) -> usize {
        self.entries.len()
    }

    /// Mean number of model pairs a scene pair's look-up meets, `sum(c^2) / sum(c)` over the
    /// feature bins: the cost of one look-up, and a measure of how little a pair says.
    pub fn mean_bucket_seen(&self) -> f64 {
        let mut sum = 0u64;
        let mut sum2 = 0u64;
        for w in self.offsets.windows(2) {
            let c = (w[1] - w[0]) as u64;
            sum += c;
            sum2 += c * c;
        }
        if sum == 0 {
            0.0
        } else {
            sum2 as f64 / sum as f64
        }
    }

    /// The configuration the table was built with.
    pub fn config(&self) -> &PpfConfig {
        &self.config
    }

    /// A copy of everything the table holds, for saving it.
    pub fn to_parts(&self) -> PpfParts {
        PpfParts {
            config: self.config.clone(),
            points: self.points.clone(),
            normals: self.normals.clone(),
            max_distance: self.max_distance,
            distance_bins: self.distance_bins,
            offsets: self.offsets.clone(),
            entries: self.entries.clone(),
        }
    }

    /// A table from saved parts, checked for consistency (nothing is recomputed, so a table
    /// from [`PpfModel::to_parts`] matches bit for bit like the original): a valid config,
    /// finite points and normals of equal length, `distance_bins` as [`PpfModel::new`] derives
    /// it from `max_distance`, one offset per feature key plus one, non-decreasing from 0 to
    /// `entries.len()`, and every entry's reference index a model point with a finite angle.
    pub fn from_parts(parts: PpfParts) -> Result<PpfModel, RegistrationError> {
        let bad = |field: &'static str, value: String, reason: &'static str| {
            Err(RegistrationError::InvalidConfig {
                field,
                value,
                reason,
            })
        };
        parts.config.validate()?;
        if parts.points.len() < 2 {
            return Err(RegistrationError::Empty("points"));
        }
        if parts.normals.len() != parts.points.len() {
            return Err(RegistrationError::LengthMismatch {
                what: "normals",
                got: parts.normals.len(),
                expected: parts.points.len(),
            });
        }
        if parts.points.len() > MAX_MODEL_POINTS {
            return bad(
                "points",
                parts.points.len().to_string(),
                "more than 20000 model points",
            );
        }
        if let Some(i) = parts
            .points
            .iter()
            .position(|p| !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()))
        {
            return bad("points", i.to_string(), "point is not finite");
        }
        if let Some(i) = parts
            .normals
            .iter()
            .position(|n| !(n.x.is_finite() && n.y.is_finite() && n.z.is_finite()))
        {
            return bad("normals", i.to_string(), "normal is not finite");
        }
        if !(parts.max_distance.is_finite() && parts.max_distance >= 0.0) {
            return bad(
                "max_distance",
                parts.max_distance.to_string(),
                "must be finite and >= 0",
            );
        }
        // Saturating float-to-int cast, checked increment: no overflow from absurd values.
        let expected_bins = ((parts.max_distance / parts.config.distance_step as f32).floor()
            as usize)
            .checked_add(1);
        if Some(parts.distance_bins) != expected_bins {
            return bad(
                "distance_bins",
                parts.distance_bins.to_string(),
                "must be floor(max_distance / distance_step) + 1",
            );
        }
        let keys = parts
            .distance_bins
            .checked_mul(parts.config.angle_bins.pow(3))
            .filter(|&k| k < u32::MAX as usize);
        let Some(keys) = keys else {
            return bad(
                "distance_bins",
                parts.distance_bins.to_string(),
                "too many feature keys",
            );
        };
        if parts.offsets.len() != keys + 1 {
            return Err(RegistrationError::LengthMismatch {
                what: "offsets",
                got: parts.offsets.len(),
                expected: keys + 1,
            });
        }
        if parts.offsets[0] != 0 {
            return bad("offsets", parts.offsets[0].to_string(), "must start at 0");
        }
        if parts.offsets.windows(2).any(|w| w[1] < w[0]) {
            return bad("offsets", String::new(), "must be non-decreasing");
        }
        if parts.offsets[keys] as usize != parts.entries.len() {
            return Err(RegistrationError::LengthMismatch {
                what: "entries",
                got: parts.entries.len(),
                expected: parts.offsets[keys] as usize,
            });
        }
        if let Some(k) = parts
            .entries
            .iter()
            .position(|&(i, a)| i as usize >= parts.points.len() || !a.is_finite())
        {
            return bad(
                "entries",
                k.to_string(),
                "reference index out of range or angle not finite",
            );
        }
        Ok(PpfModel {
            config: parts.config,
            points: parts.points,
            normals: parts.normals,
            max_distance: parts.max_distance,
            distance_bins: parts.distance_bins,
            offsets: parts.offsets,
            votes: pack_votes(&parts.entries),
            entries: parts.entries,
        })
    }

    fn key_count(&self) -> usize {
        self.distance_bins * self.config.angle_bins.pow(3)
    }

    /// Continuous bin coordinates of a feature.
    fn bins(&self, f: &[f32; 4]) -> [f32; 4] {
        let a = self.config.angle_bins as f32 / PI;
        [
            f[0] / self.config.distance_step as f32,
            f[1] * a,
            f[2] * a,
            f[3] * a,
        ]
    }

    fn key_of(&self, b: [usize; 4]) -> Option<u32> {
        let na = self.config.angle_bins;
        if b[0] >= self.distance_bins || b[1] >= na || b[2] >= na || b[3] >= na {
            return None;
        }
        Some((((b[0] * na + b[1]) * na + b[2]) * na + b[3]) as u32)
    }

    fn key(&self, b: &[f32; 4]) -> Option<u32> {
        let na = self.config.angle_bins;
        let clamp_angle = |v: f32| (v.max(0.0) as usize).min(na - 1);
        self.key_of([
            b[0].max(0.0) as usize,
            clamp_angle(b[1]),
            clamp_angle(b[2]),
            clamp_angle(b[3]),
        ])
    }

    /// The keys a scene pair looks up: its own bin, and with spreading the nearer neighbour in
    /// every dimension (all 16 combinations). Written into `out`.
    fn lookup_keys(&self, b: &[f32; 4], out: &mut Vec<u32>) {
        out.clear();
        let na = self.config.angle_bins;
        let limits = [self.distance_bins, na, na, na];
        let mut own = [0usize; 4];
        let mut other = [None; 4];
        for k in 0..4 {
            let v = b[k].max(0.0);
            let i = (v as usize).min(limits[k] - 1);
            own[k] = i;
            if self.config.spread_votes {
                let frac = v - i as f32;
                other[k] = if frac >= 0.5 {
                    (i + 1 < limits[k]).then_some(i + 1)
                } else {
                    i.checked_sub(1)
                };
            }
        }
        for mask in 0..16u32 {
            let mut bin = own;
            let mut ok = true;
            for k in 0..4 {
                if mask & (1 << k) != 0 {
                    match other[k] {
                        Some(o) => bin[k] = o,
                        None => {
                            ok = false;
                            break;
                        }
                    }
                }
            }
            if ok && let Some(key) = self.key_of(bin) {
                out.push(key);
            }
        }
    }
}

/// One reference point's peak: model point, rotation bin, votes.
#[derive(Debug, Clone, Copy)]
struct Peak {
    scene_ref: usize,
    model_ref: usize,
    rotation_bin: usize,
    votes: u32,
}

/// Votes with every reference scene point and returns the clustered pose hypotheses, best
/// first (most votes; ties by the reference order).
///
/// `scene_points` and `scene_normals` (unit, any orientation consistent with the model's: both
/// towards the outside of the surface) should be sampled at about the model's
/// `distance_step`; `scene_index` indexes `scene_points`. `references` lists the scene points
/// used as references, as given; `None` takes every `reference_stride`-th point.
pub fn ppf_match<N: NearestNeighbors>(
    model: &PpfModel,
    scene_points: &[Point3f],
    scene_normals: &[Vector3f],
    scene_index: &N,
    references: Option<&[usize]>,
) -> Result<Vec<PpfHypothesis>, RegistrationError> {
    let n = model.config.max_hypotheses;
    ppf_match_top(
        model,
        scene_points,
        scene_normals,
        scene_index,
        references,
        n,
    )
}

/// [`ppf_match`] returning up to `max_hypotheses` pose clusters instead of the configured
/// number (a scene seen in few points, whose right pose may collect fewer votes than a few
/// wrong ones, is worth verifying deeper).
pub fn ppf_match_top<N: NearestNeighbors>(
    model: &PpfModel,
    scene_points: &[Point3f],
    scene_normals: &[Vector3f],
    scene_index: &N,
    references: Option<&[usize]>,
    max_hypotheses: usize,
) -> Result<Vec<PpfHypothesis>, RegistrationError> {
    let config = &model.config;
    if scene_normals.len() != scene_points.len() {
        return Err(RegistrationError::LengthMismatch {
            what: "scene_normals",
            got: scene_normals.len(),
            expected: scene_points.len(),
        });
    }
    if scene_index.len() != scene_points.len() {
        return Err(RegistrationError::IndexMismatch {
            index: scene_index.len(),
            points: scene_points.len(),
        });
    }
    if scene_points.is_empty() {
        return Err(RegistrationError::Empty("scene_points"));
    }
    let all: Vec<usize>;
    let refs: Vec<usize> = match references {
        Some(r) => r.to_vec(),
        None => {
            all = (0..scene_points.len())
                .step_by(config.reference_stride)
                .collect();
            all
        }
    };
    let coplanar = config.coplanar_tolerance.map(|t| t as f32);
    let n_rot = config.rotation_bins;
    let n_rot_u = n_rot as u32;
    let peaks: Vec<Vec<Peak>> = refs
        .par_iter()
        .map_init(
            || {
                (
                    vec![0u32; model.len() * n_rot],
                    Vec::<Neighbor>::new(),
                    Vec::<u32>::new(),
                    vec![0u32; model.len() * n_rot],
                    0usize,
                )
            },
            |(acc, neighbours, keys, touched, n_touched), &r| {
                // Only the cells voted for are non-zero: reset those (the accumulator is
                // model points x rotation bins, mostly untouched by one reference).
                for &cell in &touched[..*n_touched] {
                    acc[cell as usize] = 0;
                }
                *n_touched = 0;
                let sr = &scene_points[r];
                let nr = &scene_normals[r];
                if !(sr.coords.iter().all(|v| v.is_finite()) && nr.iter().all(|v| v.is_finite())) {
                    return Vec::new();
                }
                let (rot, t) = to_reference_frame(sr, nr);
                scene_index.within_radius(sr, model.max_distance, neighbours);
                for nb in neighbours.iter() {
                    let i = nb.index;
                    if i == r {
                        continue;
                    }
                    let Some(f) = feature(sr, nr, &scene_points[i], &scene_normals[i], coplanar)
                    else {
                        continue;
                    };
                    let q = rot * scene_points[i].coords + t;
                    // alpha = alpha_s - alpha_m wrapped into [-pi, pi), binned from -pi: in
                    // fixed point, (alpha_s + pi) - (alpha_m + pi) + pi modulo a turn.
                    let alpha_s = alpha_fixed(alpha_of(&q)) + 32768;
                    model.lookup_keys(&model.bins(&f), keys);
                    for &key in keys.iter() {
                        let lo = model.offsets[key as usize] as usize;
                        let hi = model.offsets[key as usize + 1] as usize;
                        for &packed in &model.votes[lo..hi] {
                            let turn = alpha_s.wrapping_sub(packed & 0xFFFF) & 0xFFFF;
                            let bin = (turn * n_rot_u) >> 16;
                            let cell = ((packed >> 16) * n_rot_u + bin) as usize;
                            // A cell's first vote appends it to `touched` without a branch
                            // (whether a cell is new is unpredictable: 20-25 % of the voting's
                            // time went to that branch): the slot after the list is always
                            // written, and kept only for a new cell. `touched` has a slot per
                            // cell, and each cell enters it once.
                            let before = acc[cell];
                            touched[*n_touched] = cell as u32;
                            *n_touched += usize::from(before == 0);
                            acc[cell] = before + 1;
                        }
                    }
                }
                top_peaks(acc, &touched[..*n_touched], config.peaks_per_reference)
                    .into_iter()
                    .map(|(cell, votes)| Peak {
                        scene_ref: r,
                        model_ref: cell / n_rot,
                        rotation_bin: cell % n_rot,
                        votes,
                    })
                    .collect()
            },
        )
        .collect();
    let mut poses: Vec<(Isometry3, u32)> = peaks
        .iter()
        .flatten()
        .map(|p| (pose_of_peak(model, scene_points, scene_normals, p), p.votes))
        .collect();
    // Most votes first; the sort is stable, so ties keep the reference order.
    poses.sort_by_key(|p| std::cmp::Reverse(p.1));
    Ok(cluster_poses(&poses, config, max_hypotheses))
}

/// The `k` cells with the most votes (ties: lowest cell first), zero cells excluded. `touched`
/// lists every non-zero cell of `acc` once, in any order.
fn top_peaks(acc: &[u32], touched: &[u32], k: usize) -> Vec<(usize, u32)> {
    let mut best: Vec<(usize, u32)> = Vec::with_capacity(k + 1);
    if k == 0 {
        return best;
    }
    // Ranked by (votes descending, cell ascending), so the visiting order does not matter.
    let before = |a: (usize, u32), b: (usize, u32)| a.1 > b.1 || (a.1 == b.1 && a.0 < b.0);
    for &cell in touched {
        let c = (cell as usize, acc[cell as usize]);
        if c.1 == 0 || (best.len() == k && !before(c, best[k - 1])) {
            continue;
        }
        let pos = best
            .iter()
            .position(|&b| before(c, b))
            .unwrap_or(best.len());
        best.insert(pos, c);
        best.truncate(k);
    }
    best
}

/// [`top_peaks`] by a scan of every cell: the reference for its tests.
#[cfg(test)]
fn top_peaks_dense(acc: &[u32], k: usize) -> Vec<(usize, u32)> {
    let mut best: Vec<(usize, u32)> = Vec::with_capacity(k + 1);
    for (cell, &v) in acc.iter().enumerate() {
        if v == 0 || (best.len() == k && v <= best[k - 1].1) {
            continue;
        }
        let pos = best.iter().position(|b| v > b.1).unwrap_or(best.len());
        best.insert(pos, (cell, v));
        best.truncate(k);
    }
    best
}

/// `scene_from_model = T_sg^-1 R_x(alpha) T_mg` (Drost eq. 2), alpha at the bin centre.
fn pose_of_peak(
    model: &PpfModel,
    scene_points: &[Point3f],
    scene_normals: &[Vector3f],
    p: &Peak,
) -> Isometry3 {
    let to_f64 = |(r, t): (nalgebra::Rotation3<f32>, Vector3f)| {
        Isometry3::from_parts(
            nalgebra::Translation3::from(t.cast::<f64>()),
            nalgebra::UnitQuaternion::from_rotation_matrix(&r.cast::<f64>()),
        )
    };
    let g_from_model = to_f64(to_reference_frame(
        &model.points[p.model_ref],
        &model.normals[p.model_ref],
    ));
    let g_from_scene = to_f64(to_reference_frame(
        &scene_points[p.scene_ref],
        &scene_normals[p.scene_ref],
    ));
    let n_rot = model.config.rotation_bins as f64;
    let alpha =
        -std::f64::consts::PI + (p.rotation_bin as f64 + 0.5) * std::f64::consts::TAU / n_rot;
    let rx = Isometry3::rotation(nalgebra::Vector3::x() * alpha);
    g_from_scene.inverse() * rx * g_from_model
}

/// Greedy clustering of poses sorted by votes (Drost section 3.4): a pose joins the first
/// cluster whose seed (its best-voted pose) is within the rotation and translation thresholds.
/// A cluster is scored by its members' summed votes and posed by their vote-weighted mean
/// (translations averaged; unit quaternions, signed towards the seed's, summed and normalized),
/// which smooths the quantization of any single peak.
fn cluster_poses(
    poses: &[(Isometry3, u32)],
    config: &PpfConfig,
    max_hypotheses: usize,
) -> Vec<PpfHypothesis> {
    struct Acc {
        seed: Isometry3,
        votes: u32,
        members: usize,
        t: nalgebra::Vector3<f64>,
        q: nalgebra::Vector4<f64>,
    }
    let mut clusters: Vec<Acc> = Vec::new();
    for (pose, votes) in poses {
        let w = *votes as f64;
        let hit = clusters.iter_mut().find(|c| {
            let (dr, dt) = partloc_core::transform::pose_error(pose, &c.seed);
            dr <= config.cluster_rotation && dt <= config.cluster_translation
        });
        match hit {
            Some(c) => {
                let mut q = pose.rotation.coords;
                if q.dot(&c.seed.rotation.coords) < 0.0 {
                    q = -q;
                }
                c.votes += votes;
                c.members += 1;
                c.t += pose.translation.vector * w;
                c.q += q * w;
            }
            None => clusters.push(Acc {
                seed: *pose,
                votes: *votes,
                members: 1,
                t: pose.translation.vector * w,
                q: pose.rotation.coords * w,
            }),
        }
    }
    let mut out: Vec<PpfHypothesis> = clusters
        .into_iter()
        .map(|c| {
            let w = c.votes.max(1) as f64;
            let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::from(c.q));
            let rotation = if q.coords.iter().all(|v| v.is_finite()) {
                q
            } else {
                c.seed.rotation
            };
            PpfHypothesis {
                target_from_source: Isometry3::from_parts(
                    nalgebra::Translation3::from(c.t / w),
                    rotation,
                ),
                votes: c.votes,
                members: c.members,
            }
        })
        .collect();
    // Stable: equal votes keep the order of their seeds.
    out.sort_by_key(|h| std::cmp::Reverse(h.votes));
    out.truncate(max_hypotheses);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use partloc_core::knn::BruteForce;
    use rand::{RngExt, SeedableRng};

    proptest::proptest! {
        /// The sparse peak search (touched cells, any order) equals the scan of every cell,
        /// ties (few distinct vote counts) included.
        #[test]
        fn top_peaks_over_touched_cells_equals_the_dense_scan(
            votes in proptest::collection::vec(proptest::prop_oneof![
                3 => proptest::strategy::Just(0u32), 2 => 1u32..4, 1 => 0u32..50
            ], 1..400),
            k in 1usize..8,
            rotate in 0usize..400,
        ) {
            let mut touched: Vec<u32> =
                (0..votes.len() as u32).filter(|&c| votes[c as usize] > 0).collect();
            let r = rotate % touched.len().max(1);
            touched.rotate_left(r);
            touched.reverse();
            proptest::prop_assert_eq!(top_peaks(&votes, &touched, k), top_peaks_dense(&votes, k));
        }

        /// The fixed-point rotation bin of the voting equals Drost's float one, `alpha_s -
        /// alpha_m` wrapped into [-pi, pi) and binned from -pi, except within a few fixed-point
        /// units (2^-16 turn each) of a bin edge, where the two roundings may fall apart.
        #[test]
        fn fixed_point_rotation_bin_equals_the_float_bin_away_from_edges(
            alpha_s in -PI..=PI,
            alpha_m in -PI..=PI,
            n_rot in 2u32..=1024,
        ) {
            let mut a = alpha_s - alpha_m;
            if a < -PI {
                a += 2.0 * PI;
            } else if a >= PI {
                a -= 2.0 * PI;
            }
            let exact = (a as f64 + std::f64::consts::PI) * n_rot as f64 / std::f64::consts::TAU;
            let float_bin = (exact as u32).min(n_rot - 1);
            let turn = (alpha_fixed(alpha_s) + 32768).wrapping_sub(alpha_fixed(alpha_m)) & 0xFFFF;
            let fixed_bin = (turn * n_rot) >> 16;
            proptest::prop_assert!(fixed_bin < n_rot);
            // Distance to the nearest bin edge, in fixed-point units of the turn.
            let frac = exact - exact.floor();
            let edge_units = frac.min(1.0 - frac) * 65536.0 / n_rot as f64;
            if edge_units > 4.0 {
                proptest::prop_assert_eq!(fixed_bin, float_bin);
            }
        }
    }

    #[test]
    fn alpha_fixed_maps_the_turn_onto_sixteen_bits() {
        assert_eq!(alpha_fixed(-PI), 0);
        assert_eq!(alpha_fixed(PI), 0, "pi is -pi");
        assert_eq!(alpha_fixed(0.0), 32768);
        assert_eq!(alpha_fixed(PI / 2.0), 49152);
        assert!(alpha_fixed(PI - 1e-4) > 65530);
        let packed = pack_votes(&[(19_999, 0.0), (3, -PI)]);
        assert_eq!(packed, vec![(19_999 << 16) | 32768, 3 << 16]);
    }

    /// Oriented points on the surface of a box of half sizes `h`, about `step` apart.
    fn box_surface(h: [f32; 3], step: f32) -> (Vec<Point3f>, Vec<Vector3f>) {
        let mut pts = Vec::new();
        let mut nrm = Vec::new();
        for axis in 0..3 {
            for sign in [-1.0f32, 1.0] {
                let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
                let nu = (2.0 * h[u] / step).round() as i32;
                let nv = (2.0 * h[v] / step).round() as i32;
                for i in 0..=nu {
                    for j in 0..=nv {
                        let mut p = [0.0f32; 3];
                        p[axis] = sign * h[axis];
                        p[u] = -h[u] + 2.0 * h[u] * i as f32 / nu as f32;
                        p[v] = -h[v] + 2.0 * h[v] * j as f32 / nv as f32;
                        let mut n = [0.0f32; 3];
                        n[axis] = sign;
                        pts.push(Point3f::new(p[0], p[1], p[2]));
                        nrm.push(Vector3f::new(n[0], n[1], n[2]));
                    }
                }
            }
        }
        (pts, nrm)
    }

    /// An L-shaped part (no symmetry): a box and a second box on one end of it.
    fn l_part(step: f32) -> (Vec<Point3f>, Vec<Vector3f>) {
        let (mut p, mut n) = box_surface([0.04, 0.015, 0.01], step);
        let (p2, n2) = box_surface([0.01, 0.015, 0.02], step);
        for (a, b) in p2.into_iter().zip(n2) {
            let q = Point3f::new(a.x + 0.03, a.y, a.z + 0.03);
            // Drop the faces that would be inside the first box.
            if q.z > 0.0105 || q.x > 0.0405 {
                p.push(q);
                n.push(b);
            }
        }
        (p, n)
    }

    #[test]
    fn recovers_a_known_pose_from_the_full_surface() {
        let step = 0.005f32;
        let (mp, mn) = l_part(step);
        let config = PpfConfig::for_diameter(0.1);
        let model = PpfModel::new(&mp, &mn, &config).unwrap();
        assert!(model.pair_count() > mp.len());
        let truth = Isometry3::new(
            nalgebra::Vector3::new(0.1, -0.2, 0.6),
            nalgebra::Vector3::new(0.7, -1.1, 0.4),
        );
        let t = truth.cast::<f32>();
        let sp: Vec<Point3f> = mp.iter().map(|p| t * p).collect();
        let sn: Vec<Vector3f> = mn.iter().map(|n| t * n).collect();
        let index = BruteForce::new(&sp);
        let hyps = ppf_match(&model, &sp, &sn, &index, None).unwrap();
        let (dr, dt) = partloc_core::transform::pose_error(&hyps[0].target_from_source, &truth);
        // Quantization: half a rotation bin (6 deg) plus the normal's alignment, and about a
        // distance step of lever arm.
        assert!(
            dr < 10f64.to_radians(),
            "rotation error {} deg",
            dr.to_degrees()
        );
        assert!(dt < 0.01, "translation error {dt} m");
    }

    #[test]
    fn recovers_a_pose_from_one_noisy_side() {
        // Only the points facing a camera at the origin, with noise: the situation of a scan.
        let step = 0.005f32;
        let (mp, mn) = l_part(step);
        let config = PpfConfig::for_diameter(0.1);
        let model = PpfModel::new(&mp, &mn, &config).unwrap();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        let mut ok = 0;
        let trials = 20;
        for _ in 0..trials {
            let axis = nalgebra::Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            let truth = Isometry3::new(
                nalgebra::Vector3::new(0.0, 0.0, 0.5),
                axis.normalize() * rng.random_range(0.0..3.0),
            );
            let t = truth.cast::<f32>();
            let mut sp = Vec::new();
            let mut sn = Vec::new();
            for (p, n) in mp.iter().zip(&mn) {
                let q = t * p;
                let m = t * n;
                if m.dot(&(-q.coords)) > 0.1 {
                    let noise = Vector3f::new(
                        rng.random_range(-0.0005..0.0005),
                        rng.random_range(-0.0005..0.0005),
                        rng.random_range(-0.0005..0.0005),
                    );
                    sp.push(q + noise);
                    sn.push(m);
                }
            }
            let index = BruteForce::new(&sp);
            let hyps = ppf_match(&model, &sp, &sn, &index, None).unwrap();
            // The right pose among the first few hypotheses: the verification picks it.
            if hyps.iter().take(5).any(|h| {
                let (dr, dt) = partloc_core::transform::pose_error(&h.target_from_source, &truth);
                dr < 12f64.to_radians() && dt < 0.01
            }) {
                ok += 1;
            }
        }
        assert!(ok >= 18, "{ok} of {trials} found");
    }

    #[test]
    fn same_hypotheses_on_one_and_two_threads() {
        let (mp, mn) = l_part(0.005);
        let config = PpfConfig::for_diameter(0.1);
        let model = PpfModel::new(&mp, &mn, &config).unwrap();
        let truth = Isometry3::new(
            nalgebra::Vector3::new(0.0, 0.0, 0.5),
            nalgebra::Vector3::new(0.3, 0.2, -0.9),
        );
        let t = truth.cast::<f32>();
        let sp: Vec<Point3f> = mp.iter().map(|p| t * p).collect();
        let sn: Vec<Vector3f> = mn.iter().map(|n| t * n).collect();
        let index = BruteForce::new(&sp);
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| ppf_match(&model, &sp, &sn, &index, None).unwrap())
        };
        assert_eq!(run(1), run(2));
    }

    #[test]
    fn alpha_convention_maps_the_pair() {
        // The pose of a peak maps the model pair onto the scene pair it was voted from.
        let mp = [
            Point3f::new(0.0, 0.0, 0.0),
            Point3f::new(0.02, 0.01, -0.005),
        ];
        let mn = [Vector3f::new(0.0, 0.0, 1.0), Vector3f::new(0.6, 0.0, 0.8)];
        let truth = Isometry3::new(
            nalgebra::Vector3::new(0.3, 0.1, 0.2),
            nalgebra::Vector3::new(-0.4, 0.9, 0.1),
        );
        let t = truth.cast::<f32>();
        let sp = [t * mp[0], t * mp[1]];
        let sn = [t * mn[0], t * mn[1]];
        let (rm, tm) = to_reference_frame(&mp[0], &mn[0]);
        let (rs, ts) = to_reference_frame(&sp[0], &sn[0]);
        let alpha =
            (alpha_of(&(rs * sp[1].coords + ts)) - alpha_of(&(rm * mp[1].coords + tm))) as f64;
        let g = |(r, t): (nalgebra::Rotation3<f32>, Vector3f)| {
            Isometry3::from_parts(
                nalgebra::Translation3::from(t.cast::<f64>()),
                nalgebra::UnitQuaternion::from_rotation_matrix(&r.cast::<f64>()),
            )
        };
        let pose = g((rs, ts)).inverse()
            * Isometry3::rotation(nalgebra::Vector3::x() * alpha)
            * g((rm, tm));
        for k in 0..2 {
            let p = pose * mp[k].cast::<f64>();
            assert!((p - sp[k].cast::<f64>()).norm() < 1e-6);
        }
    }

    #[test]
    fn rejects_bad_input() {
        let (mp, mn) = l_part(0.005);
        let mut config = PpfConfig::for_diameter(0.1);
        assert!(PpfModel::new(&mp, &mn[1..], &config).is_err());
        assert!(PpfModel::new(&mp[..1], &mn[..1], &config).is_err());
        config.distance_step = 0.0;
        assert!(PpfModel::new(&mp, &mn, &config).is_err());
        let config = PpfConfig::for_diameter(0.1);
        let model = PpfModel::new(&mp, &mn, &config).unwrap();
        let index = BruteForce::new(&mp);
        assert!(ppf_match(&model, &mp, &mn[1..], &index, None).is_err());
        assert!(ppf_match(&model, &mp[1..], &mn[1..], &index, None).is_err());
    }

    #[test]
    fn parts_round_trip_matches_bit_for_bit() {
        let (mp, mn) = l_part(0.005);
        let config = PpfConfig::for_diameter(0.1);
        let model = PpfModel::new(&mp, &mn, &config).unwrap();
        let parts = model.to_parts();
        let back = PpfModel::from_parts(parts.clone()).unwrap();
        assert_eq!(back.to_parts(), parts);
        let pose = Isometry3::from_parts(
            nalgebra::Translation3::new(0.3, -0.1, 0.7),
            nalgebra::UnitQuaternion::from_euler_angles(0.4, -0.2, 1.1),
        );
        let sp: Vec<Point3f> = mp
            .iter()
            .map(|p| (pose * p.cast::<f64>()).cast::<f32>())
            .collect();
        let sn: Vec<Vector3f> = mn
            .iter()
            .map(|n| (pose * n.cast::<f64>()).cast::<f32>())
            .collect();
        let index = BruteForce::new(&sp);
        let a = ppf_match(&model, &sp, &sn, &index, None).unwrap();
        let b = ppf_match(&back, &sp, &sn, &index, None).unwrap();
        assert!(!a.is_empty());
        assert_eq!(a, b);
    }

    #[test]
    fn inconsistent_parts_are_rejected() {
        let (mp, mn) = l_part(0.005);
        let model = PpfModel::new(&mp, &mn, &PpfConfig::for_diameter(0.1)).unwrap();
        let good = model.to_parts();
        let n = good.points.len() as u32;
        type Corruption = Box<dyn Fn(&mut PpfParts)>;
        let corruptions: Vec<(&str, Corruption)> = vec![
            ("short normals", Box::new(|p| _ = p.normals.pop())),
            ("nan point", Box::new(|p| p.points[3].y = f32::NAN)),
            ("inf normal", Box::new(|p| p.normals[0].z = f32::INFINITY)),
            ("bins", Box::new(|p| p.distance_bins += 1)),
            ("max distance", Box::new(|p| p.max_distance = f32::NAN)),
            ("offsets length", Box::new(|p| _ = p.offsets.pop())),
            ("offsets start", Box::new(|p| p.offsets[0] = 1)),
            (
                "offsets order",
                Box::new(|p| {
                    let k = p.offsets.iter().position(|&o| o > 0).unwrap();
                    p.offsets[k - 1] = p.offsets[k] + 1;
                }),
            ),
            ("entries length", Box::new(|p| _ = p.entries.pop())),
            ("entry index", Box::new(move |p| p.entries[5].0 = n)),
            ("entry angle", Box::new(|p| p.entries[2].1 = f32::NAN)),
            ("config", Box::new(|p| p.config.angle_bins = 1)),
            ("one point", Box::new(|p| p.points.truncate(1))),
        ];
        for (what, corrupt) in corruptions {
            let mut parts = good.clone();
            corrupt(&mut parts);
            assert!(PpfModel::from_parts(parts).is_err(), "{what} accepted");
        }
        assert!(PpfModel::from_parts(good).is_ok());
    }
}
