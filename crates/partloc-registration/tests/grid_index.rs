#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The test-helper grid index must agree exactly with the reference `BruteForce`.

mod common;

use common::grid::GridIndex;
use partloc_core::Point3f;
use partloc_core::knn::{BruteForce, NearestNeighbors};
use rand::RngExt;

#[test]
fn grid_equals_brute_force() {
    let mut rng = common::rng(1);
    let part = common::sample_part(&mut rng, 2000);
    let grid = GridIndex::new(&part.points, 0.007);
    let bf = BruteForce::new(&part.points);
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for q in 0..300 {
        // Queries near the surface, inside the part and far outside the grid.
        let scale = if q % 10 == 0 { 1.0 } else { 0.1 };
        let query = Point3f::new(
            rng.random_range(-scale..scale),
            rng.random_range(-scale..scale),
            rng.random_range(-scale..scale),
        );
        assert_eq!(grid.nearest(&query), bf.nearest(&query), "query {q}");
        grid.knn(&query, 7, &mut a);
        bf.knn(&query, 7, &mut b);
        assert_eq!(a, b, "knn of query {q}");
        grid.within_radius(&query, 0.02, &mut a);
        bf.within_radius(&query, 0.02, &mut b);
        assert_eq!(a, b, "radius of query {q}");
    }
    // Exact duplicates tie-break by index.
    let dup = vec![Point3f::new(0.0, 0.0, 0.0); 3];
    let g = GridIndex::new(&dup, 0.01);
    assert_eq!(g.nearest(&Point3f::new(0.1, 0.0, 0.0)).unwrap().index, 0);
}
