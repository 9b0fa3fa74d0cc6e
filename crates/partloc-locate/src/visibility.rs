//! Which model points a sensor at a viewpoint can see, for a model at a given pose.
//!
//! A closed CAD surface shows the sensor only its front side, so scoring it against all its points
//! would cap the fitness near 0.5. A point counts as expected-visible when its normal faces the
//! viewpoint and no other model point lies in front of it along the same viewing ray: the points
//! are binned on an angular grid around the viewing direction (cell ~ the sample spacing seen from
//! the viewpoint), and a point is visible when it is within `depth_tolerance` of the nearest point
//! of its cell (a z-buffer in angular coordinates).

use partloc_core::{Isometry3, Point3f, Vector3f};

/// The image axes `x`, `y` of an angular image looking along the unit vector `z`: orthonormal,
/// with `x, y, z` right-handed.
fn image_axes(z: &Vector3f) -> (Vector3f, Vector3f) {
    let helper = if z.x.abs() < 0.9 {
        Vector3f::x()
    } else {
        Vector3f::y()
    };
    let x = z.cross(&helper).normalize();
    (x, z.cross(&x))
}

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
    let (x, y) = image_axes(&z);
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
    let (x, y) = image_axes(&z);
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

/// An angular image around the direction from a viewpoint to a set of points: the pixel of a
/// point is its direction's tangent coordinates divided by the cell size (radians).
pub(crate) struct ViewFrame {
    viewpoint: Point3f,
    x: Vector3f,
    y: Vector3f,
    z: Vector3f,
    cell_rad: f32,
}

impl ViewFrame {
    /// Looking from `viewpoint` at the centroid of `points`; `None` when they coincide with it.
    pub(crate) fn new(
        points: &[Point3f],
        viewpoint: &nalgebra::Point3<f64>,
        cell_rad: f32,
    ) -> Option<Self> {
        if points.is_empty() || cell_rad.is_nan() || cell_rad <= 0.0 {
            return None;
        }
        let vp = viewpoint.cast::<f32>();
        let centre =
            points.iter().fold(Vector3f::zeros(), |a, p| a + p.coords) / points.len() as f32;
        let z = (centre - vp.coords).try_normalize(1e-9)?;
        let (x, y) = image_axes(&z);
        Some(ViewFrame {
            viewpoint: vp,
            x,
            y,
            z,
            cell_rad,
        })
    }

    /// Unit direction of the ray through the centre of pixel `(u, v)`.
    pub(crate) fn ray(&self, u: i64, v: i64) -> Vector3f {
        let (a, b) = (
            (u as f32 + 0.5) * self.cell_rad,
            (v as f32 + 0.5) * self.cell_rad,
        );
        (self.z + self.x * a + self.y * b).normalize()
    }

    /// Pixel and range of `p`; `None` behind the viewpoint.
    pub(crate) fn project(&self, p: &Point3f) -> Option<(i64, i64, f32)> {
        let d = p - self.viewpoint;
        let dz = d.dot(&self.z);
        (dz > 0.0).then(|| {
            (
                (d.dot(&self.x) / dz / self.cell_rad).floor() as i64,
                (d.dot(&self.y) / dz / self.cell_rad).floor() as i64,
                d.norm(),
            )
        })
    }
}

/// For each of `points` (scene frame), whether it lies inside the silhouette they make seen from
/// `viewpoint`, not on its border: binned on an angular grid of `cell_rad`, a point is interior
/// when the 8 cells around its own are occupied too.
pub fn interior_of_silhouette(
    points: &[Point3f],
    viewpoint: &nalgebra::Point3<f64>,
    cell_rad: f32,
) -> Vec<bool> {
    let Some(frame) = ViewFrame::new(points, viewpoint, cell_rad) else {
        return vec![true; points.len()];
    };
    let cells: Vec<Option<(i64, i64)>> = points
        .iter()
        .map(|p| frame.project(p).map(|(u, v, _)| (u, v)))
        .collect();
    let occupied: std::collections::HashSet<(i64, i64)> = cells.iter().flatten().copied().collect();
    cells
        .iter()
        .map(|c| {
            c.is_some_and(|(u, v)| {
                (-1..=1).all(|dv| (-1..=1).all(|du| occupied.contains(&(u + du, v + dv))))
            })
        })
        .collect()
}

/// What the scene shows just outside a model's silhouette (see [`silhouette_continuation`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Continuation {
    /// Ring cells whose scene surface continues the model's boundary at its depth.
    pub continued: usize,
    /// Ring cells whose scene surface lies behind the boundary: a depth edge, as a real object's
    /// outline makes.
    pub edge: usize,
    /// All ring cells, with scene data or not (the table the part rests on left out of the
    /// scene leaves its cells without data).
    pub ring: usize,
}

impl Continuation {
    /// `continued / ring`: the share of the whole outline where the scene continues the
    /// model's surface. A real part's outline continues into a touching object at most along a
    /// short stretch, and a slightly misaligned pose leaves a sliver of its own face outside it;
    /// a part's face fitted onto a larger face has that face around much of it. Cells without
    /// data (the table) are in the denominator: they are outline that does not continue. 0
    /// without a ring.
    pub fn fraction(&self) -> f64 {
        if self.ring == 0 {
            0.0
        } else {
            self.continued as f64 / self.ring as f64
        }
    }
}

/// Checks the outline of a model placed in the scene: a real object's outline is a depth edge
/// (what the sensor sees just outside it lies behind it, or in front when something occludes
/// it), while a model wrongly fitted onto a face of something larger, say a part's side onto a
/// box, has that larger surface continuing outside its outline.
///
/// `model` are the model's expected-visible points in the scene frame with their `normals`,
/// `scene` the scene's points around it. Both are binned on an angular grid of `cell_rad` around
/// the direction from `viewpoint` to the model's centre, keeping the nearest range per cell. The
/// model's occupied cells, closed by one cell (to fill the gaps of its sampling and small
/// openings), are its silhouette; the cells within two of it are the ring. For a ring cell the
/// model's surface is extended from the nearest silhouette cell within two: the range at which
/// the cell's ray meets the tangent plane of that cell's model point (or that point's own range
/// where the plane is within about 15 degrees of the ray, and the extension unstable). The
/// cell's nearest scene range within `tolerance` of it continues the model, farther is an
/// edge, nearer is an occluder (not counted); cells without scene data say nothing. The
/// extension matters on a face seen obliquely, whose range changes across the two ring cells
/// by more than the tolerance. Scene points for which `ignore` holds (the table the part rests
/// on, which touches every resting part's outline) are left out.
pub fn silhouette_continuation(
    model: &[Point3f],
    normals: &[Vector3f],
    scene: &[Point3f],
    viewpoint: &nalgebra::Point3<f64>,
    cell_rad: f32,
    tolerance: f32,
    ignore: impl Fn(&Point3f) -> bool,
) -> Continuation {
    let Some(frame) = ViewFrame::new(model, viewpoint, cell_rad) else {
        return Continuation::default();
    };
    let project = |p: &Point3f| frame.project(p);
    let cells: Vec<(i64, i64, f32)> = model.iter().filter_map(project).collect();
    if cells.is_empty() {
        return Continuation::default();
    }
    let margin = 4;
    let (mut u0, mut v0, mut u1, mut v1) = (i64::MAX, i64::MAX, i64::MIN, i64::MIN);
    for &(u, v, _) in &cells {
        u0 = u0.min(u);
        v0 = v0.min(v);
        u1 = u1.max(u);
        v1 = v1.max(v);
    }
    let (u0, v0) = (u0 - margin, v0 - margin);
    let w = (u1 + margin - u0 + 1) as usize;
    let h = (v1 + margin - v0 + 1) as usize;
    if w * h > 4_000_000 {
        return Continuation::default();
    }
    let at = |u: i64, v: i64| -> Option<usize> {
        let (i, j) = (u - u0, v - v0);
        (i >= 0 && j >= 0 && (i as usize) < w && (j as usize) < h)
            .then(|| j as usize * w + i as usize)
    };
    // Nearest range per cell and the model point that has it.
    let mut depth = vec![f32::INFINITY; w * h];
    let mut nearest = vec![usize::MAX; w * h];
    for (pi, p) in model.iter().enumerate() {
        if let Some((u, v, r)) = project(p)
            && let Some(k) = at(u, v)
            && r < depth[k]
        {
            depth[k] = r;
            nearest[k] = pi;
        }
    }
    // Closing by one cell: dilate, then keep only the cells whose whole 3x3 block is in the
    // dilation. A filled gap takes the nearest range (and point) around it.
    let occupied = |d: &[f32], u: i64, v: i64| at(u, v).is_some_and(|k| d[k].is_finite());
    let mut dilated = vec![false; w * h];
    for j in 0..h as i64 {
        for i in 0..w as i64 {
            let (u, v) = (i + u0, j + v0);
            let any = (-1..=1).any(|dv| (-1..=1).any(|du| occupied(&depth, u + du, v + dv)));
            dilated[j as usize * w + i as usize] = any;
        }
    }
    let mut silhouette = depth.clone();
    let mut point_of = nearest.clone();
    for j in 0..h as i64 {
        for i in 0..w as i64 {
            let k = j as usize * w + i as usize;
            if silhouette[k].is_finite() {
                continue;
            }
            let (u, v) = (i + u0, j + v0);
            let closed = (-1..=1)
                .all(|dv| (-1..=1).all(|du| at(u + du, v + dv).is_some_and(|n| dilated[n])));
            if closed {
                for dv in -1..=1 {
                    for du in -1..=1 {
                        if let Some(n) = at(u + du, v + dv)
                            && depth[n] < silhouette[k]
                        {
                            silhouette[k] = depth[n];
                            point_of[k] = nearest[n];
                        }
                    }
                }
            }
        }
    }
    let mut scene_depth = vec![f32::INFINITY; w * h];
    for p in scene {
        if ignore(p) {
            continue;
        }
        if let Some((u, v, r)) = project(p)
            && let Some(k) = at(u, v)
        {
            scene_depth[k] = scene_depth[k].min(r);
        }
    }
    let mut out = Continuation::default();
    for j in 0..h as i64 {
        for i in 0..w as i64 {
            let k = j as usize * w + i as usize;
            let s = scene_depth[k];
            if silhouette[k].is_finite() {
                continue;
            }
            let (u, v) = (i + u0, j + v0);
            let mut boundary = usize::MAX;
            let mut boundary_range = f32::INFINITY;
            for dv in -2..=2 {
                for du in -2..=2 {
                    if let Some(n) = at(u + du, v + dv)
                        && silhouette[n] < boundary_range
                    {
                        boundary_range = silhouette[n];
                        boundary = point_of[n];
                    }
                }
            }
            if !boundary_range.is_finite() {
                continue;
            }
            out.ring += 1;
            if !s.is_finite() {
                continue;
            }
            let expected = match (model.get(boundary), normals.get(boundary)) {
                (Some(b), Some(n)) => {
                    let ray = frame.ray(u, v);
                    let cos = n.dot(&ray);
                    if cos.abs() > 0.25 {
                        let t = n.dot(&(b - frame.viewpoint)) / cos;
                        if t > 0.0 { t } else { boundary_range }
                    } else {
                        boundary_range
                    }
                }
                _ => boundary_range,
            };
            if (s - expected).abs() <= tolerance {
                out.continued += 1;
            } else if s > expected {
                out.edge += 1;
            }
        }
    }
    out
}

#[cfg(test)]
mod continuation_tests {
    use super::*;

    /// A patch of a steep face (72 degrees to the view): across the two ring cells the face's
    /// range changes by more than the tolerance, so comparing with the boundary's own range
    /// took the face continuing around the patch for an edge.
    #[test]
    fn regression_patch_on_a_steep_face_continues() {
        let vp = nalgebra::Point3::origin();
        let face = |x0: f32, x1: f32, y0: f32, y1: f32| {
            let mut p = Vec::new();
            let (nx, ny) = (((x1 - x0) / 0.0005) as i32, ((y1 - y0) / 0.0005) as i32);
            for i in 0..=nx {
                for j in 0..=ny {
                    let (x, y) = (x0 + i as f32 * 0.0005, y0 + j as f32 * 0.0005);
                    p.push(Point3f::new(x, y, 0.5 + 3.0 * x));
                }
            }
            p
        };
        let model = face(-0.01, 0.01, -0.02, 0.02);
        let n = Vector3f::new(3.0, 0.0, -1.0).normalize();
        let normals = vec![n; model.len()];
        let wall = face(-0.05, 0.05, -0.08, 0.08);
        let c = silhouette_continuation(&model, &normals, &wall, &vp, 0.004, 0.006, |_| false);
        assert!(c.fraction() > 0.5 && c.edge * 10 < c.continued, "{c:?}");
        // The patch alone in front of a far background: an edge all round.
        let mut scene = model.clone();
        scene.extend(
            face(-0.05, 0.05, -0.08, 0.08)
                .into_iter()
                .map(|p| p + Vector3f::z() * 0.1),
        );
        let c = silhouette_continuation(&model, &normals, &scene, &vp, 0.004, 0.006, |_| false);
        assert!(c.fraction() < 0.05 && c.edge > 20, "{c:?}");
    }

    fn sheet(x0: f32, x1: f32, y0: f32, y1: f32, z: f32, step: f32) -> Vec<Point3f> {
        let mut p = Vec::new();
        let (nx, ny) = (((x1 - x0) / step) as i32, ((y1 - y0) / step) as i32);
        for i in 0..=nx {
            for j in 0..=ny {
                p.push(Point3f::new(x0 + i as f32 * step, y0 + j as f32 * step, z));
            }
        }
        p
    }

    #[test]
    fn a_patch_on_a_larger_face_continues_a_box_on_a_far_table_is_an_edge() {
        let vp = nalgebra::Point3::origin();
        let model = sheet(-0.02, 0.02, -0.02, 0.02, 0.5, 0.001);
        let facing = vec![-Vector3f::z(); model.len()];
        // Scene 1: one large face at the model's depth.
        let wall = sheet(-0.1, 0.1, -0.1, 0.1, 0.5, 0.001);
        let c = silhouette_continuation(&model, &facing, &wall, &vp, 0.004, 0.006, |_| false);
        assert!(c.fraction() > 0.95, "{c:?}");
        // Scene 2: the patch itself, and a background 10 cm behind.
        let mut scene = model.clone();
        scene.extend(sheet(-0.1, 0.1, -0.1, 0.1, 0.6, 0.001));
        let c = silhouette_continuation(&model, &facing, &scene, &vp, 0.004, 0.006, |_| false);
        assert!(c.fraction() < 0.05 && c.edge > 20, "{c:?}");
        assert!(c.ring >= c.continued + c.edge);
        // Ignored points (the table) say nothing.
        let c = silhouette_continuation(&model, &facing, &wall, &vp, 0.004, 0.006, |p| p.z > 0.4);
        assert_eq!((c.continued, c.edge), (0, 0));
        assert!(c.ring > 20, "{c:?}");
    }
}

/// Which viewing rays from the sensor carry any scene data at all, at any range: an angular
/// occupancy grid of the whole scan with a summed-area table, so that "is there a point on
/// this ray, within this angle" costs four lookups. A model point whose ray has no data is a
/// pixel the sensor dropped (a stereo shadow, a dark or steep surface): no evidence either way.
/// A ray that [`ray_check`] finds empty only because its local crop of the scene ends short
/// (a surface far behind) does carry data here.
#[derive(Debug, Clone)]
pub struct RayCoverage {
    viewpoint: Point3f,
    /// Orthonormal frame at the viewpoint; `z` the mean viewing direction.
    axes: [Vector3f; 3],
    /// Tangent-plane coordinates (`x / z`, `y / z`) of the grid's first cell.
    origin: [f32; 2],
    /// Cell size in tangent-plane units (about radians near the axis).
    cell: f32,
    width: usize,
    height: usize,
    /// Summed-area table, `(width + 1) x (height + 1)`, row-major.
    sat: Vec<u32>,
}

impl RayCoverage {
    /// The coverage of `points` seen from `viewpoint` at angular resolution `cell` (coarsened so
    /// that the grid stays within 2048 cells a side). `None` without points in front of the
    /// viewpoint.
    pub fn new(points: &[Point3f], viewpoint: &nalgebra::Point3<f64>, cell: f32) -> Option<Self> {
        use rayon::prelude::*;
        let vp = viewpoint.cast::<f32>();
        // The axis: towards the mean direction of a strided sample (any axis within the view
        // works; a serial sum over a fixed sample keeps it the same on any thread count).
        let stride = (points.len() / 4096).max(1);
        let mean = points
            .iter()
            .step_by(stride)
            .filter_map(|p| (p - vp).try_normalize(1e-9))
            .fold(Vector3f::zeros(), |a, d| a + d);
        let z = mean.try_normalize(1e-9)?;
        let (x, y) = image_axes(&z);
        let axes = [x, y, z];
        // Rays more than about 80 degrees off the axis are left out (tangent coordinates blow up).
        let tangent = |p: &Point3f| -> Option<[f32; 2]> {
            let d = p - vp;
            let dz = d.dot(&z);
            if dz <= 0.0 {
                return None;
            }
            let (u, v) = (d.dot(&x) / dz, d.dot(&y) / dz);
            (u.abs() < 5.7 && v.abs() < 5.7).then_some([u, v])
        };
        // Two passes over the points, none stored: the bounds, then the occupied cells. Minimum
        // and maximum do not depend on the order of reduction, and marking a cell is idempotent,
        // so both are the same on any thread count.
        const CHUNK: usize = 16384;
        let (lo, hi) = points
            .par_chunks(CHUNK)
            .map(|chunk| {
                chunk.iter().filter_map(tangent).fold(
                    ([f32::MAX; 2], [f32::MIN; 2]),
                    |(lo, hi), q| {
                        (
                            [lo[0].min(q[0]), lo[1].min(q[1])],
                            [hi[0].max(q[0]), hi[1].max(q[1])],
                        )
                    },
                )
            })
            .reduce(
                || ([f32::MAX; 2], [f32::MIN; 2]),
                |a, b| {
                    (
                        [a.0[0].min(b.0[0]), a.0[1].min(b.0[1])],
                        [a.1[0].max(b.1[0]), a.1[1].max(b.1[1])],
                    )
                },
            );
        if lo[0] > hi[0] {
            // No point in front of the viewpoint.
            return None;
        }
        let span = (hi[0] - lo[0]).max(hi[1] - lo[1]);
        let cell = cell.max(span / 2047.0).max(1e-6);
        let width = ((hi[0] - lo[0]) / cell) as usize + 1;
        let height = ((hi[1] - lo[1]) / cell) as usize + 1;
        let occupied: Vec<std::sync::atomic::AtomicBool> = (0..width * height)
            .map(|_| std::sync::atomic::AtomicBool::new(false))
            .collect();
        points.par_chunks(CHUNK).for_each(|chunk| {
            for q in chunk.iter().filter_map(tangent) {
                let i = (((q[0] - lo[0]) / cell) as usize).min(width - 1);
                let j = (((q[1] - lo[1]) / cell) as usize).min(height - 1);
                occupied[j * width + i].store(true, std::sync::atomic::Ordering::Relaxed);
            }
        });
        let count: Vec<u32> = occupied
            .into_iter()
            .map(|o| u32::from(o.into_inner()))
            .collect();
        let w1 = width + 1;
        let mut sat = vec![0u32; w1 * (height + 1)];
        for j in 0..height {
            let mut row = 0u32;
            for i in 0..width {
                row += count[j * width + i];
                sat[(j + 1) * w1 + i + 1] = sat[j * w1 + i + 1] + row;
            }
        }
        Some(RayCoverage {
            viewpoint: vp,
            axes,
            origin: lo,
            cell,
            width,
            height,
            sat,
        })
    }

    /// True when some scene point's viewing ray lies within `radius` (tangent-plane units, about
    /// radians) of `p`'s.
    pub fn has_data_near(&self, p: &Point3f, radius: f32) -> bool {
        let d = p - self.viewpoint;
        let [x, y, z] = &self.axes;
        let dz = d.dot(z);
        if dz <= 1e-9 {
            return false;
        }
        let (u, v) = (d.dot(x) / dz, d.dot(y) / dz);
        let cell_range = |c: f32, lo: f32, n: usize| -> Option<(usize, usize)> {
            let a = ((c - radius - lo) / self.cell).floor();
            let b = ((c + radius - lo) / self.cell).floor();
            if b < 0.0 || a >= n as f32 {
                return None;
            }
            Some((a.max(0.0) as usize, (b as usize).min(n - 1)))
        };
        let (Some((i0, i1)), Some((j0, j1))) = (
            cell_range(u, self.origin[0], self.width),
            cell_range(v, self.origin[1], self.height),
        ) else {
            return false;
        };
        let w1 = self.width + 1;
        let s = |i: usize, j: usize| self.sat[j * w1 + i];
        s(i1 + 1, j1 + 1) + s(i0, j0) > s(i0, j1 + 1) + s(i1 + 1, j0)
    }
}

#[cfg(test)]
mod coverage_tests {
    use super::*;

    /// A wall 1 m in front of the origin with a square hole: rays through the hole have no data,
    /// rays at the wall do, and a point far in front of the wall on a wall ray too.
    #[test]
    fn rays_through_a_hole_have_no_data() {
        let mut wall = Vec::new();
        for i in -100..=100 {
            for j in -100..=100 {
                let (x, y) = (i as f32 * 0.002, j as f32 * 0.002);
                if x.abs() < 0.05 && y.abs() < 0.05 {
                    continue;
                }
                wall.push(Point3f::new(x, y, 1.0));
            }
        }
        let cov = RayCoverage::new(&wall, &nalgebra::Point3::origin(), 0.001).unwrap();
        // Through the hole's middle, at any range.
        assert!(!cov.has_data_near(&Point3f::new(0.0, 0.0, 0.5), 0.004));
        assert!(!cov.has_data_near(&Point3f::new(0.01, -0.01, 2.0), 0.004));
        // On the wall, and in front of it on the same ray.
        assert!(cov.has_data_near(&Point3f::new(0.1, 0.1, 1.0), 0.004));
        assert!(cov.has_data_near(&Point3f::new(0.05, 0.05, 0.5), 0.004));
        // Near the hole's edge: within the radius of the wall's rays.
        assert!(cov.has_data_near(&Point3f::new(0.047, 0.0, 1.0), 0.004));
        assert!(!cov.has_data_near(&Point3f::new(0.04, 0.0, 1.0), 0.004));
        // Behind the sensor and off the grid.
        assert!(!cov.has_data_near(&Point3f::new(0.0, 0.0, -1.0), 0.004));
        assert!(!cov.has_data_near(&Point3f::new(5.0, 0.0, 1.0), 0.004));
    }
}
