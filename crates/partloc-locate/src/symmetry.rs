//! Near rotational symmetry of a model, and the search of the rotation about its axis.
//!
//! A part close to a surface of revolution (a flanged bushing with a small tab, a keyway or bolt
//! holes) fits a scan equally well at every rotation about its axis, except for those small
//! features. ICP barely moves along that direction (the surface gives it no gradient), so the
//! rotation it returns is wherever the global stage left it. The model's axis is found once; at
//! localization the rotations about it are swept and scored on the visible points with a
//! truncated residual that the small features dominate.

use nalgebra::{Point3, Unit, Vector3};
use partloc_cloud::KdTree;
use partloc_core::knn::NearestNeighbors;
use partloc_core::{Isometry3, Point3f, Vector3f};

/// An axis in the model frame about which the model is nearly symmetric.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SymmetryAxis {
    /// A point on the axis (model frame, metres).
    pub point: Point3<f64>,
    /// Its direction.
    pub direction: Unit<Vector3<f64>>,
    /// Mean distance (metres) of the model's points, rotated about the axis by the test angles,
    /// to the model: how far from exact the symmetry is.
    pub mean_deviation: f64,
}

impl SymmetryAxis {
    /// The model-frame rotation by `angle` (radians) about the axis.
    pub fn rotation(&self, angle: f64) -> Isometry3 {
        let r = nalgebra::UnitQuaternion::from_axis_angle(&self.direction, angle);
        let c = self.point.coords;
        // x -> R (x - c) + c
        Isometry3::from_parts(nalgebra::Translation3::from(c - r * c), r)
    }
}

/// Centroid and principal axes (eigenvectors of the covariance, as columns) of `points`.
fn principal_axes(points: &[Point3f]) -> (Vector3<f64>, nalgebra::Matrix3<f64>) {
    let n = points.len().max(1) as f64;
    let c = points
        .iter()
        .fold(Vector3::zeros(), |a, p| a + p.coords.cast::<f64>())
        / n;
    let mut cov = nalgebra::Matrix3::zeros();
    for p in points {
        let d = p.coords.cast::<f64>() - c;
        cov += d * d.transpose();
    }
    (c, (cov / n).symmetric_eigen().eigenvectors)
}

/// Rotations tested: none of them maps a part with 2-, 3-, 4- or 6-fold symmetry (a box, a
/// hexagonal nut, four bolt holes) onto itself, so only parts close to a surface of revolution
/// pass.
const TEST_ANGLES_DEG: [f64; 3] = [25.0, 50.0, 155.0];

/// Fits the axis of a surface of revolution to oriented points, starting from `axis`: on such a
/// surface every normal line meets the axis, so `(a x n_i) . (p_i - q) = 0` for the direction
/// `a` and a point `q` of the axis (Pottmann and Wallner, "Computational Line Geometry", the
/// normals of a surface of revolution form a linear complex). Gauss-Newton on the four degrees
/// of freedom of a line, with residuals truncated at `truncation` (metres) so that the features
/// that break the symmetry (a tab, holes) do not pull the axis.
fn fit_axis(
    points: &[Point3f],
    normals: &[Vector3f],
    axis: &SymmetryAxis,
    truncation: f64,
) -> SymmetryAxis {
    let mut a = axis.direction.into_inner();
    let mut q = axis.point.coords;
    for _ in 0..15 {
        // Orthonormal basis perpendicular to the current direction.
        let helper = if a.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let e1 = a.cross(&helper).normalize();
        let e2 = a.cross(&e1);
        let residual = |a: &Vector3<f64>, q: &Vector3<f64>, p: &Vector3<f64>, n: &Vector3<f64>| {
            a.cross(n).dot(&(p - q))
        };
        let mut jtj = nalgebra::Matrix4::<f64>::zeros();
        let mut jtr = nalgebra::Vector4::<f64>::zeros();
        let h = 1e-6;
        for (p, n) in points.iter().zip(normals) {
            let p = p.coords.cast::<f64>();
            let n = n.cast::<f64>();
            let r = residual(&a, &q, &p, &n);
            if r.abs() > truncation {
                continue;
            }
            // Derivatives along (a + u e1 + v e2, q + s e1 + t e2), analytic in q, numeric in a.
            let du = (residual(&(a + e1 * h), &q, &p, &n) - r) / h;
            let dv = (residual(&(a + e2 * h), &q, &p, &n) - r) / h;
            let ds = -a.cross(&n).dot(&e1);
            let dt = -a.cross(&n).dot(&e2);
            let j = nalgebra::Vector4::new(du, dv, ds, dt);
            jtj += j * j.transpose();
            jtr += j * r;
        }
        let Some(step) = (jtj + nalgebra::Matrix4::identity() * 1e-12)
            .lu()
            .solve(&(-jtr))
        else {
            break;
        };
        a = (a + e1 * step[0] + e2 * step[1]).normalize();
        q += e1 * step[2] + e2 * step[3];
        if step.norm() < 1e-9 {
            break;
        }
    }
    // Keep the axis point nearest the old one (any point of the line will do).
    let q = q + a * a.dot(&(axis.point.coords - q));
    SymmetryAxis {
        point: Point3::from(q),
        direction: Unit::new_normalize(a),
        mean_deviation: axis.mean_deviation,
    }
}

/// Mean nearest-point distance of `points` rotated about `axis` by the worst of the test
/// angles; stops early above `limit`.
fn deviation(points: &[Point3f], tree: &KdTree, axis: &SymmetryAxis, limit: f64) -> f64 {
    let mut worst = 0.0f64;
    for deg in TEST_ANGLES_DEG {
        let t = axis.rotation(deg.to_radians()).cast::<f32>();
        let mut sum = 0.0f64;
        for p in points {
            if let Some(nb) = tree.nearest(&(t * p)) {
                sum += (nb.dist2 as f64).sqrt();
            }
        }
        worst = worst.max(sum / points.len() as f64);
        if worst > limit {
            break;
        }
    }
    worst
}

/// The axis of near rotational symmetry of oriented `points` (a uniform surface sampling), if
/// any: starting from each principal axis through the centroid, the axis fitted to the normals
/// (see `fit_axis`) about which every test rotation moves the points by a mean nearest-point
/// distance below `tolerance` (metres).
pub fn near_symmetry_axis(
    points: &[Point3f],
    normals: &[Vector3f],
    tolerance: f64,
) -> Option<SymmetryAxis> {
    if points.len() < 20 {
        return None;
    }
    let (c, axes) = principal_axes(points);
    if normals.len() != points.len() {
        return None;
    }
    let tree = KdTree::new(points).ok()?;
    let size = partloc_core::cloud::Aabb::from_points(points.iter())?.diagonal() as f64;
    let mut best: Option<SymmetryAxis> = None;
    for k in 0..3 {
        let direction = Unit::new_normalize(axes.column(k).into_owned());
        let start = SymmetryAxis {
            point: Point3::from(c),
            direction,
            mean_deviation: 0.0,
        };
        let mut axis = fit_axis(points, normals, &start, 0.02 * size);
        let worst = deviation(points, &tree, &axis, tolerance);
        axis.mean_deviation = worst;
        if worst <= tolerance && best.is_none_or(|b| worst < b.mean_deviation) {
            best = Some(axis);
        }
    }
    best
}

/// Half and quarter turns about the principal axes (through the centroid) of `points` that map
/// them onto themselves within a mean nearest-point distance of `tolerance` (metres): the poses
/// a scan of a box-like part may not tell apart from the true one.
pub fn near_self_symmetries(points: &[Point3f], tolerance: f64) -> Vec<Isometry3> {
    if points.len() < 20 {
        return Vec::new();
    }
    let n = points.len() as f64;
    let (c, axes) = principal_axes(points);
    let Ok(tree) = KdTree::new(points) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for k in 0..3 {
        let axis = SymmetryAxis {
            point: Point3::from(c),
            direction: Unit::new_normalize(axes.column(k).into_owned()),
            mean_deviation: 0.0,
        };
        for deg in [90.0f64, 180.0, 270.0] {
            let t = axis.rotation(deg.to_radians());
            let t32 = t.cast::<f32>();
            let mut sum = 0.0f64;
            for p in points {
                if let Some(nb) = tree.nearest(&(t32 * p)) {
                    sum += (nb.dist2 as f64).sqrt();
                }
            }
            if sum / n <= tolerance {
                out.push(t);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Oriented points on a cylinder of radius `r`, height `h` (axis z, shifted off the
    /// origin), with an optional tab.
    fn cylinder(r: f32, h: f32, tab: bool) -> (Vec<Point3f>, Vec<Vector3f>) {
        let mut pts = Vec::new();
        let mut nrm = Vec::new();
        let o = Vector3f::new(0.01, -0.02, 0.005);
        for i in 0..120 {
            let a = i as f32 / 120.0 * std::f32::consts::TAU;
            for j in 0..30 {
                let z = h * j as f32 / 29.0;
                pts.push(Point3f::new(r * a.cos(), r * a.sin(), z) + o);
                nrm.push(Vector3f::new(a.cos(), a.sin(), 0.0));
            }
        }
        if tab {
            for i in 0..20 {
                for j in 0..10 {
                    pts.push(
                        Point3f::new(r + 0.002 * i as f32 / 2.0, -0.005 + 0.001 * j as f32, 0.0)
                            + o,
                    );
                    nrm.push(Vector3f::new(0.0, 0.0, -1.0));
                }
            }
        }
        (pts, nrm)
    }

    #[test]
    fn cylinder_axis_is_found() {
        let (pts, nrm) = cylinder(0.03, 0.05, false);
        let axis = near_symmetry_axis(&pts, &nrm, 0.001).unwrap();
        assert!(axis.direction.z.abs() > 0.999_99, "{axis:?}");
        // Through the shifted centre.
        let off = axis.point.coords - nalgebra::Vector3::new(0.01, -0.02, 0.005);
        assert!(off.xy().norm() < 1e-5, "{axis:?}");
    }

    #[test]
    fn a_small_tab_keeps_the_near_symmetry() {
        let (pts, nrm) = cylinder(0.03, 0.05, true);
        let axis = near_symmetry_axis(&pts, &nrm, 0.002).unwrap();
        // The tab moves the centroid and the principal axes; the normals' axis stays.
        assert!(axis.direction.z.abs() > 0.999_9, "{axis:?}");
        let off = axis.point.coords - nalgebra::Vector3::new(0.01, -0.02, 0.005);
        assert!(off.xy().norm() < 1e-4, "{axis:?}");
    }

    #[test]
    fn a_box_is_not_near_symmetric() {
        let mut pts = Vec::new();
        let mut nrm = Vec::new();
        for i in 0..40 {
            for j in 0..20 {
                let (u, v) = (i as f32 / 39.0, j as f32 / 19.0);
                pts.push(Point3f::new(0.08 * u, 0.04 * v, 0.0));
                nrm.push(-Vector3f::z());
                pts.push(Point3f::new(0.08 * u, 0.04 * v, 0.03));
                nrm.push(Vector3f::z());
                pts.push(Point3f::new(0.08 * u, 0.0, 0.03 * v));
                nrm.push(-Vector3f::y());
                pts.push(Point3f::new(0.08 * u, 0.04, 0.03 * v));
                nrm.push(Vector3f::y());
            }
        }
        assert!(near_symmetry_axis(&pts, &nrm, 0.002).is_none());
    }

    #[test]
    fn a_box_has_its_half_turns_as_self_symmetries() {
        // A 8 x 4 x 3 box: half turns about its three axes map it onto itself, quarter turns
        // do not.
        let mut pts = Vec::new();
        let (a, b, c) = (0.08f32, 0.04f32, 0.03f32);
        for i in 0..=40 {
            for j in 0..=20 {
                let (u, v) = (i as f32 / 40.0, j as f32 / 20.0);
                for z in [0.0, c] {
                    pts.push(Point3f::new(a * u, b * v, z));
                }
                for y in [0.0, b] {
                    pts.push(Point3f::new(a * u, y, c * v));
                }
                for x in [0.0, a] {
                    pts.push(Point3f::new(x, b * u, c * v));
                }
            }
        }
        let s = near_self_symmetries(&pts, 0.002);
        assert_eq!(s.len(), 3, "{s:?}");
        for t in &s {
            let angle = t.rotation.angle().to_degrees();
            assert!((angle - 180.0).abs() < 1e-6, "{angle}");
        }
    }

    #[test]
    fn rotation_about_an_offset_axis_keeps_the_axis_points() {
        let axis = SymmetryAxis {
            point: Point3::new(0.1, 0.2, 0.3),
            direction: Vector3::y_axis(),
            mean_deviation: 0.0,
        };
        let t = axis.rotation(1.0);
        let on = Point3::new(0.1, 0.7, 0.3);
        assert!((t * on - on).norm() < 1e-12);
        let off = Point3::new(0.2, 0.2, 0.3);
        assert!(((t * off) - axis.point).norm() - 0.1 < 1e-12);
    }
}
