//! # partloc-handeye
//!
//! Robot-camera (hand-eye) calibration: PnP for the target pose in every image, the classic
//! hand-eye solvers, a joint reprojection refinement with standard deviations, diagnostics, and
//! a small frame graph with rotation conversions.
//!
//! ## Entry points
//! - [`calibrate_handeye`]`(setup, robot_poses, observations, camera, options) -> HandEyeResult`:
//!   the whole pipeline (what the CLI calls): PnP per image, degenerate-motion check, outlier
//!   pose rejection, every closed-form solver, joint refinement (reprojection error with
//!   corners, weighted pose residuals with target poses), covariance, per-pose residuals,
//!   repeatability statistics, leave-one-out / jackknife figures.
//!   [`HandEyeResult::to_record`] gives what `partloc_io::robot_poses::write_handeye_json` and
//!   `write_handeye_ros_yaml` write; `partloc_io::robot_poses::read_camera_pose` reads
//!   `base_from_camera` back.
//! - [`pnp::solve_pnp`]: target pose from 2-D/3-D correspondences (homography or EPnP start,
//!   RANSAC, LM refinement with distortion, covariance).
//! - [`axxb`]: `AX = XB` solvers [`axxb::tsai_lenz`], [`axxb::park_martin`],
//!   [`axxb::daniilidis`]; [`axzb`]: `AX = ZB` solvers [`axzb::shah`], [`axzb::li`];
//!   [`chain`]: the thesis chain-and-average with a known mounting, and the repeatability
//!   statistics [`chain::pose_statistics`] (thesis Tables 6.3-6.6).
//! - [`refine::refine_reprojection`] (corner reprojection error), [`refine::refine_bundle`]
//!   (reprojection plus a correction of every robot pose under a [`refine::NoiseModel`]; enable
//!   it with [`HandEyeOptions::noise_model`]) and [`refine::refine_poses`] (weighted pose
//!   residuals): joint nonlinear refinement of both unknowns.
//! - [`diagnostics::motion_summary`], [`diagnostics::check_motion`]: degenerate-motion checks.
//! - [`frames::FrameGraph`] and the conversions in [`frames`] (matrix, quaternions in both
//!   orders, Euler rpy / ZYX / XYZ, axis-angle).
//! - [`synthetic::generate`]: data with exact ground truth for tests and demonstrations.
//!
//! ## Conventions
//! - `T_a_b` = `a_from_b`: `p_a = T_a_b * p_b`, i.e. the pose of frame `b` expressed in frame
//!   `a`. Chains read right to left: `base_from_camera = base_from_tcp * tcp_from_target *
//!   target_from_camera`.
//! - Frames: `base` (robot base), `tcp` (the tool frame the controller reports as
//!   `base_from_tcp`), `camera` (OpenCV optical: x right, y down, z forward), `target` (the
//!   calibration board: origin at inner corner 0, x along a row, y down the rows, z = x cross y,
//!   into the board).
//! - Units: metres and radians everywhere inside; standard deviations in radians / metres (the
//!   result files add degrees / millimetres).
//! - Set-ups, with `A_i = base_from_tcp_i` and the robot-world form `A_i X = Z B_i`:
//!   - [`Setup::EyeToHand`] (camera fixed, target on the tool): `X = tcp_from_target`,
//!     `Z = base_from_camera`, `B_i = camera_from_target_i`.
//!   - [`Setup::EyeInHand`] (camera on the tool, target fixed): `X = tcp_from_camera`,
//!     `Z = base_from_target`, `B_i = target_from_camera_i`.
//! - [`HandEyeResult::camera_mount`] is `base_from_camera` (eye-to-hand) or `tcp_from_camera`
//!   (eye-in-hand); [`HandEyeResult::target_mount`] is `tcp_from_target` or `base_from_target`.
//! - Pose perturbations (covariances, standard deviations) are `R' = exp(w) R`, `t' = t + v`:
//!   rotation about the parent frame's axes, translation in the parent frame.
//! - The covariance of the reprojection-only refinement models the corner noise only and is
//!   optimistic when the robot poses are noisy; the bundle refinement's covariance and the
//!   jackknife figure of [`LeaveOneOut`] include the robot noise.
//! - Quaternions are Hamilton; `wxyz` unless a name says `xyzw`.
//! - Deterministic: no threads; RANSAC takes a seed.

pub mod axxb;
pub mod axzb;
mod calibrate;
pub mod chain;
pub mod diagnostics;
pub mod error;
pub mod frames;
pub mod geometry;
pub mod pnp;
pub mod refine;
pub mod synthetic;

pub use calibrate::{
    Diagnostics, HandEyeOptions, HandEyeResult, LeaveOneOut, Method, MethodEstimate, Observation,
    OutlierRejection, PoseResidual, calibrate_handeye,
};
pub use error::HandEyeError;

/// Where the camera and the target are.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Setup {
    /// Camera fixed in the cell, target held by the robot.
    EyeToHand,
    /// Camera on the robot tool, target fixed in the cell.
    EyeInHand,
}

impl Setup {
    /// `eye_to_hand` / `eye_in_hand`.
    pub fn name(self) -> &'static str {
        match self {
            Setup::EyeToHand => "eye_to_hand",
            Setup::EyeInHand => "eye_in_hand",
        }
    }

    /// `(parent, child)` frame names of the camera mounting: `("base", "camera")` or
    /// `("tcp", "camera")`.
    pub fn camera_mount_frames(self) -> (&'static str, &'static str) {
        match self {
            Setup::EyeToHand => ("base", "camera"),
            Setup::EyeInHand => ("tcp", "camera"),
        }
    }

    /// `(parent, child)` frame names of the target mounting.
    pub fn target_mount_frames(self) -> (&'static str, &'static str) {
        match self {
            Setup::EyeToHand => ("tcp", "target"),
            Setup::EyeInHand => ("base", "target"),
        }
    }
}

impl std::str::FromStr for Setup {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().replace('-', "_").as_str() {
            "eye_to_hand" | "eyetohand" | "fixed_camera" => Ok(Setup::EyeToHand),
            "eye_in_hand" | "eyeinhand" | "camera_on_tool" => Ok(Setup::EyeInHand),
            other => Err(format!(
                "unknown set-up '{other}' (expected 'eye_to_hand' or 'eye_in_hand')"
            )),
        }
    }
}
