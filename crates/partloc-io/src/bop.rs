//! BOP datasets: models, cameras, ground truth, targets, results CSV.
//!
//! Layout (Benchmark for 6D Object Pose estimation, bop.felk.cvut.cz):
//! ```text
//! ROOT/camera.json                        fx fy cx cy width height depth_scale
//! ROOT/models/obj_XXXXXX.ply              meshes in millimetres
//! ROOT/models/models_info.json            diameter, min_x/y/z, size_x/y/z (mm), symmetries
//! ROOT/SPLIT/SSSSSS/scene_camera.json     per image: cam_K, depth_scale, [cam_R_w2c, cam_t_w2c]
//! ROOT/SPLIT/SSSSSS/scene_gt.json         per image: [{obj_id, cam_R_m2c, cam_t_m2c}]
//! ROOT/SPLIT/SSSSSS/scene_gt_info.json    per image: [{bbox_obj, bbox_visib, px_count_*, visib_fract}]
//! ROOT/SPLIT/SSSSSS/depth/IIIIII.png      uint16, depth_mm = value * depth_scale
//! ROOT/SPLIT/SSSSSS/rgb/IIIIII.png|jpg
//! ROOT/SPLIT/SSSSSS/mask_visib/IIIIII_GGGGGG.png
//! ROOT/test_targets_bop19.json            [{scene_id, im_id, obj_id, inst_count}]
//! ```
//! Units: BOP stores translations and model geometry in millimetres. This module converts poses
//! at the boundary: every [`Isometry3`] here is in **metres** (`camera_from_model`, BOP's
//! `cam_R_m2c` / `cam_t_m2c`; `camera_from_world`, BOP's `cam_R_w2c` / `cam_t_w2c`). Values
//! named `*_mm` stay in millimetres as in the files. Model meshes are returned as read (mm);
//! [`write_models`] takes meshes in metres and writes millimetres.
//!
//! Results CSV: `scene_id,im_id,obj_id,score,R,t,time`, R as 9 row-major values separated by
//! spaces, t as 3 values in mm, time in seconds per image (-1 = unknown).

use crate::error::{Error, FormatError, Result, in_file, read_file, write_file};
use nalgebra::{Matrix3, Matrix4, Vector3};
use partloc_core::camera::CameraModel;
use partloc_core::image::{DepthImage, GrayImage, RgbImage};
use partloc_core::{Isometry3, TriangleMesh};
use serde_json::{Map, Value};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

const FORMAT: &str = "BOP";

/// A rotational symmetry about an axis (BOP `symmetries_continuous`).
#[derive(Debug, Clone, PartialEq)]
pub struct ContinuousSymmetry {
    /// Unit axis in model coordinates.
    pub axis: Vector3<f64>,
    /// A point on the axis, millimetres (model frame).
    pub offset_mm: Vector3<f64>,
}

/// One entry of `models_info.json`.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelInfo {
    /// Object id.
    pub obj_id: u32,
    /// Largest distance between two model points (mm).
    pub diameter_mm: f64,
    /// Minimum corner of the bounding box (mm).
    pub min_mm: [f64; 3],
    /// Extent of the bounding box (mm).
    pub size_mm: [f64; 3],
    /// Discrete symmetries (model-from-model transforms, metres), identity not included.
    pub symmetries_discrete: Vec<Isometry3>,
    /// Continuous symmetries.
    pub symmetries_continuous: Vec<ContinuousSymmetry>,
}

impl ModelInfo {
    /// Diameter in metres.
    pub fn diameter_m(&self) -> f64 {
        self.diameter_mm * 1e-3
    }
}

/// Ground truth of one instance in one image.
#[derive(Debug, Clone, PartialEq)]
pub struct BopGt {
    /// Object id.
    pub obj_id: u32,
    /// Model to camera (metres).
    pub camera_from_model: Isometry3,
}

/// Visibility statistics of one instance (`scene_gt_info.json`).
#[derive(Debug, Clone, PartialEq)]
pub struct BopGtInfo {
    /// `[x, y, w, h]` of the object's projection (unoccluded); -1 when not in view.
    pub bbox_obj: [i64; 4],
    /// `[x, y, w, h]` of the visible part.
    pub bbox_visib: [i64; 4],
    /// Pixels of the unoccluded projection.
    pub px_count_all: usize,
    /// Visible pixels with valid depth.
    pub px_count_valid: usize,
    /// Visible pixels.
    pub px_count_visib: usize,
    /// Visible fraction.
    pub visib_fract: f64,
}

/// One image of a scene, as listed by the scene's JSON files (images are read on demand).
#[derive(Debug, Clone, PartialEq)]
pub struct BopImage {
    /// Image id.
    pub im_id: u32,
    /// Intrinsics (`cam_K` plus the image size from `camera.json` or the depth PNG).
    pub camera: CameraModel,
    /// Millimetres per depth unit.
    pub depth_scale_mm: f64,
    /// World to camera (metres), when the scene camera file has `cam_R_w2c` / `cam_t_w2c`.
    pub camera_from_world: Option<Isometry3>,
    /// Ground truth (empty when the split has no `scene_gt.json`).
    pub gt: Vec<BopGt>,
    /// Visibility statistics, parallel to `gt` (empty when there is no `scene_gt_info.json`).
    pub gt_info: Vec<BopGtInfo>,
    /// The depth PNG.
    pub depth_path: PathBuf,
    /// The colour image (`rgb/` PNG or JPEG, or `gray/`), if present.
    pub rgb_path: Option<PathBuf>,
    /// The visible masks, parallel to `gt`, for those that exist on disk.
    pub mask_visib_paths: Vec<PathBuf>,
}

impl BopImage {
    /// Reads the 16-bit depth image.
    pub fn read_depth(&self) -> Result<DepthImage> {
        crate::image::read_depth_png(&self.depth_path)
    }
}

/// One scene folder.
#[derive(Debug, Clone, PartialEq)]
pub struct BopScene {
    /// Scene id.
    pub scene_id: u32,
    /// The scene folder.
    pub dir: PathBuf,
    /// Images in increasing `im_id`.
    pub images: Vec<BopImage>,
}

/// An evaluation target (`test_targets_bop19.json`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BopTarget {
    /// Scene id.
    pub scene_id: u32,
    /// Image id.
    pub im_id: u32,
    /// Object id.
    pub obj_id: u32,
    /// Number of instances to find.
    pub inst_count: u32,
}

/// A BOP dataset split opened for reading.
#[derive(Debug, Clone, PartialEq)]
pub struct BopDataset {
    /// Dataset root.
    pub root: PathBuf,
    /// Split name (`test`, `val`, ...).
    pub split: String,
    /// Models in increasing `obj_id`.
    pub models: Vec<ModelInfo>,
    /// Scenes in increasing `scene_id`.
    pub scenes: Vec<BopScene>,
    /// Targets, when `SPLIT_targets_bop19.json` exists (`test_targets_bop19.json` for split
    /// variants named `test*`).
    pub targets: Option<Vec<BopTarget>>,
}

fn fmt_err(path: &Path, key: &str, msg: impl Into<String>) -> Error {
    Error::Format {
        path: path.to_path_buf(),
        source: FormatError::new(FORMAT, msg).in_field(key),
    }
}

fn read_json(path: &Path) -> Result<Value> {
    let bytes = read_file(path)?;
    serde_json::from_slice(&bytes).map_err(|e| Error::Format {
        path: path.to_path_buf(),
        source: FormatError::new(FORMAT, format!("invalid JSON: {e}")).at_line(e.line()),
    })
}

/// A JSON object, or an error naming `key`.
fn as_object<'a>(v: &'a Value, path: &Path, key: &str) -> Result<&'a Map<String, Value>> {
    v.as_object()
        .ok_or_else(|| fmt_err(path, key, "expected a JSON object"))
}

fn field<'a>(obj: &'a Map<String, Value>, path: &Path, ctx: &str, name: &str) -> Result<&'a Value> {
    obj.get(name)
        .ok_or_else(|| fmt_err(path, &format!("{ctx}.{name}"), "missing"))
}

fn number(v: &Value, path: &Path, key: &str) -> Result<f64> {
    v.as_f64()
        .filter(|x| x.is_finite())
        .ok_or_else(|| fmt_err(path, key, format!("expected a number, got {v}")))
}

fn numbers(v: &Value, n: usize, path: &Path, key: &str) -> Result<Vec<f64>> {
    let arr = v
        .as_array()
        .ok_or_else(|| fmt_err(path, key, format!("expected an array of {n} numbers")))?;
    if arr.len() != n {
        return Err(fmt_err(
            path,
            key,
            format!("expected {n} numbers, got {}", arr.len()),
        ));
    }
    arr.iter()
        .enumerate()
        .map(|(i, x)| number(x, path, &format!("{key}[{i}]")))
        .collect()
}

fn uint(v: &Value, path: &Path, key: &str) -> Result<u64> {
    v.as_u64().ok_or_else(|| {
        fmt_err(
            path,
            key,
            format!("expected a non-negative integer, got {v}"),
        )
    })
}

fn id_key(k: &str, path: &Path) -> Result<u32> {
    k.parse::<u32>()
        .map_err(|_| fmt_err(path, k, "key is not a non-negative integer id"))
}

/// Pose from a row-major R and t in millimetres, as metres.
fn pose_from_bop(r: &[f64], t_mm: &[f64], path: &Path, key: &str) -> Result<Isometry3> {
    let m = Matrix4::new(
        r[0],
        r[1],
        r[2],
        t_mm[0] * 1e-3,
        r[3],
        r[4],
        r[5],
        t_mm[1] * 1e-3,
        r[6],
        r[7],
        r[8],
        t_mm[2] * 1e-3,
        0.0,
        0.0,
        0.0,
        1.0,
    );
    partloc_core::transform::isometry_from_matrix(&m).map_err(|e| fmt_err(path, key, e))
}

/// Row-major R and t in millimetres of a pose in metres.
fn pose_to_bop(p: &Isometry3) -> ([f64; 9], [f64; 3]) {
    let r = p.rotation.to_rotation_matrix().into_inner();
    let mut rr = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            rr[3 * i + j] = r[(i, j)];
        }
    }
    let t = p.translation.vector * 1e3;
    (rr, [t.x, t.y, t.z])
}

/// Parses `models_info.json`.
pub fn parse_models_info(v: &Value, path: &Path) -> Result<Vec<ModelInfo>> {
    let obj = as_object(v, path, "<root>")?;
    let mut out = Vec::new();
    for (k, m) in obj {
        let obj_id = id_key(k, path)?;
        let mo = as_object(m, path, k)?;
        let g = |name: &str| -> Result<f64> {
            number(field(mo, path, k, name)?, path, &format!("{k}.{name}"))
        };
        let mut symmetries_discrete = Vec::new();
        if let Some(s) = mo.get("symmetries_discrete") {
            let key = format!("{k}.symmetries_discrete");
            let arr = s
                .as_array()
                .ok_or_else(|| fmt_err(path, &key, "expected an array of 4x4 matrices"))?;
            for (i, t) in arr.iter().enumerate() {
                let key = format!("{key}[{i}]");
                let m = numbers(t, 16, path, &key)?;
                let r = [m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]];
                let tt = [m[3], m[7], m[11]];
                if (m[12].abs() + m[13].abs() + m[14].abs() + (m[15] - 1.0).abs()) > 1e-6 {
                    return Err(fmt_err(path, &key, "last row must be 0 0 0 1"));
                }
                symmetries_discrete.push(pose_from_bop(&r, &tt, path, &key)?);
            }
        }
        let mut symmetries_continuous = Vec::new();
        if let Some(s) = mo.get("symmetries_continuous") {
            let key = format!("{k}.symmetries_continuous");
            let arr = s
                .as_array()
                .ok_or_else(|| fmt_err(path, &key, "expected an array of {axis, offset}"))?;
            for (i, c) in arr.iter().enumerate() {
                let key = format!("{key}[{i}]");
                let co = as_object(c, path, &key)?;
                let a = numbers(
                    field(co, path, &key, "axis")?,
                    3,
                    path,
                    &format!("{key}.axis"),
                )?;
                let o = numbers(
                    field(co, path, &key, "offset")?,
                    3,
                    path,
                    &format!("{key}.offset"),
                )?;
                let axis = Vector3::new(a[0], a[1], a[2]);
                let n = axis.norm();
                if n.is_nan() || n < 1e-12 {
                    return Err(fmt_err(path, &format!("{key}.axis"), "zero axis"));
                }
                symmetries_continuous.push(ContinuousSymmetry {
                    axis: axis / n,
                    offset_mm: Vector3::new(o[0], o[1], o[2]),
                });
            }
        }
        out.push(ModelInfo {
            obj_id,
            diameter_mm: g("diameter")?,
            min_mm: [g("min_x")?, g("min_y")?, g("min_z")?],
            size_mm: [g("size_x")?, g("size_y")?, g("size_z")?],
            symmetries_discrete,
            symmetries_continuous,
        });
    }
    out.sort_by_key(|m| m.obj_id);
    Ok(out)
}

/// Reads `models_info.json`.
pub fn read_models_info(path: impl AsRef<Path>) -> Result<Vec<ModelInfo>> {
    let path = path.as_ref();
    parse_models_info(&read_json(path)?, path)
}

/// Per-image camera data of `scene_camera.json`: `(cam_K, depth_scale, camera_from_world)`.
type SceneCamera = ([f64; 9], f64, Option<Isometry3>);

fn parse_scene_camera(v: &Value, path: &Path) -> Result<BTreeMap<u32, SceneCamera>> {
    let obj = as_object(v, path, "<root>")?;
    let mut out = BTreeMap::new();
    for (k, c) in obj {
        let im = id_key(k, path)?;
        let co = as_object(c, path, k)?;
        let kk = numbers(field(co, path, k, "cam_K")?, 9, path, &format!("{k}.cam_K"))?;
        let ds = match co.get("depth_scale") {
            Some(d) => number(d, path, &format!("{k}.depth_scale"))?,
            None => 1.0,
        };
        let w2c = match (co.get("cam_R_w2c"), co.get("cam_t_w2c")) {
            (Some(r), Some(t)) => {
                let r = numbers(r, 9, path, &format!("{k}.cam_R_w2c"))?;
                let t = numbers(t, 3, path, &format!("{k}.cam_t_w2c"))?;
                Some(pose_from_bop(&r, &t, path, &format!("{k}.cam_R_w2c"))?)
            }
            (None, None) => None,
            _ => {
                return Err(fmt_err(
                    path,
                    k,
                    "cam_R_w2c and cam_t_w2c must both be present or both absent",
                ));
            }
        };
        let mut karr = [0.0; 9];
        karr.copy_from_slice(&kk);
        out.insert(im, (karr, ds, w2c));
    }
    Ok(out)
}

fn parse_scene_gt(v: &Value, path: &Path) -> Result<BTreeMap<u32, Vec<BopGt>>> {
    let obj = as_object(v, path, "<root>")?;
    let mut out = BTreeMap::new();
    for (k, list) in obj {
        let im = id_key(k, path)?;
        let arr = list
            .as_array()
            .ok_or_else(|| fmt_err(path, k, "expected an array of instances"))?;
        let mut gts = Vec::new();
        for (i, g) in arr.iter().enumerate() {
            let key = format!("{k}[{i}]");
            let go = as_object(g, path, &key)?;
            let r = numbers(
                field(go, path, &key, "cam_R_m2c")?,
                9,
                path,
                &format!("{key}.cam_R_m2c"),
            )?;
            let t = numbers(
                field(go, path, &key, "cam_t_m2c")?,
                3,
                path,
                &format!("{key}.cam_t_m2c"),
            )?;
            let obj_id = uint(
                field(go, path, &key, "obj_id")?,
                path,
                &format!("{key}.obj_id"),
            )?;
            gts.push(BopGt {
                obj_id: u32::try_from(obj_id)
                    .map_err(|_| fmt_err(path, &format!("{key}.obj_id"), "too large"))?,
                camera_from_model: pose_from_bop(&r, &t, path, &format!("{key}.cam_R_m2c"))?,
            });
        }
        out.insert(im, gts);
    }
    Ok(out)
}

fn bbox(v: &Value, path: &Path, key: &str) -> Result<[i64; 4]> {
    let n = numbers(v, 4, path, key)?;
    Ok([n[0] as i64, n[1] as i64, n[2] as i64, n[3] as i64])
}

fn parse_scene_gt_info(v: &Value, path: &Path) -> Result<BTreeMap<u32, Vec<BopGtInfo>>> {
    let obj = as_object(v, path, "<root>")?;
    let mut out = BTreeMap::new();
    for (k, list) in obj {
        let im = id_key(k, path)?;
        let arr = list
            .as_array()
            .ok_or_else(|| fmt_err(path, k, "expected an array of instances"))?;
        let mut infos = Vec::new();
        for (i, g) in arr.iter().enumerate() {
            let key = format!("{k}[{i}]");
            let go = as_object(g, path, &key)?;
            let f = |name: &str| field(go, path, &key, name);
            let kf = |name: &str| format!("{key}.{name}");
            infos.push(BopGtInfo {
                bbox_obj: bbox(f("bbox_obj")?, path, &kf("bbox_obj"))?,
                bbox_visib: bbox(f("bbox_visib")?, path, &kf("bbox_visib"))?,
                px_count_all: uint(f("px_count_all")?, path, &kf("px_count_all"))? as usize,
                px_count_valid: uint(f("px_count_valid")?, path, &kf("px_count_valid"))? as usize,
                px_count_visib: uint(f("px_count_visib")?, path, &kf("px_count_visib"))? as usize,
                visib_fract: number(f("visib_fract")?, path, &kf("visib_fract"))?,
            });
        }
        out.insert(im, infos);
    }
    Ok(out)
}

/// Parses a targets file.
pub fn parse_targets(v: &Value, path: &Path) -> Result<Vec<BopTarget>> {
    let arr = v
        .as_array()
        .ok_or_else(|| fmt_err(path, "<root>", "expected an array of targets"))?;
    arr.iter()
        .enumerate()
        .map(|(i, t)| {
            let key = format!("[{i}]");
            let o = as_object(t, path, &key)?;
            let g = |name: &str| -> Result<u32> {
                let v = uint(field(o, path, &key, name)?, path, &format!("{key}.{name}"))?;
                u32::try_from(v).map_err(|_| fmt_err(path, &format!("{key}.{name}"), "too large"))
            };
            Ok(BopTarget {
                scene_id: g("scene_id")?,
                im_id: g("im_id")?,
                obj_id: g("obj_id")?,
                inst_count: g("inst_count")?,
            })
        })
        .collect()
}

/// Width and height from a PNG header (without decoding the image).
fn png_size(path: &Path) -> Result<(u32, u32)> {
    let bytes = read_file(path)?;
    let dec = png::Decoder::new(std::io::Cursor::new(bytes));
    let reader = dec.read_info().map_err(|e| Error::Format {
        path: path.to_path_buf(),
        source: FormatError::new("PNG", e.to_string()),
    })?;
    let info = reader.info();
    Ok((info.width, info.height))
}

fn first_existing(candidates: &[PathBuf]) -> Option<PathBuf> {
    candidates.iter().find(|p| p.is_file()).cloned()
}

impl BopDataset {
    /// Opens `root` and indexes split `split` (models info, all scenes and their JSON files).
    /// Images are not read.
    pub fn open(root: impl AsRef<Path>, split: &str) -> Result<BopDataset> {
        let root = root.as_ref().to_path_buf();
        let info_path = root.join("models").join("models_info.json");
        let models = if info_path.is_file() {
            read_models_info(&info_path)?
        } else {
            Vec::new()
        };
        // camera.json gives the image size; without it the first depth PNG does.
        let cam_path = root.join("camera.json");
        let mut size: Option<(u32, u32)> = None;
        if cam_path.is_file() {
            let v = read_json(&cam_path)?;
            let o = as_object(&v, &cam_path, "<root>")?;
            let w = uint(field(o, &cam_path, "", "width")?, &cam_path, "width")?;
            let h = uint(field(o, &cam_path, "", "height")?, &cam_path, "height")?;
            size = Some((
                u32::try_from(w).map_err(|_| fmt_err(&cam_path, "width", "too large"))?,
                u32::try_from(h).map_err(|_| fmt_err(&cam_path, "height", "too large"))?,
            ));
        }
        let split_dir = root.join(split);
        let entries = std::fs::read_dir(&split_dir).map_err(|source| Error::Io {
            path: split_dir.clone(),
            source,
        })?;
        let mut scene_dirs: Vec<(u32, PathBuf)> = Vec::new();
        for e in entries {
            let e = e.map_err(|source| Error::Io {
                path: split_dir.clone(),
                source,
            })?;
            let p = e.path();
            if !p.is_dir() {
                continue;
            }
            if let Some(id) = p
                .file_name()
                .and_then(|n| n.to_str())
                .and_then(|n| n.parse::<u32>().ok())
            {
                scene_dirs.push((id, p));
            }
        }
        scene_dirs.sort();
        let mut scenes = Vec::new();
        for (scene_id, dir) in scene_dirs {
            scenes.push(Self::open_scene(scene_id, &dir, &mut size)?);
        }
        // BOP names the file after the split; split variants (test_primesense, ...) share
        // test_targets_bop19.json.
        let mut targets_path = root.join(format!("{split}_targets_bop19.json"));
        if !targets_path.is_file() && split.starts_with("test") {
            targets_path = root.join("test_targets_bop19.json");
        }
        let targets = if targets_path.is_file() {
            Some(parse_targets(&read_json(&targets_path)?, &targets_path)?)
        } else {
            None
        };
        Ok(BopDataset {
            root,
            split: split.to_string(),
            models,
            scenes,
            targets,
        })
    }

    fn open_scene(scene_id: u32, dir: &Path, size: &mut Option<(u32, u32)>) -> Result<BopScene> {
        let cam_path = dir.join("scene_camera.json");
        let cams = parse_scene_camera(&read_json(&cam_path)?, &cam_path)?;
        let gt_path = dir.join("scene_gt.json");
        let mut gts = if gt_path.is_file() {
            parse_scene_gt(&read_json(&gt_path)?, &gt_path)?
        } else {
            BTreeMap::new()
        };
        let info_path = dir.join("scene_gt_info.json");
        let mut infos = if info_path.is_file() {
            parse_scene_gt_info(&read_json(&info_path)?, &info_path)?
        } else {
            BTreeMap::new()
        };
        let mut images = Vec::new();
        for (&im_id, &(k, depth_scale_mm, camera_from_world)) in &cams {
            let name = format!("{im_id:06}");
            let depth_path = dir.join("depth").join(format!("{name}.png"));
            let (w, h) = match *size {
                Some(s) => s,
                None => {
                    let s = png_size(&depth_path)?;
                    *size = Some(s);
                    s
                }
            };
            let camera = CameraModel::pinhole(w, h, k[0], k[4], k[2], k[5]);
            camera
                .validate()
                .map_err(|e| fmt_err(&cam_path, &format!("{im_id}.cam_K"), e))?;
            let gt = gts.remove(&im_id).unwrap_or_default();
            let gt_info = infos.remove(&im_id).unwrap_or_default();
            if !gt_info.is_empty() && gt_info.len() != gt.len() {
                return Err(fmt_err(
                    &info_path,
                    &im_id.to_string(),
                    format!(
                        "{} entries but scene_gt.json has {} instances",
                        gt_info.len(),
                        gt.len()
                    ),
                ));
            }
            let rgb_path = first_existing(&[
                dir.join("rgb").join(format!("{name}.png")),
                dir.join("rgb").join(format!("{name}.jpg")),
                dir.join("gray").join(format!("{name}.png")),
                dir.join("gray").join(format!("{name}.tif")),
            ]);
            let mask_visib_paths = (0..gt.len())
                .map(|g| dir.join("mask_visib").join(format!("{name}_{g:06}.png")))
                .filter(|p| p.is_file())
                .collect();
            images.push(BopImage {
                im_id,
                camera,
                depth_scale_mm,
                camera_from_world,
                gt,
                gt_info,
                depth_path,
                rgb_path,
                mask_visib_paths,
            });
        }
        if let Some((&im, _)) = gts.iter().next() {
            return Err(fmt_err(
                &gt_path,
                &im.to_string(),
                "image has no entry in scene_camera.json",
            ));
        }
        Ok(BopScene {
            scene_id,
            dir: dir.to_path_buf(),
            images,
        })
    }

    /// Path of the model mesh of `obj_id` (`models/obj_XXXXXX.ply`, millimetres).
    pub fn model_path(&self, obj_id: u32) -> PathBuf {
        model_path(&self.root, obj_id)
    }

    /// Reads the model mesh of `obj_id`, converted from BOP's millimetres to metres.
    pub fn read_model_m(&self, obj_id: u32) -> Result<TriangleMesh> {
        let mut m = crate::read_mesh(self.model_path(obj_id))?;
        m.scale(1e-3);
        Ok(m)
    }

    /// The `models_info.json` entry of `obj_id`.
    pub fn model_info(&self, obj_id: u32) -> Option<&ModelInfo> {
        self.models.iter().find(|m| m.obj_id == obj_id)
    }

    /// A scene by id.
    pub fn scene(&self, scene_id: u32) -> Option<&BopScene> {
        self.scenes.iter().find(|s| s.scene_id == scene_id)
    }
}

/// `ROOT/models/obj_XXXXXX.ply`.
pub fn model_path(root: &Path, obj_id: u32) -> PathBuf {
    root.join("models").join(format!("obj_{obj_id:06}.ply"))
}

// ---------------------------------------------------------------------------------------------
// Writing
// ---------------------------------------------------------------------------------------------

/// Everything about one image that a dataset writer needs (the shape of
/// `partloc_synth::SynthImage`, without depending on that crate).
#[derive(Debug, Clone, PartialEq)]
pub struct BopFrame {
    /// Scene id.
    pub scene_id: u32,
    /// Image id.
    pub im_id: u32,
    /// Intrinsics (only K and the size are written).
    pub camera: CameraModel,
    /// Millimetres per depth unit.
    pub depth_scale_mm: f64,
    /// World to camera (metres), written as `cam_R_w2c` / `cam_t_w2c` when present.
    pub camera_from_world: Option<Isometry3>,
    /// 16-bit depth.
    pub depth: DepthImage,
    /// Colour image, written to `rgb/` when present.
    pub rgb: Option<RgbImage>,
    /// Ground truth.
    pub gt: Vec<BopGt>,
    /// Visibility statistics, parallel to `gt` (may be empty: then no `scene_gt_info.json`
    /// entry is written for the image).
    pub gt_info: Vec<BopGtInfo>,
    /// Visible masks, parallel to `gt` (may be empty).
    pub masks_visib: Vec<GrayImage>,
}

fn create_dir(p: &Path) -> Result<()> {
    std::fs::create_dir_all(p).map_err(|source| Error::Io {
        path: p.to_path_buf(),
        source,
    })
}

fn write_json(path: &Path, v: &Value) -> Result<()> {
    let text = serde_json::to_string_pretty(v).map_err(|e| Error::Format {
        path: path.to_path_buf(),
        source: FormatError::new(FORMAT, e.to_string()),
    })?;
    write_file(path, (text + "\n").as_bytes())
}

/// Writes a JSON object whose keys are integer ids, in numeric order (serde_json's map sorts
/// keys as strings).
fn write_id_map(path: &Path, entries: &BTreeMap<u32, Value>) -> Result<()> {
    let mut s = String::from("{\n");
    for (i, (k, v)) in entries.iter().enumerate() {
        let body = serde_json::to_string_pretty(v).map_err(|e| Error::Format {
            path: path.to_path_buf(),
            source: FormatError::new(FORMAT, e.to_string()),
        })?;
        let body = body.replace('\n', "\n  ");
        let sep = if i + 1 < entries.len() { "," } else { "" };
        let _ = writeln!(s, "  \"{k}\": {body}{sep}");
    }
    s.push_str("}\n");
    write_file(path, s.as_bytes())
}

fn f64s(v: &[f64]) -> Value {
    Value::Array(v.iter().map(|&x| Value::from(x)).collect())
}

fn gt_json(g: &BopGt) -> Value {
    let (r, t) = pose_to_bop(&g.camera_from_model);
    serde_json::json!({"cam_R_m2c": f64s(&r), "cam_t_m2c": f64s(&t), "obj_id": g.obj_id})
}

fn gt_info_json(i: &BopGtInfo) -> Value {
    serde_json::json!({
        "bbox_obj": i.bbox_obj, "bbox_visib": i.bbox_visib,
        "px_count_all": i.px_count_all, "px_count_valid": i.px_count_valid,
        "px_count_visib": i.px_count_visib, "visib_fract": i.visib_fract,
    })
}

/// Writes one image's files (`depth/`, `rgb/`, `mask_visib/`) under the scene folder `dir`.
pub fn write_image(dir: &Path, frame: &BopFrame) -> Result<()> {
    let name = format!("{:06}", frame.im_id);
    let depth_dir = dir.join("depth");
    create_dir(&depth_dir)?;
    crate::image::write_depth_png(depth_dir.join(format!("{name}.png")), &frame.depth)?;
    if let Some(rgb) = &frame.rgb {
        let rgb_dir = dir.join("rgb");
        create_dir(&rgb_dir)?;
        crate::image::write_png_rgb(rgb_dir.join(format!("{name}.png")), rgb)?;
    }
    if !frame.masks_visib.is_empty() {
        let mask_dir = dir.join("mask_visib");
        create_dir(&mask_dir)?;
        for (g, m) in frame.masks_visib.iter().enumerate() {
            crate::image::write_png_gray(mask_dir.join(format!("{name}_{g:06}.png")), m)?;
        }
    }
    Ok(())
}

/// Writes `scene_camera.json`, `scene_gt.json` and `scene_gt_info.json` of the frames of one
/// scene into `dir` (images are written by [`write_image`]).
pub fn write_scene_json(dir: &Path, frames: &[&BopFrame]) -> Result<()> {
    create_dir(dir)?;
    let mut cams = BTreeMap::new();
    let mut gts = BTreeMap::new();
    let mut infos = BTreeMap::new();
    for f in frames {
        let c = &f.camera;
        let k = [c.fx, 0.0, c.cx, 0.0, c.fy, c.cy, 0.0, 0.0, 1.0];
        let mut cam = serde_json::json!({"cam_K": f64s(&k), "depth_scale": f.depth_scale_mm});
        if let (Some(w2c), Some(o)) = (&f.camera_from_world, cam.as_object_mut()) {
            let (r, t) = pose_to_bop(w2c);
            o.insert("cam_R_w2c".into(), f64s(&r));
            o.insert("cam_t_w2c".into(), f64s(&t));
        }
        cams.insert(f.im_id, cam);
        gts.insert(f.im_id, Value::Array(f.gt.iter().map(gt_json).collect()));
        if !f.gt_info.is_empty() || f.gt.is_empty() {
            infos.insert(
                f.im_id,
                Value::Array(f.gt_info.iter().map(gt_info_json).collect()),
            );
        }
    }
    write_id_map(&dir.join("scene_camera.json"), &cams)?;
    write_id_map(&dir.join("scene_gt.json"), &gts)?;
    if !infos.is_empty() {
        write_id_map(&dir.join("scene_gt_info.json"), &infos)?;
    }
    Ok(())
}

/// Largest distance between two vertices. Exact (all pairs) up to 4000 vertices; above, the
/// pairs are taken among the points extreme along 4096 directions spread over the sphere
/// (the diameter's endpoints are extreme along their difference; with directions about
/// 0.055 rad apart the result is within 0.2 % of the exact diameter).
pub fn mesh_diameter(vertices: &[nalgebra::Point3<f64>]) -> f64 {
    let cands: Vec<nalgebra::Point3<f64>> = if vertices.len() <= 4000 {
        vertices.to_vec()
    } else {
        let n_dir = 4096;
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        let mut idx: Vec<usize> = (0..n_dir)
            .map(|i| {
                let z = 1.0 - 2.0 * (i as f64 + 0.5) / n_dir as f64;
                let r = (1.0 - z * z).sqrt();
                let d = Vector3::new(
                    r * (golden * i as f64).cos(),
                    r * (golden * i as f64).sin(),
                    z,
                );
                let mut best = 0;
                let mut best_v = f64::NEG_INFINITY;
                for (j, v) in vertices.iter().enumerate() {
                    let s = d.dot(&v.coords);
                    if s > best_v {
                        best_v = s;
                        best = j;
                    }
                }
                best
            })
            .collect();
        idx.sort_unstable();
        idx.dedup();
        idx.iter().map(|&i| vertices[i]).collect()
    };
    let mut best = 0.0f64;
    for i in 0..cands.len() {
        for j in i + 1..cands.len() {
            best = best.max((cands[i] - cands[j]).norm_squared());
        }
    }
    best.sqrt()
}

/// `models_info.json` entry of a mesh given in metres.
pub fn model_info_of(obj_id: u32, mesh_m: &TriangleMesh) -> ModelInfo {
    let v: Vec<nalgebra::Point3<f64>> = mesh_m
        .vertices
        .iter()
        .map(|p| p.cast::<f64>() * 1e3)
        .collect();
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in &v {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    if v.is_empty() {
        lo = [0.0; 3];
        hi = [0.0; 3];
    }
    ModelInfo {
        obj_id,
        diameter_mm: mesh_diameter(&v),
        min_mm: lo,
        size_mm: [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]],
        symmetries_discrete: Vec::new(),
        symmetries_continuous: Vec::new(),
    }
}

fn models_info_json(infos: &[ModelInfo]) -> BTreeMap<u32, Value> {
    infos
        .iter()
        .map(|m| {
            let mut o = serde_json::json!({
                "diameter": m.diameter_mm,
                "min_x": m.min_mm[0], "min_y": m.min_mm[1], "min_z": m.min_mm[2],
                "size_x": m.size_mm[0], "size_y": m.size_mm[1], "size_z": m.size_mm[2],
            });
            if let Some(obj) = o.as_object_mut() {
                if !m.symmetries_discrete.is_empty() {
                    let list = m
                        .symmetries_discrete
                        .iter()
                        .map(|s| {
                            let (r, t) = pose_to_bop(s);
                            f64s(&[
                                r[0], r[1], r[2], t[0], r[3], r[4], r[5], t[1], r[6], r[7], r[8],
                                t[2], 0.0, 0.0, 0.0, 1.0,
                            ])
                        })
                        .collect();
                    obj.insert("symmetries_discrete".into(), Value::Array(list));
                }
                if !m.symmetries_continuous.is_empty() {
                    let list = m
                        .symmetries_continuous
                        .iter()
                        .map(|c| {
                            serde_json::json!({
                                "axis": [c.axis.x, c.axis.y, c.axis.z],
                                "offset": [c.offset_mm.x, c.offset_mm.y, c.offset_mm.z],
                            })
                        })
                        .collect();
                    obj.insert("symmetries_continuous".into(), Value::Array(list));
                }
            }
            (m.obj_id, o)
        })
        .collect()
}

/// Writes `models/models_info.json` for `infos`.
pub fn write_models_info(root: &Path, infos: &[ModelInfo]) -> Result<()> {
    let dir = root.join("models");
    create_dir(&dir)?;
    write_id_map(&dir.join("models_info.json"), &models_info_json(infos))
}

/// Writes `models/obj_XXXXXX.ply` (millimetres) for meshes given in metres (object id =
/// index + 1) and `models/models_info.json` with their computed diameters and boxes.
pub fn write_models(root: &Path, meshes_m: &[TriangleMesh]) -> Result<Vec<ModelInfo>> {
    let dir = root.join("models");
    create_dir(&dir)?;
    let mut infos = Vec::new();
    for (i, m) in meshes_m.iter().enumerate() {
        let obj_id = i as u32 + 1;
        let mut mm = m.clone();
        mm.scale(1000.0);
        let path = model_path(root, obj_id);
        let bytes = in_file(
            &path,
            crate::ply::mesh_to_ply_bytes(&mm, crate::ply::PlyEncoding::BinaryLittleEndian),
        )?;
        write_file(&path, &bytes)?;
        infos.push(model_info_of(obj_id, m));
    }
    write_models_info(root, &infos)?;
    Ok(infos)
}

/// Writes `camera.json` (BOP's dataset-level camera: K, size, depth scale).
pub fn write_camera_json(root: &Path, camera: &CameraModel, depth_scale_mm: f64) -> Result<()> {
    create_dir(root)?;
    write_json(
        &root.join("camera.json"),
        &serde_json::json!({
            "cx": camera.cx, "cy": camera.cy, "depth_scale": depth_scale_mm,
            "fx": camera.fx, "fy": camera.fy, "height": camera.height, "width": camera.width,
        }),
    )
}

/// Writes `SPLIT_targets_bop19.json`.
pub fn write_targets(root: &Path, split: &str, targets: &[BopTarget]) -> Result<()> {
    let list: Vec<Value> = targets
        .iter()
        .map(|t| {
            serde_json::json!({"im_id": t.im_id, "inst_count": t.inst_count, "obj_id": t.obj_id, "scene_id": t.scene_id})
        })
        .collect();
    write_json(
        &root.join(format!("{split}_targets_bop19.json")),
        &Value::Array(list),
    )
}

/// BOP19 targets of frames: per image and object, the instances with a visible fraction of at
/// least 0.1 (all instances when there are no visibility statistics).
pub fn targets_of(frames: &[BopFrame]) -> Vec<BopTarget> {
    let mut out = Vec::new();
    for f in frames {
        let mut counts: BTreeMap<u32, u32> = BTreeMap::new();
        for (k, g) in f.gt.iter().enumerate() {
            let visible = f.gt_info.get(k).is_none_or(|i| i.visib_fract >= 0.1);
            if visible {
                *counts.entry(g.obj_id).or_default() += 1;
            }
        }
        for (obj_id, inst_count) in counts {
            out.push(BopTarget {
                scene_id: f.scene_id,
                im_id: f.im_id,
                obj_id,
                inst_count,
            });
        }
    }
    out.sort_by_key(|t| (t.scene_id, t.im_id, t.obj_id));
    out
}

/// Writes a whole dataset: models (metres in, millimetres out) with `models_info.json`,
/// `camera.json` (from the first frame), every frame's images and scene JSON files under
/// `ROOT/SPLIT/SSSSSS/`, and `SPLIT_targets_bop19.json`. The `partloc synth` command is this
/// after `partloc_synth::synthesize`.
pub fn write_dataset(
    root: &Path,
    split: &str,
    models_m: &[TriangleMesh],
    frames: &[BopFrame],
) -> Result<()> {
    create_dir(root)?;
    write_models(root, models_m)?;
    if let Some(f) = frames.first() {
        write_camera_json(root, &f.camera, f.depth_scale_mm)?;
    }
    let mut by_scene: BTreeMap<u32, Vec<&BopFrame>> = BTreeMap::new();
    for f in frames {
        by_scene.entry(f.scene_id).or_default().push(f);
    }
    for (scene_id, list) in &by_scene {
        let dir = root.join(split).join(format!("{scene_id:06}"));
        for f in list {
            write_image(&dir, f)?;
        }
        write_scene_json(&dir, list)?;
    }
    write_targets(root, split, &targets_of(frames))
}

// ---------------------------------------------------------------------------------------------
// Results CSV
// ---------------------------------------------------------------------------------------------

/// One pose estimate in BOP's results format.
#[derive(Debug, Clone, PartialEq)]
pub struct BopResult {
    /// Scene id.
    pub scene_id: u32,
    /// Image id.
    pub im_id: u32,
    /// Object id.
    pub obj_id: u32,
    /// Confidence (higher is better).
    pub score: f64,
    /// Estimated model-to-camera pose (metres; written as mm).
    pub camera_from_model: Isometry3,
    /// Seconds spent on the image (-1 = unknown); BOP requires the same value for all
    /// estimates of one image.
    pub time_s: f64,
}

/// Parses a BOP results CSV (header line optional).
pub fn parse_results_csv(text: &str) -> std::result::Result<Vec<BopResult>, FormatError> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let ln = i + 1;
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        if line.starts_with("scene_id") {
            continue;
        }
        let cols: Vec<&str> = line.split(',').map(str::trim).collect();
        if cols.len() != 7 {
            return Err(FormatError::new(
                "BOP results CSV",
                format!(
                    "expected 7 columns (scene_id,im_id,obj_id,score,R,t,time), got {}",
                    cols.len()
                ),
            )
            .at_line(ln));
        }
        let err = |field: &str, m: String| {
            FormatError::new("BOP results CSV", m)
                .at_line(ln)
                .in_field(field)
        };
        let int = |k: usize, name: &str| {
            cols[k]
                .parse::<u32>()
                .map_err(|_| err(name, format!("'{}' is not a non-negative integer", cols[k])))
        };
        let num = |s: &str, name: &str| {
            s.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| err(name, format!("'{s}' is not a number")))
        };
        let vals = |k: usize, n: usize, name: &str| -> std::result::Result<Vec<f64>, FormatError> {
            let v: Vec<&str> = cols[k].split_whitespace().collect();
            if v.len() != n {
                return Err(err(
                    name,
                    format!("expected {n} space-separated numbers, got {}", v.len()),
                ));
            }
            v.iter().map(|s| num(s, name)).collect()
        };
        let r = vals(4, 9, "R")?;
        let t = vals(5, 3, "t")?;
        let m = Matrix3::from_row_slice(&r);
        let mut h = Matrix4::identity();
        h.fixed_view_mut::<3, 3>(0, 0).copy_from(&m);
        h[(0, 3)] = t[0] * 1e-3;
        h[(1, 3)] = t[1] * 1e-3;
        h[(2, 3)] = t[2] * 1e-3;
        let pose = partloc_core::transform::isometry_from_matrix(&h).map_err(|e| err("R", e))?;
        out.push(BopResult {
            scene_id: int(0, "scene_id")?,
            im_id: int(1, "im_id")?,
            obj_id: int(2, "obj_id")?,
            score: num(cols[3], "score")?,
            camera_from_model: pose,
            time_s: num(cols[6], "time")?,
        });
    }
    Ok(out)
}

/// Formats results as BOP CSV with a header line. Values are written with enough digits to
/// round-trip (`{}` of f64 is the shortest exact representation).
pub fn format_results_csv(results: &[BopResult]) -> String {
    let mut s = String::from("scene_id,im_id,obj_id,score,R,t,time\n");
    for r in results {
        let (rr, t) = pose_to_bop(&r.camera_from_model);
        let rs: Vec<String> = rr.iter().map(|v| format!("{v}")).collect();
        let ts: Vec<String> = t.iter().map(|v| format!("{v}")).collect();
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{}",
            r.scene_id,
            r.im_id,
            r.obj_id,
            r.score,
            rs.join(" "),
            ts.join(" "),
            r.time_s
        );
    }
    s
}

/// Reads a BOP results CSV file.
pub fn read_results_csv(path: impl AsRef<Path>) -> Result<Vec<BopResult>> {
    let path = path.as_ref();
    let bytes = read_file(path)?;
    let text = String::from_utf8(bytes).map_err(|_| Error::Format {
        path: path.to_path_buf(),
        source: FormatError::new("BOP results CSV", "file is not UTF-8"),
    })?;
    in_file(path, parse_results_csv(&text))
}

/// Writes a BOP results CSV file.
pub fn write_results_csv(path: impl AsRef<Path>, results: &[BopResult]) -> Result<()> {
    write_file(path.as_ref(), format_results_csv(results).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    #[test]
    fn results_csv_round_trip_keeps_poses_exactly_enough() {
        let pose = Isometry3::from_parts(
            Translation3::new(0.012, -0.034, 0.65),
            UnitQuaternion::from_euler_angles(0.3, -1.1, 2.5),
        );
        let r = vec![
            BopResult {
                scene_id: 0,
                im_id: 3,
                obj_id: 1,
                score: 0.75,
                camera_from_model: pose,
                time_s: 0.42,
            },
            BopResult {
                scene_id: 2,
                im_id: 10,
                obj_id: 7,
                score: 0.1,
                camera_from_model: Isometry3::identity(),
                time_s: -1.0,
            },
        ];
        let text = format_results_csv(&r);
        assert!(text.starts_with("scene_id,im_id,obj_id,score,R,t,time\n"));
        let line = text.lines().nth(1).unwrap();
        // t in millimetres.
        let t: Vec<f64> = line
            .split(',')
            .nth(5)
            .unwrap()
            .split(' ')
            .map(|v| v.parse().unwrap())
            .collect();
        assert!(
            (t[0] - 12.0).abs() < 1e-9 && (t[2] - 650.0).abs() < 1e-9,
            "{line}"
        );
        let back = parse_results_csv(&text).unwrap();
        assert_eq!(back.len(), 2);
        for (a, b) in r.iter().zip(&back) {
            assert_eq!(
                (a.scene_id, a.im_id, a.obj_id),
                (b.scene_id, b.im_id, b.obj_id)
            );
            assert_eq!(a.score, b.score);
            assert_eq!(a.time_s, b.time_s);
            let d = a.camera_from_model.inverse() * b.camera_from_model;
            assert!(d.translation.vector.norm() < 1e-12 && d.rotation.angle() < 1e-12);
        }
    }

    #[test]
    fn results_csv_errors_name_line_and_field() {
        let e = parse_results_csv(
            "scene_id,im_id,obj_id,score,R,t,time\n1,2,3,0.5,1 0 0 0 1 0 0 0,0 0 0,1\n",
        )
        .unwrap_err();
        assert_eq!(e.line, Some(2));
        assert_eq!(e.field.as_deref(), Some("R"));
        let e = parse_results_csv("1,2,x,0.5,1 0 0 0 1 0 0 0 1,0 0 0,1\n").unwrap_err();
        assert_eq!(e.field.as_deref(), Some("obj_id"));
        let e = parse_results_csv("1,2,3,0.5,1 0 0 0 1 0 0 0 2,0 0 0,1\n").unwrap_err();
        assert!(e.message.contains("orthonormal"), "{e}");
    }

    #[test]
    fn models_info_with_symmetries_parses_and_rejects_bad_keys() {
        let p = Path::new("models_info.json");
        let v: Value = serde_json::from_str(
            r#"{"3": {"diameter": 67.2, "min_x": -33.5, "min_y": -30, "min_z": -20,
                      "size_x": 67, "size_y": 60, "size_z": 40,
                      "symmetries_continuous": [{"axis": [0, 0, 2], "offset": [0, 0, 5]}],
                      "symmetries_discrete": [[-1, 0, 0, 10, 0, -1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]]}}"#,
        )
        .unwrap();
        let m = parse_models_info(&v, p).unwrap();
        assert_eq!(m[0].obj_id, 3);
        assert_eq!(m[0].symmetries_continuous[0].axis, Vector3::z());
        assert_eq!(m[0].symmetries_continuous[0].offset_mm.z, 5.0);
        let s = m[0].symmetries_discrete[0];
        assert!((s.translation.vector.x - 0.01).abs() < 1e-15);
        assert!((s.rotation.angle() - std::f64::consts::PI).abs() < 1e-12);
        let v: Value = serde_json::from_str(r#"{"1": {"diameter": 1, "min_x": 0}}"#).unwrap();
        let e = parse_models_info(&v, p).unwrap_err().to_string();
        assert!(
            e.contains("models_info.json") && e.contains("1.min_y"),
            "{e}"
        );
    }

    #[test]
    fn diameter_exact_and_sampled_agree() {
        // Points on an ellipsoid with semi-axes 50, 30, 20: diameter 100.
        let mut pts = Vec::new();
        for i in 0..6000 {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / 6000.0;
            let r = (1.0 - z * z).sqrt();
            let a = i as f64 * 2.399963;
            pts.push(nalgebra::Point3::new(
                50.0 * r * a.cos(),
                30.0 * r * a.sin(),
                20.0 * z,
            ));
        }
        let sampled = mesh_diameter(&pts);
        let exact = mesh_diameter(&pts[..4000]);
        assert!(sampled <= 100.0 + 1e-9 && sampled > 99.8, "{sampled}");
        assert!(exact <= 100.0 + 1e-9 && exact > 99.5, "{exact}");
    }
}
