//! The sensor position of a scan as users have it: the real D415 x-sweep scene with its invalid
//! points removed (as ROS drivers deliver clouds), with and without a PCD `VIEWPOINT`, with
//! `--viewpoint`, with `--camera-pose`, and moved into the camera frame, gives the pose found in
//! the recorder's own file, and so does its segmented object cloud; without any way to know the
//! sensor's position nothing is found and stderr says why, once.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::partloc;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};
use partloc_core::{Point3f, PointCloud};
use partloc_io::pcd::{PcdEncoding, write_pcd};
use partloc_testdata::data_dir;
use std::path::{Path, PathBuf};

/// `base_from_camera` of the thesis's D415 (`handeye/reference_transforms.yaml`,
/// `d415_2019_05_17`), re-orthonormalized: the transform multiplied into the published clouds.
fn base_from_camera() -> Isometry3<f64> {
    let m = nalgebra::Matrix3::new(
        0.03038076,
        0.63332156,
        -0.77329219,
        0.99951984,
        -0.02396364,
        0.01964262,
        -0.0060908,
        -0.77351765,
        -0.63374549,
    );
    let r = nalgebra::Rotation3::from_matrix(&m);
    Isometry3::from_parts(
        Translation3::new(0.9637014, 0.02123857, 0.33466165),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("partloc_cli_{name}_{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The recorded scene without its invalid points (all at the camera origin in the file).
fn without_invalid_points(data: &Path) -> PointCloud {
    let path = data.join("clouds/d415_x_sweep/scene_1_base_link.pcd");
    let cloud = partloc_io::read_cloud(&path).unwrap();
    let origin = base_from_camera().translation.vector.cast::<f32>();
    let keep: Vec<Point3f> = cloud
        .points
        .iter()
        .filter(|p| (p.coords - origin).norm() > 1e-5)
        .copied()
        .collect();
    assert!(
        keep.len() + 40_000 < cloud.len(),
        "invalid points not found"
    );
    PointCloud::from_points(keep)
}

/// `locate --json` of template1 on `scene` with `extra` arguments: the JSON and stderr.
fn locate(data: &Path, scene: &Path, extra: &[&str]) -> (serde_json::Value, String) {
    let out = partloc()
        .args(["locate", "--json", "--no-timings", "--model"])
        .arg(data.join("clouds/d415_templates/template1.ply"))
        .arg("--scene")
        .arg(scene)
        .args(extra)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "{err}");
    (serde_json::from_slice(&out.stdout).unwrap(), err)
}

fn pose(v: &serde_json::Value, key: &str) -> Isometry3<f64> {
    let m = &v[key]["matrix"];
    let m = nalgebra::Matrix4::from_fn(|r, c| m[r][c].as_f64().unwrap());
    let r = nalgebra::Rotation3::from_matrix(&m.fixed_view::<3, 3>(0, 0).into_owned());
    Isometry3::from_parts(
        Translation3::from(m.fixed_view::<3, 1>(0, 3).into_owned()),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

/// Translation (mm) and rotation (deg) between two poses.
fn difference(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    let d = a.inverse() * b;
    (
        (a.translation.vector - b.translation.vector).norm() * 1e3,
        d.rotation.angle().to_degrees(),
    )
}

#[test]
fn scans_without_the_recorders_invalid_points_give_the_same_pose() {
    let Some(data) = data_dir() else { return };
    let dir = temp_dir("viewpoint");
    let (reference, _) = locate(
        &data,
        &data.join("clouds/d415_x_sweep/scene_1_base_link.pcd"),
        &[],
    );
    assert_eq!(reference["found"], true);
    let truth = pose(&reference, "pose");
    let camera = base_from_camera();

    // No record of the sensor: refused, said once, with the way out.
    let bare = without_invalid_points(&data);
    let bare_path = dir.join("bare.pcd");
    write_pcd(&bare_path, &bare, PcdEncoding::Binary).unwrap();
    let (v, err) = locate(&data, &bare_path, &[]);
    assert_eq!(v["found"], false, "a pose from a guessed viewpoint");
    assert_eq!(v["verdict"], "not_found");
    assert!(
        v["reasons"]
            .as_array()
            .unwrap()
            .iter()
            .any(|r| r == "viewpoint_known"),
        "{v}"
    );
    for c in v["candidates"].as_array().unwrap() {
        let refused: Vec<&str> = c["refused_by"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| e.as_str().unwrap())
            .collect();
        assert!(refused.contains(&"viewpoint_known"), "{refused:?}");
    }
    assert!(
        v["viewpoint_warning"]
            .as_str()
            .unwrap()
            .contains("--viewpoint")
    );
    assert_eq!(
        err.matches("sensor position is unknown").count(),
        1,
        "{err}"
    );

    // The same points with the sensor given: by flag, by the file's VIEWPOINT, by the hand-eye
    // result of the camera. The same points and viewpoint as the recorder's file: the same pose.
    let t = camera.translation.vector;
    let flag = format!("{},{},{}", t.x, t.y, t.z);
    let mut recorded = bare.clone();
    recorded.sensor_origin = Some(Point3::from(t));
    let recorded_path = dir.join("recorded.pcd");
    write_pcd(&recorded_path, &recorded, PcdEncoding::Binary).unwrap();
    let q = camera.rotation;
    let handeye = dir.join("handeye.yaml");
    std::fs::write(
        &handeye,
        format!(
            "eye_on_hand: false\ntransformation: {{x: {}, y: {}, z: {}, qx: {}, qy: {}, qz: {}, qw: {}}}\n",
            t.x, t.y, t.z, q.i, q.j, q.k, q.w
        ),
    )
    .unwrap();
    let handeye_arg = handeye.to_str().unwrap();
    for (label, scene, extra) in [
        (
            "--viewpoint",
            &bare_path,
            vec!["--viewpoint", flag.as_str()],
        ),
        ("PCD VIEWPOINT", &recorded_path, vec![]),
        (
            "--camera-pose",
            &bare_path,
            vec!["--camera-pose", handeye_arg],
        ),
    ] {
        let (v, err) = locate(&data, scene, &extra);
        assert_eq!(v["found"], true, "{label}: {err}");
        assert!(v.get("viewpoint_warning").is_none(), "{label}: {v}");
        let (dt, dr) = difference(&truth, &pose(&v, "pose"));
        assert!(dt < 0.01 && dr < 0.01, "{label}: {dt:.4} mm, {dr:.4} deg");
    }

    // Moved into the camera frame: the sensor at the origin. The voxel grid now lies along the
    // camera's axes, so the scan is sampled anew: the same pose within a tenth of the 3 mm
    // inlier distance and a quarter degree.
    let mut in_camera = bare.clone();
    in_camera.transform(&camera.inverse());
    let camera_path = dir.join("camera_frame.pcd");
    write_pcd(&camera_path, &in_camera, PcdEncoding::Binary).unwrap();
    let (v, err) = locate(&data, &camera_path, &["--camera-pose", handeye_arg]);
    assert_eq!(v["found"], true, "{err}");
    assert_eq!(v["viewpoint_source"], "origin (camera frame)");
    let (dt, dr) = difference(&truth, &(camera * pose(&v, "pose")));
    assert!(
        dt < 0.3 && dr < 0.25,
        "camera frame: {dt:.3} mm, {dr:.3} deg"
    );
    let (dt, dr) = difference(&truth, &pose(&v, "pose_base"));
    assert!(dt < 0.3 && dr < 0.25, "pose_base: {dt:.3} mm, {dr:.3} deg");

    // The recorder's own segmented object cloud (pass-through and plane removal: the relay and a
    // few stray points, its side face now the dominant plane, no table): with the camera's pose
    // the same pose, within the sampling of a cloud of 4217 points (measured: 0.59 mm,
    // 0.60 deg).
    let object = data.join("clouds/d415_x_sweep/scene_1_object.pcd");
    let (v, err) = locate(&data, &object, &["--camera-pose", handeye_arg]);
    assert_eq!(v["found"], true, "segmented object cloud: {err}");
    let (dt, dr) = difference(&truth, &pose(&v, "pose_base"));
    assert!(
        dt < 1.0 && dr < 1.0,
        "segmented object cloud: {dt:.3} mm, {dr:.3} deg"
    );
    std::fs::remove_dir_all(&dir).ok();
}
