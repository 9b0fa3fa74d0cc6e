//! Camera intrinsics files: ROS camera_info YAML, OpenCV FileStorage YAML, partloc JSON.
//!
//! [`read_camera`] reads any of them, deciding by content (not by extension):
//! - text starting with `{`: JSON. Accepted are partloc's calibration report (the camera under
//!   the `camera` key), a bare serialised [`CameraModel`], Open3D's `PinholeCameraIntrinsic`
//!   (`width`, `height`, column-major `intrinsic_matrix`), `K` + `dist` (+ `image_size`)
//!   documents such as `calib_synth.py`'s `ground_truth.json`, and BOP's `camera.json` (`fx`,
//!   `fy`, `cx`, `cy`, `width`, `height`, no distortion);
//! - YAML with a `%YAML:1.0` directive or `!!opencv-matrix` tags: OpenCV `FileStorage`. Its
//!   YAML 1.0 directive and the `!!opencv-matrix` tags are not YAML 1.2, so they are removed
//!   before parsing; the matrices are then ordinary `{rows, cols, dt, data}` maps. Keys
//!   `camera_matrix` / `cameraMatrix` / `K` and `distortion_coefficients` / `distCoeffs` / `D`
//!   are accepted, with the size in `image_width` / `image_height` (or `width` / `height`,
//!   or `image_size: [w, h]`);
//! - any other YAML: ROS camera_info (`image_width`, `image_height`, `camera_matrix`,
//!   `distortion_model`, `distortion_coefficients`, ...).
//!
//! Distortion coefficients are in OpenCV order (k1 k2 p1 p2 k3 k4 k5 k6). Four or five
//! coefficients give `plumb_bob` (k3 = 0 when absent), eight `rational_polynomial`; longer
//! OpenCV vectors (thin prism, tilt) are accepted only when the extra terms are zero.

use crate::error::{FormatError, Result, in_file, read_file, write_file};
use partloc_core::camera::{CameraModel, DistortionModel};
use serde_json::Value;
use std::path::Path;

const ROS: &str = "ROS camera_info";
const OPENCV: &str = "OpenCV FileStorage";
const JSON: &str = "camera JSON";

/// Reads camera intrinsics from any supported file (see the module doc).
pub fn read_camera(path: impl AsRef<Path>) -> Result<CameraModel> {
    let path = path.as_ref();
    let bytes = read_file(path)?;
    let text = String::from_utf8_lossy(&bytes);
    in_file(path, parse_camera(&text))
}

/// Parses camera intrinsics, deciding the format by content.
pub fn parse_camera(text: &str) -> std::result::Result<CameraModel, FormatError> {
    let t = text.trim_start_matches('\u{feff}').trim_start();
    if t.starts_with('{') {
        parse_camera_json(t)
    } else if t.starts_with("%YAML:1.") || t.contains("!!opencv-matrix") {
        parse_opencv_yaml(t)
    } else {
        parse_ros_camera_info(t)
    }
}

/// Parses a ROS camera_info YAML.
pub fn parse_ros_camera_info(text: &str) -> std::result::Result<CameraModel, FormatError> {
    let doc: Value =
        serde_saphyr::from_str(text).map_err(|e| FormatError::new(ROS, e.to_string()))?;
    if !doc.is_object() {
        return Err(FormatError::new(ROS, "not a YAML mapping"));
    }
    let width = dimension(&doc, &["image_width"], ROS)?;
    let height = dimension(&doc, &["image_height"], ROS)?;
    let k = matrix(&doc, "camera_matrix", Some((3, 3)), ROS)?;
    let dist = match doc.get("distortion_coefficients") {
        Some(Value::Null) | None => Vec::new(),
        Some(_) => matrix(&doc, "distortion_coefficients", None, ROS)?,
    };
    let model = match doc.get("distortion_model") {
        None | Some(Value::Null) => None,
        Some(Value::String(s)) => Some(s.clone()),
        Some(_) => {
            return Err(FormatError::new(ROS, "expected a string").in_field("distortion_model"));
        }
    };
    let model = match model.as_deref() {
        None => model_from_count(dist.len(), ROS)?,
        Some("plumb_bob") => DistortionModel::PlumbBob,
        Some("rational_polynomial") => DistortionModel::RationalPolynomial,
        Some("none") | Some("") => DistortionModel::None,
        Some(other) => {
            return Err(FormatError::new(
                ROS,
                format!(
                    "distortion model '{other}' is not supported (plumb_bob, rational_polynomial)"
                ),
            )
            .in_field("distortion_model"));
        }
    };
    camera_from_parts(width, height, &k, model, dist, ROS)
}

/// Parses an OpenCV `FileStorage` YAML file.
pub fn parse_opencv_yaml(text: &str) -> std::result::Result<CameraModel, FormatError> {
    // YAML 1.0 directive and OpenCV's custom tags are not YAML 1.2: drop them.
    let mut clean = String::with_capacity(text.len());
    for line in text.lines() {
        if line.trim_start().starts_with("%YAML") {
            clean.push('\n');
            continue;
        }
        clean.push_str(
            &line
                .replace("!!opencv-matrix", "")
                .replace("!!opencv-nd-matrix", ""),
        );
        clean.push('\n');
    }
    let doc: Value =
        serde_saphyr::from_str(&clean).map_err(|e| FormatError::new(OPENCV, e.to_string()))?;
    if !doc.is_object() {
        return Err(FormatError::new(OPENCV, "not a YAML mapping"));
    }
    let (width, height) = match doc.get("image_size").or_else(|| doc.get("imageSize")) {
        Some(v) => {
            let n = numbers(v).unwrap_or_default();
            if n.len() != 2 {
                return Err(
                    FormatError::new(OPENCV, "expected [width, height]").in_field("image_size")
                );
            }
            (
                to_dim(n[0], "image_size", OPENCV)?,
                to_dim(n[1], "image_size", OPENCV)?,
            )
        }
        None => (
            dimension(&doc, &["image_width", "width", "imageWidth"], OPENCV)?,
            dimension(&doc, &["image_height", "height", "imageHeight"], OPENCV)?,
        ),
    };
    let kkey = ["camera_matrix", "cameraMatrix", "K", "intrinsics"]
        .into_iter()
        .find(|k| doc.get(*k).is_some())
        .ok_or_else(|| FormatError::new(OPENCV, "missing").in_field("camera_matrix"))?;
    let k = matrix(&doc, kkey, Some((3, 3)), OPENCV)?;
    let dkey = [
        "distortion_coefficients",
        "distCoeffs",
        "dist_coeffs",
        "D",
        "distortion",
    ]
    .into_iter()
    .find(|k| doc.get(*k).is_some());
    let dist = match dkey {
        Some(key) => matrix(&doc, key, None, OPENCV)?,
        None => Vec::new(),
    };
    let model = match doc.get("distortion_model").and_then(|v| v.as_str()) {
        Some("rational_polynomial") => DistortionModel::RationalPolynomial,
        Some("plumb_bob") => DistortionModel::PlumbBob,
        _ => model_from_count(dist.len(), OPENCV)?,
    };
    camera_from_parts(width, height, &k, model, dist, OPENCV)
}

/// Parses a camera JSON document (see the module doc for the accepted layouts).
pub fn parse_camera_json(text: &str) -> std::result::Result<CameraModel, FormatError> {
    let doc: Value = serde_json::from_str(text)
        .map_err(|e| FormatError::new(JSON, e.to_string()).at_line(e.line()))?;
    let cam = doc.get("camera").unwrap_or(&doc);
    if cam.get("fx").is_some() && cam.get("model").is_none() {
        // BOP's camera.json: fx, fy, cx, cy, width, height (and depth_scale), no distortion.
        let g = |k: &str| {
            cam.get(k)
                .and_then(Value::as_f64)
                .ok_or_else(|| FormatError::new(JSON, "missing or not a number").in_field(k))
        };
        let k = [
            g("fx")?,
            0.0,
            g("cx")?,
            0.0,
            g("fy")?,
            g("cy")?,
            0.0,
            0.0,
            1.0,
        ];
        let width = dimension(cam, &["width"], JSON)?;
        let height = dimension(cam, &["height"], JSON)?;
        return camera_from_parts(width, height, &k, DistortionModel::None, Vec::new(), JSON);
    }
    if cam.get("fx").is_some() {
        let c: CameraModel = serde_json::from_value(cam.clone())
            .map_err(|e| FormatError::new(JSON, e.to_string()).in_field("camera"))?;
        c.validate()
            .map_err(|e| FormatError::new(JSON, e).in_field("camera"))?;
        return Ok(c);
    }
    if let Some(m) = doc.get("intrinsic_matrix") {
        // Open3D PinholeCameraIntrinsic: column-major 3x3.
        let v = numbers(m).filter(|v| v.len() == 9).ok_or_else(|| {
            FormatError::new(JSON, "expected 9 numbers").in_field("intrinsic_matrix")
        })?;
        let k = [v[0], v[3], v[6], v[1], v[4], v[7], v[2], v[5], v[8]];
        let width = dimension(&doc, &["width"], JSON)?;
        let height = dimension(&doc, &["height"], JSON)?;
        return camera_from_parts(width, height, &k, DistortionModel::None, Vec::new(), JSON);
    }
    if let Some(km) = doc.get("K") {
        let k = numbers(km)
            .filter(|v| v.len() == 9)
            .ok_or_else(|| FormatError::new(JSON, "expected a 3x3 matrix").in_field("K"))?;
        let dist = match doc.get("dist") {
            Some(d) => numbers(d)
                .ok_or_else(|| FormatError::new(JSON, "expected numbers").in_field("dist"))?,
            None => Vec::new(),
        };
        let (width, height) = match doc.get("image_size") {
            Some(s) => {
                let n = numbers(s).filter(|n| n.len() == 2).ok_or_else(|| {
                    FormatError::new(JSON, "expected [width, height]").in_field("image_size")
                })?;
                (
                    to_dim(n[0], "image_size", JSON)?,
                    to_dim(n[1], "image_size", JSON)?,
                )
            }
            None => (
                dimension(&doc, &["width", "image_width"], JSON)?,
                dimension(&doc, &["height", "image_height"], JSON)?,
            ),
        };
        let model = match doc.get("distortion_model").and_then(|v| v.as_str()) {
            Some("rational_polynomial") => DistortionModel::RationalPolynomial,
            Some("plumb_bob") => DistortionModel::PlumbBob,
            _ => model_from_count(dist.len(), JSON)?,
        };
        return camera_from_parts(width, height, &k, model, dist, JSON);
    }
    Err(FormatError::new(
        JSON,
        "no camera found (expected a 'camera' object, 'fx', 'intrinsic_matrix' or 'K')",
    ))
}

/// The ROS camera_info YAML of a camera (the layout `camera_calibration` writes).
///
/// The rectification matrix is the identity (monocular camera) and the projection matrix is
/// `[K | 0]`: the rectified image is the undistorted image with the same intrinsics. Use
/// [`ros_camera_info_yaml_with_projection`] to write the matrix ROS itself writes
/// (`partloc_calib::ros_projection_matrix`, alpha = 0).
pub fn ros_camera_info_yaml(camera: &CameraModel, camera_name: &str) -> String {
    let p = [
        camera.fx, 0.0, camera.cx, 0.0, 0.0, camera.fy, camera.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
    ];
    ros_camera_info_yaml_with_projection(camera, camera_name, &p)
}

/// The ROS camera_info YAML with a given 3x4 row-major projection matrix.
pub fn ros_camera_info_yaml_with_projection(
    camera: &CameraModel,
    camera_name: &str,
    projection: &[f64; 12],
) -> String {
    let fmt = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:.9}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let k = [
        camera.fx, 0.0, camera.cx, 0.0, camera.fy, camera.cy, 0.0, 0.0, 1.0,
    ];
    let (model, dist) = match camera.model {
        DistortionModel::None => ("plumb_bob", vec![0.0; 5]),
        m => {
            let mut d = camera.distortion.clone();
            d.resize(m.num_coefficients(), 0.0);
            (m.ros_name(), d)
        }
    };
    // Quote the name so that any string stays a YAML string.
    let name = serde_json::to_string(camera_name).unwrap_or_else(|_| "\"camera\"".into());
    format!(
        "image_width: {}\nimage_height: {}\ncamera_name: {}\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [{}]\n\
         distortion_model: {}\ndistortion_coefficients:\n  rows: 1\n  cols: {}\n  data: [{}]\n\
         rectification_matrix:\n  rows: 3\n  cols: 3\n  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]\n\
         projection_matrix:\n  rows: 3\n  cols: 4\n  data: [{}]\n",
        camera.width,
        camera.height,
        name,
        fmt(&k),
        model,
        dist.len(),
        fmt(&dist),
        fmt(projection)
    )
}

/// Writes a ROS camera_info YAML file.
pub fn write_ros_camera_info(
    path: impl AsRef<Path>,
    camera: &CameraModel,
    camera_name: &str,
) -> Result<()> {
    write_file(
        path.as_ref(),
        ros_camera_info_yaml(camera, camera_name).as_bytes(),
    )
}

/// Writes a ROS camera_info YAML file with a given projection matrix.
pub fn write_ros_camera_info_with_projection(
    path: impl AsRef<Path>,
    camera: &CameraModel,
    camera_name: &str,
    projection: &[f64; 12],
) -> Result<()> {
    write_file(
        path.as_ref(),
        ros_camera_info_yaml_with_projection(camera, camera_name, projection).as_bytes(),
    )
}

/// All numbers in a value (flattening nested arrays); `None` when something is not a number.
fn numbers(v: &Value) -> Option<Vec<f64>> {
    match v {
        Value::Number(n) => n.as_f64().map(|x| vec![x]),
        Value::Array(a) => {
            let mut out = Vec::with_capacity(a.len());
            for x in a {
                out.extend(numbers(x)?);
            }
            Some(out)
        }
        _ => None,
    }
}

fn to_dim(v: f64, field: &str, format: &'static str) -> std::result::Result<u32, FormatError> {
    if v.fract() == 0.0 && v > 0.0 && v < 1.0e6 {
        Ok(v as u32)
    } else {
        Err(
            FormatError::new(format, format!("expected a positive integer, got {v}"))
                .in_field(field),
        )
    }
}

/// The first present key among `keys`, as an image dimension.
fn dimension(
    doc: &Value,
    keys: &[&str],
    format: &'static str,
) -> std::result::Result<u32, FormatError> {
    for k in keys {
        if let Some(v) = doc.get(*k) {
            let n = v.as_f64().ok_or_else(|| {
                FormatError::new(format, "expected a number").in_field(k.to_string())
            })?;
            return to_dim(n, k, format);
        }
    }
    Err(FormatError::new(format, "missing").in_field(keys[0]))
}

/// A `{rows, cols, data}` matrix (or a bare list) under `key`, row-major.
fn matrix(
    doc: &Value,
    key: &str,
    shape: Option<(usize, usize)>,
    format: &'static str,
) -> std::result::Result<Vec<f64>, FormatError> {
    let v = doc
        .get(key)
        .ok_or_else(|| FormatError::new(format, "missing").in_field(key))?;
    let (data, rows, cols) = if v.is_object() {
        let data = v
            .get("data")
            .ok_or_else(|| FormatError::new(format, "missing").in_field(format!("{key}.data")))?;
        let data = numbers(data).ok_or_else(|| {
            FormatError::new(format, "expected a list of numbers").in_field(format!("{key}.data"))
        })?;
        let rows = v.get("rows").and_then(|r| r.as_u64()).map(|r| r as usize);
        let cols = v.get("cols").and_then(|r| r.as_u64()).map(|r| r as usize);
        (data, rows, cols)
    } else {
        let data = numbers(v).ok_or_else(|| {
            FormatError::new(format, "expected a matrix or a list of numbers").in_field(key)
        })?;
        (data, None, None)
    };
    if let (Some(r), Some(c)) = (rows, cols)
        && r * c != data.len()
    {
        return Err(FormatError::new(
            format,
            format!("rows x cols = {r} x {c} but {} values", data.len()),
        )
        .in_field(key));
    }
    if let Some((r, c)) = shape
        && data.len() != r * c
    {
        return Err(FormatError::new(
            format,
            format!("expected {r} x {c} = {} values, got {}", r * c, data.len()),
        )
        .in_field(key));
    }
    if data.iter().any(|x| !x.is_finite()) {
        return Err(FormatError::new(format, "non-finite value").in_field(key));
    }
    Ok(data)
}

fn model_from_count(
    n: usize,
    format: &'static str,
) -> std::result::Result<DistortionModel, FormatError> {
    Ok(match n {
        0 => DistortionModel::None,
        4 | 5 => DistortionModel::PlumbBob,
        8 | 12 | 14 => DistortionModel::RationalPolynomial,
        _ => {
            return Err(FormatError::new(
                format,
                format!("{n} distortion coefficients (expected 4, 5, 8, 12 or 14)"),
            )
            .in_field("distortion_coefficients"));
        }
    })
}

fn camera_from_parts(
    width: u32,
    height: u32,
    k: &[f64],
    model: DistortionModel,
    mut dist: Vec<f64>,
    format: &'static str,
) -> std::result::Result<CameraModel, FormatError> {
    let field = "camera_matrix";
    if k.len() != 9 {
        return Err(FormatError::new(format, "expected 9 values").in_field(field));
    }
    if k[1].abs() > 1e-9 * k[0].abs().max(1.0) {
        return Err(FormatError::new(
            format,
            format!(
                "skew {} is not supported (partloc cameras have zero skew)",
                k[1]
            ),
        )
        .in_field(field));
    }
    if k[3] != 0.0 || k[6] != 0.0 || k[7] != 0.0 || (k[8] - 1.0).abs() > 1e-12 {
        return Err(
            FormatError::new(format, "not a camera matrix (last row must be 0 0 1)")
                .in_field(field),
        );
    }
    let n = model.num_coefficients();
    if dist.len() > n {
        if dist[n..].iter().any(|v| *v != 0.0) {
            return Err(FormatError::new(
                format,
                format!(
                    "{} coefficients with non-zero terms beyond the {} of {}",
                    dist.len(),
                    n,
                    model.ros_name()
                ),
            )
            .in_field("distortion_coefficients"));
        }
        dist.truncate(n);
    }
    if model != DistortionModel::None {
        dist.resize(n, 0.0);
    }
    let cam = CameraModel {
        width,
        height,
        fx: k[0],
        fy: k[4],
        cx: k[2],
        cy: k[5],
        model,
        distortion: dist,
    };
    cam.validate()
        .map_err(|e| FormatError::new(format, e).in_field(field))?;
    Ok(cam)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// BOP's camera.json: a pinhole camera without distortion; a missing focal length is named.
    #[test]
    fn bop_camera_json_is_a_pinhole_camera() {
        let text = r#"{"cx": 319.5, "cy": 239.5, "depth_scale": 0.1, "fx": 570.0, "fy": 571.0, "height": 480, "width": 640}"#;
        let c = parse_camera(text).unwrap();
        assert_eq!((c.width, c.height), (640, 480));
        assert_eq!((c.fx, c.fy, c.cx, c.cy), (570.0, 571.0, 319.5, 239.5));
        let e = parse_camera(r#"{"fx": 570.0, "cx": 1, "cy": 1, "width": 2, "height": 2}"#)
            .unwrap_err();
        assert!(e.to_string().contains("fy"), "{e}");
    }

    fn cam() -> CameraModel {
        CameraModel {
            width: 640,
            height: 480,
            fx: 612.887735,
            fy: 611.960865,
            cx: 320.22835,
            cy: 236.058156,
            model: DistortionModel::PlumbBob,
            distortion: vec![0.097671, -0.144345, 0.004314, -0.001817, 0.0],
        }
    }

    #[test]
    fn ros_yaml_round_trip() {
        let text = ros_camera_info_yaml(&cam(), "d435: rgb");
        let back = parse_camera(&text).unwrap();
        assert_eq!(back.model, DistortionModel::PlumbBob);
        assert!((back.fx - cam().fx).abs() < 1e-9 && (back.cy - cam().cy).abs() < 1e-9);
        for (a, b) in back.distortion.iter().zip(&cam().distortion) {
            assert!((a - b).abs() < 1e-9);
        }
        let mut rat = cam();
        rat.model = DistortionModel::RationalPolynomial;
        rat.distortion = vec![0.1, -0.2, 0.001, 0.002, 0.03, 0.01, -0.02, 0.005];
        let back = parse_camera(&ros_camera_info_yaml(&rat, "x")).unwrap();
        assert_eq!(back.model, DistortionModel::RationalPolynomial);
        assert_eq!(back.distortion.len(), 8);
        assert!((back.distortion[7] - 0.005).abs() < 1e-12);
    }

    #[test]
    fn projection_matrix_is_written_as_given() {
        let p = [1.0, 0.0, 2.0, 0.0, 0.0, 3.0, 4.0, 0.0, 0.0, 0.0, 1.0, 0.0];
        let text = ros_camera_info_yaml_with_projection(&cam(), "c", &p);
        let doc: Value = serde_saphyr::from_str(&text).unwrap();
        let data = numbers(&doc["projection_matrix"]["data"]).unwrap();
        assert_eq!(data, p.to_vec());
        assert_eq!(parse_camera(&text).unwrap(), cam());
    }

    #[test]
    fn opencv_filestorage_with_header_and_tags() {
        let text = "%YAML:1.0\n---\ncalibration_time: \"Mon Jan  1\"\nimage_width: 640\nimage_height: 480\n\
                    camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 5.1331e+02, 0., 3.0982e+02, 0.,\n       5.1266e+02, 2.437e+02, 0., 0., 1. ]\n\
                    distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ 6.5e-02, -4.7e-01, 3.9e-03,\n       1.5e-04, 5.08e-01 ]\navg_reprojection_error: 0.57\n";
        let c = parse_camera(text).unwrap();
        assert_eq!((c.width, c.height), (640, 480));
        assert!((c.fx - 513.31).abs() < 1e-9 && (c.cy - 243.7).abs() < 1e-9);
        assert_eq!(c.model, DistortionModel::PlumbBob);
        assert!((c.distortion[4] - 0.508).abs() < 1e-12);
    }

    #[test]
    fn json_layouts() {
        let report = format!(
            "{{\"camera\": {}, \"rms_px\": 0.2}}",
            serde_json::to_string(&cam()).unwrap()
        );
        assert_eq!(parse_camera(&report).unwrap(), cam());
        let o3d = "{\"width\": 640, \"height\": 480, \"intrinsic_matrix\": [616.5, 0, 0, 0, 616.6, 0, 323.4, 233.9, 1]}";
        let c = parse_camera(o3d).unwrap();
        assert!((c.cx - 323.4).abs() < 1e-12 && (c.fy - 616.6).abs() < 1e-12);
        let gt = "{\"image_size\": [640, 480], \"K\": [[630.5, 0, 321.8], [0, 633.1, 239.3], [0, 0, 1]], \"dist\": [0.1, -0.3, 0.004, -0.006, 0.1]}";
        let c = parse_camera(gt).unwrap();
        assert_eq!(c.model, DistortionModel::PlumbBob);
        assert!((c.distortion[4] - 0.1).abs() < 1e-12);
    }

    #[test]
    fn errors_name_the_field() {
        let text = ros_camera_info_yaml(&cam(), "c").replace(
            "rows: 3\n  cols: 3\n  data: [612",
            "rows: 3\n  cols: 3\n  data: [\"x\", 612",
        );
        let e = parse_camera(&text).unwrap_err();
        assert_eq!(e.field.as_deref(), Some("camera_matrix.data"), "{e}");
        let e = parse_camera("image_width: 640\n").unwrap_err();
        assert_eq!(e.field.as_deref(), Some("image_height"), "{e}");
        let bad_model = ros_camera_info_yaml(&cam(), "c").replace("plumb_bob", "equidistant");
        let e = parse_camera(&bad_model).unwrap_err();
        assert_eq!(e.field.as_deref(), Some("distortion_model"));
        let e = parse_camera("{\"width\": 3}").unwrap_err();
        assert!(e.to_string().contains("no camera"), "{e}");
        let neg = ros_camera_info_yaml(&cam(), "c").replace("612.887735000", "-612.887735000");
        assert!(parse_camera(&neg).is_err());
    }
}
