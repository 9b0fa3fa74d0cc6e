//! The SE(3) exponential map used to apply Gauss–Newton steps.
//!
//! A tangent vector is `xi = [omega; v]` (rotation first, radians; then translation, metres).
//! Steps are LEFT perturbations: `T <- exp(xi) * T`, so the Jacobian of a transformed point
//! `q = T p` is `d(exp(xi) q)/d xi = [ -[q]_x  I ]` at `xi = 0`
//! (Sola, Deray, Atchuthan, "A micro Lie theory for state estimation in robotics", 2018, eq. 172;
//! Barfoot, *State Estimation for Robotics*, 2017, §7.1.8).

use nalgebra::{Matrix3, Translation3, UnitQuaternion, Vector3, Vector6};
use partloc_core::Isometry3;

/// Skew-symmetric matrix `[w]_x` with `[w]_x v = w x v`.
pub fn skew(w: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}

/// `exp(xi)` for `xi = [omega; v]`: rotation `exp([omega]_x)` and translation `V(omega) v` with
/// `V = I + (1 - cos t)/t^2 W + (t - sin t)/t^3 W^2`, `W = [omega]_x`, `t = |omega|`
/// (Barfoot 2017, eq. 7.85; Taylor expansions below `t = 1e-5` avoid 0/0).
pub fn exp_se3(xi: &Vector6<f64>) -> Isometry3 {
    let omega = Vector3::new(xi[0], xi[1], xi[2]);
    let v = Vector3::new(xi[3], xi[4], xi[5]);
    let theta2 = omega.norm_squared();
    let theta = theta2.sqrt();
    let w = skew(&omega);
    let (a, b) = if theta < 1e-5 {
        (0.5 - theta2 / 24.0, 1.0 / 6.0 - theta2 / 120.0)
    } else {
        (
            (1.0 - theta.cos()) / theta2,
            (theta - theta.sin()) / (theta2 * theta),
        )
    };
    let vmat = Matrix3::identity() + w * a + w * w * b;
    Isometry3::from_parts(
        Translation3::from(vmat * v),
        UnitQuaternion::from_scaled_axis(omega),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point3;

    #[test]
    fn exp_matches_first_order_jacobian() {
        // exp(eps * xi) q  ~  q + eps * [-[q]_x I] xi
        let xi = Vector6::new(0.3, -0.2, 0.5, 0.1, 0.4, -0.3);
        let q = Point3::new(0.7, -1.1, 0.4);
        let eps = 1e-6;
        let moved = exp_se3(&(xi * eps)) * q;
        let omega = Vector3::new(xi[0], xi[1], xi[2]);
        let v = Vector3::new(xi[3], xi[4], xi[5]);
        let predicted = q.coords + eps * (-skew(&q.coords) * omega + v);
        assert!((moved.coords - predicted).norm() < 1e-11);
    }

    #[test]
    fn exp_of_pure_rotation_and_translation() {
        let t = exp_se3(&Vector6::new(0.0, 0.0, 0.0, 1.0, 2.0, 3.0));
        assert!((t.translation.vector - Vector3::new(1.0, 2.0, 3.0)).norm() < 1e-15);
        let r = exp_se3(&Vector6::new(0.0, 0.0, std::f64::consts::PI, 0.0, 0.0, 0.0));
        let p = r * Point3::new(1.0, 0.0, 0.0);
        assert!((p.coords - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn exp_is_a_one_parameter_group() {
        // exp(2 xi) = exp(xi) exp(xi): the screw motion composes with itself.
        let xi = Vector6::new(0.4, 0.1, -0.7, 0.2, -0.5, 0.9);
        let a = exp_se3(&(xi * 2.0));
        let b = exp_se3(&xi) * exp_se3(&xi);
        assert!(a.rotation.angle_to(&b.rotation) < 1e-12);
        assert!((a.translation.vector - b.translation.vector).norm() < 1e-12);
    }
}
