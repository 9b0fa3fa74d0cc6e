//! The reported (or best) pose of one object drawn over a BOP image, for looking at false
//! positives: the model's dense points expected visible, coloured by what the sensor saw along
//! their rays (green: consistent, red: occluded by another surface, yellow: seen through, blue:
//! no data), the hidden ones dark grey; the crop around the model, 4x. Prints the pose's scores
//! and heights above the table. `IM`: an image of the dataset's first scene (absent-part sets have one), or `SCENE:IM`.
//!
//! `cargo run --release -p partloc-locate --example pose_overlay -- DATASET OBJ IM OUT.png [cfg]`
#![allow(clippy::unwrap_used, clippy::expect_used)]

use partloc_core::Point3f;
use partloc_locate::locate;
use partloc_locate::visibility::{RayCheck, ray_check, visible_points};

mod common;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let ds = partloc_io::bop::BopDataset::open(&args[1], "test").unwrap();
    let oid: u32 = args[2].parse().unwrap();
    let config = common::config_arg(args.get(5));
    let model = common::cad_model(&ds, oid, &config);
    // `IM` or `SCENE:IM` (the cross-object sets hold one scene per part).
    let im = common::image_arg(&ds, &args[3]);
    let scene = common::scene_of(&im, model.voxel, &config).unwrap();
    let r = locate(&scene, std::slice::from_ref(&model), &config).unwrap();
    let c = r.found.as_ref().or_else(|| r.best()).unwrap();
    println!("{c:#?}");
    let pose = c.scene_from_model;
    let t = pose.cast::<f32>();
    let world: Vec<Point3f> = model.dense_points.iter().map(|p| t * p).collect();
    let normals = common::dense_normals(&model);
    let vis = visible_points(
        &model.dense_points,
        &normals,
        &pose,
        &scene.viewpoint,
        model.voxel / 3.0,
    );
    let vis_pts: Vec<Point3f> = vis.iter().map(|&i| world[i]).collect();
    let dist = pose.translation.vector.norm().max(0.05);
    let rays = ray_check(
        &vis_pts,
        &scene.dense_points,
        &scene.viewpoint,
        (model.voxel / 2.0 / dist) as f32,
        (3.0 * config.refine.fine_distance) as f32,
    );
    if let Some((n, d)) = scene.plane {
        let h: Vec<f64> = world
            .iter()
            .map(|p| n.dot(&p.coords.cast::<f64>()) + d)
            .collect();
        let lo = h.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = h.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        println!(
            "heights above table: min {:.1} mm max {:.1} mm (band {:.1} mm)",
            lo * 1e3,
            hi * 1e3,
            scene.plane_band * 1e3
        );
    }
    let count = |k: RayCheck| rays.iter().filter(|&&r| r == k).count();
    println!(
        "visible {} consistent {} occluded {} see-through {} unknown {}",
        vis.len(),
        count(RayCheck::Consistent),
        count(RayCheck::Occluded),
        count(RayCheck::SeeThrough),
        count(RayCheck::Unknown)
    );
    let mut rgb = partloc_io::image::read_rgb(im.rgb_path.as_ref().unwrap()).unwrap();
    let mut paint = |p: &Point3f, c: [u8; 3]| {
        if let Some(uv) = im.camera.project(&p.cast::<f64>()) {
            let (u, v) = (uv.x.round() as i64, uv.y.round() as i64);
            if u >= 0 && v >= 0 && (u as usize) < rgb.width && (v as usize) < rgb.height {
                let k = v as usize * rgb.width + u as usize;
                rgb.data[k] = c;
            }
        }
    };
    let mut is_vis = vec![false; world.len()];
    for &i in &vis {
        is_vis[i] = true;
    }
    for (i, p) in world.iter().enumerate() {
        if !is_vis[i] {
            paint(p, [60, 60, 60]);
        }
    }
    for (p, r) in vis_pts.iter().zip(&rays) {
        let c = match r {
            RayCheck::Consistent => [0, 220, 0],
            RayCheck::Occluded => [230, 0, 0],
            RayCheck::SeeThrough => [255, 255, 0],
            RayCheck::Unknown => [0, 0, 255],
        };
        paint(p, c);
    }
    // Scene points within the model's reach that no model point lies within 3 mm of: magenta
    // (the table band left out).
    {
        let tree = partloc_cloud::KdTree::new(&world).unwrap();
        let centre = t * Point3f::origin();
        let reach = (model.diameter * 0.5) as f32;
        let plane = scene.plane;
        let band = scene.plane_band;
        use partloc_core::knn::NearestNeighbors;
        for p in &scene.dense_points {
            let off_table = plane.is_none_or(|(n, d)| n.dot(&p.coords.cast::<f64>()) + d > band);
            if off_table && (p - centre).norm() < reach && !tree.any_within(p, 9e-6) {
                paint(p, [255, 0, 255]);
            }
        }
    }
    // The model's neighbourhood, 4x (nearest pixel).
    let uvs: Vec<(f64, f64)> = world
        .iter()
        .filter_map(|p| im.camera.project(&p.cast::<f64>()))
        .map(|uv| (uv.x, uv.y))
        .collect();
    let (u0, u1, v0, v1) = uvs.iter().fold(
        (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ),
        |a, &(u, v)| (a.0.min(u), a.1.max(u), a.2.min(v), a.3.max(v)),
    );
    let clampu = |x: f64| x.clamp(0.0, rgb.width as f64 - 1.0) as usize;
    let clampv = |y: f64| y.clamp(0.0, rgb.height as f64 - 1.0) as usize;
    let (u0, u1, v0, v1) = (
        clampu(u0 - 30.0),
        clampu(u1 + 30.0),
        clampv(v0 - 30.0),
        clampv(v1 + 30.0),
    );
    let (w, h) = ((u1 - u0 + 1) * 4, (v1 - v0 + 1) * 4);
    let data = (0..w * h)
        .map(|k| rgb.data[(v0 + k / w / 4) * rgb.width + u0 + (k % w) / 4])
        .collect();
    let crop = partloc_core::image::Image {
        width: w,
        height: h,
        data,
    };
    partloc_io::image::write_png_rgb(&args[4], &crop).unwrap();
}
