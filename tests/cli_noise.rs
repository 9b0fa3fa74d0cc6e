//! `locate` on a scan noisier than the D415: the noise measured on the table and reported
//! (`scan_noise`), the fit's inlier distance derived from it, and `--trace` with every
//! hypothesis's evidence.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::partloc;
use std::path::PathBuf;

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("partloc_cli_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// An Astra-like scan of the built-in demo part (`synth --sensor astra`): with `--sensor astra`
/// the measured factor on the profile is near 1, the inlier distance is 2.5 times the noise at
/// the part, and the trace holds the reported pose with all its tests.
#[test]
fn astra_scan_noise_is_measured_reported_and_traced() {
    let tmp = temp_dir("noise_astra");
    let set = tmp.join("set");
    let out = partloc()
        .args([
            "synth", "--images", "1", "--seed", "9100", "--sensor", "astra", "--out",
        ])
        .arg(&set)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let trace = tmp.join("trace.json");
    let out = partloc()
        .args(["locate", "--json", "--no-timings", "--sensor", "astra"])
        .args(["--model-units", "mm", "--model"])
        .arg(set.join("models/obj_000001.ply"))
        .arg("--depth")
        .arg(set.join("test/000000/depth/000000.png"))
        .arg("--camera")
        .arg(set.join("camera.json"))
        .arg("--trace")
        .arg(&trace)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let noise = &v["scan_noise"];
    assert_eq!(noise["profile"], "astra");
    let scale = noise["scale"].as_f64().unwrap();
    assert!((0.85..1.15).contains(&scale), "{noise}");
    let sigma = noise["sigma_at_part_m"].as_f64().unwrap();
    let inlier = noise["inlier_distance_m"].as_f64().unwrap();
    assert!((inlier - (2.5 * sigma).max(0.003)).abs() < 1e-9, "{noise}");
    assert!(
        sigma > 0.0015,
        "an Astra at 0.75-1.2 m scatters over 1.5 mm: {noise}"
    );

    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&trace).unwrap()).unwrap();
    let hypotheses = t["hypotheses"].as_array().unwrap();
    assert!(!hypotheses.is_empty());
    for h in hypotheses {
        assert!(!h["checks"].as_array().unwrap().is_empty(), "{h}");
        assert!(h["inlier_distance_m"].as_f64().unwrap() >= 0.003, "{h}");
    }
    assert_eq!(t["verdict"], v["verdict"]);
    if v["found"] == true {
        let reported = &v["pose"]["translation_m"];
        assert!(
            hypotheses
                .iter()
                .any(|h| &h["pose"]["translation_m"] == reported),
            "the reported pose is among the traced hypotheses"
        );
    }
    let _ = std::fs::remove_dir_all(&tmp);
}
