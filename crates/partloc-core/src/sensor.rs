//! Depth sensors partloc knows by name, and their depth noise.
//!
//! The noise of an active stereo or structured-light camera grows with the square of the range
//! (`dz = z^2 / (f B) * d_disparity`): `sigma(z) = a + b z^2`. The profiles below are the
//! models `partloc synth --sensor NAME` renders with, and the shape of the noise that
//! `partloc locate` scales to what it measures on a scan's table.

use serde::{Deserialize, Serialize};

/// Depth noise `sigma(z) = a + b z^2` along the viewing ray (metres).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DepthNoise {
    /// Constant part `a` (m).
    pub sigma_a_m: f64,
    /// Quadratic part `b` (m per m^2).
    pub sigma_b_per_m: f64,
}

impl DepthNoise {
    /// Standard deviation of the depth at range `z` (m).
    pub fn sigma(&self, z: f64) -> f64 {
        self.sigma_a_m + self.sigma_b_per_m * z * z
    }

    /// The same shape, `factor` times the noise.
    pub fn scaled(&self, factor: f64) -> DepthNoise {
        DepthNoise {
            sigma_a_m: self.sigma_a_m * factor,
            sigma_b_per_m: self.sigma_b_per_m * factor,
        }
    }
}

/// A depth camera partloc has a built-in profile for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SensorKind {
    /// Intel RealSense D415 (active stereo, 55 mm baseline): `0.5 mm + 1.5 mm/m^2 z^2`.
    D415,
    /// Intel RealSense D435 (active stereo, 50 mm baseline, wider field of view):
    /// `0.5 mm + 2.5 mm/m^2 z^2`.
    D435,
    /// Orbbec Astra (structured light, 75 mm baseline): `0.6 mm + 1.8 mm/m^2 z^2`.
    Astra,
}

impl SensorKind {
    /// Every profile, in the order the command line lists them.
    pub const ALL: [SensorKind; 3] = [SensorKind::D415, SensorKind::D435, SensorKind::Astra];

    /// The profile's name on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            SensorKind::D415 => "d415",
            SensorKind::D435 => "d435",
            SensorKind::Astra => "astra",
        }
    }

    /// The profile named `name` (case-insensitive), if there is one.
    pub fn from_name(name: &str) -> Option<SensorKind> {
        SensorKind::ALL
            .into_iter()
            .find(|k| k.name().eq_ignore_ascii_case(name))
    }

    /// The profile's depth noise.
    pub fn depth_noise(self) -> DepthNoise {
        match self {
            SensorKind::D415 => DepthNoise {
                sigma_a_m: 0.5e-3,
                sigma_b_per_m: 1.5e-3,
            },
            SensorKind::D435 => DepthNoise {
                sigma_a_m: 0.5e-3,
                sigma_b_per_m: 2.5e-3,
            },
            SensorKind::Astra => DepthNoise {
                sigma_a_m: 0.6e-3,
                sigma_b_per_m: 1.8e-3,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for k in SensorKind::ALL {
            assert_eq!(SensorKind::from_name(k.name()), Some(k));
            assert_eq!(SensorKind::from_name(&k.name().to_uppercase()), Some(k));
        }
        assert_eq!(SensorKind::from_name("kinect"), None);
    }

    #[test]
    fn noise_grows_with_the_square_of_the_range() {
        let n = SensorKind::D415.depth_noise();
        assert!((n.sigma(0.0) - 0.5e-3).abs() < 1e-12);
        assert!((n.sigma(1.0) - 2.0e-3).abs() < 1e-12);
        let s = n.scaled(2.0);
        assert!((s.sigma(1.0) - 4.0e-3).abs() < 1e-12);
    }
}
