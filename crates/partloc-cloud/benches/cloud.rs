//! Benchmarks of partloc-cloud (`cargo bench -p partloc-cloud`).
//!
//! Synthetic: kd-tree build and queries on 100k uniform points. Real: the D415 scene
//! `clouds/d415_template_scenes/scene_0_base_link.pcd` under `PARTLOC_DATA` (default
//! `../shared/data` from the workspace root), read with a tiny local binary-PCD reader.

#[path = "../tests/common/pcd.rs"]
mod pcd;

use std::sync::OnceLock;

use divan::Bencher;
use partloc_cloud::KdTree;
use partloc_cloud::filter::{
    crop_box, remove_points_at, voxel_downsample, voxel_downsample_reference,
};
use partloc_cloud::normals::{NormalSearch, estimate_normals};
use partloc_cloud::{compute_fpfh, segment_plane};
use partloc_core::knn::NearestNeighbors;
use partloc_core::{Point3f, PointCloud, Vector3f};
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

/// `KdTree::new` plus one `nearest` query, which builds its search tree (on first use).
fn built(points: &[Point3f]) -> KdTree {
    let tree = KdTree::new(points).unwrap_or_else(|e| panic!("{e}"));
    let _ = tree.nearest(&Point3f::origin());
    tree
}

mod kdtree_100k {
    use super::*;

    const N: usize = 100_000;
    const QUERIES: usize = 1_000;

    #[divan::bench]
    fn build(b: Bencher) {
        let pts = uniform_points(N, 1);
        b.bench(|| built(divan::black_box(&pts)));
    }

    #[divan::bench(args = [1, 10, 30])]
    fn knn_1000_queries(b: Bencher, k: usize) {
        let pts = uniform_points(N, 1);
        let q = uniform_points(QUERIES, 2);
        let tree = built(&pts);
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
    fn nearest_10000_queries(b: Bencher) {
        let pts = uniform_points(N, 1);
        let q = uniform_points(10_000, 2);
        let tree = built(&pts);
        b.bench_local(|| q.iter().filter_map(|p| tree.nearest(p)).count());
    }

    /// ICP-style correspondences: a reusable cell list (built outside the loop).
    #[divan::bench]
    fn radius_grid_nearest_within_5mm_10000_queries(b: Bencher) {
        let pts = uniform_points(N, 1);
        let q = uniform_points(10_000, 2);
        let tree = built(&pts);
        let grid = tree.radius_grid(0.005);
        b.bench_local(|| grid.nearest_within(&q, 0.005));
    }

    #[divan::bench]
    fn radius_grid_build_5mm(b: Bencher) {
        let pts = uniform_points(N, 1);
        let tree = built(&pts);
        b.bench_local(|| tree.radius_grid(0.005));
    }

    #[divan::bench]
    fn within_radius_5mm_1000_queries(b: Bencher) {
        let pts = uniform_points(N, 1);
        let q = uniform_points(QUERIES, 2);
        let tree = built(&pts);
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
        let tree = built(&pts);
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

/// Camera origin of the D415 recordings in base_link (invalid pixels).
const D415_ORIGIN: Point3f = Point3f::new(0.9637014, 0.02123857, 0.33466165);
const CROP_MIN: Point3f = Point3f::new(0.30, -0.10, f32::NEG_INFINITY);
const CROP_MAX: Point3f = Point3f::new(0.70, 0.35, f32::INFINITY);
const VOXEL: f64 = 0.004;
const NORMALS: NormalSearch = NormalSearch::Hybrid {
    radius: 0.012,
    max_nn: 30,
};

struct Scene {
    full: PointCloud,
    /// The whole scene without its invalid points (NaN, and the most repeated point: the
    /// camera origin), ~257k points, as the pipeline voxelises it.
    valid: PointCloud,
    cropped: PointCloud,
    voxels: PointCloud,
    voxel_normals: Vec<Vector3f>,
}

/// The real scene, prepared once; `None` (benches skipped) without the shared data.
fn scene() -> Option<&'static Scene> {
    static SCENE: OnceLock<Option<Scene>> = OnceLock::new();
    SCENE
        .get_or_init(|| {
            let dir = std::env::var_os("PARTLOC_DATA")
                .map(std::path::PathBuf::from)
                .unwrap_or_else(|| {
                    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data")
                });
            let path = dir.join("clouds/d415_template_scenes/scene_0_base_link.pcd");
            let points = match pcd::read_binary_pcd_xyz(&path) {
                Ok(p) => p,
                Err(e) => {
                    eprintln!("skipping scene benches: {e}");
                    return None;
                }
            };
            let full = PointCloud::from_points(points);
            let valid = without_most_repeated(&full);
            let cropped = remove_points_at(&crop_box(&full, CROP_MIN, CROP_MAX), D415_ORIGIN, 0.0);
            let voxels = voxel_downsample(&cropped, VOXEL).ok()?;
            let tree = KdTree::new(&voxels.points).ok()?;
            let voxel_normals = estimate_normals(&voxels, &tree, NORMALS);
            eprintln!(
                "scene_0: {} points, {} after crop, {} voxels of {} mm",
                full.len(),
                cropped.len(),
                voxels.len(),
                VOXEL * 1e3
            );
            eprintln!("scene_0: {} valid points", valid.len());
            Some(Scene {
                full,
                valid,
                cropped,
                voxels,
                voxel_normals,
            })
        })
        .as_ref()
}

/// The finite points of `cloud` other than copies of its most repeated point.
fn without_most_repeated(cloud: &PointCloud) -> PointCloud {
    let bits = |p: &Point3f| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
    let mut counts = std::collections::HashMap::<[u32; 3], usize>::new();
    for p in cloud
        .points
        .iter()
        .filter(|p| p.iter().all(|v| v.is_finite()))
    {
        *counts.entry(bits(p)).or_default() += 1;
    }
    let most = counts
        .into_iter()
        .max_by_key(|&(b, c)| (c, b))
        .map(|(b, _)| b);
    let keep: Vec<usize> = (0..cloud.len())
        .filter(|&i| {
            let p = &cloud.points[i];
            p.iter().all(|v| v.is_finite()) && Some(bits(p)) != most
        })
        .collect();
    cloud.select(&keep)
}

mod d415_scene {
    use super::*;

    #[divan::bench]
    fn crop_300k(b: Bencher) {
        let Some(s) = scene() else { return };
        b.bench(|| crop_box(&s.full, CROP_MIN, CROP_MAX));
    }

    #[divan::bench]
    fn crop_and_remove_origin_300k(b: Bencher) {
        let Some(s) = scene() else { return };
        b.bench(|| remove_points_at(&crop_box(&s.full, CROP_MIN, CROP_MAX), D415_ORIGIN, 0.0));
    }

    #[divan::bench]
    fn kdtree_build_cropped(b: Bencher) {
        let Some(s) = scene() else { return };
        b.bench(|| built(&s.cropped.points));
    }

    #[divan::bench]
    fn kdtree_build_voxels(b: Bencher) {
        let Some(s) = scene() else { return };
        b.bench(|| built(&s.voxels.points));
    }

    #[divan::bench]
    fn voxel_4mm(b: Bencher) {
        let Some(s) = scene() else { return };
        b.bench(|| voxel_downsample(&s.cropped, VOXEL));
    }

    /// The whole valid scene (~257k points) at 4.2 mm, run-sorting implementation.
    #[divan::bench]
    fn voxel_4_2mm_valid_257k(b: Bencher) {
        let Some(s) = scene() else { return };
        b.bench(|| voxel_downsample(&s.valid, 0.0042));
    }

    /// The same with the previous point-sorting implementation (bit-identical output).
    #[divan::bench]
    fn voxel_4_2mm_valid_257k_reference(b: Bencher) {
        let Some(s) = scene() else { return };
        b.bench(|| voxel_downsample_reference(&s.valid, 0.0042));
    }

    #[divan::bench]
    fn normals_hybrid_12mm_30(b: Bencher) {
        let Some(s) = scene() else { return };
        let tree = built(&s.voxels.points);
        b.bench(|| estimate_normals(&s.voxels, &tree, NORMALS));
    }

    #[divan::bench]
    fn fpfh_20mm_100(b: Bencher) {
        let Some(s) = scene() else { return };
        let tree = built(&s.voxels.points);
        b.bench(|| compute_fpfh(&s.voxels.points, &s.voxel_normals, &tree, 0.02, 100));
    }

    #[divan::bench]
    fn plane_ransac_cropped_10mm(b: Bencher) {
        let Some(s) = scene() else { return };
        b.bench(|| segment_plane(&s.cropped, 0.01, 3, 1000, 0));
    }

    /// The whole scene preparation: crop + origin removal (300k points), voxel 4 mm, kd-tree,
    /// table removal by RANSAC (10 mm), normals (12 mm / 30) oriented to the camera, FPFH
    /// (20 mm / 100) of the remaining points.
    #[divan::bench]
    fn pipeline_crop_to_fpfh(b: Bencher) {
        let Some(s) = scene() else { return };
        b.bench(|| {
            let crop = remove_points_at(&crop_box(&s.full, CROP_MIN, CROP_MAX), D415_ORIGIN, 0.0);
            let v = voxel_downsample(&crop, VOXEL).unwrap_or_else(|e| panic!("{e}"));
            let plane = segment_plane(&v, 0.01, 3, 1000, 0);
            let keep: Vec<usize> = match &plane {
                Some(fit) => {
                    let mut inlier = vec![false; v.len()];
                    for &i in &fit.inliers {
                        inlier[i] = true;
                    }
                    (0..v.len()).filter(|&i| !inlier[i]).collect()
                }
                None => (0..v.len()).collect(),
            };
            let objects = v.select(&keep);
            let tree = KdTree::new(&objects.points).unwrap_or_else(|e| panic!("{e}"));
            let mut normals = estimate_normals(&objects, &tree, NORMALS);
            partloc_cloud::orient_normals_towards(&objects.points, &mut normals, D415_ORIGIN);
            compute_fpfh(&objects.points, &normals, &tree, 0.02, 100)
        });
    }

    #[divan::bench]
    fn plane_ransac_voxels_10mm(b: Bencher) {
        let Some(s) = scene() else { return };
        b.bench(|| segment_plane(&s.voxels, 0.01, 3, 1000, 0));
    }
}
