//! Scene preparation: clean-up, voxel grid, table removal, normals and descriptors.

use crate::model::{compute_features, estimate_normals};
use crate::pipeline::{Stopwatch, Timings};
use crate::{LocateConfig, LocateError};
use nalgebra::Point3;
use partloc_cloud::KdTree;
use partloc_core::{Point3f, PointCloud, Vector3f};
use rayon::prelude::*;

/// A scene ready for matching at one voxel size.
#[derive(Debug)]
pub struct Scene {
    /// Sensor position in the scene frame (detected, configured, or the origin).
    pub viewpoint: Point3<f64>,
    /// How the viewpoint was obtained.
    pub viewpoint_source: &'static str,
    /// Number of points read.
    pub input_points: usize,
    /// Number of repeated invalid points removed.
    pub invalid_points: usize,
    /// Cleaned full-resolution points.
    pub dense_points: Vec<Point3f>,
    /// Voxel size (metres).
    pub voxel: f64,
    /// Voxel-grid points (table included).
    pub points: Vec<Point3f>,
    /// Index over the voxel-grid points (table included), for scoring hypotheses.
    pub points_index: KdTree,
    /// Voxel-grid points off the table: the candidates for feature matching.
    pub object_points: Vec<Point3f>,
    /// Normals of the object points, towards the sensor.
    pub object_normals: Vec<Vector3f>,
    /// FPFH of the object points (empty unless `global.method = "fpfh"`).
    pub object_features: Vec<[f32; 33]>,
    /// Index over the object points.
    pub object_index: KdTree,
    /// Euclidean clusters of the object points (indices into `object_points`), gap 2 voxels.
    pub clusters: Vec<Vec<usize>>,
    /// Table plane `n . p + d = 0` with `n` towards the sensor, if one was found.
    pub plane: Option<(nalgebra::Vector3<f64>, f64)>,
    /// Points within this distance of the plane (metres) count as the table.
    pub plane_band: f64,
    /// Diameter (bounding-box diagonal) of the cleaned scene.
    pub diameter: f64,
    /// Which viewing rays carry scene data (see [`Scene::coverage`]), built on first use.
    coverage: std::sync::OnceLock<Option<crate::visibility::RayCoverage>>,
    /// Stage timings.
    pub timings: Timings,
}

/// The position shared by more than 1 % of the points, if any: invalid pixels that a recorder
/// wrote as one point. Checked on a deterministic sample, then counted exactly.
fn repeated_point(points: &[Point3f]) -> Option<(Point3f, usize)> {
    if points.len() < 100 {
        return None;
    }
    let step = (points.len() / 2000).max(1);
    let mut sample: Vec<[u32; 3]> = points
        .iter()
        .step_by(step)
        .map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()])
        .collect();
    sample.sort_unstable();
    let mut best: Option<([u32; 3], usize)> = None;
    let mut i = 0;
    while i < sample.len() {
        let mut j = i;
        while j < sample.len() && sample[j] == sample[i] {
            j += 1;
        }
        if best.is_none_or(|(_, c)| j - i > c) {
            best = Some((sample[i], j - i));
        }
        i = j;
    }
    let (bits, count) = best?;
    if count * 100 < sample.len() || count < 3 {
        return None;
    }
    let p = Point3f::new(
        f32::from_bits(bits[0]),
        f32::from_bits(bits[1]),
        f32::from_bits(bits[2]),
    );
    let exact = points.iter().filter(|q| **q == p).count();
    (exact * 100 >= points.len()).then_some((p, exact))
}

impl Scene {
    /// Which viewing rays carry any scene data (see [`crate::visibility::RayCoverage`]), at
    /// 2 mrad (about a pixel of a 640 px wide depth image with a 70 degree field of view;
    /// queries ask within half a voxel seen from the part, a few cells).
    /// Built from the dense points on first use (only CAD models ask).
    ///
    /// Built outside the cell, not in `get_or_init`: the build's parallel loops may, while they
    /// wait, run other queued work of the caller's parallel loop on this thread, and that work
    /// may ask for the coverage too (re-entering a `OnceLock`'s initializer from its own thread
    /// deadlocks). Two threads asking at once may both build it; the results are equal.
    pub fn coverage(&self) -> Option<&crate::visibility::RayCoverage> {
        if self.coverage.get().is_none() {
            let built =
                crate::visibility::RayCoverage::new(&self.dense_points, &self.viewpoint, 0.002);
            // Another thread's equal build may have landed first.
            let _ = self.coverage.set(built);
        }
        self.coverage.get().and_then(|c| c.as_ref())
    }

    /// Prepares a scene cloud (metres) for matching at voxel size `voxel`.
    pub fn prepare(
        cloud: &PointCloud,
        voxel: f64,
        config: &LocateConfig,
    ) -> Result<Scene, LocateError> {
        let mut timings = Timings::default();
        let mut sw = Stopwatch::start();
        let input_points = cloud.len();
        let sc = &config.scene;
        let mut viewpoint = Point3::origin();
        let mut viewpoint_source = "origin (camera frame assumed)";
        let mut invalid_points = 0;
        let mut invalid: Option<Point3f> = None;
        if sc.remove_repeated_point
            && let Some((p, n)) = repeated_point(&cloud.points)
        {
            invalid = Some(p);
            invalid_points = n;
            viewpoint = p.cast::<f64>();
            viewpoint_source = "repeated invalid point (camera origin)";
        }
        if let Some(v) = sc.viewpoint {
            viewpoint = Point3::new(v[0], v[1], v[2]);
            viewpoint_source = "configured";
        }
        let vp = viewpoint.cast::<f32>();
        let r2 = (sc.max_range * sc.max_range) as f32;
        let crop = sc.crop_min.zip(sc.crop_max).map(|(a, b)| {
            (
                Point3f::new(a[0] as f32, a[1] as f32, a[2] as f32),
                Point3f::new(b[0] as f32, b[1] as f32, b[2] as f32),
            )
        });
        let keep = |p: &Point3f| {
            p.x.is_finite()
                && p.y.is_finite()
                && p.z.is_finite()
                && Some(*p) != invalid
                && (*p - vp).norm_squared() <= r2
                && crop.is_none_or(|(lo, hi)| (0..3).all(|k| p[k] >= lo[k] && p[k] <= hi[k]))
        };
        // Fixed chunks filtered side by side, joined in order, with their bounds (minimum and
        // maximum do not depend on the order).
        let chunks: Vec<(Vec<Point3f>, [f32; 6])> = cloud
            .points
            .par_chunks(32 * 1024)
            .map(|chunk| {
                let mut out = Vec::with_capacity(chunk.len());
                let mut b = [f32::MAX, f32::MAX, f32::MAX, f32::MIN, f32::MIN, f32::MIN];
                for p in chunk.iter().filter(|p| keep(p)) {
                    for k in 0..3 {
                        b[k] = b[k].min(p[k]);
                        b[k + 3] = b[k + 3].max(p[k]);
                    }
                    out.push(*p);
                }
                (out, b)
            })
            .collect();
        let mut dense_points = Vec::with_capacity(chunks.iter().map(|c| c.0.len()).sum());
        let mut bounds = [f32::MAX, f32::MAX, f32::MAX, f32::MIN, f32::MIN, f32::MIN];
        for (pts, b) in &chunks {
            dense_points.extend_from_slice(pts);
            for k in 0..3 {
                bounds[k] = bounds[k].min(b[k]);
                bounds[k + 3] = bounds[k + 3].max(b[k + 3]);
            }
        }
        if dense_points.len() < 10 {
            return Err(LocateError::EmptyScene(format!(
                "{} of {} points left after removing invalid points, points beyond {} m and outside the crop box",
                dense_points.len(),
                input_points,
                sc.max_range
            )));
        }
        let diameter = (0..3)
            .map(|k| ((bounds[k + 3] - bounds[k]) as f64).powi(2))
            .sum::<f64>()
            .sqrt();
        timings.push("scene_filter", sw.lap());

        let dense = PointCloud::from_points(dense_points);
        let grid = partloc_cloud::filter::voxel_downsample(&dense, voxel)
            .map_err(|e| LocateError::Other(e.to_string()))?;
        timings.push("voxel_grid", sw.lap());

        // The table: the dominant plane; removed only for feature matching.
        let mut plane = None;
        let mut plane_band = 0.0;
        let mut object_points = None;
        if config.plane.enabled
            && let Some(fit) = partloc_cloud::plane::segment_plane(
                &grid,
                config.plane.distance_threshold,
                3,
                config.plane.iterations,
                config.seed,
            )
        {
            let mut n = fit.plane.normal;
            let mut d = fit.plane.d;
            if n.dot(&viewpoint.coords) + d < 0.0 {
                n = -n;
                d = -d;
            }
            // Keep the points on the sensor's side of the table and off it. The band removed is
            // three times the table's own scatter about the refined plane (at most the RANSAC
            // threshold): a noisy table needs the full threshold, a clean one keeps the top of
            // a thin part lying flat on it (a 6 mm plate vanishes in an 8 mm band).
            let mut sum2 = 0.0f64;
            for &i in &fit.inliers {
                let p = grid.points[i].coords.cast::<f64>();
                sum2 += (n.dot(&p) + d).powi(2);
            }
            let rms = (sum2 / fit.inliers.len().max(1) as f64).sqrt();
            let thr = (3.0 * rms).clamp(0.001, config.plane.distance_threshold);
            tracing::debug!(rms, band = thr, "table plane");
            plane_band = thr;
            object_points = Some(
                grid.points
                    .iter()
                    .filter(|p| n.dot(&p.coords.cast::<f64>()) + d > thr)
                    .copied()
                    .collect::<Vec<Point3f>>(),
            );
            plane = Some((n, d));
        }
        let points = grid.points;
        let points_index =
            KdTree::new_built(&points).map_err(|e| LocateError::Other(e.to_string()))?;
        let object_points = object_points.unwrap_or_else(|| points.clone());
        timings.push("plane", sw.lap());
        if object_points.len() < 10 {
            return Err(LocateError::EmptyScene(format!(
                "only {} points above the table",
                object_points.len()
            )));
        }
        let mut object_normals =
            estimate_normals(&object_points, voxel * config.features.normal_radius_factor);
        for (p, n) in object_points.iter().zip(object_normals.iter_mut()) {
            if n.dot(&(vp - p)) < 0.0 {
                *n = -*n;
            }
        }
        timings.push("scene_normals", sw.lap());
        let object_features = if config.global.method == crate::GlobalMethod::Fpfh {
            compute_features(
                &object_points,
                &object_normals,
                voxel * config.features.fpfh_radius_factor,
            )?
        } else {
            Vec::new()
        };
        let object_index =
            KdTree::new_built(&object_points).map_err(|e| LocateError::Other(e.to_string()))?;
        timings.push("scene_fpfh", sw.lap());
        let clusters = crate::cluster::euclidean_clusters(
            &object_points,
            &object_index,
            (2.0 * voxel) as f32,
            10,
        );
        timings.push("clusters", sw.lap());
        Ok(Scene {
            clusters,
            viewpoint,
            viewpoint_source,
            input_points,
            invalid_points,
            dense_points: dense.points,
            voxel,
            points,
            points_index,
            object_points,
            object_normals,
            object_features,
            object_index,
            plane,
            plane_band,
            diameter,
            coverage: std::sync::OnceLock::new(),
            timings,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn repeated_point_found_and_counted() {
        let mut pts: Vec<Point3f> = (0..1000)
            .map(|i| Point3f::new(i as f32 * 0.001, (i % 7) as f32, 0.5))
            .collect();
        let marker = Point3f::new(0.9, 0.02, 0.33);
        for i in (0..1000).step_by(10) {
            pts[i] = marker;
        }
        let (p, n) = repeated_point(&pts).unwrap();
        assert_eq!(p, marker);
        assert_eq!(n, 100);
    }

    #[test]
    fn no_repeated_point_in_distinct_cloud() {
        let pts: Vec<Point3f> = (0..1000)
            .map(|i| Point3f::new(i as f32 * 0.001, 0.0, 0.5))
            .collect();
        assert!(repeated_point(&pts).is_none());
    }
}
