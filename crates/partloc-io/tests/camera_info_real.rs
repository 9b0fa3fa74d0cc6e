#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Every intrinsics file of the shared data and bench folders reads back with the numbers of
//! its README table, and a written ROS file reads back unchanged.

use partloc_core::camera::DistortionModel;
use partloc_io::camera_info::{read_camera, write_ros_camera_info};
use partloc_testdata::{bench_dir, data_dir};

#[test]
fn reads_every_reference_file_of_the_calibration_sets() {
    let Some(d) = data_dir() else { return };
    let c = d.join("calib");
    // (file, fx, cy, k1, model) from data/README.md section 1.
    let cases = [
        (
            "astra_rgb_8x9_ros_a/ost.yaml",
            513.916180,
            240.628363,
            0.071388,
        ),
        (
            "d435_rgb_8x9_ros_a/ost.yaml",
            612.887735,
            236.058156,
            0.097671,
        ),
        (
            "d435_rgb_6x9_ros/ost.yaml",
            604.112077,
            245.996710,
            0.099885,
        ),
        (
            "astra_rgb_8x9_opencv/reference_opencv.yaml",
            513.316319,
            243.701215,
            0.065016,
        ),
        (
            "d435_rgb_8x9_opencv/reference_opencv.yaml",
            613.839590,
            241.215234,
            0.011311,
        ),
    ];
    for (f, fx, cy, k1) in cases {
        let cam = read_camera(c.join(f)).unwrap();
        assert_eq!((cam.width, cam.height), (640, 480), "{f}");
        assert!((cam.fx - fx).abs() < 1e-5, "{f}: fx {}", cam.fx);
        assert!((cam.cy - cy).abs() < 1e-5, "{f}: cy {}", cam.cy);
        assert!((cam.distortion[0] - k1).abs() < 1e-5, "{f}: k1");
        assert_eq!(cam.model, DistortionModel::PlumbBob);
        assert_eq!(cam.distortion.len(), 5);
    }
    let o3d =
        read_camera(c.join("other_reference_intrinsics/d435_rgb_driver_open3d.json")).unwrap();
    assert!((o3d.fx - 616.5322265625).abs() < 1e-9 && (o3d.cy - 233.87391662597656).abs() < 1e-9);
    let ir = read_camera(c.join("other_reference_intrinsics/astra_ir_earlier_ost.yaml")).unwrap();
    assert!((ir.fx - 574.7191865792379).abs() < 1e-9);
}

#[test]
fn reads_the_synthetic_truth_in_both_layouts_and_round_trips_ros_yaml() {
    let Some(b) = bench_dir() else { return };
    let s = b.join("calib_synth_v1");
    let yaml = read_camera(s.join("camera_info.yaml")).unwrap();
    let json = read_camera(s.join("ground_truth.json")).unwrap();
    assert!((yaml.fx - 630.502008).abs() < 1e-9);
    assert!((json.fx - yaml.fx).abs() < 1e-9 && (json.cy - yaml.cy).abs() < 1e-9);
    assert_eq!(json.distortion, yaml.distortion);
    let out = std::env::temp_dir().join(format!("partloc_camera_info_{}.yaml", std::process::id()));
    write_ros_camera_info(&out, &yaml, "synthetic").unwrap();
    let back = read_camera(&out).unwrap();
    std::fs::remove_file(&out).ok();
    assert!((back.fx - yaml.fx).abs() < 1e-8 && (back.cx - yaml.cx).abs() < 1e-8);
    assert_eq!(back.model, yaml.model);
}

#[test]
fn errors_name_the_file() {
    let p = std::env::temp_dir().join(format!("partloc_bad_camera_{}.yaml", std::process::id()));
    std::fs::write(&p, "image_width: 640\nimage_height: 480\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [1, 2]\n").unwrap();
    let e = read_camera(&p).unwrap_err().to_string();
    std::fs::remove_file(&p).ok();
    assert!(
        e.contains("partloc_bad_camera") && e.contains("camera_matrix"),
        "{e}"
    );
    let missing = read_camera("/nonexistent/camera.yaml")
        .unwrap_err()
        .to_string();
    assert!(missing.contains("/nonexistent/camera.yaml"), "{missing}");
}
