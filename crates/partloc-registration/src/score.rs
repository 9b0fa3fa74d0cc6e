//! Registration scores with Open3D's semantics (`evaluate_registration`).

use crate::error::{RegistrationError, check_positive};
use crate::reduce::chunked_reduce;
use nalgebra::Point3;
use partloc_core::knn::{NearestNeighbors, Neighbor};
use partloc_core::{Isometry3, Point3f};

/// How well a transform aligns a source cloud with a target cloud.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RegistrationScore {
    /// Fraction of the finite source points whose nearest target point (after transforming the
    /// source point) is within the distance threshold, in `[0, 1]`.
    pub fitness: f64,
    /// Root mean square of the nearest-neighbour distances of those inlier points, in metres
    /// (0 when there is no inlier).
    pub inlier_rmse: f64,
    /// Number of inlier source points (each has one correspondence, its nearest target point).
    pub num_correspondences: usize,
}

/// Running sums behind a [`RegistrationScore`].
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct ScoreSums {
    pub inliers: usize,
    pub finite: usize,
    pub sum_dist2: f64,
}

impl ScoreSums {
    pub fn add(&mut self, other: &ScoreSums) {
        self.inliers += other.inliers;
        self.finite += other.finite;
        self.sum_dist2 += other.sum_dist2;
    }

    pub fn score(&self) -> RegistrationScore {
        RegistrationScore {
            fitness: if self.finite == 0 {
                0.0
            } else {
                self.inliers as f64 / self.finite as f64
            },
            inlier_rmse: if self.inliers == 0 {
                0.0
            } else {
                (self.sum_dist2 / self.inliers as f64).sqrt()
            },
            num_correspondences: self.inliers,
        }
    }
}

/// Transforms a source point in f64; `None` for a non-finite point.
#[inline]
pub(crate) fn transform_point(t: &Isometry3, p: &Point3f) -> Option<Point3<f64>> {
    if p.x.is_finite() && p.y.is_finite() && p.z.is_finite() {
        Some(t * p.cast::<f64>())
    } else {
        None
    }
}

/// The nearest target point of `q` if it is within `max_distance2` (squared metres): the one
/// inlier rule shared by the scores of ICP, RANSAC and [`evaluate_registration`], so that they
/// agree exactly.
#[inline]
pub(crate) fn inlier_neighbor<N: NearestNeighbors>(
    index: &N,
    q: &Point3<f64>,
    max_distance2: f64,
) -> Option<Neighbor> {
    // The f32 bound may round up: the f64 test decides (the nearest point is the same).
    index
        .nearest_within(&q.cast::<f32>(), max_distance2 as f32)
        .filter(|n| (n.dist2 as f64) <= max_distance2)
}

/// Scores `target_from_source` like Open3D's `evaluate_registration`: every finite source point
/// is transformed and matched to its nearest target point; it is an inlier when that distance is
/// at most `max_distance` (metres). See [`RegistrationScore`] for the definitions.
///
/// The only difference to Open3D is that non-finite source points (holes of an organized cloud)
/// are left out of the fitness denominator.
pub fn evaluate_registration<N: NearestNeighbors>(
    source_points: &[Point3f],
    target_index: &N,
    target_from_source: &Isometry3,
    max_distance: f64,
) -> Result<RegistrationScore, RegistrationError> {
    check_positive("max_distance", max_distance)?;
    Ok(score_sums(
        source_points,
        target_index,
        target_from_source,
        max_distance,
    )
    .score())
}

pub(crate) fn score_sums<N: NearestNeighbors>(
    source_points: &[Point3f],
    target_index: &N,
    target_from_source: &Isometry3,
    max_distance: f64,
) -> ScoreSums {
    let max_distance2 = max_distance * max_distance;
    chunked_reduce(
        source_points.len(),
        ScoreSums::default(),
        |range| {
            let mut s = ScoreSums::default();
            for p in &source_points[range] {
                let Some(q) = transform_point(target_from_source, p) else {
                    continue;
                };
                s.finite += 1;
                if let Some(n) = inlier_neighbor(target_index, &q, max_distance2) {
                    s.inliers += 1;
                    s.sum_dist2 += n.dist2 as f64;
                }
            }
            s
        },
        |mut a, b| {
            a.add(&b);
            a
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use partloc_core::knn::BruteForce;

    #[test]
    fn fitness_and_rmse_by_hand() {
        let target = vec![Point3f::new(0.0, 0.0, 0.0), Point3f::new(1.0, 0.0, 0.0)];
        let index = BruteForce::new(&target);
        let source = vec![
            Point3f::new(0.0, 0.003, 0.0),    // 3 mm: inlier
            Point3f::new(1.0, 0.0, 0.004),    // 4 mm: inlier
            Point3f::new(0.5, 0.0, 0.0),      // 0.5 m: outlier
            Point3f::new(f32::NAN, 0.0, 0.0), // not counted
        ];
        let s = evaluate_registration(&source, &index, &Isometry3::identity(), 0.01).unwrap();
        assert_eq!(s.num_correspondences, 2);
        assert!((s.fitness - 2.0 / 3.0).abs() < 1e-12);
        // rmse = sqrt((9 + 16) / 2) mm
        assert!((s.inlier_rmse - (12.5f64).sqrt() * 1e-3).abs() < 1e-8);
        // Shifting the source by the inverse of a transform and scoring with that transform
        // gives the same score.
        let t = Isometry3::new(
            nalgebra::Vector3::new(0.2, -0.1, 0.3),
            nalgebra::Vector3::new(0.0, 0.4, 0.1),
        );
        let moved: Vec<Point3f> = source
            .iter()
            .map(|p| (t.inverse() * p.cast::<f64>()).cast::<f32>())
            .collect();
        let s2 = evaluate_registration(&moved, &index, &t, 0.01).unwrap();
        assert_eq!(s2.num_correspondences, 2);
        assert!(evaluate_registration(&source, &index, &t, -1.0).is_err());
    }
}
