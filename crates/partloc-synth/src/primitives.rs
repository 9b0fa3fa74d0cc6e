//! Closed triangle meshes of scene primitives (metres, counter-clockwise seen from outside).

use nalgebra::Vector3;
use partloc_core::{Point3f, TriangleMesh};

/// Adds the quad `a b c d` (two triangles), wound so that its normal points along `outward`.
fn push_quad(m: &mut TriangleMesh, q: [u32; 4], outward: Vector3<f32>) {
    let p = |i: u32| m.vertices[i as usize].coords;
    let n = (p(q[1]) - p(q[0])).cross(&(p(q[2]) - p(q[0])));
    let q = if n.dot(&outward) >= 0.0 {
        q
    } else {
        [q[0], q[3], q[2], q[1]]
    };
    m.triangles.push([q[0], q[1], q[2]]);
    m.triangles.push([q[0], q[2], q[3]]);
}

fn push_tri(m: &mut TriangleMesh, t: [u32; 3], outward: Vector3<f32>) {
    let p = |i: u32| m.vertices[i as usize].coords;
    let n = (p(t[1]) - p(t[0])).cross(&(p(t[2]) - p(t[0])));
    if n.dot(&outward) >= 0.0 {
        m.triangles.push(t);
    } else {
        m.triangles.push([t[0], t[2], t[1]]);
    }
}

fn push_vertex(m: &mut TriangleMesh, x: f32, y: f32, z: f32) -> u32 {
    m.vertices.push(Point3f::new(x, y, z));
    (m.vertices.len() - 1) as u32
}

/// An axis-aligned box with the given full extents, centred at the origin.
pub fn box_mesh(size: [f32; 3]) -> TriangleMesh {
    let h = [0.5 * size[0], 0.5 * size[1], 0.5 * size[2]];
    box_between([-h[0], -h[1], -h[2]], [h[0], h[1], h[2]])
}

/// An axis-aligned box between two corners.
pub fn box_between(lo: [f32; 3], hi: [f32; 3]) -> TriangleMesh {
    let mut m = TriangleMesh::default();
    for i in 0..8u32 {
        let x = if i & 1 == 0 { lo[0] } else { hi[0] };
        let y = if i & 2 == 0 { lo[1] } else { hi[1] };
        let z = if i & 4 == 0 { lo[2] } else { hi[2] };
        push_vertex(&mut m, x, y, z);
    }
    // Faces as (vertex mask bit, side): the four corners having that bit equal to side.
    for axis in 0..3 {
        for side in 0..2u32 {
            let bit = 1u32 << axis;
            let corners: Vec<u32> = (0..8u32)
                .filter(|i| ((i & bit) != 0) == (side == 1))
                .collect();
            // corners are ordered by binary index: (0,1,2,3) of the remaining two bits form a
            // grid; reorder to a cycle 0 1 3 2.
            let q = [corners[0], corners[1], corners[3], corners[2]];
            let mut n = Vector3::zeros();
            n[axis] = if side == 1 { 1.0 } else { -1.0 };
            push_quad(&mut m, q, n);
        }
    }
    m
}

/// The table: a slab of `size_x` x `size_y` whose top face is the plane `z = 0`.
pub fn table_mesh(size_x: f32, size_y: f32, thickness: f32) -> TriangleMesh {
    box_between(
        [-0.5 * size_x, -0.5 * size_y, -thickness],
        [0.5 * size_x, 0.5 * size_y, 0.0],
    )
}

/// A cylinder of `radius` along z, from `z = -height/2` to `z = height/2`, with `segments`
/// facets around (at least 3).
pub fn cylinder_mesh(radius: f32, height: f32, segments: usize) -> TriangleMesh {
    let n = segments.max(3);
    let mut m = TriangleMesh::default();
    let hz = 0.5 * height;
    for k in 0..n {
        let a = std::f32::consts::TAU * k as f32 / n as f32;
        push_vertex(&mut m, radius * a.cos(), radius * a.sin(), -hz);
        push_vertex(&mut m, radius * a.cos(), radius * a.sin(), hz);
    }
    let bottom = push_vertex(&mut m, 0.0, 0.0, -hz);
    let top = push_vertex(&mut m, 0.0, 0.0, hz);
    for k in 0..n {
        let j = (k + 1) % n;
        let (b0, t0, b1, t1) = (
            2 * k as u32,
            2 * k as u32 + 1,
            2 * j as u32,
            2 * j as u32 + 1,
        );
        let mid = std::f32::consts::TAU * (k as f32 + 0.5) / n as f32;
        push_quad(
            &mut m,
            [b0, b1, t1, t0],
            Vector3::new(mid.cos(), mid.sin(), 0.0),
        );
        push_tri(&mut m, [bottom, b0, b1], -Vector3::z());
        push_tri(&mut m, [top, t0, t1], Vector3::z());
    }
    m
}

/// A capsule along z: a cylinder of `radius` and straight length `length` with hemispherical
/// caps (total length `length + 2 radius`). `segments` around, `rings` per hemisphere.
pub fn capsule_mesh(radius: f32, length: f32, segments: usize, rings: usize) -> TriangleMesh {
    let n = segments.max(3);
    let r = rings.max(1);
    let mut m = TriangleMesh::default();
    // Latitude rows from the north pole (exclusive) to the south pole (exclusive): the upper
    // hemisphere's rows at +length/2, then the lower one's at -length/2.
    let mut rows: Vec<(f32, f32)> = Vec::new(); // (z, ring radius)
    for i in 1..=r {
        let phi = std::f32::consts::FRAC_PI_2 * (1.0 - i as f32 / r as f32);
        rows.push((0.5 * length + radius * phi.sin(), radius * phi.cos()));
    }
    for i in 0..r {
        let phi = -std::f32::consts::FRAC_PI_2 * (i as f32 / r as f32);
        if i == 0 && length <= 0.0 {
            continue; // sphere: the equator row is already there
        }
        rows.push((-0.5 * length + radius * phi.sin(), radius * phi.cos()));
    }
    let north = push_vertex(&mut m, 0.0, 0.0, 0.5 * length + radius);
    for &(z, rr) in &rows {
        for k in 0..n {
            let a = std::f32::consts::TAU * k as f32 / n as f32;
            push_vertex(&mut m, rr * a.cos(), rr * a.sin(), z);
        }
    }
    let south = push_vertex(&mut m, 0.0, 0.0, -0.5 * length - radius);
    let idx = |row: usize, k: usize| (1 + row * n + k % n) as u32;
    let outward = |m: &TriangleMesh, ids: &[u32]| {
        let c: Vector3<f32> = ids
            .iter()
            .map(|&i| m.vertices[i as usize].coords)
            .sum::<Vector3<f32>>()
            / ids.len() as f32;
        // Outward from the capsule's axis segment.
        let zc = c.z.clamp(-0.5 * length, 0.5 * length);
        c - Vector3::new(0.0, 0.0, zc)
    };
    for k in 0..n {
        let t = [north, idx(0, k), idx(0, k + 1)];
        let o = outward(&m, &t);
        push_tri(&mut m, t, o);
        let last = rows.len() - 1;
        let t = [south, idx(last, k), idx(last, k + 1)];
        let o = outward(&m, &t);
        push_tri(&mut m, t, o);
    }
    for row in 0..rows.len() - 1 {
        for k in 0..n {
            let q = [
                idx(row, k),
                idx(row, k + 1),
                idx(row + 1, k + 1),
                idx(row + 1, k),
            ];
            let o = outward(&m, &q);
            push_quad(&mut m, q, o);
        }
    }
    m
}

/// A sphere of `radius` centred at the origin.
pub fn sphere_mesh(radius: f32, segments: usize, rings: usize) -> TriangleMesh {
    capsule_mesh(radius, 0.0, segments, rings)
}

/// A tote (open-top box) standing on `z = 0`: outer extents `size_x` x `size_y` x `height`,
/// walls and floor `wall` thick, as one closed surface (outside, rim and inside).
pub fn tote_mesh(size_x: f32, size_y: f32, height: f32, wall: f32) -> TriangleMesh {
    let (ox, oy) = (0.5 * size_x, 0.5 * size_y);
    let (ix, iy) = (ox - wall, oy - wall);
    let mut m = TriangleMesh::default();
    let ring = |m: &mut TriangleMesh, hx: f32, hy: f32, z: f32| -> [u32; 4] {
        [
            push_vertex(m, -hx, -hy, z),
            push_vertex(m, hx, -hy, z),
            push_vertex(m, hx, hy, z),
            push_vertex(m, -hx, hy, z),
        ]
    };
    let ob = ring(&mut m, ox, oy, 0.0);
    let ot = ring(&mut m, ox, oy, height);
    let it = ring(&mut m, ix, iy, height);
    let ib = ring(&mut m, ix, iy, wall);
    let side_normal = |k: usize| -> Vector3<f32> {
        // Edge k goes from corner k to corner k+1: -y, +x, +y, -x sides.
        match k {
            0 => -Vector3::y(),
            1 => Vector3::x(),
            2 => Vector3::y(),
            _ => -Vector3::x(),
        }
    };
    push_quad(&mut m, ob, -Vector3::z());
    push_quad(&mut m, ib, Vector3::z());
    for k in 0..4 {
        let j = (k + 1) % 4;
        push_quad(&mut m, [ob[k], ob[j], ot[j], ot[k]], side_normal(k));
        push_quad(&mut m, [ot[k], ot[j], it[j], it[k]], Vector3::z());
        // Inner walls face the cavity.
        push_quad(&mut m, [it[k], it[j], ib[j], ib[k]], -side_normal(k));
    }
    m
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use std::collections::HashMap;

    /// Signed volume (positive for outward winding) and whether every directed edge appears
    /// once with its reverse once (closed, consistently oriented).
    pub(crate) fn volume_and_closed(m: &TriangleMesh) -> (f64, bool) {
        let mut edges: HashMap<(u32, u32), i32> = HashMap::new();
        let mut vol = 0.0;
        for t in &m.triangles {
            for k in 0..3 {
                *edges.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
            }
            let p = |i: u32| m.vertices[i as usize].coords.cast::<f64>();
            vol += p(t[0]).dot(&p(t[1]).cross(&p(t[2]))) / 6.0;
        }
        let closed = edges
            .iter()
            .all(|(&(a, b), &c)| c == 1 && edges.get(&(b, a)) == Some(&1));
        (vol, closed)
    }

    #[test]
    fn box_is_closed_with_its_volume() {
        let (v, closed) = volume_and_closed(&box_mesh([0.1, 0.2, 0.3]));
        assert!(closed);
        assert!((v - 0.006).abs() < 1e-9, "{v}");
    }

    #[test]
    fn cylinder_volume_approaches_pi_r2_h() {
        let n = 64;
        let (v, closed) = volume_and_closed(&cylinder_mesh(0.05, 0.2, n));
        assert!(closed);
        // Inscribed polygon area: n/2 r^2 sin(2 pi / n).
        let expect =
            0.5 * n as f64 * 0.05f64.powi(2) * (std::f64::consts::TAU / n as f64).sin() * 0.2;
        assert!((v - expect).abs() < 1e-7, "{v} vs {expect}");
    }

    #[test]
    fn sphere_and_capsule_are_closed_and_near_analytic_volume() {
        let (v, closed) = volume_and_closed(&sphere_mesh(0.1, 48, 24));
        assert!(closed);
        let s = 4.0 / 3.0 * std::f64::consts::PI * 1e-3;
        assert!(v < s && v > 0.98 * s, "{v} vs {s}");
        let (v, closed) = volume_and_closed(&capsule_mesh(0.1, 0.2, 48, 24));
        assert!(closed);
        let c = s + std::f64::consts::PI * 0.01 * 0.2;
        assert!(v < c && v > 0.98 * c, "{v} vs {c}");
    }

    #[test]
    fn tote_is_closed_and_its_volume_is_outer_minus_cavity() {
        let (v, closed) = volume_and_closed(&tote_mesh(0.32, 0.24, 0.1, 0.006));
        assert!(closed);
        let expect = 0.32 * 0.24 * 0.1 - (0.32 - 0.012) * (0.24 - 0.012) * (0.1 - 0.006);
        assert!((v - expect).abs() < 1e-7, "{v} vs {expect}");
    }

    #[test]
    fn table_top_is_at_zero() {
        let t = table_mesh(1.0, 0.5, 0.03);
        let b = t.bounds().unwrap();
        assert_eq!(b.max.z, 0.0);
        assert!((b.min.z + 0.03).abs() < 1e-7);
        assert!(volume_and_closed(&t).1);
    }
}
