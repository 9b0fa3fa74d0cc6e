//! `partloc model prepare` end to end: a CAD mesh prepared once and located with the `.model`
//! file gives the same JSON as locating with the mesh; bad `.model` files and a changed
//! configuration are clear errors.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::partloc;
use partloc_testdata::data_dir;
use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::Instant;

fn ok(out: Output) -> Output {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("partloc_cli_model_{tag}_{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn locate(model: &Path, scene: &Path, extra: &[&str]) -> Output {
    partloc()
        .args(["locate", "--json", "--no-timings", "--model"])
        .arg(model)
        .arg("--scene")
        .arg(scene)
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn prepared_model_locates_like_the_mesh() {
    let Some(data) = data_dir() else { return };
    let mesh = data.join("clouds/models/relay_cad_mesh_m.ply");
    let scene = data.join("clouds/d415_template_scenes/scene_0_base_link.pcd");
    let dir = temp_dir("same");
    let prepared = dir.join("relay.model");

    let t0 = Instant::now();
    let out = ok(partloc()
        .args(["model", "prepare"])
        .arg(&mesh)
        .arg("--out")
        .arg(&prepared)
        .output()
        .unwrap());
    let prepare_s = t0.elapsed().as_secs_f64();
    let report = String::from_utf8_lossy(&out.stdout);
    eprintln!("{report}");
    assert!(report.contains("point pairs:"), "{report}");
    assert!(std::fs::metadata(&prepared).unwrap().len() > 1000);

    let t1 = Instant::now();
    let from_mesh = ok(locate(&mesh, &scene, &[]));
    let mesh_s = t1.elapsed().as_secs_f64();
    let t2 = Instant::now();
    let from_file = ok(locate(&prepared, &scene, &[]));
    let file_s = t2.elapsed().as_secs_f64();
    eprintln!(
        "prepare {prepare_s:.3} s; locate with the mesh {mesh_s:.3} s, with the .model {file_s:.3} s (whole processes)"
    );
    let stderr = String::from_utf8_lossy(&from_file.stderr);
    assert!(stderr.contains("prepared model, unit m"), "{stderr}");
    // Identical except the model's name, which is the path given.
    let expected = String::from_utf8(from_mesh.stdout)
        .unwrap()
        .replace(&mesh.display().to_string(), &prepared.display().to_string());
    let got = String::from_utf8(from_file.stdout).unwrap();
    assert_eq!(got, expected);
    let v: serde_json::Value = serde_json::from_str(&got).unwrap();
    assert!(v.get("found").is_some(), "{got}");

    // A changed key the preparation depends on is refused, naming the key.
    let out = locate(&prepared, &scene, &["--seed", "7"]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("seed"), "{stderr}");

    // A truncated file is a clear error, not a crash.
    let bytes = std::fs::read(&prepared).unwrap();
    let cut = dir.join("cut.model");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let out = locate(&cut, &scene, &[]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("truncated"), "{stderr}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn prepare_refuses_bad_input() {
    let dir = temp_dir("bad");
    let junk = dir.join("junk.model");
    std::fs::write(&junk, b"not a model").unwrap();
    let out = partloc()
        .args(["model", "prepare"])
        .arg(&junk)
        .arg("--out")
        .arg(dir.join("x.model"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("already a prepared model"));
    let out = partloc()
        .args(["model", "prepare", "/nonexistent/part.ply", "--out"])
        .arg(dir.join("x.model"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    std::fs::remove_dir_all(&dir).ok();
}
