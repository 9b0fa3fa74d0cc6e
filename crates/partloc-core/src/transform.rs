//! Rigid transforms and rotation conversions.
//!
//! Every transform is an [`Isometry3`] named `target_from_source`. Conversions here are the ones
//! users meet in robot cells: 4x4 row-major matrices, quaternions in `wxyz` (Eigen, ABB RAPID)
//! and `xyzw` (ROS, SciPy) order, Euler angles and axis-angle vectors.

use crate::Isometry3;
use nalgebra::{Matrix3, Matrix4, Quaternion, Rotation3, Translation3, UnitQuaternion, Vector3};

/// Builds an isometry from a 4x4 row-major matrix, orthonormalising the rotation block.
///
/// Fails when the last row is not `0 0 0 1` or the rotation block is far from a rotation
/// (`|R^T R - I| > 1e-3` or `det R < 0`).
pub fn isometry_from_row_major(m: &[f64; 16]) -> Result<Isometry3, String> {
    let mat = Matrix4::from_row_slice(m);
    isometry_from_matrix(&mat)
}

/// Builds an isometry from a homogeneous 4x4 matrix (see [`isometry_from_row_major`]).
pub fn isometry_from_matrix(mat: &Matrix4<f64>) -> Result<Isometry3, String> {
    if !mat.iter().all(|v| v.is_finite()) {
        return Err("matrix has non-finite entries".into());
    }
    let last = mat.row(3);
    if (last[0].abs() + last[1].abs() + last[2].abs() + (last[3] - 1.0).abs()) > 1e-9 {
        return Err(format!(
            "last row must be [0 0 0 1], got [{} {} {} {}]",
            last[0], last[1], last[2], last[3]
        ));
    }
    let r: Matrix3<f64> = mat.fixed_view::<3, 3>(0, 0).into_owned();
    let err = (r.transpose() * r - Matrix3::identity()).norm();
    if err > 1e-3 {
        return Err(format!(
            "rotation block is not orthonormal (|R^T R - I| = {err:.3e})"
        ));
    }
    if r.determinant() < 0.0 {
        return Err("rotation block has determinant -1 (a reflection, not a rotation)".into());
    }
    let rot = Rotation3::from_matrix_eps(&r, 1e-12, 100, Rotation3::identity());
    let t = Vector3::new(mat[(0, 3)], mat[(1, 3)], mat[(2, 3)]);
    Ok(Isometry3::from_parts(
        Translation3::from(t),
        UnitQuaternion::from_rotation_matrix(&rot),
    ))
}

/// The 4x4 matrix of an isometry as 16 row-major values.
pub fn row_major(t: &Isometry3) -> [f64; 16] {
    let m = t.to_homogeneous();
    let mut out = [0.0; 16];
    for r in 0..4 {
        for c in 0..4 {
            out[r * 4 + c] = m[(r, c)];
        }
    }
    out
}

/// The 4x4 matrix as rows (for JSON output).
pub fn rows(t: &Isometry3) -> [[f64; 4]; 4] {
    let m = t.to_homogeneous();
    let mut out = [[0.0; 4]; 4];
    for (r, row) in out.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            *v = m[(r, c)];
        }
    }
    out
}

/// Unit quaternion from `[w, x, y, z]`, normalised; fails on a zero or non-finite quaternion.
pub fn quaternion_from_wxyz(q: [f64; 4]) -> Result<UnitQuaternion<f64>, String> {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    if !n.is_finite() || n < 1e-12 {
        return Err(format!("quaternion {q:?} has no direction (norm {n})"));
    }
    if (n - 1.0).abs() > 1e-3 {
        return Err(format!(
            "quaternion {q:?} is not unit length (norm {n:.6}); check the component order"
        ));
    }
    Ok(UnitQuaternion::from_quaternion(Quaternion::new(
        q[0], q[1], q[2], q[3],
    )))
}

/// Unit quaternion from `[x, y, z, w]` (ROS order).
pub fn quaternion_from_xyzw(q: [f64; 4]) -> Result<UnitQuaternion<f64>, String> {
    quaternion_from_wxyz([q[3], q[0], q[1], q[2]])
}

/// `[w, x, y, z]` of a rotation, with `w >= 0` (the sign of a quaternion is arbitrary; this
/// fixes it so that outputs are reproducible).
pub fn wxyz(q: &UnitQuaternion<f64>) -> [f64; 4] {
    let c = q.as_ref().coords; // x y z w
    let s = if c[3] < 0.0 { -1.0 } else { 1.0 };
    [s * c[3], s * c[0], s * c[1], s * c[2]]
}

/// `[x, y, z, w]` of a rotation, with `w >= 0`.
pub fn xyzw(q: &UnitQuaternion<f64>) -> [f64; 4] {
    let [w, x, y, z] = wxyz(q);
    [x, y, z, w]
}

/// Rotation from intrinsic-ZYX / extrinsic-XYZ Euler angles: `R = Rz(yaw) * Ry(pitch) * Rx(roll)`
/// (radians), the convention of the thesis CSV files and of ROS `rpy`.
pub fn rotation_from_rpy(roll: f64, pitch: f64, yaw: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_euler_angles(roll, pitch, yaw)
}

/// Inverse of [`rotation_from_rpy`]: `(roll, pitch, yaw)` in radians, with
/// `roll = atan2(R21, R22)`, `pitch = atan2(-R20, sqrt(R00^2 + R10^2))`, `yaw = atan2(R10, R00)`.
pub fn rpy(q: &UnitQuaternion<f64>) -> (f64, f64, f64) {
    let r = q.to_rotation_matrix();
    let m = r.matrix();
    let roll = m[(2, 1)].atan2(m[(2, 2)]);
    let pitch = (-m[(2, 0)]).atan2((m[(0, 0)].powi(2) + m[(1, 0)].powi(2)).sqrt());
    let yaw = m[(1, 0)].atan2(m[(0, 0)]);
    (roll, pitch, yaw)
}

/// Rotation from an axis-angle (rotation) vector, angle = norm in radians.
pub fn rotation_from_axis_angle(v: Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(v)
}

/// Axis-angle (rotation) vector of a rotation, angle in `[0, pi]`.
pub fn axis_angle(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    q.scaled_axis()
}

/// Angle in radians of the relative rotation between two rotations (in `[0, pi]`).
pub fn rotation_angle_between(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    a.angle_to(b)
}

/// Rotation and translation difference between two poses: `(angle rad, distance)`.
pub fn pose_error(estimate: &Isometry3, truth: &Isometry3) -> (f64, f64) {
    (
        estimate.rotation.angle_to(&truth.rotation),
        (estimate.translation.vector - truth.translation.vector).norm(),
    )
}

/// Orthonormalises a nearly-rotation matrix (SVD projection onto SO(3)).
pub fn project_to_rotation(m: &Matrix3<f64>) -> Rotation3<f64> {
    let svd = m.svd(true, true);
    let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
        return Rotation3::identity();
    };
    let mut d = Matrix3::identity();
    if (u * vt).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    Rotation3::from_matrix_unchecked(u * d * vt)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn quaternion_orders_round_trip(a in -3.0f64..3.0, b in -3.0f64..3.0, c in -3.0f64..3.0) {
            let q = UnitQuaternion::from_scaled_axis(Vector3::new(a, b, c));
            let q1 = quaternion_from_wxyz(wxyz(&q)).unwrap();
            let q2 = quaternion_from_xyzw(xyzw(&q)).unwrap();
            prop_assert!(q.angle_to(&q1) < 1e-12);
            prop_assert!(q.angle_to(&q2) < 1e-12);
        }

        #[test]
        fn rpy_round_trip(r in -3.1f64..3.1, p in -1.5f64..1.5, y in -3.1f64..3.1) {
            let q = rotation_from_rpy(r, p, y);
            let (r2, p2, y2) = rpy(&q);
            prop_assert!(q.angle_to(&rotation_from_rpy(r2, p2, y2)) < 1e-9);
            prop_assert!((r - r2).abs() < 1e-9 && (p - p2).abs() < 1e-9 && (y - y2).abs() < 1e-9);
        }

        #[test]
        fn matrix_round_trip(a in -3.0f64..3.0, b in -3.0f64..3.0, c in -3.0f64..3.0,
                             x in -2.0f64..2.0, y in -2.0f64..2.0, z in -2.0f64..2.0) {
            let t = Isometry3::new(Vector3::new(x, y, z), Vector3::new(a, b, c));
            let back = isometry_from_row_major(&row_major(&t)).unwrap();
            let (ang, dist) = pose_error(&back, &t);
            prop_assert!(ang < 1e-9 && dist < 1e-12);
        }

        #[test]
        fn axis_angle_round_trip(a in -3.0f64..3.0, b in -3.0f64..3.0, c in -3.0f64..3.0) {
            let q = rotation_from_axis_angle(Vector3::new(a, b, c));
            prop_assert!(q.angle_to(&rotation_from_axis_angle(axis_angle(&q))) < 1e-9);
        }
    }

    #[test]
    fn rejects_reflection() {
        let mut m = [0.0; 16];
        m[0] = 1.0;
        m[5] = 1.0;
        m[10] = -1.0;
        m[15] = 1.0;
        assert!(isometry_from_row_major(&m).is_err());
    }

    #[test]
    fn rpy_matches_thesis_convention() {
        // R = Rz(yaw) Ry(pitch) Rx(roll)
        let (r, p, y) = (0.1, -0.2, 0.3);
        let q = rotation_from_rpy(r, p, y);
        let rz = Rotation3::from_axis_angle(&Vector3::z_axis(), y);
        let ry = Rotation3::from_axis_angle(&Vector3::y_axis(), p);
        let rx = Rotation3::from_axis_angle(&Vector3::x_axis(), r);
        let m = rz * ry * rx;
        assert!((q.to_rotation_matrix().matrix() - m.matrix()).norm() < 1e-12);
    }
}
