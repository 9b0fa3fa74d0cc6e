//! Euclidean clustering of the points off the table (PCL's `EuclideanClusterExtraction`): two
//! points belong to one cluster when a chain of points no farther than `tolerance` apart links
//! them. Union-find over radius neighbourhoods; clusters ordered by their smallest point index,
//! so the result does not depend on the tree or the thread count.

use partloc_core::Point3f;
use partloc_core::knn::{NearestNeighbors, Neighbor};

fn find(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

/// Clusters of `points` (indices, ascending), largest gap `tolerance`, at least `min_points` each.
pub fn euclidean_clusters(
    points: &[Point3f],
    index: &impl NearestNeighbors,
    tolerance: f32,
    min_points: usize,
) -> Vec<Vec<usize>> {
    let n = points.len();
    let mut parent: Vec<usize> = (0..n).collect();
    let mut near: Vec<Neighbor> = Vec::new();
    for i in 0..n {
        index.within_radius(&points[i], tolerance, &mut near);
        for nb in &near {
            let (a, b) = (find(&mut parent, i), find(&mut parent, nb.index));
            if a != b {
                // Union by smaller root index keeps the result independent of the visiting order.
                let (lo, hi) = if a < b { (a, b) } else { (b, a) };
                parent[hi] = lo;
            }
        }
    }
    let mut label = vec![usize::MAX; n];
    let mut clusters: Vec<Vec<usize>> = Vec::new();
    for i in 0..n {
        let r = find(&mut parent, i);
        if label[r] == usize::MAX {
            label[r] = clusters.len();
            clusters.push(Vec::new());
        }
        clusters[label[r]].push(i);
    }
    clusters.retain(|c| c.len() >= min_points);
    clusters
}

#[cfg(test)]
mod tests {
    use super::*;
    use partloc_core::knn::BruteForce;

    #[test]
    fn two_separated_lines_are_two_clusters() {
        let mut pts = Vec::new();
        for i in 0..20 {
            pts.push(Point3f::new(i as f32 * 0.001, 0.0, 0.0));
            pts.push(Point3f::new(i as f32 * 0.001, 0.05, 0.0));
        }
        pts.push(Point3f::new(1.0, 1.0, 1.0)); // isolated, dropped by min_points
        let bf = BruteForce::new(&pts);
        let c = euclidean_clusters(&pts, &bf, 0.0015, 2);
        assert_eq!(c.len(), 2);
        assert_eq!(c[0].len(), 20);
        assert!(c[0].iter().all(|&i| pts[i].y == 0.0));
    }
}
