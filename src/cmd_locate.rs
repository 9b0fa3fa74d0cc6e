//! `partloc locate`.

use crate::input::{UnitArg, load_config, load_model, load_scene};
use crate::output::LocateJson;
use anyhow::{Result, bail};
use partloc_locate::{Model, Scene, Timings, locate};
use std::path::PathBuf;
use std::time::Instant;

#[derive(Debug, clap::Args)]
pub struct LocateArgs {
    /// Model file (template cloud .pcd/.ply, or mesh .ply/.stl/.obj); repeat for several models
    /// or template views: the best by score wins.
    #[arg(long = "model", required_unless_present = "bop")]
    pub models: Vec<PathBuf>,
    /// Scene cloud (.pcd or .ply).
    #[arg(long, required_unless_present = "bop", conflicts_with = "bop")]
    pub scene: Option<PathBuf>,
    /// A BOP dataset: localize every target (its meshes are the models) and write `--out`.
    #[arg(long, requires = "out", conflicts_with = "models")]
    pub bop: Option<PathBuf>,
    /// BOP split.
    #[arg(long, default_value = "test")]
    pub split: String,
    /// BOP results CSV to write (with `--bop`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// With `--bop`: also write the best rejected pose of every target not found, with a
    /// negative score (minus its fitness), to see what the decision refused. BOP's evaluation
    /// then counts those rows as estimates.
    #[arg(long, requires = "bop")]
    pub with_rejected: bool,
    /// TOML configuration (see config/locate.toml for every key and its default).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Print one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// Seed of the randomized steps (overrides the config).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Unit of the model files.
    #[arg(long, value_enum, default_value = "auto")]
    pub model_units: UnitArg,
    /// Unit of the scene file.
    #[arg(long, value_enum, default_value = "auto")]
    pub scene_units: UnitArg,
    /// Leave the timings out of the JSON (for bit-exact comparisons between runs).
    #[arg(long)]
    pub no_timings: bool,
    /// Hand-eye result (partloc JSON, easy_handeye-style YAML) giving `base_from_camera` of a
    /// fixed camera: the scene is then taken to be in the camera frame and the pose is also
    /// reported in the robot base frame (`pose_base` = base_from_camera * camera_from_model).
    #[arg(long)]
    pub camera_pose: Option<PathBuf>,
}

pub fn run(args: LocateArgs, verbose: u8) -> Result<()> {
    let t0 = Instant::now();
    let mut config = load_config(args.config.as_deref())?;
    if let Some(s) = args.seed {
        config.seed = s;
    }
    if let (Some(root), Some(out)) = (&args.bop, &args.out) {
        return crate::cmd_locate_bop::run(root, &args.split, out, &config, args.with_rejected);
    }
    let Some(scene_path) = args.scene.clone() else {
        bail!("--scene is required without --bop");
    };
    let base_from_camera = match &args.camera_pose {
        Some(p) => Some(partloc_io::robot_poses::read_camera_pose(p)?),
        None => None,
    };
    let mut timings = Timings::default();
    let (scene_cloud, scene_unit) = load_scene(&scene_path, args.scene_units)?;
    timings.push("read_scene", t0.elapsed().as_secs_f64() * 1e3);
    let t1 = Instant::now();
    let mut models = Vec::new();
    let mut model_units = Vec::new();
    for p in &args.models {
        let (m, u) = load_model(p, args.model_units, &config)?;
        models.push(m);
        model_units.push(u.to_string());
    }
    timings.push("prepare_models", t1.elapsed().as_secs_f64() * 1e3);
    let Some(voxel) = Model::scene_voxel(&models) else {
        bail!("no model given");
    };
    let scene = Scene::prepare(&scene_cloud, voxel, &config)?;
    timings.extend(&scene.timings);
    let result = locate(&scene, &models, &config)?;
    timings.extend(&result.timings);
    if verbose > 0 {
        eprintln!(
            "scene: {} points, {} invalid removed, {} kept, {} voxels ({:.1} mm), {} above the table; viewpoint {:.4?} ({})",
            scene.input_points,
            scene.invalid_points,
            scene.dense_points.len(),
            scene.points.len(),
            voxel * 1e3,
            scene.object_points.len(),
            scene.viewpoint.coords.as_slice(),
            scene.viewpoint_source
        );
        for (stage, ms) in &timings.0 {
            eprintln!("  {stage:<18} {ms:8.2} ms");
        }
        eprintln!("  {:<18} {:8.2} ms", "total", timings.total());
    }
    if args.json {
        let mut report = LocateJson::new(&result, (!args.no_timings).then_some(timings));
        report.scene_units = scene_unit.to_string();
        report.model_units = model_units;
        report.viewpoint = [scene.viewpoint.x, scene.viewpoint.y, scene.viewpoint.z];
        report.viewpoint_source = scene.viewpoint_source.to_string();
        if let (Some(b), Some(c)) = (&base_from_camera, &result.found) {
            report.pose_base = Some(crate::output::PoseJson::new(&(b * c.scene_from_model)));
        }
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        match (&result.found, result.best()) {
            (Some(c), _) => {
                let t = c.scene_from_model.translation.vector;
                let (r, p, y) = partloc_core::transform::rpy(&c.scene_from_model.rotation);
                println!(
                    "found {} : t = [{:.4}, {:.4}, {:.4}] m, rpy = [{:.2}, {:.2}, {:.2}] deg, fitness {:.3}, rmse {:.2} mm",
                    c.model_name,
                    t.x,
                    t.y,
                    t.z,
                    r.to_degrees(),
                    p.to_degrees(),
                    y.to_degrees(),
                    c.fitness,
                    c.rmse * 1e3
                );
                if let Some(b) = &base_from_camera {
                    let pb = b * c.scene_from_model;
                    let t = pb.translation.vector;
                    let (r, p, y) = partloc_core::transform::rpy(&pb.rotation);
                    println!(
                        "  in the robot base frame: t = [{:.4}, {:.4}, {:.4}] m, rpy = [{:.2}, {:.2}, {:.2}] deg",
                        t.x,
                        t.y,
                        t.z,
                        r.to_degrees(),
                        p.to_degrees(),
                        y.to_degrees()
                    );
                }
            }
            (None, Some(b)) => println!(
                "not found (best: {} with fitness {:.3}, rmse {:.2} mm; thresholds {:.2} / {:.2} mm)",
                b.model_name,
                b.fitness,
                b.rmse * 1e3,
                config.decision.min_fitness,
                config.decision.max_rmse * 1e3
            ),
            (None, None) => println!("not found (no hypothesis)"),
        }
    }
    Ok(())
}
