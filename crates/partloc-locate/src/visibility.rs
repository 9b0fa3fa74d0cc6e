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
    let centre = world.iter().fold(Vector3f::zeros(), |a, p| a + p.coords) / world.len() as f32;
    let axis = centre - vp.coords;
    let dist = axis.norm();
    if dist.is_nan() || dist <= 1e-6 {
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

/// Fraction of `points` (scene frame) that the sensor at `viewpoint` would have seen in front of
/// the observed surface: along the point's viewing ray the scene holds a surface farther than the
/// point by more than `tolerance`. A part at a right pose occludes what lies behind it, so such
/// free-space violations are near zero; a wrong pose floats parts of the model in space the
/// sensor saw through. Rays with no scene data say nothing (missing pixels are common at edges).
///
/// `scene` is binned on an angular grid of cell `cell_rad` around the direction to the points'
/// centre; the nearest scene range of a cell is compared, so a violation needs every scene point
/// of the cell to lie behind the model point.
pub fn see_through_fraction(
    points: &[Point3f],
    scene: &[Point3f],
    viewpoint: &nalgebra::Point3<f64>,
    cell_rad: f32,
    tolerance: f32,
) -> f64 {
    let c = ray_check(points, scene, viewpoint, cell_rad, tolerance);
    let violations = c.iter().filter(|&&r| r == RayCheck::SeeThrough).count();
    if points.is_empty() {
        0.0
    } else {
        violations as f64 / points.len() as f64
    }
}

/// What the sensor saw along a model point's viewing ray.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RayCheck {
    /// No scene data on the ray.
    Unknown,
    /// The nearest scene surface is at the point's range (within the tolerance).
    Consistent,
    /// A scene surface lies in front of the point: it is occluded by something else.
    Occluded,
    /// The scene surface lies behind the point: the sensor saw through it.
    SeeThrough,
}

/// Classifies each point's viewing ray against the scene (see [`see_through_fraction`]).
pub fn ray_check(
    points: &[Point3f],
    scene: &[Point3f],
    viewpoint: &nalgebra::Point3<f64>,
    cell_rad: f32,
    tolerance: f32,
) -> Vec<RayCheck> {
    if points.is_empty() {
        return Vec::new();
    }
    let vp = viewpoint.cast::<f32>();
    let centre = points.iter().fold(Vector3f::zeros(), |a, p| a + p.coords) / points.len() as f32;
    let Some(z) = (centre - vp.coords).try_normalize(1e-9) else {
        return vec![RayCheck::Unknown; points.len()];
    };
    let helper = if z.x.abs() < 0.9 {
        Vector3f::x()
    } else {
        Vector3f::y()
    };
    let x = z.cross(&helper).normalize();
    let y = z.cross(&x);
    let key = |p: &Point3f| -> Option<((i64, i64), f32)> {
        let d = p - vp;
        let dz = d.dot(&z);
        if dz <= 1e-6 {
            return None;
        }
        let u = (d.dot(&x) / dz / cell_rad).floor() as i64;
        let v = (d.dot(&y) / dz / cell_rad).floor() as i64;
        Some(((u, v), d.norm()))
    };
    let mut cells: Vec<((i64, i64), f32)> = scene.iter().filter_map(key).collect();
    cells.sort_unstable_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
    // Nearest scene range per cell.
    cells.dedup_by(|b, a| a.0 == b.0);
    points
        .iter()
        .map(|p| {
            let Some((k, r)) = key(p) else {
                return RayCheck::Unknown;
            };
            match cells.binary_search_by(|c| c.0.cmp(&k)) {
                Err(_) => RayCheck::Unknown,
                Ok(i) if cells[i].1 > r + tolerance => RayCheck::SeeThrough,
                Ok(i) if cells[i].1 < r - tolerance => RayCheck::Occluded,
                Ok(_) => RayCheck::Consistent,
            }
        })
        .collect()
}

#[cfg(test)]
mod see_through_tests {
    use super::*;

    #[test]
    fn floating_sheet_in_front_of_a_wall_violates() {
        let vp = nalgebra::Point3::origin();
        let wall: Vec<Point3f> = (0..40)
            .flat_map(|i| {
                (0..40).map(move |j| {
                    Point3f::new(-0.04 + i as f32 * 0.002, -0.04 + j as f32 * 0.002, 0.6)
                })
            })
            .collect();
        let on_wall: Vec<Point3f> = wall
            .iter()
            .step_by(7)
            .map(|p| Point3f::new(p.x, p.y, 0.601))
            .collect();
        let floating: Vec<Point3f> = wall
            .iter()
            .step_by(7)
            .map(|p| Point3f::new(p.x, p.y, 0.55))
            .collect();
        let behind: Vec<Point3f> = wall
            .iter()
            .step_by(7)
            .map(|p| Point3f::new(p.x, p.y, 0.65))
            .collect();
        let cell = 0.004 / 0.6;
        assert!(see_through_fraction(&on_wall, &wall, &vp, cell, 0.006) < 0.01);
        // The outer ring of the nearer sheet projects past the wall: unknown, not a violation.
        assert!(see_through_fraction(&floating, &wall, &vp, cell, 0.006) > 0.75);
        assert!(see_through_fraction(&behind, &wall, &vp, cell, 0.006) < 0.01);
    }
}
