#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Detection count and reasons for a folder:
//! `cargo run --release -p partloc-calib --example detect_folder -- DIR 8x9`
use partloc_calib::*;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let (c, r) = a[2].split_once('x').unwrap();
    let board = BoardSpec::new(c.parse().unwrap(), r.parse().unwrap(), 0.01);
    let mut files: Vec<_> = std::fs::read_dir(&a[1])
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "png" || e == "jpg"))
        .collect();
    files.sort();
    let mut found = 0;
    for f in &files {
        let img = partloc_io::image::read_gray(f).unwrap();
        let opts = DetectOptions {
            allow_partial: std::env::var_os("PARTIAL").is_some(),
            ..Default::default()
        };
        match detect_board(&img, &board, &opts) {
            Ok(_) => found += 1,
            Err(e) => println!("  {}: {e}", f.file_name().unwrap().to_string_lossy()),
        }
    }
    println!("{}: {found}/{}", a[1], files.len());
}
