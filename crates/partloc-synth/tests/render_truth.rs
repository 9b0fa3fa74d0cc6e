#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The renderer against analytic geometry.

use nalgebra::{Point3, Translation3, UnitQuaternion, Vector3};
use partloc_core::camera::CameraModel;
use partloc_core::image::Image;
use partloc_core::{Isometry3, Point3f, TriangleMesh};
use partloc_synth::noise::{NoiseParams, apply_depth_noise, quantize_depth};
use partloc_synth::primitives::{box_mesh, sphere_mesh};
use partloc_synth::render::{RenderObject, render};
use partloc_synth::scene::d415_camera;
use rand::SeedableRng;
use rand_pcg::Pcg64;

fn ray(cam: &CameraModel, x: usize, y: usize) -> Vector3<f64> {
    Vector3::new(
        (x as f64 - cam.cx) / cam.fx,
        (y as f64 - cam.cy) / cam.fy,
        1.0,
    )
}

fn obj(mesh: &TriangleMesh, pose: Isometry3, id: u32) -> RenderObject<'_> {
    RenderObject::auto(mesh, pose, id)
}

#[test]
fn inclined_plane_renders_its_analytic_depth() {
    let cam = d415_camera();
    // A 2 m x 2 m square (z = 0 in its frame), tilted 35 deg about x and 20 deg about y,
    // 0.7 m in front of the camera, seen through a non-trivial camera_from_world.
    let quad = TriangleMesh {
        vertices: vec![
            Point3f::new(-1.0, -1.0, 0.0),
            Point3f::new(1.0, -1.0, 0.0),
            Point3f::new(1.0, 1.0, 0.0),
            Point3f::new(-1.0, 1.0, 0.0),
        ],
        triangles: vec![[0, 1, 2], [0, 2, 3]],
    };
    let camera_from_plane = Isometry3::from_parts(
        Translation3::new(0.05, -0.03, 0.7),
        UnitQuaternion::from_euler_angles(35f64.to_radians(), 20f64.to_radians(), 0.3),
    );
    let camera_from_world = Isometry3::from_parts(
        Translation3::new(0.2, 0.1, -0.3),
        UnitQuaternion::from_euler_angles(0.1, -0.2, 0.5),
    );
    let world_from_plane = camera_from_world.inverse() * camera_from_plane;
    let out = render(&[obj(&quad, world_from_plane, 7)], &cam, &camera_from_world);
    let n = camera_from_plane.rotation * Vector3::z();
    let p0 = camera_from_plane.translation.vector;
    let plane_from_camera = camera_from_plane.inverse();
    let mut worst = 0.0f64;
    let mut covered = 0;
    for y in 0..cam.height as usize {
        for x in 0..cam.width as usize {
            let r = ray(&cam, x, y);
            let z = n.dot(&p0) / n.dot(&r);
            let got = out.depth_m.get(x, y) as f64;
            let q = plane_from_camera * Point3::from(r * z);
            let inside = z > 0.0 && q.x.abs() < 1.0 && q.y.abs() < 1.0;
            let margin = (1.0 - q.x.abs()).min(1.0 - q.y.abs()).abs();
            if margin < 1e-9 {
                continue; // centre on the square's border: either answer is right
            }
            assert_eq!(got > 0.0, inside, "pixel {x},{y} coverage");
            if !inside {
                assert_eq!(out.object_id.get(x, y), 0);
                continue;
            }
            assert_eq!(out.object_id.get(x, y), 7);
            worst = worst.max((got - z).abs());
            covered += 1;
            let nc = out.normal_cam.get(x, y);
            let nn = Vector3::new(nc[0] as f64, nc[1] as f64, nc[2] as f64);
            assert!(nn.dot(&n).abs() > 1.0 - 1e-6);
            assert!(nn.dot(&r) < 0.0, "normal faces the camera");
        }
    }
    assert!(covered > 200_000, "{covered}");
    assert!(worst < 1e-5, "worst depth error {worst} m");
}

/// Ray / axis-aligned box intersection (slab method): the entry parameter along `d` from `o`.
fn ray_box(o: Vector3<f64>, d: Vector3<f64>, h: [f64; 3]) -> Option<f64> {
    let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
    for k in 0..3 {
        let a = (-h[k] - o[k]) / d[k];
        let b = (h[k] - o[k]) / d[k];
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    (t0 <= t1 && t0 > 0.0).then_some(t0)
}

#[test]
fn box_cloud_reprojects_onto_its_surface_and_matches_ray_casting() {
    let cam = d415_camera();
    let size = [0.08f32, 0.05, 0.03];
    let h = [0.04, 0.025, 0.015];
    let mesh = box_mesh(size);
    let camera_from_box = Isometry3::from_parts(
        Translation3::new(0.02, -0.01, 0.5),
        UnitQuaternion::from_euler_angles(0.6, -0.4, 0.9),
    );
    let out = render(
        &[obj(&mesh, camera_from_box, 1)],
        &cam,
        &Isometry3::identity(),
    );
    let box_from_camera = camera_from_box.inverse();
    let o = box_from_camera.translation.vector;
    let (mut n_hit, mut mismatch, mut worst_surface, mut worst_depth) = (0, 0, 0.0f64, 0.0f64);
    for y in 0..cam.height as usize {
        for x in 0..cam.width as usize {
            let r = ray(&cam, x, y);
            let expect = ray_box(o, box_from_camera.rotation * r, h);
            let got = out.depth_m.get(x, y) as f64;
            match (expect, got > 0.0) {
                (Some(t), true) => {
                    n_hit += 1;
                    worst_depth = worst_depth.max((t - got).abs());
                    let p = box_from_camera * Point3::from(r * got);
                    // Distance to the surface of a box for a point near it.
                    let d = (0..3)
                        .map(|k| p[k].abs() - h[k])
                        .fold(f64::NEG_INFINITY, f64::max);
                    worst_surface = worst_surface.max(d.abs());
                }
                (None, false) => {}
                _ => mismatch += 1,
            }
        }
    }
    assert!(n_hit > 3000, "{n_hit} pixels on the box");
    // Coverage can differ only for a pixel centre within rounding of a silhouette edge.
    assert!(mismatch <= 2, "{mismatch} pixels disagree with ray casting");
    assert!(worst_depth < 1e-5, "depth error {worst_depth}");
    assert!(worst_surface < 1e-5, "off-surface {worst_surface}");
}

#[test]
fn occluded_sphere_and_clean_noise_path_keep_depth() {
    // A sphere partly behind a box: the id image switches to the nearer one.
    let cam = d415_camera();
    let sphere = sphere_mesh(0.05, 32, 16);
    let b = box_mesh([0.04, 0.2, 0.02]);
    let out = render(
        &[
            obj(&sphere, Isometry3::translation(0.0, 0.0, 0.6), 1),
            obj(&b, Isometry3::translation(0.0, 0.0, 0.45), 2),
        ],
        &cam,
        &Isometry3::identity(),
    );
    let (cx, cy) = (cam.cx.round() as usize, cam.cy.round() as usize);
    assert_eq!(out.object_id.get(cx, cy), 2);
    assert!((out.depth_m.get(cx, cy) as f64 - 0.44).abs() < 1e-5);
    assert_eq!(out.object_id.get(cx + 50, cy), 1);
    let mut rng = Pcg64::seed_from_u64(1);
    let clean = apply_depth_noise(&out.depth_m, None, &NoiseParams::clean(), &mut rng);
    assert_eq!(clean, out.depth_m);
}

#[test]
fn noise_sigma_on_a_plane_at_0_6_m_matches_the_model() {
    let cam = d415_camera();
    let wall = box_mesh([3.0, 3.0, 0.01]);
    let out = render(
        &[obj(&wall, Isometry3::translation(0.0, 0.0, 0.605), 1)],
        &cam,
        &Isometry3::identity(),
    );
    let p = NoiseParams::d415();
    let mut rng = Pcg64::seed_from_u64(42);
    let noisy = apply_depth_noise(&out.depth_m, None, &p, &mut rng);
    let scale_mm = 0.1;
    let q = quantize_depth(&noisy, scale_mm);
    let (mut n, mut s, mut s2, mut dropped) = (0usize, 0.0f64, 0.0f64, 0usize);
    for (&d, &c) in q.data.iter().zip(&out.depth_m.data) {
        if d == 0 {
            dropped += 1;
            continue;
        }
        let e = d as f64 * scale_mm * 1e-3 - c as f64;
        n += 1;
        s += e;
        s2 += e * e;
    }
    let mean = s / n as f64;
    let sigma = (s2 / n as f64 - mean * mean).sqrt();
    let expect = p.sigma(0.6);
    eprintln!(
        "sigma {:.4} mm (model {:.4} mm), mean {:.4} mm, dropped {dropped}",
        sigma * 1e3,
        expect * 1e3,
        mean * 1e3
    );
    // 300k samples: the sample sigma has a relative standard error of 0.13 %; the 0.1 mm
    // quantisation adds 0.03 mm in quadrature. 10 % is the tolerance the brief asks for.
    assert!((sigma - expect).abs() < 0.1 * expect, "{sigma} vs {expect}");
    assert!(mean.abs() < 0.05e-3);
    // Random dropout is 0.2 %; the image border counts as a discontinuity for nothing (the
    // plane covers the whole view), so about 0.2 % of the pixels are invalid.
    let frac = dropped as f64 / q.data.len() as f64;
    assert!(frac > 0.001 && frac < 0.004, "{frac}");
}

#[test]
fn a_few_thousand_triangles_render_in_milliseconds() {
    let cam = d415_camera();
    let table = partloc_synth::primitives::table_mesh(1.2, 0.8, 0.03);
    let spheres: Vec<TriangleMesh> = (0..4).map(|_| sphere_mesh(0.04, 40, 20)).collect();
    let mut scene = vec![obj(&table, Isometry3::identity(), 1)];
    for (i, s) in spheres.iter().enumerate() {
        scene.push(obj(
            s,
            Isometry3::translation(0.1 * i as f64 - 0.15, 0.0, 0.04),
            i as u32 + 2,
        ));
    }
    let tris: usize = scene.iter().map(|o| o.mesh.triangles.len()).sum();
    let eye = Isometry3::look_at_rh(
        &Point3::new(0.0, -0.4, 0.45),
        &Point3::new(0.0, 0.0, 0.0),
        &Vector3::z(),
    );
    // look_at_rh looks down -z; turn it into the optical frame (z forward, y down).
    let flip = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    let camera_from_world = Isometry3::from_parts(Translation3::identity(), flip) * eye;
    let _ = render(&scene, &cam, &camera_from_world);
    // Best of 20: the shared CI machine is loaded; the minimum is the renderer's own cost.
    let mut best = f64::INFINITY;
    let mut covered = 0;
    for _ in 0..20 {
        let t = std::time::Instant::now();
        let out = render(&scene, &cam, &camera_from_world);
        best = best.min(t.elapsed().as_secs_f64() * 1e3);
        covered = out.object_id.data.iter().filter(|&&v| v > 1).count();
    }
    let ms = best;
    eprintln!(
        "render 640x480, {tris} triangles: {ms:.2} ms per frame (best of 20), {covered} sphere pixels"
    );
    assert!(covered > 5000);
    // Generous bound for a loaded 2-core CI machine; a free core does this in a few ms.
    assert!(ms < 100.0, "{ms} ms");
}

#[test]
fn depth_image_dimensions_follow_the_camera() {
    let cam = CameraModel::pinhole(33, 17, 30.0, 30.0, 16.0, 8.0);
    let m = box_mesh([0.1, 0.1, 0.1]);
    let out = render(
        &[obj(&m, Isometry3::translation(0.0, 0.0, 1.0), 1)],
        &cam,
        &Isometry3::identity(),
    );
    let empty: Image<f32> = Image::new(33, 17);
    assert_eq!(out.depth_m.width, 33);
    assert_eq!(out.depth_m.height, 17);
    assert_ne!(out.depth_m, empty);
}
