#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The reference pipeline steps on a real D415 scene (skipped without the shared data).

#[path = "common/pcd.rs"]
mod pcd;

use partloc_cloud::filter::{crop_box, remove_points_at, voxel_downsample};
use partloc_cloud::normals::{NormalSearch, estimate_normals, orient_normals_towards};
use partloc_cloud::{KdTree, compute_fpfh, segment_plane};
use partloc_core::{Point3f, PointCloud};
use partloc_testdata::data_dir;

/// Camera origin of the D415 recordings in base_link, where invalid pixels were stored.
const D415_ORIGIN: Point3f = Point3f::new(0.9637014, 0.02123857, 0.33466165);

fn scene(dir: &std::path::Path, name: &str) -> PointCloud {
    let path = dir.join("clouds/d415_template_scenes").join(name);
    PointCloud::from_points(pcd::read_binary_pcd_xyz(&path).unwrap())
}

#[test]
fn d415_scene_pipeline_matches_reference_counts() {
    let Some(dir) = data_dir() else { return };
    for (name, total, passthrough, object) in [
        ("scene_0_base_link.pcd", 299_230, 125_227, 6285),
        ("scene_1_base_link.pcd", 299_222, 124_721, 7183),
    ] {
        let cloud = scene(&dir, name);
        assert_eq!(cloud.len(), total);
        // ~40-46 k invalid points at the camera origin (data README).
        let valid = remove_points_at(&cloud, D415_ORIGIN, 0.0);
        let invalid = total - valid.len();
        assert!((40_000..=46_000).contains(&invalid), "{invalid} invalid");
        // Inclusive pass-through on x and y reproduces the reference exactly.
        let crop = crop_box(
            &valid,
            Point3f::new(0.30, -0.10, f32::NEG_INFINITY),
            Point3f::new(0.70, 0.35, f32::INFINITY),
        );
        assert_eq!(crop.len(), passthrough, "{name}");
        // PCL RANSAC plane removal, 0.01 m: the object candidates are the outliers; RANSAC is
        // random, so the reference count is matched closely, not exactly.
        let fit = segment_plane(&crop, 0.01, 3, 1000, 0).unwrap();
        let outliers = crop.len() - fit.inliers.len();
        let rel = (outliers as f64 - object as f64).abs() / object as f64;
        assert!(rel < 0.05, "{name}: {outliers} object points vs {object}");
        // Table at z ~ -0.011 m, normal ~ +z.
        assert!(fit.plane.normal.z > 0.99);
        let n = fit.plane.normal;
        let z_mid = -(fit.plane.d + n.x * 0.5 + n.y * 0.125) / n.z;
        eprintln!(
            "{name}: {outliers} object points (reference {object}), plane {n:?} z_mid {z_mid}"
        );
        assert!((z_mid + 0.011).abs() < 0.005, "table height {z_mid}");
        // Voxel grid, normals, FPFH run and give sane output.
        let v = voxel_downsample(&crop, 0.004).unwrap();
        assert!((5_000..20_000).contains(&v.len()), "{} voxels", v.len());
        let tree = KdTree::new(&v.points).unwrap();
        let mut normals = estimate_normals(
            &v,
            &tree,
            NormalSearch::Hybrid {
                radius: 0.012,
                max_nn: 30,
            },
        );
        orient_normals_towards(&v.points, &mut normals, D415_ORIGIN);
        // Table points (near z = -0.011) have normals close to +z after orientation.
        let table: Vec<usize> = (0..v.len())
            .filter(|&i| (v.points[i].z + 0.011).abs() < 0.002)
            .collect();
        let up = table.iter().filter(|&&i| normals[i].z > 0.9).count();
        assert!(up as f64 > 0.9 * table.len() as f64);
        let f = compute_fpfh(&v.points, &normals, &tree, 0.02, 100);
        assert_eq!(f.len(), v.len());
        assert!(f.iter().all(|h| h.iter().all(|x| x.is_finite())));
    }
}
