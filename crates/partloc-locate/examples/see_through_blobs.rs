//! Compact groups of seen-through model points at the reported pose of every image of a BOP
//! dataset for one object (found poses only; on a dataset with ground truth, the images that
//! show the object): the expected-visible points whose ray meets the whole scan only behind
//! them, linked into groups at 1.5 dense spacings (model surface distance), and per group its
//! size and its spread across its own main direction (the second principal standard deviation,
//! mm): a strip along the outline (edge dropout, a pose a voxel off) is thin, a missing feature
//! (pins predicted where the table shows) is not. Columns: scene im err_deg err_mm fitness
//! visible seen_through largest_group, then the size and spread of the largest group wider
//! than 1.5 mm.
//!
//! Measured in session 7 (whole-scan rays, no margin; the decision's `seen_through_group` uses
//! the pipeline's local and far rays): right poses on parts_single_v1, parts_s2, parts_s5,
//! parts_distractors_s3 and parts_noise2x_s4 reach 11 points in a group and have no group
//! wider than 1.5 mm; the absent-part poses 0 to 41, five of them with a wide group (18 to 32
//! points, 1.5 to 2.3 mm).
//!
//! `cargo run --release -p partloc-locate --example see_through_blobs -- DATASET OBJ [cfg]`;
//! env `HOLE_IMS=3,17`: only those image ids.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use partloc_core::Point3f;
use partloc_core::knn::NearestNeighbors;
use partloc_locate::visibility::{RayCheck, ray_check, visible_points};

mod common;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let ds = partloc_io::bop::BopDataset::open(&args[1], "test").unwrap();
    let oid: u32 = args[2].parse().unwrap();
    let config = common::config_arg(args.get(3));
    let model = common::cad_model(&ds, oid, &config);
    let only = common::images_from_env();
    println!("scene im err_deg err_mm fitness visible st largest wide_n wide_spread_mm");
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
            let normals = common::dense_normals(&model);
            let vis = visible_points(
                &model.dense_points,
                &normals,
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
            let st: Vec<Point3f> = world
                .iter()
                .zip(&rays)
                .filter(|(_, r)| **r == RayCheck::SeeThrough)
                .map(|(p, _)| *p)
                .collect();
            let (largest, wide) = groups(&st, (1.5 * model.voxel / 2.5) as f32);
            println!(
                "{} {} {dr:.1} {dt:.1} {:.3} {} {} {largest} {} {:.2}",
                sid,
                im.im_id,
                c.fitness,
                world.len(),
                st.len(),
                wide.0,
                wide.1 * 1e3
            );
        },
    );
}

/// Groups of `points` linked at `link`: the largest group's size, and the size and spread of
/// the largest group whose second principal standard deviation exceeds 1.5 mm.
fn groups(points: &[Point3f], link: f32) -> (usize, (usize, f64)) {
    if points.is_empty() {
        return (0, (0, 0.0));
    }
    let tree = partloc_cloud::KdTree::new(points).unwrap();
    let mut label = vec![usize::MAX; points.len()];
    let mut out = (0, (0, 0.0));
    for seed in 0..points.len() {
        if label[seed] != usize::MAX {
            continue;
        }
        let mut members = vec![seed];
        label[seed] = seed;
        let mut k = 0;
        let mut near = Vec::new();
        while k < members.len() {
            let p = points[members[k]];
            tree.within_radius(&p, link, &mut near);
            for n in &near {
                if label[n.index] == usize::MAX {
                    label[n.index] = seed;
                    members.push(n.index);
                }
            }
            k += 1;
        }
        let m = members.len();
        out.0 = out.0.max(m);
        let c = members
            .iter()
            .fold(nalgebra::Vector3::<f64>::zeros(), |a, &i| {
                a + points[i].coords.cast::<f64>()
            })
            / m as f64;
        let cov = members
            .iter()
            .fold(nalgebra::Matrix3::<f64>::zeros(), |a, &i| {
                let d = points[i].coords.cast::<f64>() - c;
                a + d * d.transpose()
            })
            / m as f64;
        let mut ev: Vec<f64> = cov.symmetric_eigenvalues().iter().copied().collect();
        ev.sort_by(|a, b| b.total_cmp(a));
        let spread = ev[1].max(0.0).sqrt();
        if spread > 0.0015 && m > out.1.0 {
            out.1 = (m, spread);
        }
    }
    out
}
