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
        ("synth", 8, 9),
    ];
    let only = std::env::args().nth(1);
    for (name, c, r) in sets {
        if only.as_deref().is_some_and(|o| o != name) {
            continue;
        }
        let dir = if name == "synth" {
            "/tmp/pgm/bench__calib_synth_v1".to_string()
        } else {
            format!("/tmp/pgm/data__calib__{name}__images")
        };
        let mut files: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        files.sort();
        let board = BoardSpec::new(c, r, if name == "synth" { 0.025 } else { 0.01 });
        let imgs: Vec<_> = files
            .iter()
            .map(|f| pgm::read_pgm(f.to_str().unwrap()))
            .collect();
        let named: Vec<(String, &partloc_core::image::GrayImage)> = files
            .iter()
            .zip(&imgs)
            .map(|(f, i)| (f.file_name().unwrap().to_string_lossy().to_string(), i))
            .collect();
        let t = Instant::now();
        let dets = detect_all(
            &named.iter().map(|x| x.1).collect::<Vec<_>>(),
            &board,
            &DetectOptions::default(),
        );
        let tdet = t.elapsed();
        let views: Vec<View> = named
            .iter()
            .zip(&dets)
            .filter_map(|((n, _), d)| {
                d.as_ref()
                    .ok()
                    .map(|d| View::from_detection(n.clone(), &board, d))
            })
            .collect();
        let noout = |o: CalibrationOptions| CalibrationOptions {
            reject_outliers: false,
            ..o
        };
        for (label, o) in [
            ("k4", CalibrationOptions::ros_plumb_bob()),
            ("k4-all", noout(CalibrationOptions::ros_plumb_bob())),
            ("k5", CalibrationOptions::opencv_plumb_bob()),
            ("k5-all", noout(CalibrationOptions::opencv_plumb_bob())),
            ("rat", CalibrationOptions::rational_polynomial()),
        ] {
            let t = Instant::now();
            let cal = calibrate(&views, 640, 480, &o);
            let tc = t.elapsed();
            match cal {
                Ok(cal) => {
                    let rep = &cal.report;
                    let p = &rep.parameters;
                    println!(
                        "{name} {label}: views {}/{} rms {:.4} fx {:.3}±{:.3} fy {:.3} cx {:.3}±{:.3} cy {:.3}  dist {:?} iters {} conv {} fold {:?} time {:.1} ms (det {:.0} ms)",
                        rep.views_used,
                        files.len(),
                        rep.rms_px,
                        p[0].value,
                        p[0].std.unwrap_or(0.0),
                        p[1].value,
                        p[2].value,
                        p[2].std.unwrap_or(0.0),
                        p[3].value,
                        cal.camera
                            .distortion
                            .iter()
                            .map(|v| format!("{v:.4}"))
                            .collect::<Vec<_>>(),
                        rep.iterations,
                        rep.converged,
                        rep.fold_radius,
                        tc.as_secs_f64() * 1e3,
                        tdet.as_secs_f64() * 1e3
                    );
                    for v in &rep.views {
                        if !v.used || v.corners_dropped > 0 || v.max_error_px.unwrap_or(0.0) > 1.0 {
                            println!(
                                "   {}: {:?} dropped {} rms {:?} max {:?}",
                                v.name, v.rejection, v.corners_dropped, v.rms_px, v.max_error_px
                            );
                        }
                    }
                }
                Err(e) => println!("{name} {label}: {e}"),
            }
        }
    }
}
