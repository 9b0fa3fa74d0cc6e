//! The fine ICP's objective for CAD meshes (`refine.cad_fine_objective`): the built-in part as a
//! CAD model in seeded synthetic scenes with D415-like noise (partloc's renderer: depth noise
//! growing with range, stereo shadows, edge dropout, flying pixels), against the rendered truth.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use partloc_core::transform::pose_error;
use partloc_locate::{FineObjective, LocateConfig, Model, Scene, locate};
use partloc_synth::{SynthMode, SynthParams};

/// Rotation errors (degrees) of the found poses, and the number of images without one.
fn rotation_errors(objective: FineObjective) -> (Vec<f64>, usize) {
    let part = partloc_core::shapes::demo_part();
    let params = SynthParams {
        mode: SynthMode::Single,
        images: 8,
        ..SynthParams::default()
    };
    let images = partloc_synth::synthesize(&params, std::slice::from_ref(&part), 606).unwrap();
    let mut config = LocateConfig::default();
    config.refine.cad_fine_objective = objective;
    let model = Model::from_mesh("demo", &part, &config).unwrap();
    let mut errors = Vec::new();
    let mut missed = 0;
    for img in &images {
        let cloud = partloc_io::depth::depth_to_cloud(
            &img.depth,
            &img.camera,
            img.depth_scale_mm * 1e-3,
            None,
        )
        .unwrap();
        let scene = Scene::prepare(&cloud, model.voxel, &config).unwrap();
        let r = locate(&scene, std::slice::from_ref(&model), &config).unwrap();
        match r.found {
            Some(c) => {
                let (dr, _) = pose_error(&c.scene_from_model, &img.gt[0].camera_from_model);
                errors.push(dr.to_degrees());
            }
            None => missed += 1,
        }
    }
    (errors, missed)
}

fn median(v: &[f64]) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The symmetric objective (the mesh's exact normals with the scan's) finds every part the
/// point-to-plane objective finds, and its poses are closer to the truth: the median rotation
/// error lower than point-to-plane's. Measured when written: all 8 found either way, median
/// 0.18 deg against 0.24 deg (per image 0.13-0.33 against 0.08-0.35). On the benchmark's sets
/// the gap is larger (relay_single_v1 0.04 against 0.12 deg).
#[test]
fn symmetric_fine_icp_is_closer_to_the_truth_than_point_to_plane() {
    let (sym, sym_missed) = rotation_errors(FineObjective::Symmetric);
    let (p2p, p2p_missed) = rotation_errors(FineObjective::PointToPlane);
    eprintln!(
        "symmetric: median {:.3} deg, missed {sym_missed}; point-to-plane: median {:.3} deg, missed {p2p_missed}; errors {sym:.2?} / {p2p:.2?}",
        median(&sym),
        median(&p2p)
    );
    assert!(sym_missed <= p2p_missed);
    assert!(median(&sym) < median(&p2p));
}
