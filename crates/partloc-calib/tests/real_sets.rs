#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The five real calibration sets of shared/data/calib, compared with their reference results
//! and with OpenCV on the same images.
//!
//! OpenCV numbers were measured with `shared/peers/calib_opencv.py` (OpenCV 5.1.0,
//! `--methods classic,classic_ros`; `classic_ros` is findChessboardCorners + cornerSubPix with
//! the ROS window, the better of the two), e.g.
//! `python calib_opencv.py --images DIR --board 8x9 --square 0.01 --methods classic,classic_ros
//! --out OUT --reference ref=DIR/../ost.yaml`.

mod common;

use partloc_calib::{BoardSpec, CalibrationOptions, DetectOptions, View, calibrate, detect_all};

struct Set {
    name: &'static str,
    cols: usize,
    rows: usize,
    square: f64,
    reference: &'static str,
    /// k3 free (OpenCV default) or fixed at 0 (ROS default), as the reference was made.
    k3_free: bool,
    /// Images where OpenCV's findChessboardCorners finds the board.
    opencv_found: usize,
    /// OpenCV (classic_ros) RMS on the same images and model, px.
    opencv_rms: f64,
    /// OpenCV (classic_ros) cx, cy on the same images and model.
    opencv_c: (f64, f64),
    /// Allowed |cx|, |cy| difference to the reference (px): 2 px, except where OpenCV on the
    /// same images is itself further away (see the comments).
    ref_c_tol: (f64, f64),
}

const SETS: [Set; 5] = [
    // The ROS reference was computed from a subset chosen by cameracalibrator.py; OpenCV on
    // all 41 images is 2.39 px off in cx, partloc 2.14 px.
    Set {
        name: "astra_rgb_8x9_ros_a",
        cols: 8,
        rows: 9,
        square: 0.01,
        reference: "ost.yaml",
        k3_free: false,
        opencv_found: 41,
        opencv_rms: 0.2147,
        opencv_c: (306.180, 240.203),
        ref_c_tol: (2.5, 2.0),
    },
    Set {
        name: "d435_rgb_8x9_ros_a",
        cols: 8,
        rows: 9,
        square: 0.01,
        reference: "ost.yaml",
        k3_free: false,
        opencv_found: 46,
        opencv_rms: 0.2642,
        opencv_c: (320.260, 236.092),
        ref_c_tol: (2.0, 2.0),
    },
    Set {
        name: "d435_rgb_6x9_ros",
        cols: 6,
        rows: 9,
        square: 0.025,
        reference: "ost.yaml",
        k3_free: false,
        opencv_found: 49,
        opencv_rms: 0.1688,
        opencv_c: (324.479, 245.990),
        ref_c_tol: (2.0, 2.0),
    },
    // The reference came from the thesis script's fixed 11x11 subpixel window (RMS 0.576 px,
    // the window jumps on these 10 mm squares); OpenCV with the ROS window on the same images
    // is 4.14 px off in cy, partloc 4.0 px.
    Set {
        name: "astra_rgb_8x9_opencv",
        cols: 8,
        rows: 9,
        square: 0.01,
        reference: "reference_opencv.yaml",
        k3_free: true,
        opencv_found: 20,
        opencv_rms: 0.0908,
        opencv_c: (311.801, 239.564),
        ref_c_tol: (2.0, 4.5),
    },
    Set {
        name: "d435_rgb_8x9_opencv",
        cols: 8,
        rows: 9,
        square: 0.01,
        reference: "reference_opencv.yaml",
        k3_free: true,
        opencv_found: 20,
        opencv_rms: 0.0988,
        opencv_c: (318.219, 241.561),
        ref_c_tol: (2.0, 2.0),
    },
];

#[test]
fn every_real_set_matches_reference_and_beats_opencv() {
    let Some(data) = common::data_dir() else {
        return;
    };
    let mut failures = Vec::new();
    for s in &SETS {
        let dir = data.join("calib").join(s.name);
        let images = common::load_images(&dir.join("images"));
        let board = BoardSpec::new(s.cols, s.rows, s.square);
        let refs: Vec<&partloc_core::image::GrayImage> = images.iter().map(|(_, i)| i).collect();
        let dets = detect_all(&refs, &board, &DetectOptions::default());
        let found = dets.iter().filter(|d| d.is_ok()).count();
        for ((n, _), d) in images.iter().zip(&dets) {
            if let Err(e) = d {
                eprintln!("{}: {n}: {e}", s.name);
            }
        }
        let views: Vec<View> = images
            .iter()
            .zip(&dets)
            .filter_map(|((n, _), d)| d.as_ref().ok().map(|d| View::from_detection(n, &board, d)))
            .collect();
        let opts = if s.k3_free {
            CalibrationOptions::opencv_plumb_bob()
        } else {
            CalibrationOptions::ros_plumb_bob()
        };
        let cal = calibrate(&views, 640, 480, &opts).unwrap();
        let c = &cal.camera;
        let r = partloc_io::camera_info::read_camera(dir.join(s.reference)).unwrap();
        let line = format!(
            "{}: found {found}/{} (OpenCV {}), RMS {:.4} (OpenCV {:.4}), dfx {:+.3}% dfy {:+.3}% \
             dcx {:+.2} dcy {:+.2} px vs reference; vs OpenCV dcx {:+.2} dcy {:+.2}",
            s.name,
            images.len(),
            s.opencv_found,
            cal.report.rms_px,
            s.opencv_rms,
            100.0 * (c.fx - r.fx) / r.fx,
            100.0 * (c.fy - r.fy) / r.fy,
            c.cx - r.cx,
            c.cy - r.cy,
            c.cx - s.opencv_c.0,
            c.cy - s.opencv_c.1
        );
        eprintln!("{line}");
        // Corner numbering is never mirrored: the board's z axis points away from the camera
        // in every view (a mirrored numbering would put it towards the camera).
        let facing =
            cal.camera_from_board.iter().flatten().all(|p| {
                (p.rotation * nalgebra::Vector3::z()).z > 0.0 && p.translation.vector.z > 0.0
            });
        // k1 k2 p1 p2 k3 on the D435 OpenCV set folds inside the image (as the reference does,
        // data/README.md): the report must say so.
        let fold_ok = s.name != "d435_rgb_8x9_opencv" || cal.report.fold_warning.is_some();
        let ok = facing
            && fold_ok
            && found >= s.opencv_found
            && cal.report.rms_px <= s.opencv_rms
            && ((c.fx - r.fx) / r.fx).abs() < 0.005
            && ((c.fy - r.fy) / r.fy).abs() < 0.005
            && (c.cx - r.cx).abs() < s.ref_c_tol.0
            && (c.cy - r.cy).abs() < s.ref_c_tol.1
            && (c.cx - s.opencv_c.0).abs() < 1.5
            && (c.cy - s.opencv_c.1).abs() < 1.5
            && cal.report.views_used == found;
        if !ok {
            failures.push(line);
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
