//! Synthetic truth with partloc's own renderer: the built-in part in random resting and tilted
//! poses among distractors, D415-like noise (sigma = 0.5 mm + 1.5 mm/m^2 z^2, stereo shadows,
//! edge dropout, flying pixels), localized from a template view: an independent noisy rendering
//! of the part alone, in the model frame (as the thesis recorded its templates).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use partloc_core::transform::pose_error;
use partloc_core::{Isometry3, PointCloud};
use partloc_locate::{LocateConfig, Model, ModelKind, Scene, locate};
use partloc_synth::{NoiseParams, SynthMode, SynthParams};
use rand::SeedableRng;

fn template_view(
    part: &partloc_core::TriangleMesh,
    camera: &partloc_core::camera::CameraModel,
    camera_from_model: &Isometry3,
    seed: u64,
) -> PointCloud {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    partloc_synth::noisy_view_in_model_frame(
        part,
        camera,
        camera_from_model,
        &NoiseParams::d415(),
        &mut rng,
    )
}

/// 100 seeded trials; at least 95 within 1 deg and 2 mm.
#[test]
fn template_view_in_noisy_synthetic_scenes() {
    let part = partloc_core::shapes::demo_part();
    let params = SynthParams {
        mode: SynthMode::Single,
        images: 100,
        ..SynthParams::default()
    };
    let images = partloc_synth::synthesize(&params, std::slice::from_ref(&part), 2024).unwrap();
    let config = LocateConfig::default();
    let mut good = 0;
    let mut failures = Vec::new();
    for (k, img) in images.iter().enumerate() {
        let gt = img.gt[0].camera_from_model;
        let template = template_view(&part, &img.camera, &gt, 10_000 + k as u64);
        let model =
            Model::from_cloud("template", &template, ModelKind::PartialView, &config).unwrap();
        let cloud = partloc_io::depth::depth_to_cloud(
            &img.depth,
            &img.camera,
            img.depth_scale_mm * 1e-3,
            None,
        )
        .unwrap();
        let scene = Scene::prepare(&cloud, model.voxel, &config).unwrap();
        let r = locate(&scene, std::slice::from_ref(&model), &config).unwrap();
        let (dr, dt) = r
            .found
            .as_ref()
            .map(|c| pose_error(&c.scene_from_model, &gt))
            .unwrap_or((f64::INFINITY, f64::INFINITY));
        if dr.to_degrees() < 1.0 && dt < 0.002 {
            good += 1;
        } else {
            failures.push((k, dr.to_degrees(), dt * 1e3, img.gt_info[0].visib_fract));
        }
    }
    eprintln!(
        "{good} of {} within 1 deg / 2 mm; failures (image, deg, mm, visible): {failures:?}",
        images.len()
    );
    assert!(
        good >= 95,
        "{good} of 100 within 1 deg / 2 mm: {failures:?}"
    );
}
