//! Physical-plausibility measures of the reported pose of every image of a BOP dataset for one
//! object (found poses only; on a dataset with ground truth, the images that show the object),
//! for choosing the decision's plausibility checks from the distributions of right poses and of
//! poses on absent parts. Columns: pose error; lowest model point above the table (mm); visible
//! points; `e10 e20 e40`: model points 6 mm to 10 / 20 / 40 mm behind a foreign scene surface, over
//! all points, then (`...v`) over the visible ones (the decision's `embedded` is `e40v`);
//! `support_mm`: smallest vertical gap between a downward-facing model point and the table or an
//! upward-facing foreign surface within 15 mm; `cont`: outline continuation; `flush`: foreign
//! scene points inside the model's box on the tangent plane of a visible model point; `hull`:
//! foreign scene points inside the model's convex hull (more than a fine distance from it).
//!
//! Measured in session 4 (absent parts seeds 5, 6, 8 against parts_single_v1 and our seed-42
//! set): `e40v` separates (right poses at most 0.007, bodies inside distractors 0.10-0.29);
//! `support_mm`, `cont`, `flush` and `hull` do not (right poses reach 3.3 mm, 0.10, 0.088 and
//! 0.011; false positives lie from 0 up to 10.6 mm, 0.005-0.22, 0-0.28 and 0-0.067).
//!
//! `cargo run --release -p partloc-locate --example plausibility_scores -- DATASET OBJ [cfg]`
#![allow(clippy::unwrap_used, clippy::expect_used)]

use partloc_cloud::KdTree;
use partloc_core::knn::NearestNeighbors;
use partloc_core::{Point3f, Vector3f};
use partloc_locate::{Model, Scene};

mod common;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let ds = partloc_io::bop::BopDataset::open(&args[1], "test").unwrap();
    let oid: u32 = args[2].parse().unwrap();
    let config = common::config_arg(args.get(3));
    let model = common::cad_model(&ds, oid, &config);
    println!(
        "scene im found err_deg err_mm hmin_mm vis e10 e20 e40 e10v e20v e40v support_mm cont concave"
    );
    common::for_each_located(&ds, oid, &model, &config, None, |sid, im, scene, r| {
        let Some(c) = r.found.as_ref() else {
            println!("{} {} 0", sid, im.im_id);
            return;
        };
        let err = common::gt_error(im, oid, &c.scene_from_model);
        let t = c.scene_from_model.cast::<f32>();
        let world: Vec<Point3f> = model.dense_points.iter().map(|p| t * p).collect();
        let hmin = scene.plane.map_or(f64::NAN, |(n, d)| {
            world
                .iter()
                .map(|p| n.dot(&p.coords.cast::<f64>()) + d)
                .fold(f64::INFINITY, f64::min)
                * 1e3
        });
        let normals: Vec<Vector3f> = (0..model.dense_points.len())
            .map(|i| model.dense_normal(i))
            .collect();
        let vis = partloc_locate::visibility::visible_points(
            &model.dense_points,
            &normals,
            &c.scene_from_model,
            &scene.viewpoint,
            model.voxel / 3.0,
        );
        let e = embedded(&model, scene, &world, config.refine.fine_distance);
        let nv = vis.len().max(1) as f64;
        let cont = {
            let vis_world: Vec<Point3f> = vis.iter().map(|&i| world[i]).collect();
            let vis_n: Vec<Vector3f> = vis.iter().map(|&i| t.rotation * normals[i]).collect();
            let centre = t * Point3f::origin();
            let radius = (model.diameter * 0.5 + 3.0 * model.voxel) as f32;
            let around: Vec<Point3f> = scene
                .dense_points
                .iter()
                .filter(|p| (*p - centre).norm() <= radius + 0.03)
                .copied()
                .collect();
            let dist = (c.scene_from_model.translation.vector - scene.viewpoint.coords)
                .norm()
                .max(0.05);
            let table = scene.plane;
            let band = scene.plane_band;
            partloc_locate::visibility::silhouette_continuation(
                &vis_world,
                &vis_n,
                &around,
                &scene.viewpoint,
                (model.voxel / dist) as f32,
                (1.5 * model.voxel) as f32,
                |p| table.is_some_and(|(n, d)| (n.dot(&p.coords.cast::<f64>()) + d).abs() <= band),
            )
        };
        let sup = support_gap(
            &model,
            scene,
            &c.scene_from_model,
            config.refine.fine_distance,
        );
        let n = world.len() as f64;
        println!(
            "{} {} 1 {} {hmin:.1} {} {:.4} {:.4} {:.4} {:.4} {:.4} {:.4} {sup:.1} {:.4} {:.4} {:.4}",
            sid,
            im.im_id,
            err.map_or("- -".to_string(), |(r, t)| format!("{r:.2} {t:.2}")),
            vis.len(),
            e[0] as f64 / n,
            e[1] as f64 / n,
            e[2] as f64 / n,
            e[0] as f64 / nv,
            e[1] as f64 / nv,
            e[2] as f64 / nv,
            cont.fraction(),
            flush(
                &model,
                scene,
                &c.scene_from_model,
                &vis,
                config.refine.fine_distance
            ) / nv,
            in_hull(
                &model,
                scene,
                &c.scene_from_model,
                config.refine.fine_distance
            ) / nv,
        );
    });
}

/// Counts of model points (scene frame) behind an unexplained scene surface by more than 6 mm
/// and less than 10, 20, 40 mm.
fn embedded(model: &Model, scene: &Scene, world: &[Point3f], fine: f64) -> [usize; 3] {
    let centre = world.iter().fold(Vector3f::zeros(), |a, p| a + p.coords) / world.len() as f32;
    let radius = (model.diameter * 0.5 + 3.0 * model.voxel) as f32;
    let around: Vec<Point3f> = scene
        .dense_points
        .iter()
        .filter(|p| (p.coords - centre).norm() <= radius)
        .copied()
        .collect();
    let tree = KdTree::new(world).unwrap();
    let explained_d2 = (2.0 * fine * 2.0 * fine) as f32;
    let vp = scene.viewpoint.cast::<f32>();
    let z = (centre - vp.coords).normalize();
    let helper = if z.x.abs() < 0.9 {
        Vector3f::x()
    } else {
        Vector3f::y()
    };
    let x = z.cross(&helper).normalize();
    let y = z.cross(&x);
    let dist = (centre - vp.coords).norm();
    let cell = (model.voxel / 2.0) as f32 / dist;
    let key = |p: &Point3f| {
        let d = p - vp;
        let dz = d.dot(&z);
        (
            (d.dot(&x) / dz / cell).floor() as i64,
            (d.dot(&y) / dz / cell).floor() as i64,
            d.norm(),
        )
    };
    let mut cells: std::collections::HashMap<(i64, i64), (f32, bool)> = Default::default();
    for p in &around {
        let (u, v, r) = key(p);
        let explained = tree.any_within(p, explained_d2);
        let e = cells.entry((u, v)).or_insert((f32::INFINITY, false));
        if r < e.0 {
            *e = (r, explained);
        }
    }
    let mut out = [0; 3];
    let tol = 0.006f32;
    for p in world {
        let (u, v, r) = key(p);
        let Some(&(rs, explained)) = cells.get(&(u, v)) else {
            continue;
        };
        if explained {
            continue;
        }
        let gap = r - rs;
        for (k, d) in [0.010f32, 0.020, 0.040].iter().enumerate() {
            if gap > tol && gap < *d {
                out[k] += 1;
            }
        }
    }
    out
}

/// The smallest vertical gap (mm) between a downward-facing model point and an upward-facing,
/// unexplained off-table scene point within 15 mm horizontally (the table counts as a surface
/// everywhere).
fn support_gap(model: &Model, scene: &Scene, pose: &partloc_core::Isometry3, fine: f64) -> f64 {
    let Some((n, d)) = scene.plane else {
        return f64::NAN;
    };
    let up = n.cast::<f32>();
    let d = d as f32;
    let t = pose.cast::<f32>();
    let world: Vec<Point3f> = model.dense_points.iter().map(|p| t * p).collect();
    let tree = KdTree::new(&world).unwrap();
    let mut best = f32::INFINITY;
    let h = |p: &Point3f| up.dot(&p.coords) + d;
    let low: Vec<usize> = (0..world.len())
        .filter(|&i| {
            let nn = t.rotation * model.dense_normal(i);
            nn.dot(&up) < -0.3
        })
        .collect();
    for &i in &low {
        best = best.min((h(&world[i]) - scene.plane_band as f32).max(0.0));
    }
    let fine2 = (fine * fine) as f32;
    for (s, sn) in scene.object_points.iter().zip(&scene.object_normals) {
        if sn.dot(&up).abs() < 0.5 || tree.any_within(s, fine2) {
            continue;
        }
        let hs = h(s);
        for &i in &low {
            let m = world[i];
            let dv = h(&m) - hs;
            let horiz = ((m - s) - up * (m - s).dot(&up)).norm();
            if horiz <= 0.015 && dv.abs() < best {
                best = dv.abs();
            }
        }
    }
    best as f64 * 1e3
}

/// Off-table scene points inside the model's bounding box at the pose that the model does not
/// explain (no model point within two fine distances) but that lie on the tangent plane (within
/// a fine distance) of a visible model point within two voxels: a visible face continued flush
/// into the part's own extent (a notch or hole of the part filled by a larger object's face).
fn flush(
    model: &Model,
    scene: &Scene,
    pose: &partloc_core::Isometry3,
    vis: &[usize],
    fine: f64,
) -> f64 {
    let t = pose.cast::<f32>();
    let inv = pose.inverse().cast::<f32>();
    let bounds = partloc_core::cloud::Aabb::from_points(model.dense_points.iter()).unwrap();
    let dense_tree = KdTree::new(&model.dense_points).unwrap();
    let vis_pts: Vec<Point3f> = vis.iter().map(|&i| model.dense_points[i]).collect();
    let vis_tree = KdTree::new(&vis_pts).unwrap();
    let e2 = (2.0 * fine * 2.0 * fine) as f32;
    let r = 0.02f32;
    let band = scene.plane_band as f32;
    let plane = scene.plane.map(|(n, d)| (n.cast::<f32>(), d as f32));
    let centre = t * Point3f::from(nalgebra::center(&bounds.min, &bounds.max).coords);
    let radius = (model.diameter * 0.5 + 3.0 * model.voxel) as f32;
    let mut count = 0usize;
    let mut nb = Vec::new();
    for s in &scene.dense_points {
        if (s - centre).norm() > radius {
            continue;
        }
        if let Some((n, d)) = plane
            && n.dot(&s.coords) + d <= band
        {
            continue;
        }
        let q = inv * s;
        if (0..3).any(|k| q[k] < bounds.min[k] || q[k] > bounds.max[k]) {
            continue;
        }
        if dense_tree.any_within(&q, e2) {
            continue;
        }
        vis_tree.within_radius(&q, r, &mut nb);
        let on_plane = nb.iter().any(|m| {
            let i = vis[m.index];
            let n = model.dense_normal(i);
            n.dot(&(q - model.dense_points[i])).abs() <= fine as f32
        });
        if on_plane {
            count += 1;
        }
    }
    let _ = t;
    count as f64
}

/// Off-table scene points inside the model's convex hull (by more than 1 mm) at the pose that no
/// dense model point lies within a fine distance of: foreign matter inside the part's hull.
fn in_hull(model: &Model, scene: &Scene, pose: &partloc_core::Isometry3, fine: f64) -> f64 {
    let pts: Vec<nalgebra::Point3<f64>> = model.points.iter().map(|p| p.cast::<f64>()).collect();
    let Ok(hull) = partloc_synth::stable::convex_hull(&pts) else {
        return f64::NAN;
    };
    let planes: Vec<(nalgebra::Vector3<f64>, f64)> = hull
        .triangles
        .iter()
        .filter_map(|t| {
            let (a, b, c) = (hull.points[t[0]], hull.points[t[1]], hull.points[t[2]]);
            let n = (b - a).cross(&(c - a)).try_normalize(1e-12)?;
            Some((n, n.dot(&a.coords)))
        })
        .collect();
    let dense_tree = KdTree::new(&model.dense_points).unwrap();
    let inv = pose.inverse().cast::<f32>();
    let band = scene.plane_band;
    let plane = scene.plane;
    let f2 = (fine * fine) as f32;
    let centre = pose.cast::<f32>() * Point3f::origin();
    let reach = (model.diameter * 0.5 + 0.005) as f32;
    let mut count = 0usize;
    for s in &scene.dense_points {
        if (s - centre).norm() > reach {
            continue;
        }
        if let Some((n, d)) = plane
            && n.dot(&s.coords.cast::<f64>()) + d <= band
        {
            continue;
        }
        let q = inv * s;
        let qd = q.cast::<f64>();
        if !planes.iter().all(|(n, d)| n.dot(&qd.coords) <= d - 0.001) {
            continue;
        }
        if dense_tree.any_within(&q, f2) {
            continue;
        }
        count += 1;
    }
    count as f64
}
