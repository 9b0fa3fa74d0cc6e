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
    /// False when no source gave the sensor's position and the origin cannot be it (see
    /// [`view_spread_deg`]): visibility and free-space evidence are then meaningless, and
    /// [`crate::locate`] reports every part as not found.
    pub viewpoint_known: bool,
    /// Why the viewpoint is doubtful, when it is (logged once as a warning).
    pub viewpoint_warning: Option<String>,
    /// The scan's angular resolution (see [`Scene::resolution`]), measured on first use.
    resolution: std::sync::OnceLock<Option<partloc_cloud::ScanResolution>>,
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
    /// The scan's depth noise, measured on the table (see [`crate::noise`]).
    pub noise: crate::ScanNoise,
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

/// The coarsest footprint (pixel spacing on a surface facing the sensor, [`partloc_cloud::ScanResolution::footprint`])
/// at which the decision's limits were validated: 1.25 mm, a 616 px camera at 0.77 m, the
/// farthest part of the synthetic benchmark sets (0.43-0.75 m; the thesis's D415 clouds show the
/// relay at 0.75-1.06 mm). Within it every limit applies as configured.
pub const VALIDATED_FOOTPRINT_M: f64 = 0.00125;

/// The most a scan's coarseness scales the limits (a footprint of 5 mm: a 600 px camera at
/// 3 m).
pub const MAX_COARSENESS: f64 = 4.0;

/// The narrowest width, in voxels, of a plane that is taken for the table: 30, more than a part
/// whose voxel is derived from its size (`features.voxel_size = "auto"`: diameter / 28). A
/// smaller dominant plane is a face of the part itself, as in an already segmented object cloud
/// (the thesis's `scene_N_object.pcd`: the relay's 64 mm side face, 16 voxels wide), and is
/// kept; a table seen by a depth camera spans hundreds of voxels.
pub const TABLE_MIN_WIDTH_VOXELS: f64 = 30.0;

/// Whether the inliers of `fit` span at least `width` metres across their narrower in-plane
/// direction (a uniformly covered strip of width `w` has variance `w^2 / 12` across it).
fn plane_is_wider_than(points: &[Point3f], fit: &partloc_cloud::PlaneFit, width: f64) -> bool {
    let n = fit.plane.normal;
    let u = if n.x.abs() < 0.9 {
        nalgebra::Vector3::x()
    } else {
        nalgebra::Vector3::y()
    };
    let a = n.cross(&u).normalize();
    let b = n.cross(&a);
    let count = fit.inliers.len() as f64;
    if count < 3.0 {
        return false;
    }
    let (mut sa, mut sb, mut saa, mut sbb, mut sab) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for &i in &fit.inliers {
        let p = points[i].coords.cast::<f64>();
        let (x, y) = (a.dot(&p), b.dot(&p));
        sa += x;
        sb += y;
        saa += x * x;
        sbb += y * y;
        sab += x * y;
    }
    let (ma, mb) = (sa / count, sb / count);
    let (caa, cbb, cab) = (
        saa / count - ma * ma,
        sbb / count - mb * mb,
        sab / count - ma * mb,
    );
    // The smaller eigenvalue of the 2 x 2 covariance.
    let half_trace = 0.5 * (caa + cbb);
    let disc = (0.25 * (caa - cbb).powi(2) + cab * cab).sqrt();
    let narrow = (half_trace - disc).max(0.0);
    (12.0 * narrow).sqrt() >= width
}

/// The widest angle from the viewpoint at which a depth sensor records points, half its
/// field of view: 75 deg (the widest common depth cameras, such as the Azure Kinect's wide mode
/// at 120 deg across, see within 60-65 deg of their axis). A cloud whose points spread further
/// around a viewpoint was not seen from it.
pub const MAX_VIEW_HALF_ANGLE_DEG: f64 = 75.0;

/// How far around `viewpoint` the finite `points` spread: the angle from their mean direction
/// within which 98 % of them lie (a deterministic sample of at most about 20 000 points), in
/// degrees. A cloud seen by a depth camera from `viewpoint` spreads by at most half its field
/// of view (the thesis's D415 and Astra clouds in their camera frames: 28-31 deg); the same
/// clouds in the robot's base frame, seen from its origin, 106-127 deg. `None` without points
/// away from the viewpoint.
pub fn view_spread_deg(points: &[Point3f], viewpoint: &Point3<f64>) -> Option<f64> {
    let step = (points.len() / 20_000).max(1);
    let vp = viewpoint.coords;
    let dirs: Vec<nalgebra::Vector3<f64>> = points
        .iter()
        .step_by(step)
        .filter(|p| p.x.is_finite() && p.y.is_finite() && p.z.is_finite())
        .filter_map(|p| (p.coords.cast::<f64>() - vp).try_normalize(1e-9))
        .collect();
    let mean = dirs
        .iter()
        .fold(nalgebra::Vector3::zeros(), |a, d| a + d)
        .try_normalize(1e-9)?;
    Some(spread_about(&dirs, &mean))
}

/// Like [`view_spread_deg`], about a given viewing `axis` (a camera's optical axis in the
/// cloud's frame) instead of the points' mean direction: points behind the camera spread over
/// 90 deg. `None` without points away from the viewpoint or with a zero axis.
pub fn view_spread_about_deg(
    points: &[Point3f],
    viewpoint: &Point3<f64>,
    axis: &nalgebra::Vector3<f64>,
) -> Option<f64> {
    let axis = axis.try_normalize(1e-12)?;
    let step = (points.len() / 20_000).max(1);
    let dirs: Vec<nalgebra::Vector3<f64>> = points
        .iter()
        .step_by(step)
        .filter(|p| p.x.is_finite() && p.y.is_finite() && p.z.is_finite())
        .filter_map(|p| (p.coords.cast::<f64>() - viewpoint.coords).try_normalize(1e-9))
        .collect();
    (!dirs.is_empty()).then(|| spread_about(&dirs, &axis))
}

/// The angle from `axis` (unit) within which 98 % of the unit `dirs` (not empty) lie, degrees.
fn spread_about(dirs: &[nalgebra::Vector3<f64>], axis: &nalgebra::Vector3<f64>) -> f64 {
    let mut angles: Vec<f64> = dirs
        .iter()
        .map(|d| d.dot(axis).clamp(-1.0, 1.0).acos().to_degrees())
        .collect();
    let k = ((angles.len() as f64 * 0.98) as usize).min(angles.len() - 1);
    angles.select_nth_unstable_by(k, f64::total_cmp);
    angles[k]
}

/// Where the sensor was when it recorded a cloud, and how that is known.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorViewpoint {
    /// The sensor's position in the cloud's frame (metres).
    pub position: Point3<f64>,
    /// Where it came from.
    pub source: &'static str,
    /// False when no source gave it and the origin cannot be it.
    pub known: bool,
    /// Why it is doubtful or unknown, when it is.
    pub warning: Option<String>,
    /// The repeated invalid point (a recorder's stand-in for missing pixels) and its count.
    pub invalid: Option<(Point3f, usize)>,
}

impl SensorViewpoint {
    /// The sensor's position, from the most explicit source: the configuration (or
    /// `--viewpoint`), the file's own record (PCD VIEWPOINT, a depth image's camera frame),
    /// the invalid pixels a recorder wrote at the camera origin, and last the origin when the
    /// points lie in view of it (a cloud in the camera frame, [`view_spread_deg`]).
    pub fn of(cloud: &PointCloud, sc: &crate::SceneConfig) -> SensorViewpoint {
        let invalid = if sc.remove_repeated_point {
            repeated_point(&cloud.points)
        } else {
            None
        };
        let (position, source) = if let Some(v) = sc.viewpoint {
            (Point3::new(v[0], v[1], v[2]), "configured")
        } else if let Some(o) = cloud.sensor_origin {
            (o, "recorded in the file (sensor origin)")
        } else if let Some((p, _)) = invalid {
            (p.cast::<f64>(), "repeated invalid point (camera origin)")
        } else {
            (Point3::origin(), "origin (camera frame)")
        };
        let mut v = SensorViewpoint {
            position,
            source,
            known: true,
            warning: None,
            invalid,
        };
        let spread = v.spread_deg(cloud, &position);
        let in_view = spread.is_some_and(|s| s <= MAX_VIEW_HALF_ANGLE_DEG);
        let assumed = source == "origin (camera frame)";
        v.known = in_view || !assumed;
        v.warning = (!in_view).then(|| {
            let spread = spread.map_or("all".to_string(), |s| format!("{s:.0} deg"));
            if assumed {
                format!(
                    "the sensor position is unknown: the cloud records none (no PCD VIEWPOINT, no \
                     repeated invalid point) and it is not in a camera frame (its points spread \
                     {spread} around the origin; a depth camera sees within \
                     {MAX_VIEW_HALF_ANGLE_DEG} deg of its axis). Visibility cannot be judged, so \
                     no pose is reported: give the sensor position (--viewpoint X,Y,Z in the \
                     cloud's frame, or --camera-pose for a cloud in the robot's base frame)"
                )
            } else {
                format!(
                    "the sensor position {:.3?} ({source}) is doubtful: the points spread \
                     {spread} around it (a depth camera sees within {MAX_VIEW_HALF_ANGLE_DEG} \
                     deg of its axis)",
                    position.coords.as_slice()
                )
            }
        });
        v
    }

    /// [`view_spread_deg`] of the cloud's points around `position`, the repeated invalid point
    /// left out.
    /// A deterministic sample of about 8000 points: the 98th percentile of their angles is
    /// within a fraction of a degree of the whole cloud's.
    pub fn spread_deg(&self, cloud: &PointCloud, position: &Point3<f64>) -> Option<f64> {
        view_spread_deg(&self.sample(cloud), position)
    }

    /// [`view_spread_about_deg`] of the cloud's points seen from `position` along `axis`, the
    /// repeated invalid point left out (the same sample as [`SensorViewpoint::spread_deg`]).
    pub fn spread_about_deg(
        &self,
        cloud: &PointCloud,
        position: &Point3<f64>,
        axis: &nalgebra::Vector3<f64>,
    ) -> Option<f64> {
        view_spread_about_deg(&self.sample(cloud), position, axis)
    }

    fn sample(&self, cloud: &PointCloud) -> Vec<Point3f> {
        cloud
            .points
            .iter()
            .step_by((cloud.points.len() / 8_000).max(1))
            .filter(|q| self.invalid.is_none_or(|(p, _)| **q != p))
            .copied()
            .collect()
    }
}

impl Scene {
    /// How much coarser the scan is at `range` metres from the sensor than the validated
    /// footprint: its footprint there over [`VALIDATED_FOOTPRINT_M`], at least 1 and at most
    /// [`MAX_COARSENESS`]; 1 when its resolution could not be measured.
    pub fn coarseness(&self, range: f64) -> f64 {
        self.resolution().map_or(1.0, |r| {
            (r.footprint(range) / VALIDATED_FOOTPRINT_M).clamp(1.0, MAX_COARSENESS)
        })
    }

    /// The scan's angular resolution, measured from its planar patches
    /// ([`partloc_cloud::scan_resolution`], 3 ms on a full D415 scan, so measured only when a
    /// test or the report asks); `None` when the scan has too few.
    pub fn resolution(&self) -> Option<partloc_cloud::ScanResolution> {
        *self.resolution.get_or_init(|| {
            partloc_cloud::scan_resolution(&self.dense_points, &self.viewpoint, f64::INFINITY)
        })
    }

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
        let sensor = SensorViewpoint::of(cloud, sc);
        if let Some(w) = &sensor.warning {
            tracing::warn!("{w}");
        }
        let SensorViewpoint {
            position: viewpoint,
            source: viewpoint_source,
            known: viewpoint_known,
            warning: viewpoint_warning,
            invalid,
        } = sensor;
        let (invalid, invalid_points) = match invalid {
            Some((p, n)) => (Some(p), n),
            None => (None, 0),
        };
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
            && plane_is_wider_than(&grid.points, &fit, TABLE_MIN_WIDTH_VOXELS * voxel)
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
        timings.push("plane", sw.lap());
        let noise = match plane {
            Some(plane) => crate::noise::measure_on_table(
                &dense.points,
                plane,
                &viewpoint,
                config.plane.distance_threshold,
                sc.sensor.profile(),
            ),
            None => crate::ScanNoise::prior(sc.sensor.profile()),
        };
        tracing::debug!(source = noise.source(), "scan noise");
        timings.push("scan_noise", sw.lap());
        let points = grid.points;
        let points_index =
            KdTree::new_built(&points).map_err(|e| LocateError::Other(e.to_string()))?;
        let object_points = object_points.unwrap_or_else(|| points.clone());
        timings.push("scene_index", sw.lap());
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
            viewpoint_known,
            viewpoint_warning,
            resolution: std::sync::OnceLock::new(),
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
            noise,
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

    /// Points inside a 30 deg cone around a viewpoint spread 30 deg (within the sampling) from
    /// it; seen from a point among them, all around.
    #[test]
    fn view_spread_is_the_cone_of_the_points() {
        let mut pts = Vec::new();
        for i in 0..=40 {
            for j in 0..=40 {
                let (a, b) = ((i as f32 - 20.0) / 20.0, (j as f32 - 20.0) / 20.0);
                if a * a + b * b <= 1.0 {
                    let t = 30f32.to_radians().tan();
                    pts.push(Point3f::new(a * t, b * t, 1.0) * (0.5 + 0.01 * j as f32));
                }
            }
        }
        let from_apex = view_spread_deg(&pts, &Point3::origin()).unwrap();
        assert!((27.0..=30.5).contains(&from_apex), "{from_apex}");
        let inside = view_spread_deg(&pts, &Point3::new(0.0, 0.0, 0.6)).unwrap();
        assert!(inside > MAX_VIEW_HALF_ANGLE_DEG, "{inside}");
        assert!(view_spread_deg(&[], &Point3::origin()).is_none());
    }

    /// The sources in order: configured, recorded in the file, the repeated invalid point, the
    /// origin when the points lie in view of it; otherwise unknown, with a warning.
    #[test]
    fn sensor_viewpoint_takes_the_most_explicit_source() {
        let sc = crate::SceneConfig::default();
        // A 40 x 40 cm table patch 0.6 m below the origin, seen from above.
        let mut pts: Vec<Point3f> = (0..4000)
            .map(|i| {
                Point3f::new(
                    (i % 63) as f32 * 0.006 - 0.2,
                    (i / 63) as f32 * 0.006 - 0.2,
                    -0.6,
                )
            })
            .collect();
        let cloud = PointCloud::from_points(pts.clone());
        let v = SensorViewpoint::of(&cloud, &sc);
        assert_eq!(
            (v.source, v.known, v.warning.is_none()),
            ("origin (camera frame)", true, true)
        );
        // Moved up around the origin (the origin in its plane): the origin cannot see it.
        for p in &mut pts {
            *p += Vector3f::new(0.0, 0.0, 0.6);
        }
        let mut cloud = PointCloud::from_points(pts.clone());
        let v = SensorViewpoint::of(&cloud, &sc);
        assert!(
            !v.known && v.warning.as_ref().unwrap().contains("--viewpoint"),
            "{v:?}"
        );
        // The recorder's marker at the camera, 0.6 m above the patch's centre.
        let camera = Point3f::new(0.0, 0.0, 0.6);
        let mut marked = pts.clone();
        marked.extend(std::iter::repeat_n(camera, 200));
        let v = SensorViewpoint::of(&PointCloud::from_points(marked), &sc);
        assert_eq!(v.source, "repeated invalid point (camera origin)");
        assert!(v.known && v.warning.is_none(), "{v:?}");
        assert_eq!(v.invalid.map(|(_, n)| n), Some(200));
        cloud.sensor_origin = Some(camera.cast::<f64>());
        let v = SensorViewpoint::of(&cloud, &sc);
        assert_eq!(
            (v.source, v.position),
            ("recorded in the file (sensor origin)", camera.cast())
        );
        assert!(v.known && v.warning.is_none());
        let mut configured = sc.clone();
        configured.viewpoint = Some([0.0, 0.0, 0.0]);
        let v = SensorViewpoint::of(&cloud, &configured);
        assert_eq!(v.source, "configured");
        assert!(
            v.known && v.warning.is_some(),
            "a doubtful configured position is said"
        );
    }

    /// A table much wider than the part is a table; a part's own face, the dominant plane of a
    /// segmented object cloud, is not.
    #[test]
    fn only_a_plane_wider_than_the_part_is_the_table() {
        let grid = |w: usize, h: usize| -> Vec<Point3f> {
            (0..w * h)
                .map(|i| Point3f::new((i % w) as f32 * 0.004, (i / w) as f32 * 0.004, 0.0))
                .collect()
        };
        for (w, h, table) in [(150, 100, true), (23, 16, false), (150, 16, false)] {
            let pts = grid(w, h);
            let fit = partloc_cloud::PlaneFit {
                plane: partloc_cloud::Plane {
                    normal: nalgebra::Vector3::z(),
                    d: 0.0,
                },
                inliers: (0..pts.len()).collect(),
            };
            let wide = plane_is_wider_than(&pts, &fit, TABLE_MIN_WIDTH_VOXELS * 0.004);
            assert_eq!(wide, table, "{w} x {h} voxels");
        }
    }

    #[test]
    fn no_repeated_point_in_distinct_cloud() {
        let pts: Vec<Point3f> = (0..1000)
            .map(|i| Point3f::new(i as f32 * 0.001, 0.0, 0.5))
            .collect();
        assert!(repeated_point(&pts).is_none());
    }
}
