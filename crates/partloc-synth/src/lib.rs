//! # partloc-synth
//!
//! Synthetic RGB-D scenes with exact ground truth: a CPU triangle rasteriser, scene primitives,
//! stable resting poses of parts, a D415-like depth sensor model, and scene generation for
//! single parts on a table, bins of touching parts, and part-free scenes; also the pictures
//! that show people a found pose (overlays, depth colour maps, error histograms). No file I/O here:
//! `partloc_io::bop` writes the images as a BOP dataset.
//!
//! ## Entry points
//! - [`synthesize`] / [`scene::generate`]`(params, models, seed) -> Vec<SynthImage>`: complete
//!   images (16-bit depth, RGB, visible masks, ground-truth poses and visibility statistics).
//! - [`render::render`]: depth (m), object ids and camera-frame normals of placed meshes;
//!   [`render::stereo_shadow`]: pixels the second stereo view cannot see.
//! - [`noise::apply_depth_noise`], [`noise::quantize_depth`], [`noise::NoiseParams`]: the sensor
//!   model (`sigma(z) = a + b z^2`, shadows, edge dropout, flying pixels, random dropout, range).
//! - [`primitives`]: table, box, cylinder, sphere, capsule and tote meshes.
//! - [`stable::stable_poses`]`(mesh) -> Vec<StablePose>`: resting poses of a part on a plane;
//!   [`stable::convex_hull`]`(points) -> Result<ConvexHull, HullError>`: exact 3-D convex hull
//!   (exact orientation predicates; errors for coplanar, collinear or coincident input).
//! - [`overlay::draw_model`]: a mesh or cloud drawn at a pose over an image (tint, outline,
//!   axes; [`overlay::OverlayStyle::found`] green, [`overlay::OverlayStyle::rejected`] red with
//!   a red frame); [`overlay::depth_colormap`], [`overlay::organized_depth`],
//!   [`overlay::splat_points`], [`overlay::look_at`] for the background and virtual views.
//! - [`projection::camera_of_organized_cloud`]: the camera (K and `camera_from_scene`) behind an
//!   organized cloud, by normalized DLT ([`projection::fit_projection`]) and RQ decomposition.
//! - [`plot::error_histograms`]: per-object bar charts of rotation / translation errors with a
//!   5x7 bitmap font ([`plot::draw_text`]).
//!
//! ## Conventions
//! - Camera frame: OpenCV optical frame (x right, y down, z forward). Pixel centres are at
//!   integer coordinates: pixel `(x, y)` is the ray through `((x - cx)/fx, (y - cy)/fy, 1)`.
//!   The renderer uses the pinhole part of the camera; lens distortion is ignored.
//! - Depth images hold z (distance along the optical axis, not along the ray). Float depth is
//!   metres with 0 = no surface; 16-bit depth is in units of `depth_scale_mm` millimetres
//!   (`depth_mm = value * depth_scale_mm`, BOP's convention), 0 = invalid.
//! - Everything here is metres (models too); BOP files are millimetres, converted by
//!   `partloc_io::bop` at the boundary.
//! - World frame of generated scenes: table top is the plane `z = 0`, z up.
//! - Transforms are `target_from_source`; ground truth is `camera_from_model` (BOP
//!   `cam_R_m2c`, `cam_t_m2c`).
//! - BOP object ids are the model index + 1. Render ids 0 mean background.
//! - Determinism: each image draws from its own `Pcg64` seeded from `(seed, scene_id, im_id)`;
//!   parallel work is split in fixed units, so the output is bit-identical on any thread count.

//! ## Writing a BOP dataset (what `partloc synth` does)
//! ```no_run
//! use partloc_io::bop::{BopFrame, BopGt, BopGtInfo, write_dataset};
//! use partloc_synth::{SynthMode, SynthParams, synthesize};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let mut model = partloc_io::read_mesh("relay_mm.ply")?;
//! model.scale(1e-3); // metres inside
//! let params = SynthParams { mode: SynthMode::Bin, images: 10, ..SynthParams::default() };
//! let images = synthesize(&params, std::slice::from_ref(&model), 7)?;
//! let frames: Vec<BopFrame> = images
//!     .iter()
//!     .map(|s| BopFrame {
//!         scene_id: s.scene_id,
//!         im_id: s.im_id,
//!         camera: s.camera.clone(),
//!         depth_scale_mm: s.depth_scale_mm,
//!         camera_from_world: Some(s.camera_from_world),
//!         depth: s.depth.clone(),
//!         rgb: Some(s.rgb.clone()),
//!         gt: s.gt.iter().map(|g| BopGt { obj_id: g.obj_id, camera_from_model: g.camera_from_model }).collect(),
//!         gt_info: s.gt_info.iter().map(|i| BopGtInfo {
//!             bbox_obj: i.bbox_obj, bbox_visib: i.bbox_visib, px_count_all: i.px_count_all,
//!             px_count_valid: i.px_count_valid, px_count_visib: i.px_count_visib,
//!             visib_fract: i.visib_fract,
//!         }).collect(),
//!         masks_visib: s.masks.clone(),
//!     })
//!     .collect();
//! write_dataset(std::path::Path::new("out/synth_bin"), "test", std::slice::from_ref(&model), &frames)?;
//! # Ok(()) }
//! ```

mod exact;
pub mod noise;
pub mod overlay;
pub mod plot;
pub mod primitives;
pub mod projection;
pub mod render;
pub mod scene;
pub mod stable;

pub use noise::NoiseParams;
pub use render::{RenderObject, RenderOutput, render};
pub use scene::{
    GtInfo, GtPose, SensorProfile, SynthError, SynthImage, SynthMode, SynthParams, generate,
};

/// Generates synthetic images of `models` (meshes in metres) according to `params`; the CLI's
/// `partloc synth` entry point. Same as [`scene::generate`].
pub fn synthesize(
    params: &SynthParams,
    models: &[partloc_core::TriangleMesh],
    seed: u64,
) -> Result<Vec<SynthImage>, SynthError> {
    scene::generate(params, models, seed)
}

/// A partial view of `mesh` alone as the sensor records it: rendered at `camera_from_model`,
/// the sensor model applied (no stereo shadow: nothing else is in the scene), each valid pixel
/// back-projected, and the points expressed in the model's frame (a template view, as the
/// thesis recorded its templates).
pub fn noisy_view_in_model_frame(
    mesh: &partloc_core::TriangleMesh,
    camera: &partloc_core::camera::CameraModel,
    camera_from_model: &partloc_core::Isometry3,
    noise: &NoiseParams,
    rng: &mut rand_pcg::Pcg64,
) -> partloc_core::PointCloud {
    let out = render(
        &[RenderObject::new(mesh, *camera_from_model, 1)],
        camera,
        &partloc_core::Isometry3::identity(),
    );
    let depth = noise::apply_depth_noise(&out.depth_m, None, noise, rng);
    let model_from_camera = camera_from_model.inverse().cast::<f32>();
    let mut points = Vec::new();
    for v in 0..depth.height {
        for u in 0..depth.width {
            let z = depth.get(u, v);
            if z > 0.0 {
                let x = ((u as f64 - camera.cx) / camera.fx) as f32 * z;
                let y = ((v as f64 - camera.cy) / camera.fy) as f32 * z;
                points.push(model_from_camera * partloc_core::Point3f::new(x, y, z));
            }
        }
    }
    partloc_core::PointCloud::from_points(points)
}
