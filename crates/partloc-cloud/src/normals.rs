//! Surface normals by PCA of local neighbourhoods (Hoppe et al. 1992; PCL `NormalEstimation`,
//! Open3D `estimate_normals`).

use nalgebra::{Matrix3, Vector3};
use partloc_core::{Point3f, PointCloud, Vector3f};
use rayon::prelude::*;

use crate::batch::{BatchNeighbors, Search};
use crate::eigen3::sym_eigen3;

/// Neighbourhood used for each point (the point itself is included, as in PCL and Open3D):
/// `Knn(k)`, `Radius(r)` or `Hybrid { radius, max_nn }` (Open3D's search parameters).
pub type NormalSearch = Search;

/// Normal used where it cannot be estimated (fewer than 3 neighbours or a degenerate
/// neighbourhood): `+z`, Open3D's choice (PCL writes NaN instead).
pub const FALLBACK_NORMAL: Vector3f = Vector3f::new(0.0, 0.0, 1.0);

/// Normal and curvature of one neighbourhood: the eigenvector of the smallest eigenvalue of the
/// centred covariance (two-pass in `f64`, closed-form solver) and the surface variation
/// `lambda_0 / (lambda_0 + lambda_1 + lambda_2)` (Pauly et al. 2002; PCL's `curvature`).
/// `None` below 3 points or for a zero or non-finite covariance.
pub fn pca_normal(points: &[Point3f], neighbors: &[u32]) -> Option<(Vector3<f64>, f64)> {
    if neighbors.len() < 3 {
        return None;
    }
    // Accumulate relative to the first neighbour: keeps f64 sums exact-ish far from the origin.
    let origin = points[neighbors[0] as usize].coords.cast::<f64>();
    let mut mean = Vector3::<f64>::zeros();
    for n in neighbors {
        mean += points[*n as usize].coords.cast::<f64>() - origin;
    }
    mean /= neighbors.len() as f64;
    let mut cov = Matrix3::<f64>::zeros();
    for n in neighbors {
        let d = points[*n as usize].coords.cast::<f64>() - origin - mean;
        // Upper triangle only; the solver reads nothing else.
        cov[(0, 0)] += d.x * d.x;
        cov[(0, 1)] += d.x * d.y;
        cov[(0, 2)] += d.x * d.z;
        cov[(1, 1)] += d.y * d.y;
        cov[(1, 2)] += d.y * d.z;
        cov[(2, 2)] += d.z * d.z;
    }
    let e = sym_eigen3(&cov);
    let total = e.values[0] + e.values[1] + e.values[2];
    if !(total.is_finite() && total > 0.0) || e.values[1] <= 0.0 {
        // All points equal, or collinear: no plane.
        return None;
    }
    Some((e.vectors[0], (e.values[0].max(0.0) / total)))
}

/// Normals and curvatures of every point of `cloud` (see [`estimate_normals`]).
///
/// Curvature is the surface variation `lambda_0 / sum(lambda)` in `[0, 1/3]`; 0 where the
/// normal is the fallback. Non-finite points get NaN normals and curvature, and so does every
/// point when `index` does not hold exactly `cloud.len()` points (it must be built from
/// `cloud.points`).
pub fn estimate_normals_with_curvature(
    cloud: &PointCloud,
    index: &impl BatchNeighbors,
    search: NormalSearch,
) -> (Vec<Vector3f>, Vec<f32>) {
    let points = &cloud.points;
    if index.len() != points.len() {
        // An index over other points would refer to the wrong (or missing) points.
        return (
            vec![Vector3f::repeat(f32::NAN); points.len()],
            vec![f32::NAN; points.len()],
        );
    }
    let lists = index.neighbor_sets(points, search);
    let out: Vec<(Vector3f, f32)> = points
        .par_iter()
        .enumerate()
        .with_min_len(512)
        .map(|(i, p)| {
            if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
                return (Vector3f::repeat(f32::NAN), f32::NAN);
            }
            match pca_normal(points, lists.get(i).0) {
                Some((n, c)) => {
                    // PCL's default viewpoint (the origin): n . (0 - p) >= 0.
                    let n = if n.dot(&p.coords.cast::<f64>()) > 0.0 {
                        -n
                    } else {
                        n
                    };
                    (n.cast::<f32>(), c as f32)
                }
                None => (FALLBACK_NORMAL, 0.0),
            }
        })
        .collect();
    out.into_iter().unzip()
}

/// Normals of every point of `cloud` by PCA of its neighbourhood in `index` (which must be
/// built from `cloud.points`).
///
/// Semantics: as PCL `NormalEstimation` and Open3D `estimate_normals` (neighbourhood includes
/// the point itself; normal = smallest-eigenvalue eigenvector of the covariance, computed here
/// centred in `f64` with a closed-form solver). Orientation: flipped towards the origin of the
/// cloud's frame, PCL's default viewpoint (Open3D leaves the sign to its solver); call
/// [`orient_normals_towards`] with the real sensor position. With fewer than 3 neighbours or a
/// degenerate (collinear or coincident) neighbourhood the normal is [`FALLBACK_NORMAL`]
/// (Open3D's (0, 0, 1)); non-finite points get NaN normals. Deterministic, parallel.
pub fn estimate_normals(
    cloud: &PointCloud,
    index: &impl BatchNeighbors,
    search: NormalSearch,
) -> Vec<Vector3f> {
    estimate_normals_with_curvature(cloud, index, search).0
}

/// Flips each normal so that it points towards `viewpoint`: afterwards
/// `n . (viewpoint - p) >= 0` (PCL `flipNormalTowardsViewpoint`; Open3D
/// `orient_normals_towards_camera_location`). Normals perpendicular to the view ray are left as
/// they are; non-finite ones too.
pub fn orient_normals_towards(points: &[Point3f], normals: &mut [Vector3f], viewpoint: Point3f) {
    normals
        .par_iter_mut()
        .zip(points.par_iter())
        .with_min_len(4096)
        .for_each(|(n, p)| {
            if n.dot(&(viewpoint - p)) < 0.0 {
                *n = -*n;
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::KdTree;
    use nalgebra::Rotation3;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn plane_normals_exact_and_oriented() {
        let r = Rotation3::from_euler_angles(0.4, -0.3, 0.2);
        let normal = r * Vector3::z();
        let mut pts = vec![];
        for i in 0..30 {
            for j in 0..30 {
                let q = r * Vector3::new(i as f64 * 0.004, j as f64 * 0.004, 0.0)
                    + Vector3::new(0.4, 0.0, 0.1);
                pts.push(Point3f::from(q.cast::<f32>()));
            }
        }
        let cloud = PointCloud::from_points(pts);
        let tree = KdTree::new(&cloud.points).unwrap();
        for search in [
            NormalSearch::Knn(10),
            NormalSearch::Radius(0.01),
            NormalSearch::Hybrid {
                radius: 0.012,
                max_nn: 30,
            },
        ] {
            let (ns, curv) = estimate_normals_with_curvature(&cloud, &tree, search);
            for (i, n) in ns.iter().enumerate() {
                let n = n.cast::<f64>();
                // f32 storage of points and normals limits the angle to ~1e-6 rad.
                assert!(n.cross(&normal).norm() < 1e-5, "{search:?} {n}");
                // Towards the origin.
                assert!(n.dot(&-cloud.points[i].coords.cast::<f64>()) >= 0.0);
                assert!(curv[i] < 1e-6);
            }
        }
    }

    #[test]
    fn sphere_normals_radial_within_1_deg() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
        let centre = Vector3::new(0.5, 0.1, 0.2);
        let radius = 0.05;
        // Fibonacci sphere: evenly spread points, so that neighbourhoods are balanced (a PCA
        // normal is radial at the neighbourhood centroid, which for random sampling sits up to
        // ~1 mm beside the point, i.e. ~1.5 deg on this sphere).
        let n_pts = 20000;
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        let mut pts = vec![];
        for i in 0..n_pts {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n_pts as f64;
            let rho = (1.0 - z * z).sqrt();
            let phi = golden * i as f64;
            let v = Vector3::new(rho * phi.cos(), rho * phi.sin(), z);
            // 0.01 mm radial noise (low noise).
            let r = radius + rng.random_range(-1e-5..1e-5);
            pts.push(Point3f::from((centre + v * r).cast::<f32>()));
        }
        let cloud = PointCloud::from_points(pts);
        let tree = KdTree::new(&cloud.points).unwrap();
        let mut ns = estimate_normals(&cloud, &tree, NormalSearch::Knn(30));
        // Orient outwards: the viewpoint far out along each radial direction is not one point,
        // so orient towards the centre and negate.
        orient_normals_towards(&cloud.points, &mut ns, Point3f::from(centre.cast::<f32>()));
        let mut worst = 0.0f64;
        for (p, n) in cloud.points.iter().zip(&ns) {
            let radial = (p.coords.cast::<f64>() - centre).normalize();
            let ang = (-n.cast::<f64>()).dot(&radial).clamp(-1.0, 1.0).acos();
            worst = worst.max(ang.to_degrees());
        }
        assert!(worst < 1.0, "worst {worst} deg");
    }

    #[test]
    fn fallback_and_nan() {
        let pts = vec![
            Point3f::new(0.0, 0.0, 0.0),
            Point3f::new(1.0, 0.0, 0.0),
            Point3f::new(f32::NAN, 0.0, 0.0),
            Point3f::new(5.0, 5.0, 5.0),
            Point3f::new(5.0, 5.0, 5.01),
        ];
        let cloud = PointCloud::from_points(pts);
        let tree = KdTree::new(&cloud.points).unwrap();
        let ns = estimate_normals(&cloud, &tree, NormalSearch::Radius(0.5));
        assert_eq!(ns[0], FALLBACK_NORMAL);
        assert!(ns[2].x.is_nan());
        assert_eq!(ns[3], FALLBACK_NORMAL);
        // Collinear neighbourhood: fallback too.
        let line =
            PointCloud::from_points((0..10).map(|i| Point3f::new(i as f32, 0.0, 0.0)).collect());
        let tree = KdTree::new(&line.points).unwrap();
        let ns = estimate_normals(&line, &tree, NormalSearch::Knn(5));
        assert!(ns.iter().all(|n| *n == FALLBACK_NORMAL));
    }

    #[test]
    fn orientation_flips_away_normals() {
        let pts = vec![Point3f::new(0.0, 0.0, 0.0), Point3f::new(1.0, 0.0, 0.0)];
        let mut ns = vec![Vector3f::new(0.0, 0.0, -1.0), Vector3f::new(-1.0, 0.0, 0.0)];
        orient_normals_towards(&pts, &mut ns, Point3f::new(0.0, 0.0, 2.0));
        assert_eq!(ns[0], Vector3f::new(0.0, 0.0, 1.0));
        // (viewpoint - p) = (-1, 0, 2): (-1, 0, 0) already faces it.
        assert_eq!(ns[1], Vector3f::new(-1.0, 0.0, 0.0));
        let mut ns2 = vec![Vector3f::new(0.0, 0.0, 1.0), Vector3f::new(1.0, 0.0, 0.0)];
        orient_normals_towards(&pts, &mut ns2, Point3f::new(0.0, 0.0, -2.0));
        assert_eq!(ns2[0], Vector3f::new(0.0, 0.0, -1.0));
        assert_eq!(ns2[1], Vector3f::new(-1.0, 0.0, 0.0));
    }

    #[test]
    fn deterministic_across_thread_counts() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(2);
        let pts: Vec<Point3f> = (0..5000)
            .map(|_| {
                Point3f::new(
                    rng.random_range(0.0..0.2),
                    rng.random_range(0.0..0.2),
                    rng.random_range(0.0..0.01),
                )
            })
            .collect();
        let cloud = PointCloud::from_points(pts);
        let tree = KdTree::new(&cloud.points).unwrap();
        let s = NormalSearch::Hybrid {
            radius: 0.01,
            max_nn: 20,
        };
        let a = estimate_normals_with_curvature(&cloud, &tree, s);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let b = one.install(|| estimate_normals_with_curvature(&cloud, &tree, s));
        assert_eq!(a, b);
    }
}
