//! Nearest-neighbour search behind one small trait.
//!
//! The fast implementation (a kd-tree) lives in `partloc-cloud`; [`BruteForce`] here is the
//! reference it is tested against. Results are *deterministic*: neighbours are sorted by squared
//! distance, ties broken by the smaller index, so that every algorithm above gives the same output
//! whatever the tree layout or thread count.

use crate::Point3f;

/// A neighbour: index into the indexed cloud and squared Euclidean distance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Neighbor {
    /// Index of the point in the cloud the index was built from.
    pub index: usize,
    /// Squared distance to the query, in squared metres.
    pub dist2: f32,
}

/// Orders neighbours by distance, then index (the deterministic order all queries return).
pub fn sort_neighbors(v: &mut [Neighbor]) {
    v.sort_unstable_by(|a, b| a.dist2.total_cmp(&b.dist2).then(a.index.cmp(&b.index)));
}

/// Nearest-neighbour queries over a fixed set of points.
pub trait NearestNeighbors: Sync {
    /// Number of indexed points.
    fn len(&self) -> usize;

    /// True when nothing is indexed.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The nearest point, `None` for an empty index.
    fn nearest(&self, query: &Point3f) -> Option<Neighbor>;

    /// The nearest point when it is within squared distance `max_dist2` (inclusive), else
    /// `None`: the same as `nearest(query).filter(|n| n.dist2 <= max_dist2)`, which an index may
    /// answer faster (ICP, fitness and truncated distances ask only about near points).
    fn nearest_within(&self, query: &Point3f, max_dist2: f32) -> Option<Neighbor> {
        self.nearest(query).filter(|n| n.dist2 <= max_dist2)
    }

    /// Whether some point is within squared distance `max_dist2` (inclusive): the same as
    /// `nearest_within(query, max_dist2).is_some()`, which an index may answer faster (it may
    /// stop at the first such point).
    fn any_within(&self, query: &Point3f, max_dist2: f32) -> bool {
        self.nearest_within(query, max_dist2).is_some()
    }

    /// The `k` nearest points, sorted (fewer when the index is smaller). Clears `out` first.
    fn knn(&self, query: &Point3f, k: usize, out: &mut Vec<Neighbor>);

    /// All points within `radius` (inclusive), sorted. Clears `out` first.
    fn within_radius(&self, query: &Point3f, radius: f32, out: &mut Vec<Neighbor>);

    /// Open3D's hybrid search: the at most `max_nn` nearest points within `radius`, sorted.
    fn hybrid(&self, query: &Point3f, radius: f32, max_nn: usize, out: &mut Vec<Neighbor>) {
        self.knn(query, max_nn, out);
        let r2 = radius * radius;
        out.retain(|n| n.dist2 <= r2);
    }
}

/// Exhaustive search: the reference implementation (O(n) per query).
#[derive(Debug, Clone)]
pub struct BruteForce {
    points: Vec<Point3f>,
}

impl BruteForce {
    /// Indexes the points (non-finite points are never returned).
    pub fn new(points: &[Point3f]) -> Self {
        BruteForce {
            points: points.to_vec(),
        }
    }

    fn all(&self, query: &Point3f) -> Vec<Neighbor> {
        let mut v: Vec<Neighbor> = self
            .points
            .iter()
            .enumerate()
            .filter_map(|(index, p)| {
                let dist2 = (p - query).norm_squared();
                dist2.is_finite().then_some(Neighbor { index, dist2 })
            })
            .collect();
        sort_neighbors(&mut v);
        v
    }
}

impl NearestNeighbors for BruteForce {
    fn len(&self) -> usize {
        self.points.len()
    }

    fn nearest(&self, query: &Point3f) -> Option<Neighbor> {
        self.all(query).first().copied()
    }

    fn knn(&self, query: &Point3f, k: usize, out: &mut Vec<Neighbor>) {
        out.clear();
        out.extend(self.all(query).into_iter().take(k));
    }

    fn within_radius(&self, query: &Point3f, radius: f32, out: &mut Vec<Neighbor>) {
        out.clear();
        let r2 = radius * radius;
        out.extend(self.all(query).into_iter().filter(|n| n.dist2 <= r2));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn brute_force_sorted_with_ties_by_index() {
        let pts = vec![
            Point3f::new(1.0, 0.0, 0.0),
            Point3f::new(-1.0, 0.0, 0.0),
            Point3f::new(0.5, 0.0, 0.0),
        ];
        let bf = BruteForce::new(&pts);
        let mut out = Vec::new();
        bf.knn(&Point3f::origin(), 3, &mut out);
        let idx: Vec<usize> = out.iter().map(|n| n.index).collect();
        assert_eq!(idx, vec![2, 0, 1]);
        bf.within_radius(&Point3f::origin(), 0.75, &mut out);
        assert_eq!(out.len(), 1);
        bf.hybrid(&Point3f::origin(), 2.0, 2, &mut out);
        assert_eq!(out.len(), 2);
    }
}
