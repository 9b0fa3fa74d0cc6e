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
            // Radii on the lattice's distances: a nearest point exactly at the bound is kept.
            let r2 = radius * radius;
            prop_assert_eq!(tree.nearest_within(q, r2), bf.nearest_within(q, r2), "within {}", radius);
            prop_assert_eq!(tree.any_within(q, r2), bf.any_within(q, r2), "any within {}", radius);
            tree.knn(q, k, &mut a);
            bf.knn(q, k, &mut b);
            prop_assert_eq!(&a, &b, "knn k={}", k);
            tree.knn_via_kiddo(q, k, &mut a);
            prop_assert_eq!(&a, &b, "knn via kiddo k={}", k);
            tree.within_radius(q, radius, &mut a);
            bf.within_radius(q, radius, &mut b);
            prop_assert_eq!(&a, &b, "radius {}", radius);
            tree.within_radius_via_kiddo(q, radius, &mut a);
            prop_assert_eq!(&a, &b, "radius via kiddo {}", radius);
            tree.hybrid(q, radius, k, &mut a);
            bf.hybrid(q, radius, k, &mut b);
            prop_assert_eq!(&a, &b, "hybrid r={} k={}", radius, k);
            tree.hybrid_via_kiddo(q, radius, k, &mut a);
            prop_assert_eq!(&a, &b, "hybrid via kiddo r={} k={}", radius, k);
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
        tree.knn_via_kiddo(&q, k, &mut a);
        prop_assert_eq!(&a, &b);
        tree.within_radius(&q, radius, &mut a);
        bf.within_radius(&q, radius, &mut b);
        prop_assert_eq!(&a, &b);
        tree.within_radius_via_kiddo(&q, radius, &mut a);
        prop_assert_eq!(&a, &b);
        tree.hybrid(&q, radius, k, &mut a);
        bf.hybrid(&q, radius, k, &mut b);
        prop_assert_eq!(&a, &b);
        tree.hybrid_via_kiddo(&q, radius, k, &mut a);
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
    assert_eq!(tree.nearest_within(&q, f32::INFINITY), None);
    assert_eq!(tree.nearest_within(&pts[0], f32::NAN), None);
    assert!(!tree.any_within(&q, f32::INFINITY));
    assert!(!tree.any_within(&pts[0], f32::NAN));
    assert!(tree.any_within(&pts[0], 0.0));
    let mut out = vec![];
    tree.within_radius(&q, f32::INFINITY, &mut out);
    assert!(out.is_empty());
}

/// Integer lattice points scaled by `step` (exact ties for lattice and half-lattice queries).
fn lattice_point(x: i32, y: i32, z: i32, step: f32) -> Point3f {
    Point3f::new(x as f32 * step, y as f32 * step, z as f32 * step)
}

/// Clouds for `nearest`: lattice points (ties), each possibly repeated (duplicates at
/// different indices), NaN / infinite points, and continuous points, in random order.
fn nearest_cloud() -> impl Strategy<Value = Vec<Point3f>> {
    prop::collection::vec(
        (
            (0..5i32, 0..5i32, 0..5i32),
            0..12u8,
            1..4usize,
            (-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0),
        ),
        0..200,
    )
    .prop_map(|v| {
        let mut pts = vec![];
        for ((x, y, z), kind, copies, (jx, jy, jz)) in v {
            let p = match kind {
                0 => Point3f::new(f32::NAN, y as f32, z as f32),
                1 => Point3f::new(x as f32, f32::INFINITY, z as f32),
                2..=4 => Point3f::new(
                    (x as f32 + jx) * 0.01,
                    (y as f32 + jy) * 0.01,
                    (z as f32 + jz) * 0.01,
                ),
                _ => lattice_point(x, y, z, 0.01),
            };
            pts.extend(std::iter::repeat_n(p, copies));
        }
        pts
    })
}

/// Queries on the lattice, half-way between lattice points (up to 8 equidistant points), or
/// anywhere in and around the lattice's box.
fn nearest_query() -> impl Strategy<Value = Point3f> {
    prop_oneof![
        (-1..10i32, -1..10i32, -1..10i32).prop_map(|(x, y, z)| lattice_point(x, y, z, 0.005)),
        (-0.02f32..0.06, -0.02f32..0.06, -0.02f32..0.06)
            .prop_map(|(x, y, z)| Point3f::new(x, y, z)),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// Duplicates, lattice ties, NaN points: `nearest` equals brute force exactly.
    #[test]
    fn nearest_equals_brute_force_with_ties(
        pts in nearest_cloud(),
        queries in prop::collection::vec(nearest_query(), 1..16),
    ) {
        let tree = KdTree::new(&pts).unwrap();
        let bf = BruteForce::new(&pts);
        for q in &queries {
            prop_assert_eq!(tree.nearest(q), bf.nearest(q), "query {:?}", q);
            prop_assert_eq!(tree.nearest_via_kiddo(q), bf.nearest(q), "query {:?}", q);
        }
    }

    /// Dense lattices (more points than one kd-tree leaf in every direction), queries on
    /// lattice points, edge / face / cell centres: many exact ties spread over leaves; also
    /// k-nearest, radius and hybrid searches, at every scale.
    #[test]
    fn nearest_equals_brute_force_on_dense_lattice(
        side in 2..14i32,
        // Extreme steps: subnormal coordinates whose squared distances underflow to 0 (all
        // tied), and coordinates whose squared distances overflow to inf (never returned).
        step in prop_oneof![
            Just(0.01f32),
            Just(0.004f32),
            Just(1.0f32),
            0.001f32..0.1,
            Just(1.0e-41f32),
            Just(3.0e-22f32),
            Just(2.0e18f32),
        ],
        shuffle_seed in 0u64..1000,
        queries in prop::collection::vec((-2..30i32, -2..30i32, -2..30i32), 1..32),
    ) {
        let mut pts = vec![];
        for x in 0..side {
            for y in 0..side {
                for z in 0..side {
                    pts.push(lattice_point(x, y, z, step));
                }
            }
        }
        // A deterministic shuffle so that original indices do not follow the tree layout.
        let n = pts.len() as u64;
        for i in (1..pts.len()).rev() {
            let j = ((i as u64 * 2_654_435_761 + shuffle_seed) % n) as usize % (i + 1);
            pts.swap(i, j);
        }
        let tree = KdTree::new(&pts).unwrap();
        let bf = BruteForce::new(&pts);
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for &(x, y, z) in &queries {
            let q = lattice_point(x, y, z, step * 0.5);
            prop_assert_eq!(tree.nearest(&q), bf.nearest(&q), "query {:?}", q);
            // Bounds at lattice distances (ties exactly at the bound) and between them.
            for r2 in [0.0, 0.25, 0.5, 0.75, 1.0, 2.25].map(|f| f * step * step) {
                prop_assert_eq!(
                    tree.nearest_within(&q, r2), bf.nearest_within(&q, r2), "within2 {}, query {:?}", r2, q
                );
                prop_assert_eq!(tree.any_within(&q, r2), bf.any_within(&q, r2), "any {}, {:?}", r2, q);
            }
            tree.knn(&q, 12, &mut a);
            bf.knn(&q, 12, &mut b);
            prop_assert_eq!(&a, &b, "knn 12, query {:?}", q);
            tree.within_radius(&q, step * 1.5, &mut a);
            bf.within_radius(&q, step * 1.5, &mut b);
            prop_assert_eq!(&a, &b, "radius {}, query {:?}", step * 1.5, q);
            tree.hybrid(&q, step * 2.0, 40, &mut a);
            bf.hybrid(&q, step * 2.0, 40, &mut b);
            prop_assert_eq!(&a, &b, "hybrid {} / 40, query {:?}", step * 2.0, q);
        }
    }

    /// Random clouds with random queries near and far from them.
    #[test]
    fn nearest_equals_brute_force_continuous(
        pts in prop::collection::vec((-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0), 1..3000),
        queries in prop::collection::vec((-3.0f32..3.0, -3.0f32..3.0, -3.0f32..3.0), 1..32),
    ) {
        let pts: Vec<Point3f> = pts.into_iter().map(|(x, y, z)| Point3f::new(x, y, z)).collect();
        let tree = KdTree::new(&pts).unwrap();
        let bf = BruteForce::new(&pts);
        for (i, &(x, y, z)) in queries.iter().enumerate() {
            // Every other query sits on a cloud point (distance 0).
            let q = if i % 2 == 0 { pts[i * 7919 % pts.len()] } else { Point3f::new(x, y, z) };
            prop_assert_eq!(tree.nearest(&q), bf.nearest(&q), "query {:?}", q);
            for r2 in [0.0f32, 1e-4, 0.01, 0.1, 1.0, f32::INFINITY] {
                prop_assert_eq!(tree.nearest_within(&q, r2), bf.nearest_within(&q, r2));
                prop_assert_eq!(tree.any_within(&q, r2), bf.any_within(&q, r2));
            }
        }
    }
}

#[test]
fn nearest_prefers_smallest_index_among_duplicates_and_equidistant() {
    // 40 copies of two mirrored points (more than a kd-tree leaf), the query half-way.
    let mut pts = vec![];
    for _ in 0..40 {
        pts.push(Point3f::new(0.3, 0.0, 0.0));
        pts.push(Point3f::new(-0.1, 0.0, 0.0));
    }
    pts.push(Point3f::new(0.1, 0.2, 0.0));
    let tree = KdTree::new(&pts).unwrap();
    let q = Point3f::new(0.1, 0.0, 0.0);
    let bf = BruteForce::new(&pts);
    assert_eq!(tree.nearest(&q), bf.nearest(&q));
    // A NaN point and an overflowing point (squared distance +inf) are never returned.
    let pts = vec![
        Point3f::new(f32::NAN, 0.0, 0.0),
        Point3f::new(3.0e38, 0.0, 0.0),
        Point3f::new(-3.0e38, 0.0, 0.0),
    ];
    let tree = KdTree::new(&pts).unwrap();
    let bf = BruteForce::new(&pts);
    assert_eq!(bf.nearest(&Point3f::origin()), None);
    assert_eq!(tree.nearest(&Point3f::origin()), None);
    let q = Point3f::new(2.0e38, 0.0, 0.0);
    assert_eq!(tree.nearest(&q), bf.nearest(&q));
}

/// The search tree is built on first use, here from inside a parallel loop of queries (the
/// first of them builds it while the others wait): same answers as one thread, no deadlock.
#[test]
fn first_queries_in_parallel_build_the_tree_once() {
    use rayon::prelude::*;
    let side = 60;
    let pts: Vec<Point3f> = (0..side * side * side)
        .map(|i| {
            let (x, y, z) = (i % side, (i / side) % side, i / (side * side));
            Point3f::new(x as f32 * 0.01, y as f32 * 0.01, z as f32 * 0.01)
        })
        .collect();
    let queries: Vec<Point3f> = (0..20_000)
        .map(|i| {
            let t = i as f32 * 0.618_034;
            Point3f::new(
                t.fract() * 0.6,
                (t * 1.7).fract() * 0.6,
                (t * 2.9).fract() * 0.6,
            )
        })
        .collect();
    let tree = KdTree::new(&pts).unwrap();
    let parallel: Vec<_> = queries.par_iter().map(|q| tree.nearest(q)).collect();
    let mut out = Vec::new();
    let knn: Vec<_> = queries
        .par_iter()
        .map_init(Vec::new, |buf, q| {
            tree.knn(q, 3, buf);
            buf.clone()
        })
        .collect();
    let fresh = KdTree::new(&pts).unwrap();
    for (i, q) in queries.iter().enumerate() {
        assert_eq!(parallel[i], fresh.nearest(q), "query {q:?}");
        fresh.knn(q, 3, &mut out);
        assert_eq!(knn[i], out, "query {q:?}");
    }
}

#[test]
fn unbounded_k_returns_every_finite_point() {
    let mut pts: Vec<Point3f> = (0..500)
        .map(|i| Point3f::new((i % 7) as f32, (i % 11) as f32 * 0.5, (i / 77) as f32))
        .collect();
    pts[3] = Point3f::new(f32::NAN, 0.0, 0.0);
    let tree = KdTree::new(&pts).unwrap();
    let bf = BruteForce::new(&pts);
    let q = Point3f::new(3.0, 2.5, 1.0);
    let (mut a, mut b) = (Vec::new(), Vec::new());
    tree.knn(&q, usize::MAX, &mut a);
    bf.knn(&q, usize::MAX, &mut b);
    assert_eq!(a.len(), 499);
    assert_eq!(a, b);
    tree.hybrid(&q, 2.0, usize::MAX, &mut a);
    bf.hybrid(&q, 2.0, usize::MAX, &mut b);
    assert_eq!(a, b);
    tree.within_radius(&q, f32::INFINITY, &mut a);
    bf.within_radius(&q, f32::INFINITY, &mut b);
    assert_eq!(a, b);
}
