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
//! that thick. [`embedded_fraction`] counts such points.
//!
//! A pose can also put model points where the sensor saw through them to a surface far behind:
//! the box part's pins and raised step fitted over a plain distractor box with the table 5 to
//! 20 cm behind them, a box fitted onto one plate of the L-bracket with the rest of it
//! hanging in front of the table. The decision's see-through test looks at the scene within the
//! pose's bounding ball, where those rays carry no data; [`far_see_through`] follows them
//! through the whole scan, where a
//! shift of the pose by a voxel would not undo it.

use crate::visibility::ViewFrame;
use partloc_core::{Point3f, Vector3f};
use rayon::prelude::*;

/// Settings of [`embedded_fraction`].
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
