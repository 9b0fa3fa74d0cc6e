#![allow(clippy::unwrap_used, clippy::expect_used)]
//! `partloc synth` then `partloc eval` in library form: render a small dataset of the demo part,
//! write it as BOP, read it back, and score the ground truth itself.

use partloc_eval::{EvalOptions, evaluate};
use partloc_io::bop::{BopDataset, BopFrame, BopGt, BopGtInfo, BopResult, write_dataset};
use partloc_synth::{SynthImage, SynthMode, SynthParams, synthesize};

fn to_frame(s: &SynthImage) -> BopFrame {
    BopFrame {
        scene_id: s.scene_id,
        im_id: s.im_id,
        camera: s.camera.clone(),
        depth_scale_mm: s.depth_scale_mm,
        camera_from_world: Some(s.camera_from_world),
        depth: s.depth.clone(),
        rgb: None,
        gt: s
            .gt
            .iter()
            .map(|g| BopGt {
                obj_id: g.obj_id,
                camera_from_model: g.camera_from_model,
            })
            .collect(),
        gt_info: s
            .gt_info
            .iter()
            .map(|i| BopGtInfo {
                bbox_obj: i.bbox_obj,
                bbox_visib: i.bbox_visib,
                px_count_all: i.px_count_all,
                px_count_valid: i.px_count_valid,
                px_count_visib: i.px_count_visib,
                visib_fract: i.visib_fract,
            })
            .collect(),
        masks_visib: Vec::new(),
    }
}

#[test]
fn ground_truth_of_a_synthesized_bin_scores_full_recall() {
    let model = partloc_core::shapes::demo_part();
    let params = SynthParams {
        mode: SynthMode::Bin,
        images: 2,
        ..SynthParams::default()
    };
    let images = synthesize(&params, std::slice::from_ref(&model), 21).unwrap();
    let frames: Vec<BopFrame> = images.iter().map(to_frame).collect();
    let root = std::env::temp_dir().join(format!("partloc_eval_synth_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    write_dataset(&root, "test", std::slice::from_ref(&model), &frames).unwrap();
    let ds = BopDataset::open(&root, "test").unwrap();
    // Every instance as an estimate, scored by its visible fraction: the best-scored
    // `inst_count` of each image are exactly the targets (visib_fract >= 0.1).
    let mut results = Vec::new();
    let mut visible = 0;
    for s in &ds.scenes {
        for im in &s.images {
            for (g, info) in im.gt.iter().zip(&im.gt_info) {
                visible += (info.visib_fract >= 0.1) as usize;
                results.push(BopResult {
                    scene_id: s.scene_id,
                    im_id: im.im_id,
                    obj_id: g.obj_id,
                    score: info.visib_fract,
                    camera_from_model: g.camera_from_model,
                    time_s: 0.25,
                });
            }
        }
    }
    let report = evaluate(&ds, &results, &EvalOptions::default()).unwrap();
    let o = &report.overall;
    assert_eq!(o.targets, visible);
    assert!(visible > 0, "no visible instance");
    assert_eq!(o.estimated, visible);
    for r in [
        o.recall_add,
        o.recall_adds,
        o.recall_2deg_2mm,
        o.ar_mssd,
        o.ar_mspd,
    ] {
        assert_eq!(r, Some(1.0));
    }
    assert!(o.median_adds_mm.unwrap() < 1e-6);
    assert_eq!(report.median_time_per_image_s, Some(0.25));
    // Scored in reverse, the top inst_count picks occluded instances first and recall drops
    // below 1 whenever an image has an instance under 10 % visible.
    for r in &mut results {
        r.score = 1.0 - r.score;
    }
    let hidden = ds
        .scenes
        .iter()
        .flat_map(|s| &s.images)
        .flat_map(|im| &im.gt_info)
        .filter(|i| i.visib_fract < 0.1)
        .count();
    let report = evaluate(&ds, &results, &EvalOptions::default()).unwrap();
    if hidden > 0 {
        assert!(report.overall.recall_adds.unwrap() < 1.0);
    }
    std::fs::remove_dir_all(&root).unwrap();
}
