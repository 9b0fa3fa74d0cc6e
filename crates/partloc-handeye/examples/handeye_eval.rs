#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Runs `calibrate_handeye` on a `handeye_synth.py`-style folder and prints the errors of every
//! method against `ground_truth.json`.
//!
//! ```text
//! cargo run --release -p partloc-handeye --example handeye_eval -- DIR [--poses] [--out FILE] [--bundle SIGMA_PX ROT_DEG TRANS_M]
//! ```
//! DIR holds `robot_poses.csv`, `ground_truth.json` (camera, board, truth) and either
//! `corners.json` (corner pixels; default) or, with `--poses`, `target_in_camera.csv`
//! (`T_camera_target` per pose). Without `corners.json` the true corners of `ground_truth.json`
//! are used. `--out FILE` writes the result as FILE.json (partloc JSON) and FILE.yaml (ROS).

use nalgebra::{Matrix4, Point2, Point3};
use partloc_core::Isometry3;
use partloc_core::camera::{CameraModel, DistortionModel};
use partloc_handeye::geometry::pose_distance;
use partloc_handeye::{HandEyeOptions, Observation, Setup, calibrate_handeye};

fn matrix(v: &serde_json::Value) -> Isometry3 {
    let vals: Vec<f64> = v
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()))
        .collect();
    partloc_core::transform::isometry_from_matrix(&Matrix4::from_row_slice(&vals)).unwrap()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dir = std::path::PathBuf::from(args.get(1).expect("usage: handeye_eval DIR [--poses]"));
    let use_poses = args.iter().any(|a| a == "--poses");
    let out = args
        .iter()
        .position(|a| a == "--out")
        .map(|k| std::path::PathBuf::from(&args[k + 1]));
    let read = |f: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(dir.join(f)).unwrap()).unwrap()
    };
    let gt = read("ground_truth.json");
    let k = &gt["K"];
    let f = |r: usize, c: usize| k[r][c].as_f64().unwrap();
    let camera = CameraModel {
        width: 640,
        height: 480,
        fx: f(0, 0),
        fy: f(1, 1),
        cx: f(0, 2),
        cy: f(1, 2),
        model: DistortionModel::PlumbBob,
        distortion: gt["dist"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect(),
    };
    let (cols, rows) = (
        gt["board"]["cols"].as_u64().unwrap() as usize,
        gt["board"]["rows"].as_u64().unwrap() as usize,
    );
    let sq = gt["board"]["square_m"].as_f64().unwrap();
    let object: Vec<Point3<f64>> = (0..rows)
        .flat_map(|r| (0..cols).map(move |c| Point3::new(c as f64 * sq, r as f64 * sq, 0.0)))
        .collect();
    let robot = partloc_io::robot_poses::read_robot_poses(dir.join("robot_poses.csv"), None)
        .unwrap()
        .transforms();
    let obs: Vec<Observation> = if use_poses {
        partloc_io::robot_poses::read_robot_poses(dir.join("target_in_camera.csv"), None)
            .unwrap()
            .transforms()
            .into_iter()
            .map(Observation::TargetPose)
            .collect()
    } else {
        let corners: Vec<serde_json::Value> = if dir.join("corners.json").exists() {
            read("corners.json")["poses"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| p["corners_px"].clone())
                .collect()
        } else {
            gt["poses"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| p["corners_px_true"].clone())
                .collect()
        };
        corners
            .iter()
            .map(|c| Observation::Corners {
                object_points: object.clone(),
                image_points: c
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|p| Point2::new(p[0].as_f64().unwrap(), p[1].as_f64().unwrap()))
                    .collect(),
            })
            .collect()
    };
    let truth = matrix(&gt["T_base_camera"]);
    let truth_tt = matrix(&gt["T_tcp_target"]);
    // --bundle SIGMA_PX ROT_DEG TRANS_M: also estimate robot pose corrections.
    let noise_model = args.iter().position(|a| a == "--bundle").map(|k| {
        let v = |i: usize| {
            args[k + i]
                .parse::<f64>()
                .expect("--bundle SIGMA_PX ROT_DEG TRANS_M")
        };
        partloc_handeye::refine::NoiseModel {
            pixel_sigma: v(1),
            robot_rotation_rad: v(2).to_radians(),
            robot_translation_m: v(3),
        }
    });
    let full = HandEyeOptions {
        noise_model,
        ..HandEyeOptions::default()
    };
    let t0 = std::time::Instant::now();
    let quick = HandEyeOptions {
        leave_one_out: false,
        compare_methods: false,
        ..full.clone()
    };
    let _ = calibrate_handeye(Setup::EyeToHand, &robot, &obs, &camera, &quick);
    let quick_ms = t0.elapsed().as_secs_f64() * 1e3;
    let t0 = std::time::Instant::now();
    let r = match calibrate_handeye(Setup::EyeToHand, &robot, &obs, &camera, &full) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("calibration refused: {e}");
            std::process::exit(1);
        }
    };
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    if let Some(out) = &out {
        let rec = r.to_record();
        partloc_io::robot_poses::write_handeye_json(out.with_extension("json"), &rec).unwrap();
        let frames = partloc_io::robot_poses::RosFrames::default();
        partloc_io::robot_poses::write_handeye_ros_yaml(out.with_extension("yaml"), &rec, &frames)
            .unwrap();
    }
    for e in &r.estimates {
        let (a, t) = pose_distance(&e.camera_mount, &truth);
        println!(
            "  {:<20} rot {:.4} deg  trans {:.3} mm",
            e.method.name(),
            a.to_degrees(),
            t * 1e3
        );
    }
    let (a, t) = pose_distance(&r.camera_mount, &truth);
    let (at, tt) = pose_distance(&r.target_mount, &truth_tt);
    println!(
        "  {:<20} rot {:.4} deg  trans {:.3} mm  tcp_target: {:.4} deg {:.3} mm  (pipeline incl. PnP: {quick_ms:.1} ms; with all methods and LOO: {ms:.1} ms)",
        r.method_label(),
        a.to_degrees(),
        t * 1e3,
        at.to_degrees(),
        tt * 1e3
    );
}
