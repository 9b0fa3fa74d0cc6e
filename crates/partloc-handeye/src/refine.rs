//! Joint nonlinear refinement of both unknowns of `A_i X = Z B_i`.
//!
//! [`refine_reprojection`] minimises the corner reprojection error over all images (pixels,
//! through the lens model), the maximum-likelihood estimate when the corner noise dominates;
//! [`refine_poses`] minimises weighted pose residuals when only target poses are known. Both use
//! `partloc_core::lm` with the [`pose_plus`] parameterisation, so the covariance blocks are
//! rotation (about the parent axes) and position (parent frame) of each unknown.

use crate::Setup;
use crate::geometry::{pack_pose, pose_plus, unpack_pose};
use crate::pnp::push_reprojection;
use nalgebra::{DMatrix, DVector, Point2, Point3};
use partloc_core::Isometry3;
use partloc_core::camera::CameraModel;
use partloc_core::lm::{self, Problem};

/// Which unknown stays fixed during a refinement.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fixed {
    /// Both are estimated.
    None,
    /// The tool-side unknown `X` is known.
    X,
    /// The base-side unknown `Z` is known.
    Z,
}

/// Corners of one image.
#[derive(Debug, Clone)]
pub struct CornerView {
    /// Target points, metres, target frame.
    pub object: Vec<Point3<f64>>,
    /// Detected pixels.
    pub image: Vec<Point2<f64>>,
}

/// Result of a refinement.
#[derive(Debug, Clone)]
pub struct Refined {
    /// Tool-side unknown.
    pub x: Isometry3,
    /// Base-side unknown.
    pub z: Isometry3,
    /// Covariance `12 x 12` of `[X rot, X trans, Z rot, Z trans]`; a fixed unknown has zero
    /// rows and columns.
    pub covariance: Option<DMatrix<f64>>,
    /// RMS residual at the start (pixels per point for reprojection; weighted units for poses).
    pub initial_rms: f64,
    /// RMS residual at the end.
    pub final_rms: f64,
    /// LM iterations.
    pub iterations: usize,
    /// Bundle refinement only: the estimated correction of every robot pose,
    /// `[rotation vector (rad), translation (m)]` in the TCP frame (empty otherwise).
    pub robot_corrections: Vec<[f64; 6]>,
}

/// The predicted `camera_from_target` of a robot pose `a = base_from_tcp`.
pub fn predicted_camera_from_target(
    setup: Setup,
    a: &Isometry3,
    x: &Isometry3,
    z: &Isometry3,
) -> Isometry3 {
    let b = z.inverse() * a * x; // B = Z^-1 A X
    match setup {
        Setup::EyeToHand => b,
        Setup::EyeInHand => b.inverse(),
    }
}

struct Params {
    fixed: Fixed,
    x0: Isometry3,
    z0: Isometry3,
}

impl Params {
    fn num(&self) -> usize {
        if self.fixed == Fixed::None { 12 } else { 6 }
    }
    fn pack(&self, x: &Isometry3, z: &Isometry3) -> DVector<f64> {
        let mut v = Vec::with_capacity(14);
        match self.fixed {
            Fixed::None => {
                pack_pose(x, &mut v);
                pack_pose(z, &mut v);
            }
            Fixed::X => pack_pose(z, &mut v),
            Fixed::Z => pack_pose(x, &mut v),
        }
        DVector::from_vec(v)
    }
    fn unpack(&self, v: &DVector<f64>) -> (Isometry3, Isometry3) {
        let s = v.as_slice();
        match self.fixed {
            Fixed::None => (unpack_pose(&s[0..7]), unpack_pose(&s[7..14])),
            Fixed::X => (self.x0, unpack_pose(&s[0..7])),
            Fixed::Z => (unpack_pose(&s[0..7]), self.z0),
        }
    }
    fn plus(&self, v: &DVector<f64>, d: &DVector<f64>) -> DVector<f64> {
        let s = v.as_slice();
        let mut out = Vec::with_capacity(14);
        for k in 0..self.num() / 6 {
            let p = pose_plus(
                &unpack_pose(&s[7 * k..7 * k + 7]),
                &d.as_slice()[6 * k..6 * k + 6],
            );
            pack_pose(&p, &mut out);
        }
        DVector::from_vec(out)
    }
    /// Expands a covariance of the free parameters to the 12 x 12 layout.
    fn expand(&self, c: DMatrix<f64>) -> DMatrix<f64> {
        match self.fixed {
            Fixed::None => c,
            Fixed::X => {
                let mut full = DMatrix::zeros(12, 12);
                full.view_mut((6, 6), (6, 6)).copy_from(&c);
                full
            }
            Fixed::Z => {
                let mut full = DMatrix::zeros(12, 12);
                full.view_mut((0, 0), (6, 6)).copy_from(&c);
                full
            }
        }
    }
}

struct ReprojectionProblem<'a> {
    setup: Setup,
    camera: &'a CameraModel,
    robot: &'a [Isometry3],
    views: &'a [CornerView],
    params: Params,
}

impl Problem for ReprojectionProblem<'_> {
    fn num_params(&self) -> usize {
        self.params.num()
    }
    fn residuals(&self, v: &DVector<f64>, r: &mut Vec<f64>) {
        r.clear();
        let (x, z) = self.params.unpack(v);
        for (a, view) in self.robot.iter().zip(self.views) {
            let cft = predicted_camera_from_target(self.setup, a, &x, &z);
            push_reprojection(self.camera, &cft, &view.object, &view.image, r);
        }
    }
    fn plus(&self, v: &DVector<f64>, d: &DVector<f64>) -> DVector<f64> {
        self.params.plus(v, d)
    }
}

struct PoseProblem<'a> {
    a: &'a [Isometry3],
    b: &'a [Isometry3],
    weight_rot_rad: f64,
    weight_trans_m: f64,
    params: Params,
}

impl Problem for PoseProblem<'_> {
    fn num_params(&self) -> usize {
        self.params.num()
    }
    fn residuals(&self, v: &DVector<f64>, r: &mut Vec<f64>) {
        r.clear();
        let (x, z) = self.params.unpack(v);
        for (a, b) in self.a.iter().zip(self.b) {
            // E = B^-1 Z^-1 A X: identity when the chain closes.
            let e = b.inverse() * z.inverse() * a * x;
            let w = e.rotation.scaled_axis() / self.weight_rot_rad;
            let t = e.translation.vector / self.weight_trans_m;
            r.extend_from_slice(&[w.x, w.y, w.z, t.x, t.y, t.z]);
        }
    }
    fn plus(&self, v: &DVector<f64>, d: &DVector<f64>) -> DVector<f64> {
        self.params.plus(v, d)
    }
}

fn lm_options() -> lm::Options {
    lm::Options {
        max_iterations: 200,
        ..lm::Options::default()
    }
}

/// Refines `X` and `Z` on the reprojection error of all corners. `views[i]` belongs to
/// `robot[i]` (`base_from_tcp`). RMS values are per point (pixel distance).
pub fn refine_reprojection(
    setup: Setup,
    camera: &CameraModel,
    robot: &[Isometry3],
    views: &[CornerView],
    x0: &Isometry3,
    z0: &Isometry3,
    fixed: Fixed,
) -> Refined {
    let params = Params {
        fixed,
        x0: *x0,
        z0: *z0,
    };
    let start = params.pack(x0, z0);
    let problem = ReprojectionProblem {
        setup,
        camera,
        robot,
        views,
        params,
    };
    let report = lm::levenberg_marquardt(&problem, start, &lm_options());
    let (x, z) = problem.params.unpack(&report.x);
    let covariance = lm::covariance(&problem, &report).map(|c| problem.params.expand(c));
    let per_point = |cost: f64| {
        let m = report.num_residuals.max(2) as f64 / 2.0;
        (2.0 * cost / m).sqrt()
    };
    Refined {
        x,
        z,
        covariance,
        initial_rms: per_point(report.initial_cost),
        final_rms: per_point(report.cost),
        iterations: report.iterations,
        robot_corrections: Vec::new(),
    }
}

/// Refines `X` and `Z` on pose residuals `log(B_i^-1 Z^-1 A_i X)`, rotation divided by
/// `weight_rot_rad` and translation by `weight_trans_m` (the expected measurement noise). RMS
/// values are of the weighted residuals.
pub fn refine_poses(
    a: &[Isometry3],
    b: &[Isometry3],
    x0: &Isometry3,
    z0: &Isometry3,
    weight_rot_rad: f64,
    weight_trans_m: f64,
    fixed: Fixed,
) -> Refined {
    let params = Params {
        fixed,
        x0: *x0,
        z0: *z0,
    };
    let start = params.pack(x0, z0);
    let problem = PoseProblem {
        a,
        b,
        weight_rot_rad,
        weight_trans_m,
        params,
    };
    let report = lm::levenberg_marquardt(&problem, start, &lm_options());
    let (x, z) = problem.params.unpack(&report.x);
    let covariance = lm::covariance(&problem, &report).map(|c| problem.params.expand(c));
    let rms = |cost: f64| (2.0 * cost / report.num_residuals.max(1) as f64).sqrt();
    Refined {
        x,
        z,
        covariance,
        initial_rms: rms(report.initial_cost),
        final_rms: rms(report.cost),
        iterations: report.iterations,
        robot_corrections: Vec::new(),
    }
}

/// Noise model of [`refine_bundle`]: standard deviations of the corner pixels and of the robot
/// pose (per axis, in the TCP frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseModel {
    /// Corner noise per coordinate, pixels.
    pub pixel_sigma: f64,
    /// Robot rotation noise per axis, radians.
    pub robot_rotation_rad: f64,
    /// Robot translation noise per axis, metres.
    pub robot_translation_m: f64,
}

/// `A * (translation(v) * exp(w))`: a robot pose corrected in its own (TCP) frame, the model
/// of robot pose noise.
fn corrected(a: &Isometry3, d: &[f64]) -> Isometry3 {
    a * Isometry3::from_parts(
        nalgebra::Translation3::new(d[3], d[4], d[5]),
        nalgebra::UnitQuaternion::from_scaled_axis(nalgebra::Vector3::new(d[0], d[1], d[2])),
    )
}

struct BundleProblem<'a> {
    setup: Setup,
    camera: &'a CameraModel,
    robot: &'a [Isometry3],
    views: &'a [CornerView],
    params: Params,
    noise: NoiseModel,
}

impl BundleProblem<'_> {
    fn head(&self) -> usize {
        7 * (self.params.num() / 6)
    }
}

impl Problem for BundleProblem<'_> {
    fn num_params(&self) -> usize {
        self.params.num() + 6 * self.robot.len()
    }
    fn residuals(&self, v: &DVector<f64>, r: &mut Vec<f64>) {
        r.clear();
        let h = self.head();
        let (x, z) = self
            .params
            .unpack(&DVector::from_column_slice(&v.as_slice()[..h]));
        let deltas = &v.as_slice()[h..];
        let mut px = Vec::new();
        for (i, (a, view)) in self.robot.iter().zip(self.views).enumerate() {
            let d = &deltas[6 * i..6 * i + 6];
            let cft = predicted_camera_from_target(self.setup, &corrected(a, d), &x, &z);
            px.clear();
            push_reprojection(self.camera, &cft, &view.object, &view.image, &mut px);
            r.extend(px.iter().map(|e| e / self.noise.pixel_sigma));
            for k in 0..3 {
                r.push(d[k] / self.noise.robot_rotation_rad);
            }
            for k in 3..6 {
                r.push(d[k] / self.noise.robot_translation_m);
            }
        }
    }
    /// Central differences like the default, but a robot correction only moves its own image's
    /// residuals and its own prior: those columns are differenced on that image alone (the
    /// Jacobian is block sparse), which makes the cost linear instead of quadratic in the number
    /// of poses.
    fn jacobian(&self, v: &DVector<f64>, jac: &mut DMatrix<f64>) {
        let np = self.params.num();
        let n = self.num_params();
        let mut rp = Vec::new();
        let mut rm = Vec::new();
        self.residuals(v, &mut rp);
        let m = rp.len();
        if jac.nrows() != m || jac.ncols() != n {
            *jac = DMatrix::zeros(m, n);
        } else {
            jac.fill(0.0);
        }
        let step = 1e-6;
        for k in 0..np {
            let mut d = DVector::zeros(n);
            d[k] = step;
            self.residuals(&self.plus(v, &d), &mut rp);
            d[k] = -step;
            self.residuals(&self.plus(v, &d), &mut rm);
            for i in 0..m {
                jac[(i, k)] = (rp[i] - rm[i]) / (2.0 * step);
            }
        }
        let h = self.head();
        let (x, z) = self
            .params
            .unpack(&DVector::from_column_slice(&v.as_slice()[..h]));
        let deltas = &v.as_slice()[h..];
        let sig = [
            self.noise.robot_rotation_rad,
            self.noise.robot_rotation_rad,
            self.noise.robot_rotation_rad,
            self.noise.robot_translation_m,
            self.noise.robot_translation_m,
            self.noise.robot_translation_m,
        ];
        let mut row0 = 0;
        for (i, (a, view)) in self.robot.iter().zip(self.views).enumerate() {
            let rows = 2 * view.object.len();
            for c in 0..6 {
                let mut d: [f64; 6] = [0.0; 6];
                d.copy_from_slice(&deltas[6 * i..6 * i + 6]);
                d[c] += step;
                let cft = predicted_camera_from_target(self.setup, &corrected(a, &d), &x, &z);
                rp.clear();
                push_reprojection(self.camera, &cft, &view.object, &view.image, &mut rp);
                d[c] -= 2.0 * step;
                let cft = predicted_camera_from_target(self.setup, &corrected(a, &d), &x, &z);
                rm.clear();
                push_reprojection(self.camera, &cft, &view.object, &view.image, &mut rm);
                let col = np + 6 * i + c;
                for r in 0..rows {
                    jac[(row0 + r, col)] = (rp[r] - rm[r]) / (2.0 * step * self.noise.pixel_sigma);
                }
                jac[(row0 + rows + c, col)] = 1.0 / sig[c];
            }
            row0 += rows + 6;
        }
    }
    fn plus(&self, v: &DVector<f64>, d: &DVector<f64>) -> DVector<f64> {
        let h = self.head();
        let np = self.params.num();
        let head = self.params.plus(
            &DVector::from_column_slice(&v.as_slice()[..h]),
            &DVector::from_column_slice(&d.as_slice()[..np]),
        );
        let mut out: Vec<f64> = head.as_slice().to_vec();
        out.extend(
            v.as_slice()[h..]
                .iter()
                .zip(&d.as_slice()[np..])
                .map(|(a, b)| a + b),
        );
        DVector::from_vec(out)
    }
}

fn pixel_rms(
    setup: Setup,
    camera: &CameraModel,
    robot: &[Isometry3],
    views: &[CornerView],
    x: &Isometry3,
    z: &Isometry3,
) -> f64 {
    let mut r = Vec::new();
    for (a, view) in robot.iter().zip(views) {
        let cft = predicted_camera_from_target(setup, a, x, z);
        push_reprojection(camera, &cft, &view.object, &view.image, &mut r);
    }
    (r.iter().map(|v| v * v).sum::<f64>() / (r.len() / 2).max(1) as f64).sqrt()
}

/// Bundle adjustment of `X`, `Z` and a correction of every robot pose: minimises the corner
/// reprojection error (divided by `pixel_sigma`) plus the robot pose corrections (divided by
/// the robot noise), the maximum-likelihood estimate when both the corners and the robot poses
/// are noisy (Strobl & Hirzinger, "Optimal hand-eye calibration", IROS 2006, argue for such a
/// joint noise model). The covariance of `X`, `Z` is the marginal of the full problem, so it
/// includes the robot noise. RMS values are of the pixel residuals with the measured robot
/// poses. `start_corrections` warm-starts the robot corrections (e.g. from a previous solve on
/// more poses); `None` starts them at zero.
pub fn refine_bundle(
    setup: Setup,
    camera: &CameraModel,
    robot: &[Isometry3],
    views: &[CornerView],
    x0: &Isometry3,
    z0: &Isometry3,
    fixed: Fixed,
    noise: &NoiseModel,
    start_corrections: Option<&[[f64; 6]]>,
) -> Refined {
    let params = Params {
        fixed,
        x0: *x0,
        z0: *z0,
    };
    let mut start = params.pack(x0, z0).as_slice().to_vec();
    match start_corrections {
        Some(c) if c.len() == robot.len() => start.extend(c.iter().flatten()),
        _ => start.extend(std::iter::repeat_n(0.0, 6 * robot.len())),
    }
    let problem = BundleProblem {
        setup,
        camera,
        robot,
        views,
        params,
        noise: *noise,
    };
    // Relative cost tolerance 1e-10: the parameters are then within ~1e-5 standard deviations
    // of the optimum, and the dense normal equations of this larger problem are not rebuilt
    // dozens of times for nothing.
    let opts = lm::Options {
        cost_tolerance: 1e-10,
        ..lm_options()
    };
    let report = lm::levenberg_marquardt(&problem, DVector::from_vec(start), &opts);
    let h = problem.head();
    let (x, z) = problem
        .params
        .unpack(&DVector::from_column_slice(&report.x.as_slice()[..h]));
    let np = problem.params.num();
    let covariance = lm::covariance(&problem, &report)
        .map(|c| problem.params.expand(c.view((0, 0), (np, np)).into_owned()));
    Refined {
        x,
        z,
        covariance,
        initial_rms: pixel_rms(setup, camera, robot, views, x0, z0),
        final_rms: pixel_rms(setup, camera, robot, views, &x, &z),
        iterations: report.iterations,
        robot_corrections: report.x.as_slice()[h..]
            .chunks_exact(6)
            .map(|c| [c[0], c[1], c[2], c[3], c[4], c[5]])
            .collect(),
    }
}
