//! `partloc locate --bop DIR --out results.csv`: every target of a BOP dataset.

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use partloc_io::bop::{BopDataset, BopResult};
use partloc_locate::{LocateConfig, Model, Scene, locate};
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

/// Runs the localization on every target of `test_targets_bop19.json` (or, without one, every
/// ground-truth object of every image), with the dataset's CAD meshes as the only models, and
/// writes BOP's results CSV (t in mm, time = wall seconds per image, scene preparation and every
/// object of the image included). Parts reported as not found get no row (BOP counts them as
/// misses); the score is the fitness.
pub fn run(
    root: &Path,
    split: &str,
    out: &Path,
    config: &LocateConfig,
    with_rejected: bool,
) -> Result<()> {
    let dataset = BopDataset::open(root, split)?;
    // (scene, image) -> objects to find.
    let mut jobs: BTreeMap<(u32, u32), Vec<u32>> = BTreeMap::new();
    match &dataset.targets {
        Some(targets) => {
            for t in targets {
                jobs.entry((t.scene_id, t.im_id))
                    .or_default()
                    .push(t.obj_id);
            }
        }
        None => {
            for s in &dataset.scenes {
                for im in &s.images {
                    let e = jobs.entry((s.scene_id, im.im_id)).or_default();
                    for g in &im.gt {
                        e.push(g.obj_id);
                    }
                }
            }
        }
    }
    for objs in jobs.values_mut() {
        objs.sort_unstable();
        objs.dedup();
    }
    if jobs.is_empty() {
        bail!("{}: no target to localize", root.display());
    }
    let t0 = Instant::now();
    let mut models: BTreeMap<u32, Model> = BTreeMap::new();
    for objs in jobs.values() {
        for &obj in objs {
            if let std::collections::btree_map::Entry::Vacant(e) = models.entry(obj) {
                let mesh = dataset.read_model_m(obj)?;
                let name = dataset.model_path(obj).display().to_string();
                e.insert(Model::from_mesh(&name, &mesh, config)?);
            }
        }
    }
    eprintln!(
        "{} models prepared from the dataset's meshes (mm, converted to m) in {:.0} ms",
        models.len(),
        t0.elapsed().as_secs_f64() * 1e3
    );
    let bar = ProgressBar::new(jobs.len() as u64);
    if let Ok(style) = ProgressStyle::with_template("locating {bar:40} {pos}/{len} images {eta}") {
        bar.set_style(style);
    }
    let mut results = Vec::new();
    let mut found = 0usize;
    let mut asked = 0usize;
    for (&(scene_id, im_id), objs) in &jobs {
        let image = dataset
            .scene(scene_id)
            .and_then(|s| s.images.iter().find(|i| i.im_id == im_id))
            .with_context(|| {
                format!("target scene {scene_id} image {im_id} is not in the dataset")
            })?;
        let t = Instant::now();
        let depth = image.read_depth()?;
        let cloud = partloc_io::depth::depth_to_cloud(
            &depth,
            &image.camera,
            image.depth_scale_mm * 1e-3,
            None,
        )
        .with_context(|| format!("{}", image.depth_path.display()))?;
        let mut image_results = Vec::new();
        for obj in objs {
            asked += 1;
            let model = &models[obj];
            let scene = match Scene::prepare(&cloud, model.voxel, config) {
                Ok(s) => s,
                Err(e) => {
                    tracing::info!("scene {scene_id} image {im_id}: {e}");
                    continue;
                }
            };
            let r = locate(&scene, std::slice::from_ref(model), config)?;
            if let Some(c) = &r.found {
                found += 1;
                image_results.push((*obj, c.fitness, c.scene_from_model));
            } else if with_rejected && let Some(c) = r.best() {
                image_results.push((*obj, -c.fitness, c.scene_from_model));
            }
        }
        let secs = t.elapsed().as_secs_f64();
        for (obj_id, score, pose) in image_results {
            results.push(BopResult {
                scene_id,
                im_id,
                obj_id,
                score,
                camera_from_model: pose,
                time_s: secs,
            });
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    partloc_io::bop::write_results_csv(out, &results)?;
    eprintln!(
        "{found} of {asked} targets found in {} images; results in {} ({:.1} s)",
        jobs.len(),
        out.display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}
