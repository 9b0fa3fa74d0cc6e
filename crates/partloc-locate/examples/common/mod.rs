//! Set-up shared by the diagnostic examples (a module, not an example of its own).
#![allow(clippy::unwrap_used, clippy::expect_used, dead_code)]

use partloc_core::{Isometry3, Vector3f};
use partloc_io::bop::{BopDataset, BopImage};
use partloc_locate::{LocateConfig, LocateError, LocateResult, Model, Scene, locate};

/// The configuration from an optional TOML path argument, else the defaults.
pub fn config_arg(path: Option<&String>) -> LocateConfig {
    match path {
        Some(t) => LocateConfig::from_toml(&std::fs::read_to_string(t).unwrap()).unwrap(),
        None => LocateConfig::default(),
    }
}

/// Object `oid`'s CAD mesh, prepared as the pipeline's model.
pub fn cad_model(ds: &BopDataset, oid: u32, config: &LocateConfig) -> Model {
    let mesh = ds.read_model_m(oid).unwrap();
    Model::from_mesh("m", &mesh, config).unwrap()
}

/// The image's depth as a scene prepared at `voxel`.
pub fn scene_of(im: &BopImage, voxel: f64, config: &LocateConfig) -> Result<Scene, LocateError> {
    let depth = im.read_depth().unwrap();
    let cloud =
        partloc_io::depth::depth_to_cloud(&depth, &im.camera, im.depth_scale_mm * 1e-3, None)
            .unwrap();
    Scene::prepare(&cloud, voxel, config)
}

/// The image named by a `SCENE:IM` argument, or `IM` of the dataset's first scene.
pub fn image_arg(ds: &BopDataset, arg: &str) -> BopImage {
    let (sid, iid): (u32, u32) = match arg.split_once(':') {
        Some((s, i)) => (s.parse().unwrap(), i.parse().unwrap()),
        None => (ds.scenes[0].scene_id, arg.parse().unwrap()),
    };
    ds.scenes
        .iter()
        .find(|s| s.scene_id == sid)
        .unwrap()
        .images
        .iter()
        .find(|i| i.im_id == iid)
        .unwrap()
        .clone()
}

/// The pipeline's debug detail on stderr, filtered by `RUST_LOG` (e.g. `partloc_locate=debug`).
pub fn init_log() {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_writer(std::io::stderr)
        .init();
}

/// The error of `pose` against object `oid`'s ground truth in `im` (degrees, millimetres);
/// `None` when the image does not show it.
pub fn gt_error(im: &BopImage, oid: u32, pose: &Isometry3) -> Option<(f64, f64)> {
    im.gt.iter().find(|g| g.obj_id == oid).map(|g| {
        let (dr, dt) = partloc_core::transform::pose_error(&g.camera_from_model, pose);
        (dr.to_degrees(), dt * 1e3)
    })
}

/// The model's dense normals, one per dense point (see `Model::dense_normal`).
pub fn dense_normals(model: &Model) -> Vec<Vector3f> {
    (0..model.dense_points.len())
        .map(|i| model.dense_normal(i))
        .collect()
}

/// The image ids listed in env `HOLE_IMS` (comma-separated), when set.
pub fn images_from_env() -> Option<Vec<u32>> {
    std::env::var("HOLE_IMS")
        .ok()
        .map(|v| v.split(',').filter_map(|x| x.parse().ok()).collect())
}

/// `model` located in every image that may show object `oid` (with ground truth: the images
/// that show it; without, as in an absent-part set: all), only the ids in `only` when given:
/// `f(scene id, image, scene, result)`. Images whose scene cannot be prepared are skipped.
pub fn for_each_located(
    ds: &BopDataset,
    oid: u32,
    model: &Model,
    config: &LocateConfig,
    only: Option<&[u32]>,
    mut f: impl FnMut(u32, &BopImage, &Scene, &LocateResult),
) {
    for s in &ds.scenes {
        for im in &s.images {
            if only.is_some_and(|o| !o.contains(&im.im_id))
                || !im.gt.is_empty() && !im.gt.iter().any(|g| g.obj_id == oid)
            {
                continue;
            }
            let Ok(scene) = scene_of(im, model.voxel, config) else {
                continue;
            };
            let r = locate(&scene, std::slice::from_ref(model), config).unwrap();
            f(s.scene_id, im, &scene, &r);
        }
    }
}
