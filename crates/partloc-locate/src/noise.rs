//! The scan's depth noise, measured on its own table.
//!
//! A depth camera's noise grows with the square of the range (`sigma(z) = a + b z^2`, see
//! [`partloc_core::sensor`]), and differs between sensors, units and days by a factor of two
//! or more. Measured as below, the real D415 scans of the thesis scatter 0.47-0.62 mm at the
//! relay (0.47-0.64 m), its Astra scan 1.3 mm at 0.95 m; the D415 profile says 0.8-1.1 mm, the
//! Astra's 2.2 mm. The fit's
//! inlier distance and RMSE bound are set through the noise at the part (see
//! [`crate::LocateConfig::fit_at_noise`]).
//!
//! The noise is measured on the table: cut into patches of a small part's size, a plane fitted
//! to each, the residuals along the viewing ray over the shape of the sensor profile's
//! `sigma(z)` at the patch's range; the median over the patches scales the profile (see
//! [`measure_on_table`]). Without a table (a segmented object cloud, a scan with the plane
//! switched off) the profile is taken as it is and the report says so.

use nalgebra::{Point3, Vector3};
use partloc_core::Point3f;
use partloc_core::sensor::{DepthNoise, SensorKind};
use serde::Serialize;

/// At most about this many points of the scan are looked at (a deterministic stride).
const MAX_SAMPLES: usize = 20_000;
/// The side of a table patch (metres): about a small part's extent.
const PATCH_M: f64 = 0.03;
/// A patch with fewer points says nothing.
const MIN_PATCH_POINTS: f64 = 15.0;
/// Fewer patches than this give no estimate (the profile is used).
const MIN_PATCHES: usize = 8;
/// Rays more grazing than this cosine to the table's normal are left out: their along-ray
/// noise projects onto the plane's normal by a factor too small to divide by safely.
const MIN_COSINE: f64 = 0.3;

/// The scan's depth noise model and how it was obtained.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScanNoise {
    /// `sigma(z)` along the viewing ray (metres).
    pub model: DepthNoise,
    /// The sensor profile whose shape the model has.
    pub profile: SensorKind,
    /// The measured factor on the profile (1 when not measured).
    pub scale: f64,
    /// The table points the estimate rests on (0: the profile as it is).
    pub table_points: usize,
    /// Median range of the table points the estimate rests on (metres; `None` without one).
    pub table_range_m: Option<f64>,
}

impl ScanNoise {
    /// The profile as it is, unmeasured.
    pub fn prior(profile: SensorKind) -> ScanNoise {
        ScanNoise {
            model: profile.depth_noise(),
            profile,
            scale: 1.0,
            table_points: 0,
            table_range_m: None,
        }
    }

    /// The depth noise at range `z` (metres).
    pub fn sigma(&self, z: f64) -> f64 {
        self.model.sigma(z)
    }

    /// True when the model was measured on the scan.
    pub fn measured(&self) -> bool {
        self.table_points > 0
    }

    /// How the model was obtained, in words.
    pub fn source(&self) -> String {
        if self.measured() {
            format!(
                "measured on {} table points ({} profile x {:.2})",
                self.table_points,
                self.profile.name(),
                self.scale
            )
        } else {
            format!("{} profile (no table to measure on)", self.profile.name())
        }
    }
}

/// Measures the depth noise on the table `normal . p + offset = 0` (unit normal) among
/// `points`, seen from `viewpoint`: the points within `band` of the plane, in the shape of
/// `profile`. The profile as it is when fewer than 8 patches of the table
/// qualify.
///
/// The noise that matters for a fit is the scatter about the surface over a part's extent, not
/// the table's departure from one plane across the whole scan (a real table sags, a sensor's
/// depth bends over its field of view; a rigid fit absorbs both over a part): the table is cut
/// into square patches of 3 cm, a plane fitted to each (least squares), and the RMS of
/// the residuals along the viewing ray (divided by the cosine to the normal) over the shape of
/// `sigma(z)` at the patch's range is one patch's scale. The median over the patches is robust
/// to those that hold a part's foot or an edge.
pub fn measure_on_table(
    points: &[Point3f],
    plane: (Vector3<f64>, f64),
    viewpoint: &Point3<f64>,
    band: f64,
    profile: SensorKind,
) -> ScanNoise {
    let shape = profile.depth_noise();
    let (n, d) = plane;
    // Coordinates in the plane.
    let u = n
        .cross(&Vector3::x())
        .try_normalize(1e-9)
        .unwrap_or_else(|| n.cross(&Vector3::y()).normalize());
    let v = n.cross(&u);
    let stride = (points.len() / MAX_SAMPLES).max(1);
    let mut patches: std::collections::HashMap<(i64, i64), Patch> =
        std::collections::HashMap::new();
    for p in points.iter().step_by(stride) {
        let p = p.coords.cast::<f64>();
        let r = n.dot(&p) + d;
        if r.abs() > band {
            continue;
        }
        let ray = p - viewpoint.coords;
        let range = ray.norm();
        if range <= 0.0 {
            continue;
        }
        let cosine = (n.dot(&ray) / range).abs();
        if cosine < MIN_COSINE {
            continue;
        }
        // The point's place on the table is where its viewing ray meets the plane: the noise
        // moves the point along the ray, and a place that moved with it would correlate with
        // the residual and let the patch's plane absorb part of the noise.
        let at = viewpoint.coords + ray * ((range + r / cosine) / range);
        let (x, y) = (u.dot(&at), v.dot(&at));
        let key = ((x / PATCH_M).floor() as i64, (y / PATCH_M).floor() as i64);
        let (cx, cy) = (
            (key.0 as f64 + 0.5) * PATCH_M,
            (key.1 as f64 + 0.5) * PATCH_M,
        );
        patches
            .entry(key)
            .or_default()
            .add(x - cx, y - cy, r, range, cosine);
    }
    // Each patch's residual variance in units of the profile's, and its degrees of freedom.
    let mut variances = Vec::new();
    let mut freedoms = Vec::new();
    let mut ranges = Vec::new();
    let mut used = 0;
    for patch in patches.values() {
        if let Some((rms, range, cosine)) = patch.residual_rms()
            && cosine >= MIN_COSINE
        {
            variances.push((rms / cosine / shape.sigma(range)).powi(2));
            freedoms.push(patch.n - 3.0);
            ranges.push(range);
            used += patch.n as usize;
        }
    }
    if variances.len() < MIN_PATCHES {
        return ScanNoise::prior(profile);
    }
    // A patch's variance over sigma^2 is chi-square over its k degrees of freedom, whose median
    // is (1 - 2 / 9k)^3 of its mean (Wilson and Hilferty 1931): the median over the patches,
    // divided by that, estimates sigma^2.
    let k = median(&mut freedoms);
    let scale = (median(&mut variances) / (1.0 - 2.0 / (9.0 * k)).powi(3)).sqrt();
    if !scale.is_finite() || scale <= 0.0 {
        return ScanNoise::prior(profile);
    }
    ScanNoise {
        model: shape.scaled(scale),
        profile,
        scale,
        table_points: used,
        table_range_m: Some(median(&mut ranges)),
    }
}

/// Sums for the least-squares plane `r = a + b x + c y` of one patch.
#[derive(Debug, Default)]
struct Patch {
    n: f64,
    sx: f64,
    sy: f64,
    sxx: f64,
    sxy: f64,
    syy: f64,
    sr: f64,
    sxr: f64,
    syr: f64,
    srr: f64,
    range: f64,
    cosine: f64,
}

impl Patch {
    fn add(&mut self, x: f64, y: f64, r: f64, range: f64, cosine: f64) {
        self.n += 1.0;
        self.sx += x;
        self.sy += y;
        self.sxx += x * x;
        self.sxy += x * y;
        self.syy += y * y;
        self.sr += r;
        self.sxr += x * r;
        self.syr += y * r;
        self.srr += r * r;
        self.range += range;
        self.cosine += cosine;
    }

    /// The residuals' RMS about the patch's plane, its mean range and cosine; `None` for a
    /// patch with fewer than [`MIN_PATCH_POINTS`] points.
    fn residual_rms(&self) -> Option<(f64, f64, f64)> {
        if self.n < MIN_PATCH_POINTS {
            return None;
        }
        let a = nalgebra::Matrix3::new(
            self.n, self.sx, self.sy, self.sx, self.sxx, self.sxy, self.sy, self.sxy, self.syy,
        );
        let b = Vector3::new(self.sr, self.sxr, self.syr);
        let beta = a.lu().solve(&b)?;
        let ss = (self.srr - beta.dot(&b)).max(0.0);
        Some((
            (ss / (self.n - 3.0)).sqrt(),
            self.range / self.n,
            self.cosine / self.n,
        ))
    }
}

fn median(values: &mut [f64]) -> f64 {
    values.sort_unstable_by(f64::total_cmp);
    let n = values.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        values[n / 2]
    } else {
        0.5 * (values[n / 2 - 1] + values[n / 2])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_pcg::Pcg64;

    /// A table 0.8-1.0 m from a sensor looking down at it, scanned row by row (2 mm pixels),
    /// bent by a 3 mm wave (a sagging table, a sensor's warp) and with Gaussian noise along the
    /// ray of `truth`.
    fn raster_table(truth: DepthNoise, seed: u64) -> (Vec<Point3f>, Point3<f64>) {
        let mut rng = Pcg64::seed_from_u64(seed);
        let viewpoint = Point3::new(0.0, 0.0, 0.8);
        let mut points = Vec::new();
        for row in 0..250 {
            for col in 0..400 {
                let (x, y) = (-0.4 + col as f64 * 0.002, 0.1 + row as f64 * 0.002);
                let on_table = Vector3::new(x, y, 0.003 * (5.0 * x).sin());
                let ray = on_table - viewpoint.coords;
                let range = ray.norm();
                let e = partloc_synth::noise::standard_normal(&mut rng) * truth.sigma(range);
                let p = viewpoint.coords + ray * ((range + e) / range);
                points.push(Point3f::new(p.x as f32, p.y as f32, p.z as f32));
            }
        }
        (points, viewpoint)
    }

    /// The noise put in is measured within 3 %, the wave left out.
    #[test]
    fn measured_noise_matches_the_noise_put_in() {
        for (profile, factor, seed) in [
            (SensorKind::D415, 3.0, 2u64),
            (SensorKind::D415, 1.0, 1),
            (SensorKind::D415, 3.0, 2),
            (SensorKind::Astra, 1.0, 3),
            (SensorKind::Astra, 0.5, 4),
        ] {
            let truth = profile.depth_noise().scaled(factor);
            let (points, viewpoint) = raster_table(truth, seed);
            let m = measure_on_table(&points, (Vector3::z(), 0.0), &viewpoint, 0.02, profile);
            assert!(m.measured());
            for z in [0.8, 1.0] {
                let ratio = m.sigma(z) / truth.sigma(z);
                assert!((ratio - 1.0).abs() < 0.03, "{profile:?} x{factor}: {ratio}");
            }
        }
    }

    /// The same table in a random order (a cloud that is not a depth image's raster) is
    /// measured alike: the estimate needs no pixel neighbourhoods.
    #[test]
    fn a_cloud_out_of_raster_order_is_measured_alike() {
        use rand::seq::SliceRandom;
        let truth = SensorKind::D415.depth_noise().scaled(2.0);
        let (mut points, viewpoint) = raster_table(truth, 5);
        let plane = (Vector3::z(), 0.0);
        let ordered = measure_on_table(&points, plane, &viewpoint, 0.02, SensorKind::D415);
        points.shuffle(&mut Pcg64::seed_from_u64(6));
        let shuffled = measure_on_table(&points, plane, &viewpoint, 0.02, SensorKind::D415);
        assert!(shuffled.measured(), "{}", shuffled.source());
        assert!((shuffled.scale / ordered.scale - 1.0).abs() < 0.05);
        assert!(
            (shuffled.scale / 2.0 - 1.0).abs() < 0.05,
            "{}",
            shuffled.scale
        );
    }

    #[test]
    fn no_table_points_give_the_profile() {
        let points = vec![Point3f::new(0.0, 0.0, 0.5); 10];
        let m = measure_on_table(
            &points,
            (Vector3::z(), 0.0),
            &Point3::new(0.0, 0.0, 1.0),
            0.01,
            SensorKind::Astra,
        );
        assert!(!m.measured());
        assert_eq!(m.model, SensorKind::Astra.depth_noise());
        assert!(m.source().contains("astra profile"));
    }
}
