//! Small SE(3) / SO(3) helpers shared by the solvers.

use nalgebra::{Matrix3, Translation3, UnitQuaternion, Vector3};
use partloc_core::Isometry3;
use partloc_core::transform::project_to_rotation;

/// Skew-symmetric (cross-product) matrix: `skew(a) * b = a x b`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Nearest rotation (Frobenius norm) to a 3x3 matrix, as a unit quaternion.
/// Identity for a non-finite matrix (an SVD of NaNs need not terminate).
pub fn nearest_rotation(m: &Matrix3<f64>) -> UnitQuaternion<f64> {
    if !m.iter().all(|v| v.is_finite()) {
        return UnitQuaternion::identity();
    }
    UnitQuaternion::from_rotation_matrix(&project_to_rotation(m))
}

/// True when every number of a pose is finite.
pub fn is_finite_pose(p: &Isometry3) -> bool {
    p.translation.vector.iter().all(|v| v.is_finite())
        && p.rotation.as_ref().coords.iter().all(|v| v.is_finite())
}

/// Chordal L2 mean of rotations: the rotation nearest to the sum of the rotation matrices
/// (Hartley et al., "Rotation averaging", IJCV 2013, Sec. 5.3). Identity for an empty input.
pub fn rotation_mean(rotations: &[UnitQuaternion<f64>]) -> UnitQuaternion<f64> {
    let mut sum = Matrix3::zeros();
    for q in rotations {
        sum += q.to_rotation_matrix().matrix();
    }
    nearest_rotation(&sum)
}

/// Mean of poses: arithmetic mean of translations, chordal mean of rotations.
pub fn pose_mean(poses: &[Isometry3]) -> Isometry3 {
    let n = poses.len().max(1) as f64;
    let t = poses
        .iter()
        .fold(Vector3::zeros(), |acc, p| acc + p.translation.vector)
        / n;
    let rots: Vec<_> = poses.iter().map(|p| p.rotation).collect();
    Isometry3::from_parts(Translation3::from(t), rotation_mean(&rots))
}

/// Applies a 6-vector step `[w (rotation vector), v (translation)]` to a pose: the rotation is
/// multiplied on the left (`R' = exp(w) R`, `w` in the parent frame) and the translation is
/// shifted (`t' = t + v`). With this parameterisation the covariance of a step is directly the
/// covariance of the rotation (about the parent axes) and of the position (in the parent frame).
pub fn pose_plus(pose: &Isometry3, step: &[f64]) -> Isometry3 {
    let w = Vector3::new(step[0], step[1], step[2]);
    let v = Vector3::new(step[3], step[4], step[5]);
    Isometry3::from_parts(
        Translation3::from(pose.translation.vector + v),
        UnitQuaternion::from_scaled_axis(w) * pose.rotation,
    )
}

/// Angle (rad) of the rotation between two rotations, accurate down to 1e-16 (nalgebra's
/// `angle_to` goes through `acos(w)`, which cannot resolve angles below ~2e-8).
pub fn rotation_distance(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> f64 {
    let d = a.inverse() * b;
    2.0 * d.imag().norm().atan2(d.w.abs())
}

/// Rotation angle (rad) and translation distance between two poses.
pub fn pose_distance(a: &Isometry3, b: &Isometry3) -> (f64, f64) {
    (
        rotation_distance(&a.rotation, &b.rotation),
        (a.translation.vector - b.translation.vector).norm(),
    )
}

/// Packs a pose into 7 numbers `[qx qy qz qw tx ty tz]` (the parameter storage of the LM
/// problems; the tangent step is applied by [`pose_plus`]).
pub fn pack_pose(p: &Isometry3, out: &mut Vec<f64>) {
    let c = p.rotation.as_ref().coords;
    out.extend_from_slice(&[c[0], c[1], c[2], c[3]]);
    out.extend_from_slice(p.translation.vector.as_slice());
}

/// Inverse of [`pack_pose`] from a slice of 7 numbers.
pub fn unpack_pose(v: &[f64]) -> Isometry3 {
    let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(v[3], v[0], v[1], v[2]));
    Isometry3::from_parts(Translation3::new(v[4], v[5], v[6]), q)
}

/// Gaussian sample by Box–Muller from a seeded generator (no extra distribution crate).
pub fn gaussian<R: rand::Rng + ?Sized>(rng: &mut R) -> f64 {
    use rand::RngExt;
    let u1: f64 = rng.random::<f64>().max(1e-300);
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pack_round_trip_and_plus_zero() {
        let p = Isometry3::new(Vector3::new(0.1, -0.2, 0.3), Vector3::new(0.4, 0.5, -0.6));
        let mut v = Vec::new();
        pack_pose(&p, &mut v);
        let q = unpack_pose(&v);
        let (a, d) = pose_distance(&p, &q);
        assert!(a < 1e-12 && d < 1e-15);
        let r = pose_plus(&p, &[0.0; 6]);
        let (a, d) = pose_distance(&p, &r);
        assert!(a < 1e-12 && d < 1e-15);
    }

    #[test]
    fn rotation_mean_of_symmetric_perturbations_is_centre() {
        let c = UnitQuaternion::from_scaled_axis(Vector3::new(0.3, 0.1, -0.2));
        let d = UnitQuaternion::from_scaled_axis(Vector3::new(0.05, 0.0, 0.0));
        let m = rotation_mean(&[c * d, c * d.inverse()]);
        assert!(m.angle_to(&c) < 1e-12);
    }
}
