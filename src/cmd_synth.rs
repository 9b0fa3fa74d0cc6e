//! `partloc synth`: synthetic RGB-D images with exact ground truth, written as a BOP dataset.
//!
//! Meshes are converted to metres (the unit is given or detected from the bounding-box
//! diagonal and reported), rendered by `partloc_synth` with the D415-like sensor model, and
//! written under `--out` as `models/` (millimetres), `camera.json`, `SPLIT/SSSSSS/` (depth, rgb,
//! visible masks, scene JSON files) and `SPLIT_targets_bop19.json`.

use crate::input::UnitArg;
use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};
use partloc_core::{LengthUnit, TriangleMesh};
use partloc_io::bop::{self, BopFrame, BopGt, BopGtInfo};
use partloc_synth::{SensorProfile, SynthImage, SynthMode, SynthParams, synthesize};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

#[derive(Debug, clap::Args)]
pub struct SynthArgs {
    /// Part mesh (.ply, .stl, .obj); repeat for several parts (BOP object id = position).
    /// Without it, the built-in demo part is used.
    #[arg(long = "model")]
    pub models: Vec<PathBuf>,
    /// Output folder (the BOP dataset root).
    #[arg(long)]
    pub out: PathBuf,
    /// Images per scene (single mode: one scene per part; bin and absent: one scene).
    #[arg(long, default_value_t = 20)]
    pub images: usize,
    /// Seed: the same seed gives bit-identical images on any thread count.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// What the images show: one part on a table with distractors, a tote of touching
    /// instances, or distractors without part.
    #[arg(long, value_enum, default_value = "single")]
    pub mode: ModeArg,
    /// Unit of the mesh files.
    #[arg(long, value_enum, default_value = "auto")]
    pub model_units: UnitArg,
    /// Split folder name.
    #[arg(long, default_value = "test")]
    pub split: String,
    /// The depth sensor imitated: its intrinsics, noise and working distances.
    #[arg(long, value_enum, default_value = "d415")]
    pub sensor: SensorArg,
    /// Multiplies the sensor's depth noise (`sigma(z) = a + b z^2`), e.g. 2 or 3 for a unit
    /// noisier than the profile's.
    #[arg(long, value_name = "FACTOR", default_value_t = 1.0)]
    pub noise_scale: f64,
}

/// Sensor profile on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SensorArg {
    /// RealSense D415, depth aligned to colour (616 px), 0.45-0.75 m.
    D415,
    /// RealSense D435 depth stream (383 px), 0.45-0.85 m, noisier per metre.
    D435,
    /// Orbbec Astra (570 px), 0.75-1.2 m.
    Astra,
}

impl From<SensorArg> for SensorProfile {
    fn from(s: SensorArg) -> Self {
        match s {
            SensorArg::D415 => SensorProfile::D415,
            SensorArg::D435 => SensorProfile::D435,
            SensorArg::Astra => SensorProfile::Astra,
        }
    }
}

/// Scene type on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ModeArg {
    /// One part on a table with distractor primitives.
    Single,
    /// Several instances in a tote, touching and occluding.
    Bin,
    /// Distractors only (false-positive tests).
    Absent,
}

impl From<ModeArg> for SynthMode {
    fn from(m: ModeArg) -> Self {
        match m {
            ModeArg::Single => SynthMode::Single,
            ModeArg::Bin => SynthMode::Bin,
            ModeArg::Absent => SynthMode::Absent,
        }
    }
}

/// Reads a mesh and converts it to metres, reporting the unit on stderr.
fn load_mesh_m(path: &std::path::Path, units: UnitArg) -> Result<TriangleMesh> {
    let mut mesh = partloc_io::read_mesh(path)?;
    if mesh.triangles.is_empty() {
        bail!("{}: the mesh has no triangles", path.display());
    }
    let diagonal = mesh
        .bounds()
        .map(|b| b.diagonal())
        .with_context(|| format!("{}: the mesh has no vertices", path.display()))?;
    let (unit, how) = match units {
        UnitArg::M => (LengthUnit::M, "given"),
        UnitArg::Mm => (LengthUnit::Mm, "given"),
        UnitArg::Auto => (LengthUnit::detect_from_diagonal(diagonal), "detected"),
    };
    eprintln!(
        "model {}: unit {unit} ({how}; {diagonal:.3} {unit} bounding-box diagonal)",
        path.display()
    );
    mesh.scale(unit.to_metres());
    Ok(mesh)
}

/// The BOP frame of a synthetic image (moves the images, no copy).
fn to_frame(s: SynthImage) -> BopFrame {
    BopFrame {
        scene_id: s.scene_id,
        im_id: s.im_id,
        camera: s.camera,
        depth_scale_mm: s.depth_scale_mm,
        camera_from_world: Some(s.camera_from_world),
        depth: s.depth,
        rgb: Some(s.rgb),
        gt: s
            .gt
            .iter()
            .map(|g| BopGt {
                obj_id: g.obj_id,
                camera_from_model: g.camera_from_model,
            })
            .collect(),
        gt_info: s
            .gt_info
            .iter()
            .map(|i| BopGtInfo {
                bbox_obj: i.bbox_obj,
                bbox_visib: i.bbox_visib,
                px_count_all: i.px_count_all,
                px_count_valid: i.px_count_valid,
                px_count_visib: i.px_count_visib,
                visib_fract: i.visib_fract,
            })
            .collect(),
        masks_visib: s.masks,
    }
}

pub fn run(args: SynthArgs) -> Result<()> {
    let t0 = Instant::now();
    if args.images == 0 {
        bail!("--images must be at least 1");
    }
    let models: Vec<TriangleMesh> = if args.models.is_empty() {
        if args.mode != ModeArg::Absent {
            eprintln!("model: built-in demo part (metres)");
        }
        vec![partloc_core::shapes::demo_part()]
    } else {
        args.models
            .iter()
            .map(|p| load_mesh_m(p, args.model_units))
            .collect::<Result<_>>()?
    };
    let sensor = SensorProfile::from(args.sensor);
    if !(args.noise_scale.is_finite() && args.noise_scale >= 0.0) {
        bail!(
            "--noise-scale must be a number >= 0, got {}",
            args.noise_scale
        );
    }
    let mut params = SynthParams {
        mode: args.mode.into(),
        images: args.images,
        ..sensor.params()
    };
    params.noise.sigma_a_m *= args.noise_scale;
    params.noise.sigma_b_per_m *= args.noise_scale;
    if sensor != SensorProfile::D415 || args.noise_scale != 1.0 {
        eprintln!("sensor: {}, noise x {}", sensor.name(), args.noise_scale);
    }
    let scenes = if args.mode == ModeArg::Single {
        models.len()
    } else {
        1
    };
    let total = scenes * args.images;
    let spinner = ProgressBar::new_spinner().with_message(format!(
        "rendering {total} images ({:?} mode, seed {})",
        args.mode, args.seed
    ));
    spinner.enable_steady_tick(Duration::from_millis(120));
    let images = synthesize(&params, &models, args.seed)?;
    spinner.finish_with_message(format!(
        "rendered {} images in {:.1} s",
        images.len(),
        t0.elapsed().as_secs_f64()
    ));
    let frames: Vec<BopFrame> = images.into_iter().map(to_frame).collect();

    // What bop::write_dataset does, image by image so that the progress shows.
    let root = &args.out;
    bop::write_models(root, &models)?;
    if let Some(f) = frames.first() {
        bop::write_camera_json(root, &f.camera, f.depth_scale_mm)?;
    }
    let bar = ProgressBar::new(frames.len() as u64);
    if let Ok(style) = ProgressStyle::with_template("writing {bar:40} {pos}/{len} images {eta}") {
        bar.set_style(style);
    }
    let scene_dir = |id: u32| root.join(&args.split).join(format!("{id:06}"));
    frames.par_iter().try_for_each(|f| -> Result<()> {
        bop::write_image(&scene_dir(f.scene_id), f)?;
        bar.inc(1);
        Ok(())
    })?;
    bar.finish();
    let mut by_scene: BTreeMap<u32, Vec<&BopFrame>> = BTreeMap::new();
    for f in &frames {
        by_scene.entry(f.scene_id).or_default().push(f);
    }
    for (id, list) in &by_scene {
        bop::write_scene_json(&scene_dir(*id), list)?;
    }
    let targets = bop::targets_of(&frames);
    bop::write_targets(root, &args.split, &targets)?;
    let instances: usize = frames.iter().map(|f| f.gt.len()).sum();
    eprintln!(
        "wrote {} images, {} part instances, {} targets to {} in {:.1} s",
        frames.len(),
        instances,
        targets.len(),
        root.display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}
