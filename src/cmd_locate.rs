//! `partloc locate`.

use crate::input::{ModelData, UnitArg, load_config, load_model, load_scene, read_model_file};
use crate::output::LocateJson;
use anyhow::{Context, Result, bail};
use nalgebra::{Point3, Vector3};
use partloc_core::camera::CameraModel;
use partloc_core::image::RgbImage;
use partloc_core::{Isometry3, LengthUnit, Point3f, PointCloud};
use partloc_locate::{LocateResult, Model, Scene, Timings, locate};
use partloc_synth::overlay::{self, OverlayModel, OverlayStyle};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Debug, clap::Args)]
pub struct LocateArgs {
    /// Model file (template cloud .pcd/.ply, or mesh .ply/.stl/.obj); repeat for several models
    /// or template views: the best by score wins.
    #[arg(long = "model", required_unless_present = "bop")]
    pub models: Vec<PathBuf>,
    /// Scene cloud (.pcd or .ply).
    #[arg(long, required_unless_present_any = ["bop", "depth"], conflicts_with_all = ["bop", "depth"])]
    pub scene: Option<PathBuf>,
    /// A depth image (16-bit PNG) as the scene, with `--camera`: its cloud in the camera's
    /// optical frame, the sensor at the origin.
    #[arg(long, requires = "camera", conflicts_with = "bop")]
    pub depth: Option<PathBuf>,
    /// The depth image's camera (ROS camera_info YAML, OpenCV YAML, or JSON such as a BOP
    /// `camera.json`).
    #[arg(long, requires = "depth")]
    pub camera: Option<PathBuf>,
    /// Millimetres per depth unit (1 for 16UC1 millimetre images, as ROS drivers publish);
    /// default: the camera file's `depth_scale` (BOP), else 1.
    #[arg(long, value_name = "MM", requires = "depth")]
    pub depth_scale: Option<f64>,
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
    /// With `--bop`: look for this object (BOP id; repeatable) in every image instead of the
    /// dataset's targets, e.g. to count false positives on images where it is absent.
    #[arg(long = "find", requires = "bop", value_name = "OBJ_ID")]
    pub find: Vec<u32>,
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
    /// fixed camera. A scene in the camera frame is reported in the robot base frame too
    /// (`pose_base` = base_from_camera * camera_from_model); a scene already in the base frame
    /// (its points in view of the camera's position, not of the origin) takes the camera's
    /// position as the sensor position.
    #[arg(long)]
    pub camera_pose: Option<PathBuf>,
    /// Sensor position in the scene's frame, metres (`X,Y,Z`), for a cloud that does not record
    /// it (no PCD VIEWPOINT, invalid points removed) and is not in the camera frame.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_point)]
    pub viewpoint: Option<[f64; 3]>,
    /// Write a PNG of the model drawn at the found pose (green; the best rejected candidate in
    /// red with a red frame) over the scene: the cloud's own raster (colours, or depth as
    /// colour) for an organized cloud, else a virtual view from the sensor position. With
    /// `--bop`, a folder: one `SCENE_IMAGE.png` per image over its RGB (or depth) image.
    #[arg(long, value_name = "FILE")]
    pub render_png: Option<PathBuf>,
    /// The depth camera whose noise model is scaled to the noise measured on the scan's table
    /// (and used as it is without a table): `auto` takes the D415's shape and reports what it
    /// measured (JSON `scan_noise`). Overrides `scene.sensor` of the configuration.
    #[arg(long, value_enum)]
    pub sensor: Option<SensorChoiceArg>,
    /// Write the full evidence of every hypothesis refined and scored (JSON: each test's value,
    /// limit and outcome, the scan's noise, the distances derived from it) to this file.
    #[arg(long, value_name = "FILE", conflicts_with = "bop")]
    pub trace: Option<PathBuf>,
}

/// `--sensor` of `locate`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SensorChoiceArg {
    Auto,
    D415,
    D435,
    Astra,
}

impl From<SensorChoiceArg> for partloc_locate::SensorSetting {
    fn from(s: SensorChoiceArg) -> Self {
        use partloc_locate::SensorSetting;
        match s {
            SensorChoiceArg::Auto => SensorSetting::Auto,
            SensorChoiceArg::D415 => SensorSetting::D415,
            SensorChoiceArg::D435 => SensorSetting::D435,
            SensorChoiceArg::Astra => SensorSetting::Astra,
        }
    }
}

pub fn run(args: LocateArgs, verbose: u8) -> Result<()> {
    let t0 = Instant::now();
    let mut config = load_config(args.config.as_deref())?;
    if let Some(s) = args.seed {
        config.seed = s;
    }
    if let Some(s) = args.sensor {
        config.scene.sensor = s.into();
    }
    if let (Some(root), Some(out)) = (&args.bop, &args.out) {
        let options = crate::cmd_locate_bop::BopOptions {
            split: &args.split,
            out,
            render_dir: args.render_png.as_deref(),
            with_rejected: args.with_rejected,
            find: &args.find,
            stage_medians: verbose > 0,
        };
        return crate::cmd_locate_bop::run(root, &options, &config);
    }
    let Some(scene_path) = args.scene.clone().or_else(|| args.depth.clone()) else {
        bail!("--scene (or --depth with --camera) is required without --bop");
    };
    let base_from_camera = match &args.camera_pose {
        Some(p) => Some(partloc_io::robot_poses::read_camera_pose(p)?),
        None => None,
    };
    let mut timings = Timings::default();
    let (scene_cloud, scene_unit) = match (&args.depth, &args.camera) {
        (Some(depth), Some(camera)) => (
            crate::input::load_depth_scene(depth, camera, args.depth_scale)?,
            LengthUnit::M,
        ),
        _ => load_scene(&scene_path, args.scene_units)?,
    };
    timings.push("read_scene", t0.elapsed().as_secs_f64() * 1e3);
    if let Some(v) = args.viewpoint {
        config.scene.viewpoint = Some(v);
    }
    // A cloud in the robot's base frame given with the camera's pose: the camera's position
    // is the sensor position, and the poses found are already in the base frame.
    let mut scene_in_base_frame = false;
    // Which frame: the points lie in front of the camera along its optical axis (z of the
    // optical frame) either in the camera frame (seen from the origin along z) or in the base
    // frame (seen from the camera's position along its axis there). The camera frame wins a tie.
    let sensor = partloc_locate::SensorViewpoint::of(&scene_cloud, &config.scene);
    if let Some(b) = &base_from_camera
        && sensor.source == "origin (camera frame)"
    {
        let camera = Point3::from(b.translation.vector);
        let axis_in_base = b.rotation * Vector3::z();
        let spread = |v: &Point3<f64>, axis: &Vector3<f64>| {
            sensor
                .spread_about_deg(&scene_cloud, v, axis)
                .unwrap_or(f64::INFINITY)
        };
        let from_origin = spread(&Point3::origin(), &Vector3::z());
        let from_camera = spread(&camera, &axis_in_base);
        let limit = partloc_locate::MAX_VIEW_HALF_ANGLE_DEG;
        if from_camera <= limit && from_origin > limit {
            eprintln!(
                "scene {}: in the robot's base frame (98 % of its points within {from_camera:.0} deg of the optical axis of the camera of --camera-pose, {from_origin:.0} deg of the origin's z axis); the camera's position is the sensor position",
                scene_path.display()
            );
            config.scene.viewpoint = Some([camera.x, camera.y, camera.z]);
            scene_in_base_frame = true;
        }
    }
    let t1 = Instant::now();
    let mut models = Vec::new();
    let mut model_units = Vec::new();
    for p in &args.models {
        let (m, u) = load_model(p, args.model_units, &config)?;
        models.push(m);
        model_units.push(u);
    }
    timings.push("prepare_models", t1.elapsed().as_secs_f64() * 1e3);
    let Some(voxel) = Model::scene_voxel(&models) else {
        bail!("no model given");
    };
    let scene = Scene::prepare(&scene_cloud, voxel, &config)?;
    timings.extend(&scene.timings);
    let result = locate(&scene, &models, &config)?;
    timings.extend(&result.timings);
    if let Some(png) = &args.render_png {
        render_locate_png(
            png,
            &scene_cloud,
            &scene,
            &result,
            &args.models,
            &models,
            &model_units,
        )?;
    }
    if let Some(path) = &args.trace {
        let trace =
            crate::output::TraceJson::new(scene_path.display().to_string(), &scene, &result);
        let text = serde_json::to_string_pretty(&trace)?;
        std::fs::write(path, text + "\n")
            .with_context(|| format!("--trace: cannot write {}", path.display()))?;
        if verbose > 0 {
            eprintln!(
                "trace: {} hypotheses written to {}",
                result.hypotheses.len(),
                path.display()
            );
        }
    }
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
        eprintln!(
            "scan noise: {:.2} mm + {:.2} mm/m^2 z^2, {}",
            scene.noise.model.sigma_a_m * 1e3,
            scene.noise.model.sigma_b_per_m * 1e3,
            scene.noise.source()
        );
        for (stage, ms) in &timings.0 {
            eprintln!("  {stage:<18} {ms:8.2} ms");
        }
        eprintln!("  {:<18} {:8.2} ms", "total", timings.total());
    }
    if args.json {
        let mut report = LocateJson::new(&result, (!args.no_timings).then_some(timings));
        report.scene_units = scene_unit.to_string();
        report.model_units = model_units.iter().map(|u| u.to_string()).collect();
        report.viewpoint = [scene.viewpoint.x, scene.viewpoint.y, scene.viewpoint.z];
        report.viewpoint_source = scene.viewpoint_source.to_string();
        if let (Some(b), Some(c)) = (&base_from_camera, &result.found) {
            let base_from_model = if scene_in_base_frame {
                c.scene_from_model
            } else {
                b * c.scene_from_model
            };
            report.pose_base = Some(crate::output::PoseJson::new(&base_from_model));
        }
        report.viewpoint_warning = scene.viewpoint_warning.clone();
        report.scan_noise = Some(crate::output::ScanNoiseJson::new(&scene, result.best()));
        if let Some(r) = &scene.resolution() {
            report.scan_focal_px = Some(r.focal_px);
            report.footprint_mm_at_part = result.best().map(|c| {
                let range = (c.scene_from_model.translation.vector - scene.viewpoint.coords).norm();
                r.footprint(range) * 1e3
            });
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
            (None, Some(b)) => {
                let refused: Vec<String> = b
                    .checks
                    .iter()
                    .filter(|k| !k.passed)
                    .map(|k| {
                        format!(
                            "{} {:.4} (limit {:.4}, {})",
                            k.evidence, k.value, k.limit, k.key
                        )
                    })
                    .collect();
                println!(
                    "not found (best: {} with fitness {:.3}, rmse {:.2} mm; refused by {})",
                    b.model_name,
                    b.fitness,
                    b.rmse * 1e3,
                    if refused.is_empty() {
                        "ranking".to_string()
                    } else {
                        refused.join(", ")
                    }
                );
                if let Some(r) = &b.rival {
                    let t = r.scene_from_model.translation.vector;
                    println!(
                        "  ambiguous: another pose at t = [{:.4}, {:.4}, {:.4}] m, {:.1} deg away, explains the scan within {:.1} % (fitness {:.3})",
                        t.x,
                        t.y,
                        t.z,
                        r.rotation_deg,
                        (r.cost_ratio - 1.0) * 100.0,
                        r.fitness
                    );
                }
            }
            (None, None) => println!("not found (no hypothesis)"),
        }
    }
    Ok(())
}

/// Width and height of the virtual view of an unorganized scene (a VGA sensor).
const VIRTUAL_SIZE: (u32, u32) = (640, 480);
/// Focal length of the virtual view, pixels (about a D415's colour camera at VGA).
const VIRTUAL_FOCAL_PX: f64 = 600.0;
/// Largest median reprojection error of a fitted raster camera that is trusted, pixels.
const MAX_RASTER_ERROR_PX: f64 = 0.5;

/// The image a scene is drawn over and the camera that sees it.
struct Backdrop {
    image: RgbImage,
    camera: CameraModel,
    camera_from_scene: Isometry3,
    how: String,
}

/// The camera of the scene's raster, when the cloud has one: organized clouds, and
/// unorganized ones of exactly 640 x 480 points (the Astra recorder's `WIDTH 307200 HEIGHT 1`),
/// if the fit reprojects within half a pixel.
fn raster_backdrop(cloud: &PointCloud, invalid: Option<Point3f>) -> Option<Backdrop> {
    let reshaped;
    let organized = if cloud.is_organized() {
        cloud
    } else if cloud.len() == 640 * 480 {
        let mut c = cloud.clone();
        partloc_io::pcd::reshape_organized(&mut c, 640, 480).ok()?;
        reshaped = c;
        &reshaped
    } else {
        return None;
    };
    let fit = partloc_synth::projection::camera_of_organized_cloud(organized, invalid)?;
    if fit.median_error_px > MAX_RASTER_ERROR_PX || fit.inliers * 5 < fit.sampled * 4 {
        tracing::info!(
            "raster camera rejected: median error {:.3} px, {} of {} inliers",
            fit.median_error_px,
            fit.inliers,
            fit.sampled
        );
        return None;
    }
    let image = overlay::organized_colors(organized, invalid).unwrap_or_else(|| {
        overlay::depth_colormap(&overlay::organized_depth(
            organized,
            &fit.camera_from_scene,
            invalid,
        ))
    });
    let c = &fit.camera;
    Some(Backdrop {
        how: format!(
            "the cloud's {}x{} raster, camera fitted by DLT (fx {:.1}, fy {:.1}, cx {:.1}, cy {:.1} px; median error {:.3} px)",
            c.width, c.height, c.fx, c.fy, c.cx, c.cy, fit.median_error_px
        ),
        image,
        camera: fit.camera,
        camera_from_scene: fit.camera_from_scene,
    })
}

/// A virtual 640 x 480 view from the scene's viewpoint towards `target`, image up along the
/// table normal (or the camera frame's -y without a table), the scene points splatted in.
fn virtual_backdrop(
    cloud: &PointCloud,
    scene: &Scene,
    target: &Point3<f64>,
    invalid: Option<Point3f>,
) -> Option<Backdrop> {
    let up = scene.plane.map_or(-Vector3::y(), |(n, _)| n);
    let camera_from_scene = overlay::look_at(&scene.viewpoint, target, &up)
        .or_else(|| overlay::look_at(&scene.viewpoint, target, &Vector3::x()))?;
    let (w, h) = VIRTUAL_SIZE;
    let camera = CameraModel::pinhole(
        w,
        h,
        VIRTUAL_FOCAL_PX,
        VIRTUAL_FOCAL_PX,
        (w as f64 - 1.0) / 2.0,
        (h as f64 - 1.0) / 2.0,
    );
    let (depth, rgb) = overlay::splat_points(
        &cloud.points,
        cloud.colors.as_deref(),
        &camera,
        &camera_from_scene,
        invalid,
    );
    Some(Backdrop {
        image: rgb.unwrap_or_else(|| overlay::depth_colormap(&depth)),
        camera,
        camera_from_scene,
        how: format!(
            "a virtual {w}x{h} view (f {VIRTUAL_FOCAL_PX} px) from the viewpoint towards the part"
        ),
    })
}

/// A model file re-read for drawing, in metres, in the same frame as the prepared model.
enum DrawModel {
    Mesh(partloc_core::TriangleMesh),
    Points(Vec<Point3f>),
}

impl DrawModel {
    fn read(path: &Path, unit: LengthUnit) -> Result<DrawModel> {
        let f = unit.to_metres();
        Ok(match read_model_file(path)? {
            ModelData::Mesh(mut m) => {
                m.scale(f);
                DrawModel::Mesh(m)
            }
            ModelData::Cloud(mut c) => {
                c.scale(f);
                DrawModel::Points(c.points)
            }
        })
    }

    fn overlay(&self) -> OverlayModel<'_> {
        match self {
            DrawModel::Mesh(m) => OverlayModel::Mesh(m),
            DrawModel::Points(p) => OverlayModel::Points(p),
        }
    }

    fn centre(&self) -> Option<Point3<f64>> {
        let b = match self {
            DrawModel::Mesh(m) => m.bounds(),
            DrawModel::Points(p) => partloc_core::cloud::Aabb::from_points(p.iter()),
        }?;
        Some(nalgebra::center(&b.min, &b.max).cast::<f64>())
    }
}

/// `locate --render-png`: the found pose (or the best rejected candidate) over the scene.
fn render_locate_png(
    png: &Path,
    cloud: &PointCloud,
    scene: &Scene,
    result: &LocateResult,
    model_paths: &[PathBuf],
    models: &[Model],
    model_units: &[LengthUnit],
) -> Result<()> {
    // The recorder's "no depth" marker, when the scene preparation found one (it is the
    // viewpoint then).
    let invalid = (scene.invalid_points > 0 && scene.viewpoint_source != "configured")
        .then(|| scene.viewpoint.cast::<f32>());
    let accepted = result.found.is_some();
    let candidate = result.found.as_ref().or_else(|| result.best());
    let drawn = match candidate {
        Some(c) => {
            let path = model_paths
                .get(c.model_index)
                .context("candidate refers to a model that was not given")?;
            let unit = model_units
                .get(c.model_index)
                .copied()
                .unwrap_or(LengthUnit::M);
            // A prepared model keeps no mesh: draw its dense points (metres, model frame).
            let drawn = match models.get(c.model_index) {
                Some(m) if crate::input::is_prepared_model(path) => {
                    DrawModel::Points(m.dense_points.clone())
                }
                _ => DrawModel::read(path, unit)?,
            };
            Some((c, drawn))
        }
        None => None,
    };
    let target = drawn
        .as_ref()
        .and_then(|(c, m)| m.centre().map(|p| c.scene_from_model * p))
        .or_else(|| {
            partloc_core::cloud::Aabb::from_points(scene.object_points.iter())
                .map(|b| nalgebra::center(&b.min, &b.max).cast::<f64>())
        })
        .unwrap_or_else(|| scene.viewpoint + Vector3::z());
    let backdrop = match raster_backdrop(cloud, invalid) {
        Some(b) => b,
        None => virtual_backdrop(cloud, scene, &target, invalid)
            .context("--render-png: cannot place a view (the part is at the viewpoint)")?,
    };
    let mut image = backdrop.image;
    let style = if accepted {
        OverlayStyle::found()
    } else {
        OverlayStyle::rejected()
    };
    match &drawn {
        Some((c, model)) => {
            overlay::draw_model(
                &mut image,
                &backdrop.camera,
                &backdrop.camera_from_scene,
                model.overlay(),
                &c.scene_from_model,
                &style,
            );
        }
        None => overlay::draw_border(&mut image, [230, 0, 0], overlay::BORDER_PX),
    }
    partloc_io::image::write_png_rgb(png, &image)?;
    eprintln!(
        "picture of the {} written to {} (over {})",
        if accepted {
            "found pose"
        } else if drawn.is_some() {
            "best rejected candidate (red)"
        } else {
            "scene (no candidate)"
        },
        png.display(),
        backdrop.how
    );
    Ok(())
}

/// Parses `X,Y,Z` (metres) for `--viewpoint`.
fn parse_point(s: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| {
            t.trim()
                .parse::<f64>()
                .map_err(|_| format!("'{t}' is not a number"))
        })
        .collect::<Result<_, _>>()?;
    match v[..] {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok([x, y, z]),
        [_, _, _] => Err("coordinates must be finite".to_string()),
        _ => Err(format!(
            "expected X,Y,Z (three numbers), got {} values",
            v.len()
        )),
    }
}
