//! Benchmarks of partloc-cloud (`cargo bench -p partloc-cloud`).
//!
//! Synthetic: kd-tree build and queries on 100k uniform points. Real: the D415 scene
//! `clouds/d415_template_scenes/scene_0_base_link.pcd` under `PARTLOC_DATA` (default
//! `../shared/data` from the workspace root), read with a tiny local binary-PCD reader.

use divan::Bencher;
use partloc_cloud::KdTree;
use partloc_core::Point3f;
use partloc_core::knn::NearestNeighbors;
use rand::{RngExt, SeedableRng};

fn main() {
    divan::main();
}

fn uniform_points(n: usize, seed: u64) -> Vec<Point3f> {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            Point3f::new(
                rng.random::<f32>() * 0.4,
                rng.random::<f32>() * 0.4,
                rng.random::<f32>() * 0.1,
            )
        })
        .collect()
}

mod kdtree_100k {
    use super::*;

    const N: usize = 100_000;
    const QUERIES: usize = 1_000;

    #[divan::bench]
    fn build(b: Bencher) {
        let pts = uniform_points(N, 1);
        b.bench(|| KdTree::new(divan::black_box(&pts)));
    }

    #[divan::bench(args = [1, 10, 30])]
    fn knn_1000_queries(b: Bencher, k: usize) {
        let pts = uniform_points(N, 1);
        let q = uniform_points(QUERIES, 2);
        let tree = KdTree::new(&pts).unwrap_or_else(|e| panic!("{e}"));
        let mut out = Vec::new();
        b.bench_local(|| {
            let mut s = 0usize;
            for p in &q {
                tree.knn(p, k, &mut out);
                s += out.len();
            }
            s
        });
    }

    #[divan::bench]
    fn within_radius_5mm_1000_queries(b: Bencher) {
        let pts = uniform_points(N, 1);
        let q = uniform_points(QUERIES, 2);
        let tree = KdTree::new(&pts).unwrap_or_else(|e| panic!("{e}"));
        let mut out = Vec::new();
        b.bench_local(|| {
            let mut s = 0usize;
            for p in &q {
                tree.within_radius(p, 0.005, &mut out);
                s += out.len();
            }
            s
        });
    }

    #[divan::bench]
    fn hybrid_5mm_30_1000_queries(b: Bencher) {
        let pts = uniform_points(N, 1);
        let q = uniform_points(QUERIES, 2);
        let tree = KdTree::new(&pts).unwrap_or_else(|e| panic!("{e}"));
        let mut out = Vec::new();
        b.bench_local(|| {
            let mut s = 0usize;
            for p in &q {
                tree.hybrid(p, 0.005, 30, &mut out);
                s += out.len();
            }
            s
        });
    }
}
