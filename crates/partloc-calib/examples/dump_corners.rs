#![allow(clippy::unwrap_used, clippy::expect_used)]
// Writes the detected corners of an image folder as JSON in calib_opencv.py's corners layout.
use partloc_calib::*;
#[path = "common/pgm.rs"]
mod pgm;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let (dir, c, r, out) = (&a[1], a[2].parse().unwrap(), a[3].parse().unwrap(), &a[4]);
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    let board = BoardSpec::new(c, r, 0.01);
    let mut imgs = vec![];
    for f in &files {
        let img = pgm::read_pgm(f.to_str().unwrap());
        let d = detect_board(&img, &board, &DetectOptions::default());
        let name = f.file_stem().unwrap().to_string_lossy().to_string();
        imgs.push(serde_json::json!({"file": name, "found": d.is_ok(),
            "corners": d.ok().map(|d| d.corners.iter().map(|p| vec![p.x, p.y]).collect::<Vec<_>>())}));
    }
    std::fs::write(
        out,
        serde_json::to_string(&serde_json::json!({"images": imgs})).unwrap(),
    )
    .unwrap();
}
