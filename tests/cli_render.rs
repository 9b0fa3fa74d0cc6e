//! `locate --render-png` and `eval --histogram-png` end to end: the pictures exist, have the
//! scene's size, and the overlay sits where the found pose projects.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::partloc;
use partloc_core::image::RgbImage;
use partloc_testdata::data_dir;
use std::path::PathBuf;
use std::process::Command;

/// Outline colours of `OverlayStyle::found()` / `OverlayStyle::rejected()`.
const FOUND_OUTLINE: [u8; 3] = [80, 255, 80];
const REJECTED_OUTLINE: [u8; 3] = [255, 40, 40];
const REJECTED_BORDER: [u8; 3] = [230, 0, 0];

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("partloc-render-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run_ok(cmd: &mut Command) -> std::process::Output {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Pixels of exactly `colour`: count, centroid and bounds `[x0, y0, x1, y1]`.
fn pixels_of(img: &RgbImage, colour: [u8; 3]) -> (usize, [f64; 2], [usize; 4]) {
    let (mut n, mut sx, mut sy) = (0usize, 0.0, 0.0);
    let mut b = [usize::MAX, usize::MAX, 0, 0];
    for y in 0..img.height {
        for x in 0..img.width {
            if img.get(x, y) == colour {
                n += 1;
                sx += x as f64;
                sy += y as f64;
                b = [b[0].min(x), b[1].min(y), b[2].max(x), b[3].max(y)];
            }
        }
    }
    (n, [sx / n.max(1) as f64, sy / n.max(1) as f64], b)
}

#[test]
fn d415_scene_is_drawn_in_a_virtual_view_centred_on_the_found_part() {
    let Some(data) = data_dir() else { return };
    let dir = temp_dir("d415");
    let png = dir.join("x2.png");
    let out = run_ok(
        partloc()
            .args(["locate", "--model"])
            .arg(data.join("clouds/d415_templates/template1.ply"))
            .arg("--scene")
            .arg(data.join("clouds/d415_x_sweep/scene_2_base_link.pcd"))
            .arg("--render-png")
            .arg(&png),
    );
    assert!(String::from_utf8_lossy(&out.stdout).starts_with("found"));
    let img = partloc_io::image::read_rgb(&png).unwrap();
    // The D415 clouds are unorganized: a 640 x 480 virtual view from the sensor position.
    assert_eq!((img.width, img.height), (640, 480));
    let (n, c, b) = pixels_of(&img, FOUND_OUTLINE);
    eprintln!("d415: {n} outline pixels, centroid {c:?}, bounds {b:?}");
    // The view looks at the centre of the template's box, which its stray points pull a few
    // centimetres off the relay; the relay itself (92 mm at ~0.5 m, f 600 px) is ~110 px.
    assert!(n > 150, "{n} outline pixels");
    assert!(
        (c[0] - 319.5).abs() < 40.0 && (c[1] - 239.5).abs() < 40.0,
        "outline centroid {c:?}"
    );
    assert!(
        b[2] - b[0] < 200 && b[3] - b[1] < 200,
        "outline bounds {b:?}"
    );
    assert_ne!(img.get(0, 0), REJECTED_BORDER);
    // Table pixels around the part carry the depth colour map, not black.
    assert_ne!(img.get(320, 400), [0, 0, 0]);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn astra_raster_camera_puts_the_overlay_on_the_projected_pose() {
    let Some(data) = data_dir() else { return };
    let dir = temp_dir("astra");
    let png = dir.join("astra.png");
    let scene = data.join("clouds/astra_scene/scene_1_base_link.pcd");
    let model = data.join("clouds/models/astra_partial_view_template.ply");
    let out = run_ok(
        partloc()
            .args(["locate", "--json", "--no-timings", "--model"])
            .arg(&model)
            .arg("--scene")
            .arg(&scene)
            .arg("--render-png")
            .arg(&png),
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["found"], true);
    let m = &v["pose"]["matrix"];
    let mut rows = [0.0f64; 16];
    for r in 0..4 {
        for c in 0..4 {
            rows[4 * r + c] = m[r][c].as_f64().unwrap();
        }
    }
    let scene_from_model = partloc_core::transform::isometry_from_row_major(&rows).unwrap();
    // The camera the picture used, fitted here the same way from the 640 x 480 raster.
    let mut cloud = partloc_io::read_cloud(&scene).unwrap();
    partloc_io::pcd::reshape_organized(&mut cloud, 640, 480).unwrap();
    let fit = partloc_synth::projection::camera_of_organized_cloud(&cloud, None).unwrap();
    assert!(fit.median_error_px < 0.01, "{}", fit.median_error_px);
    let model_cloud = partloc_io::read_cloud(&model).unwrap();
    let centre = model_cloud.centroid().unwrap();
    let pc = fit.camera_from_scene * scene_from_model * centre;
    let (u, v) = (
        fit.camera.fx * pc.x / pc.z + fit.camera.cx,
        fit.camera.fy * pc.y / pc.z + fit.camera.cy,
    );
    let img = partloc_io::image::read_rgb(&png).unwrap();
    assert_eq!((img.width, img.height), (640, 480));
    let (n, c, b) = pixels_of(&img, FOUND_OUTLINE);
    eprintln!(
        "astra: {n} outline pixels, centroid {c:?}, bounds {b:?}, model centre ({u:.1}, {v:.1})"
    );
    assert!(n > 50, "{n} outline pixels");
    // The relay (89 x 58 mm seen at ~0.6 m) is ~50 x 40 px here: the outline surrounds the
    // projected centroid of the model points.
    assert!(
        (c[0] - u).abs() < 6.0 && (c[1] - v).abs() < 6.0,
        "outline centroid {c:?}, projected model centre ({u:.1}, {v:.1})"
    );
    assert!(
        (b[0] as f64) < u && u < b[2] as f64 && (b[1] as f64) < v && v < b[3] as f64,
        "{b:?}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn rejected_best_candidate_is_red_and_framed() {
    let Some(data) = data_dir() else { return };
    let dir = temp_dir("rejected");
    let png = dir.join("rejected.png");
    // The pose is right (fitness ~0.96) but a fitness of 0.999 is demanded: not found.
    let config = dir.join("strict.toml");
    std::fs::write(&config, "[decision]\nmin_fitness = 0.999\n").unwrap();
    let out = run_ok(
        partloc()
            .args(["locate", "--model"])
            .arg(data.join("clouds/d415_templates/template1.ply"))
            .arg("--scene")
            .arg(data.join("clouds/d415_x_sweep/scene_2_base_link.pcd"))
            .arg("--config")
            .arg(&config)
            .arg("--render-png")
            .arg(&png),
    );
    assert!(String::from_utf8_lossy(&out.stdout).starts_with("not found"));
    let img = partloc_io::image::read_rgb(&png).unwrap();
    assert_eq!(img.get(0, 0), REJECTED_BORDER);
    assert_eq!(img.get(639, 479), REJECTED_BORDER);
    let (n, c, _) = pixels_of(&img, REJECTED_OUTLINE);
    assert!(n > 150, "{n}");
    assert!(
        (c[0] - 319.5).abs() < 40.0 && (c[1] - 239.5).abs() < 40.0,
        "{c:?}"
    );
    assert_eq!(pixels_of(&img, FOUND_OUTLINE).0, 0);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bop_pictures_per_image_and_error_histograms() {
    let Some(data) = data_dir() else { return };
    let dir = temp_dir("bop");
    let bop = dir.join("bop");
    run_ok(
        partloc()
            .args(["synth", "--images", "2", "--seed", "3", "--model"])
            .arg(data.join("clouds/models/relay_cad_mesh_m.ply"))
            .arg("--out")
            .arg(&bop),
    );
    let csv = dir.join("results.csv");
    let pngs = dir.join("pictures");
    run_ok(
        partloc()
            .args(["locate", "--bop"])
            .arg(&bop)
            .arg("--out")
            .arg(&csv)
            .arg("--render-png")
            .arg(&pngs),
    );
    for im in 0..2 {
        let p = pngs.join(format!("000000_{im:06}.png"));
        let img = partloc_io::image::read_rgb(&p).unwrap();
        let rgb =
            partloc_io::image::read_rgb(bop.join(format!("test/000000/rgb/{im:06}.png"))).unwrap();
        assert_eq!((img.width, img.height), (rgb.width, rgb.height));
        // Something was drawn: found (green) or the best rejected candidate (red frame).
        let found = pixels_of(&img, FOUND_OUTLINE).0;
        let rejected = pixels_of(&img, REJECTED_OUTLINE).0;
        assert!(found + rejected > 50, "image {im}: {found} / {rejected}");
        assert_eq!(img.get(0, 0) == REJECTED_BORDER, rejected > 0);
    }
    let hist = dir.join("hist.png");
    run_ok(
        partloc()
            .args(["eval", "--bop"])
            .arg(&bop)
            .arg("--results")
            .arg(&csv)
            .arg("--histogram-png")
            .arg(&hist),
    );
    let img = partloc_io::image::read_rgb(&hist).unwrap();
    // One object: one row of two panels.
    assert_eq!((img.width, img.height), (840, 194));
    std::fs::remove_dir_all(&dir).ok();
}
