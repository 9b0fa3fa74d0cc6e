//! `partloc demo`: the whole localization on a built-in default, no files needed.
//!
//! Renders synthetic D415-like scans of the built-in relay-like part (partloc's own renderer and
//! noise model), localizes the part from its CAD mesh alone, and prints the pose error against
//! the ground truth.

use anyhow::{Context, Result};
use partloc_core::transform::pose_error;
use partloc_locate::{LocateConfig, Model, Scene, locate};
use partloc_synth::{SynthMode, SynthParams};
use std::time::Instant;

#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Seed of the synthetic scenes (and of the pipeline).
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// Number of synthetic images.
    #[arg(long, default_value_t = 5)]
    pub images: usize,
}

pub fn run(args: DemoArgs) -> Result<()> {
    let part = partloc_core::shapes::demo_part();
    let params = SynthParams {
        mode: SynthMode::Single,
        images: args.images,
        ..SynthParams::default()
    };
    println!(
        "partloc demo: {} synthetic D415-like scans (noise 0.5 mm + 1.5 mm/m^2 z^2, stereo shadows, edge dropout, flying pixels) of the built-in 18 x 92 x 70 mm relay-like part, seed {}",
        args.images, args.seed
    );
    let t = Instant::now();
    let images = partloc_synth::synthesize(&params, std::slice::from_ref(&part), args.seed)
        .context("rendering the synthetic scenes")?;
    println!("rendered in {:.0} ms", t.elapsed().as_secs_f64() * 1e3);
    let config = LocateConfig {
        seed: args.seed,
        ..LocateConfig::default()
    };
    let t = Instant::now();
    let model = Model::from_mesh("built-in part (CAD mesh)", &part, &config)?;
    println!(
        "model prepared from the mesh in {:.0} ms ({} points, voxel {:.1} mm)",
        t.elapsed().as_secs_f64() * 1e3,
        model.points.len(),
        model.voxel * 1e3
    );
    println!(
        "{:>5} {:>6} {:>9} {:>9} {:>8} {:>9} {:>8}",
        "image", "found", "rot_deg", "trans_mm", "fitness", "rmse_mm", "time_ms"
    );
    let mut ok = 0;
    for img in &images {
        let gt = img
            .gt
            .first()
            .context("synthetic image without ground truth")?;
        let cloud = partloc_io::depth::depth_to_cloud(
            &img.depth,
            &img.camera,
            img.depth_scale_mm * 1e-3,
            Some(&img.rgb),
        )?;
        let t = Instant::now();
        let scene = Scene::prepare(&cloud, model.voxel, &config)?;
        let result = locate(&scene, std::slice::from_ref(&model), &config)?;
        let ms = t.elapsed().as_secs_f64() * 1e3;
        let found = result.found.is_some();
        match result.found.as_ref().or_else(|| result.best()) {
            Some(c) => {
                let (dr, dt) = pose_error(&c.scene_from_model, &gt.camera_from_model);
                let good = found && dr.to_degrees() < 5.0 && dt < 0.005;
                ok += usize::from(good);
                println!(
                    "{:>5} {:>6} {:>9.3} {:>9.3} {:>8.3} {:>9.3} {:>8.1}",
                    img.im_id,
                    if found { "yes" } else { "no" },
                    dr.to_degrees(),
                    dt * 1e3,
                    c.fitness,
                    c.rmse * 1e3,
                    ms
                );
            }
            None => println!(
                "{:>5} {:>6} {:>9} {:>9} {:>8} {:>9} {:>8.1}",
                img.im_id, "no", "-", "-", "-", "-", ms
            ),
        }
    }
    println!(
        "{ok} of {} images localized within 5 deg and 5 mm of the ground truth",
        images.len()
    );
    Ok(())
}
