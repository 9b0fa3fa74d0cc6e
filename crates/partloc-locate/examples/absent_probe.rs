//! Probe of one reported pose (development aid): table normal in the model frame, heights.
//!
//! `absent_probe DATASET OBJ SCENE:IM [cfg]`
#![allow(clippy::unwrap_used, clippy::expect_used)]

use partloc_locate::locate;

mod common;

fn main() {
    // Debug detail from the pipeline with RUST_LOG=partloc_locate=debug.
    common::init_log();
    let args: Vec<String> = std::env::args().collect();
    let ds = partloc_io::bop::BopDataset::open(&args[1], "test").unwrap();
    let oid: u32 = args[2].parse().unwrap();
    let config = common::config_arg(args.get(4));
    let model = common::cad_model(&ds, oid, &config);
    let im = common::image_arg(&ds, &args[3]);
    let scene = common::scene_of(&im, model.voxel, &config).unwrap();
    let r = locate(&scene, std::slice::from_ref(&model), &config).unwrap();
    let c = r.found.as_ref().or_else(|| r.best()).unwrap();
    let pose = c.scene_from_model;
    let (n, d) = scene.plane.unwrap();
    let n_model = pose.rotation.inverse() * n;
    let t = pose.cast::<f32>();
    let h: Vec<f64> = model
        .dense_points
        .iter()
        .map(|p| n.dot(&(t * p).coords.cast::<f64>()) + d)
        .collect();
    let lo = h.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = h.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    println!(
        "accepted {} fit {:.3} up_in_model [{:.3} {:.3} {:.3}] h {:.1}..{:.1} mm band {:.1}",
        c.accepted,
        c.fitness,
        n_model.x,
        n_model.y,
        n_model.z,
        lo * 1e3,
        hi * 1e3,
        scene.plane_band * 1e3
    );
    for g in &im.gt {
        let (dr, dt) = partloc_core::transform::pose_error(&g.camera_from_model, &pose);
        println!(
            "gt obj {} err {:.1} deg {:.1} mm",
            g.obj_id,
            dr.to_degrees(),
            dt * 1e3
        );
    }
}
