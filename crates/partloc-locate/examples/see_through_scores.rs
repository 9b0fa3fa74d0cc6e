//! Free space along the rays of the found pose of every image of a BOP dataset for one object
//! (every image searched, `--find`-style), with the pose error where the image shows it: the
//! expected-visible model points whose viewing ray meets the scene only behind them (the sensor
//! saw through them), against the whole scene, cell by cell (no margin; the decision's
//! `see_through` counts a far ray only where its neighbours see through too, see
//! `plausibility::far_see_through`), split into the silhouette band and the interior.
//!
//! `cargo run --release -p partloc-locate --example see_through_scores -- DATASET OBJ [cfg]`
//! Columns: scene im err_deg err_mm see_through(pipeline) visible st_all st_band st_interior
//! band_points; the most seen-through points of one model-frame cell of two voxels, and the
//! largest seen-through fraction of a cell.
//!
//! Measured in session 6 (main's decision, before the whole-scan see-through): st_all of right
//! poses at most 0.025 (0.030 for a bushing 35 deg off about its axis) over 171 poses of
//! parts_single_v1, parts_s2 and the distractor set; the false positives 0.004 to 0.155, 9 of
//! 14 over 0.05. Per-cell counts do not separate (right poses reach 8 points, fraction 0.88).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use partloc_core::Point3f;
use partloc_locate::locate;
use partloc_locate::visibility::{RayCheck, interior_of_silhouette, ray_check, visible_points};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let ds = partloc_io::bop::BopDataset::open(&args[1], "test").unwrap();
    let oid: u32 = args[2].parse().unwrap();
    let config = common::config_arg(args.get(3));
    let model = common::cad_model(&ds, oid, &config);
    for s in &ds.scenes {
        for im in &s.images {
            let Ok(scene) = common::scene_of(im, model.voxel, &config) else {
                continue;
            };
            let r = locate(&scene, std::slice::from_ref(&model), &config).unwrap();
            let Some(c) = r.found.as_ref() else {
                continue;
            };
            let err = common::gt_error(im, oid, &c.scene_from_model)
                .map_or("absent absent".to_string(), |(dr, dt)| {
                    format!("{dr:.2} {dt:.2}")
                });
            let pose = c.scene_from_model;
            let t = pose.cast::<f32>();
            let vis = visible_points(
                &model.dense_points,
                &model.dense_normals,
                &pose,
                &scene.viewpoint,
                model.voxel / 3.0,
            );
            let world: Vec<Point3f> = vis.iter().map(|&i| t * model.dense_points[i]).collect();
            let dist = (pose.translation.vector - scene.viewpoint.coords)
                .norm()
                .max(0.05);
            let rays = ray_check(
                &world,
                &scene.dense_points,
                &scene.viewpoint,
                (model.voxel / 2.0 / dist) as f32,
                (3.0 * config.refine.fine_distance) as f32,
            );
            let interior =
                interior_of_silhouette(&world, &scene.viewpoint, (model.voxel / dist) as f32);
            let st = |want_interior: Option<bool>| {
                let sel: Vec<&RayCheck> = rays
                    .iter()
                    .zip(&interior)
                    .filter(|(_, i)| want_interior.is_none_or(|w| w == **i))
                    .map(|(r, _)| r)
                    .collect();
                let n = sel.iter().filter(|r| ***r == RayCheck::SeeThrough).count();
                (n as f64 / sel.len().max(1) as f64, sel.len())
            };
            // Per cell of a model-frame grid of two voxels: the most seen-through points of one
            // cell, and the largest seen-through fraction of a cell with 5 visible points.
            let cell = 2.0 * model.voxel as f32;
            let mut cells: std::collections::BTreeMap<(i32, i32, i32), (usize, usize)> =
                Default::default();
            for (&i, r) in vis.iter().zip(&rays) {
                let p = model.dense_points[i];
                let k = (
                    (p.x / cell).floor() as i32,
                    (p.y / cell).floor() as i32,
                    (p.z / cell).floor() as i32,
                );
                let e = cells.entry(k).or_default();
                e.0 += 1;
                e.1 += usize::from(*r == RayCheck::SeeThrough);
            }
            let max_count = cells.values().map(|c| c.1).max().unwrap_or(0);
            let max_frac = cells
                .values()
                .filter(|c| c.0 >= 5)
                .map(|c| c.1 as f64 / c.0 as f64)
                .fold(0.0, f64::max);
            let (all, _) = st(None);
            let (band, nb) = st(Some(false));
            let (inner, _) = st(Some(true));
            println!(
                "{} {} {err} {:.4} {} {:.4} {:.4} {:.4} {} {max_count} {max_frac:.3}",
                s.scene_id,
                im.im_id,
                c.see_through,
                vis.len(),
                all,
                band,
                inner,
                nb
            );
        }
    }
}
