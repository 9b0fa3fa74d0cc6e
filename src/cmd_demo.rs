//! `partloc demo`: the whole localization on a built-in default, no files needed.
//!
//! Renders synthetic D415-like scans of the built-in relay-like part (partloc's own renderer and
//! noise model), localizes the part and prints the pose error against the ground truth.
//!
//! The default model is a template view, as the thesis recorded its templates: for each image
//! the part is first "recorded" alone on the table at another place and yaw (moved by up to
//! 40 mm and turned by up to 20 degrees, rendered with independent sensor noise), and that
//! partial view, in the part's frame, is the model. `--model cad` uses the CAD mesh alone.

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
    #[arg(long, default_value_t = 10)]
    pub images: usize,
    /// The model: a recorded template view, or the CAD mesh alone.
    #[arg(long, value_enum, default_value = "template")]
    pub model: DemoModel,
}

/// What the demo localizes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum DemoModel {
    /// A partial view recorded at another placement on the table.
    Template,
    /// The CAD mesh alone.
    Cad,
}

/// A template view: the part alone on the table, moved and turned about the table normal from
/// its pose in `img`, rendered with sensor noise, and expressed in the part's frame.
fn record_template(
    part: &partloc_core::TriangleMesh,
    img: &partloc_synth::SynthImage,
    camera_from_model: &partloc_core::Isometry3,
    seed: u64,
) -> partloc_core::PointCloud {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let world_from_camera = img.camera_from_world.inverse();
    let world_from_model = world_from_camera * camera_from_model;
    let yaw = rng.random_range(-20.0f64..20.0).to_radians();
    let shift = nalgebra::Vector3::new(
        rng.random_range(-0.04..0.04),
        rng.random_range(-0.04..0.04),
        0.0,
    );
    // Turn about the vertical through the part's origin, then move on the table plane.
    let origin = world_from_model.translation.vector;
    let turn = partloc_core::Isometry3::from_parts(
        nalgebra::Translation3::from(origin + shift),
        nalgebra::UnitQuaternion::from_axis_angle(&nalgebra::Vector3::z_axis(), yaw),
    ) * partloc_core::Isometry3::translation(-origin.x, -origin.y, -origin.z);
    let camera_from_template = img.camera_from_world * turn * world_from_model;
    partloc_synth::noisy_view_in_model_frame(
        part,
        &img.camera,
        &camera_from_template,
        &partloc_synth::NoiseParams::d415(),
        &mut rng,
    )
}

pub fn run(args: DemoArgs) -> Result<()> {
    let part = partloc_core::shapes::demo_part();
    let params = SynthParams {
        mode: SynthMode::Single,
        images: args.images,
        ..SynthParams::default()
    };
    println!(
        "partloc demo: {} synthetic D415-like scans (noise 0.5 mm + 1.5 mm/m^2 z^2, stereo shadows, edge dropout, flying pixels) of the built-in 26 x 92 x 70 mm relay-like part, seed {}",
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
    let cad = Model::from_mesh("built-in part (CAD mesh)", &part, &config)?;
    match args.model {
        DemoModel::Cad => println!(
            "model: the CAD mesh alone, prepared in {:.0} ms ({} points, voxel {:.1} mm)",
            t.elapsed().as_secs_f64() * 1e3,
            cad.points.len(),
            cad.voxel * 1e3
        ),
        DemoModel::Template => println!(
            "model: a template view per image, recorded at another placement (moved <= 40 mm, turned <= 20 deg)"
        ),
    }
    println!(
        "{:>5} {:>6} {:>9} {:>9} {:>8} {:>9} {:>8}",
        "image", "found", "rot_deg", "trans_mm", "fitness", "rmse_mm", "time_ms"
    );
    let mut ok = 0;
    let mut wrong = 0;
    let mut not_found = 0;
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
        let model = match args.model {
            DemoModel::Cad => cad.clone(),
            DemoModel::Template => {
                let view = record_template(
                    &part,
                    img,
                    &gt.camera_from_model,
                    args.seed
                        .wrapping_mul(1000)
                        .wrapping_add(u64::from(img.im_id)),
                );
                Model::from_cloud(
                    "template view",
                    &view,
                    partloc_locate::ModelKind::PartialView,
                    &config,
                )?
            }
        };
        let t = Instant::now();
        let scene = Scene::prepare(&cloud, model.voxel, &config)?;
        let result = locate(&scene, std::slice::from_ref(&model), &config)?;
        let ms = t.elapsed().as_secs_f64() * 1e3;
        let found = result.found.is_some();
        match result.found.as_ref().or_else(|| result.best()) {
            Some(c) => {
                let (dr, dt) = pose_error(&c.scene_from_model, &gt.camera_from_model);
                let good = dr.to_degrees() < 5.0 && dt < 0.005;
                ok += usize::from(found && good);
                wrong += usize::from(found && !good);
                not_found += usize::from(!found);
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
            None => {
                not_found += 1;
                println!(
                    "{:>5} {:>6} {:>9} {:>9} {:>8} {:>9} {:>8.1}",
                    img.im_id, "no", "-", "-", "-", "-", ms
                );
            }
        }
    }
    println!(
        "{ok} of {} images localized within 5 deg and 5 mm of the ground truth; {wrong} wrong poses reported as found; {not_found} reported not found",
        images.len()
    );
    println!("(errors of rejected poses are shown for diagnosis)");
    Ok(())
}
