//! The `partloc` binary end to end: `locate --json` on a real D415 scene, bit-identical output on
//! one and two threads, clear errors for bad input, and the demo.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::partloc;
use partloc_testdata::{bench_dir, data_dir};
use std::path::Path;

#[test]
fn locate_json_is_identical_on_one_and_two_threads() {
    let Some(data) = data_dir() else { return };
    let run = |threads: &str| {
        let out = partloc()
            .env("RAYON_NUM_THREADS", threads)
            .args(["locate", "--json", "--no-timings", "--model"])
            .arg(data.join("clouds/d415_templates/template1.ply"))
            .arg("--scene")
            .arg(data.join("clouds/d415_x_sweep/scene_2_base_link.pcd"))
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        out.stdout
    };
    let one = run("1");
    let two = run("2");
    assert_eq!(one, two, "JSON differs between 1 and 2 threads");
    let v: serde_json::Value = serde_json::from_slice(&one).unwrap();
    assert_eq!(v["found"], true);
    let t = v["pose"]["translation_m"].as_array().unwrap();
    // The thesis's estimate for this scene (thesis_estimates.csv): 0.4334, -0.0121, -0.0031.
    assert!((t[0].as_f64().unwrap() - 0.4334).abs() < 0.002, "{t:?}");
    assert!(v["pose"]["matrix"].as_array().unwrap().len() == 4);
    assert!(v["pose"]["quaternion_wxyz"].as_array().unwrap().len() == 4);
    assert!(v["fitness"].as_f64().unwrap() > 0.9);
    assert!(v.get("timings_ms").is_none());
}

#[test]
fn locate_reports_timings_with_json() {
    let Some(data) = data_dir() else { return };
    let out = partloc()
        .args(["locate", "--json", "--model"])
        .arg(data.join("clouds/d415_templates/template2.ply"))
        .arg("--scene")
        .arg(data.join("clouds/d415_template_scenes/scene_1_base_link.pcd"))
        .output()
        .unwrap();
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["timings_ms"]["total"].as_f64().unwrap() > 0.0);
    // Units are always reported on stderr.
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("unit m (detected"), "{err}");
}

#[test]
fn unreadable_and_missing_files_are_clear_errors() {
    let dir = std::env::temp_dir().join(format!("partloc-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.pcd");
    std::fs::write(&bad, b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 5\nHEIGHT 1\nPOINTS 5\nDATA binary\n\x00\x01").unwrap();
    let out = partloc()
        .args(["locate", "--model"])
        .arg(&bad)
        .arg("--scene")
        .arg(&bad)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.pcd"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let out = partloc()
        .args([
            "locate",
            "--model",
            "/nonexistent/model.ply",
            "--scene",
            "/nonexistent/s.pcd",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/s.pcd"));
    let empty = dir.join("empty.ply");
    std::fs::write(&empty, b"ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n").unwrap();
    let out = partloc()
        .args(["locate", "--model"])
        .arg(&empty)
        .arg("--scene")
        .arg(&empty)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(!String::from_utf8_lossy(&out.stderr).contains("panicked"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn demo_runs_without_files() {
    let out = partloc().args(["demo", "--images", "3"]).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("3 of 3 images localized"), "{text}");
}

/// A scene in the camera frame plus the eye-to-hand result: the pose in the base frame equals
/// the template offset measured in the base-frame recording.
#[test]
fn camera_pose_gives_the_pose_in_the_base_frame() {
    let Some(data) = data_dir() else { return };
    // The thesis's D415 eye-to-hand matrix, multiplied into the published clouds
    // (handeye/reference_transforms.yaml, d415_2019_05_17).
    let rows = [
        [0.03038076, 0.63332156, -0.77329219, 0.9637014],
        [0.99951984, -0.02396364, 0.01964262, 0.02123857],
        [-0.0060908, -0.77351765, -0.63374549, 0.33466165],
        [0.0, 0.0, 0.0, 1.0],
    ];
    let flat: Vec<f64> = rows.iter().flatten().copied().collect();
    let base_from_camera =
        partloc_core::transform::isometry_from_row_major(&flat.try_into().unwrap()).unwrap();
    let mut cloud =
        partloc_io::read_cloud(data.join("clouds/d415_template_scenes/scene_0_base_link.pcd"))
            .unwrap();
    cloud.transform(&base_from_camera.inverse());
    let dir = std::env::temp_dir().join(format!("partloc-campose-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scene = dir.join("scene_camera_frame.pcd");
    partloc_io::pcd::write_pcd(&scene, &cloud, partloc_io::pcd::PcdEncoding::Binary).unwrap();
    let he = dir.join("handeye.json");
    std::fs::write(
        &he,
        serde_json::json!({ "T_base_camera": rows }).to_string(),
    )
    .unwrap();
    let out = partloc()
        .args(["locate", "--json", "--no-timings", "--model"])
        .arg(data.join("clouds/d415_templates/template1.ply"))
        .arg("--scene")
        .arg(&scene)
        .arg("--camera-pose")
        .arg(&he)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["found"], true);
    let t: Vec<f64> = v["pose_base"]["translation_m"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let err = ((t[0] - 0.595).powi(2) + (t[1] - 0.027).powi(2) + t[2].powi(2)).sqrt();
    assert!(err < 0.002, "pose_base translation {t:?}");
    std::fs::remove_dir_all(&dir).ok();
}

/// `locate --bop` on the relay's synthetic set with the CAD mesh as the only model: every pose
/// it reports is right (5 deg / 5 mm), and it finds at least 19 of the 20 (20 when this test was
/// last tightened; one of margin for floating-point differences between machines).
#[test]
fn locate_bop_reports_only_right_poses_from_the_cad_mesh() {
    let Some(bench) = bench_dir() else { return };
    let root = bench.join("relay_single_v1");
    let results = locate_bop(&root, &[]);
    let (right, wrong) = split_by_truth(&root, &results);
    assert!(
        wrong.is_empty(),
        "wrong poses reported (obj, image, deg, mm): {wrong:?}"
    );
    assert!(right >= 19, "only {right} of 20 found");

    // One of its images given as a depth PNG and the set's camera.json: the same pose.
    let r = &results[0];
    let out = partloc()
        .args(["locate", "--json", "--no-timings", "--model"])
        .arg(root.join("models/obj_000001.ply"))
        .arg("--depth")
        .arg(root.join(format!("test/{:06}/depth/{:06}.png", r.scene_id, r.im_id)))
        .arg("--camera")
        .arg(root.join("camera.json"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("0.1 mm per unit"),
        "the depth scale of camera.json: {err}"
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["found"], true);
    let m: Vec<f64> = (0..12)
        .map(|i| v["pose"]["matrix"][i / 4][i % 4].as_f64().unwrap())
        .collect();
    let bop = r.camera_from_model.to_homogeneous();
    for i in 0..12 {
        let (row, col) = (i / 4, i % 4);
        // Metres and rotation entries alike: the CSV keeps every digit of the millimetres.
        assert!(
            (m[i] - bop[(row, col)]).abs() < 1e-6,
            "--depth vs --bop, entry ({row}, {col}): {} vs {}",
            m[i],
            bop[(row, col)]
        );
    }
}

/// The results right within 5 deg / 5 mm of the ground truth (their number), and the others
/// (object, image, degrees, millimetres).
fn split_by_truth(
    root: &Path,
    results: &[partloc_io::bop::BopResult],
) -> (usize, Vec<(u32, u32, f64, f64)>) {
    let dataset = partloc_io::bop::BopDataset::open(root, "test").unwrap();
    let (mut right, mut wrong) = (0, Vec::new());
    for r in results {
        let im = dataset
            .scene(r.scene_id)
            .and_then(|s| s.images.iter().find(|i| i.im_id == r.im_id))
            .unwrap();
        let gt = im.gt.iter().find(|g| g.obj_id == r.obj_id).unwrap();
        let (dr, dt) =
            partloc_core::transform::pose_error(&r.camera_from_model, &gt.camera_from_model);
        if dr.to_degrees() < 5.0 && dt < 0.005 {
            right += 1;
        } else {
            wrong.push((r.obj_id, r.im_id, dr.to_degrees(), dt * 1e3));
        }
    }
    (right, wrong)
}

/// Runs `locate --bop` with extra arguments and returns the results.
fn locate_bop(root: &Path, extra: &[&str]) -> Vec<partloc_io::bop::BopResult> {
    let out = std::env::temp_dir().join(format!(
        "partloc-bop-{}-{}.csv",
        std::process::id(),
        root.file_name().and_then(|n| n.to_str()).unwrap_or("set")
    ));
    let run = partloc()
        .args(["locate", "--bop"])
        .arg(root)
        .arg("--out")
        .arg(&out)
        .args(extra)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let results = partloc_io::bop::read_results_csv(&out).unwrap();
    std::fs::remove_file(&out).ok();
    results
}

/// The three parametric parts of `parts_single_v1` (an L-bracket, a relay-like box with pins, a
/// flanged bushing with a tab), CAD meshes only, judged as the issue judges them: at least 57 of
/// the 60 targets (0.95) right within 5 deg / 5 mm, the bushing by MSSD < 0.1 d (a turn about its
/// own axis moves only its small tab), and at most one pose reported that is not right (60 of
/// 60 right when the symmetric fine ICP came in; the bushing of image 2/3 turned 50 deg about
/// its axis, 2.9 mm off, had failed the former 2 mm bound on a bushing's translation).
#[test]
fn locate_bop_finds_the_three_parametric_parts() {
    let Some(bench) = bench_dir() else { return };
    let root = bench.join("parts_single_v1");
    let results = locate_bop(&root, &[]);
    // The bounds: 5 deg and 5 mm, the bushing (object 3, symmetric about its axis, a
    // turn about it unobservable) by MSSD < 0.1 d instead.
    let dataset = partloc_io::bop::BopDataset::open(&root, "test").unwrap();
    let report =
        partloc_eval::evaluate(&dataset, &results, &partloc_eval::EvalOptions::default()).unwrap();
    let (mut right, mut wrong) = (0, Vec::new());
    for t in &report.per_target {
        let e = &t.errors;
        let ok = if t.obj_id == 3 {
            e.mssd_mm < 0.1 * t.diameter_mm
        } else {
            e.rot_deg < 5.0 && e.trans_mm < 5.0
        };
        if ok {
            right += 1;
        } else {
            wrong.push((t.obj_id, t.im_id, e.rot_deg, e.trans_mm, e.mssd_mm));
        }
    }
    eprintln!("{right} of 60 right; wrong: {wrong:?}");
    assert!(right >= 57, "only {right} of 60 right");
    assert!(wrong.len() <= 1, "wrong poses reported as found: {wrong:?}");
}

/// No part, only distractor primitives on the table (100 images rendered by `partloc synth
/// --mode absent`, seed 7): the relay's CAD mesh is reported found in at most 1 of them (the
/// issue's bound; none when written, 4 before the outline continuation was measured against the
/// model's extended surface).
#[test]
fn absent_part_is_not_found() {
    let Some(data) = data_dir() else { return };
    let root = std::env::temp_dir().join(format!("partloc-absent-{}", std::process::id()));
    let synth = partloc()
        .args([
            "synth", "--mode", "absent", "--images", "100", "--seed", "7", "--model",
        ])
        .arg(data.join("clouds/models/relay_cad_mesh_m.ply"))
        .arg("--out")
        .arg(&root)
        .output()
        .unwrap();
    assert!(
        synth.status.success(),
        "{}",
        String::from_utf8_lossy(&synth.stderr)
    );
    let results = locate_bop(&root, &["--find", "1"]);
    std::fs::remove_dir_all(&root).ok();
    let found: Vec<(u32, f64)> = results.iter().map(|r| (r.im_id, r.score)).collect();
    assert!(
        found.len() <= 1,
        "found in {} of 100 images: {found:?}",
        found.len()
    );
}
