#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Detects and calibrates a calib_synth.py folder and writes what `shared/peers/calib_eval.py`
//! scores: `OUT_camera.yaml` (ROS camera_info, plumb_bob k1 k2 p1 p2 k3) and `OUT_corners.json`.
//! `cargo run --release -p partloc-calib --example export_eval -- DIR 8x9 0.025 OUT`
use partloc_calib::*;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let (c, r) = a[2].split_once('x').unwrap();
    let board = BoardSpec::new(
        c.parse().unwrap(),
        r.parse().unwrap(),
        a[3].parse().unwrap(),
    );
    let mut files: Vec<_> = std::fs::read_dir(&a[1])
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "png" || e == "jpg"))
        .collect();
    files.sort();
    let imgs: Vec<_> = files
        .iter()
        .map(|f| partloc_io::image::read_gray(f).unwrap())
        .collect();
    let named: Vec<(String, &partloc_core::image::GrayImage)> = files
        .iter()
        .zip(&imgs)
        .map(|(f, i)| (f.file_name().unwrap().to_string_lossy().to_string(), i))
        .collect();
    let (cal, dets) = calibrate_images(
        &named,
        &board,
        &DetectOptions::default(),
        &CalibrationOptions::opencv_plumb_bob(),
    )
    .unwrap();
    let images: Vec<serde_json::Value> = named
        .iter()
        .zip(&dets)
        .map(|((n, _), d)| match d {
            Ok(d) => serde_json::json!({"file": n, "found": true,
                "corners": d.corners.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>()}),
            Err(_) => serde_json::json!({"file": n, "found": false, "corners": null}),
        })
        .collect();
    std::fs::write(
        format!("{}_corners.json", a[4]),
        serde_json::json!({"images": images}).to_string(),
    )
    .unwrap();
    partloc_io::camera_info::write_ros_camera_info(
        format!("{}_camera.yaml", a[4]),
        &cal.camera,
        "partloc",
    )
    .unwrap();
    println!(
        "views {} rms {:.4}",
        cal.report.views_used, cal.report.rms_px
    );
}
