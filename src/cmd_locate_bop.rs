//! `partloc locate --bop DIR --out results.csv`: every target of a BOP dataset.

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use partloc_core::image::Image;
use partloc_io::bop::{BopDataset, BopImage, BopResult};
use partloc_io::depth::DepthProjector;
use partloc_locate::{LocateConfig, Model, Scene, locate};
use partloc_synth::overlay::{self, OverlayModel, OverlayStyle};
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

/// What `locate --bop` runs and writes.
pub struct BopOptions<'a> {
    /// The split folder.
    pub split: &'a str,
    /// Results CSV.
    pub out: &'a Path,
    /// Folder of pictures, if any.
    pub render_dir: Option<&'a Path>,
    /// Also write the best rejected pose of targets not found (negative score).
    pub with_rejected: bool,
    /// Objects to look for in every image instead of the targets (empty: the targets).
    pub find: &'a [u32],
    /// Print each stage's median time per image at the end (stderr).
    pub stage_medians: bool,
}

/// Runs the localization on every target of `test_targets_bop19.json` (or, without one, every
/// ground-truth object of every image), with the dataset's CAD meshes as the only models, and
/// writes BOP's results CSV (t in mm, time = wall seconds per image, scene preparation and every
/// object of the image included). Parts reported as not found get no row (BOP counts them as
/// misses); the score is the fitness.
///
/// With `render_dir`, one PNG per image (`SCENE_IMAGE.png`, ids zero-padded to 6 digits) shows
/// every found part in green and, for parts not found, the best rejected candidate in red with
/// a red frame, over the image's RGB picture (or its depth as colour).
pub fn run(root: &Path, options: &BopOptions, config: &LocateConfig) -> Result<()> {
    let BopOptions {
        split,
        out,
        render_dir,
        with_rejected,
        find,
        stage_medians,
    } = *options;
    let dataset = BopDataset::open(root, split)?;
    if let Some(dir) = render_dir {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create --render-png folder {}", dir.display()))?;
    }
    let mut meshes: BTreeMap<u32, partloc_core::TriangleMesh> = BTreeMap::new();
    // (scene, image) -> objects to find.
    let mut jobs: BTreeMap<(u32, u32), Vec<u32>> = BTreeMap::new();
    match &dataset.targets {
        _ if !find.is_empty() => {
            for s in &dataset.scenes {
                for im in &s.images {
                    jobs.entry((s.scene_id, im.im_id))
                        .or_default()
                        .extend_from_slice(find);
                }
            }
        }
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
                if render_dir.is_some() {
                    meshes.insert(obj, mesh);
                }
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
    // Targets not found, by the first test that refused the best candidate (or `ambiguous`).
    let mut refusals: std::collections::BTreeMap<&str, usize> = std::collections::BTreeMap::new();
    let mut asked = 0usize;
    // The pixel rays of the last camera: BOP images of a scene share their intrinsics.
    let mut projector: Option<(partloc_core::camera::CameraModel, DepthProjector)> = None;
    // Per image, every stage's time summed over the image's objects (ms).
    let mut stages = crate::cmd_bench::StageTimes::default();
    for (&(scene_id, im_id), objs) in &jobs {
        let image = dataset
            .scene(scene_id)
            .and_then(|s| s.images.iter().find(|i| i.im_id == im_id))
            .with_context(|| {
                format!("target scene {scene_id} image {im_id} is not in the dataset")
            })?;
        let t = Instant::now();
        let mut timings = partloc_locate::Timings::default();
        let depth = image.read_depth()?;
        timings.push("read_depth", t.elapsed().as_secs_f64() * 1e3);
        if projector.as_ref().is_none_or(|(c, _)| *c != image.camera) {
            let p = DepthProjector::new(&image.camera).with_context(|| {
                format!("camera of scene {scene_id} image {im_id} (scene_camera.json)")
            })?;
            projector = Some((image.camera.clone(), p));
        }
        let cloud = projector
            .as_ref()
            .map(|(_, p)| p.cloud(&depth, image.depth_scale_mm * 1e-3, None))
            .context("no camera")?
            .with_context(|| format!("{}", image.depth_path.display()))?;
        timings.push(
            "depth_to_cloud",
            t.elapsed().as_secs_f64() * 1e3 - timings.total(),
        );
        let mut image_results = Vec::new();
        // (object, pose, accepted) to draw.
        let mut drawn: Vec<(u32, partloc_core::Isometry3, bool)> = Vec::new();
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
            timings.extend(&scene.timings);
            timings.extend(&r.timings);
            if let Some(c) = r.found.as_ref().or_else(|| r.best()) {
                drawn.push((*obj, c.scene_from_model, r.found.is_some()));
            }
            match r.verdict() {
                partloc_locate::Verdict::Found(_) => {}
                partloc_locate::Verdict::Ambiguous { .. } => {
                    *refusals.entry("ambiguous").or_insert(0) += 1
                }
                partloc_locate::Verdict::NotFound { reasons, .. } => {
                    let first = reasons.first().copied().unwrap_or("no hypothesis");
                    *refusals.entry(first).or_insert(0) += 1;
                }
            }
            if let Some(c) = &r.found {
                found += 1;
                image_results.push((*obj, c.fitness, c.scene_from_model));
            } else if with_rejected && let Some(c) = r.best() {
                image_results.push((*obj, -c.fitness, c.scene_from_model));
            }
        }
        let secs = t.elapsed().as_secs_f64();
        stages.add(&timings, secs * 1e3);
        if let Some(dir) = render_dir {
            let png = dir.join(format!("{scene_id:06}_{im_id:06}.png"));
            render_image_png(&png, image, &depth, &meshes, &drawn)?;
        }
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
    if stage_medians {
        eprintln!("median per image over {} images:", jobs.len());
        for line in stages.lines() {
            eprintln!("{line}");
        }
    }
    partloc_io::bop::write_results_csv(out, &results)?;
    eprintln!(
        "{found} of {asked} targets found in {} images; results in {} ({:.1} s)",
        jobs.len(),
        out.display(),
        t0.elapsed().as_secs_f64()
    );
    if !refusals.is_empty() {
        let by: Vec<String> = refusals.iter().map(|(k, n)| format!("{k} {n}")).collect();
        eprintln!(
            "not found, by the first test that refused: {}",
            by.join(", ")
        );
    }
    Ok(())
}

/// One image's picture: its RGB (or depth as colour) with the poses of `drawn`, found parts
/// green, the best rejected candidates red (drawn last, so they stay visible).
fn render_image_png(
    png: &Path,
    image: &BopImage,
    depth: &partloc_core::image::DepthImage,
    meshes: &BTreeMap<u32, partloc_core::TriangleMesh>,
    drawn: &[(u32, partloc_core::Isometry3, bool)],
) -> Result<()> {
    let mut picture = match &image.rgb_path {
        Some(p) => partloc_io::image::read_rgb(p)?,
        None => {
            let scale_m = (image.depth_scale_mm * 1e-3) as f32;
            overlay::depth_colormap(&Image {
                width: depth.width,
                height: depth.height,
                data: depth.data.iter().map(|&d| d as f32 * scale_m).collect(),
            })
        }
    };
    let mut order: Vec<&(u32, partloc_core::Isometry3, bool)> = drawn.iter().collect();
    order.sort_by_key(|d| !d.2);
    for (obj, pose, accepted) in order {
        let Some(mesh) = meshes.get(obj) else {
            continue;
        };
        let style = if *accepted {
            OverlayStyle::found()
        } else {
            OverlayStyle::rejected()
        };
        overlay::draw_model(
            &mut picture,
            &image.camera,
            &partloc_core::Isometry3::identity(),
            OverlayModel::Mesh(mesh),
            pose,
            &style,
        );
    }
    partloc_io::image::write_png_rgb(png, &picture)?;
    Ok(())
}
