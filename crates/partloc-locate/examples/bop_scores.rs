//! The decision scores of the best candidate of every image of a BOP dataset for one object
//! (found or not), with the pose error when the image has ground truth for it, and how far the
//! model reaches below the table (1st and 5th percentile heights of its dense points, mm; `gt`:
//! at the ground-truth pose). For choosing decision thresholds from the distributions of right
//! poses and of poses on absent parts.
//!
//! `cargo run --release -p partloc-locate --example bop_scores -- DATASET OBJ [cfg.toml]`
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use partloc_locate::locate;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let ds = partloc_io::bop::BopDataset::open(&args[1], "test").unwrap();
    let oid: u32 = args[2].parse().unwrap();
    let config = common::config_arg(args.get(3));
    let model = common::cad_model(&ds, oid, &config);
    println!(
        "scene im found fitness fit_all rmse_mm see_through continuation under_table visible err_deg err_mm"
    );
    for s in &ds.scenes {
        for im in &s.images {
            let Ok(scene) = common::scene_of(im, model.voxel, &config) else {
                continue;
            };
            let r = locate(&scene, std::slice::from_ref(&model), &config).unwrap();
            let Some(c) = r.found.as_ref().or_else(|| r.best()) else {
                println!("{} {} none", s.scene_id, im.im_id);
                continue;
            };
            let err = common::gt_error(im, oid, &c.scene_from_model);
            // Penetration of the model into the table: its lowest points' signed heights (mm).
            let pen = |pose: &partloc_core::Isometry3| {
                scene.plane.map_or((f64::NAN, f64::NAN), |(n, d)| {
                    let t = pose.cast::<f32>();
                    let mut h: Vec<f64> = model
                        .dense_points
                        .iter()
                        .map(|p| (n.dot(&(t * p).coords.cast::<f64>()) + d) * 1e3)
                        .collect();
                    h.sort_by(f64::total_cmp);
                    (h[h.len() / 100], h[h.len() / 20])
                })
            };
            let (p1, p5) = pen(&c.scene_from_model);
            let g1 = im
                .gt
                .iter()
                .find(|g| g.obj_id == oid)
                .map_or(f64::NAN, |g| pen(&g.camera_from_model).0);
            print!(
                "{p1:.2} {p5:.2} gt {g1:.2} band {:.2} ",
                scene.plane_band * 1e3
            );
            println!(
                "{} {} {} {:.4} {:.4} {:.3} {:.4} {:.4} {:.4} {} {}",
                s.scene_id,
                im.im_id,
                u8::from(c.accepted),
                c.fitness,
                c.fitness_all,
                c.rmse * 1e3,
                c.see_through,
                c.continuation,
                c.under_table,
                c.visible_points,
                err.map_or("- -".to_string(), |(r, t)| format!("{r:.2} {t:.2}"))
            );
        }
    }
}
