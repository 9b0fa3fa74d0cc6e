//! Robot pose files (CSV, JSON, YAML) and hand-eye result files (JSON, ROS YAML).
//!
//! ## Robot poses
//! Every pose is `base_from_tcp` (the TCP pose the controller reports; OpenCV's
//! `gripper2base`). The value convention is a [`PoseFormat`]: a translation unit (`t_m` or
//! `t_mm`) and a rotation (`q_wxyz`, `q_xyzw`, `rotvec` = rotation vector in radians, `zyx_deg` =
//! intrinsic Z-Y'-X'' Euler angles in degrees), or `matrix` (row-major 4x4, metres), written
//! e.g. `t_mm,q_wxyz`. ABB RAPID robtargets (`[[x, y, z] mm, [q1, q2, q3, q4] = w x y z]`) are
//! `t_mm,q_wxyz` (alias `abb`); Universal Robots' `[x, y, z, rx, ry, rz]` is `t_m,rotvec`
//! (alias `ur`); KUKA's `X Y Z A B C` is `t_mm,zyx_deg` (alias `kuka`); ROS is `t_m,q_xyzw`.
//! The convention is taken, in this order, from the `format` argument, from the file (a
//! `# format: t_mm,q_wxyz` comment line or column names in CSV, a `"format"` key or
//! self-describing keys in JSON / YAML).
//!
//! * CSV: a header row names the columns. Recognised names: `index`; `image` (or `file`);
//!   translations `tx_m ty_m tz_m`, `tx_mm ...`, `x_m ...`, `x_mm ...`, or unit-less `tx ty tz` /
//!   `x y z` (then the format argument or comment gives the unit); rotations `qw qx qy qz` (any
//!   column order), `rx ry rz` (rotation vector, radians), `a_deg b_deg c_deg` (ZYX Euler); or 16
//!   matrix entries `m00 .. m33`. Without a header, rows hold the numbers of the stated format
//!   (7 for quaternions, 6 for rotation vectors and Euler angles, 16 for a matrix), or one more
//!   with a leading index. Separators: comma, semicolon, tab or spaces.
//! * JSON / YAML: a list of poses, or an object with a `poses` list (and optionally `format`,
//!   `units`). A pose has a matrix (`T_base_tcp`, `base_from_tcp`, `matrix`: 4x4 nested or 16
//!   flat), or a translation (`t_m`, `t_mm`, `translation_m`, `translation_mm`, `t`,
//!   `translation`, `position`) and a rotation (`q_wxyz`, `q_xyzw`, `rotvec`, `zyx_deg`, or
//!   unlabelled `q`, `quaternion`, `orientation`, `rotation`); ROS style `{x, y, z}` /
//!   `{x, y, z, w}` objects are accepted for position / orientation. The `handeye_synth.py` files
//!   (`robot_poses.json`) read as they are.
//!
//! Translations in millimetres are converted to metres (partloc's internal unit) and the source
//! unit is returned in [`RobotPoses::unit`] so that the caller can report it.
//!
//! ## Hand-eye results
//! [`HandEyeRecord`] is written as partloc JSON ([`write_handeye_json`]: `T_base_camera` 4x4
//! row-major in metres with `p_base = T_base_camera * p_camera`, the same as translation +
//! quaternion, `T_tcp_target`, standard deviations and diagnostics; eye-in-hand files hold
//! `T_tcp_camera` and `T_base_target`) or as an easy_handeye-style ROS YAML
//! ([`write_handeye_ros_yaml`]). [`read_camera_pose`] reads `base_from_camera` back from either,
//! and from `handeye_synth.py`'s `ground_truth.json`.

use crate::error::{FormatError, Result, in_file, read_file, write_file};
use nalgebra::{Matrix4, Translation3, UnitQuaternion, Vector3};
use partloc_core::transform::{
    isometry_from_matrix, quaternion_from_wxyz, quaternion_from_xyzw, row_major, rows, wxyz, xyzw,
};
use partloc_core::{Isometry3, LengthUnit};
use serde_json::{Map, Value, json};
use std::path::Path;

/// How the rotation of a pose is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RotationKind {
    /// Unit quaternion `w x y z` (Eigen, ABB).
    QuatWxyz,
    /// Unit quaternion `x y z w` (ROS, SciPy).
    QuatXyzw,
    /// Rotation vector (axis times angle), radians (Universal Robots).
    RotationVector,
    /// Intrinsic Z-Y'-X'' Euler angles `a b c` in degrees, `R = Rz(a) Ry(b) Rx(c)` (KUKA ABC).
    EulerZyxDeg,
}

impl RotationKind {
    /// How many numbers the rotation takes.
    pub fn count(self) -> usize {
        match self {
            RotationKind::QuatWxyz | RotationKind::QuatXyzw => 4,
            RotationKind::RotationVector | RotationKind::EulerZyxDeg => 3,
        }
    }

    fn name(self) -> &'static str {
        match self {
            RotationKind::QuatWxyz => "q_wxyz",
            RotationKind::QuatXyzw => "q_xyzw",
            RotationKind::RotationVector => "rotvec",
            RotationKind::EulerZyxDeg => "zyx_deg",
        }
    }

    /// The rotation of `count()` numbers.
    pub fn rotation(self, v: &[f64]) -> std::result::Result<UnitQuaternion<f64>, String> {
        if v.len() != self.count() {
            return Err(format!(
                "{} needs {} values, got {}",
                self.name(),
                self.count(),
                v.len()
            ));
        }
        if v.iter().any(|x| !x.is_finite()) {
            return Err(format!("rotation {v:?} is not finite"));
        }
        match self {
            RotationKind::QuatWxyz => quaternion_from_wxyz([v[0], v[1], v[2], v[3]]),
            RotationKind::QuatXyzw => quaternion_from_xyzw([v[0], v[1], v[2], v[3]]),
            RotationKind::RotationVector => Ok(UnitQuaternion::from_scaled_axis(Vector3::new(
                v[0], v[1], v[2],
            ))),
            RotationKind::EulerZyxDeg => {
                let [a, b, c] = [v[0], v[1], v[2]].map(f64::to_radians);
                Ok(UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a)
                    * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), b)
                    * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), c))
            }
        }
    }

    /// The numbers of a rotation (quaternions with `w >= 0`; Euler middle angle in
    /// `[-90, 90]` degrees).
    pub fn values(self, q: &UnitQuaternion<f64>) -> Vec<f64> {
        match self {
            RotationKind::QuatWxyz => wxyz(q).to_vec(),
            RotationKind::QuatXyzw => xyzw(q).to_vec(),
            RotationKind::RotationVector => q.scaled_axis().as_slice().to_vec(),
            RotationKind::EulerZyxDeg => {
                // R = Rz(a) Ry(b) Rx(c) is nalgebra's (roll = c, pitch = b, yaw = a).
                let (c, b, a) = q.euler_angles();
                vec![a.to_degrees(), b.to_degrees(), c.to_degrees()]
            }
        }
    }

    fn columns(self) -> [&'static str; 4] {
        match self {
            RotationKind::QuatWxyz => ["qw", "qx", "qy", "qz"],
            RotationKind::QuatXyzw => ["qx", "qy", "qz", "qw"],
            RotationKind::RotationVector => ["rx", "ry", "rz", ""],
            RotationKind::EulerZyxDeg => ["a_deg", "b_deg", "c_deg", ""],
        }
    }
}

/// How the numbers of a pose are to be read: a translation unit and a rotation kind, or a
/// matrix.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PoseFormat {
    /// Translation (in the unit) and rotation.
    TranslationRotation(LengthUnit, RotationKind),
    /// 4x4 homogeneous matrix, row-major, metres.
    Matrix,
}

impl PoseFormat {
    /// Translation in metres, quaternion `w x y z`.
    pub const T_M_Q_WXYZ: PoseFormat =
        PoseFormat::TranslationRotation(LengthUnit::M, RotationKind::QuatWxyz);
    /// Translation in millimetres, quaternion `w x y z` (ABB RAPID).
    pub const T_MM_Q_WXYZ: PoseFormat =
        PoseFormat::TranslationRotation(LengthUnit::Mm, RotationKind::QuatWxyz);
    /// Translation in metres, quaternion `x y z w` (ROS).
    pub const T_M_Q_XYZW: PoseFormat =
        PoseFormat::TranslationRotation(LengthUnit::M, RotationKind::QuatXyzw);
    /// Translation in millimetres, quaternion `x y z w`.
    pub const T_MM_Q_XYZW: PoseFormat =
        PoseFormat::TranslationRotation(LengthUnit::Mm, RotationKind::QuatXyzw);
    /// Translation in metres, rotation vector in radians (Universal Robots).
    pub const T_M_ROTVEC: PoseFormat =
        PoseFormat::TranslationRotation(LengthUnit::M, RotationKind::RotationVector);
    /// Translation in millimetres, ZYX Euler angles in degrees (KUKA `X Y Z A B C`).
    pub const T_MM_ZYX_DEG: PoseFormat =
        PoseFormat::TranslationRotation(LengthUnit::Mm, RotationKind::EulerZyxDeg);

    /// Every format (for help texts and tests).
    pub fn all() -> Vec<PoseFormat> {
        let mut v = Vec::new();
        for unit in [LengthUnit::M, LengthUnit::Mm] {
            for kind in [
                RotationKind::QuatWxyz,
                RotationKind::QuatXyzw,
                RotationKind::RotationVector,
                RotationKind::EulerZyxDeg,
            ] {
                v.push(PoseFormat::TranslationRotation(unit, kind));
            }
        }
        v.push(PoseFormat::Matrix);
        v
    }

    /// The name used in files and on the command line, e.g. `t_mm,q_wxyz`.
    pub fn name(self) -> String {
        match self {
            PoseFormat::TranslationRotation(u, k) => format!("t_{u},{}", k.name()),
            PoseFormat::Matrix => "matrix".into(),
        }
    }

    /// Unit of the translation.
    pub fn unit(self) -> LengthUnit {
        match self {
            PoseFormat::TranslationRotation(u, _) => u,
            PoseFormat::Matrix => LengthUnit::M,
        }
    }

    /// Rotation kind (`None` for a matrix).
    pub fn rotation_kind(self) -> Option<RotationKind> {
        match self {
            PoseFormat::TranslationRotation(_, k) => Some(k),
            PoseFormat::Matrix => None,
        }
    }

    fn values(self) -> usize {
        match self {
            PoseFormat::TranslationRotation(_, k) => 3 + k.count(),
            PoseFormat::Matrix => 16,
        }
    }
}

impl std::fmt::Display for PoseFormat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.name())
    }
}

impl std::str::FromStr for PoseFormat {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        let k: String = s
            .to_ascii_lowercase()
            .chars()
            .filter(|c| !c.is_whitespace())
            .map(|c| if matches!(c, ';' | '+' | '/') { ',' } else { c })
            .collect();
        match k.as_str() {
            "abb" => return Ok(PoseFormat::T_MM_Q_WXYZ),
            "ros" => return Ok(PoseFormat::T_M_Q_XYZW),
            "ur" => return Ok(PoseFormat::T_M_ROTVEC),
            "kuka" => return Ok(PoseFormat::T_MM_ZYX_DEG),
            "matrix" | "matrix_m" | "4x4" => return Ok(PoseFormat::Matrix),
            _ => {}
        }
        let err = || {
            format!(
                "unknown pose format '{s}' (expected t_m or t_mm, a comma, and q_wxyz, q_xyzw, \
                 rotvec or zyx_deg, e.g. t_mm,q_wxyz; or matrix; or abb, ros, ur, kuka)"
            )
        };
        let (t, r) = k.split_once(',').ok_or_else(err)?;
        let unit = match t.trim_start_matches("t_") {
            "m" => LengthUnit::M,
            "mm" => LengthUnit::Mm,
            _ => return Err(err()),
        };
        let kind = match r.trim_start_matches("q_") {
            "wxyz" => RotationKind::QuatWxyz,
            "xyzw" => RotationKind::QuatXyzw,
            "rotvec" | "rxryrz" | "rotation_vector" => RotationKind::RotationVector,
            "zyx_deg" | "abc_deg" | "euler_zyx_deg" => RotationKind::EulerZyxDeg,
            _ => return Err(err()),
        };
        Ok(PoseFormat::TranslationRotation(unit, kind))
    }
}

/// One robot pose.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotPose {
    /// The pose's index (from an `index` column / key, else its position in the file).
    pub index: usize,
    /// Image file the pose belongs to, if the file names one.
    pub image: Option<String>,
    /// `base_from_tcp`, metres.
    pub base_from_tcp: Isometry3,
}

/// The poses of a file.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotPoses {
    /// Poses in file order.
    pub poses: Vec<RobotPose>,
    /// The convention the numbers were read in.
    pub format: PoseFormat,
    /// Unit of the translations in the file (they are returned in metres).
    pub unit: LengthUnit,
}

impl RobotPoses {
    /// Just the transforms.
    pub fn transforms(&self) -> Vec<Isometry3> {
        self.poses.iter().map(|p| p.base_from_tcp).collect()
    }
}

const CSV: &str = "robot poses CSV";
const JSON: &str = "robot poses JSON";
const YAML: &str = "robot poses YAML";

fn metres_per(unit: LengthUnit) -> f64 {
    match unit {
        LengthUnit::Mm => 1e-3,
        LengthUnit::M => 1.0,
    }
}

fn pose_from_t_rot(
    t: [f64; 3],
    rot: &[f64],
    unit: LengthUnit,
    kind: RotationKind,
) -> std::result::Result<Isometry3, String> {
    if t.iter().any(|v| !v.is_finite()) {
        return Err(format!("translation {t:?} is not finite"));
    }
    let s = metres_per(unit);
    let r = kind.rotation(rot)?;
    Ok(Isometry3::from_parts(
        Translation3::new(t[0] * s, t[1] * s, t[2] * s),
        r,
    ))
}

fn pose_from_matrix_values(v: &[f64], unit: LengthUnit) -> std::result::Result<Isometry3, String> {
    if v.len() != 16 {
        return Err(format!("a matrix needs 16 values, got {}", v.len()));
    }
    let mut m = Matrix4::from_row_slice(v);
    let s = metres_per(unit);
    for r in 0..3 {
        m[(r, 3)] *= s;
    }
    let coarse = isometry_from_matrix(&m)?;
    // partloc-core's conversion stops at 1e-12 rad; polish to machine precision from its answer.
    let r: nalgebra::Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
    let rot = UnitQuaternion::from_matrix_eps(&r, f64::EPSILON, 50, coarse.rotation);
    Ok(Isometry3::from_parts(coarse.translation, rot))
}

// ---------------------------------------------------------------------------------------------
// CSV
// ---------------------------------------------------------------------------------------------

#[derive(Debug, Default)]
struct CsvColumns {
    index: Option<usize>,
    image: Option<usize>,
    t: Option<[usize; 3]>,
    t_unit: Option<LengthUnit>,
    /// Rotation kind and its columns, in the kind's value order.
    rot: Option<(RotationKind, Vec<usize>)>,
    matrix: Option<[usize; 16]>,
}

fn split_csv(line: &str) -> Vec<String> {
    let sep = if line.contains(',') {
        ','
    } else if line.contains(';') {
        ';'
    } else if line.contains('\t') {
        '\t'
    } else {
        ' '
    };
    line.split(sep)
        .map(|s| s.trim().trim_matches('"').to_string())
        .filter(|s| sep != ' ' || !s.is_empty())
        .collect()
}

fn header_columns(names: &[String]) -> std::result::Result<CsvColumns, String> {
    let find = |cands: &[&str]| -> Option<usize> {
        names
            .iter()
            .position(|n| cands.iter().any(|c| n.eq_ignore_ascii_case(c)))
    };
    let find_all =
        |cols: &[&str]| -> Option<Vec<usize>> { cols.iter().map(|s| find(&[s])).collect() };
    let mut c = CsvColumns {
        index: find(&["index", "idx", "pose", "id", "sample"]),
        image: find(&["image", "file", "filename", "image_file"]),
        ..CsvColumns::default()
    };
    'units: for (unit, suffix) in [
        (Some(LengthUnit::M), "_m"),
        (Some(LengthUnit::Mm), "_mm"),
        (None, ""),
    ] {
        for stem in [["tx", "ty", "tz"], ["x", "y", "z"]] {
            let names: Vec<String> = stem.iter().map(|s| format!("{s}{suffix}")).collect();
            let refs: Vec<&str> = names.iter().map(String::as_str).collect();
            if let Some(cols) = find_all(&refs) {
                c.t = Some([cols[0], cols[1], cols[2]]);
                c.t_unit = unit;
                break 'units;
            }
        }
    }
    for (kind, cols) in [
        (RotationKind::QuatWxyz, &["qw", "qx", "qy", "qz"][..]),
        (RotationKind::RotationVector, &["rx", "ry", "rz"][..]),
        (RotationKind::EulerZyxDeg, &["a_deg", "b_deg", "c_deg"][..]),
    ] {
        if let Some(v) = find_all(cols) {
            // Quaternion columns are read by name; report the order the file uses.
            c.rot = Some(if kind == RotationKind::QuatWxyz && v[0] > v[3] {
                (RotationKind::QuatXyzw, vec![v[1], v[2], v[3], v[0]])
            } else {
                (kind, v)
            });
            break;
        }
    }
    let m: Option<Vec<usize>> = (0..16)
        .map(|k| find(&[&format!("m{}{}", k / 4, k % 4)]))
        .collect();
    c.matrix = m.map(|v| {
        let mut a = [0; 16];
        a.copy_from_slice(&v);
        a
    });
    if c.matrix.is_none() && (c.t.is_none() || c.rot.is_none()) {
        return Err(format!(
            "header [{}] names neither a translation (tx_m ty_m tz_m, tx_mm .., x y z) with a \
             rotation (qw qx qy qz, rx ry rz, a_deg b_deg c_deg) nor a matrix (m00 .. m33)",
            names.join(", ")
        ));
    }
    Ok(c)
}

fn format_comment(line: &str) -> Option<String> {
    let body = line.trim_start_matches('#').trim();
    let lower = body.to_ascii_lowercase();
    for key in ["format:", "format=", "convention:", "convention="] {
        if let Some(rest) = lower.strip_prefix(key) {
            return Some(body[body.len() - rest.len()..].trim().to_string());
        }
    }
    None
}

/// Parses a CSV pose file (see the module doc). `format` overrides what the file states.
pub fn parse_robot_poses_csv(
    text: &str,
    format: Option<PoseFormat>,
) -> std::result::Result<RobotPoses, FormatError> {
    let mut stated: Option<PoseFormat> = None;
    let mut columns: Option<CsvColumns> = None;
    let mut poses = Vec::new();
    let mut saw_header_or_data = false;
    let mut format_out = format.unwrap_or(PoseFormat::T_M_Q_WXYZ);
    // Spreadsheet exports often start with a byte-order mark.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    for (ln, raw) in text.lines().enumerate() {
        let line_no = ln + 1;
        let line = raw.trim();
        if line.is_empty() {
            continue;
        }
        if line.starts_with('#') {
            if let Some(f) = format_comment(line) {
                stated = Some(f.parse().map_err(|e: String| {
                    FormatError::new(CSV, e).at_line(line_no).in_field("format")
                })?);
            }
            continue;
        }
        let fields = split_csv(line);
        if !saw_header_or_data {
            saw_header_or_data = true;
            // A header has at least one field that is not a number.
            if fields.iter().any(|f| f.parse::<f64>().is_err()) {
                columns = Some(
                    header_columns(&fields)
                        .map_err(|e| FormatError::new(CSV, e).at_line(line_no))?,
                );
                continue;
            }
        }
        let eff = format.or(stated);
        let num = |k: usize, name: &str| -> std::result::Result<f64, FormatError> {
            let s = fields.get(k).ok_or_else(|| {
                FormatError::new(
                    CSV,
                    format!("row has {} fields, column {} missing", fields.len(), k + 1),
                )
                .at_line(line_no)
                .in_field(name)
            })?;
            s.parse::<f64>().map_err(|_| {
                FormatError::new(CSV, format!("'{s}' is not a number"))
                    .at_line(line_no)
                    .in_field(name)
            })
        };
        let (index, image, pose) = match &columns {
            Some(c) => {
                let index = match c.index {
                    Some(k) => {
                        let v = num(k, "index")?;
                        if v < 0.0 || v.fract() != 0.0 {
                            return Err(FormatError::new(
                                CSV,
                                format!("index {v} is not a non-negative integer"),
                            )
                            .at_line(line_no)
                            .in_field("index"));
                        }
                        v as usize
                    }
                    None => poses.len(),
                };
                let image = c
                    .image
                    .and_then(|k| fields.get(k))
                    .filter(|s| !s.is_empty())
                    .cloned();
                let pose = if let Some(m) = c.matrix {
                    let mut v = Vec::with_capacity(16);
                    for (k, col) in m.iter().enumerate() {
                        v.push(num(*col, &format!("m{}{}", k / 4, k % 4))?);
                    }
                    format_out = PoseFormat::Matrix;
                    pose_from_matrix_values(&v, LengthUnit::M).map_err(|e| {
                        FormatError::new(CSV, e)
                            .at_line(line_no)
                            .in_field("m00..m33")
                    })?
                } else {
                    let (Some(tc), Some((kind, rc))) = (c.t, &c.rot) else {
                        return Err(FormatError::new(CSV, "no pose columns").at_line(line_no));
                    };
                    let unit = match (eff, c.t_unit) {
                        (Some(PoseFormat::TranslationRotation(u, _)), _) => u,
                        (_, Some(u)) => u,
                        _ => {
                            return Err(FormatError::new(
                                CSV,
                                "the translation columns do not state a unit: name them tx_m / \
                                 tx_mm or give the format (e.g. '# format: t_mm,q_wxyz')",
                            )
                            .at_line(line_no)
                            .in_field("tx"));
                        }
                    };
                    let names = ["tx", "ty", "tz"];
                    let mut t = [0.0; 3];
                    for k in 0..3 {
                        t[k] = num(tc[k], names[k])?;
                    }
                    let rn = kind.columns();
                    let mut r = Vec::with_capacity(4);
                    for (k, col) in rc.iter().enumerate() {
                        r.push(num(*col, rn[k])?);
                    }
                    format_out = PoseFormat::TranslationRotation(unit, *kind);
                    pose_from_t_rot(t, &r, unit, *kind).map_err(|e| {
                        FormatError::new(CSV, e)
                            .at_line(line_no)
                            .in_field(rn[..kind.count()].join(" "))
                    })?
                };
                (index, image, pose)
            }
            None => {
                let Some(f) = eff else {
                    return Err(FormatError::new(
                        CSV,
                        "no header and no format: add a header row (e.g. \
                         index,tx_m,ty_m,tz_m,qw,qx,qy,qz), a '# format: t_m,q_wxyz' line, or \
                         pass the format",
                    )
                    .at_line(line_no));
                };
                let need = f.values();
                let offset = match fields.len() {
                    n if n == need => 0,
                    n if n == need + 1 => 1,
                    n => {
                        return Err(FormatError::new(
                            CSV,
                            format!(
                                "{n} values; format {f} needs {need} (or {} with an index)",
                                need + 1
                            ),
                        )
                        .at_line(line_no));
                    }
                };
                let index = if offset == 1 {
                    let v = num(0, "index")?;
                    if v < 0.0 || v.fract() != 0.0 {
                        return Err(FormatError::new(
                            CSV,
                            format!("index {v} is not a non-negative integer"),
                        )
                        .at_line(line_no)
                        .in_field("index"));
                    }
                    v as usize
                } else {
                    poses.len()
                };
                let mut v = Vec::with_capacity(need);
                for k in 0..need {
                    v.push(num(offset + k, &format!("value {}", k + 1))?);
                }
                format_out = f;
                let pose = match f {
                    PoseFormat::Matrix => pose_from_matrix_values(&v, LengthUnit::M),
                    PoseFormat::TranslationRotation(u, kind) => {
                        pose_from_t_rot([v[0], v[1], v[2]], &v[3..], u, kind)
                    }
                }
                .map_err(|e| FormatError::new(CSV, e).at_line(line_no))?;
                (index, None, pose)
            }
        };
        poses.push(RobotPose {
            index,
            image,
            base_from_tcp: pose,
        });
    }
    if poses.is_empty() {
        return Err(FormatError::new(CSV, "no poses in the file"));
    }
    Ok(RobotPoses {
        poses,
        format: format_out,
        unit: format_out.unit(),
    })
}

// ---------------------------------------------------------------------------------------------
// JSON / YAML
// ---------------------------------------------------------------------------------------------

fn numbers(v: &Value) -> Option<Vec<f64>> {
    match v {
        Value::Array(a) => {
            let mut out = Vec::new();
            for x in a {
                match x {
                    Value::Array(_) => out.extend(numbers(x)?),
                    _ => out.push(x.as_f64()?),
                }
            }
            Some(out)
        }
        _ => None,
    }
}

fn named_numbers(v: &Value, keys: &[&str]) -> Option<Vec<f64>> {
    let o = v.as_object()?;
    keys.iter()
        .map(|k| o.get(*k).and_then(Value::as_f64))
        .collect()
}

fn stated_format(
    v: &Value,
    what: &'static str,
) -> std::result::Result<Option<PoseFormat>, FormatError> {
    let Some(s) = v.get("format").and_then(Value::as_str) else {
        return Ok(None);
    };
    s.parse()
        .map(Some)
        .map_err(|e: String| FormatError::new(what, e).in_field("format"))
}

fn parse_pose_value(
    v: &Value,
    k: usize,
    fmt: Option<PoseFormat>,
    file_unit: Option<LengthUnit>,
    what: &'static str,
) -> std::result::Result<(RobotPose, PoseFormat), FormatError> {
    let err = |field: &str, msg: String| {
        FormatError::new(what, format!("pose {k}: {msg}")).in_field(field)
    };
    let Some(o) = v.as_object() else {
        return Err(err("poses", "a pose must be an object".into()));
    };
    let index = match o.get("index") {
        Some(i) => i
            .as_u64()
            .ok_or_else(|| err("index", format!("{i} is not a non-negative integer")))?
            as usize,
        None => k,
    };
    let image = o
        .get("image")
        .or_else(|| o.get("file"))
        .and_then(Value::as_str)
        .filter(|s| !s.is_empty())
        .map(str::to_string);
    // A matrix wins unless a translation + rotation format was stated explicitly and the pose
    // has such values too (handeye_synth's robot_poses.json has both).
    let tr_stated = matches!(fmt, Some(PoseFormat::TranslationRotation(..)));
    let has_t = ["t_m", "t_mm", "t", "translation", "position"]
        .iter()
        .any(|key| o.contains_key(*key));
    if !(tr_stated && has_t) {
        for key in ["T_base_tcp", "base_from_tcp", "matrix", "T"] {
            if let Some(m) = o.get(key) {
                let vals =
                    numbers(m).ok_or_else(|| err(key, "must be a 4x4 array of numbers".into()))?;
                let unit = file_unit.unwrap_or(LengthUnit::M);
                let pose = pose_from_matrix_values(&vals, unit).map_err(|e| err(key, e))?;
                return Ok((
                    RobotPose {
                        index,
                        image,
                        base_from_tcp: pose,
                    },
                    PoseFormat::Matrix,
                ));
            }
        }
    }
    // Translation.
    let mut t: Option<(Vec<f64>, Option<LengthUnit>, &str)> = None;
    for (key, unit) in [
        ("t_m", Some(LengthUnit::M)),
        ("translation_m", Some(LengthUnit::M)),
        ("t_mm", Some(LengthUnit::Mm)),
        ("translation_mm", Some(LengthUnit::Mm)),
        ("t", None),
        ("translation", None),
        ("position", None),
    ] {
        if let Some(val) = o.get(key) {
            let nums = numbers(val)
                .or_else(|| named_numbers(val, &["x", "y", "z"]))
                .ok_or_else(|| err(key, "must be [x, y, z] or {x, y, z}".into()))?;
            if nums.len() != 3 {
                return Err(err(key, format!("needs 3 values, got {}", nums.len())));
            }
            t = Some((nums, unit, key));
            break;
        }
    }
    let Some((t, t_unit, t_key)) = t else {
        return Err(err(
            "t_m",
            "no matrix (T_base_tcp, matrix) and no translation (t_m, t_mm, translation, \
             position)"
                .into(),
        ));
    };
    let unit = match (fmt, t_unit, file_unit) {
        (Some(PoseFormat::TranslationRotation(u, _)), _, _) => u,
        (_, Some(u), _) => u,
        (_, None, Some(u)) => u,
        _ => {
            return Err(err(
                t_key,
                "the translation does not state a unit: use t_m / t_mm, a file-level \
                 \"format\", or pass the format"
                    .into(),
            ));
        }
    };
    // Rotation.
    let stated_kind = fmt.and_then(PoseFormat::rotation_kind);
    let mut rot: Option<(Vec<f64>, RotationKind, &str)> = None;
    for (key, labelled) in [
        ("q_wxyz", Some(RotationKind::QuatWxyz)),
        ("q_xyzw", Some(RotationKind::QuatXyzw)),
        ("rotvec", Some(RotationKind::RotationVector)),
        ("rotation_vector", Some(RotationKind::RotationVector)),
        ("zyx_deg", Some(RotationKind::EulerZyxDeg)),
        ("abc_deg", Some(RotationKind::EulerZyxDeg)),
        ("q", None),
        ("quaternion", None),
        ("orientation", None),
        ("rotation", None),
    ] {
        let Some(val) = o.get(key) else { continue };
        if let Some(n) = named_numbers(val, &["w", "x", "y", "z"]) {
            // Named components: the order is known.
            rot = Some((n, RotationKind::QuatWxyz, key));
        } else if let Some(nums) = numbers(val) {
            let kind = labelled.or(stated_kind).ok_or_else(|| {
                err(
                    key,
                    "the rotation convention is not stated: use q_wxyz / q_xyzw / rotvec / \
                     zyx_deg, a file-level \"format\", or pass the format"
                        .into(),
                )
            })?;
            rot = Some((nums, kind, key));
        } else {
            return Err(err(key, "must be a list of numbers or {x, y, z, w}".into()));
        }
        break;
    }
    let Some((r, kind, r_key)) = rot else {
        return Err(err(
            "q_wxyz",
            "no rotation (q_wxyz, q_xyzw, rotvec, zyx_deg, quaternion, orientation)".into(),
        ));
    };
    let pose = pose_from_t_rot([t[0], t[1], t[2]], &r, unit, kind).map_err(|e| err(r_key, e))?;
    Ok((
        RobotPose {
            index,
            image,
            base_from_tcp: pose,
        },
        PoseFormat::TranslationRotation(unit, kind),
    ))
}

fn file_unit(v: &Value) -> Option<LengthUnit> {
    let s = v
        .get("units")
        .or_else(|| v.get("unit"))
        .and_then(Value::as_str)?;
    s.parse().ok()
}

fn parse_pose_document(
    doc: &Value,
    format: Option<PoseFormat>,
    what: &'static str,
) -> std::result::Result<RobotPoses, FormatError> {
    let (list, stated, unit) = match doc {
        Value::Array(a) => (a, None, None),
        Value::Object(o) => {
            let list = o
                .get("poses")
                .and_then(Value::as_array)
                .ok_or_else(|| FormatError::new(what, "no 'poses' list").in_field("poses"))?;
            (list, stated_format(doc, what)?, file_unit(doc))
        }
        _ => {
            return Err(FormatError::new(
                what,
                "expected a list of poses or an object with 'poses'",
            ));
        }
    };
    let fmt = format.or(stated);
    let mut poses = Vec::with_capacity(list.len());
    let mut used = fmt.unwrap_or(PoseFormat::T_M_Q_WXYZ);
    for (k, v) in list.iter().enumerate() {
        let (p, f) = parse_pose_value(v, k, fmt, unit, what)?;
        used = f;
        poses.push(p);
    }
    if poses.is_empty() {
        return Err(FormatError::new(what, "no poses in the file").in_field("poses"));
    }
    let unit = if used == PoseFormat::Matrix {
        unit.unwrap_or(LengthUnit::M)
    } else {
        used.unit()
    };
    Ok(RobotPoses {
        poses,
        format: used,
        unit,
    })
}

/// Parses a JSON pose file (see the module doc).
pub fn parse_robot_poses_json(
    text: &str,
    format: Option<PoseFormat>,
) -> std::result::Result<RobotPoses, FormatError> {
    let doc: Value = serde_json::from_str(text)
        .map_err(|e| FormatError::new(JSON, e.to_string()).at_line(e.line()))?;
    parse_pose_document(&doc, format, JSON)
}

/// Parses a YAML pose file (same structure as JSON).
pub fn parse_robot_poses_yaml(
    text: &str,
    format: Option<PoseFormat>,
) -> std::result::Result<RobotPoses, FormatError> {
    let doc: Value =
        serde_saphyr::from_str(text).map_err(|e| FormatError::new(YAML, e.to_string()))?;
    parse_pose_document(&doc, format, YAML)
}

/// Reads a pose file; the type comes from the extension (`.csv`/`.txt`/`.tsv`, `.json`,
/// `.yaml`/`.yml`). Errors name the file, and the line and field where known.
pub fn read_robot_poses(path: impl AsRef<Path>, format: Option<PoseFormat>) -> Result<RobotPoses> {
    let path = path.as_ref();
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    if !matches!(
        ext.as_str(),
        "csv" | "txt" | "tsv" | "json" | "yaml" | "yml"
    ) {
        return Err(crate::error::Error::UnsupportedExtension {
            path: path.to_path_buf(),
            extension: ext,
            expected: ".csv, .txt, .tsv, .json, .yaml, .yml",
        });
    }
    let bytes = read_file(path)?;
    let text = in_file(
        path,
        String::from_utf8(bytes)
            .map_err(|_| FormatError::new("robot poses", "file is not UTF-8 text")),
    )?;
    match ext.as_str() {
        "json" => in_file(path, parse_robot_poses_json(&text, format)),
        "yaml" | "yml" => in_file(path, parse_robot_poses_yaml(&text, format)),
        _ => in_file(path, parse_robot_poses_csv(&text, format)),
    }
}

/// CSV text of poses in a format: a `# format:` line, a header row and one row per pose
/// (translations with 9 decimals in metres / 6 in millimetres, rotations with 12).
pub fn robot_poses_csv(poses: &[RobotPose], format: PoseFormat) -> String {
    let mut s = format!("# format: {}\n", format.name());
    match format {
        PoseFormat::Matrix => {
            s.push_str("index,image");
            for k in 0..16 {
                s.push_str(&format!(",m{}{}", k / 4, k % 4));
            }
            s.push('\n');
        }
        PoseFormat::TranslationRotation(unit, kind) => {
            s.push_str(&format!("index,image,tx_{unit},ty_{unit},tz_{unit}"));
            for c in &kind.columns()[..kind.count()] {
                s.push(',');
                s.push_str(c);
            }
            s.push('\n');
        }
    }
    for p in poses {
        s.push_str(&format!("{},{}", p.index, p.image.as_deref().unwrap_or("")));
        match format {
            PoseFormat::Matrix => {
                for v in row_major(&p.base_from_tcp) {
                    s.push_str(&format!(",{v:.12}"));
                }
            }
            PoseFormat::TranslationRotation(unit, kind) => {
                let t = p.base_from_tcp.translation.vector / metres_per(unit);
                let d = if unit == LengthUnit::Mm { 6 } else { 9 };
                s.push_str(&format!(",{:.d$},{:.d$},{:.d$}", t.x, t.y, t.z));
                for v in kind.values(&p.base_from_tcp.rotation) {
                    s.push_str(&format!(",{v:.12}"));
                }
            }
        }
        s.push('\n');
    }
    s
}

/// Writes poses as CSV ([`robot_poses_csv`]).
pub fn write_robot_poses_csv(
    path: impl AsRef<Path>,
    poses: &[RobotPose],
    format: PoseFormat,
) -> Result<()> {
    write_file(path.as_ref(), robot_poses_csv(poses, format).as_bytes())
}

// ---------------------------------------------------------------------------------------------
// Hand-eye results
// ---------------------------------------------------------------------------------------------

/// Standard deviations of a pose, as stored in result files.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseStdRecord {
    /// Rotation about the parent x, y, z axes, radians.
    pub rotation_rad: [f64; 3],
    /// Translation along the parent x, y, z axes, metres.
    pub translation_m: [f64; 3],
}

/// The contents of a hand-eye result file.
#[derive(Debug, Clone, PartialEq)]
pub struct HandEyeRecord {
    /// `eye_to_hand` or `eye_in_hand`.
    pub setup: String,
    /// Eye-to-hand `base_from_camera`, eye-in-hand `tcp_from_camera`.
    pub camera_mount: Isometry3,
    /// Eye-to-hand `tcp_from_target`, eye-in-hand `base_from_target`.
    pub target_mount: Isometry3,
    /// Standard deviations of the camera mounting.
    pub camera_mount_std: Option<PoseStdRecord>,
    /// Standard deviations of the target mounting.
    pub target_mount_std: Option<PoseStdRecord>,
    /// Method name (e.g. `shah+reprojection`).
    pub method: String,
    /// Free-form diagnostics (per-pose residuals, repeatability, leave-one-out).
    pub diagnostics: Value,
}

impl HandEyeRecord {
    fn eye_in_hand(&self) -> bool {
        self.setup == "eye_in_hand"
    }

    /// JSON keys of the two transforms: `("T_base_camera", "T_tcp_target")` or
    /// `("T_tcp_camera", "T_base_target")`.
    pub fn keys(&self) -> (&'static str, &'static str) {
        if self.eye_in_hand() {
            ("T_tcp_camera", "T_base_target")
        } else {
            ("T_base_camera", "T_tcp_target")
        }
    }
}

fn t_q(p: &Isometry3) -> Value {
    let t = p.translation.vector;
    json!({"t_m": [t.x, t.y, t.z], "q_wxyz": wxyz(&p.rotation), "q_xyzw": xyzw(&p.rotation)})
}

fn std_json(s: &PoseStdRecord) -> Value {
    json!({
        "rotation_rad": s.rotation_rad,
        "rotation_deg": s.rotation_rad.map(f64::to_degrees),
        "translation_m": s.translation_m,
        "translation_mm": s.translation_m.map(|v| v * 1e3),
    })
}

/// The partloc hand-eye JSON text.
pub fn handeye_json(r: &HandEyeRecord) -> String {
    let (kc, kt) = r.keys();
    let mut o = Map::new();
    o.insert("format".into(), json!("partloc_handeye"));
    o.insert("version".into(), json!(1));
    o.insert("setup".into(), json!(r.setup));
    o.insert(
        "convention".into(),
        json!({
            "T_a_b": "p_a = T_a_b * p_b (pose of frame b in frame a), 4x4 row-major",
            "units": "metres, radians (std also in mm / deg)",
            "quaternion": "Hamilton, unit; q_wxyz scalar first with w >= 0, q_xyzw scalar last",
            "frames": {"base": "robot base", "tcp": "robot tool centre point (base_from_tcp from the controller)",
                       "camera": "OpenCV optical (x right, y down, z forward)", "target": "calibration board"},
        }),
    );
    o.insert(kc.into(), json!(rows(&r.camera_mount)));
    o.insert(format!("{kc}_pose"), t_q(&r.camera_mount));
    o.insert(kt.into(), json!(rows(&r.target_mount)));
    o.insert(format!("{kt}_pose"), t_q(&r.target_mount));
    let mut std = Map::new();
    if let Some(s) = &r.camera_mount_std {
        std.insert(kc.into(), std_json(s));
    }
    if let Some(s) = &r.target_mount_std {
        std.insert(kt.into(), std_json(s));
    }
    o.insert("std".into(), Value::Object(std));
    o.insert("method".into(), json!(r.method));
    o.insert("diagnostics".into(), r.diagnostics.clone());
    // serde_json cannot fail on a Value tree.
    serde_json::to_string_pretty(&Value::Object(o)).unwrap_or_default() + "\n"
}

/// Writes [`handeye_json`].
pub fn write_handeye_json(path: impl AsRef<Path>, record: &HandEyeRecord) -> Result<()> {
    write_file(path.as_ref(), handeye_json(record).as_bytes())
}

/// Frame names of the ROS YAML (easy_handeye's parameter names).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RosFrames {
    /// `robot_base_frame`, e.g. `base_link`.
    pub robot_base_frame: String,
    /// `robot_effector_frame`, e.g. `tool0`.
    pub robot_effector_frame: String,
    /// `tracking_base_frame`: the camera frame the transform ends in, e.g.
    /// `camera_color_optical_frame`.
    pub tracking_base_frame: String,
    /// `tracking_marker_frame`, e.g. `calib_board`.
    pub tracking_marker_frame: String,
}

impl Default for RosFrames {
    fn default() -> Self {
        RosFrames {
            robot_base_frame: "base_link".into(),
            robot_effector_frame: "tool0".into(),
            tracking_base_frame: "camera_color_optical_frame".into(),
            tracking_marker_frame: "calib_board".into(),
        }
    }
}

/// ROS YAML in the layout of easy_handeye: `parameters` (frames, `eye_on_hand`) and
/// `transformation` (`x y z` metres, `qx qy qz qw`) of `robot_base_frame_from_tracking_base_frame`
/// (eye-to-hand) or `robot_effector_frame_from_tracking_base_frame` (eye-in-hand).
pub fn handeye_ros_yaml(r: &HandEyeRecord, frames: &RosFrames) -> String {
    let t = r.camera_mount.translation.vector;
    let q = xyzw(&r.camera_mount.rotation);
    let parent = if r.eye_in_hand() {
        &frames.robot_effector_frame
    } else {
        &frames.robot_base_frame
    };
    format!(
        "# partloc hand-eye result ({setup}, method {method}).\n\
         # transformation = pose of {child} in {parent}: p_{parent} = T * p_{child}; metres, \
         quaternion x y z w (Hamilton).\n\
         parameters:\n  eye_on_hand: {eoh}\n  robot_base_frame: {base}\n  robot_effector_frame: {eff}\n  \
         tracking_base_frame: {child}\n  tracking_marker_frame: {marker}\n\
         transformation:\n  x: {x:.9}\n  y: {y:.9}\n  z: {z:.9}\n  qx: {qx:.12}\n  qy: {qy:.12}\n  qz: {qz:.12}\n  qw: {qw:.12}\n",
        setup = r.setup,
        method = r.method,
        child = frames.tracking_base_frame,
        parent = parent,
        eoh = r.eye_in_hand(),
        base = frames.robot_base_frame,
        eff = frames.robot_effector_frame,
        marker = frames.tracking_marker_frame,
        x = t.x,
        y = t.y,
        z = t.z,
        qx = q[0],
        qy = q[1],
        qz = q[2],
        qw = q[3],
    )
}

/// Writes [`handeye_ros_yaml`].
pub fn write_handeye_ros_yaml(
    path: impl AsRef<Path>,
    record: &HandEyeRecord,
    frames: &RosFrames,
) -> Result<()> {
    write_file(path.as_ref(), handeye_ros_yaml(record, frames).as_bytes())
}

const RESULT: &str = "hand-eye result";

fn transform_value(v: &Value, field: &str) -> std::result::Result<Isometry3, FormatError> {
    let err = |m: String| FormatError::new(RESULT, m).in_field(field);
    if let Some(o) = v.as_object() {
        if let Some(m) = o.get("matrix") {
            return transform_value(m, field);
        }
        let t = o
            .get("t_m")
            .and_then(numbers)
            .ok_or_else(|| err("needs t_m with q_wxyz / q_xyzw, or a matrix".into()))?;
        if t.len() != 3 {
            return Err(err("t_m needs 3 values".into()));
        }
        let (q, first) = if let Some(q) = o.get("q_wxyz").and_then(numbers) {
            (q, true)
        } else if let Some(q) = o.get("q_xyzw").and_then(numbers) {
            (q, false)
        } else {
            return Err(err("needs q_wxyz or q_xyzw".into()));
        };
        if q.len() != 4 {
            return Err(err("the quaternion needs 4 values".into()));
        }
        let kind = if first {
            RotationKind::QuatWxyz
        } else {
            RotationKind::QuatXyzw
        };
        return pose_from_t_rot([t[0], t[1], t[2]], &q, LengthUnit::M, kind).map_err(err);
    }
    let vals = numbers(v).ok_or_else(|| err("must be a 4x4 matrix".into()))?;
    if vals.len() == 7 {
        // [tx ty tz qw qx qy qz] (handeye_synth's *_t_m_q_wxyz).
        return pose_from_t_rot(
            [vals[0], vals[1], vals[2]],
            &vals[3..],
            LengthUnit::M,
            RotationKind::QuatWxyz,
        )
        .map_err(err);
    }
    pose_from_matrix_values(&vals, LengthUnit::M).map_err(err)
}

/// Both transforms of a hand-eye result file.
#[derive(Debug, Clone, PartialEq)]
pub struct HandEyeFile {
    /// `eye_to_hand` or `eye_in_hand`.
    pub setup: String,
    /// Eye-to-hand `base_from_camera`, eye-in-hand `tcp_from_camera`.
    pub camera_mount: Isometry3,
    /// The target mounting, when the file has it (not in the ROS YAML).
    pub target_mount: Option<Isometry3>,
}

/// Parses a hand-eye result: partloc JSON, `handeye_synth.py`'s `ground_truth.json`, or the
/// easy_handeye-style YAML (tried when the text is not JSON).
pub fn parse_handeye(text: &str) -> std::result::Result<HandEyeFile, FormatError> {
    let doc: Value = match serde_json::from_str(text) {
        Ok(v) => v,
        Err(je) => match serde_saphyr::from_str::<Value>(text) {
            Ok(v) if v.is_object() => v,
            _ => {
                return Err(
                    FormatError::new(RESULT, format!("neither JSON ({je}) nor YAML"))
                        .at_line(je.line()),
                );
            }
        },
    };
    if let Some(tr) = doc.get("transformation") {
        let g = |k: &str| -> std::result::Result<f64, FormatError> {
            tr.get(k).and_then(Value::as_f64).ok_or_else(|| {
                FormatError::new(RESULT, "missing or not a number")
                    .in_field(format!("transformation.{k}"))
            })
        };
        let pose = pose_from_t_rot(
            [g("x")?, g("y")?, g("z")?],
            &[g("qx")?, g("qy")?, g("qz")?, g("qw")?],
            LengthUnit::M,
            RotationKind::QuatXyzw,
        )
        .map_err(|e| FormatError::new(RESULT, e).in_field("transformation"))?;
        let eoh = doc
            .get("parameters")
            .and_then(|p| p.get("eye_on_hand"))
            .or_else(|| doc.get("eye_on_hand"))
            .and_then(Value::as_bool)
            .unwrap_or(false);
        return Ok(HandEyeFile {
            setup: if eoh { "eye_in_hand" } else { "eye_to_hand" }.into(),
            camera_mount: pose,
            target_mount: None,
        });
    }
    let setup = doc
        .get("setup")
        .and_then(Value::as_str)
        .unwrap_or("eye_to_hand")
        .to_string();
    let (kc, kt) = if setup == "eye_in_hand" {
        ("T_tcp_camera", "T_base_target")
    } else {
        ("T_base_camera", "T_tcp_target")
    };
    let camera = doc
        .get(kc)
        .ok_or_else(|| FormatError::new(RESULT, format!("no '{kc}' transform")).in_field(kc))?;
    let camera_mount = transform_value(camera, kc)?;
    let target_mount = doc.get(kt).map(|v| transform_value(v, kt)).transpose()?;
    Ok(HandEyeFile {
        setup,
        camera_mount,
        target_mount,
    })
}

/// Reads a hand-eye result file ([`parse_handeye`]).
pub fn read_handeye(path: impl AsRef<Path>) -> Result<HandEyeFile> {
    let path = path.as_ref();
    let bytes = read_file(path)?;
    let text = in_file(
        path,
        String::from_utf8(bytes).map_err(|_| FormatError::new(RESULT, "file is not UTF-8 text")),
    )?;
    in_file(path, parse_handeye(&text))
}

/// `base_from_camera` of a fixed camera from a hand-eye result file (partloc JSON, ROS YAML or
/// `ground_truth.json`). Fails for an eye-in-hand result, whose camera moves with the tool.
pub fn read_camera_pose(path: impl AsRef<Path>) -> Result<Isometry3> {
    let path = path.as_ref();
    let f = read_handeye(path)?;
    if f.setup == "eye_in_hand" {
        return in_file(
            path,
            Err(FormatError::new(
                RESULT,
                "an eye-in-hand result: the camera moves with the tool, so base_from_camera is \
                 base_from_tcp * T_tcp_camera for the robot pose of the capture",
            )
            .in_field("setup")),
        );
    }
    Ok(f.camera_mount)
}
