#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Writes a detection picture of one image and the coverage picture of its folder:
//! `cargo run --release -p partloc-calib --example pictures -- DIR COLSxROWS OUT_PREFIX`
use partloc_calib::*;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let dir = std::path::Path::new(&a[1]);
    let (c, r) = a[2].split_once('x').unwrap();
    let board = BoardSpec::new(c.parse().unwrap(), r.parse().unwrap(), 0.01);
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "png" || e == "jpg"))
        .collect();
    files.sort();
    let imgs: Vec<_> = files
        .iter()
        .map(|f| partloc_io::image::read_gray(f).unwrap())
        .collect();
    let dopts = DetectOptions {
        allow_partial: std::env::var_os("PARTIAL").is_some(),
        ..Default::default()
    };
    let dets = detect_all(&imgs.iter().collect::<Vec<_>>(), &board, &dopts);
    let first = dets.iter().position(|d| d.is_ok()).unwrap();
    let d = dets[first].as_ref().unwrap();
    partloc_io::image::write_png_rgb(
        format!("{}_detection.png", a[3]),
        &draw_board_detection(&imgs[first], d),
    )
    .unwrap();
    let views: Vec<View> = files
        .iter()
        .zip(&dets)
        .filter_map(|(f, d)| {
            d.as_ref()
                .ok()
                .map(|d| View::from_detection(f.display().to_string(), &board, d))
        })
        .collect();
    if views.len() < 3 {
        return;
    }
    let cal = calibrate(
        &views,
        imgs[0].width as u32,
        imgs[0].height as u32,
        &CalibrationOptions::default(),
    )
    .unwrap();
    partloc_io::image::write_png_rgb(
        format!("{}_coverage.png", a[3]),
        &calibration_coverage(&cal, 50.0),
    )
    .unwrap();
    println!(
        "{}",
        serde_json::to_string_pretty(&cal.report)
            .unwrap()
            .lines()
            .take(40)
            .collect::<Vec<_>>()
            .join("\n")
    );
}
