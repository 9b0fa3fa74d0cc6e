//! How ground-truth poses rest (development aid): per GT instance, the angle between the table's
//! up direction and the nearest stable resting pose's up direction, and the model's lowest point
//! above the table (mm).
//!
//! Measured in session 6 on the benchmark's sets (parts_single_v1, parts_s2/s5, distractors,
//! noise2x, relay sets): about half the ground-truth poses lie 16 to 60 degrees off every stable
//! resting pose, one corner or edge on the table and nothing under the raised side (the
//! generator does not simulate gravity), so a static-support test (centre of mass over the
//! contacts) would refuse right poses there; only our own synth leans tilted parts on a block.
//!
//! `absent_gt_rest DATASET [cfg]`
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let ds = partloc_io::bop::BopDataset::open(&args[1], "test").unwrap();
    let config = common::config_arg(args.get(2));
    let ids: Vec<u32> = ds.models.iter().map(|m| m.obj_id).collect();
    let models: Vec<_> = ids
        .iter()
        .map(|&o| (o, common::cad_model(&ds, o, &config)))
        .collect();
    for s in &ds.scenes {
        for im in &s.images {
            for g in &im.gt {
                let model = &models.iter().find(|(o, _)| *o == g.obj_id).unwrap().1;
                let Ok(scene) = common::scene_of(im, model.voxel, &config) else {
                    continue;
                };
                let Some((n, d)) = scene.plane else { continue };
                let pose = g.camera_from_model;
                let up = pose.rotation.inverse() * n;
                let ang = model
                    .resting_poses()
                    .iter()
                    .map(|r| {
                        (-r.face_normal)
                            .dot(&up)
                            .clamp(-1.0, 1.0)
                            .acos()
                            .to_degrees()
                    })
                    .fold(f64::INFINITY, f64::min);
                let t = pose.cast::<f32>();
                let lo = model
                    .dense_points
                    .iter()
                    .map(|p| n.dot(&(t * p).coords.cast::<f64>()) + d)
                    .fold(f64::INFINITY, f64::min);
                println!(
                    "{} {} {} rest_deg {:.1} low_mm {:.1}",
                    s.scene_id,
                    im.im_id,
                    g.obj_id,
                    ang,
                    lo * 1e3
                );
            }
        }
    }
}
