#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Our sensor model against the Python reference's noisy set `parts_single_v1` (part on the
//! table, no distractors, D415 defaults): we render the same clean scene from the ground
//! truth and compare the reference's noisy depth with it.

use partloc_core::Isometry3;
use partloc_core::image::Image;
use partloc_io::bop::BopDataset;
use partloc_synth::noise::{NoiseParams, apply_depth_noise};
use partloc_synth::primitives::table_mesh;
use partloc_synth::render::{RenderObject, render, stereo_shadow};
use partloc_testdata::bench_dir;
use rand::SeedableRng;
use rand_pcg::Pcg64;

/// Pixels whose 5 x 5 neighbourhood is valid and free of depth jumps in `d`.
fn interior(d: &Image<f32>) -> Vec<bool> {
    let (w, h) = (d.width, d.height);
    let mut out = vec![false; w * h];
    for y in 2..h - 2 {
        for x in 2..w - 2 {
            let z = d.get(x, y) as f64;
            if z <= 0.0 {
                continue;
            }
            let thr = 0.008 + 0.015 * z;
            let mut ok = true;
            for yy in y - 2..=y + 2 {
                for xx in x - 2..=x + 2 {
                    let n = d.get(xx, yy) as f64;
                    if n <= 0.0 || (n - z).abs() > 2.0 * thr {
                        ok = false;
                    }
                }
            }
            out[y * w + x] = ok;
        }
    }
    out
}

#[test]
fn reference_noise_matches_our_sensor_model() {
    let Some(bench) = bench_dir() else { return };
    let ds = BopDataset::open(bench.join("parts_single_v1"), "test").unwrap();
    let p = NoiseParams::d415();
    let table = table_mesh(1.2, 0.8, 0.03);
    let (mut r_all, mut n_shadow, mut n_shadow_invalid) = (Vec::new(), 0usize, 0usize);
    let (mut n_int, mut n_int_invalid) = (0usize, 0usize);
    let (mut theirs_invalid, mut ours_invalid, mut n_px) = (0usize, 0usize, 0usize);
    for scene in &ds.scenes {
        let obj_id = scene.images[0].gt[0].obj_id;
        let mesh = ds.read_model_m(obj_id).unwrap();
        for im in scene.images.iter().take(4) {
            let camera_from_world = im.camera_from_world.unwrap();
            let world_from_model = camera_from_world.inverse() * im.gt[0].camera_from_model;
            let objects = [
                RenderObject::auto(&table, Isometry3::identity(), 1),
                RenderObject::auto(&mesh, world_from_model, 2),
            ];
            let clean = render(&objects, &im.camera, &camera_from_world);
            let shadow = stereo_shadow(
                &objects,
                &im.camera,
                &camera_from_world,
                &clean.depth_m,
                p.baseline_m,
                p.z_min_m,
            );
            let mut shadowed = clean.depth_m.clone();
            for (d, &s) in shadowed.data.iter_mut().zip(&shadow.data) {
                if s {
                    *d = 0.0;
                }
            }
            let inner = interior(&shadowed);
            let theirs = im.read_depth().unwrap();
            let scale = im.depth_scale_mm * 1e-3;
            for i in 0..theirs.data.len() {
                let c = clean.depth_m.data[i] as f64;
                if c <= 0.0 {
                    continue;
                }
                let t = theirs.data[i] as f64 * scale;
                if shadow.data[i] {
                    n_shadow += 1;
                    n_shadow_invalid += (t == 0.0) as usize;
                }
                if inner[i] {
                    n_int += 1;
                    if t == 0.0 {
                        n_int_invalid += 1;
                    } else {
                        r_all.push((t - c) / p.sigma(c));
                    }
                }
            }
            // Our model on the same clean depth: the invalid fraction should be alike.
            let mut rng = Pcg64::seed_from_u64(im.im_id as u64);
            let ours = apply_depth_noise(&clean.depth_m, Some(&shadow), &p, &mut rng);
            n_px += theirs.data.len();
            theirs_invalid += theirs.data.iter().filter(|&&v| v == 0).count();
            ours_invalid += ours.data.iter().filter(|&&v| v == 0.0).count();
        }
    }
    let n = r_all.len() as f64;
    let mean = r_all.iter().sum::<f64>() / n;
    let std = (r_all.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n).sqrt();
    let shadow_hit = n_shadow_invalid as f64 / n_shadow as f64;
    let int_invalid = n_int_invalid as f64 / n_int as f64;
    let (ti, oi) = (
        theirs_invalid as f64 / n_px as f64,
        ours_invalid as f64 / n_px as f64,
    );
    eprintln!(
        "interior residual / sigma(z): mean {mean:.3}, std {std:.3} over {n} px; \
         our shadow pixels invalid in theirs {:.1} % of {n_shadow}; interior invalid {:.2} %; \
         invalid fraction theirs {:.2} %, ours {:.2} %",
        shadow_hit * 100.0,
        int_invalid * 100.0,
        ti * 100.0,
        oi * 100.0
    );
    // Residuals of the reference, normalised by our sigma(z), are standard normal: same sigma
    // model (within 10 %), no bias (0.1 mm quantisation is 0.1 sigma at most).
    assert!((std - 1.0).abs() < 0.1, "std {std}");
    assert!(mean.abs() < 0.1, "mean {mean}");
    // Our stereo shadow falls where the reference's invalid pixels are (baseline along +x).
    assert!(shadow_hit > 0.9, "{shadow_hit}");
    // Away from edges and shadows only random dropout (0.2 %) invalidates pixels.
    assert!(int_invalid < 0.01, "{int_invalid}");
    // Overall invalid fractions (shadow + edge dropout + random dropout + background) agree.
    assert!((ti - oi).abs() < 0.25 * ti.max(oi), "theirs {ti} ours {oi}");
}
