#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Real data of the 2019 CTU thesis (`shared/data/handeye`): the repeatability series reproduce
//! the means and standard deviations of thesis Tables 6.3-6.6, and the published transforms
//! convert and invert consistently.

use nalgebra::{Matrix3, Matrix4, Vector3};
use partloc_core::Isometry3;
use partloc_core::transform::{isometry_from_row_major, row_major};
use partloc_handeye::chain::pose_statistics;
use partloc_handeye::frames::FrameGraph;
use partloc_handeye::geometry::{nearest_rotation, rotation_distance};
use partloc_testdata::data_dir;
use serde_json::Value;

fn yaml(dir: &std::path::Path) -> Value {
    serde_saphyr::from_str(
        &std::fs::read_to_string(dir.join("handeye/reference_transforms.yaml")).unwrap(),
    )
    .unwrap()
}

/// `(series, base_from_camera)` per row, read with the partloc pose reader (columns
/// `x_m y_m z_m qx qy qz qw`, quaternion order from the names) plus the `series` column.
fn series(dir: &std::path::Path, camera: &str) -> Vec<(String, Isometry3)> {
    let path = dir.join(format!("handeye/{camera}_repeatability.csv"));
    let poses = partloc_io::robot_poses::read_robot_poses(&path, None).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let names: Vec<String> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().to_string())
        .collect();
    assert_eq!(names.len(), poses.poses.len());
    names.into_iter().zip(poses.transforms()).collect()
}

/// One unit of the last printed decimal of a number (its shortest representation): the thesis
/// rounds some values and truncates others (D435 mean z 0.3244416 is printed 0.324441).
fn half_last_digit(v: f64) -> f64 {
    let s = format!("{v}");
    let decimals = s.split('.').nth(1).map_or(0, str::len) as i32;
    10f64.powi(-decimals) + 1e-12
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn matrix_rows(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().flat_map(floats).collect()
}

#[test]
fn repeatability_tables_6_3_to_6_6() {
    let Some(dir) = data_dir() else { return };
    let y = yaml(&dir);
    let table = &y["thesis_reported"]["repeatability_translation_m"];
    for (camera, key, name, take) in [
        // The thesis' Table 6.3 uses the first 12 of the 21 Astra constant-orientation samples
        // (mean and sample SD of samples 1-12 reproduce it to the printed digits; all 21 give a
        // mean x of 1.1997 and SD x of 23 mm).
        (
            "astra",
            "astra_constant_orientation",
            "constant_orientation",
            12,
        ),
        ("astra", "astra_tilting", "tilting", usize::MAX),
        (
            "d435",
            "d435_constant_orientation",
            "constant_orientation",
            usize::MAX,
        ),
        ("d435", "d435_tilting", "tilting", usize::MAX),
    ] {
        let poses: Vec<Isometry3> = series(&dir, camera)
            .into_iter()
            .filter(|(s, _)| s == name)
            .map(|(_, p)| p)
            .take(take)
            .collect();
        let st = pose_statistics(&poses);
        let mean = floats(&table[key]["mean"]);
        let sd = floats(&table[key]["sd"]);
        eprintln!(
            "{key}: n {} mean {:?} sd {:?} (thesis {mean:?} {sd:?})",
            st.count, st.mean_position_m, st.position_sd_m
        );
        for k in 0..3 {
            // Equal to the printed digits (means 4-6 decimals, SDs 6; sample SD, divisor n - 1).
            assert!(
                (st.mean_position_m[k] - mean[k]).abs() <= half_last_digit(mean[k]),
                "{key} mean[{k}] {} vs {}",
                st.mean_position_m[k],
                mean[k]
            );
            assert!(
                (st.position_sd_m[k] - sd[k]).abs() <= half_last_digit(sd[k]),
                "{key} sd[{k}] {} vs {}",
                st.position_sd_m[k],
                sd[k]
            );
        }
        // Plausibility (data README): Astra ~ (1.19, 0.12, 0.54) m, D435 ~ (1.22, 0.10-0.12, 0.32) m.
        let expect = if camera == "astra" {
            [1.19, 0.12, 0.54]
        } else {
            [1.22, 0.11, 0.32]
        };
        for k in 0..3 {
            assert!((st.mean_position_m[k] - expect[k]).abs() < 0.015);
        }
        // The orientation is stable to a fraction of a degree over the moves.
        assert!(
            st.rotation_max_deg < 1.0,
            "{key}: {} deg",
            st.rotation_max_deg
        );
    }
}

#[test]
fn printed_rotations_match_the_series_and_the_d435_sign_error_is_caught() {
    let Some(dir) = data_dir() else { return };
    let y = yaml(&dir);
    let rep = &y["thesis_reported"];
    for (camera, key, name, take) in [
        (
            "astra",
            "astra_constant_orientation",
            "constant_orientation",
            12,
        ),
        ("astra", "astra_tilting", "tilting", usize::MAX),
        ("d435", "d435_tilting", "tilting", usize::MAX),
    ] {
        let poses: Vec<Isometry3> = series(&dir, camera)
            .into_iter()
            .filter(|(s, _)| s == name)
            .map(|(_, p)| p)
            .take(take)
            .collect();
        let st = pose_statistics(&poses);
        let v = matrix_rows(&rep[key]); // 3x4
        let r = Matrix3::new(v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10]);
        assert!(r.determinant() > 0.99, "{key} det {}", r.determinant());
        let printed = nearest_rotation(&r);
        let ang = rotation_distance(&printed, &st.mean.rotation).to_degrees();
        eprintln!("{key}: printed rotation vs series mean {ang:.3} deg");
        // Printed with 3 decimals (and the thesis' result is one sample or its own average).
        assert!(ang < 1.5, "{key}: {ang} deg");
        let t = Vector3::new(v[3], v[7], v[11]);
        assert!((t - st.mean.translation.vector).norm() < 0.03);
    }
    // D435 constant orientation as printed: det = -1 (its first column is then not orthogonal
    // to the others either), refused by the matrix conversion; with the sign of
    // R10 corrected (+0.999, as logged in d435_2019_05_02) it is a rotation close to the log.
    let v = matrix_rows(&rep["d435_constant_orientation"]);
    let mut m = [0.0; 16];
    m[..12].copy_from_slice(&v);
    m[15] = 1.0;
    let e = isometry_from_row_major(&m).unwrap_err();
    assert!(
        e.contains("not orthonormal") || e.contains("determinant -1"),
        "{e}"
    );
    let r = Matrix3::new(v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10]);
    assert!((r.determinant() + 1.0).abs() < 0.01);
    m[4] = -m[4];
    let fixed = nearest_rotation(&Matrix3::new(
        m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10],
    ));
    let logged = isometry_from_row_major(&{
        let mut a = [0.0; 16];
        a.copy_from_slice(&matrix_rows(
            &y["other_results_in_code"]["d435_2019_05_02"]["matrix"],
        ));
        a
    })
    .unwrap();
    let ang = rotation_distance(&fixed, &logged.rotation).to_degrees();
    eprintln!("d435 constant orientation (sign fixed) vs logged d435_2019_05_02: {ang:.3} deg");
    assert!(ang < 0.5);
}

#[test]
fn published_transforms_convert_and_invert_consistently() {
    let Some(dir) = data_dir() else { return };
    let y = yaml(&dir);
    let mut checked = 0;
    for group in ["applied_to_published_clouds", "other_results_in_code"] {
        for (name, entry) in y[group].as_object().unwrap() {
            let v = matrix_rows(&entry["matrix"]);
            let mut a = [0.0; 16];
            a.copy_from_slice(&v);
            let base_from_camera = isometry_from_row_major(&a).unwrap();
            // Back to a matrix: equal to the printed one up to its rounding (7-8 digits; the
            // projection onto SO(3) moves entries by about |R^T R - I|).
            let back = row_major(&base_from_camera);
            let diff = back
                .iter()
                .zip(&a)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max);
            assert!(diff < 2e-6, "{name}: {diff}");
            // Inversion: camera_from_base * base_from_camera = identity, and the inverse
            // matrix is [R^T, -R^T t].
            let inv = base_from_camera.inverse();
            let id = (inv * base_from_camera).to_homogeneous() - Matrix4::identity();
            assert!(id.norm() < 1e-14);
            let r = base_from_camera.rotation.to_rotation_matrix().into_inner();
            let t = base_from_camera.translation.vector;
            assert!((inv.translation.vector + r.transpose() * t).norm() < 1e-14);
            // The camera looks down at the table in front of the robot (optical z has a
            // negative base-z component) and sits 0.9-1.3 m in front of the base.
            let optical_z_in_base = r.column(2);
            assert!(optical_z_in_base.z < -0.2, "{name}: {optical_z_in_base:?}");
            assert!(t.x > 0.9 && t.x < 1.3, "{name}");
            // Frame graph: base -> camera and back.
            let mut g = FrameGraph::new();
            g.add_transform("base", "camera", base_from_camera).unwrap();
            let p_cam = nalgebra::Point3::new(0.1, -0.2, 0.8);
            let p_base = g.lookup("base", "camera").unwrap() * p_cam;
            let p_back = g.lookup("camera", "base").unwrap() * p_base;
            assert!((p_back - p_cam).norm() < 1e-14);
            checked += 1;
        }
    }
    assert_eq!(checked, 5);
    // The thesis' tool frame: rotation [[0,0,1],[0,-1,0],[1,0,0]] is a proper rotation (180 deg
    // about (x + z)/sqrt 2).
    let tf = &y["calibration_target"]["tool_frame_on_left_arm"];
    let v = matrix_rows(&tf["rotation"]);
    let r = Matrix3::from_row_slice(&v);
    assert!((r.determinant() - 1.0).abs() < 1e-15);
    let q = nearest_rotation(&r);
    assert!((q.angle() - std::f64::consts::PI).abs() < 1e-12);
    let axis = q.axis().unwrap().into_inner();
    assert!((axis.x.abs() - 0.5f64.sqrt()).abs() < 1e-12 && axis.y.abs() < 1e-12);
}
