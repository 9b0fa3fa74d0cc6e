//! `partloc eval`: score a BOP results CSV against a BOP dataset's ground truth with the
//! metrics and rules of the reference `bop_eval.py` (ADD, ADD-S, MSSD, MSPD, rotation and
//! translation recalls; VSD and AR_BOP with `--vsd`).

use anyhow::{Result, bail};
use partloc_eval::{EvalOptions, ModelPoints, adds_histogram, evaluate, format_table};
use partloc_io::bop::{BopDataset, read_results_csv};
use partloc_synth::plot::{ErrorGroup, error_histograms};
use std::path::PathBuf;
use std::time::Instant;

#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    /// BOP dataset root (models/, camera.json, SPLIT/, SPLIT_targets_bop19.json).
    #[arg(long)]
    pub bop: PathBuf,
    /// Split to evaluate.
    #[arg(long, default_value = "test")]
    pub split: String,
    /// Results in BOP CSV (`scene_id,im_id,obj_id,score,R,t,time`, t in mm).
    #[arg(long)]
    pub results: PathBuf,
    /// Print one JSON object (summary, per object, and one record per estimated target).
    #[arg(long)]
    pub json: bool,
    /// Write a PNG histogram of ADD-S / diameter (0 .. 0.5, red line at 0.1).
    #[arg(long)]
    pub histogram: Option<PathBuf>,
    /// Write a PNG of per-object histograms of the rotation error (deg) and translation error
    /// (mm) of every estimated target.
    #[arg(long, value_name = "FILE")]
    pub histogram_png: Option<PathBuf>,
    /// Model points: `vertices`, or a number of surface samples (bop_eval.py's default 2000).
    #[arg(long, default_value = "2000")]
    pub points: String,
    /// Also compute VSD (renders every estimate, reads the depth images) and AR_BOP.
    #[arg(long)]
    pub vsd: bool,
    /// Minimum visible fraction of a ground-truth instance to count as a target.
    #[arg(long, default_value_t = 0.1)]
    pub min_visib: f64,
}

pub fn run(args: EvalArgs) -> Result<()> {
    let t0 = Instant::now();
    let points = match args.points.as_str() {
        "vertices" => ModelPoints::Vertices,
        n => match n.parse::<usize>() {
            Ok(n) if n > 0 => ModelPoints::Surface { n, seed: 0 },
            _ => bail!("--points: expected 'vertices' or a positive number, got '{n}'"),
        },
    };
    if !(0.0..=1.0).contains(&args.min_visib) {
        bail!("--min-visib {} must be in 0..1", args.min_visib);
    }
    let dataset = BopDataset::open(&args.bop, &args.split)?;
    let results = read_results_csv(&args.results)?;
    let options = EvalOptions {
        points,
        min_visib: args.min_visib,
        width: None,
        vsd: args.vsd,
    };
    let report = evaluate(&dataset, &results, &options)?;
    if let Some(p) = &args.histogram {
        partloc_io::image::write_png_rgb(p, &adds_histogram(&report, 640, 320))?;
        eprintln!("histogram of ADD-S / diameter written to {}", p.display());
    }
    if let Some(p) = &args.histogram_png {
        let mut groups: std::collections::BTreeMap<u32, ErrorGroup> = Default::default();
        for r in &report.per_target {
            let g = groups.entry(r.obj_id).or_insert_with(|| ErrorGroup {
                obj_id: r.obj_id,
                ..ErrorGroup::default()
            });
            g.rot_deg.push(r.errors.rot_deg);
            g.trans_mm.push(r.errors.trans_mm);
        }
        let groups: Vec<ErrorGroup> = groups.into_values().collect();
        partloc_io::image::write_png_rgb(p, &error_histograms(&groups))?;
        eprintln!(
            "histograms of rotation / translation error of {} objects written to {}",
            groups.len(),
            p.display()
        );
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", format_table(&report));
    }
    eprintln!(
        "evaluated {} estimates against {} targets in {:.2} s",
        results.len(),
        report.overall.targets,
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}
