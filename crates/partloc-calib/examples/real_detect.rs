#![allow(clippy::unwrap_used, clippy::expect_used)]
use partloc_calib::*;
use std::time::Instant;
#[path = "common/pgm.rs"]
mod pgm;
fn main() {
    let sets = [
        ("astra_rgb_8x9_ros_a", 8, 9),
        ("d435_rgb_8x9_ros_a", 8, 9),
        ("d435_rgb_6x9_ros", 6, 9),
        ("astra_rgb_8x9_opencv", 8, 9),
        ("d435_rgb_8x9_opencv", 8, 9),
    ];
    let only = std::env::args().nth(1);
    for (name, c, r) in sets {
        if only.as_deref().is_some_and(|o| o != name) {
            continue;
        }
        let dir = format!("/tmp/pgm/data__calib__{name}__images");
        let mut files: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        files.sort();
        let board = BoardSpec::new(c, r, 0.01);
        let mut ok = 0;
        let mut times = vec![];
        for f in &files {
            let img = pgm::read_pgm(f.to_str().unwrap());
            let t = Instant::now();
            let res = detect_board(&img, &board, &DetectOptions::default());
            times.push(t.elapsed().as_secs_f64() * 1e3);
            match res {
                Ok(_) => ok += 1,
                Err(e) => println!("  {}: {e}", f.file_name().unwrap().to_string_lossy()),
            }
        }
        times.sort_by(f64::total_cmp);
        println!(
            "{name}: {ok}/{} median {:.2} ms max {:.2}",
            files.len(),
            times[times.len() / 2],
            times[times.len() - 1]
        );
    }
}
