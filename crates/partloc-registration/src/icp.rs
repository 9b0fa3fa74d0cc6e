//! Iterative Closest Point: point-to-point and point-to-plane over ONE Gauss–Newton optimizer.
//!
//! Each iteration (Besl & McKay 1992; Chen & Medioni 1992):
//! 1. transform every source point with the current `target_from_source` `T`: `q_i = T s_i`;
//! 2. match `q_i` to its nearest target point `t_j`, keep the pair when `|q_i - t_j| <= d_max`;
//! 3. linearise the chosen residual term `r_i(xi)` at `xi = 0` for the left perturbation
//!    `T <- exp(xi) T` (see [`crate::se3`]), weight it by the robust kernel (IRLS) and accumulate
//!    the normal equations `H = sum w_i J_i^T J_i`, `g = sum w_i J_i^T r_i`;
//! 4. solve `H xi = -g` and update `T <- exp(xi) T`.
//!
//! The residual terms differ only in step 3, behind [`ResidualTerm`]; the accumulation runs over
//! fixed-size chunks in parallel and is combined in order, so results are bit-identical on any
//! thread count.

use crate::error::{RegistrationError, check_len, check_non_negative, check_positive};
use crate::reduce::chunked_reduce;
use crate::score::{RegistrationScore, ScoreSums, inlier_neighbor, transform_point};
use crate::se3::{exp_se3, skew};
use nalgebra::{Matrix3, Matrix6, SMatrix, SVector, UnitQuaternion, Vector3, Vector6};
use partloc_core::knn::NearestNeighbors;
use partloc_core::{Isometry3, Point3f, PointCloud, Vector3f};

/// Which residual ICP minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IcpMethod {
    /// `r = T s - t` (3 rows; Besl & McKay 1992). Needs no normals; converges slowly on smooth
    /// surfaces because points slide along them.
    PointToPoint,
    /// `r = n_t . (T s - t)` (1 row; Chen & Medioni 1992, linearised as in Low 2004). Needs
    /// target normals; converges in few iterations on surfaces.
    PointToPlane,
    /// Plane-to-plane Generalized ICP (Segal, Haehnel & Thrun 2009, §III-B): `r = T s - t`
    /// weighted by `(C_t + R C_s R^T)^-1`, where each point's covariance is a flat disc across
    /// its normal (`eps` along it, 1 across). Needs source AND target normals; the most
    /// accurate when both clouds are noisy samples of a surface.
    GeneralizedIcp,
    /// `r = (R n_s) . (T s - t)` with the SOURCE normal `n_s` carried by the pose (the model's
    /// planes instead of the scan's). Needs source normals; suits an exact source (a CAD mesh,
    /// whose normals are exact up to its edges) against a noisy target whose normals are poor
    /// at edges and depth discontinuities.
    PointToSourcePlane,
    /// `r = (R n_s + n_t) . (T s - t)`: Rusinkiewicz's symmetric objective (2019, "A symmetric
    /// objective function for ICP", eq. 6, linearised here without the half-rotation), exact
    /// for pairs on a common circle rather than a common plane. Needs both normals.
    Symmetric,
}

/// Robust kernel, applied as iteratively reweighted least squares: each correspondence gets the
/// weight `w(|r|)` evaluated at the current residual (Zhang 1997, "Parameter estimation
/// techniques", §5). `k` is the kernel scale in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RobustKernel {
    /// Plain least squares, `w = 1`.
    None,
    /// `w = 1` for `|r| <= k`, else `k / |r|`: outliers pull linearly instead of quadratically.
    Huber(f64),
    /// Tukey's biweight, `w = (1 - (r/k)^2)^2` for `|r| <= k`, else 0: outliers beyond `k` are
    /// ignored.
    Tukey(f64),
    /// `w = 1 / (1 + (r/k)^2)`: a smooth down-weighting that never reaches 0.
    Cauchy(f64),
}

impl RobustKernel {
    /// IRLS weight of a residual with norm `r`.
    #[inline]
    pub fn weight(&self, r: f64) -> f64 {
        match *self {
            RobustKernel::None => 1.0,
            RobustKernel::Huber(k) => {
                if r <= k {
                    1.0
                } else {
                    k / r
                }
            }
            RobustKernel::Tukey(k) => {
                if r <= k {
                    let u = r / k;
                    let a = 1.0 - u * u;
                    a * a
                } else {
                    0.0
                }
            }
            RobustKernel::Cauchy(k) => {
                let u = r / k;
                1.0 / (1.0 + u * u)
            }
        }
    }

    fn validate(&self) -> Result<(), RegistrationError> {
        match *self {
            RobustKernel::None => Ok(()),
            RobustKernel::Huber(k) | RobustKernel::Tukey(k) | RobustKernel::Cauchy(k) => {
                check_positive("robust_kernel scale k", k)
            }
        }
    }
}

/// ICP settings. The defaults suit the fine alignment of a part scanned at millimetre
/// resolution after a coarse (RANSAC) pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IcpConfig {
    /// Residual to minimise. Default: point-to-plane (needs target normals).
    pub method: IcpMethod,
    /// Pairs farther apart than this are not correspondences (metres). It must exceed the
    /// initial misalignment, and the smaller it is the fewer false pairs (clutter, unseen parts)
    /// pull on the pose; for large initial errors run twice, wide then tight. Default 0.01 m:
    /// a few sampling distances of a millimetre-resolution scan, above a RANSAC pose's error.
    pub max_correspondence_distance: f64,
    /// Hard cap on Gauss–Newton iterations. Default 30 (Open3D).
    pub max_iterations: usize,
    /// Robust kernel (IRLS weights). Default none (plain least squares, as Open3D).
    pub robust_kernel: RobustKernel,
    /// Stop when the fitness changed by less than this between two iterations AND the inlier RMSE
    /// by less than `relative_rmse` (Open3D's `ICPConvergenceCriteria`, absolute differences
    /// despite the name). Default 1e-6; 0 switches this test off (point-to-point, which creeps
    /// along surfaces, may otherwise stop early).
    pub relative_fitness: f64,
    /// See `relative_fitness`. Default 1e-6 (metres).
    pub relative_rmse: f64,
    /// Stop when a step translates by less than this (metres) AND rotates by less than
    /// `rotation_epsilon` (KISS-ICP's criterion; 0 switches it off). Default 1e-6 m.
    pub translation_epsilon: f64,
    /// See `translation_epsilon`. Default 1e-6 rad.
    pub rotation_epsilon: f64,
}

impl Default for IcpConfig {
    fn default() -> Self {
        IcpConfig {
            method: IcpMethod::PointToPlane,
            max_correspondence_distance: 0.01,
            max_iterations: 30,
            robust_kernel: RobustKernel::None,
            relative_fitness: 1e-6,
            relative_rmse: 1e-6,
            translation_epsilon: 1e-6,
            rotation_epsilon: 1e-6,
        }
    }
}

impl IcpConfig {
    /// Checks that every field is in range.
    pub fn validate(&self) -> Result<(), RegistrationError> {
        check_positive(
            "max_correspondence_distance",
            self.max_correspondence_distance,
        )?;
        self.robust_kernel.validate()?;
        check_non_negative("relative_fitness", self.relative_fitness)?;
        check_non_negative("relative_rmse", self.relative_rmse)?;
        check_non_negative("translation_epsilon", self.translation_epsilon)?;
        check_non_negative("rotation_epsilon", self.rotation_epsilon)?;
        Ok(())
    }
}

/// Outcome of [`icp`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IcpResult {
    /// The refined pose.
    pub target_from_source: Isometry3,
    /// Fitness at the refined pose (see [`RegistrationScore::fitness`]).
    pub fitness: f64,
    /// Inlier RMSE at the refined pose, metres (Euclidean nearest-neighbour distances, whatever
    /// the method).
    pub inlier_rmse: f64,
    /// Number of correspondences at the refined pose.
    pub num_correspondences: usize,
    /// Gauss–Newton steps taken.
    pub iterations: usize,
    /// True when a convergence test stopped the loop (not the iteration cap, not a degenerate
    /// system).
    pub converged: bool,
}

impl IcpResult {
    /// The score part of the result.
    pub fn score(&self) -> RegistrationScore {
        RegistrationScore {
            fitness: self.fitness,
            inlier_rmse: self.inlier_rmse,
            num_correspondences: self.num_correspondences,
        }
    }
}

/// The normals of a target cloud, looked up by point index: a slice, or a field that computes
/// each normal the first time a correspondence needs it (ICP pairs only a fraction of a dense
/// target, so most of its normals would be computed for nothing).
///
/// `normal(i)` must be a function of `i` alone (not of the order of the calls), so that ICP
/// stays deterministic on any thread count.
pub trait NormalField: Sync {
    /// Number of target points covered.
    fn len(&self) -> usize;
    /// Whether it covers no point.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The normal of target point `i` (`i < len()`); zero or NaN where there is none.
    fn normal(&self, i: usize) -> Vector3f;
}

impl NormalField for [Vector3f] {
    fn len(&self) -> usize {
        <[Vector3f]>::len(self)
    }
    #[inline]
    fn normal(&self, i: usize) -> Vector3f {
        self[i]
    }
}

/// One correspondence as seen by a residual term.
#[derive(Debug, Clone, Copy)]
pub struct Pair {
    /// Index of the source point.
    pub source_index: usize,
    /// Index of its nearest target point.
    pub target_index: usize,
    /// The source point transformed by the current pose, `q = T s`.
    pub transformed_source: Vector3<f64>,
    /// The target point.
    pub target: Vector3<f64>,
    /// Rotation of the current pose (to carry source-frame quantities such as normals).
    pub rotation: UnitQuaternion<f64>,
}

/// A residual with `R` rows per correspondence and its Jacobian with respect to the left
/// perturbation `xi = [omega; v]` of the pose (rows x 6). A term with a weight matrix `M`
/// returns the whitened pair `(L r, L J)` with `M = L^T L`, so that the optimizer only ever
/// forms `J^T J` and `J^T r`, and the robust kernel sees the Mahalanobis norm.
pub trait ResidualTerm<const R: usize>: Sync {
    /// Residual and Jacobian at `xi = 0`, or `None` to skip the pair (e.g. an invalid normal).
    fn linearize(&self, pair: &Pair) -> Option<(SVector<f64, R>, SMatrix<f64, R, 6>)>;
}

/// `r = q - t`, `J = [-[q]_x  I]` (Besl & McKay 1992 with the left-perturbation Jacobian).
#[derive(Debug, Clone, Copy)]
pub struct PointToPointTerm;

impl ResidualTerm<3> for PointToPointTerm {
    #[inline]
    fn linearize(&self, pair: &Pair) -> Option<(SVector<f64, 3>, SMatrix<f64, 3, 6>)> {
        let q = pair.transformed_source;
        let mut j = SMatrix::<f64, 3, 6>::zeros();
        j.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-skew(&q)));
        j.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&nalgebra::Matrix3::identity());
        Some((q - pair.target, j))
    }
}

/// `r = n . (q - t)` with the target normal `n`; `J = [(q x n)^T  n^T]` (Low 2004, "Linear
/// least-squares optimization for point-to-plane ICP", eq. 7-8: `n . (omega x q) =
/// omega . (q x n)`).
#[derive(Debug, Clone, Copy)]
pub struct PointToPlaneTerm<'a, T: NormalField + ?Sized = [Vector3f]> {
    /// Unit normals of the target points.
    pub target_normals: &'a T,
}

impl<T: NormalField + ?Sized> ResidualTerm<1> for PointToPlaneTerm<'_, T> {
    #[inline]
    fn linearize(&self, pair: &Pair) -> Option<(SVector<f64, 1>, SMatrix<f64, 1, 6>)> {
        let n = self.target_normals.normal(pair.target_index).cast::<f64>();
        let len2 = n.norm_squared();
        // A missing (zero or NaN) normal carries no plane: skip the pair.
        if !len2.is_finite() || len2 <= 1e-12 {
            return None;
        }
        let n = n / len2.sqrt();
        let q = pair.transformed_source;
        let c = q.cross(&n);
        let j = SMatrix::<f64, 1, 6>::from_row_slice(&[c.x, c.y, c.z, n.x, n.y, n.z]);
        Some((SVector::<f64, 1>::new(n.dot(&(q - pair.target))), j))
    }
}

/// `r = m . (q - t)` with the carried source normal `m = R n_s`. Under the left perturbation
/// both `q` and `m` turn with `omega`, so `dr/d omega = q x m + m x (q - t) = t x m` and
/// `J = [(t x m)^T  m^T]`.
#[derive(Debug, Clone, Copy)]
pub struct PointToSourcePlaneTerm<'a> {
    /// Unit normals of the source points (source frame).
    pub source_normals: &'a [Vector3f],
}

impl ResidualTerm<1> for PointToSourcePlaneTerm<'_> {
    #[inline]
    fn linearize(&self, pair: &Pair) -> Option<(SVector<f64, 1>, SMatrix<f64, 1, 6>)> {
        let m = pair.rotation * unit(&self.source_normals[pair.source_index])?;
        let c = pair.target.cross(&m);
        let j = SMatrix::<f64, 1, 6>::from_row_slice(&[c.x, c.y, c.z, m.x, m.y, m.z]);
        Some((
            SVector::<f64, 1>::new(m.dot(&(pair.transformed_source - pair.target))),
            j,
        ))
    }
}

/// `r = (m + n) . (q - t)` with the carried source normal `m = R n_s` and the target normal `n`
/// (Rusinkiewicz 2019): `J = [(q x n + t x m)^T  (m + n)^T]` (the target normal is fixed, the
/// source normal turns with the pose as in [`PointToSourcePlaneTerm`]). Normals that point
/// apart (a pair across a thin wall) carry no common surface: the pair is skipped.
#[derive(Debug, Clone, Copy)]
pub struct SymmetricTerm<'a, T: NormalField + ?Sized = [Vector3f]> {
    /// Unit normals of the source points (source frame).
    pub source_normals: &'a [Vector3f],
    /// Unit normals of the target points.
    pub target_normals: &'a T,
}

impl<T: NormalField + ?Sized> ResidualTerm<1> for SymmetricTerm<'_, T> {
    #[inline]
    fn linearize(&self, pair: &Pair) -> Option<(SVector<f64, 1>, SMatrix<f64, 1, 6>)> {
        let m = pair.rotation * unit(&self.source_normals[pair.source_index])?;
        let n = unit(&self.target_normals.normal(pair.target_index))?;
        if m.dot(&n) <= 0.0 {
            return None;
        }
        let q = pair.transformed_source;
        let s = m + n;
        let c = q.cross(&n) + pair.target.cross(&m);
        let j = SMatrix::<f64, 1, 6>::from_row_slice(&[c.x, c.y, c.z, s.x, s.y, s.z]);
        Some((SVector::<f64, 1>::new(s.dot(&(q - pair.target))), j))
    }
}

/// Plane-to-plane GICP (Segal et al. 2009, eq. 2 with the covariances of §III-B).
///
/// Each point's covariance is `C(n) = eps n n^T + (I - n n^T)` (a disc across the normal). The
/// weight `M = 2 eps (C_t + R C_s R^T)^-1` is frozen at the current pose (as in the paper's
/// implementation and small_gicp); the factor `2 eps` makes `M ~ n n^T` for aligned normals, so
/// the Mahalanobis norm `|L r|` is in metres, close to the point-to-plane distance, and robust
/// kernel scales mean the same as for the other terms.
#[derive(Debug, Clone, Copy)]
pub struct PlaneToPlaneTerm<'a, T: NormalField + ?Sized = [Vector3f]> {
    /// Unit normals of the source points (source frame).
    pub source_normals: &'a [Vector3f],
    /// Unit normals of the target points.
    pub target_normals: &'a T,
    /// Covariance along the normal relative to across it. Segal et al. use 1e-3.
    pub epsilon: f64,
}

impl<T: NormalField + ?Sized> PlaneToPlaneTerm<'_, T> {
    fn disc(&self, n: &Vector3<f64>) -> Matrix3<f64> {
        Matrix3::identity() - n * n.transpose() * (1.0 - self.epsilon)
    }
}

fn unit(n: &Vector3f) -> Option<Vector3<f64>> {
    let n = n.cast::<f64>();
    let len2 = n.norm_squared();
    (len2.is_finite() && len2 > 1e-12).then(|| n / len2.sqrt())
}

impl<T: NormalField + ?Sized> ResidualTerm<3> for PlaneToPlaneTerm<'_, T> {
    #[inline]
    fn linearize(&self, pair: &Pair) -> Option<(SVector<f64, 3>, SMatrix<f64, 3, 6>)> {
        let ns = pair.rotation * unit(&self.source_normals[pair.source_index])?;
        let nt = unit(&self.target_normals.normal(pair.target_index))?;
        let c = self.disc(&nt) + self.disc(&ns);
        let m = c.try_inverse()? * (2.0 * self.epsilon);
        // M = L^T L with L = (Cholesky factor)^T.
        let l = m.cholesky()?.l().transpose();
        let (r, j) = PointToPointTerm.linearize(pair)?;
        Some((l * r, l * j))
    }
}

/// A one-sided plane constraint on the source: the points `points` (source frame), carried by
/// the pose, should stay on the positive side of the target-frame plane `n . x + offset = 0`
/// (for example a part's hull on the table it rests on). Each point on the wrong side adds the
/// residual `sqrt(w) (n . q + offset)`, linearised as point-to-plane against the constraint plane
/// (`J = sqrt(w) [(q x n)^T  n^T]`, Low 2004 eq. 7-8), to the SAME normal equations as the
/// correspondences; points on the right side add nothing. This is the exterior penalty method for
/// the inequality `n . (T s) + offset >= 0` (Nocedal & Wright 2006, §17.1): the larger `w`,
/// the smaller the violation that remains where the scan pulls the other way.
#[derive(Debug, Clone, Copy)]
pub struct HalfSpacePenalty<'a> {
    /// Constrained points, source frame (e.g. the vertices of the model's convex hull: the lowest
    /// point of a rigid body over a plane is always one of them).
    pub points: &'a [Point3f],
    /// Unit normal of the plane, target frame, pointing into the allowed side.
    pub normal: Vector3<f64>,
    /// Plane offset: a target point `x` is allowed where `normal . x + offset >= 0`.
    pub offset: f64,
    /// Weight of one violating point relative to one correspondence (> 0).
    pub weight: f64,
}

impl HalfSpacePenalty<'_> {
    /// Signed distance of target-frame point `q` from the plane (negative: violating).
    #[inline]
    pub fn signed_distance(&self, q: &Vector3<f64>) -> f64 {
        self.normal.dot(q) + self.offset
    }

    /// Residual and Jacobian (left perturbation, see [`ResidualTerm`]) of source point `s` at
    /// pose `t`, or `None` when it is on the allowed side.
    pub fn linearize(&self, t: &Isometry3, s: &Point3f) -> Option<(f64, SMatrix<f64, 1, 6>)> {
        let q = transform_point(t, s)?.coords;
        let r = self.signed_distance(&q);
        if r >= 0.0 {
            return None;
        }
        let sw = self.weight.sqrt();
        let n = self.normal;
        let c = q.cross(&n);
        let j = SMatrix::<f64, 1, 6>::from_row_slice(&[c.x, c.y, c.z, n.x, n.y, n.z]) * sw;
        Some((sw * r, j))
    }

    /// The largest violation over the points at pose `t` (metres; 0 when none violates).
    pub fn max_violation(&self, t: &Isometry3) -> f64 {
        self.points
            .iter()
            .filter_map(|s| transform_point(t, s))
            .map(|q| -self.signed_distance(&q.coords))
            .fold(0.0, f64::max)
    }

    fn validate(&self) -> Result<(), RegistrationError> {
        check_positive("half_space.weight", self.weight)?;
        let len = self.normal.norm();
        if !(len.is_finite() && (len - 1.0).abs() < 1e-6) {
            return Err(RegistrationError::InvalidConfig {
                field: "half_space.normal",
                value: format!("{:?} (length {len})", self.normal.as_slice()),
                reason: "must be a unit vector",
            });
        }
        if !self.offset.is_finite() {
            return Err(RegistrationError::InvalidConfig {
                field: "half_space.offset",
                value: self.offset.to_string(),
                reason: "must be finite",
            });
        }
        Ok(())
    }

    /// Adds the violating points' `J^T J` and `J^T r` to `h`, `g` (sequentially, in point
    /// order: the set is small, and the order keeps the sums deterministic).
    fn accumulate(&self, t: &Isometry3, h: &mut Matrix6<f64>, g: &mut Vector6<f64>) {
        for s in self.points {
            if let Some((r, j)) = self.linearize(t, s) {
                let jt = j.transpose();
                *h += jt * j;
                *g += jt * r;
            }
        }
    }
}

/// Rejects the pairs whose normals disagree: the source normal carried by the current rotation
/// and the target normal more than `max_angle` apart (the surface-normal rejector of Rusinkiewicz
/// & Levoy 2001, §3.3), before the inner term sees them. A face of the model that meets another
/// surface at an edge (a part's side next to the table it stands on) then does not pair with
/// that other surface's points within the correspondence distance.
#[derive(Debug, Clone, Copy)]
struct NormalCompatible<'a, F, T: NormalField + ?Sized> {
    inner: F,
    source_normals: &'a [Vector3f],
    target_normals: &'a T,
    min_cos: f64,
}

impl<const R: usize, F: ResidualTerm<R>, T: NormalField + ?Sized> ResidualTerm<R>
    for NormalCompatible<'_, F, T>
{
    #[inline]
    fn linearize(&self, pair: &Pair) -> Option<(SVector<f64, R>, SMatrix<f64, R, 6>)> {
        let ns = pair.rotation * unit(&self.source_normals[pair.source_index])?;
        let nt = unit(&self.target_normals.normal(pair.target_index))?;
        if ns.dot(&nt) < self.min_cos {
            return None;
        }
        self.inner.linearize(pair)
    }
}

/// Optional additions to [`icp`]'s problem (see [`icp_with_options`]).
#[derive(Debug, Clone, Copy, Default)]
pub struct IcpOptions<'a> {
    /// A one-sided plane constraint added to the normal equations.
    pub half_space: Option<HalfSpacePenalty<'a>>,
    /// Pairs whose source normal (rotated by the current pose) and target normal are more than
    /// this apart (radians) are not used by the residual term (they still count in the score).
    /// Needs source and target normals.
    pub max_normal_angle: Option<f64>,
}

/// Normal equations and score of one linearisation.
#[derive(Debug, Clone, Copy)]
struct Linearization {
    h: Matrix6<f64>,
    g: Vector6<f64>,
    /// Pairs that contributed to `h` (the score's inliers minus skipped pairs).
    used: usize,
    score: ScoreSums,
}

impl Linearization {
    fn zero() -> Self {
        Linearization {
            h: Matrix6::zeros(),
            g: Vector6::zeros(),
            used: 0,
            score: ScoreSums::default(),
        }
    }

    fn add(mut self, other: Linearization) -> Self {
        self.h += other.h;
        self.g += other.g;
        self.used += other.used;
        self.score.add(&other.score);
        self
    }
}

struct Problem<'a, N> {
    source_points: &'a [Point3f],
    target_points: &'a [Point3f],
    target_index: &'a N,
    config: &'a IcpConfig,
    half_space: Option<&'a HalfSpacePenalty<'a>>,
}

impl<N: NearestNeighbors> Problem<'_, N> {
    /// Steps 1-3 of the module doc at pose `t`.
    fn linearize<const R: usize, F: ResidualTerm<R>>(
        &self,
        term: &F,
        t: &Isometry3,
    ) -> Linearization {
        let max_d = self.config.max_correspondence_distance;
        let max_d2 = max_d * max_d;
        let kernel = self.config.robust_kernel;
        let mut lin = chunked_reduce(
            self.source_points.len(),
            Linearization::zero(),
            |range| {
                let mut acc = Linearization::zero();
                for i in range {
                    let Some(q) = transform_point(t, &self.source_points[i]) else {
                        continue;
                    };
                    acc.score.finite += 1;
                    let Some(nb) = inlier_neighbor(self.target_index, &q, max_d2) else {
                        continue;
                    };
                    acc.score.inliers += 1;
                    acc.score.sum_dist2 += nb.dist2 as f64;
                    let pair = Pair {
                        source_index: i,
                        target_index: nb.index,
                        transformed_source: q.coords,
                        target: self.target_points[nb.index].coords.cast::<f64>(),
                        rotation: t.rotation,
                    };
                    let Some((r, j)) = term.linearize(&pair) else {
                        continue;
                    };
                    let w = kernel.weight(r.norm());
                    if w <= 0.0 {
                        continue;
                    }
                    let jt = j.transpose();
                    acc.h += jt * j * w;
                    acc.g += jt * r * w;
                    acc.used += 1;
                }
                acc
            },
            Linearization::add,
        );
        if let Some(c) = self.half_space {
            c.accumulate(t, &mut lin.h, &mut lin.g);
        }
        lin
    }

    fn run<const R: usize, F: ResidualTerm<R>>(&self, term: &F, initial: &Isometry3) -> IcpResult {
        let mut t = *initial;
        let mut lin = self.linearize(term, &t);
        let mut iterations = 0;
        let mut converged = false;
        while iterations < self.config.max_iterations {
            let Some(xi) = solve_step(&lin) else {
                break;
            };
            let step = exp_se3(&xi);
            t = step * t;
            iterations += 1;
            let next = self.linearize(term, &t);
            let (before, after) = (lin.score.score(), next.score.score());
            lin = next;
            let small_step = step.translation.vector.norm() < self.config.translation_epsilon
                && step.rotation.angle() < self.config.rotation_epsilon;
            let score_settled = (after.fitness - before.fitness).abs()
                < self.config.relative_fitness
                && (after.inlier_rmse - before.inlier_rmse).abs() < self.config.relative_rmse;
            if small_step || score_settled {
                converged = true;
                break;
            }
        }
        let s = lin.score.score();
        IcpResult {
            target_from_source: t,
            fitness: s.fitness,
            inlier_rmse: s.inlier_rmse,
            num_correspondences: s.num_correspondences,
            iterations,
            converged,
        }
    }
}

/// Step 4: `xi = -H^-1 g`. Cholesky when `H` is positive definite; otherwise (a plane or a
/// cylinder leaves directions unobserved) the minimum-norm least-squares step, which leaves the
/// unobserved directions untouched. `None` when there is nothing to solve.
fn solve_step(lin: &Linearization) -> Option<Vector6<f64>> {
    if lin.used < 3 {
        return None;
    }
    let xi = match lin.h.cholesky() {
        Some(c) => -c.solve(&lin.g),
        None => {
            let scale = lin.h.diagonal().max();
            -lin.h.svd(true, true).solve(&lin.g, scale * 1e-12).ok()?
        }
    };
    xi.iter().all(|v| v.is_finite()).then_some(xi)
}

/// Covariance ratio of the GICP discs (Segal et al. 2009).
const GICP_EPSILON: f64 = 1e-3;

/// Refines `initial_target_from_source` by ICP (see the module doc).
///
/// `target_index` must be built over `target_points`. Normals: point-to-plane needs
/// `target_normals`, generalized ICP both; given normals are checked for length in any case.
/// Errors on inconsistent input only; a run that does not converge returns its last pose with
/// `converged = false`.
pub fn icp<N: NearestNeighbors>(
    source_points: &[Point3f],
    source_normals: Option<&[Vector3f]>,
    target_points: &[Point3f],
    target_normals: Option<&[Vector3f]>,
    target_index: &N,
    initial_target_from_source: &Isometry3,
    config: &IcpConfig,
) -> Result<IcpResult, RegistrationError> {
    icp_with_normal_field(
        source_points,
        source_normals,
        target_points,
        target_normals,
        target_index,
        initial_target_from_source,
        config,
    )
}

/// [`icp`] with the target normals as any [`NormalField`] (for example computed on first use).
pub fn icp_with_normal_field<N: NearestNeighbors, T: NormalField + ?Sized>(
    source_points: &[Point3f],
    source_normals: Option<&[Vector3f]>,
    target_points: &[Point3f],
    target_normals: Option<&T>,
    target_index: &N,
    initial_target_from_source: &Isometry3,
    config: &IcpConfig,
) -> Result<IcpResult, RegistrationError> {
    icp_with_options(
        source_points,
        source_normals,
        target_points,
        target_normals,
        target_index,
        initial_target_from_source,
        config,
        &IcpOptions::default(),
    )
}

/// [`icp_with_normal_field`] with [`IcpOptions`]: a one-sided plane constraint in the same
/// Gauss–Newton system, and the rejection of pairs whose normals disagree.
#[allow(clippy::too_many_arguments)]
pub fn icp_with_options<N: NearestNeighbors, T: NormalField + ?Sized>(
    source_points: &[Point3f],
    source_normals: Option<&[Vector3f]>,
    target_points: &[Point3f],
    target_normals: Option<&T>,
    target_index: &N,
    initial_target_from_source: &Isometry3,
    config: &IcpConfig,
    options: &IcpOptions,
) -> Result<IcpResult, RegistrationError> {
    config.validate()?;
    if let Some(c) = &options.half_space {
        c.validate()?;
    }
    if let Some(a) = options.max_normal_angle {
        check_positive("max_normal_angle", a)?;
    }
    if source_points.is_empty() {
        return Err(RegistrationError::Empty("source_points"));
    }
    if target_points.is_empty() {
        return Err(RegistrationError::Empty("target_points"));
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
    let problem = Problem {
        source_points,
        target_points,
        target_index,
        config,
        half_space: options.half_space.as_ref(),
    };
    let min_cos = options.max_normal_angle.map(f64::cos);
    let run = |method: &'static str| Dispatch {
        problem: &problem,
        source_normals,
        target_normals,
        min_cos,
        initial: initial_target_from_source,
        method,
    };
    match config.method {
        IcpMethod::PointToPoint => run("point-to-point ICP").run(PointToPointTerm),
        IcpMethod::PointToPlane => {
            let d = run("point-to-plane ICP");
            let target_normals = d.target_normals()?;
            d.run(PointToPlaneTerm { target_normals })
        }
        IcpMethod::GeneralizedIcp => {
            let d = run("generalized ICP");
            let term = PlaneToPlaneTerm {
                source_normals: d.source_normals()?,
                target_normals: d.target_normals()?,
                epsilon: GICP_EPSILON,
            };
            d.run(term)
        }
        IcpMethod::PointToSourcePlane => {
            let d = run("point-to-plane ICP on the source normals");
            let source_normals = d.source_normals()?;
            d.run(PointToSourcePlaneTerm { source_normals })
        }
        IcpMethod::Symmetric => {
            let d = run("symmetric ICP");
            let term = SymmetricTerm {
                source_normals: d.source_normals()?,
                target_normals: d.target_normals()?,
            };
            d.run(term)
        }
    }
}

/// One run of [`Problem::run`] with a term, wrapped in [`NormalCompatible`] when a normal
/// rejection is asked for.
struct Dispatch<'a, N, T: ?Sized> {
    problem: &'a Problem<'a, N>,
    source_normals: Option<&'a [Vector3f]>,
    target_normals: Option<&'a T>,
    min_cos: Option<f64>,
    initial: &'a Isometry3,
    method: &'static str,
}

impl<'a, N: NearestNeighbors, T: NormalField + ?Sized> Dispatch<'a, N, T> {
    fn source_normals(&self) -> Result<&'a [Vector3f], RegistrationError> {
        self.source_normals
            .ok_or(RegistrationError::MissingNormals {
                method: self.method,
                what: "source_normals",
            })
    }

    fn target_normals(&self) -> Result<&'a T, RegistrationError> {
        self.target_normals
            .ok_or(RegistrationError::MissingNormals {
                method: self.method,
                what: "target_normals",
            })
    }

    fn run<const R: usize, F: ResidualTerm<R>>(
        &self,
        term: F,
    ) -> Result<IcpResult, RegistrationError> {
        Ok(match self.min_cos {
            None => self.problem.run(&term, self.initial),
            Some(min_cos) => self.problem.run(
                &NormalCompatible {
                    inner: term,
                    source_normals: self.source_normals()?,
                    target_normals: self.target_normals()?,
                    min_cos,
                },
                self.initial,
            ),
        })
    }
}

/// [`icp`] on two [`PointCloud`]s, using their normals when present (`target_index` built over
/// `target.points`).
pub fn icp_clouds<N: NearestNeighbors>(
    source: &PointCloud,
    target: &PointCloud,
    target_index: &N,
    initial_target_from_source: &Isometry3,
    config: &IcpConfig,
) -> Result<IcpResult, RegistrationError> {
    icp(
        &source.points,
        source.normals.as_deref(),
        &target.points,
        target.normals.as_deref(),
        target_index,
        initial_target_from_source,
        config,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernel_weights() {
        assert_eq!(RobustKernel::None.weight(5.0), 1.0);
        assert_eq!(RobustKernel::Huber(1.0).weight(0.5), 1.0);
        assert!((RobustKernel::Huber(1.0).weight(4.0) - 0.25).abs() < 1e-15);
        assert_eq!(RobustKernel::Tukey(1.0).weight(1.5), 0.0);
        assert!((RobustKernel::Tukey(2.0).weight(1.0) - 0.5625).abs() < 1e-15);
        assert!((RobustKernel::Cauchy(1.0).weight(1.0) - 0.5).abs() < 1e-15);
        assert!(RobustKernel::Tukey(0.0).validate().is_err());
    }

    #[test]
    fn jacobians_match_finite_differences() {
        let normals = [Vector3f::new(0.3, -0.5, 0.8).normalize()];
        let target = Vector3::new(0.1, 0.2, -0.05);
        let q = Vector3::new(0.4, -0.3, 0.6);
        let pair = |q: Vector3<f64>| Pair {
            source_index: 0,
            target_index: 0,
            transformed_source: q,
            target,
            rotation: UnitQuaternion::identity(),
        };
        let plane = PointToPlaneTerm {
            target_normals: &normals[..],
        };
        let (_, j_pt) = PointToPointTerm.linearize(&pair(q)).unwrap();
        // GICP's weight is frozen per iteration, so its Jacobian is L J for a fixed L: check
        // that the whitened residual is L r and M = L^T L has the stated form.
        let src_normals = [Vector3f::new(-0.2, 0.1, 0.9).normalize()];
        let gicp = PlaneToPlaneTerm {
            source_normals: &src_normals,
            target_normals: &normals[..],
            epsilon: 1e-3,
        };
        let (wr, wj) = gicp.linearize(&pair(q)).unwrap();
        let (r, _) = PointToPointTerm.linearize(&pair(q)).unwrap();
        let ns = src_normals[0].cast::<f64>().normalize();
        let nt = normals[0].cast::<f64>().normalize();
        let disc = |n: Vector3<f64>| Matrix3::identity() - n * n.transpose() * (1.0 - 1e-3);
        let m = (disc(ns) + disc(nt)).try_inverse().unwrap() * 2e-3;
        let want = (r.transpose() * m * r)[0];
        assert!(
            (wr.norm_squared() - want).abs() < 1e-12,
            "{} vs {want}",
            wr.norm_squared()
        );
        assert!((wj.transpose() * wj - j_pt.transpose() * m * j_pt).norm() < 1e-9);
        let (_, j_pl) = plane.linearize(&pair(q)).unwrap();
        let h = 1e-7;
        for k in 0..6 {
            let mut xi = Vector6::zeros();
            xi[k] = h;
            let qp = (exp_se3(&xi) * nalgebra::Point3::from(q)).coords;
            xi[k] = -h;
            let qm = (exp_se3(&xi) * nalgebra::Point3::from(q)).coords;
            let d_pt = (PointToPointTerm.linearize(&pair(qp)).unwrap().0
                - PointToPointTerm.linearize(&pair(qm)).unwrap().0)
                / (2.0 * h);
            let d_pl = (plane.linearize(&pair(qp)).unwrap().0
                - plane.linearize(&pair(qm)).unwrap().0)
                / (2.0 * h);
            assert!(
                (d_pt - j_pt.column(k)).norm() < 1e-7,
                "point-to-point column {k}"
            );
            assert!(
                (d_pl - j_pl.column(k)).norm() < 1e-7,
                "point-to-plane column {k}"
            );
        }
    }

    /// Central differences of `f(exp(xi) q)` at `xi = 0`, one column per coordinate of `xi`.
    fn numeric_jacobian(f: impl Fn(&Isometry3) -> f64) -> [f64; 6] {
        let h = 1e-7;
        let mut out = [0.0; 6];
        for (k, o) in out.iter_mut().enumerate() {
            let mut xi = Vector6::zeros();
            xi[k] = h;
            let plus = f(&exp_se3(&xi));
            xi[k] = -h;
            let minus = f(&exp_se3(&xi));
            *o = (plus - minus) / (2.0 * h);
        }
        out
    }

    #[test]
    fn source_plane_symmetric_and_half_space_jacobians_match_finite_differences() {
        // A source point s with normal n_s at a pose T; the residuals are re-evaluated at
        // exp(xi) T, where both the point and the carried normal turn.
        let pose = Isometry3::from_parts(
            nalgebra::Translation3::new(0.05, -0.02, 0.3),
            UnitQuaternion::from_scaled_axis(Vector3::new(0.3, -0.2, 0.5)),
        );
        let s = Point3f::new(0.02, 0.04, -0.01);
        let src_n = [Vector3f::new(0.2, -0.4, 0.9).normalize()];
        // The target normal 0.1-0.2 rad from the carried source normal (a plausible pair).
        let carried = (pose.rotation * src_n[0].cast::<f64>()).cast::<f32>();
        let tgt_n = [(carried + Vector3f::new(0.1, -0.15, 0.05)).normalize()];
        let target = Vector3::new(0.08, 0.01, 0.31);
        let pair_at = |t: &Isometry3| Pair {
            source_index: 0,
            target_index: 0,
            transformed_source: (t * s.cast::<f64>()).coords,
            target,
            rotation: t.rotation,
        };
        let src_plane = PointToSourcePlaneTerm {
            source_normals: &src_n,
        };
        let sym = SymmetricTerm {
            source_normals: &src_n,
            target_normals: &tgt_n[..],
        };
        let check = |name: &str, j: [f64; 6], num: [f64; 6]| {
            for k in 0..6 {
                assert!(
                    (j[k] - num[k]).abs() < 1e-6,
                    "{name} column {k}: {j:?} vs {num:?}"
                );
            }
        };
        let row = |m: SMatrix<f64, 1, 6>| std::array::from_fn(|k| m[k]);
        let (_, j) = src_plane.linearize(&pair_at(&pose)).unwrap();
        check(
            "source plane",
            row(j),
            numeric_jacobian(|d| src_plane.linearize(&pair_at(&(d * pose))).unwrap().0[0]),
        );
        let (_, j) = sym.linearize(&pair_at(&pose)).unwrap();
        check(
            "symmetric",
            row(j),
            numeric_jacobian(|d| sym.linearize(&pair_at(&(d * pose))).unwrap().0[0]),
        );
        // The half-space residual where the point violates the plane (the plane is put 1 cm
        // above it): sqrt(4) x (-1 cm).
        let n = Vector3::new(0.1, 0.2, 1.0).normalize();
        let q = (pose * s.cast::<f64>()).coords;
        let points = [s];
        let hs = HalfSpacePenalty {
            points: &points,
            normal: n,
            offset: -n.dot(&q) - 0.01,
            weight: 4.0,
        };
        let (r, j) = hs.linearize(&pose, &s).unwrap();
        assert!((r - 2.0 * -0.01).abs() < 1e-12, "{r}");
        check(
            "half space",
            row(j),
            numeric_jacobian(|d| hs.linearize(&(d * pose), &s).unwrap().0),
        );
        assert!((hs.max_violation(&pose) - 0.01).abs() < 1e-12);
        // On the allowed side it contributes nothing.
        let above = HalfSpacePenalty {
            offset: -n.dot(&q) + 0.01,
            ..hs
        };
        assert!(above.linearize(&pose, &s).is_none());
        assert_eq!(above.max_violation(&pose), 0.0);
    }

    #[test]
    fn normal_rejection_skips_pairs_whose_normals_disagree() {
        let src_n = [Vector3f::z()];
        let tgt_n = [
            Vector3f::new(0.0, 0.5f32.sin(), 0.5f32.cos()),
            Vector3f::new(0.0, 1.0, 0.0),
        ];
        let term = NormalCompatible {
            inner: PointToPlaneTerm {
                target_normals: &tgt_n[..],
            },
            source_normals: &src_n,
            target_normals: &tgt_n[..],
            min_cos: 45f64.to_radians().cos(),
        };
        let pair = |target_index| Pair {
            source_index: 0,
            target_index,
            transformed_source: Vector3::new(0.0, 0.0, 0.001),
            target: Vector3::zeros(),
            rotation: UnitQuaternion::identity(),
        };
        // 0.5 rad (28.6 deg) apart: kept; 90 deg apart: skipped.
        assert!(term.linearize(&pair(0)).is_some());
        assert!(term.linearize(&pair(1)).is_none());
        // The carried rotation counts: turned by 90 deg about x, the source normal meets the
        // second target normal.
        let turned = Pair {
            rotation: UnitQuaternion::from_axis_angle(
                &Vector3::x_axis(),
                -std::f64::consts::FRAC_PI_2,
            ),
            ..pair(1)
        };
        assert!(term.linearize(&turned).is_some());
    }

    /// A 40 x 30 x 20 mm box standing on the table `z = 0`: its top (z = 20 mm) and two side
    /// faces, sampled on a grid of `step` (offset by `phase` to give source and target
    /// different samples), with outward normals, all raised by `bias` (a depth error of the
    /// scan along the table normal).
    fn box_scan(step: f32, phase: f32, bias: f32) -> (Vec<Point3f>, Vec<Vector3f>) {
        let (a, b, c) = (0.04f32, 0.03f32, 0.02f32);
        let mut pts = Vec::new();
        let mut nrm = Vec::new();
        let grid = |len: f32| {
            let n = ((len - phase) / step).floor() as usize;
            (0..=n).map(move |i| phase + i as f32 * step)
        };
        for x in grid(a) {
            for y in grid(b) {
                pts.push(Point3f::new(x, y, c + bias));
                nrm.push(Vector3f::z());
            }
            for z in grid(c) {
                pts.push(Point3f::new(x, 0.0, z + bias));
                nrm.push(-Vector3f::y());
            }
        }
        for y in grid(b) {
            for z in grid(c) {
                pts.push(Point3f::new(a, y, z + bias));
                nrm.push(Vector3f::x());
            }
        }
        (pts, nrm)
    }

    /// The box's bottom corners and a grid on its bottom face: the points the table holds.
    fn box_bottom() -> Vec<Point3f> {
        let mut pts = Vec::new();
        for i in 0..=8 {
            for j in 0..=6 {
                pts.push(Point3f::new(i as f32 * 0.005, j as f32 * 0.005, 0.0));
            }
        }
        pts
    }

    fn run_box(bias: f32, options: &IcpOptions) -> IcpResult {
        let (src, src_n) = box_scan(0.002, 0.0005, 0.0);
        let (tgt, tgt_n) = box_scan(0.0015, 0.0, bias);
        let index = partloc_core::knn::BruteForce::new(&tgt);
        let config = IcpConfig {
            max_correspondence_distance: 0.005,
            max_iterations: 50,
            ..IcpConfig::default()
        };
        icp_with_options(
            &src,
            Some(&src_n),
            &tgt,
            Some(&tgt_n[..]),
            &index,
            &Isometry3::identity(),
            &config,
            options,
        )
        .unwrap()
    }

    #[test]
    fn half_space_penalty_keeps_a_box_on_the_table_that_the_scan_pulls_into_it() {
        // The scan is 2 mm low: plain point-to-plane ICP follows it and sinks the box 2 mm into
        // the table.
        let bottom = box_bottom();
        let table = |weight| HalfSpacePenalty {
            points: &bottom,
            normal: Vector3::z(),
            offset: 0.0,
            weight,
        };
        let plain = run_box(-0.002, &IcpOptions::default());
        let sunk = table(1.0).max_violation(&plain.target_from_source);
        assert!((sunk - 0.002).abs() < 2e-4, "plain ICP sank it by {sunk}");
        // With the table as a one-sided constraint whose total weight is 100 times the
        // correspondences', the box stays on the table: the balance of the two quadratic terms
        // along the normal leaves at most 2 mm * n_top / (n_top + 100 n_src) < 0.02 mm (only the
        // top face pulls down). 0.1 mm allows for the pairs that the move changes.
        let n_src = box_scan(0.002, 0.0005, 0.0).0.len() as f64;
        let weight = 100.0 * n_src / bottom.len() as f64;
        let options = IcpOptions {
            half_space: Some(table(weight)),
            ..IcpOptions::default()
        };
        let held = run_box(-0.002, &options);
        let left = table(1.0).max_violation(&held.target_from_source);
        assert!(left < 1e-4, "the penalty left {left} m in the table");
        // And it moves the box along the table no more than plain ICP does (the two samplings
        // of the walls, 2 and 1.5 mm apart, pair with a lateral bias of a fraction of a step),
        // nor tilts it.
        let (dr, _) =
            partloc_core::transform::pose_error(&held.target_from_source, &Isometry3::identity());
        let shift = |r: &IcpResult| r.target_from_source.translation.vector.xy().norm();
        assert!(
            dr < 0.2f64.to_radians() && shift(&held) < shift(&plain) + 1e-4,
            "{dr} rad, shift {} m (plain {} m)",
            shift(&held),
            shift(&plain)
        );
        // A scan that lifts the part leaves the constraint inactive: the same pose as without it.
        let lifted_plain = run_box(0.002, &IcpOptions::default());
        let lifted_held = run_box(0.002, &options);
        assert_eq!(
            lifted_plain.target_from_source,
            lifted_held.target_from_source
        );
    }

    #[test]
    fn source_plane_and_symmetric_icp_converge_on_the_box() {
        // From 3 degrees and 2 mm off, on exact but differently sampled surfaces: the pose is
        // recovered to well under the sampling step (the walls and the top fix all six
        // degrees of freedom).
        let (src, src_n) = box_scan(0.002, 0.0005, 0.0);
        let (tgt, tgt_n) = box_scan(0.0015, 0.0, 0.0);
        let index = partloc_core::knn::BruteForce::new(&tgt);
        let start = Isometry3::from_parts(
            nalgebra::Translation3::new(0.0015, -0.001, 0.001),
            UnitQuaternion::from_scaled_axis(Vector3::new(0.02, -0.03, 0.04)),
        );
        for method in [IcpMethod::PointToSourcePlane, IcpMethod::Symmetric] {
            let config = IcpConfig {
                method,
                max_correspondence_distance: 0.008,
                max_iterations: 60,
                ..IcpConfig::default()
            };
            let r = icp(
                &src,
                Some(&src_n),
                &tgt,
                Some(&tgt_n),
                &index,
                &start,
                &config,
            )
            .unwrap();
            let (dr, dt) =
                partloc_core::transform::pose_error(&r.target_from_source, &Isometry3::identity());
            assert!(
                dr < 0.1f64.to_radians() && dt < 2e-4,
                "{method:?}: {:.3} deg, {:.3} mm",
                dr.to_degrees(),
                dt * 1e3
            );
        }
        // Both need source normals.
        let config = IcpConfig {
            method: IcpMethod::PointToSourcePlane,
            ..IcpConfig::default()
        };
        assert!(matches!(
            icp(&src, None, &tgt, Some(&tgt_n), &index, &start, &config),
            Err(RegistrationError::MissingNormals { .. })
        ));
    }

    #[test]
    fn invalid_half_space_and_normal_angle_are_errors() {
        let (src, src_n) = box_scan(0.004, 0.0, 0.0);
        let index = partloc_core::knn::BruteForce::new(&src);
        let bottom = box_bottom();
        let go = |options: IcpOptions| {
            icp_with_options(
                &src,
                Some(&src_n),
                &src,
                Some(&src_n[..]),
                &index,
                &Isometry3::identity(),
                &IcpConfig::default(),
                &options,
            )
        };
        let hs = HalfSpacePenalty {
            points: &bottom,
            normal: Vector3::z(),
            offset: 0.0,
            weight: 1.0,
        };
        for bad in [
            HalfSpacePenalty { weight: 0.0, ..hs },
            HalfSpacePenalty {
                normal: Vector3::new(0.0, 0.0, 2.0),
                ..hs
            },
            HalfSpacePenalty {
                offset: f64::NAN,
                ..hs
            },
        ] {
            assert!(
                go(IcpOptions {
                    half_space: Some(bad),
                    ..IcpOptions::default()
                })
                .is_err()
            );
        }
        assert!(
            go(IcpOptions {
                max_normal_angle: Some(-1.0),
                ..IcpOptions::default()
            })
            .is_err()
        );
        assert!(
            go(IcpOptions {
                half_space: Some(hs),
                max_normal_angle: Some(0.5),
            })
            .is_ok()
        );
    }
}
