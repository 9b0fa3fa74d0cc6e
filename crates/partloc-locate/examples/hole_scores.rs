//! The scan inside the holes of the reported pose of every image of a BOP dataset for one
//! object (found poses only; on a dataset with ground truth, the images that show the object),
//! for choosing `decision.max_filled_holes` from the distributions of right poses and of poses
//! on absent parts (see `plausibility::filled_holes`). Columns: scene im err_deg err_mm fitness
//! holes filled fraction (recomputed here), the pipeline's `filled_holes`, `see_through`,
//! `continuation`, `embedded`, the model's lowest point above the table (mm) and the
//! pipeline's `seen_through_group`; both checks off.
//!
//! Measured in session 7 (through holes and recesses): the 441 right poses of the recall sets
//! reach 3 filled rays (0.10 of 29), and 1 where the fraction passes 0.3; 10 of the 29 poses on
//! absent parts of seeds 5-16 have 8 to 23 at fractions 0.39 to 1. Through holes only
//! (`HOLE_THROUGH=1`): right poses 2 filled (0.22), 4 of the absent-part poses 4 to 21 (0.44
//! to 0.78). Counting the recesses with the model's first surface of the ray's own cell (no
//! 3x3 block) finds "recesses" in the gaps of the sampling on right poses (the L-bracket on
//! parts_single_v1: up to 50 filled): the block is needed.
//!
//! `cargo run --release -p partloc-locate --example hole_scores -- DATASET OBJ [cfg]`; with env
//! `HOLE_IMS=3,17` only those image ids.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use partloc_core::{Point3f, Vector3f};
use partloc_locate::plausibility::{HoleSettings, filled_holes};
use partloc_locate::visibility::visible_points;

mod common;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let ds = partloc_io::bop::BopDataset::open(&args[1], "test").unwrap();
    let oid: u32 = args[2].parse().unwrap();
    let mut config = common::config_arg(args.get(3));
    // Measured with the check off: the poses it would refuse are printed too.
    config.decision.max_filled_holes = 1.0;
    config.decision.max_seen_through_group = 100_000;
    let model = common::cad_model(&ds, oid, &config);
    let only = common::images_from_env();
    println!(
        "scene im err_deg err_mm fitness holes filled fraction pipeline see_through cont embedded hmin_mm"
    );
    common::for_each_located(
        &ds,
        oid,
        &model,
        &config,
        only.as_deref(),
        |sid, im, scene, r| {
            let Some(c) = r.found.as_ref() else {
                return;
            };
            let (dr, dt) =
                common::gt_error(im, oid, &c.scene_from_model).unwrap_or((f64::NAN, f64::NAN));
            let pose = c.scene_from_model;
            let t = pose.cast::<f32>();
            let all: Vec<Point3f> = model.dense_points.iter().map(|p| t * p).collect();
            let normals = common::dense_normals(&model);
            let vis = visible_points(
                &model.dense_points,
                &normals,
                &pose,
                &scene.viewpoint,
                model.voxel / 3.0,
            );
            let front: Vec<Point3f> = vis.iter().map(|&i| all[i]).collect();
            let front_n: Vec<Vector3f> = vis.iter().map(|&i| t.rotation * normals[i]).collect();
            let dist = (pose.translation.vector - scene.viewpoint.coords)
                .norm()
                .max(0.05);
            let cell_rad = (model.voxel / 2.0 / dist) as f32;
            let centre = t * Point3f::origin();
            let around: Vec<Point3f> = scene
                .dense_points
                .iter()
                .filter(|p| (*p - centre).norm() < model.diameter as f32)
                .copied()
                .collect();
            let fill = filled_holes(
                &all,
                &front,
                &front_n,
                &around,
                &scene.viewpoint,
                &HoleSettings {
                    cell_rad,
                    reach: (0.25 * model.diameter / dist / cell_rad as f64).ceil() as i64,
                    tolerance: config.refine.fine_distance as f32,
                    // `HOLE_THROUGH=1`: through holes only (the first version, session 7).
                    recess: std::env::var("HOLE_THROUGH").is_err(),
                },
            );
            let hmin = scene.plane.map_or(f64::NAN, |(n, d)| {
                all.iter()
                    .map(|p| n.dot(&p.coords.cast::<f64>()) + d)
                    .fold(f64::INFINITY, f64::min)
                    * 1e3
            });
            println!(
                "{} {} {dr:.1} {dt:.1} {:.3} {} {} {:.3} {:.3} {:.3} {:.3} {:.3} {hmin:.1} {}",
                sid,
                im.im_id,
                c.fitness,
                fill.holes,
                fill.filled,
                fill.fraction(),
                c.filled_holes,
                c.see_through,
                c.continuation,
                c.embedded,
                c.seen_through_group
            );
        },
    );
}
