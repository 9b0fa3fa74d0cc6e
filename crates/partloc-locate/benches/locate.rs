//! Benchmarks of the whole localization (`cargo bench -p partloc-locate`).
//!
//! Real D415 scenes from `PARTLOC_DATA` (default `../shared/data` from the workspace root): a
//! template prepared from its file's cloud, then scene preparation and matching, as `partloc
//! locate` runs them. Benchmarks whose data is missing print a notice and measure nothing.
//! `partloc bench` prints the same per stage; `scripts/bench_vs_open3d.sh` compares with Open3D.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use divan::Bencher;
use partloc_core::PointCloud;
use partloc_locate::{LocateConfig, Model, ModelKind, Scene, locate};
use std::path::PathBuf;

fn main() {
    divan::main();
}

fn data_dir() -> Option<PathBuf> {
    let p = std::env::var_os("PARTLOC_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data")
        });
    if p.is_dir() {
        Some(p)
    } else {
        eprintln!("skipping: shared data not found at {}", p.display());
        None
    }
}

fn load(scene: &str, template: usize) -> Option<(PointCloud, PointCloud)> {
    let d = data_dir()?.join("clouds");
    let s = partloc_io::read_cloud(d.join(format!("{scene}_base_link.pcd"))).ok()?;
    let t =
        partloc_io::read_cloud(d.join(format!("d415_templates/template{template}.ply"))).ok()?;
    Some((s, t))
}

fn run_locate(bencher: Bencher, scene: &str, template: usize, config: LocateConfig) {
    let Some((scene_cloud, template_cloud)) = load(scene, template) else {
        return;
    };
    bencher.bench_local(|| {
        let model = Model::from_cloud("template", &template_cloud, ModelKind::PartialView, &config)
            .unwrap();
        let scene = Scene::prepare(&scene_cloud, model.voxel, &config).unwrap();
        let r = locate(&scene, std::slice::from_ref(&model), &config).unwrap();
        divan::black_box(r.found.is_some())
    });
}

/// The whole locate (template preparation included), default configuration (no crop box).
#[divan::bench(args = ["d415_template_scenes/scene_0", "d415_x_sweep/scene_2"], sample_count = 15)]
fn locate_template1(bencher: Bencher, scene: &str) {
    run_locate(bencher, scene, 1, LocateConfig::default());
}

/// The same with the thesis's work area as a crop box (config/d415_thesis_cell.toml).
#[divan::bench(args = ["d415_template_scenes/scene_0", "d415_x_sweep/scene_2"], sample_count = 15)]
fn locate_template1_thesis_crop(bencher: Bencher, scene: &str) {
    let text = include_str!("../../../config/d415_thesis_cell.toml");
    run_locate(bencher, scene, 1, LocateConfig::from_toml(text).unwrap());
}
