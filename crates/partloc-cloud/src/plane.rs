//! RANSAC plane segmentation (Fischler & Bolles 1981) with least-squares refinement.

use nalgebra::{Matrix3, Vector3};
use partloc_core::{Point3f, PointCloud};
use rand::{RngExt, SeedableRng};
use rayon::prelude::*;

use crate::eigen3::sym_eigen3;
use crate::filter::CHUNK;

/// A plane `normal . p + d = 0` with a unit normal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plane {
    /// Unit normal.
    pub normal: Vector3<f64>,
    /// Offset: `d = -normal . p` for any point `p` of the plane.
    pub d: f64,
}

impl Plane {
    /// Signed distance of `p` (positive on the side the normal points to).
    pub fn signed_distance(&self, p: &Point3f) -> f64 {
        self.normal.dot(&p.coords.cast::<f64>()) + self.d
    }

    /// Open3D / PCL model coefficients `[a, b, c, d]` with `ax + by + cz + d = 0`.
    pub fn coefficients(&self) -> [f64; 4] {
        [self.normal.x, self.normal.y, self.normal.z, self.d]
    }
}

/// Result of [`segment_plane`].
#[derive(Debug, Clone, PartialEq)]
pub struct PlaneFit {
    /// Refined plane.
    pub plane: Plane,
    /// Indices (ascending) of the points within the distance threshold of `plane`.
    pub inliers: Vec<usize>,
}

/// Options of [`segment_plane_with`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneOptions {
    /// Inlier distance (inclusive), metres.
    pub distance_threshold: f64,
    /// Points per hypothesis (3 is minimal; more are fitted by least squares).
    pub ransac_n: usize,
    /// Upper bound on the number of hypotheses.
    pub max_iterations: usize,
    /// Seed of the hypothesis sampler.
    pub seed: u64,
    /// Stop once the probability of having drawn at least one all-inlier sample reaches this
    /// value, given the best inlier ratio so far (`1.0` disables early stopping). Checked after
    /// each batch of hypotheses (8, 16, 32, then [`BATCH`]).
    pub probability: f64,
    /// Only accept planes whose normal is within `max_angle` (radians) of `axis` (either
    /// direction), e.g. a table is perpendicular to gravity. The returned normal then points
    /// along `axis` (`normal . axis >= 0`).
    pub axis: Option<(Vector3<f64>, f64)>,
    /// Least-squares refinement rounds (PCA of the inliers, then re-collection).
    pub refine_iterations: usize,
}

impl Default for PlaneOptions {
    fn default() -> Self {
        PlaneOptions {
            distance_threshold: 0.01,
            ransac_n: 3,
            max_iterations: 1000,
            seed: 0,
            probability: 0.999_999_99,
            axis: None,
            refine_iterations: 2,
        }
    }
}

/// Hypotheses drawn and evaluated together; fixed so the result never depends on threads.
pub const BATCH: usize = 64;

/// RANSAC plane segmentation with the default options and the given parameters (see
/// [`segment_plane_with`]).
pub fn segment_plane(
    cloud: &PointCloud,
    distance_threshold: f64,
    ransac_n: usize,
    max_iterations: usize,
    seed: u64,
) -> Option<PlaneFit> {
    segment_plane_with(
        cloud,
        &PlaneOptions {
            distance_threshold,
            ransac_n,
            max_iterations,
            seed,
            ..Default::default()
        },
    )
}

/// Structure-of-arrays copy of the finite points for fast distance evaluation.
struct Soa {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    /// Cloud index of each finite point.
    index: Vec<usize>,
}

fn fit_plane_lsq(points: impl Iterator<Item = Vector3<f64>> + Clone) -> Option<Plane> {
    let mut n = 0usize;
    let mut sum = Vector3::zeros();
    for p in points.clone() {
        sum += p;
        n += 1;
    }
    if n < 3 {
        return None;
    }
    let c = sum / n as f64;
    let mut cov = Matrix3::zeros();
    for p in points {
        let d = p - c;
        cov += d * d.transpose();
    }
    let e = sym_eigen3(&cov);
    // Degenerate (collinear) when the two smallest eigenvalues are both ~0 relative to the spread.
    if e.values[1].is_nan() || e.values[1] <= 1e-12 * e.values[2].max(f64::MIN_POSITIVE) {
        return None;
    }
    let normal = e.vectors[0];
    Some(Plane {
        normal,
        d: -normal.dot(&c),
    })
}

/// Canonical sign: along `axis` if given, else along +z, then +y, then +x.
fn canonical(mut plane: Plane, axis: Option<&Vector3<f64>>) -> Plane {
    let s = match axis {
        Some(a) => plane.normal.dot(a),
        None => {
            let n = plane.normal;
            if n.z != 0.0 {
                n.z
            } else if n.y != 0.0 {
                n.y
            } else {
                n.x
            }
        }
    };
    if s < 0.0 {
        plane.normal = -plane.normal;
        plane.d = -plane.d;
    }
    plane
}

fn axis_ok(plane: &Plane, axis: Option<&(Vector3<f64>, f64)>) -> bool {
    match axis {
        Some((a, max_angle)) => plane.normal.dot(a).abs() >= max_angle.cos(),
        None => true,
    }
}

/// Number of points within `threshold` of the plane, computed in `f32` over the SoA.
fn count_inliers(soa: &Soa, plane: &Plane, threshold: f32) -> usize {
    let (a, b, c, d) = (
        plane.normal.x as f32,
        plane.normal.y as f32,
        plane.normal.z as f32,
        plane.d as f32,
    );
    soa.x
        .iter()
        .zip(&soa.y)
        .zip(&soa.z)
        .filter(|((x, y), z)| (a * **x + b * **y + c * **z + d).abs() <= threshold)
        .count()
}

fn collect_inliers(soa: &Soa, plane: &Plane, threshold: f64) -> Vec<usize> {
    let n = soa.x.len();
    let parts: Vec<Vec<usize>> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let lo = c * CHUNK;
            let hi = (lo + CHUNK).min(n);
            (lo..hi)
                .filter(|&i| {
                    let p = Vector3::new(soa.x[i] as f64, soa.y[i] as f64, soa.z[i] as f64);
                    (plane.normal.dot(&p) + plane.d).abs() <= threshold
                })
                .collect()
        })
        .collect();
    parts.into_iter().flatten().collect()
}

/// RANSAC plane segmentation, then least-squares refinement.
///
/// 1. Hypotheses: `ransac_n` distinct finite points drawn with `rand_pcg::Pcg64` seeded by
///    `seed`, in batches of 8, 16, 32 and then [`BATCH`]; each sample is fitted (exactly for 3 points, by PCA for
///    more), degenerate (collinear) samples and, with `axis`, planes too far from the axis are
///    skipped (they still count as iterations, as in Open3D).
/// 2. Each batch is scored in parallel: the number of points with `|n.p + d| <= threshold`
///    (inclusive as PCL's `SACSegmentation`; Open3D `segment_plane` uses `<`). The best is the
///    largest count, ties to the earliest hypothesis (Open3D breaks ties by RMSE; PCL by
///    order, as here).
/// 3. Early stop after a batch when `1 - (1 - w^n)^k >= probability` (`w` best inlier ratio, `k`
///    hypotheses so far), Open3D's criterion.
/// 4. Refinement (`refine_iterations` rounds): PCA plane of the inliers (centred covariance,
///    smallest eigenvector), inliers re-collected with the refined plane, as PCL's
///    `optimizeModelCoefficients`. A refinement that leaves the axis cone or loses inliers is
///    rejected (the previous plane is kept).
///
/// The returned normal points along `axis` if given, otherwise has a non-negative z component.
/// Returns `None` when no valid hypothesis exists (fewer than `ransac_n` finite points, all
/// samples degenerate or outside the axis cone, or invalid parameters). Deterministic for a
/// given seed on any thread count.
pub fn segment_plane_with(cloud: &PointCloud, options: &PlaneOptions) -> Option<PlaneFit> {
    let ransac_n = options.ransac_n;
    let threshold = options.distance_threshold;
    if ransac_n < 3 || !(threshold.is_finite() && threshold >= 0.0) {
        return None;
    }
    let mut soa = Soa {
        x: Vec::with_capacity(cloud.len()),
        y: Vec::with_capacity(cloud.len()),
        z: Vec::with_capacity(cloud.len()),
        index: Vec::with_capacity(cloud.len()),
    };
    for (i, p) in cloud.points.iter().enumerate() {
        if p.x.is_finite() && p.y.is_finite() && p.z.is_finite() {
            soa.x.push(p.x);
            soa.y.push(p.y);
            soa.z.push(p.z);
            soa.index.push(i);
        }
    }
    let n = soa.x.len();
    if n < ransac_n {
        return None;
    }
    let axis = options.axis.map(|(a, ang)| (a.normalize(), ang));
    let point = |i: usize| Vector3::new(soa.x[i] as f64, soa.y[i] as f64, soa.z[i] as f64);

    let mut rng = rand_pcg::Pcg64::seed_from_u64(options.seed);
    let mut best: Option<(usize, Plane)> = None;
    let mut done = 0usize;
    let mut batches = 0u32;
    let mut sample = Vec::with_capacity(ransac_n);
    while done < options.max_iterations {
        // Batches grow 8, 16, 32, then BATCH: an easy plane (a dominant table) stops after a
        // few dozen hypotheses instead of a full batch. The schedule is fixed, so the result
        // does not depend on threads.
        let batch = (8usize << batches.min(3))
            .min(BATCH)
            .min(options.max_iterations - done);
        batches += 1;
        // Draw and fit sequentially (cheap, and keeps the RNG stream independent of threads).
        let mut hypotheses: Vec<Plane> = Vec::with_capacity(batch);
        for _ in 0..batch {
            sample.clear();
            while sample.len() < ransac_n {
                let i = rng.random_range(0..n);
                if !sample.contains(&i) {
                    sample.push(i);
                }
            }
            let plane = if ransac_n == 3 {
                let (a, b, c) = (point(sample[0]), point(sample[1]), point(sample[2]));
                let nrm = (b - a).cross(&(c - a));
                let len = nrm.norm();
                // Reject near-collinear triples (sine of the angle below ~1e-6).
                if len <= 1e-6 * (b - a).norm() * (c - a).norm() || len == 0.0 {
                    None
                } else {
                    let normal = nrm / len;
                    Some(Plane {
                        normal,
                        d: -normal.dot(&a),
                    })
                }
            } else {
                fit_plane_lsq(sample.iter().map(|&i| point(i)))
            };
            if let Some(p) = plane
                && axis_ok(&p, axis.as_ref())
            {
                hypotheses.push(p);
            }
        }
        let counts: Vec<usize> = hypotheses
            .par_iter()
            .map(|h| count_inliers(&soa, h, threshold as f32))
            .collect();
        for (h, &c) in hypotheses.iter().zip(&counts) {
            if best.as_ref().is_none_or(|(bc, _)| c > *bc) {
                best = Some((c, *h));
            }
        }
        done += batch;
        if let Some((c, _)) = best
            && options.probability < 1.0
        {
            let w = c as f64 / n as f64;
            let p_good = w.powi(ransac_n as i32);
            if p_good >= 1.0 {
                break;
            }
            if p_good > 0.0 {
                let needed = (1.0 - options.probability).ln() / (1.0 - p_good).ln();
                if (done as f64) >= needed {
                    break;
                }
            }
        }
    }
    let (_, mut plane) = best?;
    let mut inliers = collect_inliers(&soa, &plane, threshold);
    for _ in 0..options.refine_iterations {
        let Some(refined) = fit_plane_lsq(inliers.iter().map(|&i| point(i))) else {
            break;
        };
        if !axis_ok(&refined, axis.as_ref()) {
            break;
        }
        let new_inliers = collect_inliers(&soa, &refined, threshold);
        if new_inliers.len() < inliers.len() {
            break;
        }
        let same = new_inliers == inliers;
        plane = refined;
        inliers = new_inliers;
        if same {
            break;
        }
    }
    let plane = canonical(plane, axis.as_ref().map(|(a, _)| a));
    Some(PlaneFit {
        plane,
        inliers: inliers.into_iter().map(|i| soa.index[i]).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;

    /// A tilted table (uniform noise +-2 mm) with two boxes on it and random clutter above.
    /// Returns the cloud, the true plane and the number of table points (the first ones).
    fn table_scene(seed: u64) -> (PointCloud, Plane, usize) {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let tilt = Rotation3::from_euler_angles(0.02, -0.015, 0.3);
        let normal = tilt * Vector3::z();
        let origin = Vector3::new(0.5, 0.1, -0.011);
        let to_world = |u: f64, v: f64, h: f64| -> Point3f {
            Point3f::from((tilt * Vector3::new(u, v, h) + origin).cast::<f32>())
        };
        let mut pts = vec![];
        let n_table = 20_000;
        for _ in 0..n_table {
            let u = rng.random_range(-0.2..0.2);
            let v = rng.random_range(-0.25..0.25);
            let h = rng.random_range(-0.002..0.002);
            pts.push(to_world(u, v, h));
        }
        // Boxes: points on the top faces and on the sides, at least 15 mm above the table.
        for (cu, cv, size, height) in [(0.05, 0.0, 0.04, 0.06), (-0.1, 0.1, 0.03, 0.03)] {
            for _ in 0..3000 {
                let face = rng.random_range(0..3);
                let a = rng.random_range(-size..size);
                let h = rng.random_range(0.015..height);
                let (u, v, hh) = match face {
                    0 => (cu + a, cv + rng.random_range(-size..size), height),
                    1 => (cu + size, cv + a, h),
                    _ => (cu + a, cv - size, h),
                };
                pts.push(to_world(u, v, hh));
            }
        }
        for _ in 0..2000 {
            pts.push(to_world(
                rng.random_range(-0.3..0.3),
                rng.random_range(-0.3..0.3),
                rng.random_range(0.02..0.4),
            ));
        }
        pts.push(Point3f::new(f32::NAN, 0.0, 0.0));
        let d = -normal.dot(&origin);
        (PointCloud::from_points(pts), Plane { normal, d }, n_table)
    }

    #[test]
    fn finds_noisy_table_under_objects() {
        let (cloud, truth, n_table) = table_scene(7);
        let fit = segment_plane(&cloud, 0.005, 3, 1000, 42).unwrap();
        let expected: Vec<usize> = (0..n_table).collect();
        assert_eq!(fit.inliers, expected);
        let angle = fit.plane.normal.dot(&truth.normal).clamp(-1.0, 1.0).acos();
        // 20k points with +-2 mm uniform noise over 0.4 x 0.5 m: the LSQ normal error is
        // ~1e-5 rad; 0.1 deg is the requirement.
        assert!(angle.to_degrees() < 0.1, "angle {} deg", angle.to_degrees());
        assert!((fit.plane.d - truth.d).abs() < 2e-4);
        assert!(fit.plane.normal.z > 0.0);
    }

    #[test]
    fn deterministic_and_seeded() {
        let (cloud, _, _) = table_scene(3);
        let a = segment_plane(&cloud, 0.005, 3, 200, 1);
        let b = segment_plane(&cloud, 0.005, 3, 200, 1);
        assert_eq!(a, b);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let c = one.install(|| segment_plane(&cloud, 0.005, 3, 200, 1));
        assert_eq!(a, c);
    }

    #[test]
    fn axis_constraint_selects_the_wall() {
        // A large wall (x = 0) and a smaller floor (z = 0): unconstrained RANSAC finds the
        // wall, the z-axis constraint the floor.
        let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
        let mut pts = vec![];
        for _ in 0..6000 {
            pts.push(Point3f::new(
                0.0,
                rng.random_range(-1.0..1.0),
                rng.random_range(0.05..1.0),
            ));
        }
        for _ in 0..3000 {
            pts.push(Point3f::new(
                rng.random_range(0.05..1.0),
                rng.random_range(-1.0..1.0),
                0.0,
            ));
        }
        let cloud = PointCloud::from_points(pts);
        let free = segment_plane(&cloud, 0.001, 3, 500, 9).unwrap();
        assert!(free.plane.normal.x.abs() > 0.999);
        assert_eq!(free.inliers.len(), 6000);
        let opts = PlaneOptions {
            distance_threshold: 0.001,
            max_iterations: 500,
            seed: 9,
            axis: Some((Vector3::z(), 10f64.to_radians())),
            ..Default::default()
        };
        let floor = segment_plane_with(&cloud, &opts).unwrap();
        assert!(floor.plane.normal.z > 0.999);
        assert_eq!(floor.inliers, (6000..9000).collect::<Vec<_>>());
    }

    #[test]
    fn degenerate_inputs() {
        let line = PointCloud::from_points(
            (0..100)
                .map(|i| Point3f::new(i as f32 * 0.01, 0.0, 0.0))
                .collect(),
        );
        assert!(segment_plane(&line, 0.01, 3, 100, 0).is_none());
        let two = PointCloud::from_points(vec![Point3f::origin(); 2]);
        assert!(segment_plane(&two, 0.01, 3, 100, 0).is_none());
        let (cloud, _, _) = table_scene(1);
        assert!(segment_plane(&cloud, f64::NAN, 3, 100, 0).is_none());
        // ransac_n > 3 also works.
        let fit = segment_plane(&cloud, 0.005, 5, 300, 0).unwrap();
        assert!(fit.inliers.len() >= 19_990);
    }
}
