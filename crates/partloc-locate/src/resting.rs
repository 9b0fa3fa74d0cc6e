//! Stable resting poses of a rigid part on a plane, and pose hypotheses from them.
//!
//! A part lying on a table rests on a face of its convex hull (the hull's faces are the only
//! planes that touch the part without cutting it), and only on a face whose support polygon holds
//! the vertical projection of its centre of mass (the quasi-static stability condition; see e.g.
//! Wiegley, Goldberg, Peshkin, Brokowski, "A complete algorithm for designing passive fences to
//! orient parts", 1996, Sec. 2, and the "stable placements" of Moll & Erdmann, 2002). Such a
//! pose is fixed up to the rotation about the table normal and the position on the table: with
//! the table plane known from the scene, a sweep over that rotation (3 degrees of freedom, not 6)
//! finds placements that the point pair voting misses when the part shows the sensor only a thin
//! face (a relay standing on its narrow end).
//!
//! [`resting_poses`] computes the poses once per model (cached on the model); `hypotheses`
//! puts each onto the scene's table over each search target, sweeps the rotation about the table
//! normal and returns the best few placements by a cheap truncated chamfer cost, for the same
//! coarse ICP, refinement and decision as the voting's hypotheses.

use crate::model::{Model, grid_representatives};
use crate::scene::Scene;
use crate::visibility::visible_points;
use nalgebra::{Point2, Point3, Translation3, UnitQuaternion, Vector2, Vector3};
use partloc_core::knn::NearestNeighbors;
use partloc_core::{Isometry3, Point3f, Vector3f};
use rayon::prelude::*;

/// Hull triangles whose normals are within this angle of a face's first (largest) triangle are
/// one face: a sampled planar face's hull is a fan of nearly coplanar triangles, and the voxel
/// grid's averaging tilts the triangles along its border by a few degrees.
const MERGE_ANGLE_DEG: f64 = 5.0;
/// Two resting poses whose support normals are within this angle are the same placement (a
/// sliver cluster next to a large face sees the large face's points as its support); the one
/// with the larger support polygon is kept.
const SAME_POSE_ANGLE_DEG: f64 = 2.0 * MERGE_ANGLE_DEG;
/// Hull vertices within this fraction of the part's diameter of the support plane are its
/// contact points (a little more than the dense grid's rounding of edges and corners).
const CONTACT_TOLERANCE: f64 = 0.01;
/// A placement that a tilt below this angle topples (the centre of mass almost above an edge of
/// the support polygon) is not a resting pose: a placed part would not stay there, and the
/// centre of mass is only estimated (the centroid of the surface samples).
const MIN_TIPPING_DEG: f64 = 3.0;
/// At most this many resting poses per model, most stable first (a curved part has many hull
/// faces; each sweep costs time).
const MAX_POSES: usize = 12;
/// Nearest-point shifts along the table of each refined placement.
const SHIFTS: usize = 2;
/// At most this many target points score a placement.
const MAX_TARGET_SAMPLES: usize = 64;

/// One stable placement of a part on a plane.
#[derive(Debug, Clone, PartialEq)]
pub struct RestingPose {
    /// Model frame to the rest frame: the plane is `z = 0` with the part above it (`z >= 0`),
    /// the support face on the plane and the centre of mass on the `z` axis.
    pub rest_from_model: Isometry3,
    /// Outward unit normal of the support face (model frame): it points into the table.
    pub face_normal: Vector3<f64>,
    /// The part's height standing this way: its extent along the face normal (metres).
    pub height: f64,
    /// Area of the support polygon (square metres).
    pub support_area: f64,
    /// The smallest tilt about an edge of the support polygon that brings the centre of mass
    /// above that edge (radians): how stable the placement is.
    pub tipping_angle: f64,
}

/// The stable resting poses of a part given by points on its surface (model frame), most stable
/// (largest tipping angle) first, at most `MAX_POSES` (12). The centre of mass is taken as the
/// centroid of the points (uniform surface samples: a thin-walled part's centre, and close to a
/// solid convex part's). Empty when the points span no volume.
pub fn resting_poses(points: &[Point3f]) -> Vec<RestingPose> {
    let pts: Vec<Vector3<f64>> = points
        .iter()
        .filter(|p| p.coords.iter().all(|c| c.is_finite()))
        .map(|p| p.coords.cast::<f64>())
        .collect();
    if pts.len() < 4 {
        return Vec::new();
    }
    let centre = pts.iter().fold(Vector3::zeros(), |a, p| a + p) / pts.len() as f64;
    let diameter = bbox_diagonal(&pts);
    if diameter <= 0.0 {
        return Vec::new();
    }
    // The exact hull of the synthetic scenes' stable poses; an error means no volume.
    let corners: Vec<Point3<f64>> = pts.iter().map(|p| Point3::from(*p)).collect();
    let Ok(hull) = partloc_synth::stable::convex_hull(&corners) else {
        return Vec::new();
    };
    let hull = hull.triangles;
    let mut vertices: Vec<usize> = hull.iter().flatten().copied().collect();
    vertices.sort_unstable();
    vertices.dedup();
    let faces = merged_faces(&pts, &hull);
    let contact_tol = CONTACT_TOLERANCE * diameter;
    let mut poses: Vec<RestingPose> = faces
        .iter()
        .filter_map(|n| support(&pts, &vertices, n, &centre, contact_tol))
        .filter(|p| p.tipping_angle >= MIN_TIPPING_DEG.to_radians())
        .collect();
    // Larger support first, so that of two near-identical placements the better-supported one is
    // kept.
    poses.sort_by(|a, b| b.support_area.total_cmp(&a.support_area));
    let mut kept: Vec<RestingPose> = Vec::new();
    for p in poses {
        let same = kept
            .iter()
            .any(|k| k.face_normal.angle(&p.face_normal) < SAME_POSE_ANGLE_DEG.to_radians());
        if !same {
            kept.push(p);
        }
    }
    kept.sort_by(|a, b| b.tipping_angle.total_cmp(&a.tipping_angle));
    kept.truncate(MAX_POSES);
    kept
}

fn bbox_diagonal(pts: &[Vector3<f64>]) -> f64 {
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for p in pts {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    (hi - lo).norm()
}

/// Outward unit normals of the hull's faces: triangles grouped by normal (largest first), each
/// group's area-weighted mean normal. (On a convex hull, triangles with about the same outward
/// normal lie in about the same supporting plane.)
fn merged_faces(pts: &[Vector3<f64>], hull: &[[usize; 3]]) -> Vec<Vector3<f64>> {
    let mut tris: Vec<(f64, Vector3<f64>)> = hull
        .iter()
        .filter_map(|t| {
            let c = (pts[t[1]] - pts[t[0]]).cross(&(pts[t[2]] - pts[t[0]]));
            let area = 0.5 * c.norm();
            (area > 0.0).then(|| (area, c / (2.0 * area)))
        })
        .collect();
    tris.sort_by(|a, b| b.0.total_cmp(&a.0));
    let cos_merge = MERGE_ANGLE_DEG.to_radians().cos();
    // (seed normal, area-weighted normal sum)
    let mut groups: Vec<(Vector3<f64>, Vector3<f64>)> = Vec::new();
    for (area, n) in tris {
        match groups.iter_mut().find(|g| g.0.dot(&n) >= cos_merge) {
            Some(g) => g.1 += n * area,
            None => groups.push((n, n * area)),
        }
    }
    groups
        .into_iter()
        .filter_map(|(_, s)| s.try_normalize(1e-12))
        .collect()
}

/// The placement on the face with outward normal `n`, when the centre of mass projects inside
/// its support polygon (the hull vertices within `contact_tol` of the supporting plane).
fn support(
    pts: &[Vector3<f64>],
    vertices: &[usize],
    n: &Vector3<f64>,
    centre: &Vector3<f64>,
    contact_tol: f64,
) -> Option<RestingPose> {
    let h = vertices
        .iter()
        .map(|&i| n.dot(&pts[i]))
        .fold(f64::NEG_INFINITY, f64::max);
    let low = pts.iter().map(|p| n.dot(p)).fold(f64::INFINITY, f64::min);
    // Rotation taking the face normal to -z (the face down on the table).
    let rot = UnitQuaternion::rotation_between(n, &-Vector3::z()).unwrap_or_else(|| {
        // n = +z: a half turn about x.
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    });
    let contact: Vec<Point2<f64>> = vertices
        .iter()
        .filter(|&&i| n.dot(&pts[i]) >= h - contact_tol)
        .map(|&i| {
            let q = rot * pts[i];
            Point2::new(q.x, q.y)
        })
        .collect();
    let polygon = convex_hull_2d(&contact);
    if polygon.len() < 3 {
        return None;
    }
    let c = rot * centre;
    let c2 = Point2::new(c.x, c.y);
    let margin = inside_margin(&polygon, &c2);
    if margin <= 0.0 {
        return None;
    }
    let com_height = h - n.dot(centre);
    // z of a point in the rest frame: h - n . p (rot maps n to -z).
    let rest_from_model = Isometry3::from_parts(Translation3::new(-c.x, -c.y, h), rot);
    Some(RestingPose {
        rest_from_model,
        face_normal: *n,
        height: h - low,
        support_area: polygon_area(&polygon),
        tipping_angle: margin.atan2(com_height.max(0.0)),
    })
}

/// Counter-clockwise convex hull of 2D points (Andrew's monotone chain), without collinear
/// points.
fn convex_hull_2d(points: &[Point2<f64>]) -> Vec<Point2<f64>> {
    let mut p: Vec<Point2<f64>> = points.to_vec();
    p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let cross = |o: &Point2<f64>, a: &Point2<f64>, b: &Point2<f64>| (a - o).perp(&(b - o));
    let mut hull: Vec<Point2<f64>> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &Point2<f64>>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for q in iter {
            while hull.len() >= start + 2
                && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(*q);
        }
        // The last point of each chain starts the other.
        hull.pop();
    }
    hull
}

fn polygon_area(poly: &[Point2<f64>]) -> f64 {
    let n = poly.len();
    0.5 * (0..n)
        .map(|i| poly[i].coords.perp(&poly[(i + 1) % n].coords))
        .sum::<f64>()
}

/// The distance from `c` to the nearest edge line of the counter-clockwise convex polygon,
/// positive inside and negative outside.
fn inside_margin(poly: &[Point2<f64>], c: &Point2<f64>) -> f64 {
    let n = poly.len();
    (0..n)
        .map(|i| {
            let (a, b) = (poly[i], poly[(i + 1) % n]);
            let e: Vector2<f64> = b - a;
            let len = e.norm();
            if len <= 0.0 {
                f64::INFINITY
            } else {
                e.perp(&(c - a)) / len
            }
        })
        .fold(f64::INFINITY, f64::min)
}

/// Settings of the per-scene sweep (see [`crate::config::RestingConfig`]).
pub(crate) struct SweepSettings {
    /// Rotation step of the sweep about the table normal (radians).
    pub yaw_step: f64,
    /// Placements returned (over all targets).
    pub hypotheses: usize,
    /// Search targets swept (the first ones: best size match first).
    pub max_targets: usize,
}

/// One evaluated placement.
#[derive(Clone, Copy)]
struct Placement {
    cost: f64,
    pose: Isometry3,
    target: usize,
    rest: usize,
    yaw: f64,
}

/// Placements of `model` in its resting poses on the scene's table over the first search targets
/// (`targets`: indices into the scene's object points), best first. Each resting pose is swept
/// about the table normal in `yaw_step`s, moved along the table so that the centroid of its
/// sample points facing the sensor (above the table band) meets the target's, and scored by a
/// truncated chamfer cost between a coarse sample of the model and of the target (both
/// directions). The best distinct ones over all targets have their rotation refined by halving
/// steps and their position by nearest-point shifts along the table. Empty without a table plane
/// or resting poses.
pub(crate) fn hypotheses(
    model: &Model,
    scene: &Scene,
    targets: &[(f64, Vec<usize>)],
    settings: &SweepSettings,
) -> Vec<Isometry3> {
    let Some((n, d)) = scene.plane else {
        return Vec::new();
    };
    let rests = model.resting_poses();
    if rests.is_empty() || settings.hypotheses == 0 || settings.yaw_step <= 0.0 {
        return Vec::new();
    }
    let Some(model_index) = model.points_index() else {
        return Vec::new();
    };
    let voxel = model.voxel;
    // Coarse samples (one per three voxels): the sweep needs the part's outline, not detail.
    let spacing = 3.0 * voxel;
    let sample = grid_representatives(&model.points, 0..model.points.len(), spacing);
    let s_pts: Vec<Point3f> = sample.iter().map(|&i| model.points[i]).collect();
    let s_nrm: Vec<Vector3f> = sample.iter().map(|&i| model.normals[i]).collect();
    let steps = (std::f64::consts::TAU / settings.yaw_step).round().max(1.0) as usize;
    let yaw_step = std::f64::consts::TAU / steps as f64;
    let table_rot = UnitQuaternion::rotation_between(&Vector3::z(), &n).unwrap_or_else(|| {
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    });
    let contexts: Vec<SweepContext> = targets
        .iter()
        .take(settings.max_targets)
        .filter_map(|(_, target)| {
            let t_idx = grid_representatives(&scene.object_points, target.iter().copied(), spacing);
            if t_idx.len() < 3 {
                return None;
            }
            // At most MAX_TARGET_SAMPLES of them, evenly strided: a neighbourhood that holds
            // clutter besides the part would otherwise cost most of the sweep.
            let stride = t_idx.len().div_ceil(MAX_TARGET_SAMPLES);
            let t_pts: Vec<Point3f> = t_idx
                .iter()
                .step_by(stride)
                .map(|&i| scene.object_points[i])
                .collect();
            let t_centre = t_pts
                .iter()
                .fold(Vector3::zeros(), |a, p| a + p.coords.cast::<f64>())
                / t_pts.len() as f64;
            // The table frame under the target: z along the table normal, origin on the table.
            let origin = t_centre - n * (n.dot(&t_centre) + d);
            Some(SweepContext {
                model_index,
                scene,
                s_pts: &s_pts,
                s_nrm: &s_nrm,
                t_pts,
                t_centre,
                scene_from_table: Isometry3::from_parts(Translation3::from(origin), table_rot),
                normal: n,
                offset: d,
                band: scene.plane_band,
                tau2: (2.0 * voxel).powi(2) as f32,
                spacing,
            })
        })
        .collect();
    let place = |target: usize, rest: usize, yaw: f64, shifts: usize| -> Option<Placement> {
        let ctx = &contexts[target];
        let pose = ctx.scene_from_table
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw)
            * rests[rest].rest_from_model;
        ctx.place(&pose, shifts).map(|(cost, pose)| Placement {
            cost,
            pose,
            target,
            rest,
            yaw,
        })
    };
    let grid: Vec<(usize, usize, usize)> = (0..contexts.len())
        .flat_map(|t| (0..rests.len()).flat_map(move |r| (0..steps).map(move |k| (t, r, k))))
        .collect();
    let mut swept: Vec<Placement> = grid
        .par_iter()
        .filter_map(|&(t, r, k)| place(t, r, k as f64 * yaw_step, 0))
        .collect();
    swept.sort_by(|a, b| a.cost.total_cmp(&b.cost));
    // Distinct seeds: another target or resting pose, or a rotation over two steps away; twice
    // as many as asked for (the refinement reorders them).
    let mut seeds: Vec<Placement> = Vec::new();
    for p in swept {
        let close = seeds.iter().any(|s| {
            let dy = (s.yaw - p.yaw).rem_euclid(std::f64::consts::TAU);
            s.target == p.target
                && s.rest == p.rest
                && dy.min(std::f64::consts::TAU - dy) <= 2.0 * yaw_step + 1e-9
        });
        if !close {
            seeds.push(p);
        }
        if seeds.len() == 2 * settings.hypotheses {
            break;
        }
    }
    let mut refined: Vec<Placement> = seeds
        .par_iter()
        .map(|s| {
            let mut best = place(s.target, s.rest, s.yaw, SHIFTS).unwrap_or(*s);
            let mut step = yaw_step / 2.0;
            for _ in 0..3 {
                for yaw in [best.yaw - step, best.yaw + step] {
                    if let Some(p) = place(best.target, best.rest, yaw, SHIFTS)
                        && p.cost < best.cost
                    {
                        best = p;
                    }
                }
                step /= 2.0;
            }
            best
        })
        .collect();
    refined.sort_by(|a, b| a.cost.total_cmp(&b.cost));
    refined.truncate(settings.hypotheses);
    for p in &refined {
        tracing::debug!(
            model = %model.name,
            target = p.target,
            rest = p.rest,
            yaw_deg = p.yaw.to_degrees(),
            cost = p.cost,
            t = ?p.pose.translation.vector.as_slice(),
            r = ?p.pose.rotation.scaled_axis().as_slice(),
            "resting placement"
        );
    }
    refined.into_iter().map(|p| p.pose).collect()
}

/// What every placement over one target shares.
struct SweepContext<'a> {
    model_index: &'a partloc_cloud::KdTree,
    scene: &'a Scene,
    s_pts: &'a [Point3f],
    s_nrm: &'a [Vector3f],
    /// The target's points, one per sample cell.
    t_pts: Vec<Point3f>,
    t_centre: Vector3<f64>,
    scene_from_table: Isometry3,
    normal: Vector3<f64>,
    offset: f64,
    band: f64,
    tau2: f32,
    spacing: f64,
}

impl SweepContext<'_> {
    /// The pose moved along the table so that the centroid of its sample points facing the
    /// sensor above the table band meets the target's centroid, then `shifts` times by the mean
    /// offset (along the table) from those points to their nearest off-table scene points; and
    /// its cost there: the mean truncated squared distance from those points to the off-table
    /// scene plus the same from the target sample to the model. `None` when nothing of it would
    /// be seen above the band.
    fn place(&self, pose: &Isometry3, shifts: usize) -> Option<(f64, Isometry3)> {
        let front = self.front(pose);
        if front.len() < 3 {
            return None;
        }
        let t = pose.cast::<f32>();
        let c = front.iter().fold(Vector3::zeros(), |a, &i| {
            a + (t * self.s_pts[i]).coords.cast::<f64>()
        }) / front.len() as f64;
        let mut pose = self.shifted(pose, self.t_centre - c);
        for _ in 0..shifts {
            let t = pose.cast::<f32>();
            let (sum, count) = front.iter().fold((Vector3::zeros(), 0usize), |(s, k), &i| {
                let p = t * self.s_pts[i];
                match self.scene.object_index.nearest_within(&p, self.tau2) {
                    Some(nb) => (
                        s + (self.scene.object_points[nb.index] - p).cast::<f64>(),
                        k + 1,
                    ),
                    None => (s, k),
                }
            });
            if count == 0 {
                break;
            }
            pose = self.shifted(&pose, sum / count as f64);
        }
        let t = pose.cast::<f32>();
        let model_side = front
            .iter()
            .map(|&i| {
                self.scene
                    .object_index
                    .nearest_within(&(t * self.s_pts[i]), self.tau2)
                    .map_or(self.tau2, |nb| nb.dist2) as f64
            })
            .sum::<f64>()
            / front.len() as f64;
        let inv = pose.inverse().cast::<f32>();
        let scene_side = self
            .t_pts
            .iter()
            .map(|p| {
                self.model_index
                    .nearest_within(&(inv * p), self.tau2)
                    .map_or(self.tau2, |nb| nb.dist2) as f64
            })
            .sum::<f64>()
            / self.t_pts.len() as f64;
        Some((model_side + scene_side, pose))
    }

    /// `pose` moved by `shift` along the table (its component along the normal dropped).
    fn shifted(&self, pose: &Isometry3, shift: Vector3<f64>) -> Isometry3 {
        let along = shift - self.normal * self.normal.dot(&shift);
        Isometry3::from_parts(
            Translation3::from(pose.translation.vector + along),
            pose.rotation,
        )
    }

    /// The sample points expected visible at `pose` (facing the sensor, not hidden by the part
    /// itself) above the table band, which the scene's object points leave out.
    fn front(&self, pose: &Isometry3) -> Vec<usize> {
        let t = pose.cast::<f32>();
        visible_points(
            self.s_pts,
            self.s_nrm,
            pose,
            &self.scene.viewpoint,
            self.spacing / 2.0,
        )
        .into_iter()
        .filter(|&i| {
            let p: Point3<f64> = (t * self.s_pts[i]).cast::<f64>();
            self.normal.dot(&p.coords) + self.offset > self.band
        })
        .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Points on the surface of an axis-aligned box `[0, a] x [0, b] x [0, c]`, spacing `s`.
    fn box_surface(a: f32, b: f32, c: f32, s: f32) -> Vec<Point3f> {
        let mut pts = Vec::new();
        let steps = |l: f32| (l / s).round() as usize;
        let (na, nb, nc) = (steps(a), steps(b), steps(c));
        for i in 0..=na {
            for j in 0..=nb {
                for k in 0..=nc {
                    let on = i == 0 || i == na || j == 0 || j == nb || k == 0 || k == nc;
                    if on {
                        pts.push(Point3f::new(
                            a * i as f32 / na as f32,
                            b * j as f32 / nb as f32,
                            c * k as f32 / nc as f32,
                        ));
                    }
                }
            }
        }
        pts
    }

    /// An L-shaped prism (extruded along z by `depth`): a foot `[0, 0.1] x [0, 0.02]` and a
    /// leg `[0, 0.02] x [0, 0.08]` in x, y, sampled on its surface.
    fn l_prism(depth: f32, s: f32) -> Vec<Point3f> {
        let inside = |x: f32, y: f32| {
            let foot = (0.0..=0.1).contains(&x) && (0.0..=0.02).contains(&y);
            let leg = (0.0..=0.02).contains(&x) && (0.0..=0.08).contains(&y);
            foot || leg
        };
        let n = |l: f32| (l / s).round() as i32;
        let mut pts = Vec::new();
        for i in 0..=n(0.1) {
            for j in 0..=n(0.08) {
                let (x, y) = (i as f32 * s, j as f32 * s);
                if !inside(x, y) {
                    continue;
                }
                // A boundary point of the profile: some 4-neighbour is outside.
                let boundary = [(s, 0.0), (-s, 0.0), (0.0, s), (0.0, -s)]
                    .iter()
                    .any(|(dx, dy)| !inside(x + dx, y + dy));
                for k in 0..=n(depth) {
                    let z = k as f32 * s;
                    if boundary || k == 0 || k == n(depth) {
                        pts.push(Point3f::new(x, y, z));
                    }
                }
            }
        }
        pts
    }

    fn has_normal(poses: &[RestingPose], n: Vector3<f64>) -> bool {
        poses
            .iter()
            .any(|p| p.face_normal.angle(&n) < 1f64.to_radians())
    }

    #[test]
    fn coplanar_points_have_no_hull_and_no_resting_pose() {
        let pts: Vec<Point3f> = (0..100)
            .map(|i| Point3f::new((i % 10) as f32 * 0.01, (i / 10) as f32 * 0.01, 0.0))
            .collect();
        assert!(resting_poses(&pts).is_empty());
        assert!(resting_poses(&pts[..3]).is_empty());
    }

    /// A box rests on each of its six faces; the narrow end's height is the long side.
    #[test]
    fn box_rests_on_its_six_faces() {
        let pts = box_surface(0.018, 0.092, 0.064, 0.002);
        let poses = resting_poses(&pts);
        assert_eq!(poses.len(), 6, "{poses:#?}");
        for axis in [Vector3::x(), Vector3::y(), Vector3::z()] {
            assert!(has_normal(&poses, axis) && has_normal(&poses, -axis));
        }
        let on_end = poses
            .iter()
            .find(|p| p.face_normal.angle(&Vector3::y()) < 0.01)
            .unwrap();
        assert!((on_end.height - 0.092).abs() < 1e-6, "{}", on_end.height);
        assert!((on_end.support_area - 0.018 * 0.064).abs() < 1e-8);
        // Tipping about the closer edge: atan(9 mm / 46 mm).
        assert!((on_end.tipping_angle - (0.009f64 / 0.046).atan()).abs() < 0.01);
        // Most stable first: lying flat on a 92 x 64 face.
        assert!(poses[0].face_normal.x.abs() > 0.99, "{:?}", poses[0]);
    }

    /// An L prism rests on its two outer sides, its two ends, and on the hull face that spans
    /// the tips of foot and leg; not on the inner faces of the L (inside the hull), and not on its
    /// short outer sides (the foot's end, 2 cm, and the leg's top, 2 cm), which the centre of
    /// mass overhangs.
    #[test]
    fn l_prism_rests_on_hull_faces_that_hold_its_centre_of_mass() {
        let pts = l_prism(0.03, 0.002);
        let poses = resting_poses(&pts);
        // The hull edge from the foot's tip (0.1, 0.02) to the leg's (0.02, 0.08).
        let diagonal = Vector3::new(0.6, 0.8, 0.0);
        for n in [-Vector3::x(), -Vector3::y(), Vector3::z(), -Vector3::z()] {
            assert!(has_normal(&poses, n), "missing {n:?}: {poses:#?}");
        }
        assert!(
            has_normal(&poses, diagonal),
            "missing the diagonal: {poses:#?}"
        );
        assert!(!has_normal(&poses, Vector3::x()), "{poses:#?}");
        assert!(!has_normal(&poses, Vector3::y()), "{poses:#?}");
        assert_eq!(poses.len(), 5, "{poses:#?}");
    }

    /// Points on the box's faces with their outward normals.
    fn box_with_normals(a: f32, b: f32, c: f32, s: f32) -> (Vec<Point3f>, Vec<Vector3f>) {
        let pts = box_surface(a, b, c, s);
        let normals = pts
            .iter()
            .map(|p| {
                let mut n = Vector3f::zeros();
                for (k, l) in [a, b, c].into_iter().enumerate() {
                    if p[k] <= 1e-6 {
                        n[k] = -1.0;
                    } else if p[k] >= l - 1e-6 {
                        n[k] = 1.0;
                    }
                }
                n.normalize()
            })
            .collect();
        (pts, normals)
    }

    /// A 20 x 60 x 35 mm box standing on its 20 x 35 mm end, turned 40 degrees about the table
    /// normal, seen from the side and above: the sweep's best placements include one with the
    /// long side up within a degree (the resting poses are exact for a box) and the box within
    /// 3 mm of where it stands (centroid match and nearest-point shifts on a 2 mm scan, refined
    /// yaw steps of 15/8 deg: 1 deg at the box's 32 mm half-diagonal is 0.6 mm).
    #[test]
    fn sweep_finds_a_box_standing_on_its_end() {
        let (pts, nrm) = box_with_normals(0.02, 0.06, 0.035, 0.002);
        let mut cloud = partloc_core::PointCloud::from_points(pts.clone());
        cloud.normals = Some(nrm.clone());
        let mut config = crate::LocateConfig::default();
        config.scene.viewpoint = Some([0.45, 0.1, 0.35]);
        let model = Model::from_cloud("box", &cloud, crate::ModelKind::Surface, &config).unwrap();
        // Truth: model y up, rotated 40 deg about z, the box's end face at z = 0 around (0.05, -0.03).
        let up = UnitQuaternion::rotation_between(&Vector3::y(), &Vector3::z()).unwrap();
        let truth = Isometry3::from_parts(
            Translation3::new(0.05, -0.03, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 40f64.to_radians()) * up,
        ) * Translation3::new(-0.01, 0.0, -0.0175);
        let vp = Point3::new(0.45, 0.1, 0.35);
        let mut scene_pts = Vec::new();
        for i in -60..=60 {
            for j in -60..=60 {
                let p = Point3f::new(i as f32 * 0.002, j as f32 * 0.002, 0.0);
                // The box's footprint hides the table under it.
                let local = truth.inverse() * p.cast::<f64>();
                let under =
                    (-0.002..0.022).contains(&local.x) && (-0.002..0.037).contains(&local.z);
                if !under {
                    scene_pts.push(p);
                }
            }
        }
        for (p, n) in pts.iter().zip(&nrm) {
            let w = truth * p.cast::<f64>();
            let wn = truth.rotation * n.cast::<f64>();
            if wn.dot(&(vp - w)) > 0.0 {
                scene_pts.push(w.cast::<f32>());
            }
        }
        let scene = Scene::prepare(
            &partloc_core::PointCloud::from_points(scene_pts),
            model.voxel,
            &config,
        )
        .unwrap();
        assert!(scene.plane.is_some());
        let targets: Vec<(f64, Vec<usize>)> =
            scene.clusters.iter().map(|c| (0.0, c.clone())).collect();
        let settings = SweepSettings {
            yaw_step: 15f64.to_radians(),
            hypotheses: 2,
            max_targets: 2,
        };
        let hyps = hypotheses(&model, &scene, &targets, &settings);
        assert!(!hyps.is_empty());
        let centre = Point3::new(0.01, 0.03, 0.0175);
        let good = hyps.iter().any(|h| {
            let tilt = (h.rotation * Vector3::y()).z.abs().acos().to_degrees();
            let dc = (h * centre - truth * centre).norm();
            eprintln!(
                "placement: long side {tilt:.2} deg from up, centre {:.2} mm off",
                dc * 1e3
            );
            tilt < 1.0 && dc < 0.003
        });
        assert!(good, "{hyps:?}");
    }

    fn random_rotation(ax: f64, ay: f64, az: f64, angle: f64) -> UnitQuaternion<f64> {
        let axis = Vector3::new(ax, ay, az);
        match nalgebra::Unit::try_new(axis, 1e-6) {
            Some(a) => UnitQuaternion::from_axis_angle(&a, angle),
            None => UnitQuaternion::identity(),
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]

        /// Moved and turned, the box has the same resting poses (moved with it); and every
        /// resting pose puts the part on the plane z = 0: nothing below it, its support face on
        /// it, its centre of mass over the support.
        #[test]
        fn resting_poses_follow_the_part_and_land_it_on_the_plane(
            ax in -1.0..1.0f64, ay in -1.0..1.0f64, az in -1.0..1.0f64,
            angle in 0.0..std::f64::consts::PI,
            tx in -1.0..1.0f64, ty in -1.0..1.0f64, tz in -1.0..1.0f64,
        ) {
            let base = box_surface(0.03, 0.05, 0.08, 0.005);
            let moved_from_base = Isometry3::from_parts(
                Translation3::new(tx, ty, tz),
                random_rotation(ax, ay, az, angle),
            );
            let pts: Vec<Point3f> = base
                .iter()
                .map(|p| (moved_from_base * p.cast::<f64>()).cast::<f32>())
                .collect();
            let poses = resting_poses(&pts);
            prop_assert_eq!(poses.len(), 6);
            for axis in [Vector3::x(), Vector3::y(), Vector3::z()] {
                for s in [1.0, -1.0] {
                    let n = moved_from_base.rotation * (axis * s);
                    prop_assert!(has_normal(&poses, n));
                }
            }
            let centre = pts.iter().fold(Vector3::zeros(), |a, p| a + p.coords.cast::<f64>())
                / pts.len() as f64;
            for p in &poses {
                let z: Vec<f64> = pts
                    .iter()
                    .map(|q| (p.rest_from_model * q.cast::<f64>()).z)
                    .collect();
                let lowest = z.iter().copied().fold(f64::INFINITY, f64::min);
                let highest = z.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                // f32 storage of points up to ~1.7 m from the origin: 1e-6 m.
                prop_assert!(lowest.abs() < 1e-5, "lowest {}", lowest);
                prop_assert!((highest - p.height).abs() < 1e-5);
                // A whole face is on it (the smallest, 30 x 50 mm, holds 7 x 11 samples).
                let on = z.iter().filter(|&&v| v.abs() < 1e-5).count();
                prop_assert!(on >= 77, "on plane {}", on);
                let c = p.rest_from_model * Point3::from(centre);
                prop_assert!(c.x.abs() < 1e-9 && c.y.abs() < 1e-9 && c.z > 0.0);
                // The face normal points down.
                prop_assert!(((p.rest_from_model.rotation * p.face_normal).z + 1.0).abs() < 1e-9);
            }
        }
    }
}
