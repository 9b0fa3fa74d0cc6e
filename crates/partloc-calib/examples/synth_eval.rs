#![allow(clippy::unwrap_used, clippy::expect_used)]
//! Scores detection and calibration on a calib_synth.py folder:
//! `cargo run --release -p partloc-calib --example synth_eval -- DIR`
use partloc_calib::*;
use std::time::Instant;
fn main() {
    let dir = std::env::args()
        .nth(1)
        .unwrap_or("/work/shared/bench/calib_synth_v1".into());
    let gt: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(format!("{dir}/ground_truth.json")).unwrap())
            .unwrap();
    let b = &gt["board"];
    let board = BoardSpec::new(
        b["cols"].as_u64().unwrap() as usize,
        b["rows"].as_u64().unwrap() as usize,
        b["square_m"].as_f64().unwrap(),
    );
    let opts = DetectOptions {
        allow_partial: std::env::var_os("PARTIAL").is_some(),
        ..Default::default()
    };
    let (mut errs, mut times, mut views) = (vec![], vec![], vec![]);
    let mut bias = (0.0, 0.0, 0.0);
    let (mut found, mut visible, mut reversed, mut wrong) = (0, 0, 0, 0);
    for im in gt["images"].as_array().unwrap() {
        let f = im["file"].as_str().unwrap();
        let all_vis = im
            .get("all_visible")
            .and_then(|v| v.as_bool())
            .unwrap_or(true);
        visible += all_vis as usize;
        let img = partloc_io::image::read_gray(format!("{dir}/{f}")).unwrap();
        let t = Instant::now();
        let r = detect_board(&img, &board, &opts);
        times.push(t.elapsed().as_secs_f64() * 1e3);
        let tc: Vec<(f64, f64)> = im["corners_px"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| (p[0].as_f64().unwrap(), p[1].as_f64().unwrap()))
            .collect();
        match r {
            Ok(d) => {
                found += 1;
                let vis: Vec<bool> = im
                    .get("corner_visible")
                    .and_then(|v| v.as_array())
                    .map(|a| a.iter().map(|x| x.as_bool().unwrap_or(true)).collect())
                    .unwrap_or(vec![true; tc.len()]);
                let missed = d
                    .visible
                    .iter()
                    .zip(&vis)
                    .filter(|(a, b)| !**a && **b)
                    .count();
                let phantom = d
                    .visible
                    .iter()
                    .zip(&vis)
                    .filter(|(a, b)| **a && !**b)
                    .count();
                if missed + phantom > 0 {
                    println!(
                        "{f}: partial: {missed} visible corners missed, {phantom} occluded corners reported"
                    );
                }
                let e: Vec<f64> = d
                    .corners
                    .iter()
                    .zip(&tc)
                    .zip(d.visible.iter().zip(&vis))
                    .filter(|(_, (a, b))| **a && **b)
                    .map(|((a, b), _)| ((a.x - b.0).powi(2) + (a.y - b.1).powi(2)).sqrt())
                    .collect();
                let er: Vec<f64> = d
                    .corners
                    .iter()
                    .rev()
                    .zip(&tc)
                    .map(|(a, b)| ((a.x - b.0).powi(2) + (a.y - b.1).powi(2)).sqrt())
                    .collect();
                let mut s = e.clone();
                s.sort_by(f64::total_cmp);
                let mut sr = er.clone();
                sr.sort_by(f64::total_cmp);
                if sr[sr.len() / 2] < s[s.len() / 2] {
                    reversed += 1;
                    println!("{f}: REVERSED");
                } else if s[s.len() / 2] > 0.5 {
                    wrong += 1;
                    println!("{f}: WRONG median {}", s[s.len() / 2]);
                } else {
                    for (a, b) in d
                        .corners
                        .iter()
                        .zip(&tc)
                        .zip(&d.visible)
                        .filter(|(_, v)| **v)
                        .map(|(x, _)| x)
                    {
                        bias.0 += a.x - b.0;
                        bias.1 += a.y - b.1;
                        bias.2 += 1.0;
                    }
                    errs.extend(e);
                    views.push(View::from_detection(f, &board, &d));
                }
            }
            Err(e) => println!("{f}: {e} (all_visible {all_vis})"),
        }
    }
    errs.sort_by(f64::total_cmp);
    times.sort_by(f64::total_cmp);
    let n = errs.len().max(1);
    println!(
        "found {found}/{} (all visible {visible}), reversed {reversed}, wrong {wrong}; corner median {:.4} p95 {:.4}; time median {:.2} ms",
        times.len(),
        errs.get(n / 2).unwrap_or(&f64::NAN),
        errs.get(n * 95 / 100).unwrap_or(&f64::NAN),
        times[times.len() / 2]
    );
    println!(
        "mean corner offset (detected - true): {:+.4} {:+.4} px",
        bias.0 / bias.2,
        bias.1 / bias.2
    );
    let k = &gt["K"];
    let (fx, fy, cx, cy) = (
        k[0][0].as_f64().unwrap(),
        k[1][1].as_f64().unwrap(),
        k[0][2].as_f64().unwrap(),
        k[1][2].as_f64().unwrap(),
    );
    match calibrate(&views, 640, 480, &CalibrationOptions::opencv_plumb_bob()) {
        Ok(c) => println!(
            "calib k5: views {} rms {:.4} dfx {:+.4}% dfy {:+.4}% dcx {:+.3} dcy {:+.3}",
            c.report.views_used,
            c.report.rms_px,
            100.0 * (c.camera.fx - fx) / fx,
            100.0 * (c.camera.fy - fy) / fy,
            c.camera.cx - cx,
            c.camera.cy - cy
        ),
        Err(e) => println!("calib: {e}"),
    }
}
