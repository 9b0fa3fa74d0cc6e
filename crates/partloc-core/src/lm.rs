//! Levenberg–Marquardt for small dense nonlinear least squares.
//!
//! Minimises `1/2 |r(x)|^2` with Marquardt's diagonal scaling (Marquardt 1963; Nocedal & Wright,
//! *Numerical Optimization*, 2nd ed., §10.3). Parameters may live on a manifold: the problem's
//! [`Problem::plus`] maps a tangent step `delta` to new parameters (for rotations, a left
//! multiplication by `exp(delta)`), and the Jacobian is taken with respect to `delta` at zero.

use nalgebra::{DMatrix, DVector};

/// A nonlinear least-squares problem.
pub trait Problem {
    /// Dimension of the tangent space (number of free parameters).
    fn num_params(&self) -> usize;

    /// Writes the residual vector at `x` into `r` (its length is fixed for a problem).
    fn residuals(&self, x: &DVector<f64>, r: &mut Vec<f64>);

    /// Applies a tangent step. Default: `x + delta`.
    fn plus(&self, x: &DVector<f64>, delta: &DVector<f64>) -> DVector<f64> {
        x + delta
    }

    /// Jacobian `d r(plus(x, delta)) / d delta` at `delta = 0`, rows = residuals.
    /// Default: central finite differences.
    fn jacobian(&self, x: &DVector<f64>, jac: &mut DMatrix<f64>) {
        let n = self.num_params();
        let mut rp = Vec::new();
        let mut rm = Vec::new();
        self.residuals(x, &mut rp);
        let m = rp.len();
        if jac.nrows() != m || jac.ncols() != n {
            *jac = DMatrix::zeros(m, n);
        }
        for k in 0..n {
            let scale = x.get(k).map_or(1.0, |v| v.abs().max(1.0));
            let h = 1e-6 * scale;
            let mut d = DVector::zeros(n);
            d[k] = h;
            self.residuals(&self.plus(x, &d), &mut rp);
            d[k] = -h;
            self.residuals(&self.plus(x, &d), &mut rm);
            for i in 0..m {
                jac[(i, k)] = (rp[i] - rm[i]) / (2.0 * h);
            }
        }
    }
}

/// Stopping rules.
#[derive(Debug, Clone, Copy)]
pub struct Options {
    /// Maximum number of accepted or rejected iterations.
    pub max_iterations: usize,
    /// Stop when the relative cost decrease of an accepted step is below this.
    pub cost_tolerance: f64,
    /// Stop when the step is below this relative to the parameter norm.
    pub step_tolerance: f64,
    /// Stop when the max-norm of the gradient is below this.
    pub gradient_tolerance: f64,
    /// Initial damping relative to the largest diagonal entry of `J^T J`.
    pub initial_damping: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            max_iterations: 100,
            cost_tolerance: 1e-15,
            step_tolerance: 1e-15,
            gradient_tolerance: 1e-14,
            initial_damping: 1e-4,
        }
    }
}

/// Why the solver stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Termination {
    /// Cost decrease below tolerance.
    CostConverged,
    /// Step below tolerance.
    StepConverged,
    /// Gradient below tolerance.
    GradientConverged,
    /// Iteration limit.
    MaxIterations,
    /// Residuals became non-finite or the normal equations are singular.
    NumericalFailure,
}

/// Outcome of a solve.
#[derive(Debug, Clone)]
pub struct Report {
    /// Final parameters.
    pub x: DVector<f64>,
    /// Final cost `1/2 |r|^2`.
    pub cost: f64,
    /// Initial cost.
    pub initial_cost: f64,
    /// Number of iterations.
    pub iterations: usize,
    /// Number of residuals.
    pub num_residuals: usize,
    /// Stopping reason.
    pub termination: Termination,
}

impl Report {
    /// True unless the solver failed numerically.
    pub fn succeeded(&self) -> bool {
        self.termination != Termination::NumericalFailure
    }

    /// Root mean square of the residuals.
    pub fn rms(&self) -> f64 {
        if self.num_residuals == 0 {
            0.0
        } else {
            (2.0 * self.cost / self.num_residuals as f64).sqrt()
        }
    }
}

fn half_sq(r: &[f64]) -> f64 {
    0.5 * r.iter().map(|v| v * v).sum::<f64>()
}

/// Solves the problem from `x0`.
pub fn levenberg_marquardt<P: Problem>(problem: &P, x0: DVector<f64>, opts: &Options) -> Report {
    let n = problem.num_params();
    let mut x = x0;
    let mut r = Vec::new();
    problem.residuals(&x, &mut r);
    let m = r.len();
    let mut cost = half_sq(&r);
    let initial_cost = cost;
    let mut jac = DMatrix::zeros(m, n);
    let mut lambda = -1.0;
    let mut nu = 2.0;
    let mut termination = Termination::MaxIterations;
    let mut iterations = 0;
    if !cost.is_finite() {
        return Report {
            x,
            cost,
            initial_cost,
            iterations,
            num_residuals: m,
            termination: Termination::NumericalFailure,
        };
    }
    let mut need_jacobian = true;
    let mut jtj = DMatrix::zeros(n, n);
    let mut g = DVector::zeros(n);
    let mut r_trial = Vec::new();
    while iterations < opts.max_iterations {
        iterations += 1;
        if need_jacobian {
            problem.jacobian(&x, &mut jac);
            let rv = DVector::from_column_slice(&r);
            jtj = jac.tr_mul(&jac);
            g = jac.tr_mul(&rv);
            need_jacobian = false;
            if g.amax() < opts.gradient_tolerance {
                termination = Termination::GradientConverged;
                break;
            }
            if lambda < 0.0 {
                let max_diag = (0..n).map(|i| jtj[(i, i)]).fold(0.0, f64::max);
                lambda = opts.initial_damping * max_diag.max(1e-12);
            }
        }
        let mut a = jtj.clone();
        for i in 0..n {
            // Marquardt scaling: damp each parameter by its own curvature.
            a[(i, i)] += lambda * jtj[(i, i)].max(1e-12);
        }
        let Some(chol) = a.cholesky() else {
            lambda *= nu;
            nu *= 2.0;
            if !lambda.is_finite() || lambda > 1e32 {
                termination = Termination::NumericalFailure;
                break;
            }
            continue;
        };
        let delta = -chol.solve(&g);
        let x_trial = problem.plus(&x, &delta);
        problem.residuals(&x_trial, &mut r_trial);
        let cost_trial = half_sq(&r_trial);
        // Gain ratio: actual over predicted decrease.
        let predicted = -(delta.dot(&g) + 0.5 * delta.dot(&(&jtj * &delta)));
        let rho = (cost - cost_trial) / predicted.max(1e-300);
        if cost_trial.is_finite() && cost_trial < cost {
            let rel = (cost - cost_trial) / cost.max(1e-300);
            let step_small = delta.norm() <= opts.step_tolerance * (x.norm() + opts.step_tolerance);
            x = x_trial;
            std::mem::swap(&mut r, &mut r_trial);
            cost = cost_trial;
            need_jacobian = true;
            lambda *= (1.0_f64 / 3.0).max(1.0 - (2.0 * rho - 1.0).powi(3));
            nu = 2.0;
            if rel < opts.cost_tolerance {
                termination = Termination::CostConverged;
                break;
            }
            if step_small {
                termination = Termination::StepConverged;
                break;
            }
        } else {
            lambda *= nu;
            nu *= 2.0;
            if delta.norm() <= opts.step_tolerance * (x.norm() + opts.step_tolerance) {
                termination = Termination::StepConverged;
                break;
            }
            if !lambda.is_finite() || lambda > 1e32 {
                termination = Termination::StepConverged;
                break;
            }
        }
    }
    Report {
        x,
        cost,
        initial_cost,
        iterations,
        num_residuals: m,
        termination,
    }
}

/// Covariance of the parameters at a solution: `(J^T J)^-1 * s^2` with the residual variance
/// `s^2 = 2 cost / (m - n)`. `None` when `J^T J` is singular or `m <= n`.
pub fn covariance<P: Problem>(problem: &P, report: &Report) -> Option<DMatrix<f64>> {
    let n = problem.num_params();
    let m = report.num_residuals;
    if m <= n {
        return None;
    }
    let mut jac = DMatrix::zeros(m, n);
    problem.jacobian(&report.x, &mut jac);
    let jtj = jac.tr_mul(&jac);
    let inv = jtj.cholesky()?.inverse();
    let s2 = 2.0 * report.cost / (m - n) as f64;
    Some(inv * s2)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rosenbrock as least squares: r = [10 (y - x^2), 1 - x].
    struct Rosenbrock;
    impl Problem for Rosenbrock {
        fn num_params(&self) -> usize {
            2
        }
        fn residuals(&self, x: &DVector<f64>, r: &mut Vec<f64>) {
            r.clear();
            r.push(10.0 * (x[1] - x[0] * x[0]));
            r.push(1.0 - x[0]);
        }
    }

    #[test]
    fn solves_rosenbrock() {
        let rep = levenberg_marquardt(
            &Rosenbrock,
            DVector::from_vec(vec![-1.2, 1.0]),
            &Options::default(),
        );
        assert!(rep.succeeded());
        assert!((rep.x[0] - 1.0).abs() < 1e-9, "{:?}", rep);
        assert!((rep.x[1] - 1.0).abs() < 1e-9);
    }

    /// Exponential fit y = a exp(b t) with known noise-free data.
    struct ExpFit {
        t: Vec<f64>,
        y: Vec<f64>,
    }
    impl Problem for ExpFit {
        fn num_params(&self) -> usize {
            2
        }
        fn residuals(&self, x: &DVector<f64>, r: &mut Vec<f64>) {
            r.clear();
            for (t, y) in self.t.iter().zip(&self.y) {
                r.push(x[0] * (x[1] * t).exp() - y);
            }
        }
    }

    #[test]
    fn recovers_exact_parameters_and_covariance_is_finite() {
        let t: Vec<f64> = (0..20).map(|i| i as f64 * 0.1).collect();
        let y: Vec<f64> = t.iter().map(|t| 2.5 * (-1.3 * t).exp()).collect();
        let p = ExpFit { t, y };
        let rep = levenberg_marquardt(&p, DVector::from_vec(vec![1.0, 0.0]), &Options::default());
        assert!((rep.x[0] - 2.5).abs() < 1e-10);
        assert!((rep.x[1] + 1.3).abs() < 1e-10);
        let cov = covariance(&p, &rep).unwrap();
        assert!(cov.iter().all(|v| v.is_finite()));
    }
}
