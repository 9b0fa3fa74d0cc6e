//! A confident "not found" where the part is absent: poses fitted onto another object that put
//! model points where the sensor saw through them to a surface far behind (beyond the pose's
//! bounding ball, where the decision's see-through test used to stop looking), and the part
//! that is there still found.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use partloc_core::transform::pose_error;
use partloc_io::bop::{BopDataset, BopImage};
use partloc_locate::{LocateConfig, LocateResult, Model, Scene, locate};

fn cad_model(ds: &BopDataset, oid: u32, config: &LocateConfig) -> Model {
    let mesh = ds.read_model_m(oid).unwrap();
    Model::from_mesh(&format!("obj_{oid}"), &mesh, config).unwrap()
}

fn locate_in(im: &BopImage, model: &Model, config: &LocateConfig) -> LocateResult {
    let depth = im.read_depth().unwrap();
    let cloud =
        partloc_io::depth::depth_to_cloud(&depth, &im.camera, im.depth_scale_mm * 1e-3, None)
            .unwrap();
    let scene = Scene::prepare(&cloud, model.voxel, config).unwrap();
    locate(&scene, std::slice::from_ref(model), config).unwrap()
}

/// Regression: parts_single_v1 scene 0 image 9 shows the L-bracket standing on the table; the
/// relay-like box (obj 2) was reported found there (fitness 0.964, see-through 0.001), its
/// front and top faces fitted onto the bracket's plates and the rest of it hanging over the
/// table: along 12.7 % of its expected-visible rays the sensor saw the table 5 to 10 cm behind
/// it, outside the pose's bounding ball. Counted where the neighbouring rays see through too,
/// the best box pose now has 5.6 % (over `max_see_through`, 5 %) and is not reported; the
/// bracket itself still is found.
#[test]
fn regression_box_fitted_onto_the_bracket_plates_hangs_over_the_table() {
    let Some(bench) = partloc_testdata::bench_dir() else {
        return;
    };
    let ds = BopDataset::open(bench.join("parts_single_v1"), "test").unwrap();
    let im = ds.scenes[0].images.iter().find(|i| i.im_id == 9).unwrap();
    let config = LocateConfig::default();
    let r = locate_in(im, &cad_model(&ds, 2, &config), &config);
    assert!(
        r.found.is_none(),
        "box reported on the bracket: {:?}",
        r.found
    );
    let bracket = locate_in(im, &cad_model(&ds, 1, &config), &config);
    let gt = im.gt.iter().find(|g| g.obj_id == 1).unwrap();
    let found = bracket.found.expect("the bracket is there");
    let (dr, dt) = pose_error(&found.scene_from_model, &gt.camera_from_model);
    assert!(dr.to_degrees() < 5.0 && dt < 0.005, "{dr} rad {dt} m");
}

/// Image `im` of `partloc synth --mode absent --seed SEED` (the three parts' meshes), searched
/// for object `oid` of parts_single_v1.
fn absent_image_search(bench: &std::path::Path, seed: u64, im: u32, oid: u32) -> LocateResult {
    absent_image_search_with(bench, seed, im, oid, &LocateConfig::default())
}

/// [`absent_image_search`] with `config`.
fn absent_image_search_with(
    bench: &std::path::Path,
    seed: u64,
    im: u32,
    oid: u32,
    config: &LocateConfig,
) -> LocateResult {
    let ds = BopDataset::open(bench.join("parts_single_v1"), "test").unwrap();
    let meshes: Vec<_> = (1..=3).map(|o| ds.read_model_m(o).unwrap()).collect();
    let params = partloc_synth::SynthParams {
        mode: partloc_synth::SynthMode::Absent,
        images: im as usize + 1,
        ..partloc_synth::SynthParams::default()
    };
    let images = partloc_synth::synthesize(&params, &meshes, seed).unwrap();
    let img = images.iter().find(|i| i.im_id == im).unwrap();
    let model = cad_model(&ds, oid, config);
    let cloud =
        partloc_io::depth::depth_to_cloud(&img.depth, &img.camera, img.depth_scale_mm * 1e-3, None)
            .unwrap();
    let scene = Scene::prepare(&cloud, model.voxel, config).unwrap();
    locate(&scene, std::slice::from_ref(&model), config).unwrap()
}

/// Regression: image 26 of `partloc synth --mode absent --seed 5` (distractors only) had the
/// L-bracket reported found (fitness 0.956) over a distractor box, its upper plate on the
/// box's top and its other plate hanging down past the box's side in front of the table: 15 %
/// of its expected-visible rays see the table behind it (7.5 % where the neighbouring rays do
/// too). Rendered here with the same seed.
#[test]
fn regression_bracket_over_a_distractor_box_in_an_absent_scene() {
    let Some(bench) = partloc_testdata::bench_dir() else {
        return;
    };
    let r = absent_image_search(&bench, 5, 26, 1);
    assert!(r.found.is_none(), "bracket reported: {:?}", r.found);
}

/// Regression: image 57 of `partloc synth --mode absent --seed 11` had the L-bracket reported
/// found (fitness 0.999, see-through 0.019, continuation 0.011, nothing embedded) with one
/// plate laid onto the top face of a distractor box whose outline matches the plate: through
/// the plate's holes the scan shows the box's top at the level of the plate's own top face
/// (21 of the 27 hole rays with data), where a bracket would show what lies behind it, at
/// least the plate's 5 mm further. Rendered here with the same seed; with the hole check off
/// the pose is still reported, so the check is what refuses it.
#[test]
fn regression_bracket_plate_on_a_box_top_shows_the_box_through_its_holes() {
    let Some(bench) = partloc_testdata::bench_dir() else {
        return;
    };
    let r = absent_image_search(&bench, 11, 57, 1);
    assert!(r.found.is_none(), "bracket reported: {:?}", r.found);
    let mut off = LocateConfig::default();
    off.decision.max_filled_holes = 1.0;
    let r = absent_image_search_with(&bench, 11, 57, 1, &off);
    let found = r.found.expect("reported without the hole check");
    assert!(found.filled_holes.is_some_and(|f| f > 0.5), "{found:?}");
}

/// Regression: image 62 of `partloc synth --mode absent --seed 14` had the flanged cylinder
/// (obj 3) reported found (fitness 0.953, see-through 0.044, embedded 0.017: each under its
/// bound) with its flange's face laid onto the top of a distractor box and the flange's rim
/// hanging past the box's edge over the table: the seen-through points along the rim form one
/// linked group of 44 (right poses of every recall set reach 12, strips along the outline).
/// The hole check refuses it too (its bore flush with the box's top); with that check off the
/// group check alone refuses it, and with both off the pose is reported.
#[test]
fn regression_flanged_cylinder_with_a_seen_through_group() {
    let Some(bench) = partloc_testdata::bench_dir() else {
        return;
    };
    let r = absent_image_search(&bench, 14, 62, 3);
    assert!(
        r.found.is_none(),
        "flanged cylinder reported: {:?}",
        r.found
    );
    let mut holes_off = LocateConfig::default();
    holes_off.decision.max_filled_holes = 1.0;
    let r = absent_image_search_with(&bench, 14, 62, 3, &holes_off);
    assert!(
        r.found.is_none(),
        "reported without the hole check: {:?}",
        r.found
    );
    let mut off = holes_off;
    off.decision.max_seen_through_group = usize::MAX;
    let r = absent_image_search_with(&bench, 14, 62, 3, &off);
    let found = r
        .found
        .clone()
        .unwrap_or_else(|| panic!("not reported without the group check: {:?}", r.best()));
    assert!(
        found.seen_through_group.is_some_and(|g| g > 18),
        "{found:?}"
    );
}

/// Regression: image 12 of `partloc synth --mode absent --seed 5` had the flanged cylinder
/// (obj 3) reported found (fitness 0.975, continuation 0.140, embedded 0.008) with its face laid
/// onto a distractor's top: the bore, seen at an angle (its wall the model's first surface
/// along the rays into it), shows the distractor's top flush with the rim along all 23 rays
/// into it. With the hole check off the pose is still reported.
#[test]
fn regression_flanged_cylinder_bore_filled_flush_with_its_rim() {
    let Some(bench) = partloc_testdata::bench_dir() else {
        return;
    };
    let r = absent_image_search(&bench, 5, 12, 3);
    assert!(
        r.found.is_none(),
        "flanged cylinder reported: {:?}",
        r.found
    );
    let mut off = LocateConfig::default();
    off.decision.max_filled_holes = 1.0;
    let r = absent_image_search_with(&bench, 5, 12, 3, &off);
    let found = r
        .found
        .clone()
        .unwrap_or_else(|| panic!("not reported without the hole check: {:?}", r.best()));
    assert!(found.filled_holes.is_some_and(|f| f > 0.5), "{found:?}");
}
