//! Intrinsic calibration from board views: Zhang initialisation, bundle refinement, outlier
//! handling, uncertainties and the report.

use crate::board::BoardSpec;
use crate::bundle::{self, State, ViewObs};
use crate::detect::{BoardDetection, DetectOptions, Rejection, detect_board};
use crate::zhang;
use nalgebra::{Isometry3, Matrix3, Point2, Point3, Translation3};
use partloc_core::camera::{CameraModel, DistortionModel};
use partloc_core::image::GrayImage;
use rayon::prelude::*;
use serde::Serialize;

/// The corners seen in one image.
#[derive(Debug, Clone)]
pub struct View {
    /// Name for the report (usually the file name).
    pub name: String,
    /// Board coordinates of the observed corners (metres, z = 0).
    pub object_points: Vec<Point3<f64>>,
    /// Their measured pixels (pixel centres at integers).
    pub image_points: Vec<Point2<f64>>,
}

impl View {
    /// A view of the measured corners of `board` in a detection (all of them unless the
    /// detection is partial, see [`BoardDetection::visible`]).
    pub fn from_detection(name: impl Into<String>, board: &BoardSpec, d: &BoardDetection) -> View {
        let (object_points, image_points) = board
            .object_points()
            .into_iter()
            .zip(&d.corners)
            .zip(&d.visible)
            .filter(|(_, v)| **v)
            .map(|((o, i), _)| (o, *i))
            .unzip();
        View {
            name: name.into(),
            object_points,
            image_points,
        }
    }
}

/// What is estimated and how outliers are handled.
#[derive(Debug, Clone)]
pub struct CalibrationOptions {
    /// `PlumbBob` (k1 k2 p1 p2 k3) or `RationalPolynomial` (k1 k2 p1 p2 k3 k4 k5 k6); `None`
    /// estimates a pinhole camera.
    pub model: DistortionModel,
    /// Hold k3 at zero (ROS `camera_calibration` default for plumb_bob).
    pub fix_k3: bool,
    /// Hold p1 and p2 at zero.
    pub fix_tangential: bool,
    /// Drop gross outliers (corners, then whole views) and re-solve.
    pub reject_outliers: bool,
    /// A corner is an outlier when its error exceeds this many robust standard deviations...
    pub corner_outlier_sigmas: f64,
    /// ... and this many pixels.
    pub corner_outlier_min_px: f64,
    /// A view is dropped when its RMS exceeds this multiple of the median view RMS...
    pub view_outlier_factor: f64,
    /// ... and this many pixels.
    pub view_outlier_min_px: f64,
    /// Levenberg–Marquardt iteration limit per solve.
    pub max_iterations: usize,
}

impl Default for CalibrationOptions {
    fn default() -> Self {
        CalibrationOptions {
            model: DistortionModel::PlumbBob,
            fix_k3: true,
            fix_tangential: false,
            reject_outliers: true,
            corner_outlier_sigmas: 8.0,
            corner_outlier_min_px: 3.0,
            view_outlier_factor: 3.0,
            view_outlier_min_px: 2.0,
            max_iterations: 100,
        }
    }
}

impl CalibrationOptions {
    /// ROS `camera_calibration` defaults: plumb_bob with k3 = 0.
    pub fn ros_plumb_bob() -> Self {
        Self::default()
    }

    /// OpenCV `calibrateCamera` defaults: plumb_bob with all five coefficients free.
    pub fn opencv_plumb_bob() -> Self {
        CalibrationOptions {
            fix_k3: false,
            ..Self::default()
        }
    }

    /// The 8-coefficient rational model, all free.
    pub fn rational_polynomial() -> Self {
        CalibrationOptions {
            model: DistortionModel::RationalPolynomial,
            fix_k3: false,
            ..Self::default()
        }
    }

    /// Indices (into k1 k2 p1 p2 k3 k4 k5 k6) of the estimated coefficients.
    fn free_coefficients(&self) -> Vec<usize> {
        let n = self.model.num_coefficients();
        (0..n)
            .filter(|&i| !(self.fix_k3 && i == 4) && !(self.fix_tangential && (i == 2 || i == 3)))
            .collect()
    }
}

/// Why a calibration could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrationError {
    /// Nothing to calibrate from.
    #[error("no images given")]
    NoImages,
    /// The board was found in no image.
    #[error("the {cols}x{rows} board was found in none of the {images} images")]
    BoardNotFound {
        /// Images searched.
        images: usize,
        /// Requested columns.
        cols: usize,
        /// Requested rows.
        rows: usize,
    },
    /// Not enough usable views.
    #[error("{got} usable views; the {model} model needs at least {need}")]
    TooFewViews {
        /// Usable views.
        got: usize,
        /// Required.
        need: usize,
        /// Distortion model name.
        model: &'static str,
    },
    /// A view has inconsistent data.
    #[error("view '{view}': {reason}")]
    InvalidView {
        /// View name.
        view: String,
        /// What is wrong.
        reason: String,
    },
    /// The views do not constrain the intrinsics.
    #[error(
        "all {views} board views are (nearly) parallel (largest angle between board normals \
         {max_angle_deg:.1} deg); tilt the board differently between images"
    )]
    AllViewsParallel {
        /// Views.
        views: usize,
        /// Largest angle between two board normals.
        max_angle_deg: f64,
    },
    /// The closed-form initialisation failed.
    #[error("initialisation failed: {0}")]
    Initialisation(String),
    /// The refinement produced an unusable camera.
    #[error("refinement failed: {0}")]
    Refinement(String),
}

/// Minimum number of views for any model.
pub const MIN_VIEWS: usize = 3;

/// One estimated parameter.
#[derive(Debug, Clone, Serialize)]
pub struct ParameterEstimate {
    /// `fx`, `fy`, `cx`, `cy`, `k1`, ...
    pub name: String,
    /// Estimate.
    pub value: f64,
    /// Standard deviation (`None` when held fixed or not computable).
    pub std: Option<f64>,
    /// True when held fixed.
    pub fixed: bool,
}

/// Per-view outcome.
#[derive(Debug, Clone, Serialize)]
pub struct ViewReport {
    /// View name.
    pub name: String,
    /// Used in the final solve.
    pub used: bool,
    /// Why it was not used (detection failure or outlier).
    pub rejection: Option<String>,
    /// RMS reprojection error of its used corners (pixels).
    pub rms_px: Option<f64>,
    /// Largest corner error (pixels).
    pub max_error_px: Option<f64>,
    /// Corners used.
    pub corners_used: usize,
    /// Corners dropped as outliers.
    pub corners_dropped: usize,
    /// camera_from_board as a 4x4 row-major matrix (metres).
    pub camera_from_board: Option<[[f64; 4]; 4]>,
    /// Standard deviations of the pose: rotation vector (rad), translation (m).
    pub pose_std: Option<[f64; 6]>,
}

/// Everything a user needs to judge a calibration (serialised as partloc's JSON report).
#[derive(Debug, Clone, Serialize)]
pub struct CalibrationReport {
    /// The calibrated camera (partloc-io reads it back from the `camera` key).
    pub camera: CameraModel,
    /// Distortion model (ROS name).
    pub distortion_model: String,
    /// Every intrinsic parameter with its standard deviation.
    pub parameters: Vec<ParameterEstimate>,
    /// RMS reprojection error over all used corners: `sqrt(sum |r|^2 / corners)` (OpenCV's
    /// `calibrateCamera` figure), pixels.
    pub rms_px: f64,
    /// Views used.
    pub views_used: usize,
    /// Views given (including those where the board was not found).
    pub views_total: usize,
    /// Corners used.
    pub corners_used: usize,
    /// Per view.
    pub views: Vec<ViewReport>,
    /// Normalized radius where the distortion stops being monotonic, if inside the image (+20 %).
    pub fold_radius: Option<f64>,
    /// Human-readable warning when the distortion folds.
    pub fold_warning: Option<String>,
    /// Levenberg–Marquardt iterations of the last solve.
    pub iterations: usize,
    /// Whether the last solve converged.
    pub converged: bool,
}

/// A calibration: the camera, the board poses and the report.
#[derive(Debug, Clone)]
pub struct Calibration {
    /// The camera.
    pub camera: CameraModel,
    /// `camera_from_board` for every input view (`None` for unused views).
    pub camera_from_board: Vec<Option<Isometry3<f64>>>,
    /// Used corners of each view after outlier removal (index into the view's points).
    pub used_corners: Vec<Vec<usize>>,
    /// Measured pixels of the used corners, per view (same order as `residuals`).
    pub image_points: Vec<Vec<Point2<f64>>>,
    /// Residual (projected - measured) of every used corner, per view.
    pub residuals: Vec<Vec<nalgebra::Vector2<f64>>>,
    /// The report.
    pub report: CalibrationReport,
}

/// Detects the board in every image (in parallel; the order of results is the input order).
pub fn detect_all(
    images: &[&GrayImage],
    board: &BoardSpec,
    opts: &DetectOptions,
) -> Vec<Result<BoardDetection, Rejection>> {
    images
        .par_iter()
        .map(|img| detect_board(img, board, opts))
        .collect()
}

/// Detects the board in every named image and calibrates from the images where it was found;
/// the report lists every image, with the detection failure of those not used.
pub fn calibrate_images(
    images: &[(String, &GrayImage)],
    board: &BoardSpec,
    detect_opts: &DetectOptions,
    opts: &CalibrationOptions,
) -> Result<(Calibration, Vec<Result<BoardDetection, Rejection>>), CalibrationError> {
    if images.is_empty() {
        return Err(CalibrationError::NoImages);
    }
    let (w, h) = (images[0].1.width, images[0].1.height);
    let imgs: Vec<&GrayImage> = images.iter().map(|(_, i)| *i).collect();
    let dets = detect_all(&imgs, board, detect_opts);
    let mut views = Vec::new();
    // Per input image: Ok(index into `views`) or the reason it is not used.
    let mut slot: Vec<Result<usize, String>> = Vec::with_capacity(images.len());
    for ((name, img), d) in images.iter().zip(&dets) {
        if img.width != w || img.height != h {
            slot.push(Err(format!(
                "image is {}x{}, the first image is {w}x{h}",
                img.width, img.height
            )));
            continue;
        }
        match d {
            Ok(d) => {
                slot.push(Ok(views.len()));
                views.push(View::from_detection(name.clone(), board, d));
            }
            Err(e) => slot.push(Err(e.to_string())),
        }
    }
    if views.is_empty() {
        return Err(CalibrationError::BoardNotFound {
            images: images.len(),
            cols: board.cols,
            rows: board.rows,
        });
    }
    let mut cal = calibrate(&views, w as u32, h as u32, opts)?;
    // Merge the detection failures into the report, in input order.
    let mut reports = Vec::with_capacity(images.len());
    let mut poses = Vec::with_capacity(images.len());
    let mut used = Vec::with_capacity(images.len());
    let mut resid = Vec::with_capacity(images.len());
    let mut pts = Vec::with_capacity(images.len());
    for ((name, _), s) in images.iter().zip(&slot) {
        match s {
            Err(why) => {
                reports.push(ViewReport {
                    name: name.clone(),
                    used: false,
                    rejection: Some(why.clone()),
                    rms_px: None,
                    max_error_px: None,
                    corners_used: 0,
                    corners_dropped: 0,
                    camera_from_board: None,
                    pose_std: None,
                });
                poses.push(None);
                used.push(Vec::new());
                resid.push(Vec::new());
                pts.push(Vec::new());
            }
            Ok(vi) => {
                reports.push(cal.report.views[*vi].clone());
                poses.push(cal.camera_from_board[*vi]);
                used.push(cal.used_corners[*vi].clone());
                resid.push(cal.residuals[*vi].clone());
                pts.push(cal.image_points[*vi].clone());
            }
        }
    }
    cal.report.views = reports;
    cal.report.views_total = images.len();
    cal.camera_from_board = poses;
    cal.used_corners = used;
    cal.residuals = resid;
    cal.image_points = pts;
    Ok((cal, dets))
}

/// Angle between the board normals of two poses.
fn normal_angle(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    let na = a.rotation * nalgebra::Vector3::z();
    let nb = b.rotation * nalgebra::Vector3::z();
    na.dot(&nb).clamp(-1.0, 1.0).acos()
}

/// Calibrates a camera of `width x height` pixels from board views.
pub fn calibrate(
    views: &[View],
    width: u32,
    height: u32,
    opts: &CalibrationOptions,
) -> Result<Calibration, CalibrationError> {
    if views.is_empty() {
        return Err(CalibrationError::NoImages);
    }
    let model_name = opts.model.ros_name();
    for v in views {
        if v.object_points.len() != v.image_points.len() {
            return Err(CalibrationError::InvalidView {
                view: v.name.clone(),
                reason: format!(
                    "{} board points but {} image points",
                    v.object_points.len(),
                    v.image_points.len()
                ),
            });
        }
        if v.object_points.iter().any(|p| p.z.abs() > 1e-9) {
            return Err(CalibrationError::InvalidView {
                view: v.name.clone(),
                reason: "board points must lie in the plane z = 0".into(),
            });
        }
        let finite = v
            .object_points
            .iter()
            .all(|p| p.coords.iter().all(|c| c.is_finite()))
            && v.image_points
                .iter()
                .all(|p| p.coords.iter().all(|c| c.is_finite()));
        if !finite {
            return Err(CalibrationError::InvalidView {
                view: v.name.clone(),
                reason: "non-finite coordinates".into(),
            });
        }
    }
    let usable: Vec<usize> = (0..views.len())
        .filter(|&i| views[i].object_points.len() >= 4)
        .collect();
    if usable.len() < MIN_VIEWS {
        return Err(CalibrationError::TooFewViews {
            got: usable.len(),
            need: MIN_VIEWS,
            model: model_name,
        });
    }
    let free = opts.free_coefficients();
    // --- Closed-form initialisation.
    let mut homs = Vec::with_capacity(views.len());
    for &i in &usable {
        let plane: Vec<Point2<f64>> = views[i]
            .object_points
            .iter()
            .map(|p| Point2::new(p.x, p.y))
            .collect();
        let h = zhang::homography(&plane, &views[i].image_points).ok_or_else(|| {
            CalibrationError::InvalidView {
                view: views[i].name.clone(),
                reason: "degenerate corner layout (no homography)".into(),
            }
        })?;
        homs.push(h);
    }
    let (w, h) = (width as f64, height as f64);
    let plausible = |fx: f64, fy: f64, cx: f64, cy: f64| {
        fx > 0.05 * w
            && fy > 0.05 * w
            && fx < 50.0 * w
            && fy < 50.0 * w
            && (fx / fy) > 0.5
            && (fx / fy) < 2.0
            && cx > 0.1 * w
            && cx < 0.9 * w
            && cy > 0.1 * h
            && cy < 0.9 * h
    };
    let k0 = match zhang::zhang_intrinsics(&homs, w, h) {
        Some((fx, fy, cx, cy)) if plausible(fx, fy, cx, cy) => (fx, fy, cx, cy),
        _ => {
            let (cx, cy) = ((w - 1.0) / 2.0, (h - 1.0) / 2.0);
            match zhang::focal_with_principal_point(&homs, cx, cy) {
                Some((fx, fy)) if plausible(fx, fy, cx, cy) => (fx, fy, cx, cy),
                _ => {
                    // Poses from a nominal camera tell whether the views were parallel.
                    let nominal = Matrix3::new(w, 0.0, cx, 0.0, w, cy, 0.0, 0.0, 1.0);
                    let poses: Vec<Isometry3<f64>> = homs
                        .iter()
                        .filter_map(|hm| zhang::pose_from_homography(hm, &nominal))
                        .collect();
                    let mut max_angle: f64 = 0.0;
                    for a in 0..poses.len() {
                        for b in a + 1..poses.len() {
                            max_angle = max_angle.max(normal_angle(&poses[a], &poses[b]));
                        }
                    }
                    if max_angle.to_degrees() < 5.0 {
                        return Err(CalibrationError::AllViewsParallel {
                            views: usable.len(),
                            max_angle_deg: max_angle.to_degrees(),
                        });
                    }
                    return Err(CalibrationError::Initialisation(
                        "the homographies do not determine a camera (too few distinct views?)"
                            .into(),
                    ));
                }
            }
        }
    };
    let kmat = Matrix3::new(k0.0, 0.0, k0.2, 0.0, k0.1, k0.3, 0.0, 0.0, 1.0);
    let mut rot = Vec::with_capacity(usable.len());
    let mut trans = Vec::with_capacity(usable.len());
    for hm in &homs {
        let p = zhang::pose_from_homography(hm, &kmat)
            .ok_or_else(|| CalibrationError::Initialisation("pose from homography".into()))?;
        rot.push(p.rotation);
        trans.push(p.translation.vector);
    }
    // Parallel views: Zhang's constraints degenerate (his §3.3); refuse rather than return a
    // camera that the data does not determine.
    {
        let poses: Vec<Isometry3<f64>> = rot
            .iter()
            .zip(&trans)
            .map(|(r, t)| Isometry3::from_parts(Translation3::from(*t), *r))
            .collect();
        let mut max_angle: f64 = 0.0;
        for a in 0..poses.len() {
            for b in a + 1..poses.len() {
                max_angle = max_angle.max(normal_angle(&poses[a], &poses[b]));
            }
        }
        if max_angle.to_degrees() < 3.0 {
            return Err(CalibrationError::AllViewsParallel {
                views: usable.len(),
                max_angle_deg: max_angle.to_degrees(),
            });
        }
    }
    let mut state = State {
        k: [k0.0, k0.1, k0.2, k0.3],
        dist: [0.0; 8],
        rot,
        trans,
    };
    // --- Refinement with outlier rounds. `active[v]` = used corner indices of usable view v.
    let mut active: Vec<Vec<usize>> = usable
        .iter()
        .map(|&i| (0..views[i].object_points.len()).collect())
        .collect();
    let mut view_used = vec![true; usable.len()];
    let mut view_reason: Vec<Option<String>> = vec![None; usable.len()];
    let build_obs =
        |active: &Vec<Vec<usize>>, view_used: &Vec<bool>| -> (Vec<ViewObs>, Vec<usize>) {
            let mut obs = Vec::new();
            let mut map = Vec::new();
            for (k, &i) in usable.iter().enumerate() {
                if !view_used[k] {
                    continue;
                }
                obs.push(
                    active[k]
                        .iter()
                        .map(|&c| (views[i].object_points[c], views[i].image_points[c]))
                        .collect(),
                );
                map.push(k);
            }
            (obs, map)
        };
    // A first solve without distortion makes the poses consistent before the distortion is
    // freed (robust against poor Zhang estimates under strong distortion).
    let mut sol;
    {
        let (obs, _) = build_obs(&active, &view_used);
        sol = bundle::solve(state.clone(), &obs, &[], 20);
        state = sol.state.clone();
        let (obs, _) = build_obs(&active, &view_used);
        sol = bundle::solve(state.clone(), &obs, &free, opts.max_iterations);
        state = sol.state.clone();
    }
    let mut rounds = 0;
    while opts.reject_outliers && rounds < 3 {
        rounds += 1;
        let (_, map) = build_obs(&active, &view_used);
        // Corner errors of the used views.
        let mut all_err = Vec::new();
        let mut per_view_err: Vec<Vec<f64>> = Vec::new();
        for (si, &k) in map.iter().enumerate() {
            let i = usable[k];
            let e: Vec<f64> = active[k]
                .iter()
                .map(|&c| {
                    bundle::project(&state, si, &views[i].object_points[c])
                        .map_or(f64::INFINITY, |q| (q - views[i].image_points[c]).norm())
                })
                .collect();
            all_err.extend(e.iter().copied());
            per_view_err.push(e);
        }
        // Robust sigma of a 2D isotropic error from the median of its norm (Rayleigh).
        let sigma = median(&all_err) / (2.0f64 * 2.0f64.ln()).sqrt();
        let corner_thr = (opts.corner_outlier_sigmas * sigma).max(opts.corner_outlier_min_px);
        let mut changed = false;
        for (si, &k) in map.iter().enumerate() {
            let keep: Vec<usize> = active[k]
                .iter()
                .zip(&per_view_err[si])
                .filter(|(_, e)| **e <= corner_thr)
                .map(|(c, _)| *c)
                .collect();
            if keep.len() != active[k].len() {
                changed = true;
                if keep.len() < (active[k].len() / 2).max(4) {
                    view_used[k] = false;
                    view_reason[k] = Some(format!(
                        "{} of {} corners are outliers (error > {corner_thr:.2} px)",
                        active[k].len() - keep.len(),
                        active[k].len()
                    ));
                } else {
                    active[k] = keep;
                }
            }
        }
        let rms: Vec<f64> = per_view_err
            .iter()
            .map(|e| (e.iter().map(|v| v * v).sum::<f64>() / e.len().max(1) as f64).sqrt())
            .collect();
        let med_rms = median(&rms);
        let view_thr = (opts.view_outlier_factor * med_rms).max(opts.view_outlier_min_px);
        for (si, &k) in map.iter().enumerate() {
            if view_used[k] && rms[si] > view_thr {
                view_used[k] = false;
                view_reason[k] = Some(format!(
                    "RMS {:.3} px exceeds {view_thr:.3} px ({}x the median view RMS)",
                    rms[si], opts.view_outlier_factor
                ));
                changed = true;
            }
        }
        if !changed {
            break;
        }
        let n_used = view_used.iter().filter(|&&u| u).count();
        if n_used < MIN_VIEWS {
            return Err(CalibrationError::TooFewViews {
                got: n_used,
                need: MIN_VIEWS,
                model: model_name,
            });
        }
        // Warm start from the current state, restricted to the remaining views.
        let keep_idx: Vec<usize> = map
            .iter()
            .enumerate()
            .filter(|(_, k)| view_used[**k])
            .map(|(si, _)| si)
            .collect();
        state.rot = keep_idx.iter().map(|&si| state.rot[si]).collect();
        state.trans = keep_idx.iter().map(|&si| state.trans[si]).collect();
        let (obs, _) = build_obs(&active, &view_used);
        sol = bundle::solve(state.clone(), &obs, &free, opts.max_iterations);
        state = sol.state.clone();
    }
    if !state.k.iter().all(|v| v.is_finite()) || state.k[0] <= 0.0 || state.k[1] <= 0.0 {
        return Err(CalibrationError::Refinement(format!(
            "non-physical intrinsics {:?}",
            state.k
        )));
    }
    // --- Results.
    let ncoef = opts.model.num_coefficients();
    let camera = CameraModel {
        width,
        height,
        fx: state.k[0],
        fy: state.k[1],
        cx: state.k[2],
        cy: state.k[3],
        model: opts.model,
        distortion: state.dist[..ncoef].to_vec(),
    };
    let (_, map) = build_obs(&active, &view_used);
    let names = [
        "fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6",
    ];
    let mut parameters = Vec::new();
    let std_of = |idx: usize| -> Option<f64> {
        sol.intrinsics_cov
            .as_ref()
            .map(|c| c[(idx, idx)].max(0.0).sqrt())
    };
    for (k, name) in names.iter().enumerate().take(4) {
        parameters.push(ParameterEstimate {
            name: name.to_string(),
            value: state.k[k],
            std: std_of(k),
            fixed: false,
        });
    }
    for c in 0..ncoef {
        let pos = free.iter().position(|&f| f == c);
        parameters.push(ParameterEstimate {
            name: names[4 + c].to_string(),
            value: state.dist[c],
            std: pos.and_then(|p| std_of(4 + p)),
            fixed: pos.is_none(),
        });
    }
    let mut view_reports = Vec::with_capacity(views.len());
    let mut poses_out = vec![None; views.len()];
    let mut used_out = vec![Vec::new(); views.len()];
    let mut resid_out = vec![Vec::new(); views.len()];
    let mut points_out = vec![Vec::new(); views.len()];
    let mut sq_total = 0.0;
    let mut n_total = 0usize;
    for (i, v) in views.iter().enumerate() {
        let k = usable.iter().position(|&u| u == i);
        let si = k.and_then(|k| map.iter().position(|&m| m == k));
        let mut rep = ViewReport {
            name: v.name.clone(),
            used: si.is_some(),
            rejection: None,
            rms_px: None,
            max_error_px: None,
            corners_used: 0,
            corners_dropped: 0,
            camera_from_board: None,
            pose_std: None,
        };
        match (k, si) {
            (Some(k), Some(si)) => {
                let mut sq = 0.0;
                let mut mx: f64 = 0.0;
                let mut res = Vec::with_capacity(active[k].len());
                for &c in &active[k] {
                    let q = bundle::project(&state, si, &v.object_points[c])
                        .unwrap_or(Point2::new(f64::NAN, f64::NAN));
                    let r = q - v.image_points[c];
                    sq += r.norm_squared();
                    mx = mx.max(r.norm());
                    res.push(r);
                }
                sq_total += sq;
                n_total += active[k].len();
                let pose =
                    Isometry3::from_parts(Translation3::from(state.trans[si]), state.rot[si]);
                rep.rms_px = Some((sq / active[k].len().max(1) as f64).sqrt());
                rep.max_error_px = Some(mx);
                rep.corners_used = active[k].len();
                rep.corners_dropped = v.object_points.len() - active[k].len();
                rep.camera_from_board = Some(partloc_core::transform::rows(&pose));
                rep.pose_std = sol.pose_std.get(si).copied().flatten();
                poses_out[i] = Some(pose);
                used_out[i] = active[k].clone();
                resid_out[i] = res;
                points_out[i] = active[k].iter().map(|&c| v.image_points[c]).collect();
            }
            (Some(k), None) => {
                rep.rejection = view_reason[k].clone();
            }
            _ => {
                rep.rejection = Some("fewer than 4 corners".into());
            }
        }
        view_reports.push(rep);
    }
    let fold_radius = camera.distortion_fold_radius();
    let fold_warning = fold_radius.map(|r| {
        format!(
            "the distortion is not monotonic: it folds at normalized radius {r:.3} ({:.0} px from \
             the principal point), inside the image; undistortion is ambiguous there. Use more \
             views near the image corners or fix k3",
            r * camera.fx
        )
    });
    let report = CalibrationReport {
        camera: camera.clone(),
        distortion_model: model_name.to_string(),
        parameters,
        rms_px: (sq_total / n_total.max(1) as f64).sqrt(),
        views_used: map.len(),
        views_total: views.len(),
        corners_used: n_total,
        views: view_reports,
        fold_radius,
        fold_warning,
        iterations: sol.iterations,
        converged: sol.converged,
    };
    Ok(Calibration {
        camera,
        camera_from_board: poses_out,
        used_corners: used_out,
        image_points: points_out,
        residuals: resid_out,
        report,
    })
}

fn median(v: &[f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[s.len() / 2]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::board_pose;
    use nalgebra::Vector2;
    use proptest::prelude::*;

    fn truth(model: DistortionModel) -> CameraModel {
        let distortion = match model {
            DistortionModel::RationalPolynomial => {
                vec![0.3, -0.1, 0.002, -0.001, 0.02, 0.2, -0.05, 0.01]
            }
            DistortionModel::PlumbBob => vec![0.12, -0.3, 0.003, -0.002, 0.1],
            DistortionModel::None => vec![],
        };
        CameraModel {
            width: 640,
            height: 480,
            fx: 615.0,
            fy: 612.0,
            cx: 322.0,
            cy: 236.0,
            model,
            distortion,
        }
    }

    /// Noise-free views of a 8x9 board from varied tilts, spins and offsets.
    fn views(cam: &CameraModel, n: usize) -> Vec<View> {
        let board = BoardSpec::new(8, 9, 0.025);
        (0..n)
            .map(|i| {
                let t = i as f64;
                let pose = board_pose(
                    &board,
                    0.5 + 0.05 * (t % 4.0),
                    Vector2::new(0.06 * (t * 1.3).sin(), 0.05 * (t * 0.7).cos()),
                    0.5 * (t * 0.9).sin(),
                    0.5 * (t * 1.7).cos(),
                    0.3 * (t * 0.5).sin(),
                );
                let pts = board.object_points();
                let img = pts
                    .iter()
                    .map(|p| cam.project(&(pose * p)).unwrap())
                    .collect();
                View {
                    name: format!("v{i}"),
                    object_points: pts,
                    image_points: img,
                }
            })
            .collect()
    }

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs().max(1.0)
    }

    #[test]
    fn noise_free_views_recover_the_camera_exactly() {
        for (model, opts) in [
            (
                DistortionModel::PlumbBob,
                CalibrationOptions::opencv_plumb_bob(),
            ),
            (
                DistortionModel::RationalPolynomial,
                CalibrationOptions::rational_polynomial(),
            ),
        ] {
            let cam = truth(model);
            let v = views(&cam, 12);
            let cal = calibrate(&v, 640, 480, &opts).unwrap();
            let c = &cal.camera;
            assert!(
                cal.report.rms_px < 1e-6,
                "{model:?} rms {}",
                cal.report.rms_px
            );
            for (a, b) in [
                (c.fx, cam.fx),
                (c.fy, cam.fy),
                (c.cx, cam.cx),
                (c.cy, cam.cy),
            ] {
                assert!(close(a, b, 1e-6), "{model:?}: {a} vs {b}");
            }
            if model == DistortionModel::PlumbBob {
                for (a, b) in c.distortion.iter().zip(&cam.distortion) {
                    assert!((a - b).abs() < 1e-5, "{model:?}: {a} vs {b}");
                }
            }
            // Poses are recovered too.
            let board = BoardSpec::new(8, 9, 0.025);
            let p = cal.camera_from_board[0].unwrap();
            let q = cam.project(&(p * board.object_points()[5])).unwrap();
            assert!((q - v[0].image_points[5]).norm() < 1e-6);
            assert_eq!(cal.report.views_used, 12);
            assert!(
                cal.report
                    .parameters
                    .iter()
                    .all(|p| p.fixed || p.std.is_some())
            );
        }
    }

    #[test]
    fn pinhole_model_is_supported() {
        let cam = truth(DistortionModel::None);
        let v = views(&cam, 5);
        let opts = CalibrationOptions {
            model: DistortionModel::None,
            ..CalibrationOptions::default()
        };
        let cal = calibrate(&v, 640, 480, &opts).unwrap();
        assert!(cal.camera.distortion.is_empty());
        assert_eq!(cal.report.parameters.len(), 4);
        assert!(close(cal.camera.cx, cam.cx, 1e-6) && close(cal.camera.fy, cam.fy, 1e-6));
    }

    #[test]
    fn fixed_terms_stay_zero_and_report_says_so() {
        let mut cam = truth(DistortionModel::PlumbBob);
        cam.distortion = vec![0.1, -0.2, 0.0, 0.0, 0.0];
        let v = views(&cam, 8);
        let opts = CalibrationOptions {
            fix_tangential: true,
            ..CalibrationOptions::ros_plumb_bob()
        };
        let cal = calibrate(&v, 640, 480, &opts).unwrap();
        assert_eq!(cal.camera.distortion[2..], [0.0, 0.0, 0.0]);
        let fixed: Vec<&str> = cal
            .report
            .parameters
            .iter()
            .filter(|p| p.fixed)
            .map(|p| p.name.as_str())
            .collect();
        assert_eq!(fixed, ["p1", "p2", "k3"]);
        assert!(close(cal.camera.fx, cam.fx, 1e-6));
    }

    #[test]
    fn gross_outliers_are_dropped_and_reported() {
        let cam = truth(DistortionModel::PlumbBob);
        let mut v = views(&cam, 10);
        // One corner 8 px off, and a whole view with 4 px noise of alternating sign.
        v[2].image_points[10].x += 8.0;
        for (k, p) in v[5].image_points.iter_mut().enumerate() {
            let s = if k % 2 == 0 { 4.0 } else { -4.0 };
            p.x += s;
            p.y -= s;
        }
        let cal = calibrate(&v, 640, 480, &CalibrationOptions::opencv_plumb_bob()).unwrap();
        let r = &cal.report;
        assert_eq!(r.views[2].corners_dropped, 1, "{:?}", r.views[2]);
        assert!(!r.views[5].used && r.views[5].rejection.is_some());
        assert!(r.rms_px < 1e-6, "rms {}", r.rms_px);
        assert!(close(cal.camera.fx, cam.fx, 1e-6));
    }

    #[test]
    fn bad_input_gives_clear_errors() {
        let cam = truth(DistortionModel::PlumbBob);
        let opts = CalibrationOptions::default();
        assert_eq!(
            calibrate(&[], 640, 480, &opts).unwrap_err(),
            CalibrationError::NoImages
        );
        let v = views(&cam, 2);
        assert!(matches!(
            calibrate(&v, 640, 480, &opts),
            Err(CalibrationError::TooFewViews {
                got: 2,
                need: 3,
                ..
            })
        ));
        let mut bad = views(&cam, 4);
        bad[1].image_points.pop();
        assert!(matches!(
            calibrate(&bad, 640, 480, &opts),
            Err(CalibrationError::InvalidView { .. })
        ));
        let mut nan = views(&cam, 4);
        nan[0].image_points[0].x = f64::NAN;
        assert!(matches!(
            calibrate(&nan, 640, 480, &opts),
            Err(CalibrationError::InvalidView { .. })
        ));
        // Every board parallel to the image plane (only spin and distance change).
        let board = BoardSpec::new(8, 9, 0.025);
        let parallel: Vec<View> = (0..6)
            .map(|i| {
                let pose = board_pose(
                    &board,
                    0.4 + 0.1 * i as f64,
                    Vector2::zeros(),
                    0.0,
                    0.0,
                    0.4 * i as f64,
                );
                let pts = board.object_points();
                let img = pts
                    .iter()
                    .map(|p| cam.project(&(pose * p)).unwrap())
                    .collect();
                View {
                    name: format!("p{i}"),
                    object_points: pts,
                    image_points: img,
                }
            })
            .collect();
        let e = calibrate(&parallel, 640, 480, &opts).unwrap_err();
        assert!(
            matches!(e, CalibrationError::AllViewsParallel { .. }),
            "{e}"
        );
        assert!(e.to_string().contains("parallel"));
    }

    #[test]
    fn images_without_board_give_board_not_found() {
        let blank = GrayImage {
            width: 64,
            height: 48,
            data: vec![90; 64 * 48],
        };
        let imgs = vec![("a.png".to_string(), &blank), ("b.png".to_string(), &blank)];
        let e = calibrate_images(
            &imgs,
            &BoardSpec::new(8, 9, 0.02),
            &DetectOptions::default(),
            &CalibrationOptions::default(),
        )
        .unwrap_err();
        assert!(
            matches!(e, CalibrationError::BoardNotFound { images: 2, .. }),
            "{e}"
        );
        assert!(matches!(
            calibrate_images(
                &[],
                &BoardSpec::new(8, 9, 0.02),
                &DetectOptions::default(),
                &CalibrationOptions::default()
            ),
            Err(CalibrationError::NoImages)
        ));
    }

    #[test]
    fn calibrate_images_reports_every_image_in_order() {
        use crate::synthetic::{RenderOptions, render_board};
        let cam = truth(DistortionModel::PlumbBob);
        let board = BoardSpec::new(8, 9, 0.02);
        let mut imgs = Vec::new();
        for (i, (tx, ty)) in [(0.4, 0.2), (-0.3, 0.4), (0.2, -0.4), (-0.4, -0.2)]
            .iter()
            .enumerate()
        {
            let pose = board_pose(&board, 0.45, Vector2::zeros(), *tx, *ty, 0.1 * i as f64);
            let opts = RenderOptions {
                seed: i as u64,
                ..Default::default()
            };
            imgs.push(render_board(&cam, &board, &pose, &opts).image);
        }
        let blank = GrayImage {
            width: 640,
            height: 480,
            data: vec![128; 640 * 480],
        };
        let named: Vec<(String, &GrayImage)> = vec![
            ("a".into(), &imgs[0]),
            ("blank".into(), &blank),
            ("b".into(), &imgs[1]),
            ("c".into(), &imgs[2]),
            ("d".into(), &imgs[3]),
        ];
        let (cal, dets) = calibrate_images(
            &named,
            &board,
            &DetectOptions::default(),
            &CalibrationOptions::ros_plumb_bob(),
        )
        .unwrap();
        assert_eq!(dets.len(), 5);
        let r = &cal.report;
        let names: Vec<&str> = r.views.iter().map(|v| v.name.as_str()).collect();
        assert_eq!(names, ["a", "blank", "b", "c", "d"]);
        assert!(!r.views[1].used && r.views[1].rejection.is_some());
        assert_eq!(r.views_used, 4);
        assert_eq!(r.views_total, 5);
        assert!(cal.camera_from_board[1].is_none() && cal.camera_from_board[2].is_some());
        assert_eq!(cal.image_points[0].len(), 72);
        // Rendered with noise 2 and blur 0.7: the RMS is a few hundredths of a pixel.
        assert!(r.rms_px < 0.1, "rms {}", r.rms_px);
        let json = serde_json::to_string(r).unwrap();
        assert!(json.contains("\"camera\"") && json.contains("\"rms_px\""));
    }

    #[test]
    fn parallel_detection_is_bit_identical_on_any_thread_count() {
        use crate::synthetic::{RenderOptions, render_board};
        let cam = truth(DistortionModel::PlumbBob);
        let board = BoardSpec::new(8, 9, 0.02);
        let imgs: Vec<GrayImage> = (0..3)
            .map(|i| {
                let pose = board_pose(&board, 0.45, Vector2::zeros(), 0.3, -0.2 * i as f64, 0.2);
                let opts = RenderOptions {
                    seed: i,
                    ..Default::default()
                };
                render_board(&cam, &board, &pose, &opts).image
            })
            .collect();
        let refs: Vec<&GrayImage> = imgs.iter().collect();
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| detect_all(&refs, &board, &DetectOptions::default()))
        };
        let (a, b) = (run(1), run(3));
        for (x, y) in a.iter().zip(&b) {
            let (x, y) = (x.as_ref().unwrap(), y.as_ref().unwrap());
            assert!(
                x.corners
                    .iter()
                    .zip(&y.corners)
                    .all(|(p, q)| p.x.to_bits() == q.x.to_bits() && p.y.to_bits() == q.y.to_bits())
            );
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// Pixel -> ray -> pixel through the models this crate estimates (plumb_bob with k3,
        /// rational), for every pixel of the image.
        #[test]
        fn undistort_round_trip_on_estimated_models(u in 0.0f64..640.0, v in 0.0f64..480.0,
                                                    rational in proptest::bool::ANY) {
            let model = if rational { DistortionModel::RationalPolynomial } else { DistortionModel::PlumbBob };
            let cam = truth(model);
            prop_assume!(cam.distortion_fold_radius().is_none());
            let n = cam.pixel_to_normalized(Point2::new(u, v)).unwrap();
            let back = cam.normalized_to_pixel(n);
            prop_assert!((back.x - u).abs() < 1e-9 && (back.y - v).abs() < 1e-9);
        }
    }
}
