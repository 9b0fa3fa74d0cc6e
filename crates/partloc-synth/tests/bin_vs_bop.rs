#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Visible masks and visible fractions against the Python reference's bin set `parts_bin_v1`:
//! we rebuild each scene (table, tote, every instance at its ground-truth pose) and compare our
//! per-instance visibility with the reference's `mask_visib` and `scene_gt_info.json`.

use partloc_core::Isometry3;
use partloc_io::bop::BopDataset;
use partloc_synth::primitives::{table_mesh, tote_mesh};
use partloc_synth::render::{RenderObject, render};
use partloc_testdata::bench_dir;

#[test]
fn bin_visibility_matches_the_reference() {
    let Some(bench) = bench_dir() else { return };
    let ds = BopDataset::open(bench.join("parts_bin_v1"), "test").unwrap();
    let table = table_mesh(1.2, 0.8, 0.03);
    // The reference's tote: 320 x 240 x 100 mm, 6 mm walls and floor, standing on the table.
    let tote = tote_mesh(0.32, 0.24, 0.10, 0.006);
    let mut meshes = std::collections::BTreeMap::new();
    let (mut worst_iou, mut worst_fract, mut n_inst) = (1.0f64, 0.0f64, 0);
    for im in ds.scenes[0].images.iter().take(4) {
        let camera_from_world = im.camera_from_world.unwrap();
        for g in &im.gt {
            meshes
                .entry(g.obj_id)
                .or_insert_with(|| ds.read_model_m(g.obj_id).unwrap());
        }
        let mut objects = vec![
            RenderObject::auto(&table, Isometry3::identity(), 1),
            RenderObject::auto(&tote, Isometry3::identity(), 2),
        ];
        for (k, g) in im.gt.iter().enumerate() {
            let world_from_model = camera_from_world.inverse() * g.camera_from_model;
            objects.push(RenderObject::auto(
                &meshes[&g.obj_id],
                world_from_model,
                k as u32 + 3,
            ));
        }
        let out = render(&objects, &im.camera, &camera_from_world);
        for (k, info) in im.gt_info.iter().enumerate() {
            let id = k as u32 + 3;
            let mask = partloc_io::image::read_gray(&im.mask_visib_paths[k]).unwrap();
            let (mut ours, mut theirs, mut both) = (0usize, 0usize, 0usize);
            for (o, m) in out.object_id.data.iter().zip(&mask.data) {
                let (a, b) = (*o == id, *m > 0);
                ours += a as usize;
                theirs += b as usize;
                both += (a && b) as usize;
            }
            let alone = render(&objects[k + 2..=k + 2], &im.camera, &camera_from_world);
            let all = alone.object_id.data.iter().filter(|&&v| v == id).count();
            // Unoccluded pixel counts agree (a pixel centre exactly on an edge may flip).
            assert!(
                all.abs_diff(info.px_count_all) <= 2,
                "image {} instance {k}: {all} vs {} unoccluded pixels",
                im.im_id,
                info.px_count_all
            );
            assert_eq!(theirs, info.px_count_visib);
            let iou = if ours + theirs > both {
                both as f64 / (ours + theirs - both) as f64
            } else {
                1.0
            };
            let fract = ours as f64 / all.max(1) as f64;
            worst_iou = worst_iou.min(iou);
            worst_fract = worst_fract.max((fract - info.visib_fract).abs());
            n_inst += 1;
        }
    }
    eprintln!(
        "{n_inst} instances: worst mask IoU {worst_iou:.4}, worst |visib_fract diff| {worst_fract:.4}"
    );
    // Same geometry and conventions: masks agree up to pixel centres on contact edges.
    assert!(worst_iou > 0.98, "{worst_iou}");
    assert!(worst_fract < 0.01, "{worst_fract}");
}
