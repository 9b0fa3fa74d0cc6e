//! Built-in meshes: boxes and the demo part, so that partloc runs without any file.

use crate::{Point3f, TriangleMesh};

/// A closed axis-aligned box with outward (counter-clockwise) triangles.
pub fn cuboid(min: [f32; 3], max: [f32; 3]) -> TriangleMesh {
    let v = |x: usize, y: usize, z: usize| {
        Point3f::new(
            if x == 1 { max[0] } else { min[0] },
            if y == 1 { max[1] } else { min[1] },
            if z == 1 { max[2] } else { min[2] },
        )
    };
    let vertices = vec![
        v(0, 0, 0),
        v(1, 0, 0),
        v(1, 1, 0),
        v(0, 1, 0),
        v(0, 0, 1),
        v(1, 0, 1),
        v(1, 1, 1),
        v(0, 1, 1),
    ];
    let triangles = vec![
        [0, 2, 1],
        [0, 3, 2], // z = min, normal -z
        [4, 5, 6],
        [4, 6, 7], // z = max, normal +z
        [0, 1, 5],
        [0, 5, 4], // y = min, normal -y
        [3, 7, 6],
        [3, 6, 2], // y = max, normal +y
        [0, 4, 7],
        [0, 7, 3], // x = min, normal -x
        [1, 2, 6],
        [1, 6, 5], // x = max, normal +x
    ];
    TriangleMesh {
        vertices,
        triangles,
    }
}

/// Concatenates meshes (no boolean union: touching parts keep their inner faces).
pub fn concatenate(parts: &[TriangleMesh]) -> TriangleMesh {
    let mut out = TriangleMesh::default();
    for p in parts {
        let base = out.vertices.len() as u32;
        out.vertices.extend_from_slice(&p.vertices);
        out.triangles.extend(
            p.triangles
                .iter()
                .map(|t| [t[0] + base, t[1] + base, t[2] + base]),
        );
    }
    out
}

/// The demo part, in metres: a DIN-rail relay-like housing of 18 x 92 x 64 mm like the thesis
/// relay, with a raised label step at one end, a terminal block sticking out of one side and a
/// rail clip below the other end, so that no rotation maps it onto itself (a 180 degree flip of
/// a plain box would fit the same partial view). Origin at the corner of the main body; 26 x 92 x
/// 70 mm overall.
pub fn demo_part() -> TriangleMesh {
    concatenate(&[
        // main body
        cuboid([0.0, 0.0, 0.0], [0.018, 0.092, 0.045]),
        // label step at the far end
        cuboid([0.0, 0.056, 0.045], [0.018, 0.092, 0.064]),
        // terminal block out of the +x side, near end
        cuboid([0.018, 0.004, 0.010], [0.026, 0.026, 0.036]),
        // rail clip below the far end
        cuboid([0.004, 0.066, -0.006], [0.014, 0.088, 0.0]),
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cuboid_area_and_outward_normals() {
        let m = cuboid([0.0, 0.0, 0.0], [1.0, 2.0, 3.0]);
        assert!((m.area() - 2.0 * (2.0 + 3.0 + 6.0)).abs() < 1e-9);
        let c = Point3f::new(0.5, 1.0, 1.5);
        for t in &m.triangles {
            let a = m.vertices[t[0] as usize];
            let b = m.vertices[t[1] as usize];
            let d = m.vertices[t[2] as usize];
            let n = (b - a).cross(&(d - a));
            assert!(n.dot(&(a - c)) > 0.0, "triangle {t:?} faces inwards");
        }
    }

    #[test]
    fn demo_part_size() {
        let b = demo_part().bounds().unwrap();
        let e = b.extent();
        assert!((e.x - 0.026).abs() < 1e-6 && (e.y - 0.092).abs() < 1e-6);
        assert!((e.z - 0.070).abs() < 1e-6);
    }
}
