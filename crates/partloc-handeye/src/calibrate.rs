//! The full pipeline behind [`calibrate_handeye`].

use crate::Setup;
use crate::axxb::{self, motions_for_base_side, motions_for_tool_side};
use crate::axzb;
use crate::chain::{PoseStatistics, chain_base_side, chain_tool_side, pose_statistics};
use crate::diagnostics::{MotionSummary, check_motion, motion_summary};
use crate::error::HandEyeError;
use crate::geometry::pose_mean;
use crate::pnp::{PnpOptions, PoseStd, solve_pnp};
use crate::refine::{self, CornerView, Fixed, Refined, predicted_camera_from_target};
use nalgebra::{DMatrix, Point2, Point3};
use partloc_core::Isometry3;
use partloc_core::camera::CameraModel;
use serde::Serialize;

/// What was measured in one image.
#[derive(Debug, Clone)]
pub enum Observation {
    /// Detected target points: `object_points[k]` (target frame, metres) seen at
    /// `image_points[k]` (pixels, distorted as the camera delivers them).
    Corners {
        /// Target points.
        object_points: Vec<Point3<f64>>,
        /// Their pixels.
        image_points: Vec<Point2<f64>>,
    },
    /// A target pose measured elsewhere: `camera_from_target`.
    TargetPose(Isometry3),
    /// Nothing usable in this image (the robot pose is skipped).
    Missing,
}

/// Linear (closed-form) methods.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Tsai & Lenz 1989 (`AX = XB`).
    TsaiLenz,
    /// Park & Martin 1994 (`AX = XB`).
    ParkMartin,
    /// Daniilidis 1999 dual quaternions (`AX = XB`).
    Daniilidis,
    /// Shah 2013 Kronecker product (`AX = ZB`).
    Shah,
    /// Li et al. 2010 Kronecker product (`AX = ZB`).
    Li,
    /// The thesis method: chain through the known target mounting and average
    /// (needs [`HandEyeOptions::known_target_mount`]).
    Chain,
}

impl Method {
    /// All methods that need no known mounting.
    pub const LINEAR: [Method; 5] = [
        Method::TsaiLenz,
        Method::ParkMartin,
        Method::Daniilidis,
        Method::Shah,
        Method::Li,
    ];

    /// Name as in the literature.
    pub fn name(self) -> &'static str {
        match self {
            Method::TsaiLenz => "tsai_lenz",
            Method::ParkMartin => "park_martin",
            Method::Daniilidis => "daniilidis",
            Method::Shah => "shah",
            Method::Li => "li",
            Method::Chain => "chain",
        }
    }
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let all = [
            Method::TsaiLenz,
            Method::ParkMartin,
            Method::Daniilidis,
            Method::Shah,
            Method::Li,
            Method::Chain,
        ];
        let k = s.to_ascii_lowercase().replace('-', "_");
        let k = match k.as_str() {
            "tsai" => "tsai_lenz",
            "park" => "park_martin",
            "thesis" => "chain",
            other => other,
        };
        all.into_iter().find(|m| m.name() == k).ok_or_else(|| {
            format!("unknown method '{s}' (tsai_lenz, park_martin, daniilidis, shah, li, chain)")
        })
    }
}

/// Settings of [`calibrate_handeye`].
#[derive(Debug, Clone)]
pub struct HandEyeOptions {
    /// Closed-form method that starts the refinement (and the result without refinement).
    pub method: Method,
    /// Jointly refine both unknowns (reprojection error when corners are given, weighted pose
    /// residuals otherwise). With [`Method::Chain`] only the camera mounting is refined.
    pub refine: bool,
    /// The target mounting known from the design (eye-to-hand `tcp_from_target`, eye-in-hand
    /// `base_from_target`); needed by [`Method::Chain`].
    pub known_target_mount: Option<Isometry3>,
    /// RMS rotation (deg) the robot motion needs about two principal axes; below it the
    /// calibration is refused as degenerate (not checked for [`Method::Chain`]).
    pub min_rotation_deg: f64,
    /// PnP settings (for [`Observation::Corners`]).
    pub pnp: PnpOptions,
    /// Pose-residual weights (expected noise) when only target poses are given:
    /// rotation radians, translation metres.
    pub pose_weights: (f64, f64),
    /// Also run every other closed-form method and report its estimate.
    pub compare_methods: bool,
    /// Compute the leave-one-out consistency figure (one extra solve per pose).
    pub leave_one_out: bool,
    /// With corners: also estimate a correction of every robot pose under this noise model
    /// ([`refine::refine_bundle`]); the estimate then weighs robot and corner noise and its
    /// standard deviations include the robot noise. `None`: reprojection error only (as
    /// OpenCV-style pipelines do).
    pub noise_model: Option<refine::NoiseModel>,
    /// Drop poses whose residual under the closed-form solution is far off (a wrong robot
    /// pose, a target that slipped, a mis-ordered detection); `None` keeps every pose.
    pub outlier_rejection: Option<OutlierRejection>,
}

/// When a pose counts as an outlier: its rotation residual exceeds
/// `max(min_rotation_deg, factor * median)` or its translation residual exceeds
/// `max(min_translation_mm, factor * median)`. The worst pose is dropped and the solve repeated,
/// at most `max_fraction` of the poses in all.
#[derive(Debug, Clone, Copy)]
pub struct OutlierRejection {
    /// Multiple of the median residual.
    pub factor: f64,
    /// Rotation residual that is never an outlier, degrees.
    pub min_rotation_deg: f64,
    /// Translation residual that is never an outlier, millimetres.
    pub min_translation_mm: f64,
    /// Largest fraction of the poses that may be dropped.
    pub max_fraction: f64,
}

impl Default for OutlierRejection {
    fn default() -> Self {
        OutlierRejection {
            factor: 5.0,
            min_rotation_deg: 1.0,
            min_translation_mm: 5.0,
            max_fraction: 0.2,
        }
    }
}

impl Default for HandEyeOptions {
    fn default() -> Self {
        HandEyeOptions {
            method: Method::Shah,
            refine: true,
            known_target_mount: None,
            min_rotation_deg: 2.0,
            pnp: PnpOptions::default(),
            pose_weights: (0.1f64.to_radians(), 0.0005),
            compare_methods: true,
            leave_one_out: true,
            outlier_rejection: Some(OutlierRejection::default()),
            noise_model: None,
        }
    }
}

/// One closed-form estimate.
#[derive(Debug, Clone, Serialize)]
pub struct MethodEstimate {
    /// The method.
    pub method: Method,
    /// Camera mounting (see [`HandEyeResult::camera_mount`]).
    #[serde(skip)]
    pub camera_mount: Isometry3,
    /// Target mounting.
    #[serde(skip)]
    pub target_mount: Isometry3,
    /// `[tx, ty, tz, qw, qx, qy, qz]` of the camera mounting (metres).
    pub camera_mount_t_m_q_wxyz: [f64; 7],
    /// Why the method failed, if it did (then the poses are identity).
    pub error: Option<String>,
}

/// Residuals of one pose under the final estimate.
#[derive(Debug, Clone, Serialize)]
pub struct PoseResidual {
    /// Index in the input.
    pub index: usize,
    /// Rotation angle of `B_i^-1 Z^-1 A_i X`, degrees.
    pub rotation_deg: f64,
    /// Translation of `B_i^-1 Z^-1 A_i X`, millimetres.
    pub translation_mm: f64,
    /// RMS corner reprojection error of this image under the calibrated chain, pixels.
    pub reprojection_rms_px: Option<f64>,
    /// RMS error of this image's own PnP fit, pixels.
    pub pnp_rms_px: Option<f64>,
}

/// Leave-one-out consistency: each pose is left out, the calibration repeated, and the
/// left-out pose predicted.
#[derive(Debug, Clone, Serialize)]
pub struct LeaveOneOut {
    /// Largest change of the camera mounting when one pose is left out: degrees, millimetres.
    pub max_change_deg: f64,
    /// See `max_change_deg`.
    pub max_change_mm: f64,
    /// RMS over the left-out poses of the change, degrees.
    pub rms_change_deg: f64,
    /// RMS over the left-out poses of the change, millimetres.
    pub rms_change_mm: f64,
    /// RMS reprojection error of the left-out images predicted from the others, pixels (with
    /// corners).
    pub held_out_reprojection_rms_px: Option<f64>,
    /// RMS pose error of the left-out poses predicted from the others: degrees, millimetres.
    pub held_out_rotation_rms_deg: f64,
    /// See `held_out_rotation_rms_deg`.
    pub held_out_translation_rms_mm: f64,
    /// Jackknife standard deviation of the camera mounting (Efron & Stein 1981:
    /// `var = (n-1)/n sum (theta_-i - mean)^2`): rotation about the parent axes, degrees. Unlike
    /// the covariance of the refinement it includes the robot pose noise.
    pub jackknife_rotation_sd_deg: [f64; 3],
    /// Jackknife standard deviation of the camera position, parent frame, millimetres.
    pub jackknife_translation_sd_mm: [f64; 3],
}

/// Everything [`calibrate_handeye`] found out besides the result.
#[derive(Debug, Clone, Serialize)]
pub struct Diagnostics {
    /// Indices of the poses used.
    pub used: Vec<usize>,
    /// Skipped poses and why.
    pub skipped: Vec<(usize, String)>,
    /// The robot motion.
    pub motion: MotionSummary,
    /// Per-pose residuals.
    pub per_pose: Vec<PoseResidual>,
    /// RMS reprojection error over all corners under the final estimate, pixels.
    pub reprojection_rms_px: Option<f64>,
    /// RMS rotation residual over poses, degrees.
    pub rotation_rms_deg: f64,
    /// RMS translation residual over poses, millimetres.
    pub translation_rms_mm: f64,
    /// The thesis' repeatability: statistics of the per-pose camera mountings chained through
    /// the final target mounting.
    pub repeatability: PoseStatistics,
    /// Leave-one-out figure.
    pub leave_one_out: Option<LeaveOneOut>,
    /// Refinement iterations and RMS before / after (pixels or weighted units).
    pub refinement: Option<RefinementSummary>,
    /// Anything the user should know.
    pub warnings: Vec<String>,
}

/// Summary of the joint refinement.
#[derive(Debug, Clone, Serialize)]
pub struct RefinementSummary {
    /// `reprojection`, `bundle` (reprojection + robot pose corrections) or `pose`.
    pub kind: &'static str,
    /// RMS at the start.
    pub initial_rms: f64,
    /// RMS at the end.
    pub final_rms: f64,
    /// Iterations.
    pub iterations: usize,
}

/// Result of [`calibrate_handeye`].
#[derive(Debug, Clone)]
pub struct HandEyeResult {
    /// The set-up.
    pub setup: Setup,
    /// Eye-to-hand: `base_from_camera`; eye-in-hand: `tcp_from_camera`.
    pub camera_mount: Isometry3,
    /// Eye-to-hand: `tcp_from_target`; eye-in-hand: `base_from_target`.
    pub target_mount: Isometry3,
    /// Standard deviations of the camera mounting (from the refinement covariance).
    pub camera_mount_std: Option<PoseStd>,
    /// Standard deviations of the target mounting.
    pub target_mount_std: Option<PoseStd>,
    /// Covariance `12 x 12`: `[camera rot, camera trans, target rot, target trans]`.
    pub covariance: Option<DMatrix<f64>>,
    /// The closed-form method used as the start.
    pub method: Method,
    /// True when the joint refinement ran.
    pub refined: bool,
    /// Every closed-form estimate (with `compare_methods`).
    pub estimates: Vec<MethodEstimate>,
    /// Per-pose `camera_from_target` used (PnP results or the given poses), by input index.
    pub target_poses: Vec<(usize, Isometry3)>,
    /// Diagnostics.
    pub diagnostics: Diagnostics,
}

impl HandEyeResult {
    /// `shah+reprojection`, `chain`, ...: the closed-form method and the refinement.
    pub fn method_label(&self) -> String {
        match &self.diagnostics.refinement {
            Some(r) => format!("{}+{}", self.method.name(), r.kind),
            None => self.method.name().to_string(),
        }
    }

    /// Diagnostics and every closed-form estimate as JSON (for the result file).
    pub fn diagnostics_json(&self) -> serde_json::Value {
        let mut v = serde_json::to_value(&self.diagnostics).unwrap_or(serde_json::Value::Null);
        if let Some(o) = v.as_object_mut() {
            o.insert(
                "estimates".into(),
                serde_json::to_value(&self.estimates).unwrap_or(serde_json::Value::Null),
            );
        }
        v
    }

    /// The record that `partloc_io::robot_poses::write_handeye_json` /
    /// `write_handeye_ros_yaml` write.
    pub fn to_record(&self) -> partloc_io::robot_poses::HandEyeRecord {
        let std = |s: &PoseStd| partloc_io::robot_poses::PoseStdRecord {
            rotation_rad: s.rotation_rad,
            translation_m: s.translation_m,
        };
        partloc_io::robot_poses::HandEyeRecord {
            setup: self.setup.name().to_string(),
            camera_mount: self.camera_mount,
            target_mount: self.target_mount,
            camera_mount_std: self.camera_mount_std.as_ref().map(std),
            target_mount_std: self.target_mount_std.as_ref().map(std),
            method: self.method_label(),
            diagnostics: self.diagnostics_json(),
        }
    }

    /// `base_from_camera` (eye-to-hand only).
    pub fn base_from_camera(&self) -> Option<Isometry3> {
        (self.setup == Setup::EyeToHand).then_some(self.camera_mount)
    }
    /// `tcp_from_target` (eye-to-hand only).
    pub fn tcp_from_target(&self) -> Option<Isometry3> {
        (self.setup == Setup::EyeToHand).then_some(self.target_mount)
    }
    /// `tcp_from_camera` (eye-in-hand only).
    pub fn tcp_from_camera(&self) -> Option<Isometry3> {
        (self.setup == Setup::EyeInHand).then_some(self.camera_mount)
    }
    /// `base_from_target` (eye-in-hand only).
    pub fn base_from_target(&self) -> Option<Isometry3> {
        (self.setup == Setup::EyeInHand).then_some(self.target_mount)
    }
}

fn t_q(p: &Isometry3) -> [f64; 7] {
    let t = p.translation.vector;
    let q = partloc_core::transform::wxyz(&p.rotation);
    [t.x, t.y, t.z, q[0], q[1], q[2], q[3]]
}

/// `(X, Z)` of `A X = Z B` from one closed-form method.
pub(crate) fn solve_linear(
    setup: Setup,
    method: Method,
    a: &[Isometry3],
    b: &[Isometry3],
    known_target_mount: Option<&Isometry3>,
) -> Result<(Isometry3, Isometry3), HandEyeError> {
    // The separable solvers estimate the camera mounting directly (as OpenCV does); the other
    // unknown is then the mean over the poses of the chain.
    let separable = |f: fn(&[axxb::MotionPair]) -> Result<Isometry3, HandEyeError>| match setup {
        Setup::EyeToHand => {
            let z = f(&motions_for_base_side(a, b))?;
            let x = pose_mean(&chain_tool_side(a, b, &z));
            Ok((x, z))
        }
        Setup::EyeInHand => {
            let x = f(&motions_for_tool_side(a, b))?;
            let z = pose_mean(&chain_base_side(a, b, &x));
            Ok((x, z))
        }
    };
    match method {
        Method::TsaiLenz => separable(axxb::tsai_lenz),
        Method::ParkMartin => separable(axxb::park_martin),
        Method::Daniilidis => separable(axxb::daniilidis),
        Method::Shah => axzb::shah(a, b).map(|s| (s.x, s.z)),
        Method::Li => axzb::li(a, b).map(|s| (s.x, s.z)),
        Method::Chain => {
            let known = known_target_mount.ok_or(HandEyeError::MissingInput {
                method: "Method::Chain",
                what: "HandEyeOptions::known_target_mount (the target mounting from the design)",
            })?;
            Ok(match setup {
                Setup::EyeToHand => (*known, pose_mean(&chain_base_side(a, b, known))),
                Setup::EyeInHand => (pose_mean(&chain_tool_side(a, b, known)), *known),
            })
        }
    }
}

fn mounts(setup: Setup, x: &Isometry3, z: &Isometry3) -> (Isometry3, Isometry3) {
    match setup {
        Setup::EyeToHand => (*z, *x),
        Setup::EyeInHand => (*x, *z),
    }
}

/// The solve on one subset of poses: closed form, then refinement.
struct Solve {
    x: Isometry3,
    z: Isometry3,
    refined: Option<Refined>,
}

fn solve_subset(
    setup: Setup,
    camera: &CameraModel,
    a: &[Isometry3],
    b: &[Isometry3],
    views: Option<&[CornerView]>,
    options: &HandEyeOptions,
    start: Option<(Isometry3, Isometry3)>,
    start_corrections: Option<&[[f64; 6]]>,
) -> Result<Solve, HandEyeError> {
    let (x0, z0) = match start {
        Some(s) => s,
        None => solve_linear(
            setup,
            options.method,
            a,
            b,
            options.known_target_mount.as_ref(),
        )?,
    };
    if !options.refine {
        return Ok(Solve {
            x: x0,
            z: z0,
            refined: None,
        });
    }
    let fixed = match (options.method, setup) {
        (Method::Chain, Setup::EyeToHand) => Fixed::X,
        (Method::Chain, Setup::EyeInHand) => Fixed::Z,
        _ => Fixed::None,
    };
    let r = match views {
        Some(v) => match &options.noise_model {
            Some(n) => {
                refine::refine_bundle(setup, camera, a, v, &x0, &z0, fixed, n, start_corrections)
            }
            None => refine::refine_reprojection(setup, camera, a, v, &x0, &z0, fixed),
        },
        None => refine::refine_poses(
            a,
            b,
            &x0,
            &z0,
            options.pose_weights.0,
            options.pose_weights.1,
            fixed,
        ),
    };
    Ok(Solve {
        x: r.x,
        z: r.z,
        refined: Some(r),
    })
}

fn rms(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x * x, n + 1));
    if n == 0 { 0.0 } else { (s / n as f64).sqrt() }
}

fn view_rms(camera: &CameraModel, cft: &Isometry3, view: &CornerView) -> f64 {
    let mut r = Vec::new();
    crate::pnp::push_reprojection(camera, cft, &view.object, &view.image, &mut r);
    let pts = (r.len() / 2).max(1) as f64;
    (r.iter().map(|v| v * v).sum::<f64>() / pts).sqrt()
}

/// Calibrates the camera against the robot.
///
/// `robot_poses[i]` is `base_from_tcp` when image `i` was taken and `observations[i]` what was
/// seen in it. Corners go through [`solve_pnp`] first; images whose PnP fails are skipped (and
/// listed in the diagnostics). Unless [`Method::Chain`] is used, the robot motion is checked
/// first and degenerate motion (pure translation, rotation about one axis) is refused with
/// [`HandEyeError::DegenerateMotion`].
pub fn calibrate_handeye(
    setup: Setup,
    robot_poses: &[Isometry3],
    observations: &[Observation],
    camera: &CameraModel,
    options: &HandEyeOptions,
) -> Result<HandEyeResult, HandEyeError> {
    if robot_poses.len() != observations.len() {
        return Err(HandEyeError::LengthMismatch {
            robot: robot_poses.len(),
            observations: observations.len(),
        });
    }
    let finite = |p: &Isometry3| {
        p.translation.vector.iter().all(|v| v.is_finite())
            && p.rotation.as_ref().coords.iter().all(|v| v.is_finite())
    };
    if let Some(i) = robot_poses.iter().position(|p| !finite(p)) {
        return Err(HandEyeError::InvalidInput(format!(
            "robot pose {i} has non-finite numbers"
        )));
    }
    for (i, o) in observations.iter().enumerate() {
        if let Observation::TargetPose(p) = o
            && !finite(p)
        {
            return Err(HandEyeError::InvalidInput(format!(
                "target pose {i} has non-finite numbers"
            )));
        }
    }
    if observations
        .iter()
        .any(|o| matches!(o, Observation::Corners { .. }))
    {
        camera
            .validate()
            .map_err(|e| HandEyeError::InvalidInput(format!("camera: {e}")))?;
    }
    let mut used: Vec<usize> = Vec::new();
    let mut skipped: Vec<(usize, String)> = Vec::new();
    let mut a = Vec::new();
    let mut camera_from_target = Vec::new();
    let mut views: Vec<CornerView> = Vec::new();
    let mut pnp_rms = Vec::new();
    let mut all_corners = true;
    for (i, (pose, obs)) in robot_poses.iter().zip(observations).enumerate() {
        match obs {
            Observation::Missing => skipped.push((i, "no observation".to_string())),
            Observation::TargetPose(p) => {
                used.push(i);
                a.push(*pose);
                camera_from_target.push(*p);
                pnp_rms.push(None);
                all_corners = false;
            }
            Observation::Corners {
                object_points,
                image_points,
            } => match solve_pnp(object_points, image_points, camera, &options.pnp) {
                Ok(r) => {
                    used.push(i);
                    a.push(*pose);
                    camera_from_target.push(r.camera_from_target);
                    pnp_rms.push(Some(r.rms_px));
                    let (object, image) = object_points
                        .iter()
                        .zip(image_points)
                        .zip(&r.inliers)
                        .filter(|(_, m)| **m)
                        .map(|((o, p), _)| (*o, *p))
                        .unzip();
                    views.push(CornerView { object, image });
                }
                Err(e) => skipped.push((i, e.to_string())),
            },
        }
    }
    let min = if options.method == Method::Chain {
        1
    } else {
        3
    };
    if used.len() < min {
        return Err(HandEyeError::TooFewPoses {
            got: used.len(),
            need: min,
            method: "hand-eye calibration",
        });
    }
    let motion = motion_summary(&a);
    if options.method != Method::Chain {
        check_motion(&motion, options.min_rotation_deg)?;
    }
    let mut b: Vec<Isometry3> = match setup {
        Setup::EyeToHand => camera_from_target.clone(),
        Setup::EyeInHand => camera_from_target.iter().map(|p| p.inverse()).collect(),
    };
    let mut warnings = Vec::new();
    let mut motion = motion;
    if let Some(rej) = &options.outlier_rejection {
        let max_drop = (rej.max_fraction * used.len() as f64).floor() as usize;
        let mut dropped = 0;
        while dropped < max_drop && used.len() > min.max(4) {
            let Ok((x, z)) = solve_linear(
                setup,
                options.method,
                &a,
                &b,
                options.known_target_mount.as_ref(),
            ) else {
                break;
            };
            let res: Vec<(f64, f64)> = a
                .iter()
                .zip(&b)
                .map(|(ai, bi)| {
                    let e = bi.inverse() * z.inverse() * ai * x;
                    (
                        e.rotation.angle().to_degrees(),
                        e.translation.vector.norm() * 1e3,
                    )
                })
                .collect();
            let median = |mut v: Vec<f64>| {
                v.sort_by(f64::total_cmp);
                v[v.len() / 2]
            };
            let mr = median(res.iter().map(|r| r.0).collect());
            let mt = median(res.iter().map(|r| r.1).collect());
            let tr = rej.min_rotation_deg.max(rej.factor * mr);
            let tt = rej.min_translation_mm.max(rej.factor * mt);
            // Worst pose by its residual relative to the thresholds; ties to the lowest index.
            let (k, score) = res
                .iter()
                .map(|r| (r.0 / tr).max(r.1 / tt))
                .enumerate()
                .fold((0, f64::NEG_INFINITY), |best, (i, v)| {
                    if v > best.1 { (i, v) } else { best }
                });
            if score <= 1.0 {
                break;
            }
            let msg = format!(
                "rejected as an outlier: residual {:.2} deg / {:.1} mm under {} (median of                  all poses {mr:.3} deg / {mt:.2} mm)",
                res[k].0,
                res[k].1,
                options.method.name()
            );
            warnings.push(format!("pose {}: {msg}", used[k]));
            skipped.push((used[k], msg));
            used.remove(k);
            a.remove(k);
            b.remove(k);
            camera_from_target.remove(k);
            pnp_rms.remove(k);
            if all_corners {
                views.remove(k);
            }
            dropped += 1;
        }
        if dropped > 0 {
            skipped.sort_by_key(|s| s.0);
            motion = motion_summary(&a);
            if options.method != Method::Chain {
                check_motion(&motion, options.min_rotation_deg)?;
            }
        }
    }
    let views_opt = (all_corners && !views.is_empty()).then_some(views.as_slice());
    if !all_corners && !views.is_empty() {
        warnings.push(
            "observations mix corners and target poses: refining on pose residuals".to_string(),
        );
    }

    let mut estimates = Vec::new();
    let methods: Vec<Method> = if options.compare_methods {
        let mut m = Method::LINEAR.to_vec();
        if options.known_target_mount.is_some() {
            m.push(Method::Chain);
        }
        m
    } else {
        vec![options.method]
    };
    // With the chain method the motion may be degenerate for the other methods: they are then
    // reported as refused rather than with a meaningless estimate.
    let degenerate = check_motion(&motion, options.min_rotation_deg).err();
    for m in methods {
        let solved = match (&degenerate, m) {
            (Some(e), m) if m != Method::Chain => Err(HandEyeError::DegenerateMotion(
                e.to_string()
                    .trim_start_matches("degenerate robot motion: ")
                    .to_string(),
            )),
            _ => solve_linear(setup, m, &a, &b, options.known_target_mount.as_ref()),
        };
        match solved {
            Ok((x, z)) => {
                let (c, t) = mounts(setup, &x, &z);
                estimates.push(MethodEstimate {
                    method: m,
                    camera_mount: c,
                    target_mount: t,
                    camera_mount_t_m_q_wxyz: t_q(&c),
                    error: None,
                });
            }
            Err(e) => estimates.push(MethodEstimate {
                method: m,
                camera_mount: Isometry3::identity(),
                target_mount: Isometry3::identity(),
                camera_mount_t_m_q_wxyz: t_q(&Isometry3::identity()),
                error: Some(e.to_string()),
            }),
        }
    }

    let solve = solve_subset(setup, camera, &a, &b, views_opt, options, None, None)?;
    let (x, z) = (solve.x, solve.z);
    let (camera_mount, target_mount) = mounts(setup, &x, &z);

    // Covariance in the [camera, target] order.
    let covariance = solve
        .refined
        .as_ref()
        .and_then(|r| r.covariance.clone())
        .map(|c| match setup {
            Setup::EyeInHand => c,
            Setup::EyeToHand => {
                // [X, Z] -> [Z, X]
                let mut out = DMatrix::zeros(12, 12);
                let perm = |k: usize| if k < 6 { k + 6 } else { k - 6 };
                for r in 0..12 {
                    for col in 0..12 {
                        out[(r, col)] = c[(perm(r), perm(col))];
                    }
                }
                out
            }
        });
    let (camera_mount_std, target_mount_std) = match &covariance {
        Some(c) => {
            let fixed_target = options.method == Method::Chain;
            (
                Some(PoseStd::from_covariance(c, 0)),
                (!fixed_target).then(|| PoseStd::from_covariance(c, 6)),
            )
        }
        None => (None, None),
    };

    // Per-pose residuals.
    let mut per_pose = Vec::new();
    for k in 0..a.len() {
        let e = b[k].inverse() * z.inverse() * a[k] * x;
        let reproj = views_opt.map(|v| {
            view_rms(
                camera,
                &predicted_camera_from_target(setup, &a[k], &x, &z),
                &v[k],
            )
        });
        per_pose.push(PoseResidual {
            index: used[k],
            rotation_deg: e.rotation.angle().to_degrees(),
            translation_mm: e.translation.vector.norm() * 1e3,
            reprojection_rms_px: reproj,
            pnp_rms_px: pnp_rms[k],
        });
    }
    let reprojection_rms_px = views_opt.map(|v| {
        let mut r = Vec::new();
        for k in 0..a.len() {
            let cft = predicted_camera_from_target(setup, &a[k], &x, &z);
            crate::pnp::push_reprojection(camera, &cft, &v[k].object, &v[k].image, &mut r);
        }
        (r.iter().map(|v| v * v).sum::<f64>() / (r.len() / 2).max(1) as f64).sqrt()
    });
    let rotation_rms_deg = rms(per_pose.iter().map(|p| p.rotation_deg));
    let translation_rms_mm = rms(per_pose.iter().map(|p| p.translation_mm));
    for p in &per_pose {
        if let Some(r) = p.reprojection_rms_px
            && reprojection_rms_px.is_some_and(|all| r > 3.0 * all.max(0.1))
        {
            warnings.push(format!(
                "pose {}: reprojection RMS {r:.2} px is more than 3x the overall RMS (a wrong \
                 robot pose, a moved target or a mis-ordered detection?)",
                p.index
            ));
        }
    }

    // Repeatability (thesis Tables 6.3-6.6): camera mounting per pose through the final
    // target mounting.
    let per_pose_camera: Vec<Isometry3> = match setup {
        Setup::EyeToHand => chain_base_side(&a, &b, &x),
        Setup::EyeInHand => chain_tool_side(&a, &b, &z),
    };
    let repeatability = pose_statistics(&per_pose_camera);

    let leave_one_out = if options.leave_one_out && a.len() >= 4 {
        let mut changes = Vec::new();
        let mut deltas: Vec<[f64; 6]> = Vec::new();
        let mut held_rot = Vec::new();
        let mut held_trans = Vec::new();
        let mut held_px = Vec::new();
        for k in 0..a.len() {
            let keep = |v: &[Isometry3]| -> Vec<Isometry3> {
                v.iter()
                    .enumerate()
                    .filter(|(i, _)| *i != k)
                    .map(|(_, p)| *p)
                    .collect()
            };
            let (ak, bk) = (keep(&a), keep(&b));
            let vk: Option<Vec<CornerView>> = views_opt.map(|v| {
                v.iter()
                    .enumerate()
                    .filter(|(i, _)| *i != k)
                    .map(|(_, p)| p.clone())
                    .collect()
            });
            // Start from the full solution: the refinement then converges in a few steps, and
            // with refinement off the closed form is recomputed.
            let start = options.refine.then_some((x, z));
            // Bundle: warm-start the robot corrections of the kept poses too.
            let corrections: Option<Vec<[f64; 6]>> = solve.refined.as_ref().and_then(|r| {
                (r.robot_corrections.len() == a.len()).then(|| {
                    r.robot_corrections
                        .iter()
                        .enumerate()
                        .filter(|(i, _)| *i != k)
                        .map(|(_, c)| *c)
                        .collect()
                })
            });
            let Ok(s) = solve_subset(
                setup,
                camera,
                &ak,
                &bk,
                vk.as_deref(),
                options,
                start,
                corrections.as_deref(),
            ) else {
                continue;
            };
            let (cm, _) = mounts(setup, &s.x, &s.z);
            let dw = (cm.rotation * camera_mount.rotation.inverse()).scaled_axis();
            let dt = cm.translation.vector - camera_mount.translation.vector;
            changes.push((dw.norm().to_degrees(), dt.norm() * 1e3));
            deltas.push([
                dw.x.to_degrees(),
                dw.y.to_degrees(),
                dw.z.to_degrees(),
                dt.x * 1e3,
                dt.y * 1e3,
                dt.z * 1e3,
            ]);
            let e = b[k].inverse() * s.z.inverse() * a[k] * s.x;
            held_rot.push(e.rotation.angle().to_degrees());
            held_trans.push(e.translation.vector.norm() * 1e3);
            if let Some(v) = views_opt {
                held_px.push(view_rms(
                    camera,
                    &predicted_camera_from_target(setup, &a[k], &s.x, &s.z),
                    &v[k],
                ));
            }
        }
        let nj = deltas.len() as f64;
        let mut jack = [0.0; 6];
        if nj > 1.0 {
            for (k, j) in jack.iter_mut().enumerate() {
                let mean = deltas.iter().map(|d| d[k]).sum::<f64>() / nj;
                let ss = deltas.iter().map(|d| (d[k] - mean).powi(2)).sum::<f64>();
                *j = ((nj - 1.0) / nj * ss).sqrt();
            }
        }
        Some(LeaveOneOut {
            jackknife_rotation_sd_deg: [jack[0], jack[1], jack[2]],
            jackknife_translation_sd_mm: [jack[3], jack[4], jack[5]],
            max_change_deg: changes.iter().map(|c| c.0).fold(0.0, f64::max),
            max_change_mm: changes.iter().map(|c| c.1).fold(0.0, f64::max),
            rms_change_deg: rms(changes.iter().map(|c| c.0)),
            rms_change_mm: rms(changes.iter().map(|c| c.1)),
            held_out_reprojection_rms_px: (!held_px.is_empty()).then(|| rms(held_px.into_iter())),
            held_out_rotation_rms_deg: rms(held_rot.into_iter()),
            held_out_translation_rms_mm: rms(held_trans.into_iter()),
        })
    } else {
        None
    };

    let refinement = solve.refined.as_ref().map(|r| RefinementSummary {
        kind: match (views_opt.is_some(), options.noise_model.is_some()) {
            (true, true) => "bundle",
            (true, false) => "reprojection",
            (false, _) => "pose",
        },
        initial_rms: r.initial_rms,
        final_rms: r.final_rms,
        iterations: r.iterations,
    });
    Ok(HandEyeResult {
        setup,
        camera_mount,
        target_mount,
        camera_mount_std,
        target_mount_std,
        covariance,
        method: options.method,
        refined: solve.refined.is_some(),
        estimates,
        target_poses: used.iter().copied().zip(camera_from_target).collect(),
        diagnostics: Diagnostics {
            used,
            skipped,
            motion,
            per_pose,
            reprojection_rms_px,
            rotation_rms_deg,
            translation_rms_mm,
            repeatability,
            leave_one_out,
            refinement,
            warnings,
        },
    })
}
