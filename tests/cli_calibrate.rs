//! `partloc calibrate intrinsics` and `partloc calibrate handeye` end to end: a real ROS
//! calibration set against its reference, the shared hand-eye benchmark against its ground
//! truth, noise-free target poses, and clear refusals of bad input and degenerate motion.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::partloc;
use nalgebra::{UnitQuaternion, Vector3};
use partloc_core::Isometry3;
use partloc_io::robot_poses::{PoseFormat, RobotPose, robot_poses_csv};
use partloc_testdata::{bench_dir, data_dir};
use std::path::{Path, PathBuf};
use std::process::Output;

/// A fresh empty folder under the system temp dir (removed by the test when it passes).
fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("partloc_cli_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn text(out: &Output) -> String {
    format!(
        "stdout:\n{}\nstderr:\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

fn failure_message(out: &Output) -> String {
    assert!(!out.status.success(), "expected a failure\n{}", text(out));
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn intrinsics_of_a_ros_set_match_its_reference() {
    let Some(data) = data_dir() else { return };
    let set = data.join("calib/astra_rgb_8x9_ros_a");
    let tmp = temp_dir("intrinsics_astra");
    let yaml = tmp.join("camera.yaml");
    let json = tmp.join("report.json");
    let pics = tmp.join("pictures");
    // ROS camera_calibration fixes k3 = 0 for plumb_bob, so does the reference.
    let out = partloc()
        .args([
            "calibrate",
            "intrinsics",
            "--board",
            "8x9",
            "--square",
            "0.010",
        ])
        .args(["--fix-k3", "--images"])
        .arg(set.join("images"))
        .arg("--out")
        .arg(&yaml)
        .arg("--json")
        .arg(&json)
        .arg("--report")
        .arg(&pics)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("used 41 of 41 images"), "{stdout}");
    assert!(stdout.contains("RMS reprojection error"), "{stdout}");
    let cam = partloc_io::camera_info::read_camera(&yaml).unwrap();
    let reference = partloc_io::camera_info::read_camera(set.join("ost.yaml")).unwrap();
    let rel = |a: f64, b: f64| (a - b).abs() / b;
    assert!(
        rel(cam.fx, reference.fx) < 0.005,
        "fx {} vs {}",
        cam.fx,
        reference.fx
    );
    assert!(
        rel(cam.fy, reference.fy) < 0.005,
        "fy {} vs {}",
        cam.fy,
        reference.fy
    );
    // The ROS reference was computed from a subset of the 41 images that cameracalibrator.py
    // chose; OpenCV on all 41 images lands 2.39 px from it in cx (measured with
    // shared/peers/calib_opencv.py, see crates/partloc-calib/tests/real_sets.rs), partloc 2.14 px.
    assert!(
        (cam.cx - reference.cx).abs() < 2.5,
        "cx {} vs {}",
        cam.cx,
        reference.cx
    );
    assert!(
        (cam.cy - reference.cy).abs() < 2.0,
        "cy {} vs {}",
        cam.cy,
        reference.cy
    );
    assert_eq!(cam.distortion.len(), 5);
    assert_eq!(cam.distortion[4], 0.0, "k3 must stay fixed at 0");
    // The YAML carries the ROS keys, with the rectified projection matrix.
    let y = std::fs::read_to_string(&yaml).unwrap();
    for key in [
        "image_width: 640",
        "image_height: 480",
        "camera_name:",
        "camera_matrix:",
        "distortion_model: plumb_bob",
        "distortion_coefficients:",
        "rectification_matrix:",
        "projection_matrix:",
    ] {
        assert!(y.contains(key), "{key} missing in\n{y}");
    }
    // The JSON report reads back as the same camera and accounts for every image.
    let back = partloc_io::camera_info::read_camera(&json).unwrap();
    assert!((back.fx - cam.fx).abs() < 1e-6 && (back.cy - cam.cy).abs() < 1e-6);
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(rep["views"].as_array().unwrap().len(), 41);
    let rms = rep["rms_px"].as_f64().unwrap();
    // OpenCV on the same images: 0.215 px.
    assert!(rms > 0.05 && rms < 0.3, "rms {rms}");
    assert!(pics.join("coverage.png").is_file());
    assert!(pics.join("left-0000_corners.png").is_file());
    std::fs::remove_dir_all(&tmp).unwrap();
}

#[test]
fn intrinsics_refuses_bad_input_clearly() {
    let tmp = temp_dir("intrinsics_bad");
    let run = |dir: &Path, board: &str| {
        partloc()
            .args([
                "calibrate",
                "intrinsics",
                "--board",
                board,
                "--square",
                "0.01",
            ])
            .arg("--images")
            .arg(dir)
            .arg("--out")
            .arg(tmp.join("out.yaml"))
            .output()
            .unwrap()
    };
    let empty = tmp.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let e = failure_message(&run(&empty, "8x9"));
    assert!(e.contains("no PNG or JPEG images"), "{e}");
    let e = failure_message(&run(&tmp.join("missing"), "8x9"));
    assert!(e.contains("cannot read the image folder"), "{e}");
    let broken = tmp.join("broken");
    std::fs::create_dir_all(&broken).unwrap();
    std::fs::write(broken.join("a.png"), b"not a png").unwrap();
    let e = failure_message(&run(&broken, "8x9"));
    assert!(
        e.contains("cannot read image") && e.contains("a.png"),
        "{e}"
    );
    let e = failure_message(&run(&empty, "8"));
    assert!(e.contains("COLSxROWS"), "{e}");
    assert!(!tmp.join("out.yaml").exists());
    if let Some(data) = data_dir() {
        // Two views are too few; a board of another size is found in no image.
        let two = tmp.join("two");
        std::fs::create_dir_all(&two).unwrap();
        let src = data.join("calib/astra_rgb_8x9_ros_a/images");
        for f in ["left-0010.png", "left-0020.png"] {
            std::fs::copy(src.join(f), two.join(f)).unwrap();
        }
        let e = failure_message(&run(&two, "8x9"));
        assert!(
            e.contains("2 usable views") && e.contains("at least 3"),
            "{e}"
        );
        let e = failure_message(&run(&two, "5x4"));
        assert!(e.contains("found in none of the 2 images"), "{e}");
    }
    std::fs::remove_dir_all(&tmp).unwrap();
}

fn pose_error(a: &Isometry3, b: &Isometry3) -> (f64, f64) {
    let d = a.inverse() * b;
    (
        d.rotation.angle().to_degrees(),
        d.translation.vector.norm() * 1e3,
    )
}

#[test]
fn handeye_on_the_synthetic_bench_meets_the_ground_truth() {
    let Some(bench) = bench_dir() else { return };
    let set = bench.join("handeye_synth_v1");
    let tmp = temp_dir("handeye_bench");
    let json = tmp.join("handeye.json");
    let yaml = tmp.join("handeye.yaml");
    let out = partloc()
        .args(["calibrate", "handeye", "--setup", "eye-to-hand"])
        .args([
            "--board",
            "8x9",
            "--square",
            "0.02",
            "--robot-pose-format",
            "t_m,q_wxyz",
        ])
        .arg("--robot-poses")
        .arg(set.join("robot_poses.csv"))
        .arg("--images")
        .arg(set.join("images"))
        .arg("--camera")
        .arg(set.join("camera_info.yaml"))
        .arg("--out")
        .arg(&json)
        .arg("--ros-yaml")
        .arg(&yaml)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("T_base_camera"), "{stdout}");
    assert!(stdout.contains("poses used 20 of 20"), "{stdout}");
    let truth = partloc_io::robot_poses::read_camera_pose(set.join("ground_truth.json")).unwrap();
    let est = partloc_io::robot_poses::read_camera_pose(&json).unwrap();
    let (r, t) = pose_error(&est, &truth);
    // Corner noise 0.2 px and robot noise 0.01 deg / 0.1 mm per axis; measured 0.021 deg,
    // 0.13 mm.
    assert!(
        r < 0.05 && t < 0.5,
        "T_base_camera off by {r:.4} deg, {t:.3} mm"
    );
    let ros = partloc_io::robot_poses::read_camera_pose(&yaml).unwrap();
    let (r, t) = pose_error(&ros, &est);
    assert!(r < 1e-6 && t < 1e-5, "ROS YAML differs: {r} deg, {t} mm");
    std::fs::remove_dir_all(&tmp).unwrap();
}

/// Writes robot poses and the exact target poses `camera_from_target` that `target_of` gives
/// for each robot pose.
fn write_target_pose_set(
    dir: &Path,
    robot: &[Isometry3],
    target_of: impl Fn(&Isometry3) -> Isometry3,
) -> (PathBuf, PathBuf) {
    let pose = |i: usize, t: Isometry3| RobotPose {
        index: i,
        image: None,
        base_from_tcp: t,
    };
    let r: Vec<RobotPose> = robot.iter().enumerate().map(|(i, a)| pose(i, *a)).collect();
    let c: Vec<RobotPose> = robot
        .iter()
        .enumerate()
        .map(|(i, a)| pose(i, target_of(a)))
        .collect();
    let rp = dir.join("robot.csv");
    let tp = dir.join("targets.csv");
    std::fs::write(&rp, robot_poses_csv(&r, PoseFormat::T_MM_Q_WXYZ)).unwrap();
    std::fs::write(&tp, robot_poses_csv(&c, PoseFormat::T_M_Q_XYZW)).unwrap();
    (rp, tp)
}

/// Eye-to-hand: `camera_from_target = base_from_camera^-1 * base_from_tcp * tcp_from_target`.
fn eye_to_hand_targets(
    dir: &Path,
    robot: &[Isometry3],
    base_from_camera: &Isometry3,
    tcp_from_target: &Isometry3,
) -> (PathBuf, PathBuf) {
    write_target_pose_set(dir, robot, |a| {
        base_from_camera.inverse() * a * tcp_from_target
    })
}

fn varied_robot_poses() -> Vec<Isometry3> {
    (0..8)
        .map(|i| {
            let f = i as f64;
            Isometry3::from_parts(
                Vector3::new(0.4 + 0.03 * f, -0.1 + 0.02 * (f * 1.3).sin(), 0.35).into(),
                UnitQuaternion::from_euler_angles(
                    3.0 + 0.3 * (f * 0.9).sin(),
                    0.25 * (f * 1.7).cos(),
                    0.4 * (f * 0.6).sin(),
                ),
            )
        })
        .collect()
}

fn cell() -> (Isometry3, Isometry3) {
    let base_from_camera = Isometry3::from_parts(
        Vector3::new(1.0, 0.12, 0.55).into(),
        UnitQuaternion::from_euler_angles(-2.1, 0.04, 1.73),
    );
    let tcp_from_target = Isometry3::from_parts(
        Vector3::new(0.025, -0.11, 0.06).into(),
        UnitQuaternion::from_euler_angles(1.5, 0.1, -1.4),
    );
    (base_from_camera, tcp_from_target)
}

fn handeye_with_targets(robot: &Path, targets: &Path, out: &Path) -> Output {
    handeye_with_targets_in(robot, targets, out, "eye-to-hand")
}

fn handeye_with_targets_in(robot: &Path, targets: &Path, out: &Path, setup: &str) -> Output {
    partloc()
        .args(["calibrate", "handeye", "--setup", setup])
        .arg("--robot-poses")
        .arg(robot)
        .arg("--target-poses")
        .arg(targets)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

#[test]
fn handeye_from_exact_target_poses_is_exact() {
    let tmp = temp_dir("handeye_targets");
    let (z, x) = cell();
    let robot = varied_robot_poses();
    let (rp, tp) = eye_to_hand_targets(&tmp, &robot, &z, &x);
    let json = tmp.join("he.json");
    let out = handeye_with_targets(&rp, &tp, &json);
    assert!(out.status.success(), "{}", text(&out));
    let est = partloc_io::robot_poses::read_camera_pose(&json).unwrap();
    let (r, t) = pose_error(&est, &z);
    // Noise-free input, printed with 6 decimals in mm and 12 in the quaternions.
    assert!(r < 1e-5 && t < 1e-3, "off by {r:e} deg, {t:e} mm");
    // One target pose too few is a clear error.
    let short = tmp.join("short.csv");
    let content = std::fs::read_to_string(&tp).unwrap();
    let lines: Vec<&str> = content.lines().collect();
    std::fs::write(&short, lines[..lines.len() - 1].join("\n")).unwrap();
    let e = failure_message(&handeye_with_targets(&rp, &short, &json));
    assert!(
        e.contains("8 robot poses") && e.contains("7 target poses"),
        "{e}"
    );
    // Without an image column, poses and images pair in sorted order: the counts must agree.
    if let Some(bench) = bench_dir() {
        let set = bench.join("handeye_synth_v1");
        let out = partloc()
            .args(["calibrate", "handeye", "--setup", "eye-to-hand"])
            .args(["--board", "8x9", "--square", "0.02", "--robot-poses"])
            .arg(&rp)
            .arg("--images")
            .arg(set.join("images"))
            .arg("--camera")
            .arg(set.join("camera_info.yaml"))
            .arg("--out")
            .arg(&json)
            .output()
            .unwrap();
        let e = failure_message(&out);
        assert!(
            e.contains("8 robot poses") && e.contains("20 images"),
            "{e}"
        );
    }
    std::fs::remove_dir_all(&tmp).unwrap();
}

#[test]
fn eye_in_hand_from_exact_target_poses_is_exact() {
    let tmp = temp_dir("eye_in_hand_targets");
    let tcp_from_camera = Isometry3::from_parts(
        Vector3::new(0.03, -0.05, 0.08).into(),
        UnitQuaternion::from_euler_angles(0.1, -0.2, 1.6),
    );
    let base_from_target = Isometry3::from_parts(
        Vector3::new(0.6, 0.1, 0.0).into(),
        UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3),
    );
    let robot = varied_robot_poses();
    let (rp, tp) = write_target_pose_set(&tmp, &robot, |a| {
        (a * tcp_from_camera).inverse() * base_from_target
    });
    let json = tmp.join("he.json");
    let out = handeye_with_targets_in(&rp, &tp, &json, "eye-in-hand");
    assert!(out.status.success(), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stdout).contains("T_tcp_camera"));
    let f = partloc_io::robot_poses::read_handeye(&json).unwrap();
    assert_eq!(f.setup, "eye_in_hand");
    let (r, t) = pose_error(&f.camera_mount, &tcp_from_camera);
    assert!(
        r < 1e-5 && t < 1e-3,
        "T_tcp_camera off by {r:e} deg, {t:e} mm"
    );
    let (r, t) = pose_error(&f.target_mount.unwrap(), &base_from_target);
    assert!(
        r < 1e-5 && t < 1e-3,
        "T_base_target off by {r:e} deg, {t:e} mm"
    );
    std::fs::remove_dir_all(&tmp).unwrap();
}

#[test]
fn handeye_refuses_pure_translation() {
    let tmp = temp_dir("handeye_translation");
    let (z, x) = cell();
    let q = UnitQuaternion::from_euler_angles(3.1, 0.05, 0.2);
    let robot: Vec<Isometry3> = (0..6)
        .map(|i| {
            let f = i as f64;
            Isometry3::from_parts(
                Vector3::new(0.4 + 0.05 * f, -0.1 + 0.04 * (f % 3.0), 0.3 + 0.02 * f).into(),
                q,
            )
        })
        .collect();
    let (rp, tp) = eye_to_hand_targets(&tmp, &robot, &z, &x);
    let json = tmp.join("he.json");
    let e = failure_message(&handeye_with_targets(&rp, &tp, &json));
    assert!(e.contains("degenerate robot motion"), "{e}");
    assert!(!json.exists(), "no result may be written");
    std::fs::remove_dir_all(&tmp).unwrap();
}

#[test]
fn intrinsics_are_identical_on_one_and_two_threads() {
    let Some(data) = data_dir() else { return };
    let tmp = temp_dir("intrinsics_threads");
    let src = data.join("calib/astra_rgb_8x9_ros_a/images");
    let imgs = tmp.join("images");
    std::fs::create_dir_all(&imgs).unwrap();
    for k in [0, 5, 10, 15, 20, 25, 30, 35] {
        let f = format!("left-{k:04}.png");
        std::fs::copy(src.join(&f), imgs.join(&f)).unwrap();
    }
    let run = |threads: &str| {
        let yaml = tmp.join(format!("camera_{threads}.yaml"));
        let json = tmp.join(format!("report_{threads}.json"));
        let out = partloc()
            .env("RAYON_NUM_THREADS", threads)
            .args([
                "calibrate",
                "intrinsics",
                "--board",
                "8x9",
                "--square",
                "0.010",
            ])
            .arg("--images")
            .arg(&imgs)
            .arg("--out")
            .arg(&yaml)
            .arg("--json")
            .arg(&json)
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", text(&out));
        (
            std::fs::read(&yaml).unwrap(),
            std::fs::read_to_string(&json)
                .unwrap()
                .replace(&tmp.display().to_string(), ""),
        )
    };
    let one = run("1");
    let two = run("2");
    assert!(
        one.0 == two.0,
        "camera YAML differs between 1 and 2 threads"
    );
    assert!(
        one.1 == two.1,
        "JSON report differs between 1 and 2 threads"
    );
    std::fs::remove_dir_all(&tmp).unwrap();
}
