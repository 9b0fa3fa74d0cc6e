//! The thesis method: chain every pose through a known mounting and average.
//!
//! With the target mounting known from the design (eye-to-hand: `tcp_from_target`), every image
//! gives one estimate `base_from_camera_i = base_from_tcp_i * tcp_from_target *
//! target_from_camera_i`; the estimates are averaged (translation mean, chordal rotation mean)
//! and their spread is the repeatability the thesis reports (Tables 6.3-6.6).

use crate::geometry::pose_mean;
use nalgebra::Vector3;
use partloc_core::Isometry3;
use serde::Serialize;

/// Mean and spread of a set of pose estimates.
#[derive(Debug, Clone, Serialize)]
pub struct PoseStatistics {
    /// Number of samples.
    pub count: usize,
    /// Mean pose (translation mean, chordal rotation mean).
    #[serde(skip)]
    pub mean: Isometry3,
    /// Mean position, metres.
    pub mean_position_m: [f64; 3],
    /// Sample standard deviation (divisor `n - 1`) of the position per axis, metres.
    pub position_sd_m: [f64; 3],
    /// Population standard deviation (divisor `n`) of the position per axis, metres.
    pub position_sd_population_m: [f64; 3],
    /// RMS rotation angle of the samples from the mean rotation, degrees.
    pub rotation_rms_deg: f64,
    /// Largest rotation angle of a sample from the mean rotation, degrees.
    pub rotation_max_deg: f64,
}

/// Mean and standard deviation of poses (the thesis' repeatability statistics).
pub fn pose_statistics(poses: &[Isometry3]) -> PoseStatistics {
    let n = poses.len();
    let mean = pose_mean(poses);
    let m = mean.translation.vector;
    let mut ss = Vector3::zeros();
    let mut rot_ss = 0.0;
    let mut rot_max: f64 = 0.0;
    for p in poses {
        let d = p.translation.vector - m;
        ss += d.component_mul(&d);
        let a = p.rotation.angle_to(&mean.rotation).to_degrees();
        rot_ss += a * a;
        rot_max = rot_max.max(a);
    }
    let sd = |div: f64| -> [f64; 3] {
        if div <= 0.0 {
            return [0.0; 3];
        }
        [
            (ss.x / div).sqrt(),
            (ss.y / div).sqrt(),
            (ss.z / div).sqrt(),
        ]
    };
    PoseStatistics {
        count: n,
        mean,
        mean_position_m: [m.x, m.y, m.z],
        position_sd_m: sd(n as f64 - 1.0),
        position_sd_population_m: sd(n as f64),
        rotation_rms_deg: if n > 0 {
            (rot_ss / n as f64).sqrt()
        } else {
            0.0
        },
        rotation_max_deg: rot_max,
    }
}

/// `Z_i = A_i X B_i^-1` for a known tool-side `X` (eye-to-hand: the base_from_camera estimates
/// from a known tcp_from_target).
pub fn chain_base_side(a: &[Isometry3], b: &[Isometry3], x: &Isometry3) -> Vec<Isometry3> {
    a.iter()
        .zip(b)
        .map(|(ai, bi)| ai * x * bi.inverse())
        .collect()
}

/// `X_i = A_i^-1 Z B_i` for a known base-side `Z` (eye-in-hand: the tcp_from_camera estimates
/// from a known base_from_target).
pub fn chain_tool_side(a: &[Isometry3], b: &[Isometry3], z: &Isometry3) -> Vec<Isometry3> {
    a.iter()
        .zip(b)
        .map(|(ai, bi)| ai.inverse() * z * bi)
        .collect()
}
