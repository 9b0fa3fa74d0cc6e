//! Separable and simultaneous solvers of `A X = X B` (relative motions).
//!
//! Every solver takes motion pairs `(A_k, B_k)` with `A_k X = X B_k` and returns `X`. How the
//! pairs are built from absolute robot and target poses is in [`motions_for_tool_side`] and
//! [`motions_for_base_side`].

use crate::error::HandEyeError;
use crate::geometry::{nearest_rotation, skew};
#[cfg(test)]
use nalgebra::Vector4;
use nalgebra::{
    DMatrix, DVector, Matrix3, Matrix4, Quaternion, Translation3, UnitQuaternion, Vector3,
};
use partloc_core::Isometry3;

/// One relative motion: `a * X = X * b`.
#[derive(Debug, Clone, Copy)]
pub struct MotionPair {
    /// Motion on the left of the unknown.
    pub a: Isometry3,
    /// Motion on the right of the unknown.
    pub b: Isometry3,
}

/// Pairs for the tool-side unknown `X` of `A_i X = Z B_i`: for all `i < j`,
/// `(A_j^-1 A_i) X = X (B_j^-1 B_i)`.
pub fn motions_for_tool_side(a: &[Isometry3], b: &[Isometry3]) -> Vec<MotionPair> {
    let mut out = Vec::new();
    for i in 0..a.len() {
        for j in (i + 1)..a.len() {
            out.push(MotionPair {
                a: a[j].inverse() * a[i],
                b: b[j].inverse() * b[i],
            });
        }
    }
    out
}

/// Pairs for the base-side unknown `Z` of `A_i X = Z B_i`: for all `i < j`,
/// `(A_j A_i^-1) Z = Z (B_j B_i^-1)`.
pub fn motions_for_base_side(a: &[Isometry3], b: &[Isometry3]) -> Vec<MotionPair> {
    let mut out = Vec::new();
    for i in 0..a.len() {
        for j in (i + 1)..a.len() {
            out.push(MotionPair {
                a: a[j] * a[i].inverse(),
                b: b[j] * b[i].inverse(),
            });
        }
    }
    out
}

fn check_pairs(pairs: &[MotionPair], method: &'static str) -> Result<(), HandEyeError> {
    if pairs.len() < 2 {
        return Err(HandEyeError::TooFewPoses {
            got: pairs.len(),
            need: 2,
            method,
        });
    }
    if !pairs
        .iter()
        .all(|p| crate::geometry::is_finite_pose(&p.a) && crate::geometry::is_finite_pose(&p.b))
    {
        return Err(HandEyeError::InvalidInput(format!(
            "{method}: motions with non-finite numbers"
        )));
    }
    Ok(())
}

/// Least-squares translation of `X` given its rotation: `(R_a - I) t_x = R_x t_b - t_a`
/// stacked over all pairs (Tsai & Lenz 1989, eq. 15).
pub fn translation_given_rotation(
    pairs: &[MotionPair],
    rx: &UnitQuaternion<f64>,
) -> Result<Vector3<f64>, HandEyeError> {
    let mut ata = Matrix3::zeros();
    let mut atb = Vector3::zeros();
    let rxm = rx.to_rotation_matrix();
    for p in pairs {
        let m = p.a.rotation.to_rotation_matrix().matrix() - Matrix3::identity();
        let rhs = rxm * p.b.translation.vector - p.a.translation.vector;
        ata += m.transpose() * m;
        atb += m.transpose() * rhs;
    }
    ata.try_inverse().map(|inv| inv * atb).ok_or_else(|| {
        HandEyeError::Numerical("translation of X (singular (R_a - I) system)".into())
    })
}

/// Tsai & Lenz, "A new technique for fully autonomous and efficient 3D robotics hand/eye
/// calibration", IEEE T-RA 5(3), 1989. Rotation from the modified Rodrigues vectors
/// `P = 2 sin(theta/2) axis`: `skew(P_a + P_b) P' = P_b - P_a` (eq. 12), with
/// `P' = tan(theta_x / 2) axis_x`; translation from [`translation_given_rotation`].
pub fn tsai_lenz(pairs: &[MotionPair]) -> Result<Isometry3, HandEyeError> {
    check_pairs(pairs, "Tsai-Lenz")?;
    let mut ata = Matrix3::zeros();
    let mut atb = Vector3::zeros();
    for p in pairs {
        let pa = modified_rodrigues(&p.a.rotation);
        let pb = modified_rodrigues(&p.b.rotation);
        let m = skew(&(pa + pb));
        let rhs = pb - pa;
        ata += m.transpose() * m;
        atb += m.transpose() * rhs;
    }
    let g = ata.try_inverse().ok_or_else(|| {
        HandEyeError::Numerical("Tsai-Lenz rotation (rotation axes are parallel)".into())
    })? * atb;
    // g = tan(theta/2) axis (the Gibbs vector) of R_x.
    let n = g.norm();
    let rx = if n < 1e-300 {
        UnitQuaternion::identity()
    } else {
        UnitQuaternion::from_scaled_axis(g * (2.0 * n.atan() / n))
    };
    let t = translation_given_rotation(pairs, &rx)?;
    Ok(Isometry3::from_parts(Translation3::from(t), rx))
}

fn modified_rodrigues(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    // 2 sin(theta/2) axis = 2 * vector part of the quaternion with w >= 0.
    let c = q.as_ref().coords;
    let s = if c[3] < 0.0 { -2.0 } else { 2.0 };
    Vector3::new(s * c[0], s * c[1], s * c[2])
}

/// Park & Martin, "Robot sensor calibration: solving AX = XB on the Euclidean group", IEEE T-RA
/// 10(5), 1994. The rotation minimises `sum |alpha_k - R_x beta_k|^2` for the rotation logs
/// `alpha = log R_a`, `beta = log R_b`; Park and Martin's `(M^T M)^-1/2 M^T` with
/// `M = sum beta alpha^T` is that orthogonal Procrustes solution, computed here by SVD so that it
/// is a proper rotation even with noise. Translation as Tsai–Lenz.
pub fn park_martin(pairs: &[MotionPair]) -> Result<Isometry3, HandEyeError> {
    check_pairs(pairs, "Park-Martin")?;
    let mut m = Matrix3::zeros();
    for p in pairs {
        let alpha = p.a.rotation.scaled_axis();
        let beta = p.b.rotation.scaled_axis();
        m += alpha * beta.transpose();
    }
    if m.norm() < 1e-300 {
        return Err(HandEyeError::Numerical(
            "Park-Martin rotation (no rotation in the motions)".into(),
        ));
    }
    let rx = nearest_rotation(&m);
    let t = translation_given_rotation(pairs, &rx)?;
    Ok(Isometry3::from_parts(Translation3::from(t), rx))
}

/// Matrix of left multiplication: `l(p) q = p * q` for quaternions as `[w x y z]`.
fn quat_left(p: &Quaternion<f64>) -> Matrix4<f64> {
    let (w, x, y, z) = (p.w, p.i, p.j, p.k);
    Matrix4::new(w, -x, -y, -z, x, w, -z, y, y, z, w, -x, z, -y, x, w)
}

/// Matrix of right multiplication: `r(q) p = p * q` for quaternions as `[w x y z]`.
fn quat_right(q: &Quaternion<f64>) -> Matrix4<f64> {
    let (w, x, y, z) = (q.w, q.i, q.j, q.k);
    Matrix4::new(w, -x, -y, -z, x, w, z, -y, y, -z, w, x, z, y, -x, w)
}

/// Real and dual part of the unit dual quaternion of a pose, real part with `w >= 0`.
pub(crate) fn dual_quaternion(p: &Isometry3) -> (Quaternion<f64>, Quaternion<f64>) {
    let mut real = *p.rotation.quaternion();
    if real.w < 0.0 {
        real = -real;
    }
    let t = p.translation.vector;
    let dual = Quaternion::new(0.0, t.x, t.y, t.z) * real * 0.5;
    (real, dual)
}

#[cfg(test)]
fn as_vec4(q: &Quaternion<f64>) -> Vector4<f64> {
    Vector4::new(q.w, q.i, q.j, q.k)
}

/// Daniilidis, "Hand-eye calibration using dual quaternions", IJRR 18(3), 1999. Each motion
/// gives `a X = X b` for unit dual quaternions, linear in the 8 unknowns `(q, q')`:
/// `(L(a) - R(b)) q = 0`, `(L(a') - R(b')) q + (L(a) - R(b)) q' = 0` (the paper keeps the six
/// vector rows; the scalar rows are kept here as well, which changes nothing noise-free). The
/// solution is in the two-dimensional null space `lambda1 v1 + lambda2 v2` of the stacked
/// system, fixed by `|q| = 1` and `q . q' = 0` (eqs. 34-35).
pub fn daniilidis(pairs: &[MotionPair]) -> Result<Isometry3, HandEyeError> {
    check_pairs(pairs, "Daniilidis")?;
    let mut t = DMatrix::zeros(8 * pairs.len(), 8);
    for (k, p) in pairs.iter().enumerate() {
        let (ar, ad) = dual_quaternion(&p.a);
        let (br, bd) = dual_quaternion(&p.b);
        let m_real = quat_left(&ar) - quat_right(&br);
        let m_dual = quat_left(&ad) - quat_right(&bd);
        let r0 = 8 * k;
        t.view_mut((r0, 0), (4, 4)).copy_from(&m_real);
        t.view_mut((r0 + 4, 0), (4, 4)).copy_from(&m_dual);
        t.view_mut((r0 + 4, 4), (4, 4)).copy_from(&m_real);
    }
    let svd = t.svd(false, true);
    let vt = svd
        .v_t
        .ok_or_else(|| HandEyeError::Numerical("Daniilidis SVD".into()))?;
    // Singular values are sorted in decreasing order: the null space is the last two rows.
    let v1: DVector<f64> = vt.row(6).transpose();
    let v2: DVector<f64> = vt.row(7).transpose();
    let (u1, w1) = (v1.rows(0, 4).into_owned(), v1.rows(4, 4).into_owned());
    let (u2, w2) = (v2.rows(0, 4).into_owned(), v2.rows(4, 4).into_owned());
    // q = cos(phi) v1 + sin(phi) v2 up to scale; q . q' = 0 reads
    // a cos^2 + b cos sin + c sin^2 = 0 = (a+c)/2 + (a-c)/2 cos(2 phi) + b/2 sin(2 phi).
    let a = u1.dot(&w1);
    let b = u1.dot(&w2) + u2.dot(&w1);
    let c = u2.dot(&w2);
    let amp = (((a - c) / 2.0).powi(2) + (b / 2.0).powi(2)).sqrt();
    let delta = (b / 2.0).atan2((a - c) / 2.0);
    let base = if amp < 1e-300 {
        0.0
    } else {
        (-(a + c) / 2.0 / amp).clamp(-1.0, 1.0).acos()
    };
    let mut best: Option<(f64, DVector<f64>, DVector<f64>)> = None;
    for phi2 in [delta + base, delta - base] {
        let phi = phi2 / 2.0;
        let (cp, sp) = (phi.cos(), phi.sin());
        let q = &u1 * cp + &u2 * sp;
        let qd = &w1 * cp + &w2 * sp;
        let n = q.norm();
        if best.as_ref().is_none_or(|(bn, _, _)| n > *bn) {
            best = Some((n, q, qd));
        }
    }
    let Some((n, q, qd)) = best else {
        return Err(HandEyeError::Numerical("Daniilidis null space".into()));
    };
    if n < 1e-12 {
        return Err(HandEyeError::Numerical(
            "Daniilidis: the null space has no rotation".into(),
        ));
    }
    let real = Quaternion::new(q[0], q[1], q[2], q[3]) / n;
    let dual = Quaternion::new(qd[0], qd[1], qd[2], qd[3]) / n;
    let tq = dual * real.conjugate() * 2.0;
    let rot = UnitQuaternion::from_quaternion(real);
    Ok(Isometry3::from_parts(
        Translation3::new(tq.i, tq.j, tq.k),
        rot,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quaternion_multiplication_matrices() {
        let p = Quaternion::new(0.3, -0.2, 0.5, 0.1);
        let q = Quaternion::new(-0.4, 0.7, 0.2, -0.3);
        let pq = p * q;
        assert!((quat_left(&p) * as_vec4(&q) - as_vec4(&pq)).norm() < 1e-14);
        assert!((quat_right(&q) * as_vec4(&p) - as_vec4(&pq)).norm() < 1e-14);
    }

    #[test]
    fn dual_quaternion_translation_round_trip() {
        let p = Isometry3::new(Vector3::new(0.1, -0.2, 0.3), Vector3::new(0.4, 0.5, -0.6));
        let (r, d) = dual_quaternion(&p);
        let t = d * r.conjugate() * 2.0;
        assert!((Vector3::new(t.i, t.j, t.k) - p.translation.vector).norm() < 1e-14);
    }
}
