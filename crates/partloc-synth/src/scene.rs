//! Scene generation: parts on a table or in a tote, cameras on a hemisphere, ground truth.

use crate::noise::{NoiseParams, apply_depth_noise, quantize_depth, standard_normal};
use crate::primitives::{
    box_mesh, capsule_mesh, cylinder_mesh, sphere_mesh, table_mesh, tote_mesh,
};
use crate::render::{RenderObject, is_closed_outward, raster_triangle, render, stereo_shadow};
use crate::stable::{StablePose, stable_poses};
use nalgebra::{Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use partloc_core::camera::CameraModel;
use partloc_core::image::{DepthImage, GrayImage, Image, RgbImage};
use partloc_core::sensor::SensorKind;
use partloc_core::{Isometry3, TriangleMesh};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;
use rayon::prelude::*;

/// What a synthetic image shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SynthMode {
    /// One part on a table with distractors; one scene per model.
    Single,
    /// Several instances of a part dropped into a tote, touching and occluding.
    Bin,
    /// Distractors only, no part (false-positive tests).
    Absent,
}

impl std::str::FromStr for SynthMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "single" => Ok(SynthMode::Single),
            "bin" => Ok(SynthMode::Bin),
            "absent" => Ok(SynthMode::Absent),
            o => Err(format!(
                "unknown synth mode '{o}' (expected single, bin or absent)"
            )),
        }
    }
}

/// Errors of scene generation.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    /// A parameter is out of its range.
    #[error("invalid synth parameter: {0}")]
    InvalidParams(String),
    /// A model cannot be used.
    #[error("model {index}: {reason}")]
    InvalidModel {
        /// Index of the model in the list.
        index: usize,
        /// What is wrong.
        reason: String,
    },
}

/// Parameters of [`generate`]. Lengths in metres, angles in degrees.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthParams {
    /// Scene type.
    pub mode: SynthMode,
    /// Images per scene (single mode: one scene per model; other modes: one scene).
    pub images: usize,
    /// Camera intrinsics. The renderer is an ideal pinhole: distortion coefficients are dropped
    /// and the output images' [`SynthImage::camera`] has none (like a rectified depth stream).
    pub camera: CameraModel,
    /// Millimetres per unit of the 16-bit depth image.
    pub depth_scale_mm: f64,
    /// Sensor model.
    pub noise: NoiseParams,
    /// Distractor primitives per image (single and absent modes; absent uses at least 1).
    pub distractors: usize,
    /// Single mode: fraction of images with the part in a random tilted pose leaning on a
    /// support block instead of a stable resting pose.
    pub tilted_fraction: f64,
    /// Single mode: choose the resting facet among this many most probable stable poses.
    pub stable_candidates: usize,
    /// Bin mode: fewest instances.
    pub bin_min: usize,
    /// Bin mode: most instances.
    pub bin_max: usize,
    /// Bin mode: mix all models in one image instead of one model per image.
    pub bin_mixed: bool,
    /// Camera distance range to the look-at point, single and absent modes.
    pub camera_distance_m: (f64, f64),
    /// Camera elevation range above the table, single and absent modes.
    pub camera_elevation_deg: (f64, f64),
    /// Camera distance range, bin mode.
    pub bin_camera_distance_m: (f64, f64),
    /// Camera elevation range, bin mode.
    pub bin_camera_elevation_deg: (f64, f64),
}

/// The camera without its distortion (what the renderer images).
fn pinhole(c: &CameraModel) -> CameraModel {
    CameraModel::pinhole(c.width, c.height, c.fx, c.fy, c.cx, c.cy)
}

/// Intrinsics of the bench sets' RealSense D415 colour-aligned depth stream (640 x 480).
pub fn d415_camera() -> CameraModel {
    CameraModel::pinhole(
        640,
        480,
        616.5322265625,
        616.58984375,
        323.4304504394531,
        233.87391662597656,
    )
}

/// A depth sensor the synthesizer imitates: its depth stream's intrinsics, its noise, and the
/// distances it is used at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SensorProfile {
    /// Intel RealSense D415, depth aligned to colour (616 px at 640 x 480), 0.45-0.75 m: the
    /// benchmark sets' sensor.
    D415,
    /// Intel RealSense D435: a wider field of view (its 640 x 480 depth stream, 383 px), so a
    /// coarser footprint, and more noise per metre (`0.5 mm + 2.5 mm/m^2 z^2`), 0.45-0.85 m.
    D435,
    /// Orbbec Astra (structured light, 570 px at 640 x 480, 75 mm baseline), used farther
    /// away, 0.75-1.2 m, as in the thesis's cell (its relay at 0.98 m), `0.6 mm + 1.8 mm/m^2 z^2`,
    /// more edge dropout.
    Astra,
}

impl SensorProfile {
    /// The profile's name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            SensorProfile::D415 => "d415",
            SensorProfile::D435 => "d435",
            SensorProfile::Astra => "astra",
        }
    }

    /// Parameters for rendering with this sensor (the rest as [`SynthParams::default`]).
    pub fn params(self) -> SynthParams {
        let d = SynthParams::default();
        match self {
            SensorProfile::D415 => d,
            SensorProfile::D435 => SynthParams {
                camera: CameraModel::pinhole(640, 480, 383.0, 383.0, 320.0, 240.0),
                noise: NoiseParams {
                    sigma_a_m: SensorKind::D435.depth_noise().sigma_a_m,
                    sigma_b_per_m: SensorKind::D435.depth_noise().sigma_b_per_m,
                    baseline_m: 0.050,
                    z_min_m: 0.2,
                    ..NoiseParams::d415()
                },
                camera_distance_m: (0.45, 0.85),
                bin_camera_distance_m: (0.55, 0.95),
                ..d
            },
            SensorProfile::Astra => SynthParams {
                camera: CameraModel::pinhole(640, 480, 570.0, 570.0, 319.5, 239.5),
                noise: NoiseParams {
                    sigma_a_m: SensorKind::Astra.depth_noise().sigma_a_m,
                    sigma_b_per_m: SensorKind::Astra.depth_noise().sigma_b_per_m,
                    baseline_m: 0.075,
                    edge_dropout: 0.6,
                    z_min_m: 0.6,
                    z_max_m: 8.0,
                    ..NoiseParams::d415()
                },
                camera_distance_m: (0.75, 1.2),
                bin_camera_distance_m: (0.8, 1.2),
                ..d
            },
        }
    }
}

impl Default for SynthParams {
    fn default() -> Self {
        SynthParams {
            mode: SynthMode::Single,
            images: 20,
            camera: d415_camera(),
            depth_scale_mm: 0.1,
            noise: NoiseParams::d415(),
            distractors: 2,
            tilted_fraction: 1.0 / 3.0,
            stable_candidates: 3,
            bin_min: 6,
            bin_max: 10,
            bin_mixed: false,
            camera_distance_m: (0.45, 0.75),
            camera_elevation_deg: (30.0, 70.0),
            bin_camera_distance_m: (0.55, 0.85),
            bin_camera_elevation_deg: (60.0, 88.0),
        }
    }
}

impl SynthParams {
    /// Checks ranges and the camera.
    pub fn validate(&self) -> Result<(), SynthError> {
        let bad = |m: String| Err(SynthError::InvalidParams(m));
        self.camera.validate().map_err(SynthError::InvalidParams)?;
        if self.camera.width == 0 || self.camera.height == 0 {
            return bad("camera image size is zero".into());
        }
        self.noise.validate().map_err(SynthError::InvalidParams)?;
        if !(self.depth_scale_mm.is_finite() && self.depth_scale_mm > 0.0) {
            return bad(format!(
                "depth_scale_mm {} must be > 0",
                self.depth_scale_mm
            ));
        }
        if !(0.0..=1.0).contains(&self.tilted_fraction) {
            return bad(format!(
                "tilted_fraction {} not in 0..1",
                self.tilted_fraction
            ));
        }
        if self.bin_min == 0 || self.bin_max < self.bin_min {
            return bad(format!(
                "bin_min {} / bin_max {}: need 1 <= bin_min <= bin_max",
                self.bin_min, self.bin_max
            ));
        }
        for (name, (a, b)) in [
            ("camera_distance_m", self.camera_distance_m),
            ("bin_camera_distance_m", self.bin_camera_distance_m),
        ] {
            if !(a.is_finite() && b.is_finite() && a > 0.0 && b >= a) {
                return bad(format!("{name} ({a}, {b}): need 0 < min <= max"));
            }
        }
        for (name, (a, b)) in [
            ("camera_elevation_deg", self.camera_elevation_deg),
            ("bin_camera_elevation_deg", self.bin_camera_elevation_deg),
        ] {
            if !(a.is_finite() && b.is_finite() && a > 0.0 && b >= a && b < 90.0 + 1e-9) {
                return bad(format!("{name} ({a}, {b}): need 0 < min <= max <= 90"));
            }
        }
        Ok(())
    }
}

/// Ground-truth pose of one part instance.
#[derive(Debug, Clone, PartialEq)]
pub struct GtPose {
    /// BOP object id: index of the model in the list + 1.
    pub obj_id: u32,
    /// Model (metres) to camera optical frame.
    pub camera_from_model: Isometry3,
}

/// Visibility statistics of one instance (BOP `scene_gt_info.json`).
#[derive(Debug, Clone, PartialEq)]
pub struct GtInfo {
    /// Bounding box `[x, y, w, h]` of the object rendered alone; `[-1; 4]` when not in view.
    pub bbox_obj: [i64; 4],
    /// Bounding box of the visible pixels.
    pub bbox_visib: [i64; 4],
    /// Pixels of the object rendered alone.
    pub px_count_all: usize,
    /// Visible pixels with a valid depth after the sensor model.
    pub px_count_valid: usize,
    /// Visible pixels (not occluded).
    pub px_count_visib: usize,
    /// `px_count_visib / px_count_all` (0 when not in view).
    pub visib_fract: f64,
}

/// One synthetic RGB-D image with ground truth.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthImage {
    /// Scene index (BOP scene id).
    pub scene_id: u32,
    /// Image index within the scene (BOP im id).
    pub im_id: u32,
    /// Depth in units of `depth_scale_mm` millimetres; 0 = invalid.
    pub depth: DepthImage,
    /// Millimetres per depth unit.
    pub depth_scale_mm: f64,
    /// Shaded colour image, registered with the depth.
    pub rgb: RgbImage,
    /// Visible mask of each instance in `gt` (255 = visible).
    pub masks: Vec<GrayImage>,
    /// Ground truth, one entry per instance.
    pub gt: Vec<GtPose>,
    /// Visibility statistics, parallel to `gt`.
    pub gt_info: Vec<GtInfo>,
    /// Intrinsics.
    pub camera: CameraModel,
    /// The camera's pose: world (table top at z = 0, z up) to camera.
    pub camera_from_world: Isometry3,
}

/// A mesh placed in the world, with its colour and, for parts, the BOP object id.
struct Placed<'a> {
    mesh: MeshRef<'a>,
    world_from_object: Isometry3,
    color: [f32; 3],
    obj_id: Option<u32>,
    /// The mesh is closed with outward winding: back faces can be culled.
    cull: bool,
}

enum MeshRef<'a> {
    Model(&'a TriangleMesh),
    Owned(TriangleMesh),
}

impl MeshRef<'_> {
    fn get(&self) -> &TriangleMesh {
        match self {
            MeshRef::Model(m) => m,
            MeshRef::Owned(m) => m,
        }
    }
}

/// Per-model data computed once.
struct ModelInfo<'a> {
    mesh: &'a TriangleMesh,
    stable: Vec<StablePose>,
    /// Centre of the model's bounding box (model frame).
    centre: Vector3<f64>,
    /// Half the bounding-box diagonal: the part's size scale.
    half_size: f64,
    /// Closed with outward winding.
    closed: bool,
}

/// SplitMix64 finaliser: decorrelates the seeds of neighbouring images.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Uniformly random rotation (Shoemake 1992, from three uniforms).
fn random_rotation(rng: &mut Pcg64) -> UnitQuaternion<f64> {
    let (u1, u2, u3): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    let (t2, t3) = (std::f64::consts::TAU * u2, std::f64::consts::TAU * u3);
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        b * t3.cos(),
        a * t2.sin(),
        a * t2.cos(),
        b * t3.sin(),
    ))
}

fn yaw(angle: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), angle)
}

fn uniform(rng: &mut Pcg64, (a, b): (f64, f64)) -> f64 {
    if b > a { rng.random_range(a..b) } else { a }
}

/// A height field over a square grid: the highest surface point of the placed geometry per
/// cell. Dropping a part means lowering it until its lowest point per cell meets the field.
struct HeightField {
    x0: f64,
    y0: f64,
    cell: f64,
    nx: usize,
    ny: usize,
    top: Vec<f64>,
}

impl HeightField {
    fn new(centre: (f64, f64), half: f64, cell: f64, floor: f64) -> Self {
        let n = (2.0 * half / cell).ceil() as usize + 1;
        HeightField {
            x0: centre.0 - half,
            y0: centre.1 - half,
            cell,
            nx: n,
            ny: n,
            top: vec![floor; n * n],
        }
    }

    /// Calls `f(cell index, z)` for the surface of `mesh` at `world_from_object` sampled on the
    /// grid (triangles rasterised orthographically from above, plus every vertex).
    fn splat(&self, mesh: &TriangleMesh, pose: &Isometry3, mut f: impl FnMut(usize, f64)) {
        let verts: Vec<Point3<f64>> = mesh
            .vertices
            .iter()
            .map(|v| pose * v.cast::<f64>())
            .collect();
        let to_grid = |p: &Point3<f64>| [(p.x - self.x0) / self.cell, (p.y - self.y0) / self.cell];
        for v in &verts {
            let g = to_grid(v);
            let (gx, gy) = (g[0].round(), g[1].round());
            if gx >= 0.0 && gy >= 0.0 && (gx as usize) < self.nx && (gy as usize) < self.ny {
                f(gy as usize * self.nx + gx as usize, v.z);
            }
        }
        for t in &mesh.triangles {
            let (Some(a), Some(b), Some(c)) = (
                verts.get(t[0] as usize),
                verts.get(t[1] as usize),
                verts.get(t[2] as usize),
            ) else {
                continue;
            };
            let g = [to_grid(a), to_grid(b), to_grid(c)];
            let gmin = |k: usize| g[0][k].min(g[1][k]).min(g[2][k]);
            let gmax = |k: usize| g[0][k].max(g[1][k]).max(g[2][k]);
            if gmax(0) < 0.0 || gmax(1) < 0.0 {
                continue;
            }
            let xr = (
                gmin(0).max(0.0).ceil() as usize,
                gmax(0).min((self.nx - 1) as f64).floor(),
            );
            let yr = (
                gmin(1).max(0.0).ceil() as usize,
                gmax(1).min((self.ny - 1) as f64).floor(),
            );
            if xr.1 < xr.0 as f64 || yr.1 < yr.0 as f64 {
                continue;
            }
            raster_triangle(
                &g,
                (xr.0, xr.1 as usize),
                (yr.0, yr.1 as usize),
                |x, y, l| {
                    f(y * self.nx + x, l[0] * a.z + l[1] * b.z + l[2] * c.z);
                },
            );
        }
    }

    fn add(&mut self, mesh: &TriangleMesh, pose: &Isometry3) {
        let mut top = std::mem::take(&mut self.top);
        self.splat(mesh, pose, |i, z| top[i] = top[i].max(z));
        self.top = top;
    }

    /// Height by which `mesh` at `pose` must be raised (negative: lowered) to rest on the field.
    fn rest_offset(&self, mesh: &TriangleMesh, pose: &Isometry3) -> f64 {
        let mut need = f64::NEG_INFINITY;
        self.splat(mesh, pose, |i, z| need = need.max(self.top[i] - z));
        if need.is_finite() {
            return need;
        }
        // Outside the field: rest on the plane z = 0.
        let min_z = mesh
            .vertices
            .iter()
            .map(|v| (pose * v.cast::<f64>()).z)
            .fold(f64::INFINITY, f64::min);
        if min_z.is_finite() { -min_z } else { 0.0 }
    }

    /// Lowers (or lifts) `pose` so that `mesh` rests on the field, adds it, returns the pose.
    fn drop(&mut self, mesh: &TriangleMesh, pose: Isometry3) -> Isometry3 {
        let dz = self.rest_offset(mesh, &pose);
        let pose = Translation3::new(0.0, 0.0, dz) * pose;
        self.add(mesh, &pose);
        pose
    }
}

/// Camera on a sphere around `target`: elevation above the table, azimuth, distance, with the
/// image x axis horizontal (plus a small roll) and y pointing down the table.
fn look_at(eye: Point3<f64>, target: Point3<f64>, roll: f64) -> Isometry3 {
    let z = (target - eye).normalize();
    let up = if z.z.abs() > 0.999 {
        Vector3::x()
    } else {
        Vector3::z()
    };
    let x = z.cross(&up).normalize();
    let y = z.cross(&x);
    // Rows of camera_from_world's rotation are the camera axes in world coordinates.
    let r = Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_rows(&[
        x.transpose(),
        y.transpose(),
        z.transpose(),
    ]));
    let r = Rotation3::from_axis_angle(&Vector3::z_axis(), roll) * r;
    let rq = UnitQuaternion::from_rotation_matrix(&r);
    let t = -(rq * eye.coords);
    Isometry3::from_parts(Translation3::from(t), rq)
}

fn camera_pose(
    rng: &mut Pcg64,
    target: Point3<f64>,
    dist: (f64, f64),
    elev: (f64, f64),
) -> Isometry3 {
    let el = uniform(rng, elev).to_radians();
    let d = uniform(rng, dist);
    let az = rng.random_range(0.0..std::f64::consts::TAU);
    let eye = target + d * Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
    let look = target
        + Vector3::new(
            rng.random_range(-0.02..0.02),
            rng.random_range(-0.02..0.02),
            0.0,
        );
    let roll = rng.random_range(-5.0f64..5.0).to_radians();
    look_at(eye, look, roll)
}

const TABLE_COLOR: [f32; 3] = [0.80, 0.68, 0.50];
const PART_COLOR: [f32; 3] = [0.85, 0.85, 0.82];
const TOTE_COLOR: [f32; 3] = [0.25, 0.35, 0.55];

/// A random distractor primitive (box, sphere, cylinder or capsule) of about `size` metres.
fn distractor(rng: &mut Pcg64, size: f64) -> (TriangleMesh, UnitQuaternion<f64>) {
    let s = size as f32;
    let kind = rng.random_range(0..4u32);
    match kind {
        0 => {
            let e = [
                s * rng.random_range(0.5f32..1.5),
                s * rng.random_range(0.5f32..1.5),
                s * rng.random_range(0.5f32..1.5),
            ];
            (
                box_mesh(e),
                yaw(rng.random_range(0.0..std::f64::consts::TAU)),
            )
        }
        1 => (sphere_mesh(0.5 * s, 24, 12), UnitQuaternion::identity()),
        2 => {
            let m = cylinder_mesh(
                0.5 * s * rng.random_range(0.5f32..1.0),
                s * rng.random_range(0.6f32..1.6),
                24,
            );
            // Mostly standing; sometimes lying on its side.
            let r = if rng.random::<f64>() < 0.7 {
                yaw(rng.random_range(0.0..std::f64::consts::TAU))
            } else {
                yaw(rng.random_range(0.0..std::f64::consts::TAU))
                    * UnitQuaternion::from_axis_angle(
                        &Vector3::x_axis(),
                        std::f64::consts::FRAC_PI_2,
                    )
            };
            (m, r)
        }
        _ => {
            let m = capsule_mesh(0.3 * s, s, 20, 6);
            let r = yaw(rng.random_range(0.0..std::f64::consts::TAU))
                * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
            (m, r)
        }
    }
}

fn random_color(rng: &mut Pcg64) -> [f32; 3] {
    [
        rng.random_range(0.2f32..0.9),
        rng.random_range(0.2f32..0.9),
        rng.random_range(0.2f32..0.9),
    ]
}

/// Places `count` distractors on the table around `centre` outside `keep_out` metres.
fn add_distractors<'a>(
    rng: &mut Pcg64,
    field: &mut HeightField,
    placed: &mut Vec<Placed<'a>>,
    centre: (f64, f64),
    keep_out: f64,
    count: usize,
) {
    for _ in 0..count {
        let size = rng.random_range(0.02..0.07);
        let (mesh, rot) = distractor(rng, size);
        let ang = rng.random_range(0.0..std::f64::consts::TAU);
        let r = keep_out + 0.9 * size + rng.random_range(0.01..0.08);
        let x = (centre.0 + r * ang.cos()).clamp(-0.55, 0.55);
        let y = (centre.1 + r * ang.sin()).clamp(-0.35, 0.35);
        let pose = Isometry3::from_parts(Translation3::new(x, y, 0.5), rot);
        let pose = field.drop(&mesh, pose);
        placed.push(Placed {
            mesh: MeshRef::Owned(mesh),
            world_from_object: pose,
            color: random_color(rng),
            obj_id: None,
            cull: true,
        });
    }
}

/// Lays out one image's scene; returns the placed meshes and the camera look-at target.
fn compose<'a>(
    params: &SynthParams,
    models: &[ModelInfo<'a>],
    scene_id: usize,
    im_id: usize,
    rng: &mut Pcg64,
) -> (Vec<Placed<'a>>, Point3<f64>) {
    let table = table_mesh(1.2, 0.8, 0.03);
    let mut placed = vec![Placed {
        mesh: MeshRef::Owned(table),
        world_from_object: Isometry3::identity(),
        color: TABLE_COLOR,
        obj_id: None,
        cull: true,
    }];
    match params.mode {
        SynthMode::Single => {
            let k = scene_id % models.len();
            let m = &models[k];
            let xy = (rng.random_range(-0.08..0.08), rng.random_range(-0.06..0.06));
            let mut field = HeightField::new(xy, 0.3, 0.001, 0.0);
            let tilted = m.stable.is_empty() || rng.random::<f64>() < params.tilted_fraction;
            let part_pose = if tilted {
                // A support block beside the part's centre; the part, randomly rotated, is
                // dropped onto table and block so that it leans on the block.
                let h = (m.half_size * rng.random_range(0.3..0.6)).max(0.005);
                let side = (m.half_size * rng.random_range(0.6..1.0)) as f32;
                let block = box_mesh([side, side, h as f32]);
                let ang = rng.random_range(0.0..std::f64::consts::TAU);
                // Block edge near the part's centre: the part lies across the edge, the block
                // stays visible beside it.
                let off = 0.5 * side as f64 + m.half_size * rng.random_range(0.0..0.3);
                let bpose = Isometry3::from_parts(
                    Translation3::new(xy.0 + off * ang.cos(), xy.1 + off * ang.sin(), 0.5 * h),
                    yaw(rng.random_range(0.0..std::f64::consts::TAU)),
                );
                field.add(&block, &bpose);
                placed.push(Placed {
                    mesh: MeshRef::Owned(block),
                    world_from_object: bpose,
                    color: random_color(rng),
                    obj_id: None,
                    cull: true,
                });
                field.drop(m.mesh, centred_pose(random_rotation(rng), m.centre, xy))
            } else {
                let n = params.stable_candidates.clamp(1, m.stable.len());
                let total: f64 = m.stable[..n].iter().map(|p| p.probability).sum();
                let mut u = rng.random::<f64>() * total;
                let mut pick = n - 1;
                for (i, p) in m.stable[..n].iter().enumerate() {
                    if u < p.probability {
                        pick = i;
                        break;
                    }
                    u -= p.probability;
                }
                let rot = yaw(rng.random_range(0.0..std::f64::consts::TAU))
                    * m.stable[pick].rest_from_model;
                field.drop(m.mesh, centred_pose(rot, m.centre, xy))
            };
            placed.push(Placed {
                mesh: MeshRef::Model(m.mesh),
                world_from_object: part_pose,
                color: PART_COLOR,
                obj_id: Some(k as u32 + 1),
                cull: m.closed,
            });
            add_distractors(
                rng,
                &mut field,
                &mut placed,
                xy,
                1.1 * m.half_size,
                params.distractors,
            );
            let c = part_pose * Point3::from(m.centre);
            (placed, Point3::new(c.x, c.y, 0.02))
        }
        SynthMode::Absent => {
            let xy = (rng.random_range(-0.08..0.08), rng.random_range(-0.06..0.06));
            let mut field = HeightField::new(xy, 0.3, 0.001, 0.0);
            add_distractors(
                rng,
                &mut field,
                &mut placed,
                xy,
                0.0,
                params.distractors.max(1),
            );
            (placed, Point3::new(xy.0, xy.1, 0.02))
        }
        SynthMode::Bin => {
            let (bw, bd, bh, wall) = (0.32, 0.24, 0.10, 0.006);
            let tote = tote_mesh(bw as f32, bd as f32, bh as f32, wall as f32);
            let mut field = HeightField::new((0.0, 0.0), 0.5 * bw + 0.02, 0.001, 0.0);
            field.add(&tote, &Isometry3::identity());
            placed.push(Placed {
                mesh: MeshRef::Owned(tote),
                world_from_object: Isometry3::identity(),
                color: TOTE_COLOR,
                obj_id: None,
                cull: true,
            });
            let n = rng.random_range(params.bin_min..=params.bin_max);
            let first = im_id % models.len();
            for _ in 0..n {
                let k = if params.bin_mixed {
                    rng.random_range(0..models.len())
                } else {
                    first
                };
                let m = &models[k];
                let rot = random_rotation(rng);
                // Keep the rotated footprint inside the tote's cavity.
                let b = footprint(m.mesh, &rot);
                let (ix, iy) = (0.5 * bw - wall - 0.001, 0.5 * bd - wall - 0.001);
                let xr = (-ix - b.0, ix - b.1);
                let yr = (-iy - b.2, iy - b.3);
                let x = if xr.1 > xr.0 {
                    rng.random_range(xr.0..xr.1)
                } else {
                    0.5 * (xr.0 + xr.1)
                };
                let y = if yr.1 > yr.0 {
                    rng.random_range(yr.0..yr.1)
                } else {
                    0.5 * (yr.0 + yr.1)
                };
                let pose = Isometry3::from_parts(Translation3::new(x, y, 0.5), rot);
                let pose = field.drop(m.mesh, pose);
                placed.push(Placed {
                    mesh: MeshRef::Model(m.mesh),
                    world_from_object: pose,
                    color: PART_COLOR,
                    obj_id: Some(k as u32 + 1),
                    cull: m.closed,
                });
            }
            (placed, Point3::new(0.0, 0.0, 0.03))
        }
    }
}

/// Pose with rotation `rot` that puts the model's bounding-box centre above `xy`, high above
/// the table (to be dropped).
fn centred_pose(rot: UnitQuaternion<f64>, centre: Vector3<f64>, xy: (f64, f64)) -> Isometry3 {
    let c = rot * centre;
    Isometry3::from_parts(Translation3::new(xy.0 - c.x, xy.1 - c.y, 0.5), rot)
}

/// `(min x, max x, min y, max y)` of the rotated mesh about its origin.
fn footprint(mesh: &TriangleMesh, rot: &UnitQuaternion<f64>) -> (f64, f64, f64, f64) {
    let mut b = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for v in &mesh.vertices {
        let p = rot * v.cast::<f64>();
        b = (b.0.min(p.x), b.1.max(p.x), b.2.min(p.y), b.3.max(p.y));
    }
    b
}

/// Lambertian shading: `colour * (ambient + diffuse * |n . l|)` with a light above and behind
/// the camera, plus a little pixel noise.
pub fn shade(
    object_id: &Image<u32>,
    normal_cam: &Image<[f32; 3]>,
    colors: &[[f32; 3]],
    rng: &mut Pcg64,
) -> RgbImage {
    let l = Vector3::new(-0.2f32, -0.5, -1.0).normalize(); // towards the light, camera frame
    let data = object_id
        .data
        .iter()
        .zip(&normal_cam.data)
        .map(|(&id, n)| {
            let noise = 0.01 * standard_normal(rng) as f32;
            if id == 0 {
                return [0, 0, 0];
            }
            let c = colors.get(id as usize - 1).copied().unwrap_or([0.5; 3]);
            let lam = (n[0] * l.x + n[1] * l.y + n[2] * l.z).abs();
            let k = 0.35 + 0.65 * lam;
            let px = |v: f32| ((v * k + noise).clamp(0.0, 1.0) * 255.0).round() as u8;
            [px(c[0]), px(c[1]), px(c[2])]
        })
        .collect();
    Image {
        width: object_id.width,
        height: object_id.height,
        data,
    }
}

/// `[x, y, w, h]` of the pixels where `pred` holds; `[-1; 4]` when none.
fn bbox_where<T: Copy + Default>(img: &Image<T>, pred: impl Fn(T) -> bool) -> [i64; 4] {
    let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0usize, 0usize);
    for y in 0..img.height {
        for x in 0..img.width {
            if pred(img.get(x, y)) {
                x0 = x0.min(x);
                y0 = y0.min(y);
                x1 = x1.max(x);
                y1 = y1.max(y);
            }
        }
    }
    if x0 == usize::MAX {
        [-1; 4]
    } else {
        [
            x0 as i64,
            y0 as i64,
            (x1 - x0 + 1) as i64,
            (y1 - y0 + 1) as i64,
        ]
    }
}

fn synth_one(
    params: &SynthParams,
    models: &[ModelInfo],
    seed: u64,
    scene_id: usize,
    im_id: usize,
) -> SynthImage {
    let mut rng = Pcg64::seed_from_u64(mix(
        mix(seed) ^ mix(((scene_id as u64) << 32) | im_id as u64)
    ));
    let (placed, target) = compose(params, models, scene_id, im_id, &mut rng);
    let (dist, elev) = if params.mode == SynthMode::Bin {
        (
            params.bin_camera_distance_m,
            params.bin_camera_elevation_deg,
        )
    } else {
        (params.camera_distance_m, params.camera_elevation_deg)
    };
    let camera_from_world = camera_pose(&mut rng, target, dist, elev);
    let objects: Vec<RenderObject> = placed
        .iter()
        .enumerate()
        .map(|(i, p)| RenderObject {
            mesh: p.mesh.get(),
            world_from_object: p.world_from_object,
            id: i as u32 + 1,
            cull_back_faces: p.cull,
        })
        .collect();
    let cam = &pinhole(&params.camera);
    let out = render(&objects, cam, &camera_from_world);
    let shadow = (params.noise.baseline_m > 0.0).then(|| {
        stereo_shadow(
            &objects,
            cam,
            &camera_from_world,
            &out.depth_m,
            params.noise.baseline_m,
            params.noise.z_min_m,
        )
    });
    let noisy = apply_depth_noise(&out.depth_m, shadow.as_ref(), &params.noise, &mut rng);
    let depth = quantize_depth(&noisy, params.depth_scale_mm);
    let colors: Vec<[f32; 3]> = placed.iter().map(|p| p.color).collect();
    let rgb = shade(&out.object_id, &out.normal_cam, &colors, &mut rng);
    let mut gt = Vec::new();
    let mut gt_info = Vec::new();
    let mut masks = Vec::new();
    for (i, p) in placed.iter().enumerate() {
        let Some(obj_id) = p.obj_id else { continue };
        let id = i as u32 + 1;
        let alone = render(&objects[i..=i], cam, &camera_from_world);
        let px_count_all = alone.object_id.data.iter().filter(|&&v| v == id).count();
        let mask_data: Vec<u8> = out
            .object_id
            .data
            .iter()
            .map(|&v| if v == id { 255 } else { 0 })
            .collect();
        let px_count_visib = mask_data.iter().filter(|&&v| v != 0).count();
        let px_count_valid = mask_data
            .iter()
            .zip(&depth.data)
            .filter(|&(&m, &d)| m != 0 && d > 0)
            .count();
        let mask = Image {
            width: out.object_id.width,
            height: out.object_id.height,
            data: mask_data,
        };
        gt_info.push(GtInfo {
            bbox_obj: bbox_where(&alone.object_id, |v| v == id),
            bbox_visib: bbox_where(&mask, |v| v != 0),
            px_count_all,
            px_count_valid,
            px_count_visib,
            visib_fract: if px_count_all > 0 {
                px_count_visib as f64 / px_count_all as f64
            } else {
                0.0
            },
        });
        gt.push(GtPose {
            obj_id,
            camera_from_model: camera_from_world * p.world_from_object,
        });
        masks.push(mask);
    }
    SynthImage {
        scene_id: scene_id as u32,
        im_id: im_id as u32,
        depth,
        depth_scale_mm: params.depth_scale_mm,
        rgb,
        masks,
        gt,
        gt_info,
        camera: cam.clone(),
        camera_from_world,
    }
}

/// Generates synthetic images. `models` are part meshes in metres (BOP object id = index + 1).
/// Single mode makes one scene per model with `params.images` images each; bin and absent
/// modes make one scene. Images are generated in parallel, each from its own random stream
/// derived from `(seed, scene_id, im_id)`, so the output does not depend on the thread count.
pub fn generate(
    params: &SynthParams,
    models: &[TriangleMesh],
    seed: u64,
) -> Result<Vec<SynthImage>, SynthError> {
    params.validate()?;
    if params.mode != SynthMode::Absent && models.is_empty() {
        return Err(SynthError::InvalidParams(format!(
            "mode {:?} needs at least one model",
            params.mode
        )));
    }
    let mut infos = Vec::with_capacity(models.len());
    for (index, m) in models.iter().enumerate() {
        m.validate()
            .map_err(|reason| SynthError::InvalidModel { index, reason })?;
        if m.triangles.is_empty() {
            return Err(SynthError::InvalidModel {
                index,
                reason: "no triangles".into(),
            });
        }
        let Some(b) = m.bounds() else {
            return Err(SynthError::InvalidModel {
                index,
                reason: "no vertices".into(),
            });
        };
        let centre = (b.min.coords + b.max.coords).cast::<f64>() * 0.5;
        let half_size = 0.5 * b.diagonal() as f64;
        if !(half_size.is_finite() && half_size > 1e-4 && half_size < 2.0 && centre.norm() < 5.0) {
            return Err(SynthError::InvalidModel {
                index,
                reason: format!(
                    "bounding box half-diagonal {half_size} m (centre {:.3} m from the origin) is outside 0.1 mm .. 2 m (a model in millimetres? convert to metres)",
                    centre.norm()
                ),
            });
        }
        infos.push(ModelInfo {
            mesh: m,
            stable: stable_poses(m),
            centre,
            half_size,
            closed: is_closed_outward(m),
        });
    }
    let scenes = if params.mode == SynthMode::Single {
        models.len()
    } else {
        1
    };
    let jobs: Vec<(usize, usize)> = (0..scenes)
        .flat_map(|s| (0..params.images).map(move |i| (s, i)))
        .collect();
    Ok(jobs
        .par_iter()
        .map(|&(s, i)| synth_one(params, &infos, seed, s, i))
        .collect())
}

#[cfg(test)]
mod sensor_tests {
    use super::*;

    /// Every profile is valid and renders its part at its own working distances with its own
    /// camera: the part's centre within the profile's camera distance range (plus the look-at
    /// point's jitter and the part's size).
    #[test]
    fn sensor_profiles_render_at_their_distances() {
        let part = partloc_core::shapes::demo_part();
        for profile in [
            SensorProfile::D415,
            SensorProfile::D435,
            SensorProfile::Astra,
        ] {
            let params = SynthParams {
                images: 3,
                ..profile.params()
            };
            params.validate().unwrap();
            let images = generate(&params, std::slice::from_ref(&part), 5).unwrap();
            assert_eq!(images.len(), 3, "{}", profile.name());
            let (near, far) = params.camera_distance_m;
            for im in &images {
                assert_eq!(im.camera.fx, params.camera.fx, "{}", profile.name());
                let d = im.gt[0].camera_from_model.translation.vector.norm();
                assert!(
                    d > near - 0.15 && d < far + 0.15,
                    "{}: part at {d:.2} m, range {near}-{far}",
                    profile.name()
                );
            }
        }
        assert!(
            SensorProfile::Astra.params().camera_distance_m.0
                >= SynthParams::default().camera_distance_m.1
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn look_at_points_the_optical_axis_at_the_target() {
        let eye = Point3::new(0.3, -0.2, 0.5);
        let target = Point3::new(0.01, 0.02, 0.0);
        let t = look_at(eye, target, 0.0);
        let p = t * target;
        assert!(p.x.abs() < 1e-12 && p.y.abs() < 1e-12 && p.z > 0.0);
        // World up appears as image up (negative y).
        let up = t * Point3::new(target.x, target.y, 0.1);
        assert!(up.y < 0.0);
        assert!((t.inverse() * Point3::origin() - eye).norm() < 1e-12);
    }

    #[test]
    fn height_field_drop_rests_a_box_on_another() {
        let mut f = HeightField::new((0.0, 0.0), 0.2, 0.001, 0.0);
        let a = box_mesh([0.1, 0.1, 0.05]);
        let pa = f.drop(&a, Isometry3::translation(0.0, 0.0, 0.3));
        assert!((pa.translation.z - 0.025).abs() < 1e-6);
        let pb = f.drop(&a, Isometry3::translation(0.05, 0.0, 0.3));
        assert!(
            (pb.translation.z - 0.075).abs() < 1e-6,
            "{}",
            pb.translation.z
        );
        // Away from the first box it falls to the floor.
        let pc = f.drop(&a, Isometry3::translation(-0.15, 0.0, 0.3));
        assert!((pc.translation.z - 0.025).abs() < 1e-6);
    }
}
