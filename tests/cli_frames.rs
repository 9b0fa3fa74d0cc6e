//! `partloc frames`: rotation conversions round trip through every representation, chains
//! compose and invert as the matrices do, result files serve as transforms, bad input fails
//! clearly.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::partloc;
use nalgebra::{Matrix4, UnitQuaternion, Vector3};
use partloc_core::Isometry3;
use std::process::Output;

fn run_ok(args: &[&str]) -> String {
    let out = partloc().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "partloc {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

fn run_err(args: &[&str]) -> String {
    let out: Output = partloc().args(args).output().unwrap();
    assert!(!out.status.success(), "partloc {args:?} should fail");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn numbers(s: &str) -> Vec<f64> {
    s.split(|c: char| c == ',' || c == '[' || c == ']' || c.is_whitespace())
        .filter(|v| !v.is_empty())
        .map(|v| v.parse().unwrap())
        .collect()
}

/// The numbers after `key:` on its line of a `frames` report.
fn field(out: &str, key: &str) -> Vec<f64> {
    let line = out
        .lines()
        .find(|l| l.trim_start().starts_with(&format!("{key}:")))
        .unwrap_or_else(|| panic!("no {key} in\n{out}"));
    numbers(line.split_once(':').unwrap().1)
}

/// The 4x4 matrix of a `--format matrix` report.
fn matrix(out: &str) -> Matrix4<f64> {
    let v: Vec<f64> = out
        .lines()
        .filter(|l| l.trim_start().starts_with('['))
        .flat_map(numbers)
        .collect();
    assert_eq!(v.len(), 16, "{out}");
    Matrix4::from_row_slice(&v)
}

fn quat(v: &[f64]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(v[0], v[1], v[2], v[3]))
}

#[test]
fn conversions_round_trip_through_every_representation() {
    let q0 = UnitQuaternion::from_euler_angles(0.3, -0.7, 2.1);
    let c = q0.as_ref().coords;
    let wxyz = format!("{},{},{},{}", c[3], c[0], c[1], c[2]);
    // (output representation, the input flag that reads it back)
    let pairs = [
        ("quat-xyzw", "--quat-xyzw"),
        ("rpy", "--rpy"),
        ("rpy-deg", "--rpy-deg"),
        ("zyx-deg", "--zyx-deg"),
        ("xyz-deg", "--xyz-deg"),
        ("rotvec", "--rotvec"),
        ("axis-angle", "--axis-angle-deg"),
        ("matrix", "--matrix"),
    ];
    for (to, back) in pairs {
        let out = run_ok(&["frames", "convert", "--quat-wxyz", &wxyz, "--to", to]);
        let values = numbers(&out)
            .iter()
            .map(|v| format!("{v}"))
            .collect::<Vec<_>>()
            .join(",");
        let again = run_ok(&[
            "frames",
            "convert",
            &format!("{back}={values}"),
            "--to",
            "quat-wxyz",
        ]);
        let q = quat(&numbers(&again));
        // Outputs carry 12 decimals.
        assert!(q.angle_to(&q0) < 1e-9, "{to}: {out} -> {again}");
    }
    // Known values: 90 deg about z.
    let out = run_ok(&[
        "frames",
        "convert",
        "--quat-wxyz",
        "0.7071068,0,0,0.7071068",
        "--to",
        "rpy-deg",
    ]);
    let e = numbers(&out);
    assert!(
        e[0].abs() < 1e-9 && e[1].abs() < 1e-9 && (e[2] - 90.0).abs() < 1e-4,
        "{out}"
    );
    // KUKA A B C is rpy reversed.
    let out = run_ok(&[
        "frames",
        "convert",
        "--rpy-deg=-10,20,30",
        "--to",
        "zyx-deg",
    ]);
    let e = numbers(&out);
    assert!((e[0] - 30.0).abs() < 1e-9 && (e[1] - 20.0).abs() < 1e-9 && (e[2] + 10.0).abs() < 1e-9);
    let err = run_err(&["frames", "convert", "--quat-wxyz", "1,0,0", "--to", "rpy"]);
    assert!(err.contains("needs 4 values"), "{err}");
    let err = run_err(&["frames", "convert", "--quat-wxyz", "2,0,0,0"]);
    assert!(err.contains("not unit length"), "{err}");
}

#[test]
fn chains_compose_and_invert_like_matrices() {
    let base_from_camera = Isometry3::from_parts(
        Vector3::new(1.0, 0.12, 0.55).into(),
        UnitQuaternion::from_euler_angles(-2.1, 0.04, 1.73),
    );
    let camera_from_part = Isometry3::from_parts(
        Vector3::new(0.1, 0.2, 0.3).into(),
        UnitQuaternion::from_euler_angles(0.2, -0.3, 0.4),
    );
    let spec = |t: &Isometry3| {
        let v = t.translation.vector;
        let c = t.rotation.as_ref().coords;
        format!(
            "t={},{},{};q_xyzw={},{},{},{}",
            v.x, v.y, v.z, c[0], c[1], c[2], c[3]
        )
    };
    let tf1 = format!("base:camera={}", spec(&base_from_camera));
    let tf2 = format!("camera:part={}", spec(&camera_from_part));
    let out = run_ok(&[
        "frames",
        "--tf",
        &tf1,
        "--tf",
        &tf2,
        "--query",
        "base:part",
        "--query",
        "part:base",
        "--format",
        "matrix",
    ]);
    let (first, second) = out.split_once("T_part_base").unwrap();
    let expect = (base_from_camera * camera_from_part).to_homogeneous();
    assert!((matrix(first) - expect).norm() < 1e-8, "{out}");
    assert!(
        (matrix(second) * expect - Matrix4::identity()).norm() < 1e-8,
        "{out}"
    );
    assert!(out.contains("chain base <- camera <- part"), "{out}");
    // The quaternion and rpy forms describe the same transform.
    let out = run_ok(&["frames", "--tf", &tf1, "--tf", &tf2, "--query", "part:base"]);
    let inv = (base_from_camera * camera_from_part).inverse();
    let t = field(&out, "t_m");
    assert!((Vector3::new(t[0], t[1], t[2]) - inv.translation.vector).norm() < 1e-9);
    assert!(quat(&field(&out, "q_wxyz")).angle_to(&inv.rotation) < 1e-9);
    let rpy = field(&out, "rpy_deg");
    let q = UnitQuaternion::from_euler_angles(
        rpy[0].to_radians(),
        rpy[1].to_radians(),
        rpy[2].to_radians(),
    );
    assert!(q.angle_to(&inv.rotation) < 1e-9);
    // Millimetres and degrees read as metres and radians.
    let out = run_ok(&[
        "frames",
        "--tf",
        "a:b=t_mm=100,-200,300;zyx_deg=90,0,0",
        "--format",
        "quat",
    ]);
    let t = field(&out, "t_m");
    assert!((t[0] - 0.1).abs() < 1e-12 && (t[1] + 0.2).abs() < 1e-12 && (t[2] - 0.3).abs() < 1e-12);
    let q = quat(&field(&out, "q_wxyz"));
    assert!(
        q.angle_to(&UnitQuaternion::from_euler_angles(
            0.0,
            0.0,
            std::f64::consts::FRAC_PI_2
        )) < 1e-12
    );
}

#[test]
fn result_files_serve_as_transforms() {
    let dir = std::env::temp_dir().join(format!("partloc_cli_frames_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let yaml = dir.join("handeye.yaml");
    std::fs::write(
        &yaml,
        "parameters:\n  eye_on_hand: false\ntransformation:\n  x: 1.0\n  y: 0.5\n  z: 0.25\n  \
         qx: 0.0\n  qy: 0.0\n  qz: 0.7071067811865476\n  qw: 0.7071067811865476\n",
    )
    .unwrap();
    let tf = format!("base:camera={}", yaml.display());
    let out = run_ok(&[
        "frames",
        "--tf",
        &tf,
        "--query",
        "camera:base",
        "--format",
        "quat",
    ]);
    // camera_from_base = inverse of (t = (1, 0.5, 0.25), 90 deg about z).
    let t = field(&out, "t_m");
    assert!(
        (t[0] + 0.5).abs() < 1e-9 && (t[1] - 1.0).abs() < 1e-9 && (t[2] + 0.25).abs() < 1e-9,
        "{out}"
    );
    let err = run_err(&[
        "frames",
        "--tf",
        &format!("{tf}#target"),
        "--query",
        "base:camera",
    ]);
    assert!(err.contains("no target mounting"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_frames_input_fails_clearly() {
    let err = run_err(&["frames", "--tf", "a:b=t=1,2,3", "--query", "a:c"]);
    assert!(err.contains("unknown frame 'c'"), "{err}");
    let err = run_err(&[
        "frames",
        "--tf",
        "a:b=t=1,2,3",
        "--tf",
        "c:d=identity",
        "--query",
        "a:d",
    ]);
    assert!(err.contains("no chain"), "{err}");
    let err = run_err(&[
        "frames",
        "--tf",
        "a:b=t=1,2,3",
        "--tf",
        "b:c=identity",
        "--tf",
        "a:c=identity",
    ]);
    assert!(err.contains("already connected"), "{err}");
    let err = run_err(&["frames", "--tf", "a:b=rpy=1,2,3;q_wxyz=1,0,0,0"]);
    assert!(err.contains("two rotations"), "{err}");
    let err = run_err(&["frames", "--tf", "ab=t=1,2,3"]);
    assert!(err.contains("A:B"), "{err}");
    let err = run_err(&["frames", "--tf", "a:b=no_such_file.json"]);
    assert!(err.contains("neither an inline transform"), "{err}");
    let err = run_err(&[
        "frames",
        "--tf",
        "a:b=matrix=1,0,0,0,0,1,0,0,0,0,-1,0,0,0,0,1",
    ]);
    assert!(err.contains("reflection"), "{err}");
    let err = run_err(&["frames"]);
    assert!(err.contains("no transform given"), "{err}");
}
