//! `partloc bench`: per-stage medians of repeated localizations.

use crate::input::{UnitArg, load_config, load_model, load_model_reporting, load_scene};
use anyhow::{Context, Result};
use partloc_locate::{Model, Scene, Timings, locate};
use std::path::PathBuf;
use std::time::Instant;

#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Model file(s).
    #[arg(long = "model", required = true)]
    pub models: Vec<PathBuf>,
    /// Scene cloud.
    #[arg(long)]
    pub scene: PathBuf,
    /// TOML configuration.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Timed runs (after one warm-up run).
    #[arg(long, default_value_t = 15)]
    pub runs: usize,
    /// Unit of the model files.
    #[arg(long, value_enum, default_value = "auto")]
    pub model_units: UnitArg,
    /// Unit of the scene file.
    #[arg(long, value_enum, default_value = "auto")]
    pub scene_units: UnitArg,
    /// Prepare the models once, outside the timed loop (a robot cell loads prepared models).
    #[arg(long)]
    pub prepared: bool,
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_unstable_by(f64::total_cmp);
    if v.is_empty() {
        return f64::NAN;
    }
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Stage times of repeated runs (or of many images), for their medians. A stage missing from
/// a run counts as 0 ms there, so that each median is over every run.
#[derive(Debug, Default)]
pub struct StageTimes {
    /// Stages in the order first seen, each with its times (ms) per run.
    stages: Vec<(String, Vec<f64>)>,
    totals: Vec<f64>,
}

impl StageTimes {
    /// Adds one run: its stage times and its wall total (ms).
    pub fn add(&mut self, timings: &Timings, total_ms: f64) {
        let runs = self.totals.len();
        for (s, ms) in &timings.0 {
            match self.stages.iter_mut().find(|(name, _)| name == s) {
                Some((_, v)) => v.push(*ms),
                None => {
                    let mut v = vec![0.0; runs];
                    v.push(*ms);
                    self.stages.push((s.clone(), v));
                }
            }
        }
        self.totals.push(total_ms);
        for (_, v) in &mut self.stages {
            v.resize(runs + 1, 0.0);
        }
    }

    /// One line per stage, then the total: `  NAME median X ms`.
    pub fn lines(&self) -> Vec<String> {
        let mut out: Vec<String> = self
            .stages
            .iter()
            .map(|(s, v)| format!("  {s:<18} median {:8.2} ms", median(&mut v.clone())))
            .collect();
        out.push(format!(
            "  {:<18} median {:8.2} ms",
            "total",
            median(&mut self.totals.clone())
        ));
        out
    }
}

pub fn run(args: BenchArgs) -> Result<()> {
    let config = load_config(args.config.as_deref())?;
    let (scene_cloud, _) = load_scene(&args.scene, args.scene_units)?;
    let prepared: Vec<_> = args
        .models
        .iter()
        .map(|p| load_model(p, args.model_units, &config).map(|(m, _)| m))
        .collect::<Result<_>>()?;
    let mut stages = StageTimes::default();
    let mut last = None;
    for run in 0..=args.runs {
        let t0 = Instant::now();
        let mut timings = Timings::default();
        let models = if args.prepared {
            prepared.clone()
        } else {
            let t = Instant::now();
            let m: Vec<_> = args
                .models
                .iter()
                .map(|p| load_model_reporting(p, args.model_units, &config, false).map(|(m, _)| m))
                .collect::<Result<_>>()?;
            timings.push("prepare_models", t.elapsed().as_secs_f64() * 1e3);
            m
        };
        let voxel = Model::scene_voxel(&models).context("no model given")?;
        let scene = Scene::prepare(&scene_cloud, voxel, &config)?;
        timings.extend(&scene.timings);
        let result = locate(&scene, &models, &config)?;
        timings.extend(&result.timings);
        let total = t0.elapsed().as_secs_f64() * 1e3;
        if run == 0 {
            continue; // warm-up
        }
        stages.add(&timings, total);
        last = Some(result);
    }
    println!(
        "partloc bench: {} runs, {} threads, models {}",
        args.runs,
        rayon::current_num_threads(),
        if args.prepared {
            "prepared once"
        } else {
            "prepared every run"
        }
    );
    for line in stages.lines() {
        println!("{line}");
    }
    if let Some(r) = last {
        match r.found.clone().or_else(|| r.best().cloned()) {
            Some(c) => println!(
                "  result: {} {} fitness {:.3} rmse {:.2} mm t = {:.4?}",
                if c.accepted {
                    "found"
                } else {
                    "not found, best"
                },
                c.model_name,
                c.fitness,
                c.rmse * 1e3,
                c.scene_from_model.translation.vector.as_slice()
            ),
            None => println!("  result: no hypothesis"),
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn timings(stages: &[(&str, f64)]) -> Timings {
        let mut t = Timings::default();
        for (s, ms) in stages {
            t.push(s, *ms);
        }
        t
    }

    #[test]
    fn stage_medians_count_a_missing_stage_as_zero() {
        let mut st = StageTimes::default();
        st.add(&timings(&[("a", 1.0)]), 10.0);
        // "b" first appears in the second run: 0 in the first.
        st.add(&timings(&[("a", 3.0), ("b", 5.0)]), 20.0);
        st.add(&timings(&[("b", 7.0)]), 30.0);
        let lines = st.lines();
        assert_eq!(lines.len(), 3);
        // a: 1, 3, 0 -> 1; b: 0, 5, 7 -> 5; total: 10, 20, 30 -> 20.
        assert!(
            lines[0].starts_with("  a ") && lines[0].ends_with(" 1.00 ms"),
            "{}",
            lines[0]
        );
        assert!(
            lines[1].starts_with("  b ") && lines[1].ends_with(" 5.00 ms"),
            "{}",
            lines[1]
        );
        assert!(
            lines[2].contains("total") && lines[2].ends_with(" 20.00 ms"),
            "{}",
            lines[2]
        );
    }
}
