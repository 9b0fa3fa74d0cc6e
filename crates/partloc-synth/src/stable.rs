//! Convex hull and quasi-static resting poses of a rigid part on a plane.
//!
//! A part dropped on a table comes to rest on a facet of its convex hull; the facet is stable
//! when the centre of mass projects inside it. The probability of each resting facet is taken
//! as the solid angle it subtends from the centre of mass: the quasi-static estimator (a part
//! released in a uniformly random orientation, moving slowly, ends on the facet its gravity
//! vector points through; see Goldberg et al., "Part pose statistics: estimators and
//! experiments", IEEE Trans. Robotics and Automation 15(5), 1999). Probability that would go to
//! an unstable facet (the part tips off it) is dropped and the rest renormalised.

use crate::exact;
use nalgebra::{Point3, UnitQuaternion, Vector3};
use partloc_core::TriangleMesh;
use std::cmp::Ordering;
use std::collections::HashMap;

/// A convex hull: a closed, outward-oriented triangle mesh over the input points.
///
/// Every input point lies inside the hull or on its boundary, decided with exact orientation
/// predicates on the input coordinates (no tolerance, no perturbation): the surface is a
/// closed 2-manifold of genus 0 (each directed edge once, `V - E + F = 2`), convex, and no
/// triangle is degenerate. Flat faces of the point set are split into coplanar triangles.
/// Interior points and all but one copy of a repeated point never appear in `triangles`; a
/// point inside a flat face or on an edge of the hull (not a corner) appears only if it was
/// inserted before that face was complete, as a corner of coplanar triangles.
#[derive(Debug, Clone)]
pub struct ConvexHull {
    /// The input points (the hull refers to them by index).
    pub points: Vec<Point3<f64>>,
    /// Hull triangles, counter-clockwise seen from outside.
    pub triangles: Vec<[usize; 3]>,
}

/// Why a point set has no three-dimensional convex hull.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HullError {
    /// A solid needs at least four points.
    #[error("convex hull: needs at least 4 points, got {count}")]
    TooFewPoints {
        /// Number of points given.
        count: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("convex hull: point {index} has a non-finite coordinate ({x}, {y}, {z})")]
    NonFinite {
        /// Index of the first offending point.
        index: usize,
        /// Its coordinates.
        x: f64,
        /// Its coordinates.
        y: f64,
        /// Its coordinates.
        z: f64,
    },
    /// All points are equal.
    #[error("convex hull: all {count} points coincide")]
    Coincident {
        /// Number of points given.
        count: usize,
    },
    /// All points lie exactly on one line.
    #[error("convex hull: all {count} points lie on one line")]
    Collinear {
        /// Number of points given.
        count: usize,
    },
    /// All points lie exactly in one plane: the hull would be a flat polygon.
    #[error("convex hull: all {count} points lie in one plane (the hull is flat)")]
    Coplanar {
        /// Number of points given.
        count: usize,
    },
}

#[derive(Debug, Clone, Copy)]
struct Face {
    v: [usize; 3],
    /// Unit normal in floating point, only to rank points by distance (the visibility
    /// decisions are exact).
    n: Vector3<f64>,
    alive: bool,
}

fn make_face(p: &[Point3<f64>], v: [usize; 3]) -> Face {
    let n = (p[v[1]] - p[v[0]]).cross(&(p[v[2]] - p[v[0]]));
    let len = n.norm();
    Face {
        v,
        n: if len > 0.0 { n / len } else { Vector3::zeros() },
        alive: true,
    }
}

/// `2^k` for `-1022 <= k <= 1023`.
fn pow2(k: i32) -> f64 {
    f64::from_bits(((k + 1023) as u64) << 52)
}

/// The points multiplied by a power of two that brings the largest coordinate magnitude near
/// 1 (exact, except that coordinates below about `1e-308` of the largest one may round when
/// scaling down), so that the exact predicates neither overflow nor underflow. Orientation
/// signs are invariant under positive scaling.
fn normalised(points: &[Point3<f64>]) -> Vec<Point3<f64>> {
    let max_abs = points
        .iter()
        .flat_map(|q| [q.x.abs(), q.y.abs(), q.z.abs()])
        .fold(0.0, f64::max);
    if max_abs == 0.0 {
        return points.to_vec();
    }
    let mut k = -(max_abs.log2().floor() as i32);
    let mut out = points.to_vec();
    while k != 0 {
        let step = k.clamp(-1000, 1000);
        let s = pow2(step);
        for q in &mut out {
            q.coords *= s;
        }
        k -= step;
    }
    out
}

/// Four affinely independent points, well spread where possible (two extremes along x, the
/// farthest from their line, the farthest from their plane); exact tests decide degeneracy.
fn initial_simplex(p: &[Point3<f64>]) -> Result<[usize; 4], HullError> {
    let count = p.len();
    let i0 = (0..count)
        .min_by(|&a, &b| p[a].x.total_cmp(&p[b].x))
        .ok_or(HullError::TooFewPoints { count })?;
    let dist2 = |k: usize| (p[k] - p[i0]).norm_squared();
    let mut i1 = (0..count)
        .max_by(|&a, &b| dist2(a).total_cmp(&dist2(b)))
        .ok_or(HullError::TooFewPoints { count })?;
    if p[i1] == p[i0] {
        // The rounded distances underflowed (or all points coincide).
        i1 = (0..count)
            .find(|&k| p[k] != p[i0])
            .ok_or(HullError::Coincident { count })?;
    }
    // |(q - p0) x (p1 - p0)|: the distance from the line times a constant.
    let line_dist = |k: usize| (p[k] - p[i0]).cross(&(p[i1] - p[i0])).norm_squared();
    let mut i2 = (0..count)
        .max_by(|&a, &b| line_dist(a).total_cmp(&line_dist(b)))
        .ok_or(HullError::TooFewPoints { count })?;
    if exact::collinear(&p[i0], &p[i1], &p[i2]) {
        i2 = (0..count)
            .find(|&k| !exact::collinear(&p[i0], &p[i1], &p[k]))
            .ok_or(HullError::Collinear { count })?;
    }
    let normal = (p[i1] - p[i0]).cross(&(p[i2] - p[i0]));
    let plane_dist = |k: usize| normal.dot(&(p[k] - p[i0])).abs();
    let mut i3 = (0..count)
        .max_by(|&a, &b| plane_dist(a).total_cmp(&plane_dist(b)))
        .ok_or(HullError::TooFewPoints { count })?;
    let flat = |k: usize| exact::orient3d(&p[i0], &p[i1], &p[i2], &p[k]) == Ordering::Equal;
    if flat(i3) {
        i3 = (0..count)
            .find(|&k| !flat(k))
            .ok_or(HullError::Coplanar { count })?;
    }
    Ok([i0, i1, i2, i3])
}

/// Convex hull by Quickhull (Barber, Dobkin & Huhdanpaa, "The Quickhull algorithm for convex
/// hulls", ACM TOMS 22(4), 1996): each face keeps the points outside it; the farthest one
/// replaces the faces it sees by a cone to their horizon. About `O(n log n)`.
///
/// Robustness: whether a point is strictly outside a face is decided by an exact orientation
/// predicate ([`exact`]), so the hull is the exact convex hull of the input coordinates
/// (see [`ConvexHull`] for the guarantees). A point exactly on a face's plane counts as
/// inside; with exact signs the faces a point strictly sees always form a disk, so the horizon
/// is one simple loop, and every cone triangle has positive area (its apex is strictly above
/// the plane through its base edge). Duplicates and coplanar or collinear subsets need no
/// special case; nearly flat sets give a thin but valid hull.
///
/// # Errors
/// [`HullError`] for fewer than 4 points, a non-finite coordinate, or points that all
/// coincide, lie on one line or lie in one plane (exactly).
pub fn convex_hull(points: &[Point3<f64>]) -> Result<ConvexHull, HullError> {
    let n = points.len();
    if n < 4 {
        return Err(HullError::TooFewPoints { count: n });
    }
    if let Some(index) = points
        .iter()
        .position(|q| !(q.x.is_finite() && q.y.is_finite() && q.z.is_finite()))
    {
        let q = points[index];
        return Err(HullError::NonFinite {
            index,
            x: q.x,
            y: q.y,
            z: q.z,
        });
    }
    let p = normalised(points);
    let p = &p[..];
    let seeds = initial_simplex(p)?;
    let [i0, i1, i2, i3] = seeds;
    let above = |f: &Face, k: usize| {
        exact::orient3d(&p[f.v[0]], &p[f.v[1]], &p[f.v[2]], &p[k]) == Ordering::Greater
    };
    let dist = |f: &Face, k: usize| f.n.dot(&(p[k] - p[f.v[0]]));
    let mut faces: Vec<Face> = Vec::new();
    for (v, opposite) in [
        ([i0, i1, i2], i3),
        ([i0, i3, i1], i2),
        ([i1, i3, i2], i0),
        ([i0, i2, i3], i1),
    ] {
        let mut f = make_face(p, v);
        if above(&f, opposite) {
            f = make_face(p, [v[0], v[2], v[1]]);
        }
        faces.push(f);
    }
    // Directed edge -> the face that contains it (twins give the neighbours).
    let mut edge_face: HashMap<(usize, usize), usize> = HashMap::new();
    for (fi, f) in faces.iter().enumerate() {
        for e in 0..3 {
            edge_face.insert((f.v[e], f.v[(e + 1) % 3]), fi);
        }
    }
    // Quickhull outside sets (Barber et al. 1996): every point outside the current hull
    // belongs to one face it sees; a point inside (or on the boundary) is dropped for good.
    let mut outside: Vec<Vec<usize>> = vec![Vec::new(); 4];
    for k in 0..n {
        if seeds.contains(&k) {
            continue;
        }
        if let Some(fi) = (0..4).find(|&fi| above(&faces[fi], k)) {
            outside[fi].push(k);
        }
    }
    let mut stack: Vec<usize> = (0..4).rev().collect();
    // Per-face visibility of the current apex: (apex stamp, visible).
    let mut seen: Vec<(usize, bool)> = vec![(usize::MAX, false); 4];
    let mut visible: Vec<usize> = Vec::new();
    let mut horizon: Vec<(usize, usize)> = Vec::new();
    while let Some(f0) = stack.pop() {
        if !faces[f0].alive || outside[f0].is_empty() {
            continue;
        }
        // The farthest outside point (lowest index on ties); the rounded distance only picks
        // the order of insertion, any point of the outside set is strictly above `f0`.
        let apex = outside[f0]
            .iter()
            .copied()
            .fold((usize::MAX, f64::NEG_INFINITY), |(bk, bd), k| {
                let d = dist(&faces[f0], k);
                if d > bd { (k, d) } else { (bk, bd) }
            })
            .0;
        // Faces the apex strictly sees: a connected disk around f0.
        visible.clear();
        horizon.clear();
        visible.push(f0);
        seen[f0] = (apex, true);
        let mut i = 0;
        while i < visible.len() {
            let fv = faces[visible[i]].v;
            i += 1;
            for e in 0..3 {
                let (a, b) = (fv[e], fv[(e + 1) % 3]);
                let Some(&g) = edge_face.get(&(b, a)) else {
                    continue;
                };
                if seen[g].0 != apex {
                    let vis = above(&faces[g], apex);
                    seen[g] = (apex, vis);
                    if vis {
                        visible.push(g);
                    }
                }
                if !seen[g].1 {
                    horizon.push((a, b));
                }
            }
        }
        let mut orphans = Vec::new();
        for &fi in &visible {
            faces[fi].alive = false;
            orphans.append(&mut outside[fi]);
            let v = faces[fi].v;
            for e in 0..3 {
                let key = (v[e], v[(e + 1) % 3]);
                if edge_face.get(&key) == Some(&fi) {
                    edge_face.remove(&key);
                }
            }
        }
        let first_new = faces.len();
        for &(a, b) in &horizon {
            let fi = faces.len();
            let f = make_face(p, [a, b, apex]);
            for e in 0..3 {
                edge_face.insert((f.v[e], f.v[(e + 1) % 3]), fi);
            }
            faces.push(f);
            outside.push(Vec::new());
            seen.push((usize::MAX, false));
        }
        // A point that saw a removed face and is outside the new hull sees a new face
        // (Barber et al. 1996, section 3).
        for k in orphans {
            if k == apex {
                continue;
            }
            if let Some(fi) = (first_new..faces.len()).find(|&fi| above(&faces[fi], k)) {
                outside[fi].push(k);
            }
        }
        for fi in (first_new..faces.len()).rev() {
            if !outside[fi].is_empty() {
                stack.push(fi);
            }
        }
    }
    Ok(ConvexHull {
        points: points.to_vec(),
        triangles: faces.iter().filter(|f| f.alive).map(|f| f.v).collect(),
    })
}

/// Centre of mass of a closed mesh (uniform density), from signed tetrahedra to the origin;
/// the vertex mean when the mesh encloses no volume.
pub fn centre_of_mass(mesh: &TriangleMesh) -> Option<Point3<f64>> {
    let mut vol = 0.0;
    let mut acc = Vector3::zeros();
    for t in &mesh.triangles {
        let a = mesh.vertices.get(t[0] as usize)?.coords.cast::<f64>();
        let b = mesh.vertices.get(t[1] as usize)?.coords.cast::<f64>();
        let c = mesh.vertices.get(t[2] as usize)?.coords.cast::<f64>();
        let v = a.dot(&b.cross(&c)) / 6.0;
        vol += v;
        acc += (a + b + c) * (v / 4.0);
    }
    let b = mesh.bounds()?;
    let diag = b.diagonal() as f64;
    if vol.abs() > 1e-9 * diag.powi(3) {
        return Some(Point3::from(acc / vol));
    }
    let n = mesh.vertices.len() as f64;
    let mean: Vector3<f64> = mesh.vertices.iter().map(|v| v.coords.cast::<f64>()).sum();
    Some(Point3::from(mean / n))
}

/// A way a part can rest on a horizontal plane.
#[derive(Debug, Clone, PartialEq)]
pub struct StablePose {
    /// Rotation taking model coordinates to a frame whose -z is gravity (the part then rests
    /// on the plane after a translation; yaw about z is free).
    pub rest_from_model: UnitQuaternion<f64>,
    /// Outward normal of the resting facet in model coordinates.
    pub facet_normal_model: Vector3<f64>,
    /// Probability of coming to rest on this facet (solid-angle model, normalised over the
    /// stable facets).
    pub probability: f64,
}

/// Solid angle of triangle `a b c` seen from the origin (Van Oosterom & Strackee, IEEE TBME
/// 1983: `tan(Omega/2) = |a.(b x c)| / (|a||b||c| + (a.b)|c| + (a.c)|b| + (b.c)|a|)`).
fn solid_angle(a: Vector3<f64>, b: Vector3<f64>, c: Vector3<f64>) -> f64 {
    let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
    let num = a.dot(&b.cross(&c)).abs();
    let den = la * lb * lc + a.dot(&b) * lc + a.dot(&c) * lb + b.dot(&c) * la;
    2.0 * num.atan2(den)
}

/// Stable resting poses of `mesh`, most probable first. Empty when the vertices have no
/// three-dimensional hull (fewer than 4, a non-finite coordinate, or all coincident,
/// collinear or coplanar: see [`HullError`]).
pub fn stable_poses(mesh: &TriangleMesh) -> Vec<StablePose> {
    let pts: Vec<Point3<f64>> = mesh.vertices.iter().map(|v| v.cast::<f64>()).collect();
    let Ok(hull) = convex_hull(&pts) else {
        return Vec::new();
    };
    let Some(com) = centre_of_mass(mesh) else {
        return Vec::new();
    };
    // Group hull triangles into facets: flood fill across shared edges between triangles with
    // the same normal (the triangles of one flat face of a convex hull are edge-connected).
    struct Facet {
        normal_sum: Vector3<f64>,
        tris: Vec<[usize; 3]>,
    }
    let tris = &hull.triangles;
    let normals: Vec<Option<(Vector3<f64>, Vector3<f64>)>> = tris
        .iter()
        .map(|t| {
            let [a, b, c] = [pts[t[0]], pts[t[1]], pts[t[2]]];
            let cr = (b - a).cross(&(c - a));
            let len = cr.norm();
            (len > 0.0).then(|| (cr / len, cr))
        })
        .collect();
    let mut edge_tri: HashMap<(usize, usize), usize> = HashMap::with_capacity(3 * tris.len());
    for (i, t) in tris.iter().enumerate() {
        for e in 0..3 {
            edge_tri.insert((t[e], t[(e + 1) % 3]), i);
        }
    }
    let mut group = vec![usize::MAX; tris.len()];
    let mut facets: Vec<Facet> = Vec::new();
    for seed in 0..tris.len() {
        let Some((n0, _)) = normals[seed] else {
            continue;
        };
        if group[seed] != usize::MAX {
            continue;
        }
        let id = facets.len();
        let mut facet = Facet {
            normal_sum: Vector3::zeros(),
            tris: Vec::new(),
        };
        let mut queue = vec![seed];
        group[seed] = id;
        while let Some(i) = queue.pop() {
            let t = tris[i];
            if let Some((_, cr)) = normals[i] {
                facet.normal_sum += cr;
            }
            facet.tris.push(t);
            for e in 0..3 {
                let Some(&j) = edge_tri.get(&(t[(e + 1) % 3], t[e])) else {
                    continue;
                };
                if group[j] == usize::MAX
                    && normals[j].is_some_and(|(n, _)| n.dot(&n0) > 1.0 - 1e-6)
                {
                    group[j] = id;
                    queue.push(j);
                }
            }
        }
        facets.push(facet);
    }
    let mut poses = Vec::new();
    for f in &facets {
        let n = f.normal_sum.normalize();
        let p0 = pts[f.tris[0][0]];
        let q = com - n * n.dot(&(com - p0));
        // The projected centre of mass must lie inside the facet (one of its triangles),
        // strictly: on the boundary the part would tip.
        let inside = f.tris.iter().any(|t| {
            let [a, b, c] = [pts[t[0]], pts[t[1]], pts[t[2]]];
            let e = |u: Point3<f64>, v: Point3<f64>| n.dot(&(v - u).cross(&(q - u)));
            let scale = (b - a).norm() * 1e-9;
            e(a, b) > -scale && e(b, c) > -scale && e(c, a) > -scale
        });
        if !inside {
            continue;
        }
        let omega: f64 = f
            .tris
            .iter()
            .map(|t| solid_angle(pts[t[0]] - com, pts[t[1]] - com, pts[t[2]] - com))
            .sum();
        let down = -Vector3::z();
        let rot = UnitQuaternion::rotation_between(&n, &down).unwrap_or_else(|| {
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
        });
        poses.push(StablePose {
            rest_from_model: rot,
            facet_normal_model: n,
            probability: omega,
        });
    }
    let total: f64 = poses.iter().map(|p| p.probability).sum();
    if total > 0.0 {
        for p in &mut poses {
            p.probability /= total;
        }
    }
    poses.sort_by(|a, b| b.probability.total_cmp(&a.probability));
    poses
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitives::{box_between, box_mesh, cylinder_mesh};

    #[test]
    fn hull_of_a_cube_with_interior_points_has_12_triangles_and_is_closed() {
        let mut m = box_mesh([1.0, 1.0, 1.0]);
        // Interior and face-centre points must not appear.
        let mut pts: Vec<Point3<f64>> = m.vertices.iter().map(|v| v.cast()).collect();
        pts.push(Point3::new(0.1, 0.2, -0.1));
        pts.push(Point3::new(0.0, 0.0, 0.5));
        let h = convex_hull(&pts).unwrap();
        check_hull(&pts, &h).unwrap();
        // The face-centre point lies exactly on the face z = 0.5: with exact predicates it never
        // sees that face, so it joins the hull only if it was inserted before the face was
        // complete (then the face is split into four coplanar triangles instead of two).
        assert!(
            h.triangles.len() == 12 || h.triangles.len() == 14,
            "{}",
            h.triangles.len()
        );
        m.triangles = h
            .triangles
            .iter()
            .map(|t| [t[0] as u32, t[1] as u32, t[2] as u32])
            .collect();
        m.vertices = pts.iter().map(|p| p.cast()).collect();
        let (vol, closed) = crate::primitives::tests::volume_and_closed(&m);
        assert!(closed);
        assert!((vol - 1.0).abs() < 1e-9);
        assert!(
            !h.triangles.iter().flatten().any(|&i| i == 8),
            "interior point on the hull"
        );
    }

    #[test]
    fn flat_box_rests_on_its_large_faces_most_often() {
        let poses = stable_poses(&box_mesh([0.1, 0.06, 0.02]));
        assert_eq!(poses.len(), 6);
        // The two 10 x 6 faces come first and have equal probability.
        assert!(poses[0].facet_normal_model.z.abs() > 0.999);
        assert!(poses[1].facet_normal_model.z.abs() > 0.999);
        assert!((poses[0].probability - poses[1].probability).abs() < 1e-9);
        assert!(poses[0].probability > 0.3);
        let total: f64 = poses.iter().map(|p| p.probability).sum();
        assert!((total - 1.0).abs() < 1e-9);
        // The rotation puts the facet normal down.
        let n = poses[0].rest_from_model * poses[0].facet_normal_model;
        assert!((n + Vector3::z()).norm() < 1e-9);
    }

    #[test]
    fn off_centre_mass_makes_a_facet_unstable() {
        // An L: a long foot plus a tall post at one end. Standing on the post's narrow end
        // face is unstable because the mass centre lies over the foot.
        let mut m = box_between([0.0, 0.0, 0.0], [0.2, 0.02, 0.02]);
        let post = box_between([0.0, 0.0, 0.02], [0.02, 0.02, 0.1]);
        let off = m.vertices.len() as u32;
        m.vertices.extend(post.vertices);
        m.triangles.extend(
            post.triangles
                .iter()
                .map(|t| [t[0] + off, t[1] + off, t[2] + off]),
        );
        let poses = stable_poses(&m);
        assert!(!poses.is_empty());
        // The face x = 0.2 (end of the foot) of height 0.02: the mass centre, far to -x, projects
        // onto the x = 0.2 plane at z ~ 0.03 > 0.02 -> outside -> unstable.
        assert!(poses.iter().all(|p| p.facet_normal_model.x < 0.99));
    }

    /// Checks every guarantee of [`ConvexHull`] for `pts`: each point on or inside every
    /// triangle's plane (exact sign, and within `1e-9` of the bounding diagonal in floating
    /// point), at least one point strictly inside (outward orientation), no collinear
    /// triangle, each directed edge once with its twin, one connected piece, `V - E + F = 2`.
    fn check_hull(pts: &[Point3<f64>], h: &ConvexHull) -> Result<(), String> {
        let q = normalised(pts);
        let diag = {
            let (mut lo, mut hi) = (pts[0], pts[0]);
            for p in pts {
                lo = lo.inf(p);
                hi = hi.sup(p);
            }
            (hi - lo).norm()
        };
        if h.triangles.len() < 4 {
            return Err(format!("{} triangles", h.triangles.len()));
        }
        for t in &h.triangles {
            let [a, b, c] = [q[t[0]], q[t[1]], q[t[2]]];
            if exact::collinear(&a, &b, &c) {
                return Err(format!("degenerate triangle {t:?}"));
            }
            let mut strictly_inside = false;
            let f = make_face(pts, *t);
            for (k, p) in q.iter().enumerate() {
                match exact::orient3d(&a, &b, &c, p) {
                    Ordering::Greater => return Err(format!("point {k} outside {t:?} (exact)")),
                    Ordering::Less => strictly_inside = true,
                    Ordering::Equal => {}
                }
                let d = f.n.dot(&(pts[k] - pts[t[0]]));
                if d > 1e-9 * diag {
                    return Err(format!(
                        "point {k} outside {t:?} by {d:e} (diagonal {diag:e})"
                    ));
                }
            }
            if !strictly_inside {
                return Err(format!("no point strictly inside {t:?}"));
            }
        }
        let mut edges: HashMap<(usize, usize), usize> = HashMap::new();
        for (i, t) in h.triangles.iter().enumerate() {
            for e in 0..3 {
                if edges.insert((t[e], t[(e + 1) % 3]), i).is_some() {
                    return Err(format!("directed edge {:?} twice", (t[e], t[(e + 1) % 3])));
                }
            }
        }
        if let Some((a, b)) = edges.keys().find(|(a, b)| !edges.contains_key(&(*b, *a))) {
            return Err(format!("edge ({a}, {b}) has no twin: not closed"));
        }
        let mut reached = vec![false; h.triangles.len()];
        let mut queue = vec![0];
        reached[0] = true;
        while let Some(i) = queue.pop() {
            let t = h.triangles[i];
            for e in 0..3 {
                let j = edges[&(t[(e + 1) % 3], t[e])];
                if !reached[j] {
                    reached[j] = true;
                    queue.push(j);
                }
            }
        }
        if reached.iter().any(|r| !r) {
            return Err("hull is not connected".into());
        }
        let mut used: Vec<usize> = h.triangles.iter().flatten().copied().collect();
        used.sort_unstable();
        used.dedup();
        let (v, e, f) = (
            used.len() as i64,
            edges.len() as i64 / 2,
            h.triangles.len() as i64,
        );
        if v - e + f != 2 {
            return Err(format!(
                "Euler characteristic {} (V {v}, E {e}, F {f})",
                v - e + f
            ));
        }
        Ok(())
    }

    /// `default` proptest cases, or `PROPTEST_CASES` when set (for long local runs).
    fn cases(default: u32) -> u32 {
        std::env::var("PROPTEST_CASES")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(default)
    }

    /// The degeneracy of integer points, computed exactly in `i64`.
    fn lattice_rank(c: &[[i64; 3]]) -> Result<(), HullError> {
        let count = c.len();
        if count < 4 {
            return Err(HullError::TooFewPoints { count });
        }
        let sub = |a: [i64; 3], b: [i64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        let cross = |u: [i64; 3], v: [i64; 3]| {
            [
                u[1] * v[2] - u[2] * v[1],
                u[2] * v[0] - u[0] * v[2],
                u[0] * v[1] - u[1] * v[0],
            ]
        };
        let p0 = c[0];
        let p1 = *c
            .iter()
            .find(|p| **p != p0)
            .ok_or(HullError::Coincident { count })?;
        let u = sub(p1, p0);
        let p2 = *c
            .iter()
            .find(|p| cross(u, sub(**p, p0)) != [0, 0, 0])
            .ok_or(HullError::Collinear { count })?;
        let n = cross(u, sub(p2, p0));
        c.iter()
            .find(|p| {
                let w = sub(**p, p0);
                n[0] * w[0] + n[1] * w[1] + n[2] * w[2] != 0
            })
            .map(|_| ())
            .ok_or(HullError::Coplanar { count })
    }

    /// The shrunk failing case of `hull_encloses_all_points_and_is_a_closed_sphere` (saved in
    /// proptest-regressions/stable.txt). The 28 copies of the origin are shrinking artefacts
    /// that kept the other points' indices, hence their joggle, unchanged: the former hull was
    /// computed on points joggled by 1e-6 of the diagonal, and triangle (30, 31, 42), 0.07
    /// high and 1.5 long, tilted by 6e-5 rad between joggled and input coordinates, which left
    /// point 43, 1.5 away, outside it by 2.3e-5.
    #[test]
    fn regression_hull_with_duplicate_origin_points() {
        let mut raw = vec![(0.0, 0.0, 0.0); 28];
        raw.extend([
            (0.0, 0.0, -0.08461103476500059),
            (
                -0.46751597717236193,
                -0.6433178215676594,
                -0.0197831779098811,
            ),
            (0.1907246103311643, 0.8031253434141924, -0.8619055989029528),
            (0.9215878491319642, 0.5182210978691998, 0.44621114108812315),
            (-0.1601138177830252, 0.5768311955742638, 0.2742977598057868),
            (
                0.22211215772566711,
                -0.32073913448386426,
                0.4543778287627317,
            ),
            (
                0.13879425213560392,
                0.11851785818498832,
                -0.36641817581242603,
            ),
            (
                -0.4224958062055649,
                -0.022031774505854973,
                0.17125915136604283,
            ),
            (
                -0.8286936707148477,
                -0.14034020994886554,
                -0.4043701192226678,
            ),
            (
                -0.5686182366919873,
                -0.04444770210780292,
                -0.0005553124636990339,
            ),
            (0.5061716314866103, 0.3234282083336529, 0.7113610704041856),
            (
                -0.2748716632446437,
                -0.5496523683166762,
                -0.6068670010229364,
            ),
            (
                -0.6758515103151271,
                -0.11426370629307937,
                0.3965354426064919,
            ),
            (
                -0.8458455162454372,
                0.39294460213253324,
                -0.25514309913911937,
            ),
            (0.33940746192969384, 0.7306386072049533, -0.7179797366687628),
            (0.2082247955229935, 0.9725996916779863, 0.652023163708165),
        ]);
        let pts: Vec<Point3<f64>> = raw.iter().map(|&(x, y, z)| Point3::new(x, y, z)).collect();
        let h = convex_hull(&pts).unwrap();
        check_hull(&pts, &h).unwrap();
        // The offending point is a hull vertex; the origin copies are interior.
        assert!(h.triangles.iter().flatten().any(|&i| i == 43));
        assert!(!h.triangles.iter().flatten().any(|&i| i < 28));
        // The same set without the copies: the same hull, shifted by 28 indices.
        let mut shifted: Vec<[usize; 3]> = convex_hull(&pts[28..])
            .unwrap()
            .triangles
            .iter()
            .map(|t| [t[0] + 28, t[1] + 28, t[2] + 28])
            .collect();
        let canon = |tris: &mut Vec<[usize; 3]>| {
            for t in tris.iter_mut() {
                let r = (0..3).min_by_key(|&k| t[k]).unwrap_or(0);
                *t = [t[r], t[(r + 1) % 3], t[(r + 2) % 3]];
            }
            tris.sort_unstable();
        };
        let mut tris = h.triangles.clone();
        canon(&mut tris);
        canon(&mut shifted);
        assert_eq!(tris, shifted);
    }

    #[test]
    fn degenerate_inputs_give_clear_errors() {
        let p = |x: f64, y: f64, z: f64| Point3::new(x, y, z);
        assert_eq!(
            convex_hull(&[p(0.0, 0.0, 0.0), p(1.0, 0.0, 0.0), p(0.0, 1.0, 0.0)]).unwrap_err(),
            HullError::TooFewPoints { count: 3 }
        );
        let nan = [
            p(0.0, 0.0, 0.0),
            p(1.0, 0.0, 0.0),
            p(0.0, f64::NAN, 0.0),
            p(0.0, 0.0, 1.0),
        ];
        let err = convex_hull(&nan).unwrap_err();
        assert!(
            matches!(err, HullError::NonFinite { index: 2, .. }),
            "{err:?}"
        );
        assert!(err.to_string().contains("point 2"), "{err}");
        let same = vec![p(0.25, -3.0, 1e-9); 10];
        assert_eq!(
            convex_hull(&same).unwrap_err(),
            HullError::Coincident { count: 10 }
        );
        // On one line, with repeats; exactly collinear in binary.
        let line: Vec<Point3<f64>> = [0.0, 0.5, 0.5, 1.0, -2.0, 0.25]
            .iter()
            .map(|&t| p(1.0 + t, 2.0 - 2.0 * t, 0.5 * t))
            .collect();
        assert_eq!(
            convex_hull(&line).unwrap_err(),
            HullError::Collinear { count: 6 }
        );
        // The xy-plane lifted to z = 0.1 (not a binary fraction, but the same for all).
        let flat: Vec<Point3<f64>> = (0..50)
            .map(|i| p((i % 7) as f64 * 0.3, (i / 7) as f64 * 0.7, 0.1))
            .collect();
        let err = convex_hull(&flat).unwrap_err();
        assert_eq!(err, HullError::Coplanar { count: 50 });
        assert!(err.to_string().contains("one plane"), "{err}");
        // One ulp off that plane is no longer flat: a thin but valid hull.
        let mut thin = flat.clone();
        thin[23].z = f64::from_bits(0.1f64.to_bits() + 1);
        let h = convex_hull(&thin).unwrap();
        check_hull(&thin, &h).unwrap();
        // A flat mesh has no resting pose.
        let mesh = TriangleMesh {
            vertices: vec![
                Point3::new(0.0, 0.0, 0.0),
                Point3::new(1.0, 0.0, 0.0),
                Point3::new(0.0, 1.0, 0.0),
                Point3::new(1.0, 1.0, 0.0),
            ],
            triangles: vec![[0, 1, 2], [1, 3, 2]],
        };
        assert!(stable_poses(&mesh).is_empty());
    }

    #[test]
    fn hull_is_the_same_at_tiny_and_huge_scales() {
        // A cube with interior points and copies of its corners, scaled by powers of ten from
        // 1e-300 to 1e300 and moved off the origin by 1000 sizes: always 8 corners, 12 triangles.
        let m = box_mesh([1.0, 1.0, 1.0]);
        let mut unit: Vec<Point3<f64>> = m.vertices.iter().map(|v| v.cast()).collect();
        unit.extend(m.vertices.iter().map(|v| v.cast::<f64>()));
        unit.extend([
            Point3::new(0.1, 0.2, -0.1),
            Point3::origin(),
            Point3::new(-0.4, 0.4, 0.4),
        ]);
        for e in [-300, -150, -40, -3, 0, 3, 40, 150, 300] {
            let s = 10f64.powi(e);
            for offset in [0.0, 1000.0] {
                let pts: Vec<Point3<f64>> = unit
                    .iter()
                    .map(|q| (q + Vector3::repeat(offset)) * s)
                    .collect();
                let h = convex_hull(&pts).unwrap();
                check_hull(&pts, &h).unwrap();
                assert_eq!(h.triangles.len(), 12, "scale 1e{e}, offset {offset}");
                assert!(h.triangles.iter().flatten().all(|&i| i < 16));
            }
        }
    }

    #[test]
    fn hull_of_a_finely_gridded_box_keeps_its_facets() {
        // A 0.1 x 0.08 x 0.06 box, its 6 faces sampled by 60 x 60 vertices each (21 600
        // points, CAD-like): every point but the corners is on a face (edges and corners
        // repeat), so the exact predicates meet many zero determinants; the flat faces must
        // come out as the 6 resting facets of a box.
        let k = 60;
        let half = [0.05f32, 0.04, 0.03];
        let mut mesh = TriangleMesh {
            vertices: Vec::new(),
            triangles: Vec::new(),
        };
        for axis in 0..3 {
            let (a1, a2) = ((axis + 1) % 3, (axis + 2) % 3);
            for side in [-1.0f32, 1.0] {
                for i in 0..k {
                    for j in 0..k {
                        let t = |i: usize| -1.0 + 2.0 * i as f32 / (k - 1) as f32;
                        let mut c = [0.0; 3];
                        c[axis] = side * half[axis];
                        c[a1] = t(i) * half[a1];
                        c[a2] = t(j) * half[a2];
                        mesh.vertices.push(Point3::new(c[0], c[1], c[2]));
                    }
                }
            }
        }
        // The triangles only matter to the centre of mass: a hull mesh will do.
        let pts: Vec<Point3<f64>> = mesh.vertices.iter().map(|v| v.cast()).collect();
        let h = convex_hull(&pts).unwrap();
        check_hull(&pts[..], &h).unwrap();
        mesh.triangles = h
            .triangles
            .iter()
            .map(|t| [t[0] as u32, t[1] as u32, t[2] as u32])
            .collect();
        let poses = stable_poses(&mesh);
        assert_eq!(poses.len(), 6, "{poses:?}");
        // The two 0.1 x 0.08 faces first.
        assert!(poses[0].facet_normal_model.z.abs() > 1.0 - 1e-12);
        assert!(poses[1].facet_normal_model.z.abs() > 1.0 - 1e-12);
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(cases(48)))]
        // The strategy is unchanged from the first version, so that the seed saved in
        // proptest-regressions/stable.txt still generates the case it recorded.
        #[test]
        fn hull_encloses_all_points_and_is_a_closed_sphere(
            pts in proptest::collection::vec((-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0), 4..150)
        ) {
            let pts: Vec<Point3<f64>> = pts.iter().map(|&(x, y, z)| Point3::new(x, y, z)).collect();
            // Random doubles are never exactly coplanar.
            let h = convex_hull(&pts);
            proptest::prop_assert!(h.is_ok(), "{:?}", h.err());
            let Ok(h) = h else { return Ok(()); };
            let check = check_hull(&pts, &h);
            proptest::prop_assert!(check.is_ok(), "{:?}", check);
            let mesh = TriangleMesh {
                vertices: pts.iter().map(|p| p.cast()).collect(),
                triangles: h.triangles.iter().map(|t| [t[0] as u32, t[1] as u32, t[2] as u32]).collect(),
            };
            let (vol, closed) = crate::primitives::tests::volume_and_closed(&mesh);
            proptest::prop_assert!(closed);
            proptest::prop_assert!(vol > 0.0);
        }

        /// Few distinct points, many copies, any scale, far from the origin or not.
        #[test]
        fn hull_with_many_duplicates_at_any_scale(
            pool in proptest::collection::vec((-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0), 4..12),
            picks in proptest::collection::vec(0usize..1000, 4..200),
            exponent in -200i32..200,
            offset in proptest::sample::select(vec![0.0, 3.0, 1e4]),
        ) {
            let s = 10f64.powi(exponent);
            let pts: Vec<Point3<f64>> = picks
                .iter()
                .map(|&i| {
                    let (x, y, z) = pool[i % pool.len()];
                    Point3::new(x + offset, y + offset, z + offset) * s
                })
                .collect();
            let mut distinct: Vec<[u64; 3]> = pts.iter().map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]).collect();
            distinct.sort_unstable();
            distinct.dedup();
            match convex_hull(&pts) {
                Ok(h) => {
                    let check = check_hull(&pts, &h);
                    proptest::prop_assert!(check.is_ok(), "{:?}", check);
                }
                // Three distinct points (or fewer) are flat; four random ones are not.
                Err(e) => proptest::prop_assert!(distinct.len() <= 3, "{} distinct: {}", distinct.len(), e),
            }
        }

        /// Small-integer lattice points (full of duplicates, collinear and coplanar subsets)
        /// scaled by a power of two and shifted by up to 2^40 cells, which keeps them exact:
        /// the result must match the exact integer degeneracy.
        #[test]
        fn hull_of_lattice_points_matches_exact_degeneracy(
            cells in proptest::collection::vec((-2i64..=2, -2i64..=2, -2i64..=2), 4..80),
            exponent in -900i32..900,
            offset in proptest::sample::select(vec![0i64, 7, 1 << 40]),
            flatten in 0usize..4,
        ) {
            // flatten: 0 keeps the lattice, 1 puts it on a tilted plane, 2 on a line, 3 to
            // at most two distinct points: all exact in binary.
            let c: Vec<[i64; 3]> = cells
                .iter()
                .map(|&(x, y, z)| match flatten {
                    0 => [x, y, z],
                    1 => [x, y, 2 * x - y + 1],
                    2 => [x, -x, 3 * x],
                    _ => [x.signum(), 0, 0],
                })
                .map(|[x, y, z]| [x + offset, y + offset, z - offset])
                .collect();
            let s = 2f64.powi(exponent);
            let pts: Vec<Point3<f64>> =
                c.iter().map(|p| Point3::new(p[0] as f64 * s, p[1] as f64 * s, p[2] as f64 * s)).collect();
            let got = convex_hull(&pts);
            match (lattice_rank(&c), got) {
                (Ok(()), Ok(h)) => {
                    let check = check_hull(&pts, &h);
                    proptest::prop_assert!(check.is_ok(), "{:?}", check);
                }
                (Err(want), Err(e)) => {
                    proptest::prop_assert!(std::mem::discriminant(&want) == std::mem::discriminant(&e), "{:?} vs {:?}", want, e);
                }
                (want, got) => proptest::prop_assert!(false, "expected {:?}, got {:?}", want, got.map(|h| h.triangles.len())),
            }
        }

        /// Points on a generic plane, rounded: not exactly coplanar, so a thin valid hull (or
        /// a flat error if the rounding happens to keep them on one plane).
        #[test]
        fn nearly_coplanar_points_give_a_valid_hull_or_a_flat_error(
            uv in proptest::collection::vec((-1.0f64..1.0, -1.0f64..1.0), 4..100),
            tilt in (-1.0f64..1.0, -1.0f64..1.0, 0.1f64..1.0),
        ) {
            let n = Vector3::new(tilt.0, tilt.1, tilt.2).normalize();
            let e1 = n.cross(&Vector3::x()).normalize();
            let e2 = n.cross(&e1);
            let pts: Vec<Point3<f64>> = uv.iter().map(|&(u, v)| Point3::from(e1 * u + e2 * v + n * 0.3)).collect();
            match convex_hull(&pts) {
                Ok(h) => {
                    let check = check_hull(&pts, &h);
                    proptest::prop_assert!(check.is_ok(), "{:?}", check);
                }
                Err(e) => proptest::prop_assert!(matches!(e, HullError::Coplanar { .. }), "{}", e),
            }
        }

        #[test]
        fn stable_probabilities_sum_to_one(x in 0.01f32..0.2, y in 0.01f32..0.2, z in 0.01f32..0.2) {
            let poses = stable_poses(&box_mesh([x, y, z]));
            proptest::prop_assert_eq!(poses.len(), 6);
            let total: f64 = poses.iter().map(|p| p.probability).sum();
            proptest::prop_assert!((total - 1.0).abs() < 1e-9);
            // Bigger faces are more probable.
            let area = |n: &Vector3<f64>| {
                if n.x.abs() > 0.5 { (y * z) as f64 } else if n.y.abs() > 0.5 { (x * z) as f64 } else { (x * y) as f64 }
            };
            for w in poses.windows(2) {
                proptest::prop_assert!(area(&w[0].facet_normal_model) >= area(&w[1].facet_normal_model) - 1e-12);
            }
        }
    }

    #[test]
    fn hull_survives_many_coplanar_points() {
        // A UV sphere: every latitude ring is a coplanar circle of 48 points (this broke the
        // horizon of the former tolerance-based hull). All its vertices are on the hull.
        let m = crate::primitives::sphere_mesh(0.05, 48, 24);
        let pts: Vec<Point3<f64>> = m.vertices.iter().map(|v| v.cast()).collect();
        let h = convex_hull(&pts).unwrap();
        check_hull(&pts, &h).unwrap();
        assert_eq!(h.triangles.len(), m.triangles.len());
        let hm = TriangleMesh {
            vertices: m.vertices.clone(),
            triangles: h
                .triangles
                .iter()
                .map(|t| [t[0] as u32, t[1] as u32, t[2] as u32])
                .collect(),
        };
        let (vol, closed) = crate::primitives::tests::volume_and_closed(&hm);
        let (mvol, _) = crate::primitives::tests::volume_and_closed(&m);
        assert!(closed);
        // The hull contains the mesh (exactly), and differs from it only where rounding to f32
        // bent a quad of the sphere by about 6e-8 of the radius, against its fixed diagonal.
        assert!(vol >= mvol && vol - mvol < 1e-8 * mvol, "{vol} vs {mvol}");
        // A long capsule rests on its side.
        let poses = stable_poses(&crate::primitives::capsule_mesh(0.01, 0.1, 32, 8));
        assert!(poses[0].facet_normal_model.z.abs() < 1e-6);
    }

    #[test]
    fn cylinder_prefers_its_side_when_long() {
        let poses = stable_poses(&cylinder_mesh(0.01, 0.2, 24));
        assert!(poses[0].facet_normal_model.z.abs() < 1e-6);
    }
}
