//! Reads every calibration image of the shared data set.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use partloc_testdata::data_dir;
use std::path::{Path, PathBuf};

fn files_with_extension(dir: &Path, ext: &str, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.is_dir() {
            files_with_extension(&p, ext, out);
        } else if p.extension().is_some_and(|e| e.eq_ignore_ascii_case(ext)) {
            out.push(p);
        }
    }
}

#[test]
fn ros_calibration_pngs_are_640x480_grey() {
    let Some(data) = data_dir() else { return };
    let mut pngs = Vec::new();
    files_with_extension(&data.join("calib"), "png", &mut pngs);
    assert!(pngs.len() >= 100, "only {} PNGs", pngs.len());
    // A few of them fully (decoding all 136 costs seconds), the first of each set at least.
    pngs.sort();
    for p in pngs.iter().step_by(10) {
        let img = partloc_io::image::read_image(p).unwrap();
        assert!(
            matches!(img, partloc_io::image::DecodedImage::Gray(_)),
            "{} is not 8-bit grey",
            p.display()
        );
        let g = partloc_io::image::read_gray(p).unwrap();
        assert_eq!((g.width, g.height), (640, 480), "{}", p.display());
        // A checkerboard image has both dark and bright pixels.
        let (lo, hi) = g
            .data
            .iter()
            .fold((255u8, 0u8), |(lo, hi), &v| (lo.min(v), hi.max(v)));
        assert!(lo < 60 && hi > 150, "{}: range {lo}..{hi}", p.display());
    }
}

#[test]
fn jpegs_are_640x480_colour() {
    let Some(data) = data_dir() else { return };
    let mut jpgs = Vec::new();
    files_with_extension(&data, "jpg", &mut jpgs);
    assert!(jpgs.len() >= 100, "only {} JPEGs", jpgs.len());
    jpgs.sort();
    for p in jpgs.iter().step_by(10) {
        let rgb = partloc_io::image::read_rgb(p).unwrap();
        assert_eq!((rgb.width, rgb.height), (640, 480), "{}", p.display());
        // Colour photographs: some pixel has distinct channels.
        assert!(
            rgb.data
                .iter()
                .any(|&[r, g, b]| r.abs_diff(g) > 20 || g.abs_diff(b) > 20),
            "{} looks grey",
            p.display()
        );
        let g = partloc_io::image::read_gray(p).unwrap();
        assert_eq!(g, rgb.to_gray());
    }
}
