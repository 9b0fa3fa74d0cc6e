//! Diagnosis of one BOP target: where the right pose is lost (voting, ranking, refinement).
//!
//! `cargo run --release -p partloc-locate --example bop_diag -- DATASET SCENE IM OBJ`
#![allow(clippy::unwrap_used, clippy::expect_used)]

use partloc_cloud::KdTree;
use partloc_core::Isometry3;
use partloc_core::knn::NearestNeighbors;
use partloc_locate::{LocateConfig, locate};

mod common;

fn err(a: &Isometry3, b: &Isometry3) -> (f64, f64) {
    let (r, t) = partloc_core::transform::pose_error(a, b);
    (r.to_degrees(), t * 1e3)
}

fn main() {
    // Debug detail from the pipeline with RUST_LOG=partloc_locate=debug.
    common::init_log();
    let args: Vec<String> = std::env::args().collect();
    let ds = partloc_io::bop::BopDataset::open(&args[1], "test").unwrap();
    let config = common::config_arg(args.get(5));
    if args[2] == "all" {
        let verbose = args[3] == "v";
        for s in &ds.scenes {
            for im in &s.images {
                for g in &im.gt {
                    diag(&ds, s.scene_id, im.im_id, g.obj_id, &config, verbose);
                }
            }
        }
        return;
    }
    let (sid, iid, oid): (u32, u32, u32) = (
        args[2].parse().unwrap(),
        args[3].parse().unwrap(),
        args[4].parse().unwrap(),
    );
    diag(&ds, sid, iid, oid, &config, true);
}

fn diag(
    ds: &partloc_io::bop::BopDataset,
    sid: u32,
    iid: u32,
    oid: u32,
    config: &LocateConfig,
    verbose: bool,
) {
    let config = config.clone();
    let model = common::cad_model(ds, oid, &config);
    let image = ds
        .scene(sid)
        .unwrap()
        .images
        .iter()
        .find(|i| i.im_id == iid)
        .unwrap()
        .clone();
    let gt = image
        .gt
        .iter()
        .find(|g| g.obj_id == oid)
        .unwrap()
        .camera_from_model;
    let scene = common::scene_of(&image, model.voxel, &config).unwrap();
    let mut summary = format!("s{sid} im{iid} obj{oid}:");
    if verbose {
        println!(
            "model voxel {:.2} mm, {} pts, ppf {} pts {} pairs; scene {} object pts, {} clusters",
            model.voxel * 1e3,
            model.points.len(),
            model.ppf.as_ref().unwrap().len(),
            model.ppf.as_ref().unwrap().pair_count(),
            scene.object_points.len(),
            scene.clusters.len()
        );
        let gtc = gt.cast::<f32>();
        let tree = &scene.object_index;
        let on = model
            .points
            .iter()
            .filter(|p| tree.nearest(&(gtc * **p)).is_some_and(|n| n.dist2 < 4e-6))
            .count();
        println!("model points near scene at GT: {on}");
    }
    let ppf = model.ppf.as_ref().unwrap();
    for (ci, c) in scene.clusters.iter().enumerate() {
        let near_gt = c
            .iter()
            .filter(|&&i| {
                let p = gt.inverse().cast::<f32>() * scene.object_points[i];
                model.points.iter().any(|q| (q - p).norm() < 0.004)
            })
            .count();
        let step = ppf.config().distance_step;
        let mut seen = std::collections::HashSet::new();
        let sub: Vec<usize> = c
            .iter()
            .copied()
            .filter(|&i| {
                let p = scene.object_points[i];
                seen.insert([
                    (p.x as f64 / step).floor() as i64,
                    (p.y as f64 / step).floor() as i64,
                    (p.z as f64 / step).floor() as i64,
                ])
            })
            .collect();
        let pts: Vec<_> = sub.iter().map(|&i| scene.object_points[i]).collect();
        let nrm: Vec<_> = sub.iter().map(|&i| scene.object_normals[i]).collect();
        let index = KdTree::new(&pts).unwrap();
        let hyps = partloc_registration::ppf_match(ppf, &pts, &nrm, &index, None).unwrap();
        if verbose {
            println!(
                "cluster {ci}: {} pts ({near_gt} on the part), {} sampled, {} hypotheses",
                c.len(),
                pts.len(),
                hyps.len()
            );
        }
        let mut first_ok = None;
        for (k, h) in hyps.iter().enumerate() {
            let (r, t) = err(&h.target_from_source, &gt);
            if first_ok.is_none() && r < 15.0 && t < 15.0 {
                first_ok = Some(k);
            }
            if verbose {
                println!(
                    "  hyp {k}: votes {} members {} err {r:.1} deg {t:.1} mm",
                    h.votes, h.members
                );
            }
        }
        if near_gt > 0 {
            summary += &format!(
                " cluster {ci} ({}/{} on part, {} sampled) first ok hyp {:?};",
                near_gt,
                c.len(),
                pts.len(),
                first_ok
            );
        }
    }
    let r = locate(&scene, std::slice::from_ref(&model), &config).unwrap();
    let terms = |p: &nalgebra::Isometry3<f64>| {
        partloc_locate::chamfer_terms(&model, &scene, p).map_or_else(
            || "-".to_string(),
            |(m, s, v, n)| {
                format!(
                    "chamfer model {:.2} scene {:.2} (x1e-6 m2; {v} visible, {n} scene pts)",
                    m * 1e6,
                    s * 1e6
                )
            },
        )
    };
    if verbose {
        println!("at GT: {}", terms(&gt));
    }
    for c in &r.candidates {
        if verbose {
            println!("final: {}", terms(&c.scene_from_model));
        }
        let (re, te) = err(&c.scene_from_model, &gt);
        summary += &format!(
            " final: fitness {:.3} rmse {:.2} mm see_through {:.3} under_table {:.3} accepted {} err {re:.1} deg {te:.1} mm",
            c.fitness,
            c.rmse * 1e3,
            c.see_through,
            c.under_table,
            c.accepted
        );
    }
    println!("{summary}");
    if verbose {
        println!("scene timings {:?}", scene.timings);
        println!("timings {:?}", r.timings);
    }
}
