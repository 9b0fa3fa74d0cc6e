#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The shared eye-to-hand benchmark `handeye_synth_v1` (20 poses, D415-like camera, 8x9 board
//! with 20 mm squares, robot noise 0.01 deg / 0.1 mm per axis).
//!
//! Until the image detector is wired in, the corners are the true projections from
//! `ground_truth.json` plus seeded Gaussian noise of 0.2 px per coordinate (OpenCV's detector on
//! these images has a median error of 0.04 px and a 95th percentile of 0.11 px, so this is
//! pessimistic). The robot poses are the measured ones of `robot_poses.csv`.

use nalgebra::{Matrix4, Point2, Point3};
use partloc_core::Isometry3;
use partloc_core::camera::{CameraModel, DistortionModel};
use partloc_handeye::geometry::{gaussian, pose_distance};
use partloc_handeye::{HandEyeOptions, Method, Observation, Setup, calibrate_handeye};
use partloc_testdata::bench_dir;
use rand::SeedableRng;

fn matrix(v: &serde_json::Value) -> Isometry3 {
    let vals: Vec<f64> = v
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()))
        .collect();
    partloc_core::transform::isometry_from_matrix(&Matrix4::from_row_slice(&vals)).unwrap()
}

struct Bench {
    robot: Vec<Isometry3>,
    corners_true: Vec<Vec<Point2<f64>>>,
    camera_from_target_true: Vec<Isometry3>,
    object: Vec<Point3<f64>>,
    camera: CameraModel,
    base_from_camera: Isometry3,
    tcp_from_target: Isometry3,
}

fn load() -> Option<Bench> {
    let dir = bench_dir()?.join("handeye_synth_v1");
    let gt: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("ground_truth.json")).unwrap())
            .unwrap();
    let robot = partloc_io::robot_poses::read_robot_poses(dir.join("robot_poses.csv"), None)
        .unwrap()
        .transforms();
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
    let object = (0..rows)
        .flat_map(|r| (0..cols).map(move |c| Point3::new(c as f64 * sq, r as f64 * sq, 0.0)))
        .collect();
    let poses = gt["poses"].as_array().unwrap();
    let corners_true = poses
        .iter()
        .map(|p| {
            p["corners_px_true"]
                .as_array()
                .unwrap()
                .iter()
                .map(|c| Point2::new(c[0].as_f64().unwrap(), c[1].as_f64().unwrap()))
                .collect()
        })
        .collect();
    let camera_from_target_true = poses
        .iter()
        .map(|p| matrix(&p["T_camera_target_true"]))
        .collect();
    Some(Bench {
        robot,
        corners_true,
        camera_from_target_true,
        object,
        camera,
        base_from_camera: matrix(&gt["T_base_camera"]),
        tcp_from_target: matrix(&gt["T_tcp_target"]),
    })
}

fn noisy_observations(b: &Bench, sigma: f64, seed: u64) -> Vec<Observation> {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    b.corners_true
        .iter()
        .map(|c| Observation::Corners {
            object_points: b.object.clone(),
            image_points: c
                .iter()
                .map(|p| {
                    Point2::new(
                        p.x + sigma * gaussian(&mut rng),
                        p.y + sigma * gaussian(&mut rng),
                    )
                })
                .collect(),
        })
        .collect()
}

fn err(est: &Isometry3, truth: &Isometry3) -> (f64, f64) {
    let (r, t) = pose_distance(est, truth);
    (r.to_degrees(), t * 1e3)
}

#[test]
fn eye_to_hand_meets_the_accuracy_target() {
    let Some(b) = load() else { return };
    let obs = noisy_observations(&b, 0.2, 7);
    let res = calibrate_handeye(
        Setup::EyeToHand,
        &b.robot,
        &obs,
        &b.camera,
        &HandEyeOptions::default(),
    )
    .unwrap();
    let (r, t) = err(&res.camera_mount, &b.base_from_camera);
    let (rt, tt) = err(&res.target_mount, &b.tcp_from_target);
    eprintln!(
        "refined (reprojection): T_base_camera {r:.4} deg {t:.3} mm; T_tcp_target {rt:.4} deg {tt:.3} mm"
    );
    for e in &res.estimates {
        let (r, t) = err(&e.camera_mount, &b.base_from_camera);
        eprintln!("  {:<12} {r:.4} deg {t:.3} mm", e.method.name());
        // Each closed-form solver is comparable to OpenCV's on the same images (0.015-0.025 deg,
        // 0.11-0.28 mm with its detector's corners; ours are noisier).
        assert!(
            r < 0.1 && t < 1.0,
            "{} too far: {r} deg {t} mm",
            e.method.name()
        );
    }
    let s = res.camera_mount_std.unwrap();
    eprintln!(
        "  std: rot {:?} deg, trans {:?} mm; reprojection RMS {:.3} px; LOO {:?}",
        s.rotation_rad.map(f64::to_degrees),
        s.translation_m.map(|v| v * 1e3),
        res.diagnostics.reprojection_rms_px.unwrap(),
        res.diagnostics.leave_one_out
    );
    assert!(r < 0.05, "rotation error {r} deg");
    assert!(t < 0.5, "translation error {t} mm");
    // The reported standard deviations are consistent with the actual error (within 4 sigma).
    let sig_t = (s.translation_m.iter().map(|v| v * v).sum::<f64>()).sqrt() * 1e3;
    assert!(t < 4.0 * sig_t + 0.05, "error {t} mm vs std {sig_t} mm");
    // The jackknife figure includes the robot noise; the error is within 3 of its sigmas.
    let loo = res.diagnostics.leave_one_out.as_ref().unwrap();
    let jack_t = loo
        .jackknife_translation_sd_mm
        .iter()
        .map(|v| v * v)
        .sum::<f64>()
        .sqrt();
    let jack_r = loo
        .jackknife_rotation_sd_deg
        .iter()
        .map(|v| v * v)
        .sum::<f64>()
        .sqrt();
    eprintln!("  jackknife sd: {jack_r:.4} deg, {jack_t:.3} mm");
    assert!(t < 3.0 * jack_t && r < 3.0 * jack_r);
    assert!(jack_t > sig_t);
    // The corner noise is 0.2 px per coordinate, i.e. 0.28 px RMS per point; robot noise adds a
    // little.
    let rms = res.diagnostics.reprojection_rms_px.unwrap();
    assert!(rms > 0.2 && rms < 0.45, "reprojection RMS {rms}");
    assert_eq!(res.diagnostics.used.len(), 20);

    // With the robot noise modelled (the benchmark's stated 0.01 deg / 0.1 mm per axis).
    let opts = HandEyeOptions {
        noise_model: Some(partloc_handeye::refine::NoiseModel {
            pixel_sigma: 0.2,
            robot_rotation_rad: 0.01f64.to_radians(),
            robot_translation_m: 1e-4,
        }),
        leave_one_out: false,
        ..HandEyeOptions::default()
    };
    let res = calibrate_handeye(Setup::EyeToHand, &b.robot, &obs, &b.camera, &opts).unwrap();
    let (r, t) = err(&res.camera_mount, &b.base_from_camera);
    let s = res.camera_mount_std.unwrap();
    let st = s.translation_m.iter().map(|v| v * v).sum::<f64>().sqrt() * 1e3;
    let sr = s
        .rotation_rad
        .iter()
        .map(|v| v * v)
        .sum::<f64>()
        .sqrt()
        .to_degrees();
    eprintln!("bundle: T_base_camera {r:.4} deg {t:.3} mm (std {sr:.4} deg {st:.3} mm)");
    assert!(r < 0.05 && t < 0.5, "{r} deg {t} mm");
    assert!(t < 3.0 * st && r < 3.0 * sr);
}

#[test]
fn target_poses_without_corners() {
    // The true target poses (no PnP noise): only the robot noise is left.
    let Some(b) = load() else { return };
    let obs: Vec<Observation> = b
        .camera_from_target_true
        .iter()
        .map(|p| Observation::TargetPose(*p))
        .collect();
    for method in Method::LINEAR {
        let opts = HandEyeOptions {
            method,
            refine: false,
            compare_methods: false,
            leave_one_out: false,
            ..HandEyeOptions::default()
        };
        let res = calibrate_handeye(Setup::EyeToHand, &b.robot, &obs, &b.camera, &opts).unwrap();
        let (r, t) = err(&res.camera_mount, &b.base_from_camera);
        eprintln!(
            "{:<12} (true target poses) {r:.4} deg {t:.3} mm",
            method.name()
        );
        assert!(r < 0.05 && t < 0.5, "{}: {r} deg {t} mm", method.name());
    }
    let res = calibrate_handeye(
        Setup::EyeToHand,
        &b.robot,
        &obs,
        &b.camera,
        &HandEyeOptions::default(),
    )
    .unwrap();
    let (r, t) = err(&res.camera_mount, &b.base_from_camera);
    eprintln!("pose refinement (true target poses) {r:.4} deg {t:.3} mm");
    assert!(r < 0.05 && t < 0.5);
}

#[test]
fn thesis_chain_with_known_mounting() {
    let Some(b) = load() else { return };
    let obs = noisy_observations(&b, 0.2, 11);
    let opts = HandEyeOptions {
        method: Method::Chain,
        known_target_mount: Some(b.tcp_from_target),
        refine: false,
        ..HandEyeOptions::default()
    };
    let res = calibrate_handeye(Setup::EyeToHand, &b.robot, &obs, &b.camera, &opts).unwrap();
    let (r, t) = err(&res.camera_mount, &b.base_from_camera);
    let rep = &res.diagnostics.repeatability;
    eprintln!(
        "chain (exact mounting): {r:.4} deg {t:.3} mm; repeatability sd {:?} mm",
        rep.position_sd_m.map(|v| v * 1e3)
    );
    // OpenCV's thesis_exact on these images: 0.019 deg, 0.21 mm.
    assert!(r < 0.05 && t < 0.5);
    assert_eq!(rep.count, 20);
    assert!(rep.position_sd_m.iter().all(|s| *s > 0.0 && *s < 0.005));
}

/// The images themselves: corners from partloc-calib's detector, then the whole pipeline.
#[test]
fn from_images_with_the_partloc_detector() {
    use partloc_calib::board::BoardSpec;
    use partloc_calib::detect::{DetectOptions, detect_board};
    let Some(b) = load() else { return };
    let dir = bench_dir().unwrap().join("handeye_synth_v1");
    let board = BoardSpec::new(8, 9, 0.02);
    let mut obs = Vec::new();
    let mut corner_err = Vec::new();
    for i in 0..b.robot.len() {
        let img =
            partloc_io::image::read_gray(dir.join(format!("images/pose_{i:03}.png"))).unwrap();
        match detect_board(&img, &board, &DetectOptions::default()) {
            Ok(d) => {
                for (p, t) in d.corners.iter().zip(&b.corners_true[i]) {
                    corner_err.push((p - t).norm());
                }
                obs.push(Observation::Corners {
                    object_points: board.object_points(),
                    image_points: d.corners,
                });
            }
            Err(e) => {
                eprintln!("image {i}: {e}");
                obs.push(Observation::Missing);
            }
        }
    }
    corner_err.sort_by(f64::total_cmp);
    let detected = obs
        .iter()
        .filter(|o| !matches!(o, Observation::Missing))
        .count();
    eprintln!(
        "detected {detected}/20; corner error median {:.3} px, max {:.3} px",
        corner_err[corner_err.len() / 2],
        corner_err[corner_err.len() - 1]
    );
    assert!(detected >= 18);
    let res = calibrate_handeye(
        Setup::EyeToHand,
        &b.robot,
        &obs,
        &b.camera,
        &HandEyeOptions::default(),
    )
    .unwrap();
    let (r, t) = err(&res.camera_mount, &b.base_from_camera);
    eprintln!(
        "from images: T_base_camera {r:.4} deg {t:.3} mm, reprojection RMS {:.3} px",
        res.diagnostics.reprojection_rms_px.unwrap()
    );
    for e in &res.estimates {
        let (r, t) = err(&e.camera_mount, &b.base_from_camera);
        eprintln!("  {:<12} {r:.4} deg {t:.3} mm", e.method.name());
    }
    assert!(r < 0.05 && t < 0.5, "{r} deg {t} mm");
    let opts = HandEyeOptions {
        noise_model: Some(partloc_handeye::refine::NoiseModel {
            pixel_sigma: 0.05,
            robot_rotation_rad: 0.01f64.to_radians(),
            robot_translation_m: 1e-4,
        }),
        leave_one_out: false,
        ..HandEyeOptions::default()
    };
    let res = calibrate_handeye(Setup::EyeToHand, &b.robot, &obs, &b.camera, &opts).unwrap();
    let (r, t) = err(&res.camera_mount, &b.base_from_camera);
    eprintln!("from images, bundle: T_base_camera {r:.4} deg {t:.3} mm");
    assert!(r < 0.05 && t < 0.5, "{r} deg {t} mm");
}
