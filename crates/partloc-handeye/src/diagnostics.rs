//! Motion checks and residual statistics.

use crate::error::HandEyeError;
use nalgebra::{Matrix3, Vector3};
use partloc_core::Isometry3;
use serde::Serialize;

/// How much and about which axes the robot tool rotated between the poses.
#[derive(Debug, Clone, Serialize)]
pub struct MotionSummary {
    /// Number of poses.
    pub poses: usize,
    /// Largest rotation angle between two tool poses, degrees.
    pub max_rotation_deg: f64,
    /// Largest translation between two tool poses, metres.
    pub max_translation_m: f64,
    /// RMS rotation of the pairwise relative motions along the three principal axes of their
    /// rotation vectors (TCP frame), degrees, largest first. The second must not be near zero.
    pub rotation_spread_deg: [f64; 3],
    /// Principal rotation axis of the motions, TCP frame (unit vector).
    pub dominant_axis_tcp: [f64; 3],
}

/// Summarises the relative tool motions `A_i^-1 A_j` (TCP frame) for all pairs.
pub fn motion_summary(base_from_tcp: &[Isometry3]) -> MotionSummary {
    let n = base_from_tcp.len();
    let mut scatter = Matrix3::zeros();
    let mut max_rot: f64 = 0.0;
    let mut max_trans: f64 = 0.0;
    let mut pairs = 0usize;
    for i in 0..n {
        for j in (i + 1)..n {
            let rel = base_from_tcp[i].inverse() * base_from_tcp[j];
            let w = rel.rotation.scaled_axis();
            scatter += w * w.transpose();
            max_rot = max_rot.max(w.norm());
            max_trans = max_trans.max(
                (base_from_tcp[i].translation.vector - base_from_tcp[j].translation.vector).norm(),
            );
            pairs += 1;
        }
    }
    let (spread, axis) = if pairs == 0 || !scatter.iter().all(|v| v.is_finite()) {
        ([0.0; 3], Vector3::z())
    } else {
        let eig = (scatter / pairs as f64).symmetric_eigen();
        let mut idx = [0usize, 1, 2];
        idx.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
        let s = idx.map(|k| eig.eigenvalues[k].max(0.0).sqrt().to_degrees());
        (s, eig.eigenvectors.column(idx[0]).into_owned())
    };
    MotionSummary {
        poses: n,
        max_rotation_deg: max_rot.to_degrees(),
        max_translation_m: max_trans,
        rotation_spread_deg: spread,
        dominant_axis_tcp: [axis.x, axis.y, axis.z],
    }
}

/// Refuses motions that do not determine both unknowns of `A X = Z B` / `A X = X B`: pure
/// translations (no rotation at all) and rotations about a single axis (Tsai & Lenz 1989,
/// Sec. IV: at least two motions with non-parallel rotation axes are needed).
/// `min_rotation_deg` is the RMS rotation needed along the two leading principal axes.
pub fn check_motion(summary: &MotionSummary, min_rotation_deg: f64) -> Result<(), HandEyeError> {
    if summary.poses < 3 {
        return Err(HandEyeError::TooFewPoses {
            got: summary.poses,
            need: 3,
            method: "hand-eye calibration",
        });
    }
    let [s0, s1, _] = summary.rotation_spread_deg;
    if s0 < min_rotation_deg {
        return Err(HandEyeError::DegenerateMotion(format!(
            "the robot tool (almost) never rotates: the largest rotation between two poses is \
             {:.3} deg (RMS {:.3} deg, need {min_rotation_deg} deg). Pure translations leave the \
             camera and target rotations undetermined (only their product is seen). Rotate the \
             tool by 15-45 deg about at least two different axes between poses, or, with a \
             target mounting known from the design, use Method::Chain",
            summary.max_rotation_deg, s0
        )));
    }
    if s1 < min_rotation_deg {
        let a = summary.dominant_axis_tcp;
        return Err(HandEyeError::DegenerateMotion(format!(
            "all tool rotations are about one axis (about [{:.2}, {:.2}, {:.2}] in the TCP frame; \
             RMS {:.2} deg about it, only {:.3} deg about any perpendicular axis, need \
             {min_rotation_deg} deg). The rotation about and the translation along that axis are \
             undetermined. Add poses rotated about an axis perpendicular to it",
            a[0], a[1], a[2], s0, s1
        )));
    }
    Ok(())
}
