//! The found / not-found decision on scenes no limit was chosen on: generated here from seeds
//! 9000 and up (the sets the limits were studied on used seeds 0-42 and 99-105), or from
//! `PARTLOC_FRESH_SEED` to draw new ones. With the benchmark's three parts and the relay, D415
//! profile, CAD meshes only:
//! - absent: every part searched in every image of distractors without it; the poses reported
//!   stay within a budget of 1 % of the searches (the target rate is 0.5 %; the sets the limits
//!   were studied on gave 0.3-1 %, `partloc synth --mode absent`, seeds 5-21);
//! - present: each part in its own images; at least 85 % are found and right (ADD-S under a
//!   tenth of the diameter, which the symmetric bushing needs), and at most one found pose is
//!   wrong (the benchmark sets of this kind: 0.95-1.0 right, at most one wrong in 60); at three
//!   times the D415's noise at least 80 %;
//! - the relay in Astra-like scans: at least 80 % found and right, none wrong.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use partloc_core::{Point3f, TriangleMesh};
use partloc_locate::{LocateConfig, LocateResult, Model, Scene, locate};
use partloc_synth::{SynthImage, SynthMode, SynthParams};

fn base_seed() -> u64 {
    std::env::var("PARTLOC_FRESH_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(9000)
}

fn search(img: &SynthImage, model: &Model, config: &LocateConfig) -> LocateResult {
    let cloud =
        partloc_io::depth::depth_to_cloud(&img.depth, &img.camera, img.depth_scale_mm * 1e-3, None)
            .unwrap();
    let scene = Scene::prepare(&cloud, model.voxel, config).unwrap();
    locate(&scene, std::slice::from_ref(model), config).unwrap()
}

/// ADD-S: the mean distance from each model point at `pose` to the nearest model point at the
/// true pose.
fn add_s(
    points: &[Point3f],
    pose: &partloc_core::Isometry3,
    truth: &partloc_core::Isometry3,
) -> f64 {
    let (a, b) = (pose.cast::<f32>(), truth.cast::<f32>());
    let at_truth: Vec<Point3f> = points.iter().map(|p| b * p).collect();
    let sum: f64 = points
        .iter()
        .map(|p| {
            let q = a * p;
            at_truth
                .iter()
                .map(|t| (q - t).norm_squared())
                .fold(f32::MAX, f32::min)
                .sqrt() as f64
        })
        .sum();
    sum / points.len() as f64
}

struct Parts {
    meshes: Vec<TriangleMesh>,
    models: Vec<Model>,
}

fn parts(bench: &std::path::Path, config: &LocateConfig) -> Parts {
    let ds = partloc_io::bop::BopDataset::open(bench.join("parts_single_v1"), "test").unwrap();
    let relay = partloc_io::bop::BopDataset::open(bench.join("relay_single_v1"), "test").unwrap();
    let mut meshes: Vec<TriangleMesh> = (1..=3).map(|o| ds.read_model_m(o).unwrap()).collect();
    meshes.push(relay.read_model_m(1).unwrap());
    let models = meshes
        .iter()
        .enumerate()
        .map(|(i, m)| Model::from_mesh(&format!("part{}", i + 1), m, config).unwrap())
        .collect();
    Parts { meshes, models }
}

#[test]
fn absent_parts_stay_within_the_false_positive_budget() {
    let Some(bench) = partloc_testdata::bench_dir() else {
        return;
    };
    let config = LocateConfig::default();
    let parts = parts(&bench, &config);
    let params = SynthParams {
        mode: SynthMode::Absent,
        images: 30,
        ..SynthParams::default()
    };
    let seed = base_seed();
    let images = partloc_synth::synthesize(&params, &parts.meshes, seed).unwrap();
    let mut searches = 0usize;
    let mut reported = Vec::new();
    for img in &images {
        for (k, model) in parts.models.iter().enumerate() {
            searches += 1;
            if search(img, model, &config).found.is_some() {
                reported.push((k + 1, img.im_id));
            }
        }
    }
    let budget = searches.div_ceil(100);
    eprintln!(
        "seed {seed}: {} poses in {searches} searches (part, image): {reported:?}",
        reported.len()
    );
    assert!(
        reported.len() <= budget,
        "seed {seed}: {} poses reported in {searches} searches of absent parts, budget {budget}: {reported:?}",
        reported.len()
    );
}

#[test]
fn present_parts_are_found_and_right() {
    present_parts(1.0, 8, 1, 0.85);
}

/// A unit three times noisier than the D415 profile (`partloc synth --noise-scale 3`: 3 mm at
/// 0.6 m, the 3 mm inlier distance of the D415 at one sigma): the fit's and the embedded
/// test's distances follow the noise measured on the table (at a fixed 3 mm, 11 of 20 of the
/// relay and 41 of 60 of the parts in sets of this kind, seeds 302 and 304; measured: 18 and
/// 57).
#[test]
fn present_parts_in_three_times_noisier_scans_are_found_and_right() {
    present_parts(3.0, 4, 3, 0.8);
}

/// Each part in `images` images of its own at `noise` times the D415's noise (seed offset
/// `offset`): at least `floor` of them found and right (ADD-S under a tenth of the diameter),
/// at most one wrong.
fn present_parts(noise: f64, images: usize, offset: u64, floor: f64) {
    let Some(bench) = partloc_testdata::bench_dir() else {
        return;
    };
    let config = LocateConfig::default();
    let parts = parts(&bench, &config);
    let mut params = SynthParams {
        mode: SynthMode::Single,
        images,
        ..SynthParams::default()
    };
    params.noise.sigma_a_m *= noise;
    params.noise.sigma_b_per_m *= noise;
    let seed = base_seed() + offset;
    let images = partloc_synth::synthesize(&params, &parts.meshes, seed).unwrap();
    let (mut right, mut wrong, mut targets) = (0, Vec::new(), 0);
    for img in &images {
        for gt in &img.gt {
            targets += 1;
            let k = gt.obj_id as usize - 1;
            let model = &parts.models[k];
            let r = search(img, model, &config);
            let Some(c) = r.found else { continue };
            let e = add_s(
                &model.dense_points,
                &c.scene_from_model,
                &gt.camera_from_model,
            );
            if e < 0.1 * model.diameter {
                right += 1;
            } else {
                wrong.push((gt.obj_id, img.im_id, e));
            }
        }
    }
    eprintln!(
        "seed {seed}, noise x{noise}: {right} of {targets} right, wrong (part, image, ADD-S m): {wrong:?}"
    );
    assert!(wrong.len() <= 1, "seed {seed}: wrong poses {wrong:?}");
    assert!(
        right as f64 >= floor * targets as f64,
        "seed {seed}: {right} of {targets} found and right"
    );
}

/// The relay seen by an Orbbec Astra-like sensor (`partloc synth --sensor astra`: 570 px,
/// 0.75-1.2 m, `sigma = 0.6 mm + 1.8 mm/m^2 z^2`, 2.3-3 times the D415's noise there): the
/// inlier distance follows the noise measured on the scan's table (see
/// `partloc_locate::noise`). With the fixed 3 mm of the D415 the relay was found in 12 of 20
/// images of a set of this kind (seed 201); with the noise measured, 19-20 of 20, none wrong.
/// Here at least 80 % found and right, none wrong.
#[test]
fn relay_in_astra_like_scans_is_found_and_right() {
    let Some(bench) = partloc_testdata::bench_dir() else {
        return;
    };
    let config = LocateConfig::default();
    let relay = partloc_io::bop::BopDataset::open(bench.join("relay_single_v1"), "test").unwrap();
    let mesh = relay.read_model_m(1).unwrap();
    let model = Model::from_mesh("relay", &mesh, &config).unwrap();
    let params = SynthParams {
        images: 10,
        ..partloc_synth::SensorProfile::Astra.params()
    };
    let seed = base_seed() + 2;
    let images = partloc_synth::synthesize(&params, std::slice::from_ref(&mesh), seed).unwrap();
    let (mut right, mut wrong, mut targets) = (0, Vec::new(), 0);
    for img in &images {
        let r = search(img, &model, &config);
        for gt in &img.gt {
            targets += 1;
            let Some(c) = &r.found else { continue };
            let (dr, dt) =
                partloc_core::transform::pose_error(&c.scene_from_model, &gt.camera_from_model);
            if dr.to_degrees() < 5.0 && dt < 0.005 {
                right += 1;
            } else {
                wrong.push((img.im_id, dr.to_degrees(), dt * 1e3));
            }
        }
    }
    eprintln!("seed {seed}: {right} of {targets} right, wrong (image, deg, mm): {wrong:?}");
    assert!(wrong.is_empty(), "seed {seed}: wrong poses {wrong:?}");
    assert!(
        right as f64 >= 0.8 * targets as f64,
        "seed {seed}: {right} of {targets} found and right"
    );
}
