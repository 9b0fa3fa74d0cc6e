#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Our renderer against the Python reference generator: render the relay CAD model at the
//! ground-truth poses of `relay_single_v1` (clean depth) and compare with its depth PNGs.
//! Equal depth proves equal conventions: BOP `cam_R_m2c`/`cam_t_m2c` in mm, OpenCV optical
//! frame, pixel centres at integer coordinates, z-depth (not ray length), depth_scale.

use partloc_core::Isometry3;
use partloc_io::bop::{BopDataset, BopFrame};
use partloc_synth::render::{RenderObject, render};
use partloc_synth::{SynthMode, SynthParams, synthesize};
use partloc_testdata::{bench_dir, data_dir};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn rendered_relay_depth_matches_the_reference_dataset() {
    let (Some(bench), Some(data)) = (bench_dir(), data_dir()) else {
        return;
    };
    let ds = BopDataset::open(bench.join("relay_single_v1"), "test").unwrap();
    let mut mesh =
        partloc_io::read_mesh(data.join("clouds/models/relay_cad_mesh_freecad_mm.ply")).unwrap();
    mesh.scale(1e-3);
    let mut all_medians = Vec::new();
    for im in &ds.scenes[0].images {
        let gt = &im.gt[0];
        let out = render(
            &[RenderObject::auto(&mesh, gt.camera_from_model, 1)],
            &im.camera,
            &Isometry3::identity(),
        );
        let depth = im.read_depth().unwrap();
        let mask = partloc_io::image::read_gray(&im.mask_visib_paths[0]).unwrap();
        let scale_m = im.depth_scale_mm * 1e-3;
        let mut diffs = Vec::new();
        let (mut ours, mut theirs, mut both) = (0usize, 0usize, 0usize);
        for i in 0..depth.data.len() {
            let r = out.depth_m.data[i] as f64;
            let m = mask.data[i] > 0;
            ours += (r > 0.0) as usize;
            theirs += m as usize;
            both += (r > 0.0 && m) as usize;
            if r > 0.0 && m && depth.data[i] > 0 {
                diffs.push((depth.data[i] as f64 * scale_m - r).abs());
            }
        }
        let max = diffs.iter().copied().fold(0.0, f64::max);
        let med = median(diffs.clone());
        let within_1mm = diffs.iter().filter(|&&d| d < 1e-3).count() as f64 / diffs.len() as f64;
        let iou = both as f64 / (ours + theirs - both) as f64;
        eprintln!(
            "im {:2}: {} px, median |dz| {:.4} mm, max {:.4} mm, {:.2} % within 1 mm, silhouette IoU {:.4}",
            im.im_id,
            diffs.len(),
            med * 1e3,
            max * 1e3,
            within_1mm * 100.0,
            iou
        );
        // Clean set: depth is quantised to 0.1 mm, so the median difference is ~0.03 mm when
        // the conventions agree; a half-pixel shift or ray-length depth gives several mm.
        assert!(med < 1e-3, "image {}: median {med}", im.im_id);
        assert!(within_1mm > 0.95, "image {}", im.im_id);
        // Stricter: identical up to the quantisation (half a 0.1 mm unit plus rounding).
        assert!(max < 0.06e-3, "image {}: max {max}", im.im_id);
        // The part is fully visible (visib_fract 1): silhouettes agree pixel for pixel (a few
        // pixel centres exactly on an edge may go either way).
        assert!(iou > 0.995, "image {}: IoU {iou}", im.im_id);
        all_medians.push(med);
    }
    assert_eq!(all_medians.len(), 20);
}

/// What `partloc synth` does: generate, convert, write BOP, and read it back.
fn to_frame(s: &partloc_synth::SynthImage) -> BopFrame {
    BopFrame {
        scene_id: s.scene_id,
        im_id: s.im_id,
        camera: s.camera.clone(),
        depth_scale_mm: s.depth_scale_mm,
        camera_from_world: Some(s.camera_from_world),
        depth: s.depth.clone(),
        rgb: Some(s.rgb.clone()),
        gt: s
            .gt
            .iter()
            .map(|g| partloc_io::bop::BopGt {
                obj_id: g.obj_id,
                camera_from_model: g.camera_from_model,
            })
            .collect(),
        gt_info: s
            .gt_info
            .iter()
            .map(|i| partloc_io::bop::BopGtInfo {
                bbox_obj: i.bbox_obj,
                bbox_visib: i.bbox_visib,
                px_count_all: i.px_count_all,
                px_count_valid: i.px_count_valid,
                px_count_visib: i.px_count_visib,
                visib_fract: i.visib_fract,
            })
            .collect(),
        masks_visib: s.masks.clone(),
    }
}

#[test]
fn synthesized_dataset_writes_and_reads_back_as_bop() {
    let model = partloc_core::shapes::demo_part();
    let p = SynthParams {
        mode: SynthMode::Bin,
        images: 2,
        ..SynthParams::default()
    };
    let imgs = synthesize(&p, std::slice::from_ref(&model), 4).unwrap();
    let frames: Vec<BopFrame> = imgs.iter().map(to_frame).collect();
    let root = std::env::temp_dir().join(format!("partloc_synth_bop_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    partloc_io::bop::write_dataset(&root, "test", std::slice::from_ref(&model), &frames).unwrap();
    let ds = BopDataset::open(&root, "test").unwrap();
    let s = &ds.scenes[0];
    assert_eq!(s.images.len(), 2);
    for (im, src) in s.images.iter().zip(&imgs) {
        assert_eq!(im.read_depth().unwrap(), src.depth);
        assert_eq!(im.gt.len(), src.gt.len());
        for (a, b) in im.gt.iter().zip(&src.gt) {
            let d = a.camera_from_model.inverse() * b.camera_from_model;
            assert!(d.translation.vector.norm() < 1e-9 && d.rotation.angle() < 1e-9);
        }
        assert_eq!(im.mask_visib_paths.len(), src.masks.len());
    }
    let info = ds.model_info(1).unwrap();
    // demo part: 18 x 92 x 70 mm box hull.
    let diag = (18.0f64.powi(2) + 92.0f64.powi(2) + 70.0f64.powi(2)).sqrt();
    assert!(info.diameter_mm <= diag + 1e-3 && info.diameter_mm > 0.9 * diag);
    std::fs::remove_dir_all(&root).unwrap();
}
