//! Triangle meshes (part models).

use crate::Point3f;
use crate::cloud::Aabb;

/// An indexed triangle mesh. Triangles are counter-clockwise seen from outside.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TriangleMesh {
    /// Vertex positions.
    pub vertices: Vec<Point3f>,
    /// Vertex indices of each triangle.
    pub triangles: Vec<[u32; 3]>,
}

impl TriangleMesh {
    /// Checks that every index refers to a vertex.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.vertices.len();
        for (t, tri) in self.triangles.iter().enumerate() {
            for &i in tri {
                if i as usize >= n {
                    return Err(format!(
                        "triangle {t} refers to vertex {i}, but there are only {n} vertices"
                    ));
                }
            }
        }
        Ok(())
    }

    /// Bounds of the vertices.
    pub fn bounds(&self) -> Option<Aabb> {
        Aabb::from_points(self.vertices.iter())
    }

    /// Total surface area.
    pub fn area(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let a = self.vertices[t[0] as usize].cast::<f64>();
                let b = self.vertices[t[1] as usize].cast::<f64>();
                let c = self.vertices[t[2] as usize].cast::<f64>();
                0.5 * (b - a).cross(&(c - a)).norm()
            })
            .sum()
    }

    /// Multiplies every coordinate by `factor` (unit conversion).
    pub fn scale(&mut self, factor: f32) {
        for v in &mut self.vertices {
            v.coords *= factor;
        }
    }

    /// Applies `target_from_source`.
    pub fn transform(&mut self, target_from_source: &crate::Isometry3) {
        let m = target_from_source.cast::<f32>();
        for v in &mut self.vertices {
            *v = m * *v;
        }
    }
}
