//! Robot-world hand-eye solvers of `A_i X = Z B_i` (absolute poses, both unknowns at once).

use crate::error::HandEyeError;
use crate::geometry::nearest_rotation;
use nalgebra::{
    DMatrix, DVector, Matrix3, Matrix6, SMatrix, Translation3, UnitQuaternion, Vector3, Vector6,
};
use partloc_core::Isometry3;

/// Solution of `A_i X = Z B_i`.
#[derive(Debug, Clone, Copy)]
pub struct AxzbSolution {
    /// Tool-side unknown.
    pub x: Isometry3,
    /// Base-side unknown.
    pub z: Isometry3,
}

fn check(a: &[Isometry3], b: &[Isometry3], method: &'static str) -> Result<(), HandEyeError> {
    if a.len() != b.len() {
        return Err(HandEyeError::LengthMismatch {
            robot: a.len(),
            observations: b.len(),
        });
    }
    if a.len() < 3 {
        return Err(HandEyeError::TooFewPoses {
            got: a.len(),
            need: 3,
            method,
        });
    }
    if !a.iter().chain(b).all(crate::geometry::is_finite_pose) {
        return Err(HandEyeError::InvalidInput(format!(
            "{method}: poses with non-finite numbers"
        )));
    }
    Ok(())
}

/// Least-squares translations given the rotations: `R_a t_x - t_z = R_z t_b - t_a`.
pub fn translations_given_rotations(
    a: &[Isometry3],
    b: &[Isometry3],
    rz: &UnitQuaternion<f64>,
) -> Result<(Vector3<f64>, Vector3<f64>), HandEyeError> {
    let mut ata = Matrix6::zeros();
    let mut atb = Vector6::zeros();
    let rzm = rz.to_rotation_matrix();
    for (ai, bi) in a.iter().zip(b) {
        let mut m = SMatrix::<f64, 3, 6>::zeros();
        m.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(ai.rotation.to_rotation_matrix().matrix());
        m.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&(-Matrix3::identity()));
        let rhs = rzm * bi.translation.vector - ai.translation.vector;
        ata += m.transpose() * m;
        atb += m.transpose() * rhs;
    }
    let sol = ata
        .cholesky()
        .ok_or_else(|| HandEyeError::Numerical("translations of X and Z (singular system)".into()))?
        .solve(&atb);
    Ok((
        Vector3::new(sol[0], sol[1], sol[2]),
        Vector3::new(sol[3], sol[4], sol[5]),
    ))
}

/// Reshapes 9 numbers (column-major `vec`) into a 3x3 matrix scaled to determinant +1.
fn rotation_from_vec(v: &[f64]) -> Option<UnitQuaternion<f64>> {
    let m = Matrix3::from_column_slice(v);
    let d = m.determinant();
    if !d.is_finite() || d.abs() < 1e-300 {
        return None;
    }
    let s = d.signum() * d.abs().powf(-1.0 / 3.0);
    Some(nearest_rotation(&(m * s)))
}

/// Shah, "Solving the robot-world/hand-eye calibration problem using the Kronecker product",
/// J. Mechanisms Robotics 5(3), 2013. `R_a R_x R_b^T = R_z`, so `vec(R_z)^T K vec(R_x)` with
/// `K = sum R_b (x) R_a` is maximal for the leading singular vectors of `K` (eq. 10-13); the
/// rotations are scaled to `det = 1` and projected onto SO(3), the translations come from the
/// stacked linear system (eq. 15).
pub fn shah(a: &[Isometry3], b: &[Isometry3]) -> Result<AxzbSolution, HandEyeError> {
    check(a, b, "Shah")?;
    let mut k = SMatrix::<f64, 9, 9>::zeros();
    for (ai, bi) in a.iter().zip(b) {
        let ra = ai.rotation.to_rotation_matrix().into_inner();
        let rb = bi.rotation.to_rotation_matrix().into_inner();
        k += rb.kronecker(&ra);
    }
    let svd = k.svd(true, true);
    let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
        return Err(HandEyeError::Numerical("Shah SVD".into()));
    };
    let vx: Vec<f64> = vt.row(0).iter().copied().collect();
    let vz: Vec<f64> = u.column(0).iter().copied().collect();
    // The pair (u, v) is defined up to a common sign; the sign that makes det(R_x) > 0 is right.
    let mx = Matrix3::from_column_slice(&vx);
    let sign = if mx.determinant() < 0.0 { -1.0 } else { 1.0 };
    let vx: Vec<f64> = vx.iter().map(|v| v * sign).collect();
    let vz: Vec<f64> = vz.iter().map(|v| v * sign).collect();
    let rx = rotation_from_vec(&vx).ok_or_else(|| HandEyeError::Numerical("Shah R_x".into()))?;
    let rz = rotation_from_vec(&vz).ok_or_else(|| HandEyeError::Numerical("Shah R_z".into()))?;
    let (tx, tz) = translations_given_rotations(a, b, &rz)?;
    Ok(AxzbSolution {
        x: Isometry3::from_parts(Translation3::from(tx), rx),
        z: Isometry3::from_parts(Translation3::from(tz), rz),
    })
}

/// Li, Wang & Wu, "Simultaneous robot-world and hand-eye calibration using dual-quaternions and
/// Kronecker product", Int. J. Physical Sciences 5(10), 2010 (the Kronecker formulation): the
/// 24 unknowns `[vec R_x, vec R_z, t_x, t_z]` solve the linear system
/// `(I (x) R_a) vec R_x - (R_b^T (x) I) vec R_z = 0`,
/// `R_a t_x - t_z - (t_b^T (x) I) vec R_z = -t_a` in the least-squares sense; the rotations are
/// then projected onto SO(3) and the translations re-solved with the projected rotations.
pub fn li(a: &[Isometry3], b: &[Isometry3]) -> Result<AxzbSolution, HandEyeError> {
    check(a, b, "Li")?;
    let n = a.len();
    let mut m = DMatrix::zeros(12 * n, 24);
    let mut rhs = DVector::zeros(12 * n);
    let i3 = Matrix3::<f64>::identity();
    for (k, (ai, bi)) in a.iter().zip(b).enumerate() {
        let ra = ai.rotation.to_rotation_matrix().into_inner();
        let rb = bi.rotation.to_rotation_matrix().into_inner();
        let r0 = 12 * k;
        m.view_mut((r0, 0), (9, 9)).copy_from(&i3.kronecker(&ra));
        m.view_mut((r0, 9), (9, 9))
            .copy_from(&(-rb.transpose().kronecker(&i3)));
        let tb = bi.translation.vector;
        let tbk = tb.transpose().kronecker(&i3); // 3 x 9
        m.view_mut((r0 + 9, 9), (3, 9)).copy_from(&(-tbk));
        m.view_mut((r0 + 9, 18), (3, 3)).copy_from(&ra);
        m.view_mut((r0 + 9, 21), (3, 3)).copy_from(&(-i3));
        let ta = ai.translation.vector;
        for r in 0..3 {
            rhs[r0 + 9 + r] = -ta[r];
        }
    }
    let svd = m.svd(true, true);
    let sol = svd
        .solve(&rhs, 1e-12)
        .map_err(|e| HandEyeError::Numerical(format!("Li linear system: {e}")))?;
    let rx = rotation_from_vec(&sol.as_slice()[0..9])
        .ok_or_else(|| HandEyeError::Numerical("Li R_x".into()))?;
    let rz = rotation_from_vec(&sol.as_slice()[9..18])
        .ok_or_else(|| HandEyeError::Numerical("Li R_z".into()))?;
    let (tx, tz) = translations_given_rotations(a, b, &rz)?;
    Ok(AxzbSolution {
        x: Isometry3::from_parts(Translation3::from(tx), rx),
        z: Isometry3::from_parts(Translation3::from(tz), rz),
    })
}
