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
    }
}
