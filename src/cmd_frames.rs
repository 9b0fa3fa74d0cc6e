//! `partloc frames`: compose, invert and convert rigid transforms between named frames.

use anyhow::{Context, Result, bail};
use nalgebra::{UnitQuaternion, Vector3};
use partloc_core::Isometry3;
use partloc_handeye::frames::{
    Euler, FrameGraph, axis_and_angle, euler_from_rotation, isometry_from_row_major,
    quaternion_from_wxyz, quaternion_from_xyzw, rotation_from_axis_and_angle, rotation_from_euler,
    row_major, wxyz, xyzw,
};
use std::path::Path;

const TRANSFORM_HELP: &str = "\
TRANSFORMS
  --tf PARENT:CHILD=SPEC adds T_PARENT_CHILD = PARENT_from_CHILD (p_PARENT = T * p_CHILD, the pose
  of CHILD expressed in PARENT). SPEC is either
    - a hand-eye result file (partloc JSON, easy_handeye ROS YAML, ground_truth.json): its camera
      mounting (T_base_camera, or T_tcp_camera for eye-in-hand); FILE#target gives its target
      mounting (T_tcp_target or T_base_target);
    - or inline 'KEY=VALUES' parts separated by ';', values separated by ',':
        t=X,Y,Z            translation in metres (t_mm=X,Y,Z in millimetres; default 0)
        q_wxyz=W,X,Y,Z     unit quaternion, scalar first     q_xyzw=X,Y,Z,W  scalar last (ROS)
        rpy=R,P,Y          roll pitch yaw, radians: R = Rz(Y) Ry(P) Rx(R) (ROS / URDF)
        rpy_deg=R,P,Y      the same in degrees
        zyx_deg=A,B,C      intrinsic Z-Y'-X'' in degrees: R = Rz(A) Ry(B) Rx(C) (KUKA A B C)
        xyz_deg=A,B,C      intrinsic X-Y'-Z'' in degrees: R = Rx(A) Ry(B) Rz(C)
        rotvec=X,Y,Z       rotation vector (axis * angle), radians (UR)
        axis_angle_deg=X,Y,Z,DEG   axis and angle in degrees
        matrix=M00,...,M33 16 row-major values (translation in metres), or 9 of a rotation
        identity           the identity
      at most one rotation key; without one the rotation is the identity.
  --query TARGET:SOURCE prints TARGET_from_SOURCE, composed along the chain of given transforms
  (edges are inverted as needed; frames must be connected by exactly one chain).

EXAMPLES
  partloc frames --tf base:camera=handeye.json --tf camera:part='t=0.1,0.2,0.3;q_wxyz=1,0,0,0' \\
      --query base:part
  partloc frames --tf base:tool='t_mm=500,0,300;zyx_deg=90,0,180' --query tool:base --format quat
  partloc frames convert --quat-wxyz 0.7071068,0,0,0.7071068 --to rpy-deg
  partloc frames convert --rpy-deg=-10,20,30 --t=0.1,0,0 --to matrix";

/// Output representation of a transform.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TransformFormat {
    /// Every representation below.
    All,
    /// 4x4 homogeneous matrix, row by row.
    Matrix,
    /// Translation (m) and quaternion in both orders.
    Quat,
    /// Translation (m) and roll pitch yaw (deg, R = Rz(y) Ry(p) Rx(r)).
    EulerRpy,
    /// Translation (m), unit axis, angle (deg) and rotation vector (rad).
    AxisAngle,
}

/// `partloc frames`.
#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true, after_long_help = TRANSFORM_HELP)]
pub struct FramesArgs {
    #[command(subcommand)]
    pub command: Option<FramesCommand>,
    /// A transform `PARENT:CHILD=SPEC` (T_PARENT_CHILD, see below); repeat for a chain.
    #[arg(
        long = "tf",
        value_name = "PARENT:CHILD=SPEC",
        allow_hyphen_values = true
    )]
    pub transforms: Vec<String>,
    /// Print `TARGET_from_SOURCE`; repeatable. Without a query every given transform is printed.
    #[arg(long = "query", value_name = "TARGET:SOURCE")]
    pub queries: Vec<String>,
    /// How to print the transforms.
    #[arg(long, value_enum, default_value = "all")]
    pub format: TransformFormat,
}

/// `partloc frames convert`.
#[derive(Debug, clap::Subcommand)]
pub enum FramesCommand {
    /// Convert one rotation (optionally with a translation) between representations.
    Convert(ConvertArgs),
}

/// Rotation representations `convert` prints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ConvertTo {
    /// Every representation below, one per line.
    All,
    /// 3x3 rotation matrix (4x4 with --t), rows on separate lines.
    Matrix,
    /// `w,x,y,z` (w >= 0).
    QuatWxyz,
    /// `x,y,z,w` (w >= 0).
    QuatXyzw,
    /// Roll, pitch, yaw in radians (R = Rz(y) Ry(p) Rx(r)).
    Rpy,
    /// Roll, pitch, yaw in degrees.
    RpyDeg,
    /// Intrinsic Z-Y'-X'' angles A, B, C in degrees (KUKA).
    ZyxDeg,
    /// Intrinsic X-Y'-Z'' angles in degrees.
    XyzDeg,
    /// Rotation vector (axis * angle), radians.
    Rotvec,
    /// Unit axis and angle in degrees: `x,y,z,deg`.
    AxisAngle,
}

/// Exactly one rotation input.
#[derive(Debug, clap::Args)]
#[group(required = true, multiple = false)]
pub struct RotationInput {
    /// Quaternion `w,x,y,z`.
    #[arg(long, value_name = "W,X,Y,Z", allow_hyphen_values = true)]
    pub quat_wxyz: Option<String>,
    /// Quaternion `x,y,z,w` (ROS order).
    #[arg(long, value_name = "X,Y,Z,W", allow_hyphen_values = true)]
    pub quat_xyzw: Option<String>,
    /// Roll, pitch, yaw in radians.
    #[arg(long, value_name = "R,P,Y", allow_hyphen_values = true)]
    pub rpy: Option<String>,
    /// Roll, pitch, yaw in degrees.
    #[arg(long, value_name = "R,P,Y", allow_hyphen_values = true)]
    pub rpy_deg: Option<String>,
    /// Intrinsic Z-Y'-X'' angles in degrees (KUKA A, B, C).
    #[arg(long, value_name = "A,B,C", allow_hyphen_values = true)]
    pub zyx_deg: Option<String>,
    /// Intrinsic X-Y'-Z'' angles in degrees.
    #[arg(long, value_name = "A,B,C", allow_hyphen_values = true)]
    pub xyz_deg: Option<String>,
    /// Rotation vector, radians.
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub rotvec: Option<String>,
    /// Unit axis and angle in degrees.
    #[arg(long, value_name = "X,Y,Z,DEG", allow_hyphen_values = true)]
    pub axis_angle_deg: Option<String>,
    /// Matrix: 9 (rotation) or 16 (homogeneous) row-major values.
    #[arg(long, value_name = "M00,...", allow_hyphen_values = true)]
    pub matrix: Option<String>,
}

#[derive(Debug, clap::Args)]
pub struct ConvertArgs {
    #[command(flatten)]
    pub rotation: RotationInput,
    /// Translation in metres (printed with the matrix; needs a rotation input).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub t: Option<String>,
    /// Representation to print.
    #[arg(long, value_enum, default_value = "all")]
    pub to: ConvertTo,
}

pub fn run(args: FramesArgs) -> Result<()> {
    if let Some(FramesCommand::Convert(c)) = args.command {
        return convert(&c);
    }
    if args.transforms.is_empty() {
        bail!("no transform given: use --tf PARENT:CHILD=SPEC (see `partloc frames --help`)");
    }
    let mut graph = FrameGraph::new();
    let mut given = Vec::new();
    for tf in &args.transforms {
        let (pair, spec) = tf
            .split_once('=')
            .with_context(|| format!("--tf '{tf}': expected PARENT:CHILD=SPEC"))?;
        let (parent, child) = frame_pair(pair).with_context(|| format!("--tf '{tf}'"))?;
        let t = parse_transform(spec).with_context(|| format!("--tf '{tf}'"))?;
        graph
            .add_transform(parent, child, t)
            .with_context(|| format!("--tf '{tf}'"))?;
        given.push((parent.to_string(), child.to_string()));
    }
    let queries: Vec<(String, String)> = if args.queries.is_empty() {
        given
    } else {
        args.queries
            .iter()
            .map(|q| {
                frame_pair(q)
                    .map(|(a, b)| (a.to_string(), b.to_string()))
                    .with_context(|| format!("--query '{q}'"))
            })
            .collect::<Result<_>>()?
    };
    for (k, (target, source)) in queries.iter().enumerate() {
        let t = graph
            .lookup(target, source)
            .with_context(|| format!("--query {target}:{source}"))?;
        let path = graph.path(target, source)?;
        if k > 0 {
            println!();
        }
        println!(
            "T_{target}_{source} ({target}_from_{source}; chain {}):",
            path.join(" <- ")
        );
        print!("{}", describe(&t, args.format));
    }
    Ok(())
}

/// `A:B` into its two non-empty frame names.
fn frame_pair(s: &str) -> Result<(&str, &str)> {
    let (a, b) = s
        .split_once(':')
        .with_context(|| format!("'{s}': expected two frame names as A:B"))?;
    let (a, b) = (a.trim(), b.trim());
    if a.is_empty() || b.is_empty() || b.contains(':') {
        bail!("'{s}': expected two frame names as A:B");
    }
    Ok((a, b))
}

/// Comma-separated numbers.
fn numbers(s: &str, what: &str) -> Result<Vec<f64>> {
    s.split(',')
        .map(|v| {
            let v = v.trim();
            v.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .with_context(|| format!("{what}: '{v}' is not a finite number"))
        })
        .collect()
}

fn exactly<const N: usize>(s: &str, what: &str) -> Result<[f64; N]> {
    let v = numbers(s, what)?;
    v.as_slice()
        .try_into()
        .map_err(|_| anyhow::anyhow!("{what} needs {N} values, got {}", v.len()))
}

/// A rotation from one `key=values` item; `None` when the key is not a rotation key.
fn rotation_item(key: &str, values: &str) -> Result<Option<UnitQuaternion<f64>>> {
    let deg = |v: [f64; 3]| v.map(f64::to_radians);
    let q = match key {
        "q_wxyz" | "quat_wxyz" => quaternion_from_wxyz(exactly::<4>(values, key)?)
            .map_err(|e| anyhow::anyhow!("{key}: {e}"))?,
        "q_xyzw" | "quat_xyzw" => quaternion_from_xyzw(exactly::<4>(values, key)?)
            .map_err(|e| anyhow::anyhow!("{key}: {e}"))?,
        "rpy" => rotation_from_euler(Euler::Rpy, exactly::<3>(values, key)?),
        "rpy_deg" => rotation_from_euler(Euler::Rpy, deg(exactly::<3>(values, key)?)),
        "zyx_deg" => rotation_from_euler(Euler::Zyx, deg(exactly::<3>(values, key)?)),
        "xyz_deg" => rotation_from_euler(Euler::Xyz, deg(exactly::<3>(values, key)?)),
        "rotvec" => UnitQuaternion::from_scaled_axis(Vector3::from(exactly::<3>(values, key)?)),
        "axis_angle_deg" => {
            let [x, y, z, a] = exactly::<4>(values, key)?;
            rotation_from_axis_and_angle(Vector3::new(x, y, z), a.to_radians())
                .with_context(|| key.to_string())?
        }
        _ => return Ok(None),
    };
    Ok(Some(q))
}

/// A matrix item: 16 values (homogeneous) or 9 (rotation only).
fn matrix_item(values: &str) -> Result<Isometry3> {
    let v = numbers(values, "matrix")?;
    let m: [f64; 16] = match v.len() {
        16 => v.as_slice().try_into()?,
        9 => [
            v[0], v[1], v[2], 0.0, v[3], v[4], v[5], 0.0, v[6], v[7], v[8], 0.0, 0.0, 0.0, 0.0, 1.0,
        ],
        n => bail!("matrix needs 16 (4x4) or 9 (3x3) row-major values, got {n}"),
    };
    isometry_from_row_major(&m).map_err(|e| anyhow::anyhow!("matrix: {e}"))
}

/// Parses a transform SPEC (see the help text): a hand-eye result file (`FILE` or
/// `FILE#target`) or inline `key=values;...` items.
pub fn parse_transform(spec: &str) -> Result<Isometry3> {
    let spec = spec.trim();
    let (file, part) = match spec.rsplit_once('#') {
        Some((f, p)) => (f, Some(p)),
        None => (spec, None),
    };
    if !spec.contains('=') && spec != "identity" {
        let path = Path::new(file);
        if !path.is_file() {
            bail!(
                "'{spec}' is neither an inline transform (key=values, e.g. \
                 't=0.1,0,0;q_wxyz=1,0,0,0') nor an existing file"
            );
        }
        let f = partloc_io::robot_poses::read_handeye(path)?;
        return match part {
            None | Some("camera") => Ok(f.camera_mount),
            Some("target") => f
                .target_mount
                .with_context(|| format!("{}: the file has no target mounting", path.display())),
            Some(p) => bail!("'{spec}': unknown part '#{p}' (use #camera or #target)"),
        };
    }
    let mut translation = Vector3::zeros();
    let mut rotation: Option<(String, UnitQuaternion<f64>)> = None;
    let mut full: Option<Isometry3> = None;
    let mut t_given = false;
    for item in spec.split(';').map(str::trim).filter(|s| !s.is_empty()) {
        if item == "identity" {
            continue;
        }
        let (key, values) = item
            .split_once('=')
            .with_context(|| format!("'{item}': expected KEY=VALUES"))?;
        let key = key.trim().to_ascii_lowercase();
        let set_rotation = |rotation: &mut Option<(String, UnitQuaternion<f64>)>,
                            q: UnitQuaternion<f64>|
         -> Result<()> {
            if let Some((k, _)) = rotation {
                bail!("two rotations given ('{k}' and '{key}')");
            }
            *rotation = Some((key.clone(), q));
            Ok(())
        };
        match key.as_str() {
            "t" | "t_m" | "t_mm" => {
                if t_given {
                    bail!("two translations given");
                }
                t_given = true;
                let scale = if key == "t_mm" { 1e-3 } else { 1.0 };
                translation = Vector3::from(exactly::<3>(values, &key)?) * scale;
            }
            "matrix" => {
                let m = matrix_item(values)?;
                set_rotation(&mut rotation, m.rotation)?;
                full = Some(m);
            }
            _ => match rotation_item(&key, values)? {
                Some(q) => set_rotation(&mut rotation, q)?,
                None => bail!(
                    "unknown key '{key}' (t, t_mm, q_wxyz, q_xyzw, rpy, rpy_deg, zyx_deg, \
                     xyz_deg, rotvec, axis_angle_deg, matrix, identity)"
                ),
            },
        }
    }
    if let Some(m) = full {
        if t_given {
            if m.translation.vector.norm() > 0.0 {
                bail!("a 4x4 matrix and a translation given: give the translation once");
            }
            return Ok(Isometry3::from_parts(translation.into(), m.rotation));
        }
        return Ok(m);
    }
    let q = rotation.map_or_else(UnitQuaternion::identity, |(_, q)| q);
    Ok(Isometry3::from_parts(translation.into(), q))
}

fn join(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{}", clean(*x)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Rounds to 12 significant decimals so that `-0` and `1e-17` noise read as 0.
fn clean(x: f64) -> f64 {
    let r = (x * 1e12).round() / 1e12;
    if r == 0.0 { 0.0 } else { r }
}

/// The representations of a transform as text lines.
pub fn describe(t: &Isometry3, format: TransformFormat) -> String {
    let v = t.translation.vector;
    let mut s = String::new();
    let all = format == TransformFormat::All;
    if all || format == TransformFormat::Matrix {
        s.push_str("  matrix:\n");
        let m = row_major(t);
        for r in 0..4 {
            s.push_str(&format!(
                "    [{:>15.9}, {:>15.9}, {:>15.9}, {:>15.9}]\n",
                clean(m[4 * r]),
                clean(m[4 * r + 1]),
                clean(m[4 * r + 2]),
                clean(m[4 * r + 3])
            ));
        }
    }
    if format != TransformFormat::Matrix {
        s.push_str(&format!("  t_m:      {}\n", join(&[v.x, v.y, v.z])));
    }
    if all || format == TransformFormat::Quat {
        s.push_str(&format!("  q_wxyz:   {}\n", join(&wxyz(&t.rotation))));
        s.push_str(&format!("  q_xyzw:   {}\n", join(&xyzw(&t.rotation))));
    }
    if all || format == TransformFormat::EulerRpy {
        let e = euler_from_rotation(Euler::Rpy, &t.rotation).map(f64::to_degrees);
        s.push_str(&format!("  rpy_deg:  {}\n", join(&e)));
    }
    if all || format == TransformFormat::AxisAngle {
        let (axis, angle) = axis_and_angle(&t.rotation);
        s.push_str(&format!(
            "  axis:     {}\n  angle_deg: {}\n",
            join(axis.as_slice()),
            clean(angle.to_degrees())
        ));
        let rv = t.rotation.scaled_axis();
        s.push_str(&format!("  rotvec:   {}\n", join(rv.as_slice())));
    }
    s
}

fn convert(a: &ConvertArgs) -> Result<()> {
    let r = &a.rotation;
    let inputs: [(&str, &Option<String>); 9] = [
        ("q_wxyz", &r.quat_wxyz),
        ("q_xyzw", &r.quat_xyzw),
        ("rpy", &r.rpy),
        ("rpy_deg", &r.rpy_deg),
        ("zyx_deg", &r.zyx_deg),
        ("xyz_deg", &r.xyz_deg),
        ("rotvec", &r.rotvec),
        ("axis_angle_deg", &r.axis_angle_deg),
        ("matrix", &r.matrix),
    ];
    let (key, values) = inputs
        .iter()
        .find_map(|(k, v)| v.as_deref().map(|v| (*k, v)))
        .context("give one rotation (--quat-wxyz, --rpy-deg, --matrix, ...)")?;
    let mut pose = if key == "matrix" {
        matrix_item(values)?
    } else {
        let q = rotation_item(key, values)?
            .with_context(|| format!("internal: '{key}' is not a rotation"))?;
        Isometry3::from_parts(Vector3::zeros().into(), q)
    };
    let with_t = a.t.is_some() || pose.translation.vector.norm() > 0.0;
    if let Some(t) = &a.t {
        pose.translation = Vector3::from(exactly::<3>(t, "--t")?).into();
    }
    let q = pose.rotation;
    let line = |to: ConvertTo| -> String {
        let deg = |e: [f64; 3]| e.map(f64::to_degrees);
        match to {
            ConvertTo::All => String::new(),
            ConvertTo::Matrix => {
                let m = row_major(&pose);
                let n = if with_t { 4 } else { 3 };
                (0..n)
                    .map(|r| join(&(0..n).map(|c| m[4 * r + c]).collect::<Vec<_>>()))
                    .collect::<Vec<_>>()
                    .join("\n")
            }
            ConvertTo::QuatWxyz => join(&wxyz(&q)),
            ConvertTo::QuatXyzw => join(&xyzw(&q)),
            ConvertTo::Rpy => join(&euler_from_rotation(Euler::Rpy, &q)),
            ConvertTo::RpyDeg => join(&deg(euler_from_rotation(Euler::Rpy, &q))),
            ConvertTo::ZyxDeg => join(&deg(euler_from_rotation(Euler::Zyx, &q))),
            ConvertTo::XyzDeg => join(&deg(euler_from_rotation(Euler::Xyz, &q))),
            ConvertTo::Rotvec => join(q.scaled_axis().as_slice()),
            ConvertTo::AxisAngle => {
                let (axis, angle) = axis_and_angle(&q);
                join(&[axis.x, axis.y, axis.z, angle.to_degrees()])
            }
        }
    };
    if a.to == ConvertTo::All {
        let all = [
            ("quat-wxyz", ConvertTo::QuatWxyz),
            ("quat-xyzw", ConvertTo::QuatXyzw),
            ("rpy", ConvertTo::Rpy),
            ("rpy-deg", ConvertTo::RpyDeg),
            ("zyx-deg", ConvertTo::ZyxDeg),
            ("xyz-deg", ConvertTo::XyzDeg),
            ("rotvec", ConvertTo::Rotvec),
            ("axis-angle", ConvertTo::AxisAngle),
        ];
        for (name, to) in all {
            println!("{name:<11} {}", line(to));
        }
        if with_t {
            let v = pose.translation.vector;
            println!("{:<11} {}", "t", join(&[v.x, v.y, v.z]));
        }
        println!("matrix:\n{}", line(ConvertTo::Matrix));
    } else {
        println!("{}", line(a.to));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inline_specs_agree() {
        let a = parse_transform("t=0.1,0.2,0.3;q_wxyz=0.7071067811865476,0,0,0.7071067811865476")
            .unwrap();
        let b = parse_transform("t_mm=100,200,300;rpy_deg=0,0,90").unwrap();
        let c = parse_transform("t=0.1,0.2,0.3;axis_angle_deg=0,0,2,90").unwrap();
        let d = parse_transform("matrix=0,-1,0,0.1,1,0,0,0.2,0,0,1,0.3,0,0,0,1").unwrap();
        for x in [&b, &c, &d] {
            assert!((x.translation.vector - a.translation.vector).norm() < 1e-12);
            assert!(x.rotation.angle_to(&a.rotation) < 1e-9);
        }
        assert_eq!(parse_transform("identity").unwrap(), Isometry3::identity());
        assert!(parse_transform("rpy=0,0,1;q_wxyz=1,0,0,0").is_err());
        assert!(parse_transform("t=1,2").is_err());
        assert!(parse_transform("foo=1").is_err());
        assert!(parse_transform("no_such_file.json").is_err());
    }
}
