//! Model preparation: the data a model needs for matching, computed once.

use crate::{GlobalMethod, LocateConfig, LocateError};
use partloc_cloud::KdTree;
use partloc_core::knn::NearestNeighbors;
use partloc_core::{Isometry3, Point3f, PointCloud, TriangleMesh, Vector3f};
#[cfg(feature = "ppf")]
use partloc_registration::{PpfConfig, PpfModel};

/// Where a model came from; decides how visibility is judged.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    /// A recorded partial view (template): every point is expected to be visible.
    PartialView,
    /// A closed surface (CAD mesh): only the side facing the sensor is expected to be visible.
    Surface,
}

/// A model ready for matching.
#[derive(Debug, Clone)]
pub struct Model {
    /// Name shown to the user (usually the path).
    pub name: String,
    /// What kind of model.
    pub kind: ModelKind,
    /// Voxel size the features were computed at (metres).
    pub voxel: f64,
    /// Diameter: largest distance between two model points (bounding-box diagonal bound).
    pub diameter: f64,
    /// Dense points for the fine refinement and scoring.
    pub dense_points: Vec<Point3f>,
    /// Normals of the dense points.
    pub dense_normals: Vec<Vector3f>,
    /// Voxel-grid points.
    pub points: Vec<Point3f>,
    /// Normals of the voxel-grid points.
    pub normals: Vec<Vector3f>,
    /// FPFH descriptors of the voxel-grid points (empty unless `global.method = "fpfh"`).
    pub features: Vec<[f32; 33]>,
    /// Point pair table (when the global method votes with point pairs for this model; cargo
    /// feature `ppf`).
    #[cfg(feature = "ppf")]
    pub ppf: Option<PpfModel>,
    /// Axis of near rotational symmetry (CAD surfaces only; see [`crate::symmetry`]).
    pub symmetry_axis: Option<crate::symmetry::SymmetryAxis>,
    /// Near self-symmetries (model-frame transforms other than the identity) whose poses a
    /// scan may confuse with the true one (CAD surfaces without a symmetry axis).
    pub ambiguities: Vec<Isometry3>,
    /// Search structures over the model's own points, built on first use.
    pub(crate) indexes: ModelIndexes,
}

/// Search structures over a model's own points, built when a search first needs them and then
/// shared by every scene the model is located in (a robot cell locates one prepared model in
/// frame after frame). A clone starts empty.
#[derive(Debug, Default)]
pub(crate) struct ModelIndexes {
    points: std::sync::OnceLock<Option<KdTree>>,
    dense: std::sync::OnceLock<Option<KdTree>>,
    /// The dense points thinned to one per half-voxel cell (the chamfer cost's model side).
    half_voxel_sample: std::sync::OnceLock<Vec<usize>>,
    /// The stable resting poses (CAD surfaces; see [`crate::resting`]).
    resting: std::sync::OnceLock<Vec<crate::resting::RestingPose>>,
}

impl Clone for ModelIndexes {
    fn clone(&self) -> Self {
        ModelIndexes::default()
    }
}

impl Model {
    /// A kd-tree over [`Model::points`] (`None` only for more than `u32::MAX` points).
    pub(crate) fn points_index(&self) -> Option<&KdTree> {
        self.indexes
            .points
            .get_or_init(|| KdTree::new(&self.points).ok())
            .as_ref()
    }

    /// A kd-tree over [`Model::dense_points`].
    pub(crate) fn dense_index(&self) -> Option<&KdTree> {
        self.indexes
            .dense
            .get_or_init(|| KdTree::new(&self.dense_points).ok())
            .as_ref()
    }

    /// Indices of the dense points thinned to one per half-voxel grid cell.
    pub(crate) fn half_voxel_sample(&self) -> &[usize] {
        self.indexes.half_voxel_sample.get_or_init(|| {
            grid_representatives(
                &self.dense_points,
                0..self.dense_points.len(),
                self.voxel / 2.0,
            )
        })
    }

    /// The part's stable resting poses on a plane, most stable first (CAD surfaces only; empty
    /// for a recorded view, which holds one side of the part). Computed from the dense points on
    /// first use.
    pub fn resting_poses(&self) -> &[crate::resting::RestingPose] {
        self.indexes.resting.get_or_init(|| match self.kind {
            ModelKind::Surface => crate::resting::resting_poses(&self.dense_points),
            ModelKind::PartialView => Vec::new(),
        })
    }

    /// The normal of dense point `i` ((0, 0, 1) where the model has none).
    pub fn dense_normal(&self, i: usize) -> Vector3f {
        self.dense_normals
            .get(i)
            .copied()
            .unwrap_or_else(Vector3f::z)
    }
}

/// One point per cell of a grid of `step` (the first in the given order): a deterministic
/// subsample that keeps the points' own positions and normals. Indices into `order`'s points.
pub(crate) fn grid_representatives(
    points: &[Point3f],
    order: impl Iterator<Item = usize>,
    step: f64,
) -> Vec<usize> {
    let inv = 1.0 / step;
    let mut seen = std::collections::HashSet::new();
    order
        .filter(|&i| {
            let p = points[i];
            let cell = [
                (p.x as f64 * inv).floor() as i64,
                (p.y as f64 * inv).floor() as i64,
                (p.z as f64 * inv).floor() as i64,
            ];
            seen.insert(cell)
        })
        .collect()
}

/// The point pair settings for a model of `diameter` metres.
#[cfg(feature = "ppf")]
pub(crate) fn ppf_config(diameter: f64, config: &LocateConfig) -> PpfConfig {
    let mut c = PpfConfig::for_diameter(diameter);
    c.distance_step = config.global.ppf_step_factor * diameter;
    c.reference_stride = config.global.ppf_reference_stride;
    c.max_hypotheses = config.global.ppf_hypotheses;
    c.max_bucket_factor =
        (config.global.ppf_max_bucket_factor > 0.0).then_some(config.global.ppf_max_bucket_factor);
    c
}

/// Diameter bound of a point set: the bounding-box diagonal.
pub(crate) fn bbox_diagonal(points: &[Point3f]) -> f64 {
    partloc_core::cloud::Aabb::from_points(points.iter())
        .map(|b| b.diagonal() as f64)
        .unwrap_or(0.0)
}

/// Size of a recorded view robust to the few stray points a segmentation leaves (edges of the
/// table, sparse outliers): the diagonal of the box between the 1st and 99th percentile on each
/// axis.
pub(crate) fn robust_diagonal(points: &[Point3f]) -> f64 {
    let finite: Vec<&Point3f> = points
        .iter()
        .filter(|p| p.x.is_finite() && p.y.is_finite() && p.z.is_finite())
        .collect();
    if finite.len() < 20 {
        return bbox_diagonal(points);
    }
    let mut ext2 = 0.0f64;
    for k in 0..3 {
        let mut v: Vec<f32> = finite.iter().map(|p| p[k]).collect();
        v.sort_unstable_by(f32::total_cmp);
        let lo = v[v.len() / 100];
        let hi = v[v.len() - 1 - v.len() / 100];
        ext2 += ((hi - lo) as f64).powi(2);
    }
    ext2.sqrt()
}

impl Model {
    /// The voxel size a scene is prepared at for these models: the finest any of them asks for.
    /// `None` without a model.
    pub fn scene_voxel(models: &[Model]) -> Option<f64> {
        models.iter().map(|m| m.voxel).reduce(f64::min)
    }

    /// Prepares a model from a cloud (a partial-view template, or a dense sampling of a surface).
    ///
    /// Normals are estimated on the voxel grid when the cloud has none. A partial view has no
    /// recorded viewpoint in its own frame, so its normals are oriented towards an estimated one
    /// (see `orient_towards_estimated_viewpoint`).
    pub fn from_cloud(
        name: &str,
        cloud: &PointCloud,
        kind: ModelKind,
        config: &LocateConfig,
    ) -> Result<Model, LocateError> {
        let cloud = cloud.remove_non_finite();
        if cloud.len() < 10 {
            return Err(LocateError::BadModel {
                name: name.into(),
                reason: format!("only {} valid points", cloud.len()),
            });
        }
        let diameter = match kind {
            ModelKind::PartialView => robust_diagonal(&cloud.points),
            ModelKind::Surface => bbox_diagonal(&cloud.points),
        };
        if diameter <= 0.0 {
            return Err(LocateError::BadModel {
                name: name.into(),
                reason: "all points coincide".into(),
            });
        }
        let voxel = config.features.voxel_for_diameter(diameter);
        let (sparse, dense) = if cloud.normals.is_some() {
            // A sampled surface: its normals are exact; average them on both grids.
            let sparse = partloc_cloud::filter::voxel_downsample(&cloud, voxel)
                .map_err(|e| LocateError::Other(e.to_string()))?;
            let dense = partloc_cloud::filter::voxel_downsample(&cloud, voxel / 2.5)
                .map_err(|e| LocateError::Other(e.to_string()))?;
            (sparse, dense)
        } else {
            // A recorded view: normals on the voxel grid, as for the scene (same scale, same
            // noise averaging), then each dense point takes the normal of its nearest voxel point.
            let mut sparse = partloc_cloud::filter::voxel_downsample(&cloud, voxel)
                .map_err(|e| LocateError::Other(e.to_string()))?;
            sparse.normals = Some(estimate_normals(
                &sparse.points,
                voxel * config.features.normal_radius_factor,
            ));
            orient_towards_estimated_viewpoint(&mut sparse, diameter);
            let mut dense = partloc_cloud::filter::voxel_downsample(&cloud, voxel / 2.5)
                .map_err(|e| LocateError::Other(e.to_string()))?;
            let tree =
                KdTree::new(&sparse.points).map_err(|e| LocateError::Other(e.to_string()))?;
            let sn = sparse.normals.as_deref().unwrap_or_default();
            dense.normals = Some(
                dense
                    .points
                    .iter()
                    .map(|p| {
                        tree.nearest(p)
                            .and_then(|n| sn.get(n.index).copied())
                            .unwrap_or_else(Vector3f::z)
                    })
                    .collect(),
            );
            (sparse, dense)
        };
        // The dense level (a grid of voxel / 2.5, about the sensor's own point spacing at working
        // distance) is for the fine refinement and the scores; more points add time, not accuracy.
        let sparse_normals = sparse
            .normals
            .clone()
            .ok_or_else(|| LocateError::Other("voxel grid dropped the normals".into()))?;
        // FPFH only for the method that matches them.
        let features = if config.global.method == GlobalMethod::Fpfh {
            compute_features(
                &sparse.points,
                &sparse_normals,
                voxel * config.features.fpfh_radius_factor,
            )?
        } else {
            Vec::new()
        };
        let dense_normals = dense.normals.clone().unwrap_or_default();
        // A partial view has no closed surface to be symmetric; the tolerance (1.5 % of the
        // size) separates a flanged bushing with a tab (0.9 %) from a box-like relay (3.5 %).
        let symmetry_axis = match kind {
            ModelKind::Surface => {
                crate::symmetry::near_symmetry_axis(&dense.points, &dense_normals, 0.015 * diameter)
            }
            ModelKind::PartialView => None,
        };
        let ambiguities = match (kind, &symmetry_axis) {
            (ModelKind::Surface, None) => {
                crate::symmetry::near_self_symmetries(&dense.points, 0.06 * diameter)
            }
            _ => Vec::new(),
        };
        #[cfg(feature = "ppf")]
        let ppf = if config.global.method == GlobalMethod::Ppf {
            let pc = ppf_config(diameter, config);
            let idx =
                grid_representatives(&sparse.points, 0..sparse.points.len(), pc.distance_step);
            let pts: Vec<Point3f> = idx.iter().map(|&i| sparse.points[i]).collect();
            let nrm: Vec<Vector3f> = idx.iter().map(|&i| sparse_normals[i]).collect();
            Some(
                PpfModel::new(&pts, &nrm, &pc).map_err(|e| LocateError::BadModel {
                    name: name.into(),
                    reason: format!("point pair table: {e}"),
                })?,
            )
        } else {
            None
        };
        Ok(Model {
            name: name.into(),
            kind,
            voxel,
            diameter,
            dense_points: dense.points,
            dense_normals,
            points: sparse.points,
            normals: sparse_normals,
            features,
            #[cfg(feature = "ppf")]
            ppf,
            symmetry_axis,
            ambiguities,
            indexes: ModelIndexes::default(),
        })
    }

    /// Prepares a model from a mesh in metres: area-weighted sampling with face normals, at a
    /// density of about 3 samples per voxel edge, with a fixed seed.
    pub fn from_mesh(
        name: &str,
        mesh: &TriangleMesh,
        config: &LocateConfig,
    ) -> Result<Model, LocateError> {
        mesh.validate().map_err(|reason| LocateError::BadModel {
            name: name.into(),
            reason,
        })?;
        if mesh.triangles.is_empty() {
            return Err(LocateError::BadModel {
                name: name.into(),
                reason: "mesh has no triangles".into(),
            });
        }
        let diameter = bbox_diagonal(&mesh.vertices);
        let voxel = config.features.voxel_for_diameter(diameter);
        let spacing = voxel / 3.0;
        let cloud =
            partloc_cloud::sample_mesh_with_spacing(mesh, spacing, config.seed).map_err(|e| {
                LocateError::BadModel {
                    name: name.into(),
                    reason: e.to_string(),
                }
            })?;
        Model::from_cloud(name, &cloud, ModelKind::Surface, config)
    }
}

pub(crate) fn estimate_normals(points: &[Point3f], radius: f64) -> Vec<Vector3f> {
    match KdTree::new(points) {
        Ok(tree) => partloc_cloud::estimate_normals(
            &PointCloud::from_points(points.to_vec()),
            &tree,
            partloc_cloud::NormalSearch::Hybrid {
                radius: radius as f32,
                max_nn: 30,
            },
        ),
        Err(_) => vec![Vector3f::z(); points.len()],
    }
}

pub(crate) fn compute_features(
    points: &[Point3f],
    normals: &[Vector3f],
    radius: f64,
) -> Result<Vec<[f32; 33]>, LocateError> {
    let tree = KdTree::new(points).map_err(|e| LocateError::Other(e.to_string()))?;
    Ok(partloc_cloud::compute_fpfh(
        points,
        normals,
        &tree,
        radius as f32,
        100,
    ))
}

/// Orients the normals of a recorded partial view, whose sensor position is not stored with it.
///
/// Every surface a sensor records faces the sensor, so the sensor lies on the positive side of
/// all correctly oriented normals. First orient away from the centroid (right for the convex
/// majority of a part's surface, wrong on steps and notches), take the mean of those normals as
/// the viewing direction, and re-orient every normal towards a viewpoint `0.6 m` (a typical
/// working distance, at least 3 diameters) along it; two rounds.
fn orient_towards_estimated_viewpoint(cloud: &mut PointCloud, diameter: f64) {
    orient_away_from_centroid(cloud);
    let Some(c) = cloud.centroid() else { return };
    let c = c.cast::<f32>();
    let distance = (3.0 * diameter).max(0.6) as f32;
    for _ in 0..2 {
        let Some(normals) = cloud.normals.as_mut() else {
            return;
        };
        let sum = normals.iter().fold(Vector3f::zeros(), |a, n| a + n);
        let Some(dir) = sum.try_normalize(1e-6) else {
            return;
        };
        let vp = c + dir * distance;
        for (p, n) in cloud.points.iter().zip(normals.iter_mut()) {
            if n.dot(&(vp - p)) < 0.0 {
                *n = -*n;
            }
        }
    }
}

fn orient_away_from_centroid(cloud: &mut PointCloud) {
    let Some(c) = cloud.centroid() else { return };
    let c = c.cast::<f32>();
    if let Some(normals) = cloud.normals.as_mut() {
        for (p, n) in cloud.points.iter().zip(normals.iter_mut()) {
            if n.dot(&(p - c)) < 0.0 {
                *n = -*n;
            }
        }
    }
}
