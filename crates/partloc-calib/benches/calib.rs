#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Timing of detection (one 640x480 image, single thread) and of a whole calibration.
//!
//! `cargo bench -p partloc-calib` (release profile). Targets: detection < 10 ms median per
//! image, a 40-image calibration (plumb_bob) < 2 s. Uses shared/bench/calib_synth_v1 and
//! shared/data/calib/astra_rgb_8x9_ros_a (PARTLOC_BENCH / PARTLOC_DATA); skips when absent.

use partloc_calib::{BoardSpec, CalibrationOptions, DetectOptions, View, calibrate, detect_board};
use std::path::{Path, PathBuf};
use std::time::Instant;

fn dir(var: &str, default: &str) -> Option<PathBuf> {
    let p = std::env::var_os(var)
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join(default));
    p.is_dir().then_some(p)
}

fn images(d: &Path) -> Vec<(String, partloc_core::image::GrayImage)> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "png" || e == "jpg"))
        .collect();
    files.sort();
    files
        .iter()
        .map(|f| {
            (
                f.file_name().unwrap().to_string_lossy().to_string(),
                partloc_io::image::read_gray(f).unwrap(),
            )
        })
        .collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn detection_times(
    label: &str,
    imgs: &[(String, partloc_core::image::GrayImage)],
    board: &BoardSpec,
) {
    let opts = DetectOptions::default();
    let mut times = Vec::new();
    let mut found = 0;
    for (_, img) in imgs {
        let mut best = f64::INFINITY;
        for _ in 0..5 {
            let t = Instant::now();
            let r = detect_board(img, board, &opts);
            best = best.min(t.elapsed().as_secs_f64());
            std::hint::black_box(&r);
        }
        if detect_board(img, board, &opts).is_ok() {
            found += 1;
        }
        times.push(best * 1e3);
    }
    let max = times.iter().copied().fold(0.0, f64::max);
    println!(
        "detect {label}: {found}/{} found, median {:.2} ms, max {:.2} ms per 640x480 image (best of 5 runs each)",
        imgs.len(),
        median(times),
        max
    );
}

fn main() {
    if let Some(b) = dir("PARTLOC_BENCH", "../../../shared/bench") {
        let imgs = images(&b.join("calib_synth_v1"));
        detection_times("calib_synth_v1", &imgs, &BoardSpec::new(8, 9, 0.025));
    } else {
        println!("skipping synthetic set: PARTLOC_BENCH not found");
    }
    let Some(d) = dir("PARTLOC_DATA", "../../../shared/data") else {
        println!("skipping real set: PARTLOC_DATA not found");
        return;
    };
    let imgs = images(&d.join("calib/astra_rgb_8x9_ros_a/images"));
    let board = BoardSpec::new(8, 9, 0.01);
    detection_times("astra_rgb_8x9_ros_a", &imgs, &board);
    let views: Vec<View> = imgs
        .iter()
        .take(40)
        .filter_map(|(n, i)| {
            detect_board(i, &board, &DetectOptions::default())
                .ok()
                .map(|d| View::from_detection(n, &board, &d))
        })
        .collect();
    for (label, opts) in [
        ("plumb_bob k3=0", CalibrationOptions::ros_plumb_bob()),
        ("plumb_bob k3 free", CalibrationOptions::opencv_plumb_bob()),
        (
            "rational_polynomial",
            CalibrationOptions::rational_polynomial(),
        ),
    ] {
        let mut times = Vec::new();
        let mut rms = 0.0;
        for _ in 0..5 {
            let t = Instant::now();
            let cal = calibrate(&views, 640, 480, &opts).unwrap();
            times.push(t.elapsed().as_secs_f64() * 1e3);
            rms = cal.report.rms_px;
        }
        println!(
            "calibrate {label}: {} views, median {:.1} ms (RMS {rms:.4} px)",
            views.len(),
            median(times)
        );
    }
}
