//! The angular resolution of a depth scan, measured from the scan itself.
//!
//! A depth camera samples the scene on a grid of rays, `1 / f` radians apart (`f` the focal
//! length in pixels), so at range `r` its pixels are `r / f` apart on a surface facing it: the
//! scan's *footprint*, the scale of its edge blur, mixed pixels and dropouts. On a plane patch
//! at range `r` seen at incidence `theta` the scan holds `f^2 cos(theta) / r^2` points per square
//! metre; a patch's area follows from the covariance of its points (a uniformly covered
//! rectangle of sides `a`, `b` has in-plane variances `a^2 / 12`, `b^2 / 12`), so each planar
//! patch gives one estimate of `f` (corrected for its angle off the camera's axis, taken as the
//! patches' mean direction), and their median is the scan's.
//!
//! Measured on the thesis's recordings: the D415 clouds 630-633 px, the Orbbec Astra cloud
//! 563 px (its calibrated depth focal length is about 570 px); synthetic 640 x 480 scans of a
//! 570 px camera with 2 mm of depth noise, 562-577 px.

use nalgebra::{Matrix3, Point3, Vector3};
use partloc_core::Point3f;
use std::collections::HashMap;

/// Side of the cubic cells the scan is cut into (metres): a few centimetres of surface, flat
/// on most parts and tables, a few hundred pixels at working range.
const CELL: f64 = 0.02;
/// Points sampled at most (a deterministic stride over the cloud).
const MAX_SAMPLES: usize = 60_000;
/// Fewest sampled points a cell needs to count.
const MIN_CELL_POINTS: usize = 30;

/// The scan's angular resolution, or `None` when fewer than 20 planar patches face the sensor
/// (a cloud that is not a depth scan, or one with too few points).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScanResolution {
    /// Focal length in pixels: rays `1 / focal_px` radians apart.
    pub focal_px: f64,
    /// Planar patches the estimate is the median of.
    pub patches: usize,
}

impl ScanResolution {
    /// The distance between neighbouring pixels on a surface facing the sensor at `range`
    /// metres (metres).
    pub fn footprint(&self, range: f64) -> f64 {
        range / self.focal_px
    }
}

#[derive(Default, Clone, Copy)]
struct Moments {
    n: usize,
    sum: Vector3<f64>,
    outer: Matrix3<f64>,
}

/// Estimates the angular resolution of a scan of `points` seen from `viewpoint` (points within
/// `max_range` of it; non-finite points skipped). Deterministic: the cells' estimates are
/// sorted before the median is taken.
pub fn scan_resolution(
    points: &[Point3f],
    viewpoint: &Point3<f64>,
    max_range: f64,
) -> Option<ScanResolution> {
    let stride = (points.len() / MAX_SAMPLES).max(1);
    let mut cells: HashMap<[i32; 3], Moments> = HashMap::new();
    let limit = (i32::MAX / 2) as f64;
    for p in points.iter().step_by(stride) {
        let q = p.coords.cast::<f64>();
        if !q.iter().all(|c| c.is_finite()) || (q - viewpoint.coords).norm() > max_range {
            continue;
        }
        let key = q.map(|c| (c / CELL).floor());
        if key.iter().any(|k| k.abs() > limit) {
            continue;
        }
        let key = [key.x as i32, key.y as i32, key.z as i32];
        // Moments about the cell's corner keep the covariance exact in f64.
        let corner = Vector3::new(key[0] as f64, key[1] as f64, key[2] as f64) * CELL;
        let local = q - corner;
        let m = cells.entry(key).or_default();
        m.n += 1;
        m.sum += local;
        m.outer += local * local.transpose();
    }
    // Per planar patch: its density (points per square metre), range, incidence cosine and
    // direction from the viewpoint.
    let mut patches: Vec<(f64, f64, f64, Vector3<f64>)> = cells
        .iter()
        .filter_map(|(key, m)| {
            if m.n < MIN_CELL_POINTS {
                return None;
            }
            let n = m.n as f64;
            let mean = m.sum / n;
            let cov = m.outer / n - mean * mean.transpose();
            let e = crate::eigen3::sym_eigen3(&cov);
            let [l0, l1, l2] = e.values;
            // Spread over the cell, not a sliver, and flat: not a fold or a corner (whose two
            // faces make the smallest variance a third of the middle one or more). The noise
            // across the surface adds to the smallest variance only, and is allowed up to a
            // fifth of the middle one (3 mm in a full cell), so noisy scans keep their patches.
            let quarter = CELL / 4.0;
            if l1 < quarter * quarter || l0 > 0.2 * l1 {
                return None;
            }
            let corner = Vector3::new(key[0] as f64, key[1] as f64, key[2] as f64) * CELL;
            let centre = corner + mean - viewpoint.coords;
            let range = centre.norm();
            let dir = centre / range;
            let cos = dir.dot(&e.vectors[0]).abs();
            // Grazing patches are sampled unevenly (and their area is poorly known).
            if cos < 0.3 || !range.is_finite() {
                return None;
            }
            let area = 12.0 * (l1 * l2).sqrt();
            Some((n * stride as f64 / area, range, cos, dir))
        })
        .collect();
    // A pinhole camera has f^2 / cos^3(alpha) pixels per steradian at angle alpha off its
    // axis; the axis is taken as the patches' mean direction (the image centre of a full scan).
    // Summed in key order, so that the result does not depend on the map's order.
    patches.sort_unstable_by(|a, b| {
        a.3.as_slice()
            .partial_cmp(b.3.as_slice())
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    let axis = patches
        .iter()
        .fold(Vector3::zeros(), |a, p| a + p.3)
        .try_normalize(1e-9)?;
    let mut focal: Vec<f64> = patches
        .iter()
        .map(|&(density, range, cos, dir)| {
            let cos_axis = dir.dot(&axis).max(0.1);
            (density * range * range * cos_axis.powi(3) / cos).sqrt()
        })
        .filter(|f| f.is_finite())
        .collect();
    if focal.len() < 20 {
        return None;
    }
    focal.sort_unstable_by(f64::total_cmp);
    Some(ScanResolution {
        focal_px: focal[focal.len() / 2],
        patches: focal.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pinhole camera of focal length `f` at the origin looking down +z at a plane tilted
    /// about x by `tilt`, through (0, 0, `z0`): one point per pixel of a 640 x 480 image.
    fn plane_scan(f: f64, z0: f64, tilt: f64) -> Vec<Point3f> {
        let n = Vector3::new(0.0, tilt.sin(), -tilt.cos());
        let mut pts = Vec::new();
        for v in 0..480 {
            for u in 0..640 {
                let ray = Vector3::new((u as f64 - 320.0) / f, (v as f64 - 240.0) / f, 1.0);
                // n . (t ray - (0,0,z0)) = 0
                let t = n.z * z0 / n.dot(&ray);
                if t > 0.0 {
                    let p = ray * t;
                    pts.push(Point3f::new(p.x as f32, p.y as f32, p.z as f32));
                }
            }
        }
        pts
    }

    /// Within 8 %: a tilted plane cuts the cubic cells into polygons other than rectangles, and
    /// its patches' mean direction leans to the far side of the optical axis (measured: +1.7 % on
    /// a plane facing the camera, +6.1 % on one tilted by 29 deg, +1.0 % by -17 deg).
    #[test]
    fn focal_length_of_a_plane_scan_is_recovered() {
        for (f, z0, tilt) in [(600.0, 0.6, 0.0), (570.0, 1.0, 0.5), (900.0, 0.8, -0.3)] {
            let r = scan_resolution(&plane_scan(f, z0, tilt), &Point3::origin(), 3.0).unwrap();
            let rel = r.focal_px / f - 1.0;
            assert!(
                rel.abs() < 0.08,
                "f {f}: {:.1} ({} patches)",
                r.focal_px,
                r.patches
            );
            assert!((r.footprint(1.0) - 1.0 / r.focal_px).abs() < 1e-12);
        }
    }

    /// Points in no surface order (a line) or too few give no estimate, and never panic.
    #[test]
    fn degenerate_clouds_give_none() {
        let line: Vec<Point3f> = (0..10_000)
            .map(|i| Point3f::new(i as f32 * 1e-4, 0.0, 1.0))
            .collect();
        assert!(scan_resolution(&line, &Point3::origin(), 3.0).is_none());
        assert!(scan_resolution(&[], &Point3::origin(), 3.0).is_none());
        let far = vec![
            Point3f::new(f32::MAX, 0.0, 1.0),
            Point3f::new(f32::NAN, 0.0, 0.0),
        ];
        assert!(scan_resolution(&far, &Point3::origin(), f64::INFINITY).is_none());
    }
}
