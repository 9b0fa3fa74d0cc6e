#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Scene generation: ground truth, resting poses, visibility, determinism.

use nalgebra::Point3;
use partloc_core::TriangleMesh;
use partloc_core::shapes::demo_part;
use partloc_synth::noise::NoiseParams;
use partloc_synth::{SynthImage, SynthMode, SynthParams, synthesize};

fn params(mode: SynthMode, images: usize) -> SynthParams {
    SynthParams {
        mode,
        images,
        ..SynthParams::default()
    }
}

fn world_vertices(img: &SynthImage, k: usize, mesh: &TriangleMesh) -> Vec<Point3<f64>> {
    let world_from_model = img.camera_from_world.inverse() * img.gt[k].camera_from_model;
    mesh.vertices
        .iter()
        .map(|v| world_from_model * v.cast::<f64>())
        .collect()
}

#[test]
fn same_seed_same_images_on_any_thread_count() {
    let models = vec![demo_part()];
    let p = params(SynthMode::Single, 3);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let a = one.install(|| synthesize(&p, &models, 11).unwrap());
    let b = two.install(|| synthesize(&p, &models, 11).unwrap());
    assert_eq!(a.len(), 3);
    assert!(a == b, "1 and 2 threads differ");
    let c = synthesize(&p, &models, 12).unwrap();
    assert!(a[0].depth != c[0].depth, "another seed gives another image");
    // Images within a run differ from each other.
    assert!(a[0].depth != a[1].depth);
}

#[test]
fn single_mode_part_rests_on_a_facet_fully_visible() {
    let mesh = demo_part();
    let p = SynthParams {
        tilted_fraction: 0.0,
        distractors: 0,
        noise: NoiseParams::clean(),
        ..params(SynthMode::Single, 4)
    };
    let imgs = synthesize(&p, std::slice::from_ref(&mesh), 5).unwrap();
    for img in &imgs {
        assert_eq!(img.gt.len(), 1);
        assert_eq!(img.gt[0].obj_id, 1);
        let v = world_vertices(img, 0, &mesh);
        let zmin = v.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
        assert!(zmin.abs() < 1e-6, "lowest point at {zmin}");
        // Resting on a facet: at least 3 vertices on the table.
        let on_table = v.iter().filter(|p| p.z.abs() < 1e-5).count();
        assert!(on_table >= 3, "{on_table} vertices touch the table");
        let info = &img.gt_info[0];
        // The part on the table with nothing in front: fully visible except pixel centres
        // exactly on its contact line with the table, where the table wins the depth tie.
        assert!(
            info.visib_fract > 0.98,
            "visible fraction {}",
            info.visib_fract
        );
        assert!(info.px_count_all > 500);
        let mask_px = img.masks[0].data.iter().filter(|&&m| m == 255).count();
        assert_eq!(mask_px, info.px_count_visib);
        assert_eq!(
            info.px_count_valid, info.px_count_visib,
            "clean depth is valid on the part"
        );
        // The part is in view and in front of the camera.
        let t = img.gt[0].camera_from_model.translation.vector;
        let uv = img.camera.project(&Point3::from(t)).unwrap();
        assert!(uv.x > 0.0 && uv.x < 640.0 && uv.y > 0.0 && uv.y < 480.0);
        assert!(t.z > 0.3 && t.z < 0.9, "distance {}", t.z);
        // Depth units: 0.1 mm.
        let d = img.depth.get(uv.x.round() as usize, uv.y.round() as usize) as f64 * 0.1e-3;
        assert!(
            (d - t.z).abs() < 0.1,
            "depth {d} near the part origin {}",
            t.z
        );
    }
}

#[test]
fn tilted_parts_lean_on_a_support_and_do_not_sink_into_the_table() {
    let mesh = demo_part();
    let p = SynthParams {
        tilted_fraction: 1.0,
        noise: NoiseParams::clean(),
        ..params(SynthMode::Single, 3)
    };
    let imgs = synthesize(&p, std::slice::from_ref(&mesh), 9).unwrap();
    for img in &imgs {
        let v = world_vertices(img, 0, &mesh);
        let zmin = v.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
        // At or above the table, and resting on something lower than the part's own size.
        assert!(zmin > -1e-6, "{zmin}");
        assert!(zmin < 0.1, "{zmin}");
        assert!(img.gt_info[0].px_count_all > 300);
    }
}

#[test]
fn bin_mode_drops_touching_occluding_instances_into_the_tote() {
    let mesh = demo_part();
    let p = params(SynthMode::Bin, 2);
    let imgs = synthesize(&p, std::slice::from_ref(&mesh), 3).unwrap();
    let mut min_visib: f64 = 1.0;
    for img in &imgs {
        assert!(
            (6..=10).contains(&img.gt.len()),
            "{} instances",
            img.gt.len()
        );
        assert_eq!(img.masks.len(), img.gt.len());
        for k in 0..img.gt.len() {
            let v = world_vertices(img, k, &mesh);
            for p in &v {
                // Inside the tote's cavity (0.32 x 0.24, 6 mm walls), above its floor.
                assert!(
                    p.x.abs() < 0.16 - 0.006 + 1e-3 && p.y.abs() < 0.12 - 0.006 + 1e-3,
                    "{p}"
                );
                assert!(p.z > 0.006 - 1e-3, "{p}");
            }
            min_visib = min_visib.min(img.gt_info[k].visib_fract);
        }
        // Dropped, not stacked to the sky.
        let top = (0..img.gt.len())
            .flat_map(|k| world_vertices(img, k, &mesh))
            .map(|p| p.z)
            .fold(f64::NEG_INFINITY, f64::max);
        assert!(top < 0.4, "pile top {top}");
    }
    assert!(min_visib < 0.9, "some instance is occluded ({min_visib})");
}

#[test]
fn absent_mode_has_no_part_and_noise_leaves_most_pixels_valid() {
    let p = params(SynthMode::Absent, 2);
    let imgs = synthesize(&p, &[], 1).unwrap();
    assert_eq!(imgs.len(), 2);
    for img in &imgs {
        assert!(img.gt.is_empty() && img.masks.is_empty());
        let valid =
            img.depth.data.iter().filter(|&&d| d > 0).count() as f64 / img.depth.data.len() as f64;
        // The table fills the view; shadows, edge dropout and 0.2 % random dropout remove a few.
        assert!(valid > 0.8 && valid < 0.9999, "valid fraction {valid}");
        assert!(img.rgb.data.iter().any(|&c| c != [0, 0, 0]));
    }
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let p = params(SynthMode::Single, 1);
    assert!(synthesize(&p, &[], 1).is_err());
    let mut mm = demo_part();
    mm.scale(1000.0);
    let e = synthesize(&p, &[mm], 1).unwrap_err();
    assert!(e.to_string().contains("millimetres"), "{e}");
    let bad = SynthParams {
        depth_scale_mm: 0.0,
        ..p.clone()
    };
    assert!(synthesize(&bad, &[demo_part()], 1).is_err());
    let bad = SynthParams {
        bin_min: 5,
        bin_max: 2,
        ..p
    };
    assert!(synthesize(&bad, &[demo_part()], 1).is_err());
}
