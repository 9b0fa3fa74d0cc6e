//! `partloc model prepare`: a model prepared offline and saved, for a robot cell to load in
//! milliseconds (`locate --model part.model`).

use crate::input::{UnitArg, is_prepared_model, load_config, load_model};
use anyhow::{Context, Result, bail};
use partloc_locate::Model;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Debug, clap::Args)]
pub struct ModelArgs {
    #[command(subcommand)]
    pub command: ModelCommand,
}

#[derive(Debug, clap::Subcommand)]
pub enum ModelCommand {
    /// Prepare a model (sampling, normals, features, point pair table, symmetry) and save it
    /// as a versioned binary `.model` file for `locate --model`.
    Prepare(PrepareArgs),
}

#[derive(Debug, clap::Args)]
pub struct PrepareArgs {
    /// Mesh (.ply/.stl/.obj) or template cloud (.pcd/.ply without faces).
    pub model: PathBuf,
    /// The prepared model to write (`.model`).
    #[arg(long)]
    pub out: PathBuf,
    /// Unit of the model file.
    #[arg(long, value_enum, default_value = "auto")]
    pub model_units: UnitArg,
    /// TOML configuration; `locate` must use the same values of the keys the preparation
    /// depends on (seed, features.*, global.method, global.ppf_*), or it refuses the file.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Seed of the randomized steps (overrides the config; give `locate` the same).
    #[arg(long)]
    pub seed: Option<u64>,
}

pub fn run(args: ModelArgs) -> Result<()> {
    match args.command {
        ModelCommand::Prepare(a) => prepare(a),
    }
}

fn prepare(args: PrepareArgs) -> Result<()> {
    if is_prepared_model(&args.model) {
        bail!(
            "{}: already a prepared model; give the mesh or cloud it was prepared from",
            args.model.display()
        );
    }
    let mut config = load_config(args.config.as_deref())?;
    if let Some(s) = args.seed {
        config.seed = s;
    }
    let t0 = Instant::now();
    let (model, _) = load_model(&args.model, args.model_units, &config)?;
    let prepare_ms = t0.elapsed().as_secs_f64() * 1e3;
    let bytes = model.to_bytes(&config);
    std::fs::write(&args.out, &bytes)
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    // Load it back: proves the file is readable and measures what a robot cell pays.
    let t1 = Instant::now();
    let loaded = Model::from_bytes(&bytes, &config)
        .with_context(|| format!("{}: reading back", args.out.display()))?;
    let load_ms = t1.elapsed().as_secs_f64() * 1e3;
    println!(
        "prepared {} -> {} ({} bytes)",
        args.model.display(),
        args.out.display(),
        bytes.len()
    );
    println!(
        "  kind {:?}, diameter {:.4} m, voxel {:.4} m",
        loaded.kind, loaded.diameter, loaded.voxel
    );
    println!(
        "  points: {} dense, {} on the voxel grid, {} FPFH features",
        loaded.dense_points.len(),
        loaded.points.len(),
        loaded.features.len()
    );
    #[cfg(feature = "ppf")]
    match &loaded.ppf {
        Some(p) => println!(
            "  point pairs: {} stored from {} points",
            p.pair_count(),
            p.len()
        ),
        None => println!("  point pairs: none (global.method is not ppf)"),
    }
    match &loaded.symmetry_axis {
        Some(a) => println!(
            "  symmetry axis: through ({:.4}, {:.4}, {:.4}) m along ({:.3}, {:.3}, {:.3}), mean deviation {:.2} mm",
            a.point.x,
            a.point.y,
            a.point.z,
            a.direction.x,
            a.direction.y,
            a.direction.z,
            a.mean_deviation * 1e3
        ),
        None => println!("  symmetry axis: none"),
    }
    println!("  near self-symmetries: {}", loaded.ambiguities.len());
    println!("  time: prepare {prepare_ms:.1} ms (with reading the file), load {load_ms:.2} ms");
    Ok(())
}
