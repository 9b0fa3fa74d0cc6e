#![allow(clippy::unwrap_used, clippy::expect_used)]
//! calib_synth_v1: 25 rendered 8x9 views with exact corners and camera (ground_truth.json).
//!
//! Targets (issue): median corner error <= 0.03 px (OpenCV with the ROS subpixel window: 0.034
//! px), fx, fy within 0.05 % and cx, cy within 0.3 px of the truth.

mod common;

use nalgebra::Point2;
use partloc_calib::{BoardSpec, CalibrationOptions, DetectOptions, View, calibrate, detect_all};

#[test]
fn corners_and_intrinsics_match_the_synthetic_truth() {
    let Some(bench) = common::bench_dir() else {
        return;
    };
    let dir = bench.join("calib_synth_v1");
    let gt: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("ground_truth.json")).unwrap())
            .unwrap();
    let board = BoardSpec::new(8, 9, gt["board"]["square_m"].as_f64().unwrap());
    let mut names = Vec::new();
    let mut images = Vec::new();
    let mut truth: Vec<Vec<Point2<f64>>> = Vec::new();
    for im in gt["images"].as_array().unwrap() {
        let f = im["file"].as_str().unwrap();
        names.push(f.to_string());
        images.push(partloc_io::image::read_gray(dir.join(f)).unwrap());
        truth.push(
            im["corners_px"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| Point2::new(p[0].as_f64().unwrap(), p[1].as_f64().unwrap()))
                .collect(),
        );
    }
    let dets = detect_all(
        &images.iter().collect::<Vec<_>>(),
        &board,
        &DetectOptions::default(),
    );
    let mut errors = Vec::new();
    let mut views = Vec::new();
    for ((name, det), t) in names.iter().zip(&dets).zip(&truth) {
        let d = det.as_ref().unwrap_or_else(|e| panic!("{name}: {e}"));
        // Same order as the truth (origin fixed by the dark square at corner 0): no reversal.
        let e: Vec<f64> = d
            .corners
            .iter()
            .zip(t)
            .map(|(a, b)| (a - b).norm())
            .collect();
        assert!(
            e.iter().all(|&x| x < 0.5),
            "{name}: corner order or detection wrong"
        );
        errors.extend(e);
        views.push(View::from_detection(name.clone(), &board, d));
    }
    errors.sort_by(f64::total_cmp);
    let median = errors[errors.len() / 2];
    let p95 = errors[errors.len() * 95 / 100];
    eprintln!(
        "corner error median {median:.4} px, p95 {p95:.4} px over {} corners",
        errors.len()
    );
    assert!(median <= 0.03, "median corner error {median}");

    let k = &gt["K"];
    let (fx, fy) = (k[0][0].as_f64().unwrap(), k[1][1].as_f64().unwrap());
    let (cx, cy) = (k[0][2].as_f64().unwrap(), k[1][2].as_f64().unwrap());
    // The truth has k3 = 0.1: calibrate with all five coefficients (OpenCV default).
    let cal = calibrate(&views, 640, 480, &CalibrationOptions::opencv_plumb_bob()).unwrap();
    let c = &cal.camera;
    eprintln!(
        "fx {:+.4}% fy {:+.4}% cx {:+.3} px cy {:+.3} px, RMS {:.4} px",
        100.0 * (c.fx - fx) / fx,
        100.0 * (c.fy - fy) / fy,
        c.cx - cx,
        c.cy - cy,
        cal.report.rms_px
    );
    assert!(((c.fx - fx) / fx).abs() < 5e-4);
    assert!(((c.fy - fy) / fy).abs() < 5e-4);
    assert!((c.cx - cx).abs() < 0.3);
    assert!((c.cy - cy).abs() < 0.3);
    assert_eq!(cal.report.views_used, 25);
    assert!(cal.report.fold_warning.is_none());
    // The reported uncertainty is honest: the errors are within 3 sigma.
    let sd = |n: &str| {
        cal.report
            .parameters
            .iter()
            .find(|p| p.name == n)
            .unwrap()
            .std
            .unwrap()
    };
    assert!((c.fx - fx).abs() < 3.0 * sd("fx") && (c.cy - cy).abs() < 3.0 * sd("cy"));
}
