//! The scan's depth noise, measured on its own table.
//!
//! A depth camera's noise grows with the square of the range (`sigma(z) = a + b z^2`, see
//! [`partloc_core::sensor`]), and differs between sensors, units and days by a factor of two
//! or more: a D415 at 0.5 m scatters about 0.9 mm, an Astra at 1.2 m about 3 mm. The fit's
//! inlier distance and RMSE bound are set through the noise at the part (see
//! [`crate::LocateConfig::fit_at_noise`]).
//!
//! The noise is measured on the table: of the points within the plane's RANSAC threshold, the
//! second differences of the plane distances of neighbouring pixels (see [`measure_on_table`]),
//! divided by the cosine between the plane's normal and the viewing ray (the noise is along the
//! ray) and by the shape of the sensor profile's `sigma(z)` at their range; their spread (a
//! trimmed RMS, see [`trimmed_sigma`]) scales the profile. Without a table (a segmented object cloud, a scan with the
//! plane switched off) the profile is taken as it is and the report says so.

use nalgebra::{Point3, Vector3};
use partloc_core::Point3f;
use partloc_core::sensor::{DepthNoise, SensorKind};
use serde::Serialize;

/// At most this many table points enter the estimate (a deterministic stride over the scan).
const MAX_SAMPLES: usize = 20_000;
/// Fewer table points than this give no estimate (the profile is used).
const MIN_SAMPLES: usize = 200;
/// The viewing rays of neighbouring pixels are closer than this (radians): 1/f is 1.6 mrad for
/// a 616 px D415, 2.6 mrad for a 383 px D435 stream. An angle, not a distance: the noise moves
/// points along their rays, not across.
const MAX_PIXEL_ANGLE: f64 = 0.01;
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
/// `profile`. The profile as it is when fewer than [`MIN_SAMPLES`] table points qualify.
///
/// The noise is the pixel-to-pixel scatter, not the table's departure from a plane (a real
/// table sags, a sensor's depth bends over its field of view: a rigid fit absorbs both over a
/// part's extent): the second difference `r[i-1] - 2 r[i] + r[i+1]` of the plane distances of
/// three consecutive points of the scan (neighbouring pixels of one row, for a cloud in the
/// sensor's raster order; their rays within [`MAX_PIXEL_ANGLE`]) cancels any
/// linear trend, and has the variance `6 sigma^2` for independent noise. A cloud not in raster
/// order has too few such triples and gets the profile.
pub fn measure_on_table(
    points: &[Point3f],
    plane: (Vector3<f64>, f64),
    viewpoint: &Point3<f64>,
    band: f64,
    profile: SensorKind,
) -> ScanNoise {
    let shape = profile.depth_noise();
    let (n, d) = plane;
    let on_table = |p: &Point3f| {
        let p = p.coords.cast::<f64>();
        let r = n.dot(&p) + d;
        (r.abs() <= band).then_some((p, r))
    };
    let stride = (points.len() / (2 * MAX_SAMPLES)).max(1);
    let mut normalized = Vec::new();
    let mut ranges = Vec::new();
    let mut i = 1;
    while i + 1 < points.len() && normalized.len() < MAX_SAMPLES {
        let here = i;
        i += stride.max(1);
        let (Some((a, ra)), Some((b, rb)), Some((c, rc))) = (
            on_table(&points[here - 1]),
            on_table(&points[here]),
            on_table(&points[here + 1]),
        ) else {
            continue;
        };
        let v = viewpoint.coords;
        let apart = |p: &Vector3<f64>, q: &Vector3<f64>| {
            let (u, w) = (p - v, q - v);
            u.cross(&w).norm() / (u.norm() * w.norm()).max(f64::MIN_POSITIVE)
        };
        if apart(&a, &b) > MAX_PIXEL_ANGLE || apart(&b, &c) > MAX_PIXEL_ANGLE {
            continue;
        }
        let ray = b - viewpoint.coords;
        let range = ray.norm();
        if range <= 0.0 {
            continue;
        }
        let cosine = (n.dot(&ray) / range).abs();
        if cosine < MIN_COSINE {
            continue;
        }
        let second_difference = ra - 2.0 * rb + rc;
        normalized.push(second_difference / 6f64.sqrt() / cosine / shape.sigma(range));
        ranges.push(range);
    }
    if normalized.len() < MIN_SAMPLES {
        return ScanNoise::prior(profile);
    }
    let scale = trimmed_sigma(&mut normalized);
    if !scale.is_finite() || scale <= 0.0 {
        return ScanNoise::prior(profile);
    }
    ScanNoise {
        model: shape.scaled(scale),
        profile,
        scale,
        table_points: normalized.len(),
        table_range_m: Some(median(&mut ranges)),
    }
}

/// The standard deviation of zero-centred `values` from the smallest 90 % of their
/// magnitudes: the largest tenth (a part's foot in the table band, flying pixels) left out, and
/// the RMS of the rest divided by that of a Gaussian cut at its 90 % quantile (1.645 sigma:
/// `sqrt(1 - 2 x 1.645 phi(1.645) / 0.9)` = 0.7894). Not the median absolute value: on a depth
/// image quantized to millimetres most second differences of a flat table are exactly zero.
fn trimmed_sigma(values: &mut [f64]) -> f64 {
    const KEPT: f64 = 0.9;
    const RMS_OF_KEPT: f64 = 0.7894;
    values.sort_unstable_by(|a, b| a.abs().total_cmp(&b.abs()));
    let kept = ((values.len() as f64 * KEPT) as usize)
        .max(1)
        .min(values.len());
    let sum2: f64 = values[..kept].iter().map(|e| e * e).sum();
    (sum2 / kept as f64).sqrt() / RMS_OF_KEPT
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
    /// ray: `true_noise` is measured within 5 %, the wave left out.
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
                let e = normal(&mut rng) * truth.sigma(range);
                let p = viewpoint.coords + ray * ((range + e) / range);
                points.push(Point3f::new(p.x as f32, p.y as f32, p.z as f32));
            }
        }
        (points, viewpoint)
    }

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
                assert!((ratio - 1.0).abs() < 0.05, "{profile:?} x{factor}: {ratio}");
            }
        }
    }

    /// The same table in a random order has no neighbouring pixels: the profile, said so.
    #[test]
    fn a_cloud_out_of_raster_order_gets_the_profile() {
        use rand::seq::SliceRandom;
        let truth = SensorKind::D415.depth_noise().scaled(2.0);
        let (mut points, viewpoint) = raster_table(truth, 5);
        points.shuffle(&mut Pcg64::seed_from_u64(6));
        let m = measure_on_table(
            &points,
            (Vector3::z(), 0.0),
            &viewpoint,
            0.02,
            SensorKind::D415,
        );
        assert!(!m.measured(), "{}", m.source());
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

    fn normal(rng: &mut Pcg64) -> f64 {
        use rand::RngExt;
        let u1: f64 = 1.0 - rng.random::<f64>();
        let u2: f64 = rng.random::<f64>();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}
