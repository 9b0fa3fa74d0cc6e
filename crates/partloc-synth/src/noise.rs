//! Depth sensor model of an active stereo camera (Intel RealSense D415-like).
//!
//! Applied to a clean z-depth image, in this order:
//! 1. stereo shadow (computed by [`crate::render::stereo_shadow`]): invalid;
//! 2. Gaussian noise along z with `sigma(z) = a + b z^2` (stereo depth error grows with the
//!    square of the distance: `dz = z^2 / (f B) * d_disparity`);
//! 3. flying pixels: a fraction of the pixels at depth discontinuities take a depth between the
//!    near and the far side (the matcher's window straddles both surfaces);
//! 4. edge dropout: pixels in a one-pixel band around depth discontinuities are invalid with a
//!    probability (the matcher fails where its window sees two surfaces);
//! 5. random isolated dropout;
//! 6. the valid range `z_min..z_max`.
//!
//! Quantisation to the depth unit happens in [`quantize_depth`]. All parameters at zero give
//! the clean depth back.

use partloc_core::image::{DepthImage, Image};
use rand::RngExt;
use rand_pcg::Pcg64;

/// Parameters of the sensor model (metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseParams {
    /// Constant part `a` of the depth sigma (m).
    pub sigma_a_m: f64,
    /// Quadratic part `b` of the depth sigma (m per m^2).
    pub sigma_b_per_m: f64,
    /// Stereo baseline along +x of the camera for the shadow test (m); 0 = no shadows.
    pub baseline_m: f64,
    /// Probability that a pixel near a depth discontinuity is dropped.
    pub edge_dropout: f64,
    /// Fraction of discontinuity pixels that become flying pixels.
    pub flying_fraction: f64,
    /// Probability of isolated random dropout per pixel.
    pub random_dropout: f64,
    /// Nearest valid depth (m).
    pub z_min_m: f64,
    /// Farthest valid depth (m).
    pub z_max_m: f64,
}

impl NoiseParams {
    /// D415-like defaults: `sigma = 0.5 mm + 1.5 mm/m^2 z^2`, 55 mm baseline, edge dropout 0.5,
    /// 5 % flying pixels, 0.2 % random dropout, valid 0.16..2.5 m.
    pub fn d415() -> Self {
        let sigma = partloc_core::sensor::SensorKind::D415.depth_noise();
        NoiseParams {
            sigma_a_m: sigma.sigma_a_m,
            sigma_b_per_m: sigma.sigma_b_per_m,
            baseline_m: 0.055,
            edge_dropout: 0.5,
            flying_fraction: 0.05,
            random_dropout: 0.002,
            z_min_m: 0.16,
            z_max_m: 2.5,
        }
    }

    /// No sensor effects except the valid range.
    pub fn clean() -> Self {
        NoiseParams {
            sigma_a_m: 0.0,
            sigma_b_per_m: 0.0,
            baseline_m: 0.0,
            edge_dropout: 0.0,
            flying_fraction: 0.0,
            random_dropout: 0.0,
            ..Self::d415()
        }
    }

    /// Depth standard deviation at depth `z` (m).
    pub fn sigma(&self, z: f64) -> f64 {
        self.sigma_a_m + self.sigma_b_per_m * z * z
    }

    /// Checks that every value is finite, non-negative and probabilities are at most 1.
    pub fn validate(&self) -> Result<(), String> {
        let fields = [
            ("sigma_a_m", self.sigma_a_m),
            ("sigma_b_per_m", self.sigma_b_per_m),
            ("baseline_m", self.baseline_m),
            ("edge_dropout", self.edge_dropout),
            ("flying_fraction", self.flying_fraction),
            ("random_dropout", self.random_dropout),
            ("z_min_m", self.z_min_m),
            ("z_max_m", self.z_max_m),
        ];
        for (name, v) in fields {
            if !v.is_finite() || v < 0.0 {
                return Err(format!(
                    "noise parameter {name} = {v} must be finite and >= 0"
                ));
            }
        }
        for (name, v) in &fields[3..6] {
            if *v > 1.0 {
                return Err(format!("noise probability {name} = {v} must be <= 1"));
            }
        }
        if self.z_max_m <= self.z_min_m {
            return Err(format!(
                "z_max_m {} must exceed z_min_m {}",
                self.z_max_m, self.z_min_m
            ));
        }
        Ok(())
    }
}

impl Default for NoiseParams {
    fn default() -> Self {
        Self::d415()
    }
}

/// A standard normal sample (Box–Muller transform).
pub fn standard_normal(rng: &mut Pcg64) -> f64 {
    // u1 in (0, 1] so that ln(u1) is finite.
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Depth jump between neighbours that counts as a discontinuity at depth `z` (m): well above
/// the noise (sigma is about 1 mm at 0.6 m) and above the depth change across one pixel of a
/// surface inclined up to about 75 deg.
fn discontinuity_threshold(z: f64) -> f64 {
    0.008 + 0.015 * z
}

/// Applies the sensor model to a clean depth image (m, 0 = none). `shadow` marks the stereo
/// shadow (invalid). Returns the noisy depth in metres (0 = invalid).
pub fn apply_depth_noise(
    clean: &Image<f32>,
    shadow: Option<&Image<bool>>,
    params: &NoiseParams,
    rng: &mut Pcg64,
) -> Image<f32> {
    let (w, h) = (clean.width, clean.height);
    let mut z: Vec<f64> = clean.data.iter().map(|&d| d.max(0.0) as f64).collect();
    if let Some(s) = shadow {
        for (d, &sh) in z.iter_mut().zip(&s.data) {
            if sh {
                *d = 0.0;
            }
        }
    }
    let observed = z.clone();
    // Discontinuities on the (shadowed) clean depth, with the nearest and farthest valid
    // neighbour depth at each.
    let mut edge = vec![false; w * h];
    let mut near_far = vec![(0.0f64, 0.0f64); w * h];
    for y in 0..h {
        for x in 0..w {
            let d = observed[y * w + x];
            if d <= 0.0 {
                continue;
            }
            let (mut lo, mut hi) = (d, d);
            let mut is_edge = false;
            for dy in -1i64..=1 {
                for dx in -1i64..=1 {
                    if dx == 0 && dy == 0 {
                        continue;
                    }
                    let (xx, yy) = (x as i64 + dx, y as i64 + dy);
                    if xx < 0 || yy < 0 || xx >= w as i64 || yy >= h as i64 {
                        continue;
                    }
                    let n = observed[yy as usize * w + xx as usize];
                    if n <= 0.0 {
                        is_edge = true;
                        continue;
                    }
                    if (n - d).abs() > discontinuity_threshold(d) {
                        is_edge = true;
                    }
                    lo = lo.min(n);
                    hi = hi.max(n);
                }
            }
            edge[y * w + x] = is_edge;
            near_far[y * w + x] = (lo, hi);
        }
    }
    // Gaussian noise along z.
    if params.sigma_a_m > 0.0 || params.sigma_b_per_m > 0.0 {
        for d in z.iter_mut() {
            if *d > 0.0 {
                *d += params.sigma(*d) * standard_normal(rng);
            }
        }
    }
    let mut flying = vec![false; w * h];
    if params.flying_fraction > 0.0 {
        for i in 0..w * h {
            let (lo, hi) = near_far[i];
            if edge[i]
                && hi - lo > discontinuity_threshold(lo)
                && rng.random::<f64>() < params.flying_fraction
            {
                let a: f64 = rng.random_range(0.15..0.85);
                z[i] = lo + a * (hi - lo);
                flying[i] = true;
            }
        }
    }
    if params.edge_dropout > 0.0 {
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                if z[i] <= 0.0 || flying[i] {
                    continue;
                }
                let near_edge = edge[i]
                    || (x > 0 && edge[i - 1])
                    || (x + 1 < w && edge[i + 1])
                    || (y > 0 && edge[i - w])
                    || (y + 1 < h && edge[i + w]);
                if near_edge && rng.random::<f64>() < params.edge_dropout {
                    z[i] = 0.0;
                }
            }
        }
    }
    if params.random_dropout > 0.0 {
        for d in z.iter_mut() {
            if *d > 0.0 && rng.random::<f64>() < params.random_dropout {
                *d = 0.0;
            }
        }
    }
    let data = z
        .iter()
        .zip(&observed)
        .map(|(&d, &o)| {
            if o <= 0.0 || d < params.z_min_m || d > params.z_max_m {
                0.0
            } else {
                d as f32
            }
        })
        .collect();
    Image {
        width: w,
        height: h,
        data,
    }
}

/// Converts depth in metres to 16-bit units of `depth_scale_mm` millimetres (rounded; 0 stays
/// invalid; values beyond the range saturate at 65535).
pub fn quantize_depth(depth_m: &Image<f32>, depth_scale_mm: f64) -> DepthImage {
    let data = depth_m
        .data
        .iter()
        .map(|&d| {
            if d > 0.0 && depth_scale_mm > 0.0 {
                (d as f64 * 1000.0 / depth_scale_mm)
                    .round()
                    .clamp(1.0, 65535.0) as u16
            } else {
                0
            }
        })
        .collect();
    Image {
        width: depth_m.width,
        height: depth_m.height,
        data,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn plane(w: usize, h: usize, z: f32) -> Image<f32> {
        Image {
            width: w,
            height: h,
            data: vec![z; w * h],
        }
    }

    #[test]
    fn clean_params_return_the_input() {
        let mut d = plane(20, 10, 0.6);
        d.data[5] = 0.0;
        d.data[50] = 1.2;
        let mut rng = Pcg64::seed_from_u64(1);
        let out = apply_depth_noise(&d, None, &NoiseParams::clean(), &mut rng);
        assert_eq!(out, d);
    }

    #[test]
    fn normal_samples_have_unit_variance() {
        let mut rng = Pcg64::seed_from_u64(7);
        let n = 200_000;
        let s: Vec<f64> = (0..n).map(|_| standard_normal(&mut rng)).collect();
        let mean = s.iter().sum::<f64>() / n as f64;
        let var = s.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
        // Standard errors: mean 1/sqrt(n) = 0.0022, variance sqrt(2/n) = 0.0032.
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((var - 1.0).abs() < 0.015, "{var}");
    }

    #[test]
    fn edges_get_dropped_or_flying_and_range_applies() {
        // Left half at 0.5 m, right half at 1.0 m: a vertical discontinuity.
        let (w, h) = (40, 30);
        let mut d = plane(w, h, 1.0);
        for y in 0..h {
            for x in 0..w / 2 {
                d.set(x, y, 0.5);
            }
        }
        let p = NoiseParams {
            edge_dropout: 1.0,
            flying_fraction: 0.0,
            ..NoiseParams::clean()
        };
        let mut rng = Pcg64::seed_from_u64(3);
        let out = apply_depth_noise(&d, None, &p, &mut rng);
        for y in 0..h {
            // Edge pixels are x = 19 and 20; the band adds 18 and 21.
            for x in 18..=21 {
                assert_eq!(out.get(x, y), 0.0);
            }
            assert_eq!(out.get(17, y), 0.5);
            assert_eq!(out.get(22, y), 1.0);
        }
        let p = NoiseParams {
            flying_fraction: 1.0,
            ..NoiseParams::clean()
        };
        let out = apply_depth_noise(&d, None, &p, &mut rng);
        let v = out.get(19, 10);
        assert!(v > 0.5 && v < 1.0, "{v}");
        let p = NoiseParams {
            z_max_m: 0.8,
            ..NoiseParams::clean()
        };
        let out = apply_depth_noise(&d, None, &p, &mut rng);
        assert_eq!(out.get(30, 10), 0.0);
        assert_eq!(out.get(5, 10), 0.5);
    }

    #[test]
    fn quantization_rounds_to_the_unit() {
        let d = Image {
            width: 3,
            height: 1,
            data: vec![0.0, 0.60004, 0.60006],
        };
        let q = quantize_depth(&d, 0.1);
        assert_eq!(q.data, vec![0, 6000, 6001]);
    }
}
