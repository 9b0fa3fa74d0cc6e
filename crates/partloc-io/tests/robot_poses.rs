#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Robot pose files and hand-eye result files.

use nalgebra::{Translation3, UnitQuaternion, Vector3};
use partloc_core::{Isometry3, LengthUnit};
use partloc_io::robot_poses::*;
use partloc_testdata::bench_dir;
use proptest::prelude::*;

/// Rotation angle between two rotations, accurate for small angles (`angle_to` goes through
/// `acos(w)`, which cannot resolve angles below ~2e-8).
fn angle(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    let d = a.inverse() * b;
    2.0 * d.imag().norm().atan2(d.w.abs())
}

fn close(a: &Isometry3, b: &Isometry3, tol: f64) -> bool {
    angle(&a.rotation, &b.rotation) < tol
        && (a.translation.vector - b.translation.vector).norm() < tol
}

fn pose(seed: f64) -> Isometry3 {
    Isometry3::from_parts(
        Translation3::new(0.4 + seed, -0.1 * seed, 0.3),
        UnitQuaternion::from_scaled_axis(Vector3::new(0.3 * seed, -1.2, 2.0)),
    )
}

#[test]
fn handeye_synth_csv_and_json_agree() {
    let Some(b) = bench_dir() else { return };
    let d = b.join("handeye_synth_v1");
    let csv = read_robot_poses(d.join("robot_poses.csv"), None).unwrap();
    let js = read_robot_poses(d.join("robot_poses.json"), None).unwrap();
    assert_eq!(csv.poses.len(), 20);
    assert_eq!(js.poses.len(), 20);
    assert_eq!(csv.format, PoseFormat::T_M_Q_WXYZ);
    assert_eq!(csv.unit, LengthUnit::M);
    assert_eq!(csv.poses[3].index, 3);
    assert_eq!(csv.poses[3].image.as_deref(), Some("images/pose_003.png"));
    for (a, b) in csv.poses.iter().zip(&js.poses) {
        // The CSV holds 9 decimals of the translation and 12 of the quaternion.
        assert!(
            close(&a.base_from_tcp, &b.base_from_tcp, 1e-8),
            "{a:?} vs {b:?}"
        );
    }
    // First row, by hand: 0.424612687,-0.062876735,0.388233437, q = 0.00372.. 0.96684.. 0.05032.. 0.25032..
    let t = csv.poses[0].base_from_tcp.translation.vector;
    assert!((t - Vector3::new(0.424612687, -0.062876735, 0.388233437)).norm() < 1e-12);
}

#[test]
fn abb_millimetres_scalar_first_without_header() {
    let text = "# ABB robtargets\n# format: t_mm,q_wxyz\n0, 424.6, -62.9, 388.2, 0.5, 0.5, -0.5, -0.5\n1, 500, 0, 300, 1, 0, 0, 0\n";
    let p = parse_robot_poses_csv(text, None).unwrap();
    assert_eq!(p.unit, LengthUnit::Mm);
    assert_eq!(p.format, PoseFormat::T_MM_Q_WXYZ);
    let t = p.poses[0].base_from_tcp.translation.vector;
    assert!((t - Vector3::new(0.4246, -0.0629, 0.3882)).norm() < 1e-12);
    let q = partloc_core::transform::wxyz(&p.poses[0].base_from_tcp.rotation);
    assert!((q[0] - 0.5).abs() < 1e-12 && (q[3] + 0.5).abs() < 1e-12);
    // The format argument overrides the file: read as metres + xyzw.
    let p2 = parse_robot_poses_csv(text, Some(PoseFormat::T_M_Q_XYZW)).unwrap();
    assert_eq!(p2.unit, LengthUnit::M);
    assert!((p2.poses[1].base_from_tcp.translation.vector.x - 500.0).abs() < 1e-12);
}

#[test]
fn header_names_give_order_and_unit() {
    // Quaternion columns in ROS order and translations in mm, named.
    let text = "image;x_mm;y_mm;z_mm;qx;qy;qz;qw\na.png;100;200;300;0;0;0.7071067811865476;0.7071067811865476\n";
    let p = parse_robot_poses_csv(text, None).unwrap();
    let r = &p.poses[0].base_from_tcp;
    assert!((r.translation.vector - Vector3::new(0.1, 0.2, 0.3)).norm() < 1e-12);
    assert!((r.rotation.angle() - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    assert!((r.rotation.axis().unwrap().z - 1.0).abs() < 1e-12);
    // A byte-order mark and CRLF line ends (spreadsheet exports) are fine.
    let bom = "\u{feff}index,tx_m,ty_m,tz_m,qw,qx,qy,qz\r\n3,0.1,0.2,0.3,1,0,0,0\r\n";
    let p = parse_robot_poses_csv(bom, None).unwrap();
    assert_eq!(p.poses[0].index, 3);
    // Unit-less names need the unit from somewhere.
    let e = parse_robot_poses_csv("tx,ty,tz,qw,qx,qy,qz\n1,2,3,1,0,0,0\n", None).unwrap_err();
    assert!(e.to_string().contains("unit"), "{e}");
    assert_eq!(e.line, Some(2));
    let ok = parse_robot_poses_csv(
        "tx,ty,tz,qw,qx,qy,qz\n1,2,3,1,0,0,0\n",
        Some(PoseFormat::T_MM_Q_WXYZ),
    )
    .unwrap();
    assert!((ok.poses[0].base_from_tcp.translation.vector.z - 0.003).abs() < 1e-15);
}

#[test]
fn ur_rotation_vectors_and_kuka_abc() {
    // UR: x y z in m, rotation vector in rad. 90 deg about z.
    let h = std::f64::consts::FRAC_PI_2;
    let p = parse_robot_poses_csv(&format!("# format: ur\n0.1 0.2 0.3 0 0 {h}\n"), None).unwrap();
    assert_eq!(p.format, PoseFormat::T_M_ROTVEC);
    let r = p.poses[0].base_from_tcp.rotation;
    assert!((r.angle() - h).abs() < 1e-12 && (r.axis().unwrap().z - 1.0).abs() < 1e-12);
    // KUKA: X Y Z mm, A (about z) B (about y) C (about x) degrees, intrinsic.
    let p = parse_robot_poses_csv(
        "x_mm,y_mm,z_mm,a_deg,b_deg,c_deg\n500,0,400,90,0,180\n",
        None,
    )
    .unwrap();
    assert_eq!(p.format, PoseFormat::T_MM_ZYX_DEG);
    let m = p.poses[0]
        .base_from_tcp
        .rotation
        .to_rotation_matrix()
        .into_inner();
    // Rz(90) Rx(180): x -> y, y -> z x... columns: R e_x = (0, 1, 0), R e_y = (1, 0, 0)... by hand:
    let expect = nalgebra::Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0);
    assert!((m - expect).norm() < 1e-12, "{m}");
    assert!(
        (p.poses[0].base_from_tcp.translation.vector - Vector3::new(0.5, 0.0, 0.4)).norm() < 1e-15
    );
    let js = parse_robot_poses_json(
        r#"[{"t_mm": [500, 0, 400], "abc_deg": [90, 0, 180]}]"#,
        None,
    )
    .unwrap();
    assert!(close(
        &js.poses[0].base_from_tcp,
        &p.poses[0].base_from_tcp,
        1e-12
    ));
    assert_eq!("kuka".parse::<PoseFormat>().unwrap().name(), "t_mm,zyx_deg");
    assert!(
        "t_cm,q_wxyz"
            .parse::<PoseFormat>()
            .unwrap_err()
            .contains("unknown pose format")
    );
}

#[test]
fn matrix_rows() {
    let p = pose(0.7);
    let poses = vec![RobotPose {
        index: 5,
        image: None,
        base_from_tcp: p,
    }];
    let text = robot_poses_csv(&poses, PoseFormat::Matrix);
    let back = parse_robot_poses_csv(&text, None).unwrap();
    assert_eq!(back.format, PoseFormat::Matrix);
    assert_eq!(back.poses[0].index, 5);
    assert!(close(&back.poses[0].base_from_tcp, &p, 1e-11));
    // Headerless 16 values with the format argument.
    let vals: Vec<String> = partloc_core::transform::row_major(&p)
        .iter()
        .map(|v| format!("{v:.15}"))
        .collect();
    let back = parse_robot_poses_csv(&vals.join(","), Some(PoseFormat::Matrix)).unwrap();
    assert!(close(&back.poses[0].base_from_tcp, &p, 1e-12));
}

#[test]
fn errors_name_line_and_field() {
    let text = "index,image,tx_m,ty_m,tz_m,qw,qx,qy,qz\n0,a.png,0.1,0.2,0.3,1,0,0,0\n1,b.png,0.1,zero,0.3,1,0,0,0\n";
    let e = parse_robot_poses_csv(text, None).unwrap_err();
    assert_eq!(e.line, Some(3));
    assert_eq!(e.field.as_deref(), Some("ty"));
    assert!(e.to_string().contains("'zero' is not a number"), "{e}");
    // A quaternion far from unit length (e.g. a wrong column order with degrees) is refused.
    let e = parse_robot_poses_csv("tx_m,ty_m,tz_m,qw,qx,qy,qz\n0,0,0,2,0,0,0\n", None).unwrap_err();
    assert!(e.to_string().contains("not unit length"), "{e}");
    // Path-based errors name the file.
    let dir = std::env::temp_dir().join(format!("partloc_io_poses_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("bad.csv");
    std::fs::write(&f, text).unwrap();
    let e = read_robot_poses(&f, None).unwrap_err().to_string();
    assert!(
        e.contains("bad.csv") && e.contains("line 3") && e.contains("'ty'"),
        "{e}"
    );
    let e = read_robot_poses(dir.join("poses.xml"), None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("poses.xml"), "{e}");
    // JSON errors name the pose and field.
    let e = parse_robot_poses_json(r#"{"poses": [{"t_m": [0,0,0], "q_wxyz": [1,0,0,0]}, {"t_m": [0,0], "q_wxyz": [1,0,0,0]}]}"#, None).unwrap_err();
    assert!(
        e.to_string().contains("pose 1") && e.field.as_deref() == Some("t_m"),
        "{e}"
    );
    let e = parse_robot_poses_json(
        "{\"poses\": [\n{\"t_m\": [0,0,0],\n \"q_wxyz\": [1,0,0,0]},,]}",
        None,
    )
    .unwrap_err();
    assert!(e.line.is_some(), "{e}");
}

#[test]
fn yaml_ros_style_and_stated_format() {
    let text = "format: t_mm,q_xyzw\nposes:\n  - {t: [100, 0, 0], q: [0, 0, 0, 1]}\n  - position: {x: 0.5, y: 0.1, z: 0.2}\n    orientation: {x: 0, y: 0, z: 0, w: 1}\n    t_m: [0.5, 0.1, 0.2]\n";
    let p = parse_robot_poses_yaml(text, None).unwrap();
    assert_eq!(p.poses.len(), 2);
    assert!((p.poses[0].base_from_tcp.translation.vector.x - 0.1).abs() < 1e-15);
    // The pose-level name "position" is unit-less; the file format (mm) applies to it too.
    assert!((p.poses[1].base_from_tcp.translation.vector.x - 0.0005).abs() < 1e-15);
    let list = "- t_m: [1, 2, 3]\n  q_xyzw: [0, 0, 1, 0]\n";
    let p = parse_robot_poses_yaml(list, None).unwrap();
    assert!((p.poses[0].base_from_tcp.rotation.angle() - std::f64::consts::PI).abs() < 1e-12);
    let e = parse_robot_poses_yaml("- t: [1, 2, 3]\n  q: [1, 0, 0, 0]\n", None).unwrap_err();
    assert!(e.to_string().contains("unit"), "{e}");
}

fn record(setup: &str) -> HandEyeRecord {
    HandEyeRecord {
        setup: setup.into(),
        camera_mount: pose(0.3),
        target_mount: pose(-0.4),
        camera_mount_std: Some(PoseStdRecord {
            rotation_rad: [1e-4, 2e-4, 3e-4],
            translation_m: [1e-4, 1e-4, 2e-4],
        }),
        target_mount_std: None,
        method: "shah+reprojection".into(),
        diagnostics: serde_json::json!({"reprojection_rms_px": 0.2}),
    }
}

#[test]
fn handeye_json_and_ros_yaml_round_trip() {
    let r = record("eye_to_hand");
    let text = handeye_json(&r);
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    // 4x4 row-major, p_base = T_base_camera p_camera: last column is the camera position.
    let t = &v["T_base_camera"];
    assert!((t[0][3].as_f64().unwrap() - r.camera_mount.translation.x).abs() < 1e-15);
    assert_eq!(t[3][3].as_f64(), Some(1.0));
    assert!(v["T_tcp_target"].is_array());
    assert!(
        v["std"]["T_base_camera"]["translation_mm"][2]
            .as_f64()
            .unwrap()
            > 0.19
    );
    let f = parse_handeye(&text).unwrap();
    assert!(close(&f.camera_mount, &r.camera_mount, 1e-14));
    assert!(close(&f.target_mount.unwrap(), &r.target_mount, 1e-14));

    let yaml = handeye_ros_yaml(&r, &RosFrames::default());
    assert!(
        yaml.contains("eye_on_hand: false")
            && yaml.contains("tracking_base_frame: camera_color_optical_frame")
    );
    let f = parse_handeye(&yaml).unwrap();
    assert!(close(&f.camera_mount, &r.camera_mount, 1e-9), "{yaml}");

    let dir = std::env::temp_dir().join(format!("partloc_io_he_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    write_handeye_json(dir.join("he.json"), &r).unwrap();
    write_handeye_ros_yaml(dir.join("he.yaml"), &r, &RosFrames::default()).unwrap();
    assert!(close(
        &read_camera_pose(dir.join("he.json")).unwrap(),
        &r.camera_mount,
        1e-14
    ));
    assert!(close(
        &read_camera_pose(dir.join("he.yaml")).unwrap(),
        &r.camera_mount,
        1e-9
    ));

    // Eye-in-hand: other keys, and no fixed camera pose.
    let r = record("eye_in_hand");
    let text = handeye_json(&r);
    assert!(text.contains("\"T_tcp_camera\"") && text.contains("\"T_base_target\""));
    write_handeye_json(dir.join("eih.json"), &r).unwrap();
    let e = read_camera_pose(dir.join("eih.json"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("eye-in-hand") && e.contains("eih.json"), "{e}");
}

#[test]
fn reads_ground_truth_camera_pose() {
    let Some(b) = bench_dir() else { return };
    let p = read_camera_pose(b.join("handeye_synth_v1/ground_truth.json")).unwrap();
    assert!((p.translation.vector - Vector3::new(1.0, 0.12, 0.55)).norm() < 1e-12);
    let q = partloc_core::transform::wxyz(&p.rotation);
    assert!((q[0] - 0.30701964007954957).abs() < 1e-9 && (q[1] + 0.5702217610363131).abs() < 1e-9);
}

proptest! {
    #[test]
    fn csv_formats_round_trip(a in -3.0f64..3.0, b in -3.0f64..3.0, c in -3.0f64..3.0,
                              x in -2.0f64..2.0, y in -2.0f64..2.0, z in -2.0f64..2.0, k in 0usize..9) {
        let p = Isometry3::new(Vector3::new(x, y, z), Vector3::new(a, b, c));
        let f = PoseFormat::all()[k];
        let poses = vec![RobotPose { index: 0, image: Some("i.png".into()), base_from_tcp: p }];
        let back = parse_robot_poses_csv(&robot_poses_csv(&poses, f), None).unwrap();
        prop_assert!(close(&back.poses[0].base_from_tcp, &p, 1e-8));
        prop_assert_eq!(back.poses[0].image.as_deref(), Some("i.png"));
        prop_assert_eq!(back.format, f);
        // The same numbers without a header, with the format argument.
        let text = robot_poses_csv(&poses, f);
        let body: Vec<String> = text.lines().skip(2).map(|l| {
            let mut fields: Vec<&str> = l.split(',').collect();
            fields.remove(1); // the image name
            fields.join(",")
        }).collect();
        let back = parse_robot_poses_csv(&body.join("\n"), Some(f)).unwrap();
        prop_assert!(close(&back.poses[0].base_from_tcp, &p, 1e-8));
        let parsed: PoseFormat = f.name().parse().unwrap();
        prop_assert_eq!(parsed, f);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]
    /// Arbitrary text never panics any parser.
    #[test]
    fn parsers_never_panic(text in "[ -~\n]{0,200}") {
        let _ = parse_robot_poses_csv(&text, None);
        let _ = parse_robot_poses_csv(&text, Some(PoseFormat::T_MM_Q_WXYZ));
        let _ = parse_robot_poses_json(&text, None);
        let _ = parse_robot_poses_yaml(&text, None);
        let _ = parse_handeye(&text);
    }

    /// Number-like rows with any count of fields never panic either.
    #[test]
    fn numeric_rows_never_panic(vals in proptest::collection::vec(-1e6f64..1e6, 0..20), k in 0usize..9) {
        let row: Vec<String> = vals.iter().map(|v| v.to_string()).collect();
        let _ = parse_robot_poses_csv(&row.join(","), Some(PoseFormat::all()[k]));
        let _ = parse_robot_poses_csv(&format!("tx_m,ty_m,tz_m,qw,qx,qy,qz\n{}", row.join(",")), None);
    }
}
