//! Physical plausibility of a pose: a rigid part cannot occupy space inside another object.
//!
//! A pose can fit the scene's surface well and still be impossible. The false positives on scenes
//! without the part (`partloc synth --mode absent`) were of this kind: the bushing's flange fitted
//! onto the top of a cylinder or a box with its hub sunk inside it, an L-bracket laid over two
//! faces of a box with its plate and rib inside the box. The sensor sees those parts of the
//! model behind the distractor's surface: the fitness leaves them out as occluded.
//!
//! What tells such a pose from a part that is merely hidden behind something in front of it is
//! the depth of the hidden points behind the surface that hides them. A separate object in
//! front of the part hides it behind its own thickness and the free space between them; a
//! model point a few millimetres to a few centimetres behind a foreign surface (one the model
//! does not explain) lies inside the object that surface belongs to, for every object at least
//! that thick. [`embedded_count`] counts such points.
//!
//! A pose can also put model points where the sensor saw through them to a surface far behind:
//! the box part's pins and raised step fitted over a plain distractor box with the table 5 to
//! 20 cm behind them, a box fitted onto one plate of the L-bracket with the rest of it
//! hanging in front of the table. The decision's see-through test looks at the scene within the
//! pose's bounding ball, where those rays carry no data; [`far_see_through`] follows them
//! through the whole scan, where a
//! shift of the pose by a voxel would not undo it.
//!
//! A part's through holes are free space: the sensor sees through them to what lies behind the
//! part. The L-bracket laid onto the top face of a distractor box whose outline matches its
//! plate fits every visible point, and the box's top shows through the plate's holes at the
//! level of the plate's own face; [`filled_holes`] counts the rays through the holes (and into
//! recesses such as a bore seen at an angle) where the scan lies there.

use crate::visibility::ViewFrame;
use partloc_core::{Point3f, Vector3f};
use rayon::prelude::*;

/// Settings of [`embedded_count`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EmbeddedSettings {
    /// Angular cell of the depth image the scene is binned into (radians).
    pub cell_rad: f32,
    /// A model point counts only when the foreign surface lies more than this in front of it
    /// (metres): the sensor's depth noise, with margin.
    pub tolerance: f32,
    /// ... and less than this (metres): the thickness every object in the scene is assumed to
    /// have at least behind its visible surface.
    pub depth: f32,
}

/// The number of `model` points (the whole model at its pose, scene frame, hidden sides
/// included) that lie behind a foreign surface of the scene by more than `settings.tolerance`
/// and less than `settings.depth`, seen from `viewpoint`. `scene` is binned on an angular grid;
/// in each cell the nearest scene point is the surface the sensor saw there. That surface is
/// foreign when `explained` says the model at its pose does not account for it (no model point
/// near it); a point behind the model's own front surface is hidden by the part itself and says
/// nothing. Rays without scene data say nothing either.
pub fn embedded_count(
    model: &[Point3f],
    scene: &[Point3f],
    viewpoint: &nalgebra::Point3<f64>,
    settings: &EmbeddedSettings,
    explained: impl Fn(&Point3f) -> bool,
) -> usize {
    let Some(frame) = ViewFrame::new(model, viewpoint, settings.cell_rad) else {
        return 0;
    };
    // Nearest scene point per cell: (cell, range, index), sorted by cell.
    let mut cells: Vec<((i64, i64), f32, usize)> = scene
        .iter()
        .enumerate()
        .filter_map(|(i, p)| frame.project(p).map(|(u, v, r)| ((u, v), r, i)))
        .collect();
    cells.sort_unstable_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)).then(a.2.cmp(&b.2)));
    cells.dedup_by(|b, a| a.0 == b.0);
    // Whether each cell's surface is foreign, asked once per cell that a model point needs.
    let mut foreign: Vec<Option<bool>> = vec![None; cells.len()];
    let mut count = 0;
    for p in model {
        let Some((u, v, r)) = frame.project(p) else {
            continue;
        };
        let Ok(k) = cells.binary_search_by(|c| c.0.cmp(&(u, v))) else {
            continue;
        };
        let gap = r - cells[k].1;
        if gap <= settings.tolerance || gap >= settings.depth {
            continue;
        }
        let is_foreign = *foreign[k].get_or_insert_with(|| !explained(&scene[cells[k].2]));
        if is_foreign {
            count += 1;
        }
    }
    count
}

/// For each of `points` (a model's expected-visible points, scene frame), whether the sensor
/// saw through it to a surface behind it, anywhere in the whole scan `scene`, robustly to a
/// small error of the pose: binned on an angular grid of `cell_rad` from `viewpoint` (nearest
/// scene range per cell), the point's own cell holds data and every cell within `margin` cells
/// of it that holds data lies more than `tolerance` behind the point. A point on a face seen
/// at a grazing angle or next to the part's outline, which a pose a voxel off moves off the
/// scene's silhouette, has the part's own surface in a neighbouring cell and does not count.
/// Only the scene points whose rays lie within the angular footprint of `points` (a cone
/// around their mean direction, widened by the margin) are binned. For the rays that a check
/// against a local crop of the scene left without data (a surface far behind the crop).
pub fn far_see_through(
    points: &[Point3f],
    scene: &[Point3f],
    viewpoint: &nalgebra::Point3<f64>,
    cell_rad: f32,
    tolerance: f32,
    margin: i64,
) -> Vec<bool> {
    let Some(frame) = ViewFrame::new(points, viewpoint, cell_rad) else {
        return vec![false; points.len()];
    };
    let vp = viewpoint.cast::<f32>();
    let dirs: Vec<Vector3f> = points
        .iter()
        .filter_map(|p| (p - vp).try_normalize(1e-9))
        .collect();
    let Some(axis) = dirs
        .iter()
        .fold(Vector3f::zeros(), |a, d| a + d)
        .try_normalize(1e-9)
    else {
        return vec![false; points.len()];
    };
    let widest = dirs
        .iter()
        .map(|d| d.dot(&axis).clamp(-1.0, 1.0).acos())
        .fold(0.0f32, f32::max);
    let cone = (widest + (margin + 2) as f32 * cell_rad).min(std::f32::consts::FRAC_PI_2);
    let cos2 = cone.cos() * cone.cos();
    // In parallel; rayon's collect keeps the scene's order, and the per-cell minimum below
    // does not depend on it.
    let mut cells: Vec<((i64, i64), f32)> = scene
        .par_iter()
        .filter(|q| {
            // Within the cone: cos(angle) >= cos_cone, squared (no root per point).
            let d = *q - vp;
            let along = d.dot(&axis);
            along > 0.0 && along * along >= cos2 * d.norm_squared()
        })
        .filter_map(|q| frame.project(q).map(|(u, v, r)| ((u, v), r)))
        .collect();
    cells.sort_unstable_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
    cells.dedup_by(|b, a| a.0 == b.0);
    let range = |u: i64, v: i64| {
        cells
            .binary_search_by(|c| c.0.cmp(&(u, v)))
            .ok()
            .map(|k| cells[k].1)
    };
    points
        .iter()
        .map(|p| {
            let Some((u, v, r)) = frame.project(p) else {
                return false;
            };
            range(u, v).is_some()
                && (-margin..=margin).all(|du| {
                    (-margin..=margin)
                        .all(|dv| range(u + du, v + dv).is_none_or(|s| s > r + tolerance))
                })
        })
        .collect()
}

/// Settings of [`filled_holes`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HoleSettings {
    /// Angular cell of the depth images (radians).
    pub cell_rad: f32,
    /// How far (cells) the rim of a hole is looked for from a ray through it, in each of the
    /// four image directions.
    pub reach: i64,
    /// A scan surface counts as filling the hole when it lies within this distance (metres)
    /// of the rim's front face extended across the hole, and nearer it than half the part's
    /// thickness at the rim.
    pub tolerance: f32,
    /// Recesses too: rays along which the scan lies in front of the model's first surface
    /// around them (the bore of the flanged cylinder seen at an angle).
    pub recess: bool,
}

/// What the scan shows through the holes of a model at a pose (see [`filled_holes`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct HoleFill {
    /// Cells whose ray passes through a hole of the model (no model surface on it, model
    /// surface on all four sides of it) and meets the scan.
    pub holes: usize,
    /// Those where the scan's surface lies at the depth of the rim's front face: inside the
    /// hole, where the model claims free space.
    pub filled: usize,
}

impl HoleFill {
    /// `filled / holes` (0 without a hole).
    pub fn fraction(&self) -> f64 {
        if self.holes == 0 {
            0.0
        } else {
            self.filled as f64 / self.holes as f64
        }
    }
}

/// How much of the scan lies inside the holes and recesses of a model at its pose, seen from
/// `viewpoint`: a part claims the space of its holes free, so the sensor looks through them
/// (or into them) to whatever lies behind the rim's front face, at least the part's thickness
/// there (or the recess's depth). A pose that lays a part with holes onto a face of another
/// object whose outline matches the part's (the L-bracket's plate on a box's top face, the
/// flanged cylinder's face on a cylinder's or a box's top) has that face showing through the
/// holes flush with the rim.
///
/// `model` holds all the model's points at the pose (scene frame, hidden sides included),
/// `front` and `front_normals` its self-visible points with their normals, `scene` the scan
/// near the pose. On an angular grid of `settings.cell_rad` (nearest range per cell), a cell is
/// a candidate when it holds no model point after a closing by one cell (a ray through the
/// model; the closing fills the gaps of the sampling, so holes narrower than three cells are
/// not seen), or, with `settings.recess`, when the scan lies more than `settings.tolerance` in
/// front of the model's first surface around it (the nearest range of the 3x3 block, which
/// again fills the sampling's gaps: a bore seen at an angle, its wall hidden behind the scan).
/// It is in a hole when, within `settings.reach` cells in each of the four image directions, a
/// cell holds a front point facing the sensor (normal within 60 degrees of the ray), with
/// `recess` one the scan does not hide: the rim. The nearest of the four rims' tangent plane,
/// met by the cell's ray, is the rim face's level across the hole (the rim point's own range
/// where the plane is within 15 degrees of the ray). The hole is filled along the cell's ray
/// when the scan lies at that level, within the tolerance and within half the model's depth
/// extent along the rim's ray (its thickness there): a scan surface behind the part's back
/// face (the table under a plate) does not count, however thin the part.
pub fn filled_holes(
    model: &[Point3f],
    front: &[Point3f],
    front_normals: &[Vector3f],
    scene: &[Point3f],
    viewpoint: &nalgebra::Point3<f64>,
    settings: &HoleSettings,
) -> HoleFill {
    let Some(frame) = ViewFrame::new(front, viewpoint, settings.cell_rad) else {
        return HoleFill::default();
    };
    let projected: Vec<(i64, i64, f32)> = model.iter().filter_map(|p| frame.project(p)).collect();
    let Some(&(u_first, v_first, _)) = projected.first() else {
        return HoleFill::default();
    };
    let (mut u0, mut v0, mut u1, mut v1) = (u_first, v_first, u_first, v_first);
    for &(u, v, _) in &projected {
        u0 = u0.min(u);
        v0 = v0.min(v);
        u1 = u1.max(u);
        v1 = v1.max(v);
    }
    let w = (u1 - u0 + 1) as usize;
    let h = (v1 - v0 + 1) as usize;
    if w * h > 4_000_000 {
        return HoleFill::default();
    }
    let at = |u: i64, v: i64| -> Option<usize> {
        let (i, j) = (u - u0, v - v0);
        (i >= 0 && j >= 0 && (i as usize) < w && (j as usize) < h)
            .then(|| j as usize * w + i as usize)
    };
    // The model's depth extent per cell (hidden points included).
    let mut near = vec![f32::INFINITY; w * h];
    let mut far = vec![f32::NEG_INFINITY; w * h];
    for &(u, v, r) in &projected {
        if let Some(k) = at(u, v) {
            near[k] = near[k].min(r);
            far[k] = far[k].max(r);
        }
    }
    // The nearest front point per cell that faces the sensor (cos > 0.5).
    let vp = viewpoint.cast::<f32>();
    let mut face = vec![usize::MAX; w * h];
    let mut face_r = vec![f32::INFINITY; w * h];
    for (i, p) in front.iter().enumerate() {
        let Some((u, v, r)) = frame.project(p) else {
            continue;
        };
        let Some(k) = at(u, v) else {
            continue;
        };
        let n = front_normals
            .get(i)
            .copied()
            .unwrap_or_else(Vector3f::zeros);
        let facing = n.dot(&(vp - p)) / (r * n.norm()).max(1e-12);
        if facing >= 0.5 && r < face_r[k] {
            face[k] = i;
            face_r[k] = r;
        }
    }
    // Closing by one cell of the model's occupancy.
    let occupied = |u: i64, v: i64| at(u, v).is_some_and(|k| near[k].is_finite());
    let mut dilated = vec![false; w * h];
    for j in 0..h as i64 {
        for i in 0..w as i64 {
            let (u, v) = (i + u0, j + v0);
            dilated[j as usize * w + i as usize] =
                (-1..=1).any(|dv| (-1..=1).any(|du| occupied(u + du, v + dv)));
        }
    }
    let closed = |u: i64, v: i64| {
        (-1..=1).all(|dv| (-1..=1).all(|du| at(u + du, v + dv).is_some_and(|n| dilated[n])))
    };
    // The scan's nearest range per cell.
    let mut scan = vec![f32::INFINITY; w * h];
    for q in scene {
        if let Some((u, v, r)) = frame.project(q)
            && let Some(k) = at(u, v)
        {
            scan[k] = scan[k].min(r);
        }
    }
    let mut out = HoleFill::default();
    for j in 0..h as i64 {
        for i in 0..w as i64 {
            let (u, v) = (i + u0, j + v0);
            let k = j as usize * w + i as usize;
            if !scan[k].is_finite() {
                continue;
            }
            // A ray through the model (no surface on it), or, with `recess`, one along which
            // the scan lies in front of the model's first surface around it (the 3x3 block's
            // nearest range, which fills the gaps of the sampling).
            let through = !near[k].is_finite() && !closed(u, v);
            let first = (-1..=1)
                .flat_map(|dv| (-1..=1).map(move |du| (du, dv)))
                .filter_map(|(du, dv)| at(u + du, v + dv))
                .map(|n| near[n])
                .fold(f32::INFINITY, f32::min);
            let recess = settings.recess && first > scan[k] + settings.tolerance;
            if !through && !recess {
                continue;
            }
            // The nearest rim cell in each of the four directions (a front point facing the
            // sensor that the scan does not hide); all four needed.
            let mut rims = [usize::MAX; 4];
            for (slot, (du, dv)) in [(1, 0), (-1, 0), (0, 1), (0, -1)].into_iter().enumerate() {
                if let Some(n) = (1..=settings.reach).find_map(|s| {
                    at(u + du * s, v + dv * s).filter(|&n| {
                        face[n] != usize::MAX
                            && (!settings.recess || face_r[n] <= scan[n] + settings.tolerance)
                    })
                }) {
                    rims[slot] = n;
                }
            }
            if rims.contains(&usize::MAX) {
                continue;
            }
            out.holes += 1;
            let ray = frame.ray(u, v);
            // Filled: the scan at the level of the rim's face extended across the hole.
            let at_level = |n: usize| {
                let p = front[face[n]];
                let normal = front_normals
                    .get(face[n])
                    .copied()
                    .unwrap_or_else(Vector3f::zeros);
                let across = normal.dot(&ray);
                let level = if across.abs() >= 0.25 * normal.norm() {
                    normal.dot(&(p - vp)) / across
                } else {
                    face_r[n]
                };
                let tolerance = settings.tolerance.min(0.5 * (far[n] - near[n]));
                (scan[k] - level).abs() <= tolerance
            };
            // The nearest of the four rims (in cells along its direction).
            let nearest = [(1, 0), (-1, 0), (0, 1), (0, -1)]
                .iter()
                .zip(&rims)
                .map(|(&(du, dv), &n)| {
                    let (ru, rv) = ((n % w) as i64 + u0, (n / w) as i64 + v0);
                    ((ru - u) * du + (rv - v) * dv, n)
                })
                .min_by_key(|&(d, _)| d)
                .map_or(usize::MAX, |(_, n)| n);
            let filled = at_level(nearest);
            if filled {
                out.filled += 1;
            }
        }
    }
    out
}

/// The size of the largest group of `points` linked at `link` (metres): points closer than
/// `link` to a member join its group (single linkage). For the model points the sensor saw
/// through: a strip along the outline (edge dropout, a pose a voxel off) stays a small group
/// of a few points across, a feature of the part predicted where the scan shows what lies
/// behind it (pins hanging over the table) is one group as large as the feature.
pub fn largest_group(points: &[Point3f], link: f32) -> usize {
    let Ok(tree) = partloc_cloud::KdTree::new(points) else {
        return 0;
    };
    crate::cluster::euclidean_clusters(points, &tree, link, 1)
        .iter()
        .map(Vec::len)
        .max()
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// Points of an axis-aligned box's faces that face the viewpoint, on a grid of `step`.
    fn box_front(min: [f32; 3], max: [f32; 3], vp: [f32; 3], step: f32) -> Vec<Point3f> {
        let mut out = Vec::new();
        for axis in 0..3 {
            let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
            let na = ((max[a] - min[a]) / step).round() as usize;
            let nb = ((max[b] - min[b]) / step).round() as usize;
            for side in [min[axis], max[axis]] {
                // The face is seen when the viewpoint is on its outer side.
                let outward = if side == min[axis] { -1.0 } else { 1.0 };
                if (vp[axis] - side) * outward <= 0.0 {
                    continue;
                }
                for i in 0..=na {
                    for j in 0..=nb {
                        let mut p = [0.0f32; 3];
                        p[axis] = side;
                        p[a] = min[a] + i as f32 * step;
                        p[b] = min[b] + j as f32 * step;
                        out.push(Point3f::new(p[0], p[1], p[2]));
                    }
                }
            }
        }
        out
    }

    /// A solid block of points (all of a small part's volume) centred at `c`, half size `h`.
    fn blob(c: [f32; 3], h: f32, step: f32) -> Vec<Point3f> {
        let n = (2.0 * h / step).round() as i32;
        let mut out = Vec::new();
        for i in 0..=n {
            for j in 0..=n {
                for k in 0..=n {
                    out.push(Point3f::new(
                        c[0] - h + i as f32 * step,
                        c[1] - h + j as f32 * step,
                        c[2] - h + k as f32 * step,
                    ));
                }
            }
        }
        out
    }

    fn settings() -> EmbeddedSettings {
        EmbeddedSettings {
            cell_rad: 0.002 / 0.6,
            tolerance: 0.006,
            depth: 0.04,
        }
    }

    /// A 10 cm box seen from above and in front (its top and front faces); a small part inside
    /// it, 2 cm behind its faces, is embedded; the same part 8 cm behind the box (a separate
    /// object hidden by it) is not, nor is one beside it in free view.
    #[test]
    fn a_part_inside_a_box_is_embedded_one_behind_it_is_not() {
        let vp = [0.0f32, -0.5, 0.5];
        let viewpoint = nalgebra::Point3::new(0.0, -0.5, 0.5);
        let scene = box_front([-0.05, -0.05, 0.0], [0.05, 0.05, 0.1], vp, 0.002);
        let foreign = |_: &Point3f| false;
        // Inside, near the front top edge: 2 cm behind both visible faces.
        let inside = blob([0.0, -0.03, 0.08], 0.01, 0.002);
        let n = embedded_count(&inside, &scene, &viewpoint, &settings(), foreign);
        assert!(n * 10 > inside.len() * 8, "{n} of {}", inside.len());
        // Behind the box, 8 cm behind its faces along the rays: hidden, not inside.
        let behind = blob([0.0, 0.12, 0.03], 0.01, 0.002);
        assert_eq!(
            embedded_count(&behind, &scene, &viewpoint, &settings(), foreign),
            0
        );
        // Beside the box, nothing in front of it.
        let beside = blob([0.12, -0.03, 0.02], 0.01, 0.002);
        assert_eq!(
            embedded_count(&beside, &scene, &viewpoint, &settings(), foreign),
            0
        );
    }

    /// Points hidden behind a surface the model explains (its own front side) are not embedded;
    /// nor are points within the noise tolerance of the surface.
    #[test]
    fn own_surface_and_noise_band_say_nothing() {
        let vp = [0.0f32, -0.5, 0.5];
        let viewpoint = nalgebra::Point3::new(0.0, -0.5, 0.5);
        let scene = box_front([-0.05, -0.05, 0.0], [0.05, 0.05, 0.1], vp, 0.002);
        let inside = blob([0.0, -0.03, 0.08], 0.01, 0.002);
        assert_eq!(
            embedded_count(&inside, &scene, &viewpoint, &settings(), |_| true),
            0
        );
        // The box's own surface points, 3 mm behind (less than the tolerance).
        let shifted: Vec<Point3f> = scene
            .iter()
            .map(|p| p + (p - Point3f::new(0.0, -0.5, 0.5)).normalize() * 0.003)
            .collect();
        assert_eq!(
            embedded_count(&shifted, &scene, &viewpoint, &settings(), |_| false),
            0
        );
        // 1 cm behind: within the depth.
        let deeper: Vec<Point3f> = scene
            .iter()
            .map(|p| p + (p - Point3f::new(0.0, -0.5, 0.5)).normalize() * 0.01)
            .collect();
        let n = embedded_count(&deeper, &scene, &viewpoint, &settings(), |_| false);
        assert!(n * 10 > deeper.len() * 9, "{n} of {}", deeper.len());
        // Without scene data (an empty scene), nothing.
        assert_eq!(
            embedded_count(&deeper, &[], &viewpoint, &settings(), |_| false),
            0
        );
    }

    /// Points on a horizontal square of half size `h` at height `z`, `step` apart.
    fn square(h: f32, z: f32, step: f32) -> Vec<Point3f> {
        let n = (2.0 * h / step).round() as i32;
        (0..=n)
            .flat_map(|i| {
                (0..=n).map(move |j| Point3f::new(-h + i as f32 * step, -h + j as f32 * step, z))
            })
            .collect()
    }

    /// A small sheet 0.5 m from the sensor over a table 1 m away: a crop of the scene around the
    /// sheet holds no data on its rays, the whole scan shows the table behind it (seen
    /// through), except next to another surface at its own depth. The same sheet under a wall 0.3 m away is occluded, one on the table is not seen
    /// through, and rays off the scan say nothing.
    #[test]
    fn far_see_through_finds_the_surface_behind_the_crop() {
        use crate::visibility::{RayCheck, ray_check};
        let viewpoint = nalgebra::Point3::origin();
        let table = square(0.3, 1.0, 0.002);
        let sheet = square(0.01, 0.5, 0.002);
        let cell = 0.002 / 0.5;
        let crop: Vec<Point3f> = table
            .iter()
            .filter(|p| (**p - Point3f::new(0.0, 0.0, 0.5)).norm() < 0.1)
            .copied()
            .collect();
        assert!(crop.is_empty());
        let local = ray_check(&sheet, &crop, &viewpoint, cell, 0.009);
        assert!(local.iter().all(|r| *r == RayCheck::Unknown));
        let far = far_see_through(&sheet, &table, &viewpoint, cell, 0.009, 2);
        assert!(far.iter().all(|&b| b), "{far:?}");
        let mut with_wall = table.clone();
        with_wall.extend(square(0.05, 0.3, 0.001));
        assert!(
            far_see_through(&sheet, &with_wall, &viewpoint, cell, 0.009, 2)
                .iter()
                .all(|&b| !b)
        );
        let on_table = square(0.01, 1.0, 0.002);
        assert!(
            far_see_through(&on_table, &table, &viewpoint, cell, 0.009, 2)
                .iter()
                .all(|&b| !b)
        );
        // Beyond the table's edge: no data.
        let off: Vec<Point3f> = sheet
            .iter()
            .map(|p| p + Vector3f::new(0.4, 0.0, 0.0))
            .collect();
        assert!(
            far_see_through(&off, &table, &viewpoint, cell, 0.009, 2)
                .iter()
                .all(|&b| !b)
        );
        // Another surface at the sheet's depth just beside it (2 mm gap): the sheet's points
        // within the margin of it (two cells, 4 mm at the sheet) do not count, the rest do.
        let mut beside = table.clone();
        beside.extend(
            square(0.02, 0.5, 0.001)
                .into_iter()
                .map(|p| p + Vector3f::new(0.032, 0.0, 0.0)),
        );
        let far = far_see_through(&sheet, &beside, &viewpoint, cell, 0.009, 2);
        let counted = far.iter().filter(|&&b| b).count();
        assert!(
            counted > sheet.len() / 3 && counted < sheet.len() * 9 / 10,
            "{counted} of {}",
            sheet.len()
        );
    }

    /// A 60 mm square plate, `thick` thick, top face at `z = 0.5` facing a sensor at the origin,
    /// with a round through hole of radius 6 mm at `(10, 0)` mm: all its surface samples (1 mm
    /// apart) and the front ones (top face and the hole's wall facing the sensor) with their
    /// normals.
    fn holed_plate(thick: f32) -> (Vec<Point3f>, Vec<Point3f>, Vec<Vector3f>) {
        let (cx, r) = (0.01f32, 0.006f32);
        let in_hole = |x: f32, y: f32| (x - cx).hypot(y) < r;
        let (mut all, mut front, mut normals) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..=60 {
            for j in 0..=60 {
                let (x, y) = (-0.03 + i as f32 * 0.001, -0.03 + j as f32 * 0.001);
                if in_hole(x, y) {
                    continue;
                }
                all.push(Point3f::new(x, y, 0.5));
                all.push(Point3f::new(x, y, 0.5 + thick));
                front.push(Point3f::new(x, y, 0.5));
                normals.push(Vector3f::new(0.0, 0.0, -1.0));
            }
        }
        let n = (std::f32::consts::TAU * r / 0.001).ceil() as usize;
        let layers = (thick / 0.001).round() as usize;
        for k in 0..n {
            let a = k as f32 * std::f32::consts::TAU / n as f32;
            for l in 0..=layers {
                let p = Point3f::new(cx + r * a.cos(), r * a.sin(), 0.5 + l as f32 * 0.001);
                all.push(p);
                // The wall's normal points into the hole; the side facing the sensor is seen.
                let normal = Vector3f::new(-a.cos(), -a.sin(), 0.0);
                if normal.dot(&(Point3f::origin() - p)) > 0.0 {
                    front.push(p);
                    normals.push(normal);
                }
            }
        }
        (all, front, normals)
    }

    fn hole_settings() -> HoleSettings {
        HoleSettings {
            cell_rad: 0.0015 / 0.5,
            reach: 10,
            tolerance: 0.003,
            recess: true,
        }
    }

    /// A plate lying on a table: through its hole the scan shows the table at the plate's
    /// back face (5 mm behind the rim), not filled; the same plate laid flush onto a larger
    /// face (the scan continuing at the plate's top through the hole) is filled; a plate
    /// without a hole has none; a 1 mm sheet on the table (the table 1 mm behind the rim, within
    /// the noise tolerance) does not count as filled either, nor does a scene without data.
    #[test]
    fn the_scan_inside_a_hole_flush_with_its_rim_fills_it() {
        let viewpoint = nalgebra::Point3::origin();
        let (all, front, normals) = holed_plate(0.005);
        // The scan of a plate on a table: its top face, and the table through the hole.
        let on_table: Vec<Point3f> = front
            .iter()
            .filter(|p| p.z == 0.5)
            .copied()
            .chain(square(0.05, 0.505, 0.001))
            .collect();
        let f = filled_holes(
            &all,
            &front,
            &normals,
            &on_table,
            &viewpoint,
            &hole_settings(),
        );
        assert!(f.holes > 20, "{f:?}");
        assert!(f.fraction() < 0.05, "{f:?}");
        // Laid onto a box's top face: the face at the rim's level through the hole.
        let flush = square(0.04, 0.5, 0.001);
        let f = filled_holes(&all, &front, &normals, &flush, &viewpoint, &hole_settings());
        assert!(f.holes > 20 && f.fraction() > 0.9, "{f:?}");
        // No hole: nothing to fill.
        let plain = square(0.03, 0.5, 0.001);
        let f = filled_holes(
            &plain,
            &plain,
            &vec![-Vector3f::z(); plain.len()],
            &flush,
            &viewpoint,
            &hole_settings(),
        );
        assert_eq!(f, HoleFill::default());
        // A 1 mm sheet on the table: the table 1 mm behind the rim is its back face.
        let (all, front, normals) = holed_plate(0.001);
        let sheet_on_table: Vec<Point3f> = front
            .iter()
            .filter(|p| p.z == 0.5)
            .copied()
            .chain(square(0.05, 0.501, 0.001))
            .collect();
        let f = filled_holes(
            &all,
            &front,
            &normals,
            &sheet_on_table,
            &viewpoint,
            &hole_settings(),
        );
        assert!(f.holes > 20 && f.filled == 0, "{f:?}");
        assert_eq!(
            filled_holes(&all, &front, &normals, &[], &viewpoint, &hole_settings()),
            HoleFill::default()
        );
    }

    /// A blind hole (the plate's hole closed by a bottom at its back face, 5 mm deep): the scan
    /// flush with the rim hides the bottom and fills it; the scan of the part itself, the
    /// bottom seen through the opening, does not; without `recess` the blind hole is not seen.
    #[test]
    fn the_scan_flush_over_a_blind_hole_fills_it() {
        let viewpoint = nalgebra::Point3::origin();
        let (mut all, mut front, mut normals) = holed_plate(0.005);
        let bottom: Vec<Point3f> = square(0.006, 0.505, 0.001)
            .into_iter()
            .map(|p| p + Vector3f::new(0.01, 0.0, 0.0))
            .filter(|p| (p.x - 0.01).hypot(p.y) < 0.006)
            .collect();
        all.extend(&bottom);
        front.extend(&bottom);
        normals.extend(std::iter::repeat_n(-Vector3f::z(), bottom.len()));
        let flush = square(0.04, 0.5, 0.001);
        // The cells within one of the rim see the rim in their 3x3 block: the inner ones count.
        let f = filled_holes(&all, &front, &normals, &flush, &viewpoint, &hole_settings());
        assert!(f.holes > 8 && f.fraction() > 0.9, "{f:?}");
        let own: Vec<Point3f> = front.iter().filter(|p| p.z >= 0.5).copied().collect();
        let f = filled_holes(&all, &front, &normals, &own, &viewpoint, &hole_settings());
        assert_eq!(f.filled, 0, "{f:?}");
        let through_only = HoleSettings {
            recess: false,
            ..hole_settings()
        };
        let f = filled_holes(&all, &front, &normals, &flush, &viewpoint, &through_only);
        assert_eq!(f, HoleFill::default());
    }

    /// A strip one point wide along an outline and a compact patch of the same number of
    /// points: the patch is one group, the strip too; two patches apart are two groups.
    #[test]
    fn largest_group_links_neighbours_only() {
        let patch = square(0.005, 0.5, 0.001);
        assert_eq!(largest_group(&patch, 0.0015), patch.len());
        let mut two = patch.clone();
        two.extend(patch.iter().map(|p| p + Vector3f::new(0.02, 0.0, 0.0)));
        assert_eq!(largest_group(&two, 0.0015), patch.len());
        // Points 2 mm apart do not link at 1.5 mm.
        let sparse: Vec<Point3f> = (0..10)
            .map(|i| Point3f::new(i as f32 * 0.002, 0.0, 0.5))
            .collect();
        assert_eq!(largest_group(&sparse, 0.0015), 1);
        assert_eq!(largest_group(&[], 0.0015), 0);
    }

    /// Surface samples of a flanged bushing (flange radius 30 mm, 6 mm thick; hub radius 16 mm,
    /// 40 mm long), flange at `z = 0..6 mm`, hub up (model frame, metres), about 1 mm apart.
    fn bushing_points() -> Vec<Point3f> {
        let mut out = Vec::new();
        let ring = |r: f32, z: f32, out: &mut Vec<Point3f>| {
            let n = (std::f32::consts::TAU * r / 0.001).ceil() as usize;
            for k in 0..n {
                let a = k as f32 * std::f32::consts::TAU / n as f32;
                out.push(Point3f::new(r * a.cos(), r * a.sin(), z));
            }
        };
        for i in 0..=6 {
            ring(0.030, i as f32 * 0.001, &mut out);
        }
        for i in 6..=40 {
            ring(0.016, i as f32 * 0.001, &mut out);
        }
        for i in 0..=30 {
            let r = i as f32 * 0.001;
            ring(r.max(0.0005), 0.0, &mut out);
            if r >= 0.016 {
                ring(r, 0.006, &mut out);
            } else {
                ring(r.max(0.0005), 0.040, &mut out);
            }
        }
        out
    }

    /// Regression: on an absent-part image (`partloc synth --mode absent`, seed 5, image 47) the
    /// bushing was reported found with its flange fitted into the top of a standing cylinder and
    /// its hub inside the cylinder (fitness 0.978, continuation 0.144; every other check passed).
    /// The scene is rendered here: a cylinder of radius 34 mm, 100 mm tall, and a bushing
    /// standing on the table beside it. The pose inside the cylinder is embedded; the rendered
    /// bushing's own pose is not.
    #[test]
    fn regression_hub_sunk_into_a_cylinder_is_embedded() {
        use partloc_core::Isometry3;
        use partloc_synth::primitives::{cylinder_mesh, table_mesh};
        use partloc_synth::{RenderObject, render};
        let eye = nalgebra::Point3::new(0.05, -0.42, 0.38);
        let target = nalgebra::Point3::new(0.02, 0.0, 0.04);
        let z = (target - eye).normalize();
        let x = z.cross(&nalgebra::Vector3::z()).normalize();
        let y = z.cross(&x);
        let rot = nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_rows(&[
            x.transpose(),
            y.transpose(),
            z.transpose(),
        ]));
        let rq = nalgebra::UnitQuaternion::from_rotation_matrix(&rot);
        let camera_from_world =
            Isometry3::from_parts(nalgebra::Translation3::from(-(rq * eye.coords)), rq);
        let table = table_mesh(0.8, 0.8, 0.02);
        let cylinder = cylinder_mesh(0.034, 0.1, 48);
        let disc = cylinder_mesh(0.030, 0.006, 48);
        let hub = cylinder_mesh(0.016, 0.040, 48);
        // The bushing on the table, 9 cm beside the cylinder (flange down).
        let beside = Isometry3::translation(0.09, 0.0, 0.0);
        let objects = [
            RenderObject {
                mesh: &table,
                world_from_object: Isometry3::identity(),
                id: 1,
                cull_back_faces: true,
            },
            RenderObject {
                mesh: &cylinder,
                world_from_object: Isometry3::translation(0.0, 0.0, 0.05),
                id: 2,
                cull_back_faces: true,
            },
            RenderObject {
                mesh: &disc,
                world_from_object: beside * Isometry3::translation(0.0, 0.0, 0.003),
                id: 3,
                cull_back_faces: true,
            },
            RenderObject {
                mesh: &hub,
                world_from_object: beside * Isometry3::translation(0.0, 0.0, 0.020),
                id: 4,
                cull_back_faces: true,
            },
        ];
        let camera = partloc_synth::scene::d415_camera();
        let out = render(&objects, &camera, &camera_from_world);
        // The depth image back to points, in the camera frame (the viewpoint is the origin).
        let mut scene = Vec::new();
        for v in 0..out.depth_m.height {
            for u in 0..out.depth_m.width {
                let d = out.depth_m.data[v * out.depth_m.width + u];
                if d > 0.0 {
                    let ray = camera
                        .unproject(nalgebra::Point2::new(u as f64 + 0.5, v as f64 + 0.5))
                        .unwrap();
                    scene.push((ray * d as f64).cast::<f32>().into());
                }
            }
        }
        let viewpoint = nalgebra::Point3::origin();
        let model = bushing_points();
        let check = |world_from_model: &Isometry3| {
            let t = (camera_from_world * world_from_model).cast::<f32>();
            let world: Vec<Point3f> = model.iter().map(|p| t * p).collect();
            // Explained: a model point within 6 mm (two fine distances).
            let explained = |p: &Point3f| world.iter().any(|q| (q - p).norm() < 0.006);
            let dist = (t.translation.vector).norm();
            let settings = EmbeddedSettings {
                cell_rad: 0.0012 / dist,
                tolerance: 0.006,
                depth: 0.04,
            };
            embedded_count(&world, &scene, &viewpoint, &settings, explained) as f64
                / model.len() as f64
        };
        // Upside down, the flange's top face flush with the cylinder's top (z = 100 mm), the
        // hub reaching down into it.
        let flip = nalgebra::UnitQuaternion::from_axis_angle(&nalgebra::Vector3::x_axis(), PI);
        let sunk = Isometry3::from_parts(nalgebra::Translation3::new(0.0, 0.0, 0.1), flip);
        let inside = check(&sunk);
        let own = check(&beside);
        // The hub's front half lies 18-25 mm behind the cylinder's wall: 9.5 % of all the
        // bushing's points (the decision divides by the self-visible ones, fewer, against
        // `max_embedded` = 0.04); at its true pose nothing lies behind a foreign surface.
        assert!(inside > 0.06, "sunk into the cylinder: {inside}");
        assert!(own < 0.005, "standing beside it: {own}");
    }
}
