//! `KdTree` queries (exact tree) against their previous implementations through kiddo
//! (`*_via_kiddo`; `nearest_via_kiddo`: a kiddo 2-nearest search, a tie check and a `Vec`
//! per call; `knn_via_kiddo`: k + 1 nearest and a tie check), measured in the same run
//! (`cargo bench -p partloc-cloud --bench kdtree_nearest`).
//!
//! The cloud is a wavy height field (a part-like surface, 0.4 m x 0.4 m, +-2 cm waves)
//! sampled at 20k and 300k random points; the queries are other samples of the same surface
//! displaced by up to 1 mm along z, as in ICP correspondences and model scoring. Real:
//! `nearest` from every 12th point of the cropped D415 scene 1 into the cropped scene 0
//! (`clouds/d415_template_scenes` under `PARTLOC_DATA`, default `../shared/data`; skipped
//! without it).

#[path = "../tests/common/pcd.rs"]
mod pcd;

use std::sync::OnceLock;

use divan::Bencher;
use partloc_cloud::KdTree;
use partloc_cloud::filter::{crop_box, remove_points_at};
use partloc_core::knn::NearestNeighbors;
use partloc_core::{Point3f, PointCloud};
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
    // The search tree and the baselines' kiddo tree are built on first use; not timed.
    let _ = tree.nearest(&Point3f::origin());
    let _ = tree.nearest_via_kiddo(&Point3f::origin());
    (tree, surface(QUERIES, 0.001, 2))
}

const SIZES: [usize; 2] = [20_000, 300_000];

/// `nearest` (ICP correspondences, scoring): the exact tree.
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

/// Hybrid searches as for normals (3 mm: about 55 points on the 300k surface, 4 on the 20k
/// one; at most 30) and FPFH (5 mm: about 150 / 10 points; at most 100): the exact tree.
#[divan::bench(args = SIZES, consts = [30, 100])]
fn hybrid_10000_queries<const MAX_NN: usize>(b: Bencher, n: usize) {
    let (tree, q) = setup(n);
    let mut out = Vec::new();
    let radius = if MAX_NN <= 30 { 0.003 } else { 0.005 };
    b.bench_local(|| {
        let mut s = 0usize;
        for p in &q {
            tree.hybrid(p, radius, MAX_NN, &mut out);
            s = s.wrapping_add(out.len());
        }
        s
    });
}

/// Hybrid searches through kiddo (baseline).
#[divan::bench(args = SIZES, consts = [30, 100])]
fn hybrid_via_kiddo_10000_queries<const MAX_NN: usize>(b: Bencher, n: usize) {
    let (tree, q) = setup(n);
    let mut out = Vec::new();
    let radius = if MAX_NN <= 30 { 0.003 } else { 0.005 };
    b.bench_local(|| {
        let mut s = 0usize;
        for p in &q {
            tree.hybrid_via_kiddo(p, radius, MAX_NN, &mut out);
            s = s.wrapping_add(out.len());
        }
        s
    });
}

/// `KdTree::new` and a first `nearest_via_kiddo`, which builds the kiddo tree (what
/// `KdTree::new` built before).
#[divan::bench(args = SIZES)]
fn build_kiddo(b: Bencher, n: usize) {
    let pts = surface(n, 0.0, 1);
    b.bench_local(|| {
        let tree = KdTree::new(&pts).unwrap_or_else(|e| panic!("{e}"));
        let _ = tree.nearest_via_kiddo(&Point3f::origin());
        tree
    });
}

/// `KdTree::new` and a first `nearest`, which builds the exact tree.
#[divan::bench(args = SIZES)]
fn build_exact(b: Bencher, n: usize) {
    let pts = surface(n, 0.0, 1);
    b.bench_local(|| {
        let tree = KdTree::new(&pts).unwrap_or_else(|e| panic!("{e}"));
        let _ = tree.nearest(&Point3f::origin());
        tree
    });
}

/// Camera origin of the D415 recordings in base_link (invalid pixels).
const D415_ORIGIN: Point3f = Point3f::new(0.9637014, 0.02123857, 0.33466165);

fn d415_cropped(dir: &std::path::Path, name: &str) -> Result<Vec<Point3f>, String> {
    let path = dir.join("clouds/d415_template_scenes").join(name);
    let cloud = PointCloud::from_points(pcd::read_binary_pcd_xyz(&path)?);
    let min = Point3f::new(0.30, -0.10, f32::NEG_INFINITY);
    let max = Point3f::new(0.70, 0.35, f32::INFINITY);
    Ok(remove_points_at(&crop_box(&cloud, min, max), D415_ORIGIN, 0.0).points)
}

/// (tree over the cropped scene 0, every 12th point of the cropped scene 1), once.
fn d415() -> Option<&'static (KdTree, Vec<Point3f>)> {
    static SCENES: OnceLock<Option<(KdTree, Vec<Point3f>)>> = OnceLock::new();
    SCENES
        .get_or_init(|| {
            let dir = std::env::var_os("PARTLOC_DATA")
                .map(std::path::PathBuf::from)
                .unwrap_or_else(|| {
                    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data")
                });
            let load = || -> Result<(KdTree, Vec<Point3f>), String> {
                let target = d415_cropped(&dir, "scene_0_base_link.pcd")?;
                let queries: Vec<Point3f> = d415_cropped(&dir, "scene_1_base_link.pcd")?
                    .into_iter()
                    .step_by(12)
                    .collect();
                let tree = KdTree::new(&target).map_err(|e| e.to_string())?;
                let _ = tree.nearest(&Point3f::origin());
                let _ = tree.nearest_via_kiddo(&Point3f::origin());
                eprintln!(
                    "d415: {} target points, {} queries",
                    target.len(),
                    queries.len()
                );
                Ok((tree, queries))
            };
            load()
                .map_err(|e| eprintln!("skipping d415 benches: {e}"))
                .ok()
        })
        .as_ref()
}

/// `nearest` between two real scenes: the exact tree.
#[divan::bench]
fn d415_nearest(b: Bencher) {
    let Some((tree, q)) = d415() else { return };
    b.bench_local(|| {
        q.iter()
            .filter_map(|p| tree.nearest(p))
            .fold(0usize, |s, n| s.wrapping_add(n.index))
    });
}

/// `nearest` between two real scenes through kiddo (baseline).
#[divan::bench]
fn d415_nearest_via_kiddo(b: Bencher) {
    let Some((tree, q)) = d415() else { return };
    b.bench_local(|| {
        q.iter()
            .filter_map(|p| tree.nearest_via_kiddo(p))
            .fold(0usize, |s, n| s.wrapping_add(n.index))
    });
}
