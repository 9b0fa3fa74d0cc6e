//! Which model points a sensor at a viewpoint can see, for a model at a given pose.
//!
//! A closed CAD surface shows the sensor only its front side, so scoring it against all its points
//! would cap the fitness near 0.5. A point counts as expected-visible when its normal faces the
//! viewpoint and no other model point lies in front of it along the same viewing ray: the points
//! are binned on an angular grid around the viewing direction (cell ~ the sample spacing seen from
//! the viewpoint), and a point is visible when it is within `depth_tolerance` of the nearest point
//! of its cell (a z-buffer in angular coordinates).

use partloc_core::{Isometry3, Point3f, Vector3f};

/// Indices of the model points visible from `viewpoint` (scene frame) with the model at
/// `scene_from_model`. `spacing` is the model's sample spacing (metres).
pub fn visible_points(
    points: &[Point3f],
    normals: &[Vector3f],
    scene_from_model: &Isometry3,
    viewpoint: &nalgebra::Point3<f64>,
    spacing: f64,
) -> Vec<usize> {
    if points.is_empty() {
        return Vec::new();
    }
    let t = scene_from_model.cast::<f32>();
    let vp = viewpoint.cast::<f32>();
    let world: Vec<Point3f> = points.iter().map(|p| t * p).collect();
    let centre = world
        .iter()
        .fold(Vector3f::zeros(), |a, p| a + p.coords)
        / world.len() as f32;
    let axis = centre - vp.coords;
    let dist = axis.norm();
    if !(dist > 1e-6) {
        return (0..points.len()).collect();
    }
    let z = axis / dist;
    let helper = if z.x.abs() < 0.9 {
        Vector3f::x()
    } else {
        Vector3f::y()
    };
    let x = z.cross(&helper).normalize();
    let y = z.cross(&x);
    // Angular cell: twice the sample spacing at the part's distance, so that the front surface
    // covers every cell without holes.
    let cell = (2.0 * spacing as f32 / dist).max(1e-5);
    let depth_tolerance = 3.0 * spacing as f32;
    let mut keys = Vec::with_capacity(world.len());
    for (i, p) in world.iter().enumerate() {
        let d = p - vp;
        let n = t * normals.get(i).copied().unwrap_or_else(Vector3f::zeros);
        let r = d.norm();
        // Back-facing (normal away from the sensor by more than ~85 deg): hidden.
        if n.norm_squared() > 0.0 && n.dot(&(-d)) < 0.08 * r * n.norm() {
            continue;
        }
        let dz = d.dot(&z);
        if dz <= 0.0 {
            continue;
        }
        let u = (d.dot(&x) / dz / cell).floor() as i64;
        let v = (d.dot(&y) / dz / cell).floor() as i64;
        keys.push((u, v, r, i));
    }
    keys.sort_unstable_by(|a, b| (a.0, a.1).cmp(&(b.0, b.1)).then(a.2.total_cmp(&b.2)));
    let mut out = Vec::new();
    let mut k = 0;
    while k < keys.len() {
        let (u, v, nearest, _) = keys[k];
        while k < keys.len() && keys[k].0 == u && keys[k].1 == v {
            if keys[k].2 <= nearest + depth_tolerance {
                out.push(keys[k].3);
            }
            k += 1;
        }
    }
    out.sort_unstable();
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two parallel square sheets 5 cm apart facing the viewpoint: only the near one is visible.
    #[test]
    fn far_sheet_is_occluded() {
        let mut pts = Vec::new();
        let mut nrm = Vec::new();
        for i in 0..20 {
            for j in 0..20 {
                let (x, y) = (i as f32 * 0.002, j as f32 * 0.002);
                pts.push(Point3f::new(x, y, 0.5));
                nrm.push(Vector3f::new(0.0, 0.0, -1.0));
                pts.push(Point3f::new(x, y, 0.55));
                nrm.push(Vector3f::new(0.0, 0.0, -1.0));
            }
        }
        let vis = visible_points(
            &pts,
            &nrm,
            &Isometry3::identity(),
            &nalgebra::Point3::new(0.02, 0.02, 0.0),
            0.002,
        );
        assert!(vis.iter().all(|&i| pts[i].z < 0.52));
        assert!(vis.len() > 350, "{}", vis.len());
    }

    #[test]
    fn back_facing_points_hidden() {
        let pts = vec![Point3f::new(0.0, 0.0, 1.0), Point3f::new(0.01, 0.0, 1.0)];
        let nrm = vec![Vector3f::new(0.0, 0.0, -1.0), Vector3f::new(0.0, 0.0, 1.0)];
        let vis = visible_points(
            &pts,
            &nrm,
            &Isometry3::identity(),
            &nalgebra::Point3::origin(),
            0.002,
        );
        assert_eq!(vis, vec![0]);
    }
}
