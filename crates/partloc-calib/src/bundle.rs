//! Levenberg–Marquardt over intrinsics, distortion and board poses with an analytic Jacobian
//! and the block structure of the normal equations.
//!
//! The Jacobian of a corner depends on the shared intrinsics (`p <= 12` parameters) and on its
//! own view's pose (6), so `J^T J = [[U, W], [W^T, V]]` with `V` block-diagonal (one 6x6 block per
//! view). Each step eliminates the poses with the Schur complement
//! `S = U - sum_i W_i V_i^-1 W_i^T` (Triggs et al., "Bundle adjustment — a modern synthesis",
//! 2000, §6.1), solves the small `p x p` system and back-substitutes the poses. Damping is
//! Marquardt's (scaled by the diagonal) with Nielsen's update of lambda (Madsen, Nielsen &
//! Tingleff, *Methods for non-linear least squares problems*, 2004, eq. 3.16).
//! Rotations are updated on the manifold: `R <- exp([delta]x) R`.

use nalgebra::{
    DMatrix, DVector, Matrix2, Matrix6, Point2, Point3, UnitQuaternion, Vector2, Vector3, Vector6,
};

/// Distortion `k1 k2 p1 p2 k3 k4 k5 k6` of a normalized point with its Jacobians: with respect
/// to the point (2x2) and to the eight coefficients (2x8, rows x_d, y_d).
pub(crate) fn distort_with_jacobians(
    k: &[f64; 8],
    x: f64,
    y: f64,
) -> (Vector2<f64>, Matrix2<f64>, [[f64; 8]; 2]) {
    let [k1, k2, p1, p2, k3, k4, k5, k6] = *k;
    let r2 = x * x + y * y;
    let r4 = r2 * r2;
    let r6 = r4 * r2;
    let num = 1.0 + k1 * r2 + k2 * r4 + k3 * r6;
    let den = 1.0 + k4 * r2 + k5 * r4 + k6 * r6;
    let rad = num / den;
    let dnum = k1 + 2.0 * k2 * r2 + 3.0 * k3 * r4;
    let dden = k4 + 2.0 * k5 * r2 + 3.0 * k6 * r4;
    let drad = (dnum * den - num * dden) / (den * den);
    let xd = x * rad + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
    let yd = y * rad + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
    let jxy = Matrix2::new(
        rad + 2.0 * x * x * drad + 2.0 * p1 * y + 6.0 * p2 * x,
        2.0 * x * y * drad + 2.0 * p1 * x + 2.0 * p2 * y,
        2.0 * x * y * drad + 2.0 * p1 * x + 2.0 * p2 * y,
        rad + 2.0 * y * y * drad + 6.0 * p1 * y + 2.0 * p2 * x,
    );
    let inv_den = 1.0 / den;
    let nd2 = num * inv_den * inv_den;
    let jk = [
        [
            x * r2 * inv_den,
            x * r4 * inv_den,
            2.0 * x * y,
            r2 + 2.0 * x * x,
            x * r6 * inv_den,
            -x * r2 * nd2,
            -x * r4 * nd2,
            -x * r6 * nd2,
        ],
        [
            y * r2 * inv_den,
            y * r4 * inv_den,
            r2 + 2.0 * y * y,
            2.0 * x * y,
            y * r6 * inv_den,
            -y * r2 * nd2,
            -y * r4 * nd2,
            -y * r6 * nd2,
        ],
    ];
    (Vector2::new(xd, yd), jxy, jk)
}

/// Intrinsics, distortion and the poses of every view.
#[derive(Debug, Clone)]
pub(crate) struct State {
    /// fx, fy, cx, cy.
    pub k: [f64; 4],
    /// k1 k2 p1 p2 k3 k4 k5 k6.
    pub dist: [f64; 8],
    /// camera_from_board rotation of each view.
    pub rot: Vec<UnitQuaternion<f64>>,
    /// camera_from_board translation of each view.
    pub trans: Vec<Vector3<f64>>,
}

/// Observations of one view: board point and measured pixel.
pub(crate) type ViewObs = Vec<(Point3<f64>, Point2<f64>)>;

/// Projects a board point of view `i`.
pub(crate) fn project(s: &State, i: usize, p: &Point3<f64>) -> Option<Point2<f64>> {
    let pc = s.rot[i] * p.coords + s.trans[i];
    if pc.z <= 1e-9 {
        return None;
    }
    let (d, _, _) = distort_with_jacobians(&s.dist, pc.x / pc.z, pc.y / pc.z);
    Some(Point2::new(s.k[0] * d.x + s.k[2], s.k[1] * d.y + s.k[3]))
}

/// Sum of squared residuals; infinite when a point falls behind the camera.
pub(crate) fn cost(s: &State, views: &[ViewObs]) -> f64 {
    let mut c = 0.0;
    for (i, v) in views.iter().enumerate() {
        for (p, m) in v {
            match project(s, i, p) {
                Some(q) => c += (q - m).norm_squared(),
                None => return f64::INFINITY,
            }
        }
    }
    c
}

/// Normal equations of the current state.
struct Normal {
    u: DMatrix<f64>,
    gu: DVector<f64>,
    w: Vec<DMatrix<f64>>,
    v: Vec<Matrix6<f64>>,
    gv: Vec<Vector6<f64>>,
}

fn skew(a: &Vector3<f64>) -> nalgebra::Matrix3<f64> {
    nalgebra::Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// Jacobian rows of one observation: (residual, d r / d intrinsics (2 x p), d r / d pose (2 x 6)).
fn observation_jacobian(
    s: &State,
    free: &[usize],
    i: usize,
    p: &Point3<f64>,
    m: &Point2<f64>,
) -> (Vector2<f64>, DMatrix<f64>, nalgebra::Matrix2x6<f64>) {
    let rp = s.rot[i] * p.coords;
    let pc = rp + s.trans[i];
    let iz = 1.0 / pc.z;
    let (x, y) = (pc.x * iz, pc.y * iz);
    let (d, jd, jk) = distort_with_jacobians(&s.dist, x, y);
    let [fx, fy, cx, cy] = s.k;
    let r = Vector2::new(fx * d.x + cx - m.x, fy * d.y + cy - m.y);
    let a = Matrix2::new(fx, 0.0, 0.0, fy) * jd;
    let proj = nalgebra::Matrix2x3::new(iz, 0.0, -x * iz, 0.0, iz, -y * iz);
    let ap = a * proj;
    let mut jp = nalgebra::Matrix2x6::zeros();
    jp.fixed_view_mut::<2, 3>(0, 0)
        .copy_from(&(ap * (-skew(&rp))));
    jp.fixed_view_mut::<2, 3>(0, 3).copy_from(&ap);
    let np = 4 + free.len();
    let mut ji = DMatrix::zeros(2, np);
    ji[(0, 0)] = d.x;
    ji[(1, 1)] = d.y;
    ji[(0, 2)] = 1.0;
    ji[(1, 3)] = 1.0;
    for (c, &f) in free.iter().enumerate() {
        ji[(0, 4 + c)] = fx * jk[0][f];
        ji[(1, 4 + c)] = fy * jk[1][f];
    }
    (r, ji, jp)
}

fn normal_equations(s: &State, views: &[ViewObs], free: &[usize]) -> Normal {
    let np = 4 + free.len();
    let mut u = DMatrix::zeros(np, np);
    let mut gu = DVector::zeros(np);
    let mut w = Vec::with_capacity(views.len());
    let mut v = Vec::with_capacity(views.len());
    let mut gv = Vec::with_capacity(views.len());
    for (i, obs) in views.iter().enumerate() {
        let mut wi = DMatrix::zeros(np, 6);
        let mut vi = Matrix6::zeros();
        let mut gi = Vector6::zeros();
        for (p, m) in obs {
            let (r, ji, jp) = observation_jacobian(s, free, i, p, m);
            u += ji.tr_mul(&ji);
            gu += ji.tr_mul(&r);
            wi += ji.tr_mul(&jp);
            vi += jp.tr_mul(&jp);
            gi += jp.tr_mul(&r);
        }
        w.push(wi);
        v.push(vi);
        gv.push(gi);
    }
    Normal { u, gu, w, v, gv }
}

/// Solves the damped system by the Schur complement; `None` when singular.
fn damped_step(n: &Normal, lambda: f64) -> Option<(DVector<f64>, Vec<Vector6<f64>>)> {
    let np = n.u.nrows();
    let mut s = n.u.clone();
    for k in 0..np {
        s[(k, k)] += lambda * n.u[(k, k)].max(1e-9);
    }
    let mut rhs = -n.gu.clone();
    let mut vinv = Vec::with_capacity(n.v.len());
    for i in 0..n.v.len() {
        let mut vd = n.v[i];
        for k in 0..6 {
            vd[(k, k)] += lambda * n.v[i][(k, k)].max(1e-9);
        }
        let vi = vd.cholesky()?.inverse();
        let wv = &n.w[i] * nalgebra::DMatrix::from_column_slice(6, 6, vi.as_slice());
        s -= &wv * n.w[i].transpose();
        rhs += &wv * DVector::from_column_slice(n.gv[i].as_slice());
        vinv.push(vi);
    }
    let du = s.cholesky()?.solve(&rhs);
    let mut dp = Vec::with_capacity(n.v.len());
    for i in 0..n.v.len() {
        let wtdu = n.w[i].tr_mul(&du);
        let wtdu = Vector6::from_column_slice(wtdu.as_slice());
        dp.push(vinv[i] * (-n.gv[i] - wtdu));
    }
    Some((du, dp))
}

fn apply(s: &State, free: &[usize], du: &DVector<f64>, dp: &[Vector6<f64>]) -> State {
    let mut out = s.clone();
    for k in 0..4 {
        out.k[k] += du[k];
    }
    for (c, &f) in free.iter().enumerate() {
        out.dist[f] += du[4 + c];
    }
    for (i, d) in dp.iter().enumerate() {
        let dw = Vector3::new(d[0], d[1], d[2]);
        let dt = Vector3::new(d[3], d[4], d[5]);
        // Left perturbation: R' = exp(dw) R, and t' = t + dt (d Xc / d dw = -[R X]x).
        out.rot[i] = UnitQuaternion::from_scaled_axis(dw) * s.rot[i];
        out.trans[i] = s.trans[i] + dt;
    }
    out
}

/// Outcome of a bundle solve.
#[derive(Debug, Clone)]
pub(crate) struct Solution {
    pub state: State,
    /// Sum of squared residuals.
    #[allow(dead_code)]
    pub ssr: f64,
    pub iterations: usize,
    pub converged: bool,
    /// Covariance of the intrinsics block (fx fy cx cy, free coefficients); `None` if singular.
    pub intrinsics_cov: Option<DMatrix<f64>>,
    /// Standard deviations of each pose (rotation vector rad, translation m).
    pub pose_std: Vec<Option<[f64; 6]>>,
}

/// Minimizes the reprojection error from `init`.
pub(crate) fn solve(
    init: State,
    views: &[ViewObs],
    free: &[usize],
    max_iterations: usize,
) -> Solution {
    let mut s = init;
    let mut c = cost(&s, views);
    let mut lambda = 1e-3;
    let mut nu = 2.0;
    let mut iterations = 0;
    let mut converged = false;
    let mut n = normal_equations(&s, views, free);
    while iterations < max_iterations && c.is_finite() {
        iterations += 1;
        let Some((du, dp)) = damped_step(&n, lambda) else {
            lambda *= nu;
            nu *= 2.0;
            if lambda > 1e16 {
                break;
            }
            continue;
        };
        let trial = apply(&s, free, &du, &dp);
        let ct = cost(&trial, views);
        // Predicted decrease of the linear model (the 1/2 of the cost convention cancels).
        let mut pred = -2.0 * du.dot(&n.gu);
        for i in 0..dp.len() {
            pred -= 2.0 * dp[i].dot(&n.gv[i]);
        }
        let quad = {
            let mut q = (du.transpose() * &n.u * &du)[(0, 0)];
            for i in 0..dp.len() {
                let wd = n.w[i].tr_mul(&du);
                q += 2.0 * Vector6::from_column_slice(wd.as_slice()).dot(&dp[i]);
                q += (dp[i].transpose() * n.v[i] * dp[i])[(0, 0)];
            }
            q
        };
        pred -= quad;
        if ct.is_finite() && ct < c {
            let rho = (c - ct) / pred.max(1e-300);
            let rel = (c - ct) / c.max(1e-300);
            s = trial;
            c = ct;
            lambda *= (1.0f64 / 3.0).max(1.0 - (2.0 * rho - 1.0).powi(3));
            nu = 2.0;
            n = normal_equations(&s, views, free);
            if rel < 1e-12 {
                converged = true;
                break;
            }
        } else {
            lambda *= nu;
            nu *= 2.0;
            let step: f64 = du.norm() + dp.iter().map(|d| d.norm()).sum::<f64>();
            if step < 1e-14 || lambda > 1e16 {
                converged = true;
                break;
            }
        }
        let g =
            n.gu.amax()
                .max(n.gv.iter().map(|g| g.amax()).fold(0.0, f64::max));
        if g < 1e-12 {
            converged = true;
            break;
        }
    }
    let (intrinsics_cov, pose_std) = covariance(&n, c, views);
    Solution {
        state: s,
        ssr: c,
        iterations,
        converged,
        intrinsics_cov,
        pose_std,
    }
}

/// Covariance `s^2 (J^T J)^-1` of the intrinsics block and of each pose, via the Schur complement
/// (`s^2 = SSR / (m - n)`).
fn covariance(
    n: &Normal,
    ssr: f64,
    views: &[ViewObs],
) -> (Option<DMatrix<f64>>, Vec<Option<[f64; 6]>>) {
    let m: usize = views.iter().map(|v| 2 * v.len()).sum();
    let np = n.u.nrows() + 6 * views.len();
    let none = (None, vec![None; views.len()]);
    if m <= np {
        return none;
    }
    let s2 = ssr / (m - np) as f64;
    let mut s = n.u.clone();
    let mut vinv = Vec::with_capacity(n.v.len());
    for i in 0..n.v.len() {
        let Some(ch) = n.v[i].cholesky() else {
            return none;
        };
        let vi = ch.inverse();
        let wv = &n.w[i] * DMatrix::from_column_slice(6, 6, vi.as_slice());
        s -= &wv * n.w[i].transpose();
        vinv.push(vi);
    }
    let Some(sinv) = s.cholesky().map(|c| c.inverse()) else {
        return none;
    };
    let pose_std = (0..n.v.len())
        .map(|i| {
            let vi = DMatrix::from_column_slice(6, 6, vinv[i].as_slice());
            let a = &vi * n.w[i].transpose(); // V^-1 W^T, 6 x p
            let c = &vi + &a * &sinv * a.transpose();
            let mut out = [0.0; 6];
            for (k, o) in out.iter_mut().enumerate() {
                *o = (c[(k, k)] * s2).max(0.0).sqrt();
            }
            Some(out)
        })
        .collect();
    (Some(sinv * s2), pose_std)
}

#[cfg(test)]
mod tests {
    use super::*;
    use partloc_core::camera::{CameraModel, DistortionModel};
    use proptest::prelude::*;

    fn coefs() -> [f64; 8] {
        [0.1, -0.2, 0.003, -0.002, 0.05, 0.01, -0.02, 0.03]
    }

    proptest! {
        #[test]
        fn distortion_matches_core_and_its_jacobians_match_finite_differences(
            x in -0.7f64..0.7, y in -0.6f64..0.6) {
            let k = coefs();
            let cam = CameraModel {
                width: 640, height: 480, fx: 1.0, fy: 1.0, cx: 0.0, cy: 0.0,
                model: DistortionModel::RationalPolynomial, distortion: k.to_vec(),
            };
            let (d, jxy, jk) = distort_with_jacobians(&k, x, y);
            prop_assert!((d - cam.distort(Vector2::new(x, y))).norm() < 1e-14);
            prop_assert!((jxy - cam.distort_jacobian(Vector2::new(x, y))).norm() < 1e-12);
            let h = 1e-6;
            for c in 0..8 {
                let (mut kp, mut km) = (k, k);
                kp[c] += h;
                km[c] -= h;
                let fd = (distort_with_jacobians(&kp, x, y).0 - distort_with_jacobians(&km, x, y).0) / (2.0 * h);
                prop_assert!((fd.x - jk[0][c]).abs() < 1e-7 && (fd.y - jk[1][c]).abs() < 1e-7);
            }
        }
    }

    #[test]
    fn pose_and_intrinsic_jacobians_match_finite_differences() {
        let s = State {
            k: [600.0, 610.0, 320.0, 240.0],
            dist: coefs(),
            rot: vec![UnitQuaternion::from_scaled_axis(Vector3::new(
                0.3, -0.2, 0.1,
            ))],
            trans: vec![Vector3::new(-0.05, 0.02, 0.5)],
        };
        let free: Vec<usize> = (0..8).collect();
        let p = Point3::new(0.03, 0.07, 0.0);
        let m = Point2::new(300.0, 250.0);
        let (r0, ji, jp) = observation_jacobian(&s, &free, 0, &p, &m);
        let res = |st: &State| project(st, 0, &p).unwrap() - m;
        assert!((res(&s) - r0).norm() < 1e-9);
        let h = 1e-7;
        for c in 0..12 {
            let mut du = DVector::zeros(12);
            du[c] = h;
            let plus = apply(&s, &free, &du, &[Vector6::zeros()]);
            du[c] = -h;
            let minus = apply(&s, &free, &du, &[Vector6::zeros()]);
            let fd = (res(&plus) - res(&minus)) / (2.0 * h);
            let an = Vector2::new(ji[(0, c)], ji[(1, c)]);
            assert!(
                (fd - an).norm() < 1e-4 * (1.0 + an.norm()),
                "intrinsic {c}: {fd} vs {an}"
            );
        }
        for c in 0..6 {
            let mut d = Vector6::zeros();
            d[c] = h;
            let plus = apply(&s, &free, &DVector::zeros(12), &[d]);
            d[c] = -h;
            let minus = apply(&s, &free, &DVector::zeros(12), &[d]);
            let fd = (res(&plus) - res(&minus)) / (2.0 * h);
            let an = Vector2::new(jp[(0, c)], jp[(1, c)]);
            assert!(
                (fd - an).norm() < 1e-4 * (1.0 + an.norm()),
                "pose {c}: {fd} vs {an}"
            );
        }
    }
}
