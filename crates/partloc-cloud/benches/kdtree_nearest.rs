//! `KdTree` queries (exact tree) against their previous implementations through kiddo
//! (`*_via_kiddo`; `nearest_via_kiddo`: a kiddo 2-nearest search, a tie check and a `Vec`
//! per call; `knn_via_kiddo`: k + 1 nearest and a tie check), measured in the same run
//! (`cargo bench -p partloc-cloud --bench kdtree_nearest`).
//!
//! The cloud is a wavy height field (a part-like surface, 0.4 m x 0.4 m, +-2 cm waves)
//! sampled at 20k and 300k random points; the queries are other samples of the same surface
//! displaced by up to 1 mm along z, as in ICP correspondences and model scoring.

use divan::Bencher;
use partloc_cloud::KdTree;
use partloc_core::Point3f;
use partloc_core::knn::NearestNeighbors;
use rand::{RngExt, SeedableRng};

fn main() {
    divan::main();
}

const QUERIES: usize = 10_000;

fn height(x: f32, y: f32) -> f32 {
    0.02 * (x * 30.0).sin() * (y * 20.0).cos()
}

/// `n` samples of the surface, each displaced along z by a uniform offset in `+-noise`.
fn surface(n: usize, noise: f32, seed: u64) -> Vec<Point3f> {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let x = rng.random::<f32>() * 0.4;
            let y = rng.random::<f32>() * 0.4;
            let dz = (rng.random::<f32>() * 2.0 - 1.0) * noise;
            Point3f::new(x, y, height(x, y) + dz)
        })
        .collect()
}

fn setup(n: usize) -> (KdTree, Vec<Point3f>) {
    let tree = KdTree::new(&surface(n, 0.0, 1)).unwrap_or_else(|e| panic!("{e}"));
    // Both search structures are built on first use; keep that out of the timing.
    let _ = tree.nearest(&Point3f::origin());
    tree.within_radius(&Point3f::origin(), 0.001, &mut Vec::new());
    (tree, surface(QUERIES, 0.001, 2))
}

const SIZES: [usize; 2] = [20_000, 300_000];

/// The current `nearest`: kiddo `nearest_one` plus an exact tie check.
#[divan::bench(args = SIZES)]
fn nearest_10000_queries(b: Bencher, n: usize) {
    let (tree, q) = setup(n);
    b.bench_local(|| {
        q.iter()
            .filter_map(|p| tree.nearest(p))
            .fold(0usize, |s, n| s.wrapping_add(n.index))
    });
}

/// The previous `nearest` (baseline).
#[divan::bench(args = SIZES)]
fn nearest_via_kiddo_10000_queries(b: Bencher, n: usize) {
    let (tree, q) = setup(n);
    b.bench_local(|| {
        q.iter()
            .filter_map(|p| tree.nearest_via_kiddo(p))
            .fold(0usize, |s, n| s.wrapping_add(n.index))
    });
}

/// k-nearest with k = 12 (normals) and 100: the exact tree.
#[divan::bench(args = SIZES, consts = [12, 100])]
fn knn_10000_queries<const K: usize>(b: Bencher, n: usize) {
    let (tree, q) = setup(n);
    let mut out = Vec::new();
    b.bench_local(|| {
        let mut s = 0usize;
        for p in &q {
            tree.knn(p, K, &mut out);
            s = s.wrapping_add(out[K - 1].index);
        }
        s
    });
}

/// k-nearest through kiddo (baseline).
#[divan::bench(args = SIZES, consts = [12, 100])]
fn knn_via_kiddo_10000_queries<const K: usize>(b: Bencher, n: usize) {
    let (tree, q) = setup(n);
    let mut out = Vec::new();
    b.bench_local(|| {
        let mut s = 0usize;
        for p in &q {
            tree.knn_via_kiddo(p, K, &mut out);
            s = s.wrapping_add(out[K - 1].index);
        }
        s
    });
}

/// Radius search, 3 mm (about 55 points on the 300k surface, 4 on the 20k one): exact tree.
#[divan::bench(args = SIZES)]
fn within_3mm_10000_queries(b: Bencher, n: usize) {
    let (tree, q) = setup(n);
    let mut out = Vec::new();
    b.bench_local(|| {
        let mut s = 0usize;
        for p in &q {
            tree.within_radius(p, 0.003, &mut out);
            s = s.wrapping_add(out.len());
        }
        s
    });
}

/// Radius search, 3 mm, through kiddo (baseline).
#[divan::bench(args = SIZES)]
fn within_3mm_via_kiddo_10000_queries(b: Bencher, n: usize) {
    let (tree, q) = setup(n);
    let mut out = Vec::new();
    b.bench_local(|| {
        let mut s = 0usize;
        for p in &q {
            tree.within_radius_via_kiddo(p, 0.003, &mut out);
            s = s.wrapping_add(out.len());
        }
        s
    });
}
