//! Shared helpers of the integration tests.
#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use partloc_core::image::GrayImage;
use std::path::{Path, PathBuf};

fn shared(var: &str, default: &str) -> Option<PathBuf> {
    let p = std::env::var_os(var)
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join(default));
    if p.is_dir() {
        return Some(p);
    }
    if std::env::var_os("CI").is_some() {
        panic!("{var} folder {} missing", p.display());
    }
    eprintln!("skipping: {var} folder not found at {}", p.display());
    None
}

/// The shared real data (`PARTLOC_DATA`, default `../shared/data`).
pub fn data_dir() -> Option<PathBuf> {
    shared("PARTLOC_DATA", "../../../shared/data")
}

/// The shared benchmark sets (`PARTLOC_BENCH`, default `../shared/bench`).
pub fn bench_dir() -> Option<PathBuf> {
    shared("PARTLOC_BENCH", "../../../shared/bench")
}

/// Images of a folder (PNG / JPEG), sorted by name, with their file names.
pub fn load_images(dir: &Path) -> Vec<(String, GrayImage)> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.extension()
                .is_some_and(|e| e == "png" || e == "jpg" || e == "jpeg")
        })
        .collect();
    files.sort();
    files
        .iter()
        .map(|f| {
            (
                f.file_name().unwrap().to_string_lossy().to_string(),
                partloc_io::image::read_gray(f).unwrap(),
            )
        })
        .collect()
}
