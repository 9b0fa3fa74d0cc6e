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
