#![allow(clippy::unwrap_used, clippy::expect_used)]
use partloc_calib::*;
use std::time::Instant;
#[path = "common/pgm.rs"]
mod pgm;
fn main() {
    let dir = std::env::args()
        .nth(1)
        .unwrap_or("/work/shared/bench/calib_synth_v1".into());
    let frac: f64 = std::env::args()
        .nth(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(0.7);
    let gt: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(format!("{dir}/ground_truth.json")).unwrap())
            .unwrap();
    let board = BoardSpec::new(8, 9, 0.025);
    let opts = DetectOptions {
        window_fraction: frac,
        ..Default::default()
    };
    let mut errs = vec![];
    let mut times = vec![];
    for im in gt["images"].as_array().unwrap() {
        let f = im["file"].as_str().unwrap();
        let img = pgm::read_pgm(&format!(
            "/tmp/pgm/bench__calib_synth_v1/{}",
            f.replace(".png", ".pgm")
        ));
        let t = Instant::now();
        let r = detect_board(&img, &board, &opts);
        times.push(t.elapsed().as_secs_f64() * 1e3);
        match r {
            Ok(d) => {
                let tc: Vec<(f64, f64)> = im["corners_px"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|p| (p[0].as_f64().unwrap(), p[1].as_f64().unwrap()))
                    .collect();
                let mut e: Vec<f64> = d
                    .corners
                    .iter()
                    .zip(&tc)
                    .map(|(a, b)| ((a.x - b.0).powi(2) + (a.y - b.1).powi(2)).sqrt())
                    .collect();
                e.sort_by(f64::total_cmp);
                println!(
                    "{f}: ok median {:.4} max {:.4}  win {:.1}",
                    e[e.len() / 2],
                    e[e.len() - 1],
                    d.window_radius[0]
                );
                errs.extend(e);
            }
            Err(e) => println!("{f}: {e}"),
        }
    }
    errs.sort_by(f64::total_cmp);
    times.sort_by(f64::total_cmp);
    println!(
        "corners {} median {:.4} p95 {:.4} ; time median {:.2} ms",
        errs.len(),
        errs[errs.len() / 2],
        errs[errs.len() * 95 / 100],
        times[times.len() / 2]
    );
}
