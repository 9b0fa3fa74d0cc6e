//! Reading models, scenes and configurations given on the command line, with units reported.

use anyhow::{Context, Result, bail};
use partloc_core::{LengthUnit, PointCloud, TriangleMesh};
use partloc_locate::{LocateConfig, Model, ModelKind};
use std::path::Path;

/// A unit given on the command line, or `auto` (detected from the size and reported).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum UnitArg {
    /// Detect from the bounding box and report.
    Auto,
    /// Metres.
    M,
    /// Millimetres.
    Mm,
}

/// A model file's content.
pub enum ModelData {
    Mesh(TriangleMesh),
    Cloud(PointCloud),
}

/// Reads a model: meshes (PLY with faces, STL, OBJ) become surface models, clouds (PCD, PLY
/// without faces) partial-view templates.
pub fn read_model_file(path: &Path) -> Result<ModelData> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .unwrap_or_default();
    match ext.as_str() {
        "stl" | "obj" => Ok(ModelData::Mesh(partloc_io::read_mesh(path)?)),
        "ply" => {
            let data = partloc_io::ply::read_ply(path)?;
            match data.mesh {
                Some(mesh) if !mesh.triangles.is_empty() => Ok(ModelData::Mesh(mesh)),
                _ => Ok(ModelData::Cloud(data.cloud)),
            }
        }
        "pcd" => Ok(ModelData::Cloud(partloc_io::read_cloud(path)?)),
        "model" => bail!(
            "{}: a prepared model (.model) holds sampled points and tables, not the mesh or \
             cloud to read or draw here: give the file it was prepared from",
            path.display()
        ),
        other => bail!(
            "{}: unknown model format '.{other}' (expected .ply, .stl, .obj or .pcd)",
            path.display()
        ),
    }
}

fn resolve_unit(arg: UnitArg, diagonal: f32) -> (LengthUnit, &'static str) {
    match arg {
        UnitArg::M => (LengthUnit::M, "given"),
        UnitArg::Mm => (LengthUnit::Mm, "given"),
        UnitArg::Auto => (LengthUnit::detect_from_diagonal(diagonal), "detected"),
    }
}

/// True for a prepared model file (`.model`, written by `partloc model prepare`).
pub fn is_prepared_model(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("model"))
}

/// Loads a prepared model (`.model`): always in metres, prepared with `config`'s keys.
fn load_prepared_model(
    path: &Path,
    units: UnitArg,
    config: &LocateConfig,
    report: bool,
) -> Result<Model> {
    let name = path.display().to_string();
    if units == UnitArg::Mm {
        bail!("{name}: a prepared model is stored in metres; --model-units mm does not apply");
    }
    let bytes =
        std::fs::read(path).with_context(|| format!("cannot read prepared model {name}"))?;
    let mut model = Model::from_bytes(&bytes, config).with_context(|| name.clone())?;
    report.then(|| {
        eprintln!(
            "model {name}: prepared model, unit m ({:.3} m across, {} points, prepared from {})",
            model.diameter,
            model.dense_points.len(),
            model.name
        )
    });
    model.name = name;
    Ok(model)
}

/// Loads and prepares a model, converting to metres; reports the unit on stderr. A `.model`
/// file is loaded as prepared.
pub fn load_model(
    path: &Path,
    units: UnitArg,
    config: &LocateConfig,
) -> Result<(Model, LengthUnit)> {
    load_model_reporting(path, units, config, true)
}

/// [`load_model`], with the unit report on stderr only when `report` (a benchmark that loads
/// the same model every run reports it once).
pub fn load_model_reporting(
    path: &Path,
    units: UnitArg,
    config: &LocateConfig,
    report: bool,
) -> Result<(Model, LengthUnit)> {
    if is_prepared_model(path) {
        return Ok((
            load_prepared_model(path, units, config, report)?,
            LengthUnit::M,
        ));
    }
    let name = path.display().to_string();
    let data = read_model_file(path)?;
    let diagonal = match &data {
        ModelData::Mesh(m) => m.bounds().map(|b| b.diagonal()),
        ModelData::Cloud(c) => c.bounds().map(|b| b.diagonal()),
    }
    .with_context(|| format!("{name}: model has no valid point"))?;
    let (unit, how) = resolve_unit(units, diagonal);
    report.then(|| eprintln!("model {name}: unit {unit} ({how}; {diagonal:.1} {unit} across)"));
    let factor = unit.to_metres();
    let model = match data {
        ModelData::Mesh(mut m) => {
            m.scale(factor);
            Model::from_mesh(&name, &m, config)?
        }
        ModelData::Cloud(mut c) => {
            c.scale(factor);
            Model::from_cloud(&name, &c, ModelKind::PartialView, config)?
        }
    };
    Ok((model, unit))
}

/// A depth image and its camera as a scene cloud in the camera's optical frame (metres, the
/// sensor at the origin): `depth_scale_mm` millimetres per depth unit, else the camera file's
/// `depth_scale` (a BOP `camera.json`), else 1 (16UC1 millimetres). Reports on stderr.
pub fn load_depth_scene(
    depth: &Path,
    camera: &Path,
    depth_scale_mm: Option<f64>,
) -> Result<PointCloud> {
    let image = partloc_io::image::read_depth_png(depth)?;
    let model = partloc_io::camera_info::read_camera(camera)?;
    let from_file = std::fs::read_to_string(camera)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v.get("depth_scale").and_then(serde_json::Value::as_f64));
    let scale_mm = depth_scale_mm.or(from_file).unwrap_or(1.0);
    if !(scale_mm.is_finite() && scale_mm > 0.0) {
        bail!("--depth-scale: {scale_mm} is not a positive number of millimetres");
    }
    let cloud = partloc_io::depth::depth_to_cloud(&image, &model, scale_mm * 1e-3, None)
        .with_context(|| format!("{} with {}", depth.display(), camera.display()))?;
    eprintln!(
        "scene {}: {}x{} depth image, {} mm per unit, camera {}",
        depth.display(),
        image.width,
        image.height,
        scale_mm,
        camera.display()
    );
    Ok(cloud)
}

/// Loads a scene cloud and converts it to metres; a scene is in mm when its median distance to
/// the centroid exceeds 20 units (no robot work cell is 20 m across). Reports on stderr.
pub fn load_scene(path: &Path, units: UnitArg) -> Result<(PointCloud, LengthUnit)> {
    let mut cloud = partloc_io::read_cloud(path)?;
    if cloud.is_empty() {
        bail!("{}: the scene cloud has no points", path.display());
    }
    let unit = match units {
        UnitArg::M => LengthUnit::M,
        UnitArg::Mm => LengthUnit::Mm,
        UnitArg::Auto => {
            let c = cloud.centroid().with_context(|| {
                format!("{}: every scene point is invalid (NaN)", path.display())
            })?;
            let mut d: Vec<f64> = cloud
                .points
                .iter()
                .filter(|p| p.x.is_finite() && p.y.is_finite() && p.z.is_finite())
                .step_by(16)
                .map(|p| (p.cast::<f64>() - c).norm())
                .collect();
            d.sort_unstable_by(f64::total_cmp);
            let median = d.get(d.len() / 2).copied().unwrap_or(0.0);
            if median > 20.0 {
                LengthUnit::Mm
            } else {
                LengthUnit::M
            }
        }
    };
    cloud.scale(unit.to_metres());
    eprintln!(
        "scene {}: {} points, unit {unit} ({})",
        path.display(),
        cloud.len(),
        if units == UnitArg::Auto {
            "detected"
        } else {
            "given"
        }
    );
    Ok((cloud, unit))
}

/// Reads a TOML configuration, or the defaults.
pub fn load_config(path: Option<&Path>) -> Result<LocateConfig> {
    match path {
        None => Ok(LocateConfig::default()),
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .with_context(|| format!("cannot read config {}", p.display()))?;
            LocateConfig::from_toml(&text).map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))
        }
    }
}
