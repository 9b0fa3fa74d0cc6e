//! Closed-form rigid transform from point correspondences.
//!
//! Weighted Kabsch / Umeyama without scale (Umeyama, "Least-squares estimation of transformation
//! parameters between two point patterns", PAMI 1991, eqs. 34–43 with `c = 1`): minimise
//! `sum_i w_i |R s_i + t - d_i|^2`. With weighted centroids `s̄`, `d̄` and cross-covariance
//! `H = sum_i w_i (s_i - s̄)(d_i - d̄)^T = U S V^T`, the optimum is `R = V D U^T`,
//! `D = diag(1, 1, sign det(V U^T))` (the reflection guard), and `t = d̄ - R s̄`.

use nalgebra::{Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use partloc_core::Isometry3;

/// Ratio of the second to the first singular value of `H` below which the points are treated as
/// collinear (the rotation about their line is then undetermined).
const COLLINEAR_RATIO: f64 = 1e-10;

/// The rigid `target_from_source` minimising `sum_i w_i |T src_i - dst_i|^2`.
///
/// `weights` (all 1 when `None`) must be finite and `>= 0`. Returns `None` when the slices differ
/// in length, fewer than 3 points have a positive weight, a value is not finite, or the weighted
/// points are collinear (the rotation is then not unique).
pub fn rigid_from_correspondences(
    src: &[Point3<f64>],
    dst: &[Point3<f64>],
    weights: Option<&[f64]>,
) -> Option<Isometry3> {
    if src.len() != dst.len() || weights.is_some_and(|w| w.len() != src.len()) {
        return None;
    }
    let weight = |i: usize| weights.map_or(1.0, |w| w[i]);
    rigid_from_weighted_pairs((0..src.len()).map(|i| (src[i].coords, dst[i].coords, weight(i))))
}

/// [`rigid_from_correspondences`] over any re-iterable sequence of `(source, target, weight)`
/// triples (used by RANSAC to fit samples and inlier sets without copying points).
pub(crate) fn rigid_from_weighted_pairs<I>(pairs: I) -> Option<Isometry3>
where
    I: Iterator<Item = (Vector3<f64>, Vector3<f64>, f64)> + Clone,
{
    // Pass 1: weighted centroids.
    let mut wsum = 0.0;
    let mut positive = 0usize;
    let mut cs = Vector3::zeros();
    let mut cd = Vector3::zeros();
    for (s, d, w) in pairs.clone() {
        if !w.is_finite() || w < 0.0 || !s.iter().chain(d.iter()).all(|v| v.is_finite()) {
            return None;
        }
        if w > 0.0 {
            positive += 1;
            wsum += w;
            cs += s * w;
            cd += d * w;
        }
    }
    if positive < 3 || wsum <= 0.0 {
        return None;
    }
    cs /= wsum;
    cd /= wsum;
    // Pass 2: cross-covariance about the centroids (two passes keep precision for clouds far
    // from the origin).
    let mut h = Matrix3::zeros();
    for (s, d, w) in pairs {
        if w > 0.0 {
            h += (s - cs) * (d - cd).transpose() * w;
        }
    }
    let svd = h.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let mut sv = svd.singular_values;
    // nalgebra sorts singular values in decreasing order; be explicit anyway.
    sv.as_mut_slice().sort_by(|a, b| b.total_cmp(a));
    if !sv[0].is_finite() || sv[0] <= 0.0 || sv[1] <= COLLINEAR_RATIO * sv[0] {
        return None;
    }
    let v = v_t.transpose();
    let mut d = Matrix3::identity();
    if (v * u.transpose()).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    let r = Rotation3::from_matrix_unchecked(v * d * u.transpose());
    let q = UnitQuaternion::from_rotation_matrix(&r);
    let t = cd - q * cs;
    Some(Isometry3::from_parts(Translation3::from(t), q))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use proptest::prelude::*;
    use rand::{RngExt, SeedableRng};

    fn random_points(seed: u64, n: usize, scale: f64, offset: f64) -> Vec<Point3<f64>> {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                Point3::new(
                    offset + scale * rng.random_range(-1.0..1.0),
                    offset + scale * rng.random_range(-1.0..1.0),
                    offset + scale * rng.random_range(-1.0..1.0),
                )
            })
            .collect()
    }

    fn iso(rx: f64, ry: f64, rz: f64, tx: f64, ty: f64, tz: f64) -> Isometry3 {
        Isometry3::new(Vector3::new(tx, ty, tz), Vector3::new(rx, ry, rz))
    }

    fn close(a: &Isometry3, b: &Isometry3, tol: f64) -> bool {
        a.rotation.angle_to(&b.rotation) < tol
            && (a.translation.vector - b.translation.vector).norm() < tol
    }

    proptest! {
        #[test]
        fn recovers_random_transform_exactly(
            seed in 0u64..1000, n in 3usize..50,
            rx in -3.0f64..3.0, ry in -3.0f64..3.0, rz in -3.0f64..3.0,
            tx in -5.0f64..5.0, ty in -5.0f64..5.0, tz in -5.0f64..5.0,
        ) {
            let truth = iso(rx, ry, rz, tx, ty, tz);
            let src = random_points(seed, n, 1.0, 0.0);
            let dst: Vec<_> = src.iter().map(|p| truth * p).collect();
            let est = rigid_from_correspondences(&src, &dst, None).unwrap();
            prop_assert!(close(&est, &truth, 1e-9));
        }

        #[test]
        fn inverse_swaps_roles(
            seed in 0u64..1000, n in 4usize..30,
            rx in -3.0f64..3.0, ry in -3.0f64..3.0, rz in -3.0f64..3.0,
            tx in -2.0f64..2.0, ty in -2.0f64..2.0, tz in -2.0f64..2.0,
        ) {
            // Noisy correspondences: the optimum of the swapped problem is the inverse
            // (the cost sum |R s + t - d|^2 is invariant under swapping with the inverse).
            let truth = iso(rx, ry, rz, tx, ty, tz);
            let src = random_points(seed, n, 1.0, 0.0);
            let noise = random_points(seed + 1, n, 0.05, 0.0);
            let dst: Vec<_> = src.iter().zip(&noise).map(|(p, e)| truth * p + e.coords).collect();
            let fwd = rigid_from_correspondences(&src, &dst, None).unwrap();
            let bwd = rigid_from_correspondences(&dst, &src, None).unwrap();
            prop_assert!(close(&(fwd * bwd), &Isometry3::identity(), 1e-9));
        }

        #[test]
        fn equivariant_under_frame_changes(
            seed in 0u64..1000,
            ax in -3.0f64..3.0, ay in -3.0f64..3.0, az in -3.0f64..3.0,
            bx in -3.0f64..3.0, by in -3.0f64..3.0, bz in -3.0f64..3.0,
        ) {
            // Re-expressing source points in frame A and targets in frame B changes the answer to
            // B * T * A^-1, also with noise and weights.
            let a = iso(ax, ay, az, 0.3, -0.1, 0.7);
            let b = iso(bx, by, bz, -1.0, 0.5, 0.2);
            let src = random_points(seed, 20, 1.0, 0.0);
            let dst = random_points(seed + 7, 20, 1.0, 0.5);
            let w: Vec<f64> = (0..20).map(|i| 0.5 + (i % 3) as f64).collect();
            let t = rigid_from_correspondences(&src, &dst, Some(&w)).unwrap();
            let src_a: Vec<_> = src.iter().map(|p| a * p).collect();
            let dst_b: Vec<_> = dst.iter().map(|p| b * p).collect();
            let t_ab = rigid_from_correspondences(&src_a, &dst_b, Some(&w)).unwrap();
            prop_assert!(close(&t_ab, &(b * t * a.inverse()), 1e-9));
        }
    }

    #[test]
    fn far_from_origin_keeps_precision() {
        let truth = iso(0.4, -1.2, 2.5, 100.0, -50.0, 20.0);
        let src = random_points(3, 100, 0.1, 1000.0);
        let dst: Vec<_> = src.iter().map(|p| truth * p).collect();
        let est = rigid_from_correspondences(&src, &dst, None).unwrap();
        assert!(close(&est, &truth, 1e-9));
    }

    #[test]
    fn reflection_guard_returns_a_rotation() {
        // Targets are a mirror image of the sources: the best proper rotation is returned,
        // never the reflection.
        let src = random_points(11, 30, 1.0, 0.0);
        let dst: Vec<_> = src.iter().map(|p| Point3::new(p.x, p.y, -p.z)).collect();
        let est = rigid_from_correspondences(&src, &dst, None).unwrap();
        let m = est.rotation.to_rotation_matrix();
        assert!((m.matrix().determinant() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn weights_select_the_consistent_subset() {
        let truth = iso(0.1, 0.2, 0.3, 0.1, 0.0, -0.2);
        let src = random_points(5, 20, 1.0, 0.0);
        let mut dst: Vec<_> = src.iter().map(|p| truth * p).collect();
        let mut w = vec![1.0; 20];
        for i in 0..5 {
            dst[i] += Vector3::new(3.0, -2.0, 1.0);
            w[i] = 0.0;
        }
        let est = rigid_from_correspondences(&src, &dst, Some(&w)).unwrap();
        assert!(close(&est, &truth, 1e-9));
    }

    #[test]
    fn degenerate_inputs_give_none() {
        let p = |x: f64, y: f64, z: f64| Point3::new(x, y, z);
        let two = [p(0.0, 0.0, 0.0), p(1.0, 0.0, 0.0)];
        assert!(rigid_from_correspondences(&two, &two, None).is_none());
        let line = [p(0.0, 0.0, 0.0), p(1.0, 0.0, 0.0), p(2.0, 0.0, 0.0)];
        assert!(rigid_from_correspondences(&line, &line, None).is_none());
        let tri = [p(0.0, 0.0, 0.0), p(1.0, 0.0, 0.0), p(0.0, 1.0, 0.0)];
        // Collinear targets leave H with rank 1.
        assert!(rigid_from_correspondences(&tri, &line, None).is_none());
        assert!(rigid_from_correspondences(&tri, &tri[..2], None).is_none());
        let nan = [p(f64::NAN, 0.0, 0.0), p(1.0, 0.0, 0.0), p(0.0, 1.0, 0.0)];
        assert!(rigid_from_correspondences(&nan, &tri, None).is_none());
        assert!(rigid_from_correspondences(&tri, &tri, Some(&[1.0, -1.0, 1.0])).is_none());
        // Three non-collinear points are enough (a planar triangle fixes the rotation).
        let t = rigid_from_correspondences(&tri, &tri, None).unwrap();
        assert!(close(&t, &Isometry3::identity(), 1e-12));
    }
}
