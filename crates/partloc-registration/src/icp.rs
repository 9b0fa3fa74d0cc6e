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
    /// `r = (R n_s) . (T s - t)`: the source's tangent plane against the target point (the
    /// point-to-plane distance with the roles of the normals swapped, as in the symmetric
    /// objective of Rusinkiewicz 2019 with one side). Needs SOURCE normals only: for a source
    /// whose normals are known (a recorded view or a mesh, prepared once) it spares estimating
    /// normals on every target.
    PlaneToPoint,
    /// Plane-to-plane Generalized ICP (Segal, Haehnel & Thrun 2009, §III-B): `r = T s - t`
    /// weighted by `(C_t + R C_s R^T)^-1`, where each point's covariance is a flat disc across
    /// its normal (`eps` along it, 1 across). Needs source AND target normals; the most
    /// accurate when both clouds are noisy samples of a surface.
    GeneralizedIcp,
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

/// `r = n . (q - t)` with the source normal carried by the pose, `n = R n_s`. Under the left
/// perturbation both `q` and `n` turn by `omega`: `dr = (omega x n) . (q - t) + n . (omega x q +
/// v) = omega . (t x n) + n . v`, so `J = [(t x n)^T  n^T]` (the point-to-plane Jacobian of Low
/// 2004 with the target point in place of the source point).
#[derive(Debug, Clone, Copy)]
pub struct PlaneToPointTerm<'a> {
    /// Unit normals of the source points (source frame).
    pub source_normals: &'a [Vector3f],
}

impl ResidualTerm<1> for PlaneToPointTerm<'_> {
    #[inline]
    fn linearize(&self, pair: &Pair) -> Option<(SVector<f64, 1>, SMatrix<f64, 1, 6>)> {
        // A missing (zero or NaN) normal carries no plane: skip the pair.
        let n = pair.rotation * unit(&self.source_normals[pair.source_index])?;
        let t = pair.target;
        let c = t.cross(&n);
        let j = SMatrix::<f64, 1, 6>::from_row_slice(&[c.x, c.y, c.z, n.x, n.y, n.z]);
        Some((
            SVector::<f64, 1>::new(n.dot(&(pair.transformed_source - t))),
            j,
        ))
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
        chunked_reduce(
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
        )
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
    config.validate()?;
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
    };
    Ok(match config.method {
        IcpMethod::PointToPoint => problem.run(&PointToPointTerm, initial_target_from_source),
        IcpMethod::PointToPlane => {
            let target_normals = target_normals.ok_or(RegistrationError::MissingNormals {
                method: "point-to-plane ICP",
                what: "target_normals",
            })?;
            problem.run(
                &PointToPlaneTerm { target_normals },
                initial_target_from_source,
            )
        }
        IcpMethod::PlaneToPoint => {
            let source_normals = source_normals.ok_or(RegistrationError::MissingNormals {
                method: "plane-to-point ICP",
                what: "source_normals",
            })?;
            problem.run(
                &PlaneToPointTerm { source_normals },
                initial_target_from_source,
            )
        }
        IcpMethod::GeneralizedIcp => {
            let missing = |what| RegistrationError::MissingNormals {
                method: "generalized ICP",
                what,
            };
            let term = PlaneToPlaneTerm {
                source_normals: source_normals.ok_or(missing("source_normals"))?,
                target_normals: target_normals.ok_or(missing("target_normals"))?,
                epsilon: GICP_EPSILON,
            };
            problem.run(&term, initial_target_from_source)
        }
    })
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

    #[test]
    fn plane_to_point_jacobian_matches_finite_differences_of_the_turning_plane() {
        // The source normal turns with the pose: perturb the rotation and the point together.
        let src_normals = [Vector3f::new(-0.2, 0.1, 0.9).normalize()];
        let term = PlaneToPointTerm {
            source_normals: &src_normals,
        };
        let target = Vector3::new(0.1, 0.2, -0.05);
        let pose = Isometry3::new(Vector3::new(0.3, -0.1, 0.4), Vector3::new(0.2, -0.4, 0.7));
        let s = nalgebra::Point3::new(0.05, 0.02, -0.03);
        let pair = |t: &Isometry3| Pair {
            source_index: 0,
            target_index: 0,
            transformed_source: (t * s).coords,
            target,
            rotation: t.rotation,
        };
        let (r0, j) = term.linearize(&pair(&pose)).unwrap();
        let n = pose.rotation * src_normals[0].cast::<f64>().normalize();
        assert!((r0[0] - n.dot(&((pose * s).coords - target))).abs() < 1e-12);
        let h = 1e-7;
        for k in 0..6 {
            let mut xi = Vector6::zeros();
            xi[k] = h;
            let plus = term.linearize(&pair(&(exp_se3(&xi) * pose))).unwrap().0;
            xi[k] = -h;
            let minus = term.linearize(&pair(&(exp_se3(&xi) * pose))).unwrap().0;
            let d = (plus - minus) / (2.0 * h);
            assert!(
                (d[0] - j[(0, k)]).abs() < 1e-7,
                "column {k}: {d} vs {}",
                j[(0, k)]
            );
        }
        // A zero normal carries no plane.
        let zero = [Vector3f::zeros()];
        let none = PlaneToPointTerm {
            source_normals: &zero,
        };
        assert!(none.linearize(&pair(&pose)).is_none());
    }
}
