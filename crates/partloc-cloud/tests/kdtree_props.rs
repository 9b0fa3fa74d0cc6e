#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Property tests: every kd-tree query equals the brute-force reference exactly.

use partloc_cloud::KdTree;
use partloc_core::Point3f;
use partloc_core::knn::{BruteForce, NearestNeighbors};
use proptest::prelude::*;

/// Points on a coarse integer lattice (many exact ties and duplicates), scaled to metres,
/// plus a sprinkling of NaN points.
fn cloud() -> impl Strategy<Value = Vec<Point3f>> {
    prop::collection::vec(
        (0..6i32, 0..6i32, 0..6i32, 0..20u8, -1.0f32..1.0f32),
        0..300,
    )
    .prop_map(|v| {
        v.into_iter()
            .map(|(x, y, z, kind, jitter)| match kind {
                0 => Point3f::new(f32::NAN, 0.0, 0.0),
                // Continuous points: no ties.
                1..=6 => Point3f::new(
                    x as f32 * 0.01 + jitter * 0.01,
                    y as f32 * 0.01,
                    z as f32 * 0.01,
                ),
                // Lattice points: ties and duplicates.
                _ => Point3f::new(x as f32 * 0.01, y as f32 * 0.01, z as f32 * 0.01),
            })
            .collect()
    })
}

fn query() -> impl Strategy<Value = Point3f> {
    prop_oneof![
        // On the lattice or half-way: maximal ties.
        (0..12i32, 0..12i32, 0..12i32).prop_map(|(x, y, z)| Point3f::new(
            x as f32 * 0.005,
            y as f32 * 0.005,
            z as f32 * 0.005
        )),
        (-0.01f32..0.07, -0.01f32..0.07, -0.01f32..0.07)
            .prop_map(|(x, y, z)| Point3f::new(x, y, z)),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn kdtree_equals_brute_force(
        pts in cloud(),
        queries in prop::collection::vec(query(), 1..8),
        k in 0usize..40,
        radius in prop_oneof![Just(0.0f32), Just(0.01f32), Just(0.02f32), 0.0f32..0.08],
    ) {
        let tree = KdTree::new(&pts).unwrap();
        let bf = BruteForce::new(&pts);
        prop_assert_eq!(tree.len(), bf.len());
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for q in &queries {
            prop_assert_eq!(tree.nearest(q), bf.nearest(q));
            tree.knn(q, k, &mut a);
            bf.knn(q, k, &mut b);
            prop_assert_eq!(&a, &b, "knn k={}", k);
            tree.within_radius(q, radius, &mut a);
            bf.within_radius(q, radius, &mut b);
            prop_assert_eq!(&a, &b, "radius {}", radius);
            tree.hybrid(q, radius, k, &mut a);
            bf.hybrid(q, radius, k, &mut b);
            prop_assert_eq!(&a, &b, "hybrid r={} k={}", radius, k);
        }
    }

    #[test]
    fn kdtree_equals_brute_force_continuous(
        pts in prop::collection::vec((-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0), 1..2000),
        q in (-1.2f32..1.2, -1.2f32..1.2, -1.2f32..1.2),
        k in 1usize..60,
        radius in 0.0f32..0.5,
    ) {
        let pts: Vec<Point3f> = pts.into_iter().map(|(x, y, z)| Point3f::new(x, y, z)).collect();
        let q = Point3f::new(q.0, q.1, q.2);
        let tree = KdTree::new(&pts).unwrap();
        let bf = BruteForce::new(&pts);
        let (mut a, mut b) = (Vec::new(), Vec::new());
        tree.knn(&q, k, &mut a);
        bf.knn(&q, k, &mut b);
        prop_assert_eq!(&a, &b);
        tree.within_radius(&q, radius, &mut a);
        bf.within_radius(&q, radius, &mut b);
        prop_assert_eq!(&a, &b);
        tree.hybrid(&q, radius, k, &mut a);
        bf.hybrid(&q, radius, k, &mut b);
        prop_assert_eq!(&a, &b);
    }
}

#[test]
fn non_finite_query_returns_nothing() {
    let pts = vec![Point3f::new(0.0, 0.0, 0.0), Point3f::new(1.0, 0.0, 0.0)];
    let tree = KdTree::new(&pts).unwrap();
    let bf = BruteForce::new(&pts);
    let q = Point3f::new(f32::NAN, 0.0, 0.0);
    assert_eq!(tree.nearest(&q), bf.nearest(&q));
    let mut out = vec![];
    tree.within_radius(&q, f32::INFINITY, &mut out);
    assert!(out.is_empty());
}
