//! Closed-form eigen-decomposition of a symmetric 3x3 matrix in `f64`.
//!
//! Eigenvalues by the trigonometric solution of the characteristic cubic (O. K. Smith,
//! "Eigenvalues of a symmetric 3x3 matrix", CACM 4(4), 1961); eigenvectors by the robust
//! construction of D. Eberly ("A Robust Eigensolver for 3x3 Symmetric Matrices", Geometric
//! Tools, 2014): the eigenvector of the best-separated eigenvalue from the largest cross product
//! of two rows of `A - lambda I`, the second one by solving a 2x2 problem in the orthogonal
//! complement, the third as a cross product. The matrix is scaled by its largest entry first, so
//! neither tiny nor huge covariances lose precision; the result is orthonormal even for
//! repeated eigenvalues.

use nalgebra::{Matrix3, Vector3};

/// Eigenvalues ascending and the matching unit eigenvectors (right-handed basis).
#[derive(Debug, Clone, Copy)]
pub struct SymEigen3 {
    /// Eigenvalues, `values[0] <= values[1] <= values[2]`.
    pub values: [f64; 3],
    /// `vectors[i]` belongs to `values[i]`.
    pub vectors: [Vector3<f64>; 3],
}

fn any_unit_orthogonal(v: &Vector3<f64>) -> Vector3<f64> {
    // Drop the smallest component of v to build a well-conditioned orthogonal vector.
    let u = if v.x.abs() > v.y.abs() {
        Vector3::new(-v.z, 0.0, v.x)
    } else {
        Vector3::new(0.0, v.z, -v.y)
    };
    let n = u.norm();
    if n > 0.0 { u / n } else { Vector3::x() }
}

/// Eigenvector of `a` for `eval` when `eval` is a simple (well-separated) eigenvalue.
fn eigenvector_simple(a: &Matrix3<f64>, eval: f64) -> Vector3<f64> {
    let r0 = Vector3::new(a[(0, 0)] - eval, a[(0, 1)], a[(0, 2)]);
    let r1 = Vector3::new(a[(0, 1)], a[(1, 1)] - eval, a[(1, 2)]);
    let r2 = Vector3::new(a[(0, 2)], a[(1, 2)], a[(2, 2)] - eval);
    let c01 = r0.cross(&r1);
    let c02 = r0.cross(&r2);
    let c12 = r1.cross(&r2);
    let (d01, d02, d12) = (c01.norm_squared(), c02.norm_squared(), c12.norm_squared());
    let (best, d) = if d01 >= d02 && d01 >= d12 {
        (c01, d01)
    } else if d02 >= d12 {
        (c02, d02)
    } else {
        (c12, d12)
    };
    if d > 0.0 {
        best / d.sqrt()
    } else {
        // A - eval I has rank <= 1: any vector orthogonal to a nonzero row works.
        let r = if r0.norm_squared() >= r1.norm_squared() && r0.norm_squared() >= r2.norm_squared()
        {
            r0
        } else if r1.norm_squared() >= r2.norm_squared() {
            r1
        } else {
            r2
        };
        if r.norm_squared() > 0.0 {
            any_unit_orthogonal(&r)
        } else {
            Vector3::z()
        }
    }
}

/// Eigenvector for `eval` orthogonal to the known unit eigenvector `v0`.
fn eigenvector_in_complement(a: &Matrix3<f64>, v0: &Vector3<f64>, eval: f64) -> Vector3<f64> {
    let u = any_unit_orthogonal(v0);
    let v = v0.cross(&u);
    let au = a * u;
    let av = a * v;
    let mut m00 = u.dot(&au) - eval;
    let mut m01 = u.dot(&av);
    let mut m11 = v.dot(&av) - eval;
    let (a00, a01, a11) = (m00.abs(), m01.abs(), m11.abs());
    // Null vector (x, y) of the 2x2 matrix [[m00, m01], [m01, m11]] from its larger row.
    if a00 >= a11 {
        let max_abs = a00.max(a01);
        if max_abs > 0.0 {
            if a00 >= a01 {
                m01 /= m00;
                m00 = 1.0 / (1.0 + m01 * m01).sqrt();
                m01 *= m00;
            } else {
                m00 /= m01;
                m01 = 1.0 / (1.0 + m00 * m00).sqrt();
                m00 *= m01;
            }
            m01 * u - m00 * v
        } else {
            u
        }
    } else {
        let max_abs = a11.max(a01);
        if max_abs > 0.0 {
            if a11 >= a01 {
                m01 /= m11;
                m11 = 1.0 / (1.0 + m01 * m01).sqrt();
                m01 *= m11;
            } else {
                m11 /= m01;
                m01 = 1.0 / (1.0 + m11 * m11).sqrt();
                m11 *= m01;
            }
            m11 * u - m01 * v
        } else {
            u
        }
    }
}

/// Eigen-decomposition of the symmetric matrix `a` (only the upper triangle is read).
pub fn sym_eigen3(a: &Matrix3<f64>) -> SymEigen3 {
    let mut s = *a;
    s[(1, 0)] = s[(0, 1)];
    s[(2, 0)] = s[(0, 2)];
    s[(2, 1)] = s[(1, 2)];
    let scale = s.amax();
    if !(scale.is_finite() && scale > 0.0) {
        // Zero (or non-finite) matrix: every vector is an eigenvector.
        let v = if scale == 0.0 { 0.0 } else { f64::NAN };
        return SymEigen3 {
            values: [v; 3],
            vectors: [Vector3::x(), Vector3::y(), Vector3::z()],
        };
    }
    let m = s / scale;
    let q = m.trace() / 3.0;
    let b = m - Matrix3::identity() * q;
    let p2 = (b[(0, 0)] * b[(0, 0)]
        + b[(1, 1)] * b[(1, 1)]
        + b[(2, 2)] * b[(2, 2)]
        + 2.0 * (b[(0, 1)] * b[(0, 1)] + b[(0, 2)] * b[(0, 2)] + b[(1, 2)] * b[(1, 2)]))
        / 6.0;
    let p = p2.sqrt();
    if p == 0.0 {
        // Multiple of the identity.
        let v = q * scale;
        return SymEigen3 {
            values: [v; 3],
            vectors: [Vector3::x(), Vector3::y(), Vector3::z()],
        };
    }
    let half_det = (b / p).determinant() * 0.5;
    let half_det = half_det.clamp(-1.0, 1.0);
    let phi = half_det.acos() / 3.0;
    let two_pi_3 = 2.0 * std::f64::consts::PI / 3.0;
    let e_max = q + 2.0 * p * phi.cos();
    let e_min = q + 2.0 * p * (phi + two_pi_3).cos();
    let e_mid = 3.0 * q - e_max - e_min;
    let (v_min, v_mid, v_max);
    if half_det >= 0.0 {
        // e_max is the best separated.
        v_max = eigenvector_simple(&m, e_max);
        v_mid = eigenvector_in_complement(&m, &v_max, e_mid);
        v_min = v_mid.cross(&v_max);
    } else {
        v_min = eigenvector_simple(&m, e_min);
        v_mid = eigenvector_in_complement(&m, &v_min, e_mid);
        v_max = v_min.cross(&v_mid);
    }
    // The cubic's roots lose up to half the digits near repeated eigenvalues (acos near +-1);
    // Rayleigh quotients of the (accurate) eigenvectors restore full precision.
    let rq = |v: &Vector3<f64>| v.dot(&(m * v)) * scale;
    let mut values = [rq(&v_min), rq(&v_mid), rq(&v_max)];
    // Keep the order even where rounding swaps (nearly) equal values.
    values[1] = values[1].max(values[0]);
    values[2] = values[2].max(values[1]);
    SymEigen3 {
        values,
        vectors: [v_min, v_mid, v_max],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Rotation3;
    use proptest::prelude::*;

    fn check(a: &Matrix3<f64>, tol: f64) {
        let e = sym_eigen3(a);
        assert!(e.values[0] <= e.values[1] + tol && e.values[1] <= e.values[2] + tol);
        let scale = a.amax().max(1e-300);
        for i in 0..3 {
            let v = e.vectors[i];
            assert!((v.norm() - 1.0).abs() < 1e-9, "unit {v}");
            let r = a * v - v * e.values[i];
            assert!(r.norm() <= tol * scale, "residual {} for {a}", r.norm());
        }
        for i in 0..3 {
            for j in (i + 1)..3 {
                assert!(e.vectors[i].dot(&e.vectors[j]).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn diagonal_and_repeated() {
        check(&Matrix3::from_diagonal(&Vector3::new(3.0, 1.0, 2.0)), 1e-12);
        check(&Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 2.0)), 1e-12);
        check(&Matrix3::from_diagonal(&Vector3::new(0.0, 1.0, 1.0)), 1e-12);
        check(&Matrix3::identity(), 1e-12);
        let e = sym_eigen3(&Matrix3::from_diagonal(&Vector3::new(5.0, 1e-9, 2.0)));
        assert!((e.vectors[0].y.abs() - 1.0).abs() < 1e-12);
        let z = sym_eigen3(&Matrix3::zeros());
        assert_eq!(z.values, [0.0; 3]);
    }

    #[test]
    fn tiny_planar_covariance() {
        // Covariance of a plane patch of size 1 mm with 1e-9 noise: normal must be exact.
        let r = Rotation3::from_euler_angles(0.3, -0.2, 1.1);
        let d = Matrix3::from_diagonal(&Vector3::new(1e-6, 1e-6, 1e-18));
        let a = r.matrix() * d * r.matrix().transpose();
        let e = sym_eigen3(&a);
        let n = r.matrix().column(2).into_owned();
        assert!(e.vectors[0].dot(&n).abs() > 1.0 - 1e-12);
    }

    proptest! {
        #[test]
        fn random_rotations(
            angles in (-3.0f64..3.0, -1.5f64..1.5, -3.0f64..3.0),
            ev in (0.0f64..1.0, 0.0f64..1.0, 0.0f64..1.0),
            repeat in 0u8..3,
            log_scale in -12.0f64..6.0,
        ) {
            let r = Rotation3::from_euler_angles(angles.0, angles.1, angles.2);
            let mut d = Vector3::new(ev.0, ev.1, ev.2);
            if repeat == 1 { d.y = d.x; }
            if repeat == 2 { d.y = d.x; d.z = d.x * 1.0000001; }
            let s = 10f64.powf(log_scale);
            let a = r.matrix() * Matrix3::from_diagonal(&(d * s)) * r.matrix().transpose();
            check(&a, 1e-9);
        }
    }
}
