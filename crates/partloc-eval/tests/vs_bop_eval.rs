#![allow(clippy::unwrap_used, clippy::expect_used)]
//! partloc-eval against the reference evaluator `shared/peers/bop_eval.py` on the bench sets.
//!
//! Input: [`perturbed_results`] with the default [`PerturbParams`] (see `partloc_eval::perturb`:
//! per ground-truth instance 10 % missing, 10 % wildly wrong, the rest 0.05..6 deg and
//! 0..6 mm off, 10 % with an extra lower-scored wrong estimate; one `Pcg64::seed_from_u64(seed)`
//! stream), written as BOP CSV and parsed back, exactly what the `perturbed_csv` example
//! writes. Datasets and seeds: relay_single_v1 11, parts_single_v1 12, parts_single_v1 with
//! symmetries declared (below) 13, parts_bin_v1 14.
//!
//! The reference numbers were produced with (numpy 2.4.6, scipy 1.17.1; `--no-vsd`; the VSD
//! references come from the same commands without `--no-vsd`, run with open3d 0.20 and
//! opencv-python-headless 5.1 installed, plus `--per-est relay_p11_vsd_per.csv` for relay):
//! ```text
//! cargo run -p partloc-eval --example perturbed_csv -- $BENCH/relay_single_v1 test 11 relay_p11.csv
//! python shared/peers/bop_eval.py --dataset $BENCH/relay_single_v1 --results relay_p11.csv --no-vsd --out relay_p11.json
//! # likewise parts_single_v1 12 parts_p12, parts_sym 13 parts_sym_p13, parts_bin_v1 14 bin_p14
//! # and the mesh vertices as model points:
//! python shared/peers/bop_eval.py --dataset $BENCH/parts_single_v1 --results parts_p12.csv --no-vsd --points vertices --out parts_p12_vert.json
//! ```
//! and the JSON flattened to `overall.<key>` (the summary, without `per_object`/`results`) and
//! `per_object.<obj>.<key>[.<threshold>]`. Every reference value must be reproduced to 1e-6.
//!
//! `parts_sym` is parts_single_v1 (scene JSON files, models, camera, targets) with these
//! symmetries added to models_info.json, to exercise the symmetric metrics (they are test
//! declarations, not claims about the parts): object 2 discrete `[-1 0 0 2; 0 -1 0 0; 0 0 1 0]`
//! (t in mm), object 3 discrete `[1 0 0 0; 0 -1 0 0; 0 0 -1 0]` and continuous about z through
//! the origin.

use partloc_eval::perturb::{PerturbParams, perturbed_results};
use partloc_eval::{EvalOptions, EvalReport, ModelPoints, evaluate};
use partloc_io::bop::{BopDataset, format_results_csv, parse_results_csv};
use partloc_testdata::bench_dir;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn flatten(v: &Value, prefix: &str, out: &mut BTreeMap<String, Value>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                flatten(x, &format!("{prefix}{k}."), out);
            }
        }
        x => {
            out.insert(prefix.trim_end_matches('.').to_string(), x.clone());
        }
    }
}

fn flat_report(r: &EvalReport) -> BTreeMap<String, Value> {
    let mut out = BTreeMap::new();
    flatten(
        &serde_json::to_value(&r.overall).unwrap(),
        "overall.",
        &mut out,
    );
    flatten(
        &serde_json::to_value(&r.per_object).unwrap(),
        "per_object.",
        &mut out,
    );
    out.insert("overall.n_estimates_in_csv".into(), r.n_estimates.into());
    if let Some(t) = r.median_time_per_image_s {
        out.insert("overall.median_time_per_image_s".into(), t.into());
    }
    out.insert("overall.n_images_timed".into(), r.n_images_timed.into());
    out
}

fn check(ds: &BopDataset, seed: u64, n_estimates: usize, reference: &[(&str, f64)]) {
    check_with(ds, seed, n_estimates, reference, &EvalOptions::default());
}

fn check_with(
    ds: &BopDataset,
    seed: u64,
    n_estimates: usize,
    reference: &[(&str, f64)],
    options: &EvalOptions,
) {
    let res = perturbed_results(ds, &PerturbParams::default(), seed);
    let res = parse_results_csv(&format_results_csv(&res)).unwrap();
    assert_eq!(res.len(), n_estimates, "the perturbation generator changed");
    let report = evaluate(ds, &res, options).unwrap();
    let ours = flat_report(&report);
    let mut worst = 0.0f64;
    for (key, want) in reference {
        let got = ours
            .get(*key)
            .and_then(Value::as_f64)
            .unwrap_or_else(|| panic!("{key} missing from our report"));
        let d = (got - want).abs();
        assert!(d <= 1e-6, "{key}: ours {got}, bop_eval.py {want}");
        worst = worst.max(d);
    }
    // Nothing reported that the reference does not have (absent values are null).
    for (k, v) in &ours {
        assert!(
            v.is_null() || reference.iter().any(|(r, _)| r == k),
            "{k} = {v} not in the reference"
        );
    }
    eprintln!(
        "{}: {} values agree, largest difference {worst:.2e}",
        ds.root.display(),
        reference.len()
    );
}

#[test]
fn relay_single_matches_bop_eval() {
    let Some(b) = bench_dir() else { return };
    let ds = BopDataset::open(b.join("relay_single_v1"), "test").unwrap();
    check(&ds, 11, 21, RELAY);
}

#[test]
fn parts_single_matches_bop_eval() {
    let Some(b) = bench_dir() else { return };
    let ds = BopDataset::open(b.join("parts_single_v1"), "test").unwrap();
    check(&ds, 12, 61, PARTS);
}

#[test]
fn parts_single_with_vertices_matches_bop_eval() {
    let Some(b) = bench_dir() else { return };
    let ds = BopDataset::open(b.join("parts_single_v1"), "test").unwrap();
    let options = EvalOptions {
        points: ModelPoints::Vertices,
        ..EvalOptions::default()
    };
    check_with(&ds, 12, 61, PARTS_VERTICES, &options);
}

#[test]
fn report_is_identical_on_one_and_two_threads() {
    let Some(b) = bench_dir() else { return };
    let ds = BopDataset::open(b.join("parts_bin_v1"), "test").unwrap();
    let res = perturbed_results(&ds, &PerturbParams::default(), 5);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            serde_json::to_string(&evaluate(&ds, &res, &EvalOptions::default()).unwrap()).unwrap()
        })
    };
    assert_eq!(run(1), run(2));
}

/// VSD (AR_VSD, AR_BOP per object and overall) against the reference run with VSD on.
fn check_vsd(ds: &BopDataset, seed: u64, reference: &[(&str, f64)]) -> EvalReport {
    let res = perturbed_results(ds, &PerturbParams::default(), seed);
    let res = parse_results_csv(&format_results_csv(&res)).unwrap();
    let options = EvalOptions {
        vsd: true,
        ..EvalOptions::default()
    };
    let report = evaluate(ds, &res, &options).unwrap();
    let ours = flat_report(&report);
    for (key, want) in reference {
        let got = ours[*key].as_f64().unwrap();
        assert!(
            (got - want).abs() <= 1e-6,
            "{key}: ours {got}, bop_eval.py {want}"
        );
    }
    report
}

#[test]
fn vsd_matches_bop_eval() {
    let Some(b) = bench_dir() else { return };
    let ds = BopDataset::open(b.join("relay_single_v1"), "test").unwrap();
    let report = check_vsd(&ds, 11, RELAY_VSD);
    let costs: Vec<f64> = report
        .per_target
        .iter()
        .map(|r| r.vsd_tau02.unwrap())
        .collect();
    assert_eq!(costs.len(), RELAY_VSD_TAU02.len());
    for (got, want) in costs.iter().zip(RELAY_VSD_TAU02) {
        assert!(
            (got - want).abs() <= 1e-6,
            "VSD cost ours {got}, bop_eval.py {want}"
        );
    }
    let ds = BopDataset::open(b.join("parts_single_v1"), "test").unwrap();
    check_vsd(&ds, 12, PARTS_VSD);
    // Occlusion: the visibility masks matter.
    let ds = BopDataset::open(b.join("parts_bin_v1"), "test").unwrap();
    check_vsd(&ds, 14, BIN_VSD);
}

#[test]
fn parts_bin_matches_bop_eval() {
    let Some(b) = bench_dir() else { return };
    let ds = BopDataset::open(b.join("parts_bin_v1"), "test").unwrap();
    check(&ds, 14, 82, BIN);
}

/// Copies what the evaluation reads of parts_single_v1 into a temporary folder and declares
/// the symmetries of the module doc.
fn parts_sym(bench: &Path) -> PathBuf {
    let src = bench.join("parts_single_v1");
    let dst = std::env::temp_dir().join(format!("partloc_eval_parts_sym_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dst);
    std::fs::create_dir_all(dst.join("models")).unwrap();
    for f in ["camera.json", "test_targets_bop19.json"] {
        std::fs::copy(src.join(f), dst.join(f)).unwrap();
    }
    for o in 1..=3 {
        let f = format!("models/obj_{o:06}.ply");
        std::fs::copy(src.join(&f), dst.join(&f)).unwrap();
    }
    for s in ["000000", "000001", "000002"] {
        let d = dst.join("test").join(s);
        std::fs::create_dir_all(&d).unwrap();
        for f in ["scene_camera.json", "scene_gt.json", "scene_gt_info.json"] {
            std::fs::copy(src.join("test").join(s).join(f), d.join(f)).unwrap();
        }
    }
    let mut info: Value =
        serde_json::from_slice(&std::fs::read(src.join("models/models_info.json")).unwrap())
            .unwrap();
    info["2"]["symmetries_discrete"] =
        serde_json::json!([[-1, 0, 0, 2.0, 0, -1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]]);
    info["3"]["symmetries_discrete"] =
        serde_json::json!([[1, 0, 0, 0, 0, -1, 0, 0, 0, 0, -1, 0, 0, 0, 0, 1]]);
    info["3"]["symmetries_continuous"] =
        serde_json::json!([{"axis": [0, 0, 1], "offset": [0, 0, 0]}]);
    std::fs::write(
        dst.join("models/models_info.json"),
        serde_json::to_vec_pretty(&info).unwrap(),
    )
    .unwrap();
    dst
}

#[test]
fn parts_with_symmetries_match_bop_eval() {
    let Some(b) = bench_dir() else { return };
    let root = parts_sym(&b);
    let ds = BopDataset::open(&root, "test").unwrap();
    assert_eq!(ds.model_info(3).unwrap().symmetries_continuous.len(), 1);
    check(&ds, 13, 59, PARTS_SYM);
    std::fs::remove_dir_all(&root).unwrap();
}

#[test]
fn ground_truth_as_estimates_gives_full_recall() {
    let Some(b) = bench_dir() else { return };
    let ds = BopDataset::open(b.join("parts_single_v1"), "test").unwrap();
    let none = PerturbParams {
        missing: 0.0,
        wrong: 0.0,
        max_rot_deg: 0.0,
        max_trans_mm: 0.0,
        duplicate: 0.0,
    };
    // Smallest perturbation the generator makes: 0.05 deg, < 1 um.
    let res = perturbed_results(&ds, &none, 1);
    let report = evaluate(&ds, &res, &EvalOptions::default()).unwrap();
    let o = &report.overall;
    assert_eq!((o.targets, o.estimated), (60, 60));
    for r in [
        o.recall_add,
        o.recall_adds,
        o.recall_2deg_2mm,
        o.recall_5deg_5mm,
        o.ar_mssd,
        o.ar_mspd,
    ] {
        assert_eq!(r, Some(1.0));
    }
    // Without estimates every target is a miss.
    let report = evaluate(&ds, &[], &EvalOptions::default()).unwrap();
    assert_eq!(report.overall.targets, 60);
    assert_eq!(report.overall.estimated, 0);
    assert_eq!(report.overall.recall_adds, Some(0.0));
    assert_eq!(report.overall.median_adds_mm, None);
}

// Reference values: bop_eval.py output (see the module doc), flattened.
const RELAY: &[(&str, f64)] = &[
    ("overall.targets", 20.0),
    ("overall.estimated", 18.0),
    ("overall.AR_MSSD", 0.7899999999999998),
    ("overall.AR_MSPD", 0.8149999999999998),
    ("overall.recall_ADD_0.1d", 0.85),
    ("overall.recall_ADDS_0.1d", 0.85),
    ("overall.recall_2deg_2mm", 0.05),
    ("overall.recall_5deg_5mm", 0.65),
    ("overall.recall_10deg_10mm", 0.85),
    ("overall.recall_MSSD_by_th.0.05d", 0.3),
    ("overall.recall_MSSD_by_th.0.10d", 0.8),
    ("overall.recall_MSSD_by_th.0.15d", 0.85),
    ("overall.recall_MSSD_by_th.0.20d", 0.85),
    ("overall.recall_MSSD_by_th.0.25d", 0.85),
    ("overall.recall_MSSD_by_th.0.30d", 0.85),
    ("overall.recall_MSSD_by_th.0.35d", 0.85),
    ("overall.recall_MSSD_by_th.0.40d", 0.85),
    ("overall.recall_MSSD_by_th.0.45d", 0.85),
    ("overall.recall_MSSD_by_th.0.50d", 0.85),
    ("overall.recall_MSPD_by_th.5px", 0.5),
    ("overall.recall_MSPD_by_th.10px", 0.85),
    ("overall.recall_MSPD_by_th.15px", 0.85),
    ("overall.recall_MSPD_by_th.20px", 0.85),
    ("overall.recall_MSPD_by_th.25px", 0.85),
    ("overall.recall_MSPD_by_th.30px", 0.85),
    ("overall.recall_MSPD_by_th.35px", 0.85),
    ("overall.recall_MSPD_by_th.40px", 0.85),
    ("overall.recall_MSPD_by_th.45px", 0.85),
    ("overall.recall_MSPD_by_th.50px", 0.85),
    ("overall.median_rot_deg", 3.4702957112695776),
    ("overall.median_trans_mm", 3.7406240646562923),
    ("overall.median_add_mm", 3.9760725516208377),
    ("overall.median_adds_mm", 2.1538088895171277),
    ("overall.median_mssd_mm", 5.734509416144032),
    ("overall.median_mspd_px", 4.980107306921195),
    ("overall.n_estimates_in_csv", 21.0),
    ("overall.median_time_per_image_s", 1.0304236659986596),
    ("overall.n_images_timed", 16.0),
    ("per_object.1.targets", 20.0),
    ("per_object.1.estimated", 18.0),
    ("per_object.1.AR_MSSD", 0.7899999999999998),
    ("per_object.1.AR_MSPD", 0.8149999999999998),
    ("per_object.1.recall_ADD_0.1d", 0.85),
    ("per_object.1.recall_ADDS_0.1d", 0.85),
    ("per_object.1.recall_2deg_2mm", 0.05),
    ("per_object.1.recall_5deg_5mm", 0.65),
    ("per_object.1.recall_10deg_10mm", 0.85),
    ("per_object.1.recall_MSSD_by_th.0.05d", 0.3),
    ("per_object.1.recall_MSSD_by_th.0.10d", 0.8),
    ("per_object.1.recall_MSSD_by_th.0.15d", 0.85),
    ("per_object.1.recall_MSSD_by_th.0.20d", 0.85),
    ("per_object.1.recall_MSSD_by_th.0.25d", 0.85),
    ("per_object.1.recall_MSSD_by_th.0.30d", 0.85),
    ("per_object.1.recall_MSSD_by_th.0.35d", 0.85),
    ("per_object.1.recall_MSSD_by_th.0.40d", 0.85),
    ("per_object.1.recall_MSSD_by_th.0.45d", 0.85),
    ("per_object.1.recall_MSSD_by_th.0.50d", 0.85),
    ("per_object.1.recall_MSPD_by_th.5px", 0.5),
    ("per_object.1.recall_MSPD_by_th.10px", 0.85),
    ("per_object.1.recall_MSPD_by_th.15px", 0.85),
    ("per_object.1.recall_MSPD_by_th.20px", 0.85),
    ("per_object.1.recall_MSPD_by_th.25px", 0.85),
    ("per_object.1.recall_MSPD_by_th.30px", 0.85),
    ("per_object.1.recall_MSPD_by_th.35px", 0.85),
    ("per_object.1.recall_MSPD_by_th.40px", 0.85),
    ("per_object.1.recall_MSPD_by_th.45px", 0.85),
    ("per_object.1.recall_MSPD_by_th.50px", 0.85),
    ("per_object.1.median_rot_deg", 3.4702957112695776),
    ("per_object.1.median_trans_mm", 3.7406240646562923),
    ("per_object.1.median_add_mm", 3.9760725516208377),
    ("per_object.1.median_adds_mm", 2.1538088895171277),
    ("per_object.1.median_mssd_mm", 5.734509416144032),
    ("per_object.1.median_mspd_px", 4.980107306921195),
];
const PARTS: &[(&str, f64)] = &[
    ("overall.targets", 60.0),
    ("overall.estimated", 56.0),
    ("overall.AR_MSSD", 0.7333333333333333),
    ("overall.AR_MSPD", 0.7533333333333333),
    ("overall.recall_ADD_0.1d", 0.7833333333333333),
    ("overall.recall_ADDS_0.1d", 0.7833333333333333),
    ("overall.recall_2deg_2mm", 0.1),
    ("overall.recall_5deg_5mm", 0.5),
    ("overall.recall_10deg_10mm", 0.7833333333333333),
    ("overall.recall_MSSD_by_th.0.05d", 0.31666666666666665),
    ("overall.recall_MSSD_by_th.0.10d", 0.75),
    ("overall.recall_MSSD_by_th.0.15d", 0.7833333333333333),
    ("overall.recall_MSSD_by_th.0.20d", 0.7833333333333333),
    ("overall.recall_MSSD_by_th.0.25d", 0.7833333333333333),
    ("overall.recall_MSSD_by_th.0.30d", 0.7833333333333333),
    ("overall.recall_MSSD_by_th.0.35d", 0.7833333333333333),
    ("overall.recall_MSSD_by_th.0.40d", 0.7833333333333333),
    ("overall.recall_MSSD_by_th.0.45d", 0.7833333333333333),
    ("overall.recall_MSSD_by_th.0.50d", 0.7833333333333333),
    ("overall.recall_MSPD_by_th.5px", 0.5),
    ("overall.recall_MSPD_by_th.10px", 0.7666666666666667),
    ("overall.recall_MSPD_by_th.15px", 0.7833333333333333),
    ("overall.recall_MSPD_by_th.20px", 0.7833333333333333),
    ("overall.recall_MSPD_by_th.25px", 0.7833333333333333),
    ("overall.recall_MSPD_by_th.30px", 0.7833333333333333),
    ("overall.recall_MSPD_by_th.35px", 0.7833333333333333),
    ("overall.recall_MSPD_by_th.40px", 0.7833333333333333),
    ("overall.recall_MSPD_by_th.45px", 0.7833333333333333),
    ("overall.recall_MSPD_by_th.50px", 0.7833333333333333),
    ("overall.median_rot_deg", 2.8954692667415824),
    ("overall.median_trans_mm", 3.921770979360224),
    ("overall.median_add_mm", 4.177321534351667),
    ("overall.median_adds_mm", 2.1632449150762514),
    ("overall.median_mssd_mm", 5.624424545550813),
    ("overall.median_mspd_px", 4.755624968723591),
    ("overall.n_estimates_in_csv", 61.0),
    ("overall.median_time_per_image_s", 0.8778481652874004),
    ("overall.n_images_timed", 52.0),
    ("per_object.1.targets", 20.0),
    ("per_object.1.estimated", 19.0),
    ("per_object.1.AR_MSSD", 0.765),
    ("per_object.1.AR_MSPD", 0.77),
    ("per_object.1.recall_ADD_0.1d", 0.8),
    ("per_object.1.recall_ADDS_0.1d", 0.8),
    ("per_object.1.recall_2deg_2mm", 0.05),
    ("per_object.1.recall_5deg_5mm", 0.55),
    ("per_object.1.recall_10deg_10mm", 0.8),
    ("per_object.1.recall_MSSD_by_th.0.05d", 0.45),
    ("per_object.1.recall_MSSD_by_th.0.10d", 0.8),
    ("per_object.1.recall_MSSD_by_th.0.15d", 0.8),
    ("per_object.1.recall_MSSD_by_th.0.20d", 0.8),
    ("per_object.1.recall_MSSD_by_th.0.25d", 0.8),
    ("per_object.1.recall_MSSD_by_th.0.30d", 0.8),
    ("per_object.1.recall_MSSD_by_th.0.35d", 0.8),
    ("per_object.1.recall_MSSD_by_th.0.40d", 0.8),
    ("per_object.1.recall_MSSD_by_th.0.45d", 0.8),
    ("per_object.1.recall_MSSD_by_th.0.50d", 0.8),
    ("per_object.1.recall_MSPD_by_th.5px", 0.5),
    ("per_object.1.recall_MSPD_by_th.10px", 0.8),
    ("per_object.1.recall_MSPD_by_th.15px", 0.8),
    ("per_object.1.recall_MSPD_by_th.20px", 0.8),
    ("per_object.1.recall_MSPD_by_th.25px", 0.8),
    ("per_object.1.recall_MSPD_by_th.30px", 0.8),
    ("per_object.1.recall_MSPD_by_th.35px", 0.8),
    ("per_object.1.recall_MSPD_by_th.40px", 0.8),
    ("per_object.1.recall_MSPD_by_th.45px", 0.8),
    ("per_object.1.recall_MSPD_by_th.50px", 0.8),
    ("per_object.1.median_rot_deg", 3.7733485771195734),
    ("per_object.1.median_trans_mm", 3.6277441880884034),
    ("per_object.1.median_add_mm", 4.2849102701814985),
    ("per_object.1.median_adds_mm", 2.1153453330120073),
    ("per_object.1.median_mssd_mm", 5.633693723142514),
    ("per_object.1.median_mspd_px", 4.720132966588553),
    ("per_object.2.targets", 20.0),
    ("per_object.2.estimated", 19.0),
    ("per_object.2.AR_MSSD", 0.745),
    ("per_object.2.AR_MSPD", 0.77),
    ("per_object.2.recall_ADD_0.1d", 0.8),
    ("per_object.2.recall_ADDS_0.1d", 0.8),
    ("per_object.2.recall_2deg_2mm", 0.1),
    ("per_object.2.recall_5deg_5mm", 0.45),
    ("per_object.2.recall_10deg_10mm", 0.8),
    ("per_object.2.recall_MSSD_by_th.0.05d", 0.25),
    ("per_object.2.recall_MSSD_by_th.0.10d", 0.8),
    ("per_object.2.recall_MSSD_by_th.0.15d", 0.8),
    ("per_object.2.recall_MSSD_by_th.0.20d", 0.8),
    ("per_object.2.recall_MSSD_by_th.0.25d", 0.8),
    ("per_object.2.recall_MSSD_by_th.0.30d", 0.8),
    ("per_object.2.recall_MSSD_by_th.0.35d", 0.8),
    ("per_object.2.recall_MSSD_by_th.0.40d", 0.8),
    ("per_object.2.recall_MSSD_by_th.0.45d", 0.8),
    ("per_object.2.recall_MSSD_by_th.0.50d", 0.8),
    ("per_object.2.recall_MSPD_by_th.5px", 0.5),
    ("per_object.2.recall_MSPD_by_th.10px", 0.8),
    ("per_object.2.recall_MSPD_by_th.15px", 0.8),
    ("per_object.2.recall_MSPD_by_th.20px", 0.8),
    ("per_object.2.recall_MSPD_by_th.25px", 0.8),
    ("per_object.2.recall_MSPD_by_th.30px", 0.8),
    ("per_object.2.recall_MSPD_by_th.35px", 0.8),
    ("per_object.2.recall_MSPD_by_th.40px", 0.8),
    ("per_object.2.recall_MSPD_by_th.45px", 0.8),
    ("per_object.2.recall_MSPD_by_th.50px", 0.8),
    ("per_object.2.median_rot_deg", 2.9873444043424855),
    ("per_object.2.median_trans_mm", 3.941637591445364),
    ("per_object.2.median_add_mm", 4.222355423750512),
    ("per_object.2.median_adds_mm", 2.1669414858381235),
    ("per_object.2.median_mssd_mm", 5.862858495291096),
    ("per_object.2.median_mspd_px", 4.814274856274691),
    ("per_object.3.targets", 20.0),
    ("per_object.3.estimated", 18.0),
    ("per_object.3.AR_MSSD", 0.6900000000000001),
    ("per_object.3.AR_MSPD", 0.72),
    ("per_object.3.recall_ADD_0.1d", 0.75),
    ("per_object.3.recall_ADDS_0.1d", 0.75),
    ("per_object.3.recall_2deg_2mm", 0.15),
    ("per_object.3.recall_5deg_5mm", 0.5),
    ("per_object.3.recall_10deg_10mm", 0.75),
    ("per_object.3.recall_MSSD_by_th.0.05d", 0.25),
    ("per_object.3.recall_MSSD_by_th.0.10d", 0.65),
    ("per_object.3.recall_MSSD_by_th.0.15d", 0.75),
    ("per_object.3.recall_MSSD_by_th.0.20d", 0.75),
    ("per_object.3.recall_MSSD_by_th.0.25d", 0.75),
    ("per_object.3.recall_MSSD_by_th.0.30d", 0.75),
    ("per_object.3.recall_MSSD_by_th.0.35d", 0.75),
    ("per_object.3.recall_MSSD_by_th.0.40d", 0.75),
    ("per_object.3.recall_MSSD_by_th.0.45d", 0.75),
    ("per_object.3.recall_MSSD_by_th.0.50d", 0.75),
    ("per_object.3.recall_MSPD_by_th.5px", 0.5),
    ("per_object.3.recall_MSPD_by_th.10px", 0.7),
    ("per_object.3.recall_MSPD_by_th.15px", 0.75),
    ("per_object.3.recall_MSPD_by_th.20px", 0.75),
    ("per_object.3.recall_MSPD_by_th.25px", 0.75),
    ("per_object.3.recall_MSPD_by_th.30px", 0.75),
    ("per_object.3.recall_MSPD_by_th.35px", 0.75),
    ("per_object.3.recall_MSPD_by_th.40px", 0.75),
    ("per_object.3.recall_MSPD_by_th.45px", 0.75),
    ("per_object.3.recall_MSPD_by_th.50px", 0.75),
    ("per_object.3.median_rot_deg", 2.2931108088341725),
    ("per_object.3.median_trans_mm", 3.8531189471385736),
    ("per_object.3.median_add_mm", 4.098471580776794),
    ("per_object.3.median_adds_mm", 2.29552491131934),
    ("per_object.3.median_mssd_mm", 5.508228611471038),
    ("per_object.3.median_mspd_px", 4.755624968723591),
];
const PARTS_SYM: &[(&str, f64)] = &[
    ("overall.targets", 60.0),
    ("overall.estimated", 54.0),
    ("overall.AR_MSSD", 0.7683333333333333),
    ("overall.AR_MSPD", 0.7866666666666666),
    ("overall.recall_ADD_0.1d", 0.8166666666666667),
    ("overall.recall_ADDS_0.1d", 0.8166666666666667),
    ("overall.recall_2deg_2mm", 0.11666666666666667),
    ("overall.recall_5deg_5mm", 0.55),
    ("overall.recall_10deg_10mm", 0.8166666666666667),
    ("overall.recall_MSSD_by_th.0.05d", 0.35),
    ("overall.recall_MSSD_by_th.0.10d", 0.8),
    ("overall.recall_MSSD_by_th.0.15d", 0.8166666666666667),
    ("overall.recall_MSSD_by_th.0.20d", 0.8166666666666667),
    ("overall.recall_MSSD_by_th.0.25d", 0.8166666666666667),
    ("overall.recall_MSSD_by_th.0.30d", 0.8166666666666667),
    ("overall.recall_MSSD_by_th.0.35d", 0.8166666666666667),
    ("overall.recall_MSSD_by_th.0.40d", 0.8166666666666667),
    ("overall.recall_MSSD_by_th.0.45d", 0.8166666666666667),
    ("overall.recall_MSSD_by_th.0.50d", 0.8166666666666667),
    ("overall.recall_MSPD_by_th.5px", 0.5166666666666667),
    ("overall.recall_MSPD_by_th.10px", 0.8166666666666667),
    ("overall.recall_MSPD_by_th.15px", 0.8166666666666667),
    ("overall.recall_MSPD_by_th.20px", 0.8166666666666667),
    ("overall.recall_MSPD_by_th.25px", 0.8166666666666667),
    ("overall.recall_MSPD_by_th.30px", 0.8166666666666667),
    ("overall.recall_MSPD_by_th.35px", 0.8166666666666667),
    ("overall.recall_MSPD_by_th.40px", 0.8166666666666667),
    ("overall.recall_MSPD_by_th.45px", 0.8166666666666667),
    ("overall.recall_MSPD_by_th.50px", 0.8166666666666667),
    ("overall.median_rot_deg", 3.1555200861092354),
    ("overall.median_trans_mm", 2.965307339203725),
    ("overall.median_add_mm", 3.3943355977220326),
    ("overall.median_adds_mm", 1.9456038778895928),
    ("overall.median_mssd_mm", 4.630196502039453),
    ("overall.median_mspd_px", 4.7560797385989435),
    ("overall.n_estimates_in_csv", 59.0),
    ("overall.median_time_per_image_s", 1.1777013004964947),
    ("overall.n_images_timed", 46.0),
    ("per_object.1.targets", 20.0),
    ("per_object.1.estimated", 20.0),
    ("per_object.1.AR_MSSD", 0.8600000000000001),
    ("per_object.1.AR_MSPD", 0.8700000000000001),
    ("per_object.1.recall_ADD_0.1d", 0.9),
    ("per_object.1.recall_ADDS_0.1d", 0.9),
    ("per_object.1.recall_2deg_2mm", 0.05),
    ("per_object.1.recall_5deg_5mm", 0.55),
    ("per_object.1.recall_10deg_10mm", 0.9),
    ("per_object.1.recall_MSSD_by_th.0.05d", 0.5),
    ("per_object.1.recall_MSSD_by_th.0.10d", 0.9),
    ("per_object.1.recall_MSSD_by_th.0.15d", 0.9),
    ("per_object.1.recall_MSSD_by_th.0.20d", 0.9),
    ("per_object.1.recall_MSSD_by_th.0.25d", 0.9),
    ("per_object.1.recall_MSSD_by_th.0.30d", 0.9),
    ("per_object.1.recall_MSSD_by_th.0.35d", 0.9),
    ("per_object.1.recall_MSSD_by_th.0.40d", 0.9),
    ("per_object.1.recall_MSSD_by_th.0.45d", 0.9),
    ("per_object.1.recall_MSSD_by_th.0.50d", 0.9),
    ("per_object.1.recall_MSPD_by_th.5px", 0.6),
    ("per_object.1.recall_MSPD_by_th.10px", 0.9),
    ("per_object.1.recall_MSPD_by_th.15px", 0.9),
    ("per_object.1.recall_MSPD_by_th.20px", 0.9),
    ("per_object.1.recall_MSPD_by_th.25px", 0.9),
    ("per_object.1.recall_MSPD_by_th.30px", 0.9),
    ("per_object.1.recall_MSPD_by_th.35px", 0.9),
    ("per_object.1.recall_MSPD_by_th.40px", 0.9),
    ("per_object.1.recall_MSPD_by_th.45px", 0.9),
    ("per_object.1.recall_MSPD_by_th.50px", 0.9),
    ("per_object.1.median_rot_deg", 4.181811483074647),
    ("per_object.1.median_trans_mm", 1.8054114806205916),
    ("per_object.1.median_add_mm", 2.7676564842196125),
    ("per_object.1.median_adds_mm", 1.7716973838957153),
    ("per_object.1.median_mssd_mm", 5.089379160790665),
    ("per_object.1.median_mspd_px", 4.761524269323278),
    ("per_object.2.targets", 20.0),
    ("per_object.2.estimated", 18.0),
    ("per_object.2.AR_MSSD", 0.75),
    ("per_object.2.AR_MSPD", 0.765),
    ("per_object.2.recall_ADD_0.1d", 0.8),
    ("per_object.2.recall_ADDS_0.1d", 0.8),
    ("per_object.2.recall_2deg_2mm", 0.1),
    ("per_object.2.recall_5deg_5mm", 0.55),
    ("per_object.2.recall_10deg_10mm", 0.8),
    ("per_object.2.recall_MSSD_by_th.0.05d", 0.3),
    ("per_object.2.recall_MSSD_by_th.0.10d", 0.8),
    ("per_object.2.recall_MSSD_by_th.0.15d", 0.8),
    ("per_object.2.recall_MSSD_by_th.0.20d", 0.8),
    ("per_object.2.recall_MSSD_by_th.0.25d", 0.8),
    ("per_object.2.recall_MSSD_by_th.0.30d", 0.8),
    ("per_object.2.recall_MSSD_by_th.0.35d", 0.8),
    ("per_object.2.recall_MSSD_by_th.0.40d", 0.8),
    ("per_object.2.recall_MSSD_by_th.0.45d", 0.8),
    ("per_object.2.recall_MSSD_by_th.0.50d", 0.8),
    ("per_object.2.recall_MSPD_by_th.5px", 0.45),
    ("per_object.2.recall_MSPD_by_th.10px", 0.8),
    ("per_object.2.recall_MSPD_by_th.15px", 0.8),
    ("per_object.2.recall_MSPD_by_th.20px", 0.8),
    ("per_object.2.recall_MSPD_by_th.25px", 0.8),
    ("per_object.2.recall_MSPD_by_th.30px", 0.8),
    ("per_object.2.recall_MSPD_by_th.35px", 0.8),
    ("per_object.2.recall_MSPD_by_th.40px", 0.8),
    ("per_object.2.recall_MSPD_by_th.45px", 0.8),
    ("per_object.2.recall_MSPD_by_th.50px", 0.8),
    ("per_object.2.median_rot_deg", 3.003280003074355),
    ("per_object.2.median_trans_mm", 3.645826660365721),
    ("per_object.2.median_add_mm", 3.7916987633807633),
    ("per_object.2.median_adds_mm", 2.212408733361057),
    ("per_object.2.median_mssd_mm", 4.858285850915331),
    ("per_object.2.median_mspd_px", 5.125749883587348),
    ("per_object.3.targets", 20.0),
    ("per_object.3.estimated", 16.0),
    ("per_object.3.AR_MSSD", 0.6950000000000001),
    ("per_object.3.AR_MSPD", 0.725),
    ("per_object.3.recall_ADD_0.1d", 0.75),
    ("per_object.3.recall_ADDS_0.1d", 0.75),
    ("per_object.3.recall_2deg_2mm", 0.2),
    ("per_object.3.recall_5deg_5mm", 0.55),
    ("per_object.3.recall_10deg_10mm", 0.75),
    ("per_object.3.recall_MSSD_by_th.0.05d", 0.25),
    ("per_object.3.recall_MSSD_by_th.0.10d", 0.7),
    ("per_object.3.recall_MSSD_by_th.0.15d", 0.75),
    ("per_object.3.recall_MSSD_by_th.0.20d", 0.75),
    ("per_object.3.recall_MSSD_by_th.0.25d", 0.75),
    ("per_object.3.recall_MSSD_by_th.0.30d", 0.75),
    ("per_object.3.recall_MSSD_by_th.0.35d", 0.75),
    ("per_object.3.recall_MSSD_by_th.0.40d", 0.75),
    ("per_object.3.recall_MSSD_by_th.0.45d", 0.75),
    ("per_object.3.recall_MSSD_by_th.0.50d", 0.75),
    ("per_object.3.recall_MSPD_by_th.5px", 0.5),
    ("per_object.3.recall_MSPD_by_th.10px", 0.75),
    ("per_object.3.recall_MSPD_by_th.15px", 0.75),
    ("per_object.3.recall_MSPD_by_th.20px", 0.75),
    ("per_object.3.recall_MSPD_by_th.25px", 0.75),
    ("per_object.3.recall_MSPD_by_th.30px", 0.75),
    ("per_object.3.recall_MSPD_by_th.35px", 0.75),
    ("per_object.3.recall_MSPD_by_th.40px", 0.75),
    ("per_object.3.recall_MSPD_by_th.45px", 0.75),
    ("per_object.3.recall_MSPD_by_th.50px", 0.75),
    ("per_object.3.median_rot_deg", 2.0155813501395423),
    ("per_object.3.median_trans_mm", 3.7076051788632656),
    ("per_object.3.median_add_mm", 3.882632801292763),
    ("per_object.3.median_adds_mm", 2.2604970764422836),
    ("per_object.3.median_mssd_mm", 4.372592963489265),
    ("per_object.3.median_mspd_px", 3.440581467854268),
];
const BIN: &[(&str, f64)] = &[
    ("overall.targets", 82.0),
    ("overall.estimated", 77.0),
    ("overall.AR_MSSD", 0.6621951219512194),
    ("overall.AR_MSPD", 0.6939024390243902),
    ("overall.recall_ADD_0.1d", 0.7073170731707317),
    ("overall.recall_ADDS_0.1d", 0.7073170731707317),
    ("overall.recall_2deg_2mm", 0.036585365853658534),
    ("overall.recall_5deg_5mm", 0.5121951219512195),
    ("overall.recall_10deg_10mm", 0.7073170731707317),
    ("overall.recall_MSSD_by_th.0.05d", 0.2926829268292683),
    ("overall.recall_MSSD_by_th.0.10d", 0.6707317073170732),
    ("overall.recall_MSSD_by_th.0.15d", 0.7073170731707317),
    ("overall.recall_MSSD_by_th.0.20d", 0.7073170731707317),
    ("overall.recall_MSSD_by_th.0.25d", 0.7073170731707317),
    ("overall.recall_MSSD_by_th.0.30d", 0.7073170731707317),
    ("overall.recall_MSSD_by_th.0.35d", 0.7073170731707317),
    ("overall.recall_MSSD_by_th.0.40d", 0.7073170731707317),
    ("overall.recall_MSSD_by_th.0.45d", 0.7073170731707317),
    ("overall.recall_MSSD_by_th.0.50d", 0.7073170731707317),
    ("overall.recall_MSPD_by_th.5px", 0.5121951219512195),
    ("overall.recall_MSPD_by_th.10px", 0.6951219512195121),
    ("overall.recall_MSPD_by_th.15px", 0.7073170731707317),
    ("overall.recall_MSPD_by_th.20px", 0.7073170731707317),
    ("overall.recall_MSPD_by_th.25px", 0.7073170731707317),
    ("overall.recall_MSPD_by_th.30px", 0.7073170731707317),
    ("overall.recall_MSPD_by_th.35px", 0.7073170731707317),
    ("overall.recall_MSPD_by_th.40px", 0.7317073170731707),
    ("overall.recall_MSPD_by_th.45px", 0.7317073170731707),
    ("overall.recall_MSPD_by_th.50px", 0.7317073170731707),
    ("overall.median_rot_deg", 4.475336694157829),
    ("overall.median_trans_mm", 4.049846364328329),
    ("overall.median_add_mm", 4.34271606311466),
    ("overall.median_adds_mm", 2.5156154974284934),
    ("overall.median_mssd_mm", 5.597730460623251),
    ("overall.median_mspd_px", 5.250859311708351),
    ("overall.n_estimates_in_csv", 82.0),
    ("overall.median_time_per_image_s", 1.3619785625977259),
    ("overall.n_images_timed", 8.0),
    ("per_object.1.targets", 31.0),
    ("per_object.1.estimated", 30.0),
    ("per_object.1.AR_MSSD", 0.6774193548387097),
    ("per_object.1.AR_MSPD", 0.6741935483870968),
    ("per_object.1.recall_ADD_0.1d", 0.7096774193548387),
    ("per_object.1.recall_ADDS_0.1d", 0.7096774193548387),
    ("per_object.1.recall_2deg_2mm", 0.06451612903225806),
    ("per_object.1.recall_5deg_5mm", 0.5161290322580645),
    ("per_object.1.recall_10deg_10mm", 0.7096774193548387),
    ("per_object.1.recall_MSSD_by_th.0.05d", 0.41935483870967744),
    ("per_object.1.recall_MSSD_by_th.0.10d", 0.6774193548387096),
    ("per_object.1.recall_MSSD_by_th.0.15d", 0.7096774193548387),
    ("per_object.1.recall_MSSD_by_th.0.20d", 0.7096774193548387),
    ("per_object.1.recall_MSSD_by_th.0.25d", 0.7096774193548387),
    ("per_object.1.recall_MSSD_by_th.0.30d", 0.7096774193548387),
    ("per_object.1.recall_MSSD_by_th.0.35d", 0.7096774193548387),
    ("per_object.1.recall_MSSD_by_th.0.40d", 0.7096774193548387),
    ("per_object.1.recall_MSSD_by_th.0.45d", 0.7096774193548387),
    ("per_object.1.recall_MSSD_by_th.0.50d", 0.7096774193548387),
    ("per_object.1.recall_MSPD_by_th.5px", 0.3870967741935484),
    ("per_object.1.recall_MSPD_by_th.10px", 0.6774193548387096),
    ("per_object.1.recall_MSPD_by_th.15px", 0.7096774193548387),
    ("per_object.1.recall_MSPD_by_th.20px", 0.7096774193548387),
    ("per_object.1.recall_MSPD_by_th.25px", 0.7096774193548387),
    ("per_object.1.recall_MSPD_by_th.30px", 0.7096774193548387),
    ("per_object.1.recall_MSPD_by_th.35px", 0.7096774193548387),
    ("per_object.1.recall_MSPD_by_th.40px", 0.7096774193548387),
    ("per_object.1.recall_MSPD_by_th.45px", 0.7096774193548387),
    ("per_object.1.recall_MSPD_by_th.50px", 0.7096774193548387),
    ("per_object.1.median_rot_deg", 5.052661009162243),
    ("per_object.1.median_trans_mm", 3.800809995229705),
    ("per_object.1.median_add_mm", 4.1007142549366655),
    ("per_object.1.median_adds_mm", 2.414123416604439),
    ("per_object.1.median_mssd_mm", 5.756430567534094),
    ("per_object.1.median_mspd_px", 6.2627730202712595),
    ("per_object.2.targets", 23.0),
    ("per_object.2.estimated", 21.0),
    ("per_object.2.AR_MSSD", 0.7652173913043478),
    ("per_object.2.AR_MSPD", 0.8043478260869567),
    ("per_object.2.recall_ADD_0.1d", 0.8260869565217391),
    ("per_object.2.recall_ADDS_0.1d", 0.8260869565217391),
    ("per_object.2.recall_2deg_2mm", 0.0),
    ("per_object.2.recall_5deg_5mm", 0.5652173913043478),
    ("per_object.2.recall_10deg_10mm", 0.8260869565217391),
    ("per_object.2.recall_MSSD_by_th.0.05d", 0.2608695652173913),
    ("per_object.2.recall_MSSD_by_th.0.10d", 0.782608695652174),
    ("per_object.2.recall_MSSD_by_th.0.15d", 0.8260869565217391),
    ("per_object.2.recall_MSSD_by_th.0.20d", 0.8260869565217391),
    ("per_object.2.recall_MSSD_by_th.0.25d", 0.8260869565217391),
    ("per_object.2.recall_MSSD_by_th.0.30d", 0.8260869565217391),
    ("per_object.2.recall_MSSD_by_th.0.35d", 0.8260869565217391),
    ("per_object.2.recall_MSSD_by_th.0.40d", 0.8260869565217391),
    ("per_object.2.recall_MSSD_by_th.0.45d", 0.8260869565217391),
    ("per_object.2.recall_MSSD_by_th.0.50d", 0.8260869565217391),
    ("per_object.2.recall_MSPD_by_th.5px", 0.6086956521739131),
    ("per_object.2.recall_MSPD_by_th.10px", 0.8260869565217391),
    ("per_object.2.recall_MSPD_by_th.15px", 0.8260869565217391),
    ("per_object.2.recall_MSPD_by_th.20px", 0.8260869565217391),
    ("per_object.2.recall_MSPD_by_th.25px", 0.8260869565217391),
    ("per_object.2.recall_MSPD_by_th.30px", 0.8260869565217391),
    ("per_object.2.recall_MSPD_by_th.35px", 0.8260869565217391),
    ("per_object.2.recall_MSPD_by_th.40px", 0.8260869565217391),
    ("per_object.2.recall_MSPD_by_th.45px", 0.8260869565217391),
    ("per_object.2.recall_MSPD_by_th.50px", 0.8260869565217391),
    ("per_object.2.median_rot_deg", 3.2248170529606925),
    ("per_object.2.median_trans_mm", 3.536502956658412),
    ("per_object.2.median_add_mm", 4.131839030989963),
    ("per_object.2.median_adds_mm", 2.0860303837599905),
    ("per_object.2.median_mssd_mm", 5.39747810947717),
    ("per_object.2.median_mspd_px", 3.5442100282072433),
    ("per_object.3.targets", 28.0),
    ("per_object.3.estimated", 26.0),
    ("per_object.3.AR_MSSD", 0.5607142857142856),
    ("per_object.3.AR_MSPD", 0.625),
    ("per_object.3.recall_ADD_0.1d", 0.6071428571428571),
    ("per_object.3.recall_ADDS_0.1d", 0.6071428571428571),
    ("per_object.3.recall_2deg_2mm", 0.03571428571428571),
    ("per_object.3.recall_5deg_5mm", 0.4642857142857143),
    ("per_object.3.recall_10deg_10mm", 0.6071428571428571),
    ("per_object.3.recall_MSSD_by_th.0.05d", 0.17857142857142858),
    ("per_object.3.recall_MSSD_by_th.0.10d", 0.5714285714285714),
    ("per_object.3.recall_MSSD_by_th.0.15d", 0.6071428571428571),
    ("per_object.3.recall_MSSD_by_th.0.20d", 0.6071428571428571),
    ("per_object.3.recall_MSSD_by_th.0.25d", 0.6071428571428571),
    ("per_object.3.recall_MSSD_by_th.0.30d", 0.6071428571428571),
    ("per_object.3.recall_MSSD_by_th.0.35d", 0.6071428571428571),
    ("per_object.3.recall_MSSD_by_th.0.40d", 0.6071428571428571),
    ("per_object.3.recall_MSSD_by_th.0.45d", 0.6071428571428571),
    ("per_object.3.recall_MSSD_by_th.0.50d", 0.6071428571428571),
    ("per_object.3.recall_MSPD_by_th.5px", 0.5714285714285714),
    ("per_object.3.recall_MSPD_by_th.10px", 0.6071428571428571),
    ("per_object.3.recall_MSPD_by_th.15px", 0.6071428571428571),
    ("per_object.3.recall_MSPD_by_th.20px", 0.6071428571428571),
    ("per_object.3.recall_MSPD_by_th.25px", 0.6071428571428571),
    ("per_object.3.recall_MSPD_by_th.30px", 0.6071428571428571),
    ("per_object.3.recall_MSPD_by_th.35px", 0.6071428571428571),
    ("per_object.3.recall_MSPD_by_th.40px", 0.6785714285714286),
    ("per_object.3.recall_MSPD_by_th.45px", 0.6785714285714286),
    ("per_object.3.recall_MSPD_by_th.50px", 0.6785714285714286),
    ("per_object.3.median_rot_deg", 33.540232889324926),
    ("per_object.3.median_trans_mm", 28.972866120712084),
    ("per_object.3.median_add_mm", 28.155389187639095),
    ("per_object.3.median_adds_mm", 12.647640263826368),
    ("per_object.3.median_mssd_mm", 41.67704678768455),
    ("per_object.3.median_mspd_px", 30.733005241869886),
];
const PARTS_VERTICES: &[(&str, f64)] = &[
    ("overall.targets", 60.0),
    ("overall.estimated", 56.0),
    ("overall.AR_MSSD", 0.7333333333333333),
    ("overall.AR_MSPD", 0.7533333333333333),
    ("overall.recall_ADD_0.1d", 0.7833333333333333),
    ("overall.recall_ADDS_0.1d", 0.7833333333333333),
    ("overall.recall_2deg_2mm", 0.1),
    ("overall.recall_5deg_5mm", 0.5),
    ("overall.recall_10deg_10mm", 0.7833333333333333),
    ("overall.recall_MSSD_by_th.0.05d", 0.31666666666666665),
    ("overall.recall_MSSD_by_th.0.10d", 0.75),
    ("overall.recall_MSSD_by_th.0.15d", 0.7833333333333333),
    ("overall.recall_MSSD_by_th.0.20d", 0.7833333333333333),
    ("overall.recall_MSSD_by_th.0.25d", 0.7833333333333333),
    ("overall.recall_MSSD_by_th.0.30d", 0.7833333333333333),
    ("overall.recall_MSSD_by_th.0.35d", 0.7833333333333333),
    ("overall.recall_MSSD_by_th.0.40d", 0.7833333333333333),
    ("overall.recall_MSSD_by_th.0.45d", 0.7833333333333333),
    ("overall.recall_MSSD_by_th.0.50d", 0.7833333333333333),
    ("overall.recall_MSPD_by_th.5px", 0.5),
    ("overall.recall_MSPD_by_th.10px", 0.7666666666666667),
    ("overall.recall_MSPD_by_th.15px", 0.7833333333333333),
    ("overall.recall_MSPD_by_th.20px", 0.7833333333333333),
    ("overall.recall_MSPD_by_th.25px", 0.7833333333333333),
    ("overall.recall_MSPD_by_th.30px", 0.7833333333333333),
    ("overall.recall_MSPD_by_th.35px", 0.7833333333333333),
    ("overall.recall_MSPD_by_th.40px", 0.7833333333333333),
    ("overall.recall_MSPD_by_th.45px", 0.7833333333333333),
    ("overall.recall_MSPD_by_th.50px", 0.7833333333333333),
    ("overall.median_rot_deg", 2.8954692667415824),
    ("overall.median_trans_mm", 3.921770979360224),
    ("overall.median_add_mm", 4.223241632595055),
    ("overall.median_adds_mm", 2.4777228977571237),
    ("overall.median_mssd_mm", 5.645945894858812),
    ("overall.median_mspd_px", 4.760885147491292),
    ("overall.n_estimates_in_csv", 61.0),
    ("overall.median_time_per_image_s", 0.8778481652874004),
    ("overall.n_images_timed", 52.0),
    ("per_object.1.targets", 20.0),
    ("per_object.1.estimated", 19.0),
    ("per_object.1.AR_MSSD", 0.765),
    ("per_object.1.AR_MSPD", 0.77),
    ("per_object.1.recall_ADD_0.1d", 0.8),
    ("per_object.1.recall_ADDS_0.1d", 0.8),
    ("per_object.1.recall_2deg_2mm", 0.05),
    ("per_object.1.recall_5deg_5mm", 0.55),
    ("per_object.1.recall_10deg_10mm", 0.8),
    ("per_object.1.recall_MSSD_by_th.0.05d", 0.45),
    ("per_object.1.recall_MSSD_by_th.0.10d", 0.8),
    ("per_object.1.recall_MSSD_by_th.0.15d", 0.8),
    ("per_object.1.recall_MSSD_by_th.0.20d", 0.8),
    ("per_object.1.recall_MSSD_by_th.0.25d", 0.8),
    ("per_object.1.recall_MSSD_by_th.0.30d", 0.8),
    ("per_object.1.recall_MSSD_by_th.0.35d", 0.8),
    ("per_object.1.recall_MSSD_by_th.0.40d", 0.8),
    ("per_object.1.recall_MSSD_by_th.0.45d", 0.8),
    ("per_object.1.recall_MSSD_by_th.0.50d", 0.8),
    ("per_object.1.recall_MSPD_by_th.5px", 0.5),
    ("per_object.1.recall_MSPD_by_th.10px", 0.8),
    ("per_object.1.recall_MSPD_by_th.15px", 0.8),
    ("per_object.1.recall_MSPD_by_th.20px", 0.8),
    ("per_object.1.recall_MSPD_by_th.25px", 0.8),
    ("per_object.1.recall_MSPD_by_th.30px", 0.8),
    ("per_object.1.recall_MSPD_by_th.35px", 0.8),
    ("per_object.1.recall_MSPD_by_th.40px", 0.8),
    ("per_object.1.recall_MSPD_by_th.45px", 0.8),
    ("per_object.1.recall_MSPD_by_th.50px", 0.8),
    ("per_object.1.median_rot_deg", 3.7733485771195734),
    ("per_object.1.median_trans_mm", 3.6277441880884034),
    ("per_object.1.median_add_mm", 4.474149555883252),
    ("per_object.1.median_adds_mm", 2.729487812737253),
    ("per_object.1.median_mssd_mm", 5.66057581592005),
    ("per_object.1.median_mspd_px", 4.729248667432374),
    ("per_object.2.targets", 20.0),
    ("per_object.2.estimated", 19.0),
    ("per_object.2.AR_MSSD", 0.745),
    ("per_object.2.AR_MSPD", 0.77),
    ("per_object.2.recall_ADD_0.1d", 0.8),
    ("per_object.2.recall_ADDS_0.1d", 0.8),
    ("per_object.2.recall_2deg_2mm", 0.1),
    ("per_object.2.recall_5deg_5mm", 0.45),
    ("per_object.2.recall_10deg_10mm", 0.8),
    ("per_object.2.recall_MSSD_by_th.0.05d", 0.25),
    ("per_object.2.recall_MSSD_by_th.0.10d", 0.8),
    ("per_object.2.recall_MSSD_by_th.0.15d", 0.8),
    ("per_object.2.recall_MSSD_by_th.0.20d", 0.8),
    ("per_object.2.recall_MSSD_by_th.0.25d", 0.8),
    ("per_object.2.recall_MSSD_by_th.0.30d", 0.8),
    ("per_object.2.recall_MSSD_by_th.0.35d", 0.8),
    ("per_object.2.recall_MSSD_by_th.0.40d", 0.8),
    ("per_object.2.recall_MSSD_by_th.0.45d", 0.8),
    ("per_object.2.recall_MSSD_by_th.0.50d", 0.8),
    ("per_object.2.recall_MSPD_by_th.5px", 0.5),
    ("per_object.2.recall_MSPD_by_th.10px", 0.8),
    ("per_object.2.recall_MSPD_by_th.15px", 0.8),
    ("per_object.2.recall_MSPD_by_th.20px", 0.8),
    ("per_object.2.recall_MSPD_by_th.25px", 0.8),
    ("per_object.2.recall_MSPD_by_th.30px", 0.8),
    ("per_object.2.recall_MSPD_by_th.35px", 0.8),
    ("per_object.2.recall_MSPD_by_th.40px", 0.8),
    ("per_object.2.recall_MSPD_by_th.45px", 0.8),
    ("per_object.2.recall_MSPD_by_th.50px", 0.8),
    ("per_object.2.median_rot_deg", 2.9873444043424855),
    ("per_object.2.median_trans_mm", 3.941637591445364),
    ("per_object.2.median_add_mm", 4.27099965475439),
    ("per_object.2.median_adds_mm", 2.5795330842894226),
    ("per_object.2.median_mssd_mm", 5.893454299649361),
    ("per_object.2.median_mspd_px", 4.865022027780239),
    ("per_object.3.targets", 20.0),
    ("per_object.3.estimated", 18.0),
    ("per_object.3.AR_MSSD", 0.6900000000000001),
    ("per_object.3.AR_MSPD", 0.72),
    ("per_object.3.recall_ADD_0.1d", 0.75),
    ("per_object.3.recall_ADDS_0.1d", 0.75),
    ("per_object.3.recall_2deg_2mm", 0.15),
    ("per_object.3.recall_5deg_5mm", 0.5),
    ("per_object.3.recall_10deg_10mm", 0.75),
    ("per_object.3.recall_MSSD_by_th.0.05d", 0.25),
    ("per_object.3.recall_MSSD_by_th.0.10d", 0.65),
    ("per_object.3.recall_MSSD_by_th.0.15d", 0.75),
    ("per_object.3.recall_MSSD_by_th.0.20d", 0.75),
    ("per_object.3.recall_MSSD_by_th.0.25d", 0.75),
    ("per_object.3.recall_MSSD_by_th.0.30d", 0.75),
    ("per_object.3.recall_MSSD_by_th.0.35d", 0.75),
    ("per_object.3.recall_MSSD_by_th.0.40d", 0.75),
    ("per_object.3.recall_MSSD_by_th.0.45d", 0.75),
    ("per_object.3.recall_MSSD_by_th.0.50d", 0.75),
    ("per_object.3.recall_MSPD_by_th.5px", 0.5),
    ("per_object.3.recall_MSPD_by_th.10px", 0.7),
    ("per_object.3.recall_MSPD_by_th.15px", 0.75),
    ("per_object.3.recall_MSPD_by_th.20px", 0.75),
    ("per_object.3.recall_MSPD_by_th.25px", 0.75),
    ("per_object.3.recall_MSPD_by_th.30px", 0.75),
    ("per_object.3.recall_MSPD_by_th.35px", 0.75),
    ("per_object.3.recall_MSPD_by_th.40px", 0.75),
    ("per_object.3.recall_MSPD_by_th.45px", 0.75),
    ("per_object.3.recall_MSPD_by_th.50px", 0.75),
    ("per_object.3.median_rot_deg", 2.2931108088341725),
    ("per_object.3.median_trans_mm", 3.8531189471385736),
    ("per_object.3.median_add_mm", 4.150857301244685),
    ("per_object.3.median_adds_mm", 2.3232911758768893),
    ("per_object.3.median_mssd_mm", 5.519111649245273),
    ("per_object.3.median_mspd_px", 4.760885147491292),
];
/// `vsd_tau0.2` of every per-estimate row of `bop_eval.py --per-est` on relay_p11.csv (VSD on).
const RELAY_VSD_TAU02: &[f64] = &[
    0.15820584144645342,
    0.11645870469399881,
    0.09893534146974811,
    0.24009373668512995,
    0.3295675886248539,
    0.1747274681406418,
    0.12060301507537688,
    0.40152963671128106,
    0.3945814518930184,
    0.3146879756468798,
    0.17685342388228636,
    0.39818256918628664,
    0.1548158361236951,
    1.0,
    0.08108108108108109,
    0.165482657751776,
    0.22482435597189696,
    0.19668542839274547,
];
const RELAY_VSD: &[(&str, f64)] = &[
    ("overall.AR_VSD", 0.5075),
    ("overall.AR_BOP", 0.7041666666666666),
    ("per_object.1.AR_VSD", 0.5075),
    ("per_object.1.AR_BOP", 0.7041666666666666),
];
const PARTS_VSD: &[(&str, f64)] = &[
    ("overall.AR_VSD", 0.5489999999999999),
    ("overall.AR_BOP", 0.6785555555555556),
    ("per_object.1.AR_VSD", 0.5319999999999999),
    ("per_object.1.AR_BOP", 0.6890000000000001),
    ("per_object.2.AR_VSD", 0.5959999999999999),
    ("per_object.2.AR_BOP", 0.7036666666666666),
    ("per_object.3.AR_VSD", 0.519),
    ("per_object.3.AR_BOP", 0.643),
];
const BIN_VSD: &[(&str, f64)] = &[
    ("overall.AR_VSD", 0.47195121951219504),
    ("overall.AR_BOP", 0.6093495934959349),
    ("per_object.1.AR_VSD", 0.5041935483870968),
    ("per_object.1.AR_BOP", 0.6186021505376345),
    ("per_object.2.AR_VSD", 0.56),
    ("per_object.2.AR_BOP", 0.7098550724637681),
    ("per_object.3.AR_VSD", 0.3639285714285713),
    ("per_object.3.AR_BOP", 0.5165476190476189),
];
