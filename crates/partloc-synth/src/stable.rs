//! Convex hull and quasi-static resting poses of a rigid part on a plane.
//!
//! A part dropped on a table comes to rest on a facet of its convex hull; the facet is stable
//! when the centre of mass projects inside it. The probability of each resting facet is taken
//! as the solid angle it subtends from the centre of mass: the quasi-static estimator (a part
//! released in a uniformly random orientation, moving slowly, ends on the facet its gravity
//! vector points through; see Goldberg et al., "Part pose statistics: estimators and
//! experiments", IEEE Trans. Robotics and Automation 15(5), 1999). Probability that would go to
//! an unstable facet (the part tips off it) is dropped and the rest renormalised.

use nalgebra::{Point3, UnitQuaternion, Vector3};
use partloc_core::TriangleMesh;
use std::collections::HashMap;

/// A convex hull with outward, counter-clockwise triangles.
#[derive(Debug, Clone)]
pub struct ConvexHull {
    /// The input points (the hull refers to them by index).
    pub points: Vec<Point3<f64>>,
    /// Hull triangles, counter-clockwise seen from outside.
    pub triangles: Vec<[usize; 3]>,
}

#[derive(Debug, Clone, Copy)]
struct Face {
    v: [usize; 3],
    n: Vector3<f64>,
    d: f64,
    alive: bool,
}

fn make_face(p: &[Point3<f64>], v: [usize; 3]) -> Face {
    let n = (p[v[1]] - p[v[0]]).cross(&(p[v[2]] - p[v[0]]));
    let n = n / n.norm().max(1e-300);
    Face {
        v,
        n,
        d: n.dot(&p[v[0]].coords),
        alive: true,
    }
}

/// SplitMix64: a stateless hash for the joggle.
fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Convex hull by Quickhull (Barber, Dobkin & Huhdanpaa, ACM TOMS 22(4), 1996): each face keeps
/// the points outside it; the farthest one replaces the faces it sees by a cone to their
/// horizon. About `O(n log n)`. Returns `None` for
/// fewer than 4 points or when all points are (nearly) coplanar.
pub fn convex_hull(points: &[Point3<f64>]) -> Option<ConvexHull> {
    let n = points.len();
    if n < 4 {
        return None;
    }
    let mut lo = points[0];
    let mut hi = points[0];
    for q in points {
        lo = lo.inf(q);
        hi = hi.sup(q);
    }
    let scale = (hi - lo).norm();
    if scale.is_nan() || scale <= 0.0 || !scale.is_finite() {
        return None;
    }
    // Joggle (Barber et al., "The Quickhull algorithm for convex hulls", ACM TOMS 1996, option
    // QJ): a tiny deterministic perturbation puts the points in general position, so that no
    // point lies within the visibility tolerance of a face plane (CAD meshes and primitives are
    // full of coplanar vertices, which otherwise break the horizon). The hull refers to the
    // original points; they lie inside it within the joggle, 2e-6 of the bounding diagonal.
    let joggle = 1e-6 * scale;
    let p: Vec<Point3<f64>> = points
        .iter()
        .enumerate()
        .map(|(i, q)| {
            let h = |k: u64| {
                let z = splitmix(i as u64 * 3 + k);
                (z >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
            };
            q + Vector3::new(h(0), h(1), h(2)) * joggle
        })
        .collect();
    let p = &p[..];
    // Visibility tolerance: far below the joggle, far above rounding.
    let eps = 1e-13 * scale;
    // Degenerate (flat or thin) input: extents below ten joggles.
    let degenerate = 1e-5 * scale;
    // Initial tetrahedron: two extreme points along x, the farthest from their line, the
    // farthest from their plane.
    let i0 = (0..n).min_by(|&a, &b| p[a].x.total_cmp(&p[b].x))?;
    let i1 = (0..n).max_by(|&a, &b| {
        (p[a] - p[i0])
            .norm_squared()
            .total_cmp(&(p[b] - p[i0]).norm_squared())
    })?;
    let dir = (p[i1] - p[i0]).normalize();
    let line_dist = |q: &Point3<f64>| {
        let r = q - p[i0];
        (r - dir * r.dot(&dir)).norm()
    };
    let i2 = (0..n).max_by(|&a, &b| line_dist(&p[a]).total_cmp(&line_dist(&p[b])))?;
    if line_dist(&p[i2]) < degenerate {
        return None;
    }
    let pn = (p[i1] - p[i0]).cross(&(p[i2] - p[i0])).normalize();
    let plane_dist = |q: &Point3<f64>| pn.dot(&(q - p[i0]));
    let i3 = (0..n).max_by(|&a, &b| plane_dist(&p[a]).abs().total_cmp(&plane_dist(&p[b]).abs()))?;
    if plane_dist(&p[i3]).abs() < degenerate {
        return None;
    }
    let centre = Point3::from((p[i0].coords + p[i1].coords + p[i2].coords + p[i3].coords) / 4.0);
    let mut faces: Vec<Face> = Vec::new();
    for v in [[i0, i1, i2], [i0, i3, i1], [i1, i3, i2], [i0, i2, i3]] {
        let mut f = make_face(p, v);
        if f.n.dot(&centre.coords) - f.d > 0.0 {
            f = make_face(p, [v[0], v[2], v[1]]);
        }
        faces.push(f);
    }
    let seeds = [i0, i1, i2, i3];
    let dist = |f: &Face, k: usize| f.n.dot(&p[k].coords) - f.d;
    // Directed edge -> the face that contains it (twins give the neighbours).
    let mut edge_face: HashMap<(usize, usize), usize> = HashMap::new();
    for (fi, f) in faces.iter().enumerate() {
        for e in 0..3 {
            edge_face.insert((f.v[e], f.v[(e + 1) % 3]), fi);
        }
    }
    // Quickhull outside sets (Barber et al. 1996): every point outside the current hull
    // belongs to one face it sees; a point inside is dropped for good.
    let mut outside: Vec<Vec<usize>> = vec![Vec::new(); 4];
    for k in 0..n {
        if seeds.contains(&k) {
            continue;
        }
        if let Some(fi) = (0..4).find(|&fi| dist(&faces[fi], k) > eps) {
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
        // The farthest outside point is certainly a hull vertex (lowest index on ties).
        let apex = outside[f0]
            .iter()
            .copied()
            .fold((usize::MAX, f64::NEG_INFINITY), |(bk, bd), k| {
                let d = dist(&faces[f0], k);
                if d > bd { (k, d) } else { (bk, bd) }
            })
            .0;
        // Faces the apex sees: a connected cap around f0 (points are in general position).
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
                    let vis = dist(&faces[g], apex) > eps;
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
        for k in orphans {
            if k == apex {
                continue;
            }
            if let Some(fi) = (first_new..faces.len()).find(|&fi| dist(&faces[fi], k) > eps) {
                outside[fi].push(k);
            }
        }
        for fi in (first_new..faces.len()).rev() {
            if !outside[fi].is_empty() {
                stack.push(fi);
            }
        }
    }
    Some(ConvexHull {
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

/// Stable resting poses of `mesh`, most probable first. Empty when the hull is degenerate.
pub fn stable_poses(mesh: &TriangleMesh) -> Vec<StablePose> {
    let pts: Vec<Point3<f64>> = mesh.vertices.iter().map(|v| v.cast::<f64>()).collect();
    let Some(hull) = convex_hull(&pts) else {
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
        // The face-centre point may join the hull (it is on the face; the joggle decides).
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

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]
        #[test]
        fn hull_encloses_all_points_and_is_a_closed_sphere(
            pts in proptest::collection::vec((-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0), 4..150)
        ) {
            let pts: Vec<Point3<f64>> = pts.iter().map(|&(x, y, z)| Point3::new(x, y, z)).collect();
            let Some(h) = convex_hull(&pts) else { return Ok(()); };
            for t in &h.triangles {
                let f = make_face(&pts, *t);
                for p in &pts {
                    // Inside within the joggle (2e-6 of the diagonal, about 3.5).
                    proptest::prop_assert!(f.n.dot(&p.coords) - f.d < 1e-5);
                }
            }
            let mesh = TriangleMesh {
                vertices: pts.iter().map(|p| p.cast()).collect(),
                triangles: h.triangles.iter().map(|t| [t[0] as u32, t[1] as u32, t[2] as u32]).collect(),
            };
            let (vol, closed) = crate::primitives::tests::volume_and_closed(&mesh);
            proptest::prop_assert!(closed);
            proptest::prop_assert!(vol > 0.0);
            // Euler: V - E + F = 2 for the hull's used vertices.
            let mut used: Vec<usize> = h.triangles.iter().flatten().copied().collect();
            used.sort_unstable();
            used.dedup();
            let f = h.triangles.len() as i64;
            proptest::prop_assert_eq!(used.len() as i64 - 3 * f / 2 + f, 2);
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
        // horizon before the joggle). All its vertices are on the hull.
        let m = crate::primitives::sphere_mesh(0.05, 48, 24);
        let pts: Vec<Point3<f64>> = m.vertices.iter().map(|v| v.cast()).collect();
        let h = convex_hull(&pts).unwrap();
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
        assert!((vol - mvol).abs() < 1e-12, "{vol} vs {mvol}");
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
