//! Set-up shared by the diagnostic examples (a module, not an example of its own).
#![allow(clippy::unwrap_used, clippy::expect_used, dead_code)]

use partloc_io::bop::{BopDataset, BopImage};
use partloc_locate::{LocateConfig, LocateError, Model, Scene};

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
