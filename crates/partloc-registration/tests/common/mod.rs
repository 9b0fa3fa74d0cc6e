//! Synthetic data with known truth for the registration tests.
#![allow(dead_code)]

pub mod grid;

use nalgebra::{Point3, UnitQuaternion, Vector3};
use partloc_core::{Isometry3, Point3f, Vector3f};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

pub fn rng(seed: u64) -> Pcg64 {
    Pcg64::seed_from_u64(seed)
}

/// Standard normal sample (Box–Muller).
pub fn gaussian(rng: &mut Pcg64) -> f64 {
    let u1: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
    let u2: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Uniformly distributed unit vector.
pub fn random_unit(rng: &mut Pcg64) -> Vector3<f64> {
    loop {
        let v = Vector3::new(gaussian(rng), gaussian(rng), gaussian(rng));
        let n = v.norm();
        if n > 1e-6 {
            return v / n;
        }
    }
}

/// A rigid transform rotating by exactly `angle` radians about a random axis and translating
/// by exactly `distance` metres in a random direction.
pub fn random_transform(rng: &mut Pcg64, angle: f64, distance: f64) -> Isometry3 {
    let axis = random_unit(rng);
    let dir = random_unit(rng);
    Isometry3::from_parts(
        (dir * distance).into(),
        UnitQuaternion::from_scaled_axis(axis * angle),
    )
}

/// A sampled surface: points with outward unit normals.
#[derive(Debug, Clone)]
pub struct Surface {
    pub points: Vec<Point3f>,
    pub normals: Vec<Vector3f>,
}

impl Surface {
    pub fn transformed(&self, t: &Isometry3) -> Surface {
        Surface {
            points: self
                .points
                .iter()
                .map(|p| (t * p.cast::<f64>()).cast::<f32>())
                .collect(),
            normals: self
                .normals
                .iter()
                .map(|n| (t.rotation * n.cast::<f64>()).cast::<f32>())
                .collect(),
        }
    }

    /// Adds isotropic Gaussian noise of `sigma` metres to the points (normals unchanged).
    pub fn with_noise(&self, rng: &mut Pcg64, sigma: f64) -> Surface {
        let mut s = self.clone();
        for p in &mut s.points {
            let e = Vector3::new(gaussian(rng), gaussian(rng), gaussian(rng)) * sigma;
            *p = (p.cast::<f64>() + e).cast::<f32>();
        }
        s
    }

    /// Keeps the points for which `keep` is true (a partial view).
    pub fn crop(&self, keep: impl Fn(&Point3f) -> bool) -> Surface {
        let idx: Vec<usize> = (0..self.points.len())
            .filter(|&i| keep(&self.points[i]))
            .collect();
        Surface {
            points: idx.iter().map(|&i| self.points[i]).collect(),
            normals: idx.iter().map(|&i| self.normals[i]).collect(),
        }
    }

    /// Appends `n` points uniformly distributed in the bounding box grown by `margin`, with
    /// random normals.
    pub fn with_uniform_outliers(&self, rng: &mut Pcg64, n: usize, margin: f32) -> Surface {
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for p in &self.points {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k] - margin);
                hi[k] = hi[k].max(p[k] + margin);
            }
        }
        let mut s = self.clone();
        for _ in 0..n {
            s.points.push(Point3f::new(
                rng.random_range(lo[0]..hi[0]),
                rng.random_range(lo[1]..hi[1]),
                rng.random_range(lo[2]..hi[2]),
            ));
            s.normals.push(random_unit(rng).cast::<f32>());
        }
        s
    }
}

/// Samples `n` points uniformly (by area) on the surface of an asymmetric part: a box
/// 120 x 80 x 40 mm with a cylinder (radius 18 mm, height 50 mm) standing off-centre on its top
/// face and a smaller one (radius 8 mm, height 25 mm) on its +x side. No rotation maps the part
/// onto itself.
pub fn sample_part(rng: &mut Pcg64, n: usize) -> Surface {
    let (bx, by, bz) = (0.12, 0.08, 0.04);
    let (c1x, c1y, c1r, c1h) = (0.035, 0.025, 0.018, 0.05);
    // Side cylinder: axis +x from the face x = bx, centred at (y, z) = (0.055, 0.02).
    let (c2y, c2z, c2r, c2h) = (0.055, 0.02, 0.008, 0.025);
    let faces: [f64; 10] = [
        by * bz,                           // x = 0
        by * bz,                           // x = bx (minus side cylinder foot)
        bx * bz,                           // y = 0
        bx * bz,                           // y = by
        bx * by,                           // z = 0
        bx * by,                           // z = bz (minus big cylinder foot)
        std::f64::consts::TAU * c1r * c1h, // big cylinder side
        std::f64::consts::PI * c1r * c1r,  // big cylinder top cap
        std::f64::consts::TAU * c2r * c2h, // small cylinder side
        std::f64::consts::PI * c2r * c2r,  // small cylinder end cap
    ];
    let total: f64 = faces.iter().sum();
    let mut points = Vec::with_capacity(n);
    let mut normals = Vec::with_capacity(n);
    while points.len() < n {
        let mut u = rng.random_range(0.0..total);
        let mut face = 0;
        while face < faces.len() - 1 && u >= faces[face] {
            u -= faces[face];
            face += 1;
        }
        let a: f64 = rng.random_range(0.0..1.0);
        let b: f64 = rng.random_range(0.0..1.0);
        let disc = |rng: &mut Pcg64, r: f64| loop {
            let x: f64 = rng.random_range(-r..r);
            let y: f64 = rng.random_range(-r..r);
            if x * x + y * y <= r * r {
                return (x, y);
            }
        };
        let (p, nrm) = match face {
            0 => (
                Point3::new(0.0, a * by, b * bz),
                Vector3::new(-1.0, 0.0, 0.0),
            ),
            1 => {
                let (y, z) = (a * by, b * bz);
                if (y - c2y).powi(2) + (z - c2z).powi(2) < c2r * c2r {
                    continue;
                }
                (Point3::new(bx, y, z), Vector3::new(1.0, 0.0, 0.0))
            }
            2 => (
                Point3::new(a * bx, 0.0, b * bz),
                Vector3::new(0.0, -1.0, 0.0),
            ),
            3 => (Point3::new(a * bx, by, b * bz), Vector3::new(0.0, 1.0, 0.0)),
            4 => (
                Point3::new(a * bx, b * by, 0.0),
                Vector3::new(0.0, 0.0, -1.0),
            ),
            5 => {
                let (x, y) = (a * bx, b * by);
                if (x - c1x).powi(2) + (y - c1y).powi(2) < c1r * c1r {
                    continue;
                }
                (Point3::new(x, y, bz), Vector3::new(0.0, 0.0, 1.0))
            }
            6 => {
                let phi = a * std::f64::consts::TAU;
                let (c, s) = (phi.cos(), phi.sin());
                (
                    Point3::new(c1x + c1r * c, c1y + c1r * s, bz + b * c1h),
                    Vector3::new(c, s, 0.0),
                )
            }
            7 => {
                let (x, y) = disc(rng, c1r);
                (
                    Point3::new(c1x + x, c1y + y, bz + c1h),
                    Vector3::new(0.0, 0.0, 1.0),
                )
            }
            8 => {
                let phi = a * std::f64::consts::TAU;
                let (c, s) = (phi.cos(), phi.sin());
                (
                    Point3::new(bx + b * c2h, c2y + c2r * c, c2z + c2r * s),
                    Vector3::new(0.0, c, s),
                )
            }
            _ => {
                let (y, z) = disc(rng, c2r);
                (
                    Point3::new(bx + c2h, c2y + y, c2z + z),
                    Vector3::new(1.0, 0.0, 0.0),
                )
            }
        };
        // Centre the part roughly on the origin so that rotations do not swing it far away.
        let p = p - Vector3::new(0.06, 0.04, 0.03);
        points.push(p.cast::<f32>());
        normals.push(nrm.cast::<f32>());
    }
    Surface { points, normals }
}

/// Rotation angle (rad) and translation distance (m) between two poses.
pub fn pose_error(a: &Isometry3, b: &Isometry3) -> (f64, f64) {
    partloc_core::transform::pose_error(a, b)
}

/// Synthetic 33-D descriptors with a controlled share of wrong matches.
///
/// Every target point gets a random descriptor (uniform in `[0, 1]^33`, so two of them are
/// ~2.3 apart). Source points whose true partner `j` (the target point nearest to
/// `truth * s_i`, if within `partner_distance`) exists get `f_t[j]` plus Gaussian noise of 0.03
/// per component (~0.17 in norm: the nearest descriptor is then `j`) with the probability that
/// makes `1 - outlier_ratio` of ALL source points such true matches (when enough have partners);
/// every other source point gets a fresh random descriptor, which matches an arbitrary target
/// point. Returns `(source_features, target_features)`.
pub fn synthetic_descriptors(
    rng: &mut Pcg64,
    source: &[Point3f],
    target_index: &impl partloc_core::knn::NearestNeighbors,
    num_target: usize,
    truth: &Isometry3,
    partner_distance: f64,
    outlier_ratio: f64,
) -> (Vec<[f32; 33]>, Vec<[f32; 33]>) {
    let random =
        |rng: &mut Pcg64| -> [f32; 33] { std::array::from_fn(|_| rng.random_range(0.0..1.0)) };
    let target: Vec<[f32; 33]> = (0..num_target).map(|_| random(rng)).collect();
    let partners: Vec<Option<usize>> = source
        .iter()
        .map(|p| {
            let q = (truth * p.cast::<f64>()).cast::<f32>();
            target_index
                .nearest(&q)
                .filter(|n| (n.dist2 as f64) <= partner_distance * partner_distance)
                .map(|n| n.index)
        })
        .collect();
    let with_partner = partners.iter().flatten().count().max(1);
    let p_true = ((1.0 - outlier_ratio) * source.len() as f64 / with_partner as f64).min(1.0);
    let source = partners
        .iter()
        .map(|partner| match partner {
            Some(j) if rng.random_range(0.0..1.0) < p_true => {
                let n = partloc_core::knn::Neighbor {
                    index: *j,
                    dist2: 0.0,
                };
                let mut f = target[n.index];
                for v in &mut f {
                    *v += (0.03 * gaussian(rng)) as f32;
                }
                f
            }
            _ => random(rng),
        })
        .collect();
    (source, target)
}
