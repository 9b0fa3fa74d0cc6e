#![allow(clippy::unwrap_used, clippy::expect_used)]
//! `calibrate_handeye` end to end on synthetic data: both set-ups, degenerate motion, outliers,
//! missing detections, determinism.

use nalgebra::{Point2, Point3, Vector3};
use partloc_core::Isometry3;
use partloc_handeye::geometry::pose_distance;
use partloc_handeye::pnp::{PnpInit, PnpOptions, RansacOptions, solve_pnp};
use partloc_handeye::synthetic::{Motion, SyntheticOptions, generate};
use partloc_handeye::{
    HandEyeError, HandEyeOptions, Method, Observation, Setup, calibrate_handeye,
};

fn observations(d: &partloc_handeye::synthetic::SyntheticData) -> Vec<Observation> {
    d.corners
        .iter()
        .map(|c| Observation::Corners {
            object_points: d.object_points.clone(),
            image_points: c.clone(),
        })
        .collect()
}

fn noisy(setup: Setup, seed: u64, motion: Motion) -> partloc_handeye::synthetic::SyntheticData {
    generate(
        setup,
        &SyntheticOptions {
            seed,
            n: 15,
            pixel_noise: 0.2,
            robot_noise: (0.01, 1e-4),
            motion,
            ..SyntheticOptions::default()
        },
    )
}

#[test]
fn both_setups_with_noise() {
    for setup in [Setup::EyeToHand, Setup::EyeInHand] {
        let d = noisy(setup, 3, Motion::General);
        let r = calibrate_handeye(
            setup,
            &d.base_from_tcp,
            &observations(&d),
            &d.camera,
            &HandEyeOptions::default(),
        )
        .unwrap();
        let (truth_cam, truth_tgt) = match setup {
            Setup::EyeToHand => (d.z, d.x),
            Setup::EyeInHand => (d.x, d.z),
        };
        let (rc, tc) = pose_distance(&r.camera_mount, &truth_cam);
        let (rt, tt) = pose_distance(&r.target_mount, &truth_tgt);
        eprintln!(
            "{}: camera {:.4} deg {:.3} mm, target {:.4} deg {:.3} mm, rms {:.3} px",
            setup.name(),
            rc.to_degrees(),
            tc * 1e3,
            rt.to_degrees(),
            tt * 1e3,
            r.diagnostics.reprojection_rms_px.unwrap()
        );
        assert!(rc.to_degrees() < 0.1 && tc < 1e-3, "{setup:?}");
        assert!(rt.to_degrees() < 0.1 && tt < 1e-3, "{setup:?}");
        match setup {
            Setup::EyeToHand => {
                assert!(r.base_from_camera().is_some() && r.tcp_from_camera().is_none())
            }
            Setup::EyeInHand => {
                assert!(r.tcp_from_camera().is_some() && r.base_from_target().is_some())
            }
        }
        let std = r.camera_mount_std.unwrap();
        assert!(std.translation_m.iter().all(|s| *s > 0.0 && *s < 1e-3));
        assert_eq!(r.diagnostics.per_pose.len(), 15);
        assert!(r.diagnostics.leave_one_out.as_ref().unwrap().max_change_mm < 2.0);
        assert!(
            r.diagnostics.warnings.is_empty(),
            "{:?}",
            r.diagnostics.warnings
        );
    }
}

#[test]
fn pure_translation_is_refused_with_an_explanation() {
    for setup in [Setup::EyeToHand, Setup::EyeInHand] {
        let d = noisy(setup, 5, Motion::TranslationOnly);
        let e = calibrate_handeye(
            setup,
            &d.base_from_tcp,
            &observations(&d),
            &d.camera,
            &HandEyeOptions::default(),
        )
        .unwrap_err();
        let msg = e.to_string();
        eprintln!("{msg}");
        assert!(matches!(e, HandEyeError::DegenerateMotion(_)));
        assert!(
            msg.contains("never rotates") && msg.contains("two different axes"),
            "{msg}"
        );
        // Every closed-form method is refused the same way (the check runs first).
        for method in Method::LINEAR {
            let opts = HandEyeOptions {
                method,
                ..HandEyeOptions::default()
            };
            let e = calibrate_handeye(setup, &d.base_from_tcp, &observations(&d), &d.camera, &opts)
                .unwrap_err();
            assert!(matches!(e, HandEyeError::DegenerateMotion(_)));
        }
        // With the target mounting known (the thesis' constant-orientation experiment) the chain
        // method still works.
        let known = match setup {
            Setup::EyeToHand => d.x,
            Setup::EyeInHand => d.z,
        };
        let opts = HandEyeOptions {
            method: Method::Chain,
            known_target_mount: Some(known),
            ..HandEyeOptions::default()
        };
        let r = calibrate_handeye(setup, &d.base_from_tcp, &observations(&d), &d.camera, &opts)
            .unwrap();
        let truth = if setup == Setup::EyeToHand { d.z } else { d.x };
        let (rc, tc) = pose_distance(&r.camera_mount, &truth);
        assert!(
            rc.to_degrees() < 0.1 && tc < 1e-3,
            "{} deg {} m",
            rc.to_degrees(),
            tc
        );
        assert!(r.target_mount_std.is_none());
        // The other methods are listed as refused, not with a meaningless estimate.
        for e in &r.estimates {
            match e.method {
                Method::Chain => assert!(e.error.is_none()),
                _ => assert!(e.error.as_deref().unwrap().contains("never rotates")),
            }
        }
    }
}

#[test]
fn rotation_about_one_axis_is_refused() {
    let d = noisy(Setup::EyeToHand, 9, Motion::SingleAxis);
    let e = calibrate_handeye(
        Setup::EyeToHand,
        &d.base_from_tcp,
        &observations(&d),
        &d.camera,
        &HandEyeOptions::default(),
    )
    .unwrap_err();
    let msg = e.to_string();
    eprintln!("{msg}");
    assert!(
        msg.contains("about one axis") && msg.contains("perpendicular"),
        "{msg}"
    );
}

#[test]
fn skips_missing_and_failed_images_and_checks_lengths() {
    let d = noisy(Setup::EyeToHand, 4, Motion::General);
    let mut obs = observations(&d);
    obs[2] = Observation::Missing;
    obs[5] = Observation::Corners {
        object_points: d.object_points[..3].to_vec(),
        image_points: d.corners[5][..3].to_vec(),
    };
    let r = calibrate_handeye(
        Setup::EyeToHand,
        &d.base_from_tcp,
        &obs,
        &d.camera,
        &HandEyeOptions::default(),
    )
    .unwrap();
    assert_eq!(r.diagnostics.used.len(), 13);
    let skipped: Vec<usize> = r.diagnostics.skipped.iter().map(|s| s.0).collect();
    assert_eq!(skipped, [2, 5]);
    assert!(
        r.diagnostics.skipped[1].1.contains("at least 4"),
        "{:?}",
        r.diagnostics.skipped
    );
    let e = calibrate_handeye(
        Setup::EyeToHand,
        &d.base_from_tcp[..4],
        &obs,
        &d.camera,
        &HandEyeOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(
        e,
        HandEyeError::LengthMismatch {
            robot: 4,
            observations: 15
        }
    ));
    // With outlier rejection off, a bad robot pose (10 mm) is kept and flagged in the per-pose
    // diagnostics; with it on (the default) it is dropped.
    let mut robot = d.base_from_tcp.clone();
    robot[7] *= Isometry3::translation(0.01, 0.0, 0.0);
    let opts = HandEyeOptions {
        outlier_rejection: None,
        ..HandEyeOptions::default()
    };
    let r = calibrate_handeye(
        Setup::EyeToHand,
        &robot,
        &observations(&d),
        &d.camera,
        &opts,
    )
    .unwrap();
    assert_eq!(r.diagnostics.used.len(), 15);
    let dropped = calibrate_handeye(
        Setup::EyeToHand,
        &robot,
        &observations(&d),
        &d.camera,
        &HandEyeOptions::default(),
    )
    .unwrap();
    assert_eq!(dropped.diagnostics.skipped.len(), 1);
    assert_eq!(dropped.diagnostics.skipped[0].0, 7);
    let worst = r
        .diagnostics
        .per_pose
        .iter()
        .max_by(|a, b| a.translation_mm.total_cmp(&b.translation_mm))
        .unwrap();

    assert_eq!(worst.index, 7);
    assert!(
        r.diagnostics
            .warnings
            .iter()
            .any(|w| w.starts_with("pose 7")),
        "{:?}",
        r.diagnostics.warnings
    );
}

#[test]
fn grossly_wrong_poses_are_rejected() {
    let d = noisy(Setup::EyeToHand, 14, Motion::General);
    let mut robot = d.base_from_tcp.clone();
    robot[4] *= Isometry3::new(Vector3::new(0.03, -0.01, 0.0), Vector3::new(0.0, 0.08, 0.0));
    robot[11] *= Isometry3::new(Vector3::new(0.0, 0.0, 0.02), Vector3::zeros());
    let r = calibrate_handeye(
        Setup::EyeToHand,
        &robot,
        &observations(&d),
        &d.camera,
        &HandEyeOptions::default(),
    )
    .unwrap();
    let skipped: Vec<usize> = r.diagnostics.skipped.iter().map(|s| s.0).collect();
    assert_eq!(skipped, [4, 11], "{:?}", r.diagnostics.skipped);
    assert!(r.diagnostics.skipped[0].1.contains("outlier"));
    let (rc, tc) = pose_distance(&r.camera_mount, &d.z);
    assert!(
        rc.to_degrees() < 0.1 && tc < 1e-3,
        "{} deg {} mm",
        rc.to_degrees(),
        tc * 1e3
    );
    // Without rejection the same data give a visibly worse answer.
    let opts = HandEyeOptions {
        outlier_rejection: None,
        ..HandEyeOptions::default()
    };
    let r2 = calibrate_handeye(
        Setup::EyeToHand,
        &robot,
        &observations(&d),
        &d.camera,
        &opts,
    )
    .unwrap();
    let (_, tc2) = pose_distance(&r2.camera_mount, &d.z);
    assert!(tc2 > 2.0 * tc, "{tc2} vs {tc}");
    // Clean data lose nothing.
    let r3 = calibrate_handeye(
        Setup::EyeToHand,
        &d.base_from_tcp,
        &observations(&d),
        &d.camera,
        &HandEyeOptions::default(),
    )
    .unwrap();
    assert!(r3.diagnostics.skipped.is_empty());
}

#[test]
fn deterministic() {
    let d = noisy(Setup::EyeInHand, 8, Motion::General);
    let a = calibrate_handeye(
        Setup::EyeInHand,
        &d.base_from_tcp,
        &observations(&d),
        &d.camera,
        &HandEyeOptions::default(),
    )
    .unwrap();
    let b = calibrate_handeye(
        Setup::EyeInHand,
        &d.base_from_tcp,
        &observations(&d),
        &d.camera,
        &HandEyeOptions::default(),
    )
    .unwrap();
    assert_eq!(a.camera_mount, b.camera_mount);
    assert_eq!(a.target_mount, b.target_mount);
}

#[test]
fn pnp_ransac_rejects_outliers() {
    let d = noisy(Setup::EyeToHand, 12, Motion::General);
    let mut img = d.corners[0].clone();
    for k in [3usize, 17, 40, 41, 66] {
        img[k].x += 35.0;
        img[k].y -= 20.0;
    }
    let plain = solve_pnp(&d.object_points, &img, &d.camera, &PnpOptions::default()).unwrap();
    let robust = solve_pnp(
        &d.object_points,
        &img,
        &d.camera,
        &PnpOptions {
            ransac: Some(RansacOptions {
                seed: 3,
                ..RansacOptions::default()
            }),
        },
    )
    .unwrap();
    let (rp, tp) = pose_distance(&plain.camera_from_target, &d.camera_from_target[0]);
    let (rr, tr) = pose_distance(&robust.camera_from_target, &d.camera_from_target[0]);
    eprintln!(
        "plain {:.3} deg {:.2} mm; ransac {:.4} deg {:.3} mm",
        rp.to_degrees(),
        tp * 1e3,
        rr.to_degrees(),
        tr * 1e3
    );
    assert_eq!(robust.num_inliers(), 67);
    for k in [3usize, 17, 40, 41, 66] {
        assert!(!robust.inliers[k]);
    }
    assert!(rr < rp && tr < tp);
    assert!(rr.to_degrees() < 0.2 && tr < 1e-3);
    assert_eq!(robust.init, PnpInit::Homography);
    assert!(robust.rms_px < 0.5);
}

#[test]
fn pnp_covariance_matches_monte_carlo() {
    // The PnP standard deviation predicts the scatter of repeated noisy solves.
    let d = generate(
        Setup::EyeToHand,
        &SyntheticOptions {
            n: 1,
            seed: 21,
            ..SyntheticOptions::default()
        },
    );
    let truth = d.camera_from_target[0];
    let mut rng = <rand_pcg::Pcg64 as rand::SeedableRng>::seed_from_u64(5);
    let sigma = 0.5;
    let mut errs = Vec::new();
    let mut predicted = 0.0;
    for _ in 0..200 {
        let img: Vec<Point2<f64>> = d.corners[0]
            .iter()
            .map(|p| {
                Point2::new(
                    p.x + sigma * partloc_handeye::geometry::gaussian(&mut rng),
                    p.y + sigma * partloc_handeye::geometry::gaussian(&mut rng),
                )
            })
            .collect();
        let r = solve_pnp(&d.object_points, &img, &d.camera, &PnpOptions::default()).unwrap();
        errs.push(r.camera_from_target.translation.vector.z - truth.translation.vector.z);
        predicted += r.std_dev().unwrap().translation_m[2] / 200.0;
    }
    let sd = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
    eprintln!(
        "depth sd: Monte Carlo {:.4} mm, predicted {:.4} mm",
        sd * 1e3,
        predicted * 1e3
    );
    assert!((sd / predicted - 1.0).abs() < 0.25);
}

#[test]
fn epnp_for_non_planar_targets() {
    let cam = SyntheticOptions::default().camera;
    let pose = Isometry3::new(Vector3::new(0.05, -0.02, 0.7), Vector3::new(0.3, -0.5, 0.2));
    let obj: Vec<Point3<f64>> = (0..20)
        .map(|k| {
            let k = k as f64;
            Point3::new(
                (k * 0.37).sin() * 0.1,
                (k * 0.71).cos() * 0.08,
                (k * 1.3).sin() * 0.06,
            )
        })
        .collect();
    let img: Vec<Point2<f64>> = obj
        .iter()
        .map(|p| cam.project(&(pose * p)).unwrap())
        .collect();
    let r = solve_pnp(&obj, &img, &cam, &PnpOptions::default()).unwrap();
    assert_eq!(r.init, PnpInit::Epnp);
    let (a, t) = pose_distance(&r.camera_from_target, &pose);
    assert!(a < 1e-9 && t < 1e-9, "{a} {t}");
    // The closed form alone (EPnP on normalized points) is already exact without noise.
    let nrm: Vec<_> = img
        .iter()
        .map(|p| cam.pixel_to_normalized(*p).unwrap())
        .collect();
    let e = partloc_handeye::pnp::epnp(&obj, &nrm).unwrap();
    let (a, t) = pose_distance(&e, &pose);
    assert!(a < 1e-8 && t < 1e-8, "{a} {t}");
    // Too few points is an error, not a panic.
    assert!(solve_pnp(&obj[..5], &img[..5], &cam, &PnpOptions::default()).is_err());
}

#[test]
fn result_files_round_trip() {
    let d = noisy(Setup::EyeToHand, 6, Motion::General);
    let r = calibrate_handeye(
        Setup::EyeToHand,
        &d.base_from_tcp,
        &observations(&d),
        &d.camera,
        &HandEyeOptions::default(),
    )
    .unwrap();
    let rec = r.to_record();
    assert_eq!(rec.method, "shah+reprojection");
    let text = partloc_io::robot_poses::handeye_json(&rec);
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["diagnostics"]["per_pose"].as_array().unwrap().len(), 15);
    assert_eq!(v["diagnostics"]["estimates"].as_array().unwrap().len(), 5);
    assert!(
        v["diagnostics"]["leave_one_out"]["max_change_mm"]
            .as_f64()
            .unwrap()
            > 0.0
    );
    assert!(v["std"]["T_tcp_target"]["rotation_deg"].is_array());
    let dir = std::env::temp_dir().join(format!("partloc_handeye_rt_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    partloc_io::robot_poses::write_handeye_json(dir.join("he.json"), &rec).unwrap();
    let back = partloc_io::robot_poses::read_camera_pose(dir.join("he.json")).unwrap();
    let (a, t) = pose_distance(&back, &r.camera_mount);
    assert!(a < 1e-14 && t < 1e-15);
}

#[test]
fn reported_standard_deviations_match_the_scatter() {
    // Corner noise only (the refinement's noise model): the covariance of the joint refinement
    // predicts the spread of the estimates over repeated noise draws.
    let trials = 30;
    let mut errs = Vec::new();
    let mut predicted = [0.0; 2];
    for seed in 0..trials {
        // Same poses every trial, fresh corner noise.
        let base = generate(
            Setup::EyeToHand,
            &SyntheticOptions {
                seed: 77,
                n: 12,
                ..SyntheticOptions::default()
            },
        );
        let mut rng = <rand_pcg::Pcg64 as rand::SeedableRng>::seed_from_u64(seed);
        let obs: Vec<Observation> = base
            .corners
            .iter()
            .map(|c| Observation::Corners {
                object_points: base.object_points.clone(),
                image_points: c
                    .iter()
                    .map(|p| {
                        Point2::new(
                            p.x + 0.5 * partloc_handeye::geometry::gaussian(&mut rng),
                            p.y + 0.5 * partloc_handeye::geometry::gaussian(&mut rng),
                        )
                    })
                    .collect(),
            })
            .collect();
        let opts = HandEyeOptions {
            leave_one_out: false,
            compare_methods: false,
            ..HandEyeOptions::default()
        };
        let r = calibrate_handeye(
            Setup::EyeToHand,
            &base.base_from_tcp,
            &obs,
            &base.camera,
            &opts,
        )
        .unwrap();
        let dt = r.camera_mount.translation.vector - base.z.translation.vector;
        let dw = (r.camera_mount.rotation * base.z.rotation.inverse()).scaled_axis();
        errs.push((dw.x, dt.x));
        let s = r.camera_mount_std.unwrap();
        predicted[0] += s.rotation_rad[0] / trials as f64;
        predicted[1] += s.translation_m[0] / trials as f64;
    }
    let n = errs.len() as f64;
    let sd_rot = (errs.iter().map(|e| e.0 * e.0).sum::<f64>() / n).sqrt();
    let sd_t = (errs.iter().map(|e| e.1 * e.1).sum::<f64>() / n).sqrt();
    eprintln!(
        "camera x: scatter {:.4} deg / {:.4} mm, predicted {:.4} deg / {:.4} mm",
        sd_rot.to_degrees(),
        sd_t * 1e3,
        predicted[0].to_degrees(),
        predicted[1] * 1e3
    );
    // 30 samples: the sample SD is within about +-35 % of the true one (2.7 sigma).
    assert!((sd_rot / predicted[0] - 1.0).abs() < 0.35);
    assert!((sd_t / predicted[1] - 1.0).abs() < 0.35);
}

#[test]
fn garbage_input_is_an_error_not_a_panic() {
    let d = noisy(Setup::EyeToHand, 2, Motion::General);
    let mut robot = d.base_from_tcp.clone();
    robot[3].translation.vector.x = f64::NAN;
    let e = calibrate_handeye(
        Setup::EyeToHand,
        &robot,
        &observations(&d),
        &d.camera,
        &HandEyeOptions::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("robot pose 3"), "{e}");
    let mut obs = observations(&d);
    let mut p = d.camera_from_target[1];
    p.translation.vector.z = f64::INFINITY;
    obs[1] = Observation::TargetPose(p);
    let e = calibrate_handeye(
        Setup::EyeToHand,
        &d.base_from_tcp,
        &obs,
        &d.camera,
        &HandEyeOptions::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("target pose 1"), "{e}");
    // Non-finite corners: that image is skipped with the reason.
    let mut obs = observations(&d);
    if let Observation::Corners { image_points, .. } = &mut obs[0] {
        image_points[5].x = f64::NAN;
    }
    let r = calibrate_handeye(
        Setup::EyeToHand,
        &d.base_from_tcp,
        &obs,
        &d.camera,
        &HandEyeOptions::default(),
    )
    .unwrap();
    assert_eq!(r.diagnostics.skipped[0].0, 0);
    assert!(r.diagnostics.skipped[0].1.contains("non-finite"));
    // Too few poses.
    let e = calibrate_handeye(
        Setup::EyeToHand,
        &d.base_from_tcp[..2],
        &observations(&d)[..2],
        &d.camera,
        &HandEyeOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(e, HandEyeError::TooFewPoses { .. }), "{e}");
    // A camera without a focal length.
    let mut cam = d.camera.clone();
    cam.fx = 0.0;
    let e = calibrate_handeye(
        Setup::EyeToHand,
        &d.base_from_tcp,
        &observations(&d),
        &cam,
        &HandEyeOptions::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("camera: focal lengths"), "{e}");
}

#[test]
fn bundle_with_robot_noise_beats_reprojection_only() {
    // Robot noise dominates (0.02 deg / 0.2 mm per axis vs 0.05 px corners): estimating the
    // robot pose corrections too halves the error, and its standard deviations match the
    // actual errors while the reprojection-only ones are far too small.
    use partloc_handeye::refine::NoiseModel;
    let setup = Setup::EyeInHand;
    let (mut e_plain, mut e_bundle, mut s_plain, mut s_bundle) = (0.0, 0.0, 0.0, 0.0);
    let seeds = 4;
    for seed in 0..seeds {
        let d = generate(
            setup,
            &SyntheticOptions {
                seed,
                n: 12,
                pixel_noise: 0.05,
                robot_noise: (0.02, 2e-4),
                ..SyntheticOptions::default()
            },
        );
        let noise = NoiseModel {
            pixel_sigma: 0.05,
            robot_rotation_rad: 0.02f64.to_radians(),
            robot_translation_m: 2e-4,
        };
        for (nm, e, s) in [
            (None, &mut e_plain, &mut s_plain),
            (Some(noise), &mut e_bundle, &mut s_bundle),
        ] {
            let o = HandEyeOptions {
                leave_one_out: false,
                compare_methods: false,
                noise_model: nm,
                ..HandEyeOptions::default()
            };
            let r = calibrate_handeye(setup, &d.base_from_tcp, &observations(&d), &d.camera, &o)
                .unwrap();
            let (_, t) = pose_distance(&r.camera_mount, &d.x);
            *e += t * t / seeds as f64;
            let st = r.camera_mount_std.unwrap().translation_m;
            *s += st.iter().map(|v| v * v).sum::<f64>() / seeds as f64;
            if nm.is_some() {
                assert_eq!(r.method_label(), "shah+bundle");
            }
        }
    }
    let (e_plain, e_bundle, s_plain, s_bundle) = (
        e_plain.sqrt() * 1e3,
        e_bundle.sqrt() * 1e3,
        s_plain.sqrt() * 1e3,
        s_bundle.sqrt() * 1e3,
    );
    eprintln!(
        "RMS error: reprojection {e_plain:.3} mm (std {s_plain:.3}), bundle {e_bundle:.3} mm (std {s_bundle:.3})"
    );
    assert!(e_bundle < 0.75 * e_plain);
    assert!(s_bundle > 0.5 * e_bundle && s_bundle < 2.0 * e_bundle);
    assert!(s_plain < 0.3 * e_plain);
}

#[test]
fn public_solvers_refuse_non_finite_input() {
    use partloc_handeye::axxb::{self, MotionPair};
    let d = noisy(Setup::EyeToHand, 2, Motion::General);
    let mut a = d.base_from_tcp.clone();
    a[1].translation.vector.y = f64::NAN;
    let b = d.camera_from_target.clone();
    let pairs: Vec<MotionPair> = axxb::motions_for_base_side(&a, &b);
    for f in [axxb::tsai_lenz, axxb::park_martin, axxb::daniilidis] {
        assert!(matches!(f(&pairs), Err(HandEyeError::InvalidInput(_))));
    }
    assert!(partloc_handeye::axzb::shah(&a, &b).is_err());
    assert!(partloc_handeye::axzb::li(&a, &b).is_err());
    let mut rot_nan = d.base_from_tcp.clone();
    rot_nan[2].rotation =
        nalgebra::UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(f64::NAN, 0.0, 0.0, 0.0));
    let s = partloc_handeye::diagnostics::motion_summary(&rot_nan);
    // Returns (no endless eigen-decomposition) with finite numbers.
    assert!(s.rotation_spread_deg.iter().all(|v| v.is_finite()));
    let nan = vec![Point3::new(f64::NAN, 0.0, 0.0); 8];
    let img = vec![Point2::new(1.0, 2.0); 8];
    assert!(partloc_handeye::pnp::epnp(&nan, &[nalgebra::Vector2::new(0.1, 0.2); 8]).is_none());
    assert!(solve_pnp(&nan, &img, &d.camera, &PnpOptions::default()).is_err());
}
