//! Perspective-n-point: the pose of a known target from 2-D / 3-D correspondences.
//!
//! Pipeline of [`solve_pnp`]: image points are undistorted to normalized coordinates with the
//! [`CameraModel`]; a closed-form start comes from the plane homography (planar targets, Zhang,
//! "A flexible new technique for camera calibration", PAMI 2000, Sec. 3.1 / appendix A) or from
//! EPnP (Lepetit, Moreno-Noguer & Fua, "EPnP: an accurate O(n) solution to the PnP problem",
//! IJCV 81, 2009) for general 3-D points; optionally inside RANSAC (Fischler & Bolles 1981) to
//! reject outlier correspondences; then Levenberg–Marquardt minimises the reprojection error in
//! pixels through the full distortion model, and the pose covariance is `s^2 (J^T J)^-1`.

use crate::error::HandEyeError;
use crate::geometry::{nearest_rotation, pack_pose, pose_plus, unpack_pose};
use nalgebra::{
    DMatrix, DVector, Matrix3, Matrix6, Point2, Point3, SMatrix, Translation3, Vector2, Vector3,
};
use partloc_core::Isometry3;
use partloc_core::camera::CameraModel;
use partloc_core::lm::{self, Problem};
use rand::RngExt;
use rand::SeedableRng;
use serde::Serialize;

/// RANSAC settings.
#[derive(Debug, Clone, Copy)]
pub struct RansacOptions {
    /// Inlier threshold on the reprojection error, pixels.
    pub threshold_px: f64,
    /// Stop when a sample free of outliers has been drawn with this probability.
    pub confidence: f64,
    /// Upper bound on the number of samples.
    pub max_iterations: usize,
    /// Seed of the sampler (Pcg64).
    pub seed: u64,
}

impl Default for RansacOptions {
    fn default() -> Self {
        RansacOptions {
            threshold_px: 3.0,
            confidence: 0.999,
            max_iterations: 500,
            seed: 0,
        }
    }
}

/// PnP settings.
#[derive(Debug, Clone, Copy, Default)]
pub struct PnpOptions {
    /// Run RANSAC (for detections that may contain wrong correspondences).
    pub ransac: Option<RansacOptions>,
}

/// Which closed-form solution started the refinement.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PnpInit {
    /// Plane homography decomposition.
    Homography,
    /// EPnP.
    Epnp,
}

/// Standard deviations of a pose: rotation about the parent axes (radians) and position in the
/// parent frame (metres), from the diagonal of the covariance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PoseStd {
    /// Rotation standard deviation about x, y, z of the parent frame, radians.
    pub rotation_rad: [f64; 3],
    /// Translation standard deviation along x, y, z of the parent frame, metres.
    pub translation_m: [f64; 3],
}

impl PoseStd {
    /// From a covariance whose 6x6 block at `offset` is `[rotation, translation]`.
    pub fn from_covariance(cov: &DMatrix<f64>, offset: usize) -> PoseStd {
        let s = |i: usize| cov[(offset + i, offset + i)].max(0.0).sqrt();
        PoseStd {
            rotation_rad: [s(0), s(1), s(2)],
            translation_m: [s(3), s(4), s(5)],
        }
    }
}

/// Outcome of [`solve_pnp`].
#[derive(Debug, Clone)]
pub struct PnpResult {
    /// Pose of the target in the camera (`p_camera = camera_from_target * p_target`).
    pub camera_from_target: Isometry3,
    /// Covariance of `[rotation vector (camera axes), translation]` (left perturbation), if the
    /// problem is overdetermined.
    pub covariance: Option<Matrix6<f64>>,
    /// RMS reprojection error over the inliers, pixels.
    pub rms_px: f64,
    /// Per correspondence: used in the final fit.
    pub inliers: Vec<bool>,
    /// The closed-form start.
    pub init: PnpInit,
}

impl PnpResult {
    /// Standard deviations from the covariance.
    pub fn std_dev(&self) -> Option<PoseStd> {
        self.covariance.map(|c| {
            let d = DMatrix::from_iterator(6, 6, c.iter().copied());
            PoseStd::from_covariance(&d, 0)
        })
    }

    /// Number of inliers.
    pub fn num_inliers(&self) -> usize {
        self.inliers.iter().filter(|v| **v).count()
    }
}

/// Reprojection of target points through a pose, pixels; `None` behind the camera.
pub fn project_points(
    camera: &CameraModel,
    camera_from_target: &Isometry3,
    object_points: &[Point3<f64>],
) -> Vec<Option<Point2<f64>>> {
    object_points
        .iter()
        .map(|p| camera.project(&(camera_from_target * p)))
        .collect()
}

/// A rigid frame in which the (nearly) planar points have `z = 0`, or `None` when the points are
/// not coplanar. Returned as `target_from_plane`.
fn plane_frame(points: &[Point3<f64>]) -> Option<Isometry3> {
    if points.len() < 3
        || !points
            .iter()
            .all(|p| p.coords.iter().all(|v| v.is_finite()))
    {
        return None;
    }
    let n = points.len() as f64;
    let c = points.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / n;
    let mut cov = Matrix3::zeros();
    for p in points {
        let d = p.coords - c;
        cov += d * d.transpose();
    }
    let eig = cov.symmetric_eigen();
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let (l0, l2) = (eig.eigenvalues[idx[0]], eig.eigenvalues[idx[2]]);
    if l0.is_nan() || l0 <= 0.0 || l2.max(0.0).sqrt() > 1e-6 * l0.sqrt() {
        return None;
    }
    // For a target already in z = 0 keep its own axes so that the homography is the classic one.
    let normal = eig.eigenvectors.column(idx[2]).into_owned();
    if normal.z.abs() > 1.0 - 1e-12 && c.z.abs() < 1e-12 {
        return Some(Isometry3::identity());
    }
    let e0 = eig.eigenvectors.column(idx[0]).into_owned();
    let e2 = normal;
    let e1 = e2.cross(&e0);
    let r = Matrix3::from_columns(&[e0, e1, e2]);
    Some(Isometry3::from_parts(
        Translation3::from(c),
        nearest_rotation(&r),
    ))
}

/// Hartley normalisation of 2-D points: `T` maps them to zero mean and mean distance sqrt(2).
fn normalising_transform(p: &[Vector2<f64>]) -> Matrix3<f64> {
    let n = p.len() as f64;
    let c = p.iter().fold(Vector2::zeros(), |a, v| a + v) / n;
    let d = p.iter().map(|v| (v - c).norm()).sum::<f64>() / n;
    let s = if d > 1e-300 {
        std::f64::consts::SQRT_2 / d
    } else {
        1.0
    };
    Matrix3::new(s, 0.0, -s * c.x, 0.0, s, -s * c.y, 0.0, 0.0, 1.0)
}

fn apply_h(h: &Matrix3<f64>, p: &Vector2<f64>) -> Vector2<f64> {
    let q = h * Vector3::new(p.x, p.y, 1.0);
    Vector2::new(q.x / q.z, q.y / q.z)
}

/// Normalised DLT homography `dst ~ H src` (Hartley & Zisserman, 2nd ed., Alg. 4.2).
pub fn homography_dlt(src: &[Vector2<f64>], dst: &[Vector2<f64>]) -> Option<Matrix3<f64>> {
    if src.len() < 4 || src.len() != dst.len() {
        return None;
    }
    if !src
        .iter()
        .chain(dst)
        .all(|v| v.x.is_finite() && v.y.is_finite())
    {
        return None;
    }
    let ts = normalising_transform(src);
    let td = normalising_transform(dst);
    let rows = (2 * src.len()).max(9);
    let mut a = DMatrix::zeros(rows, 9);
    for (k, (s, d)) in src.iter().zip(dst).enumerate() {
        let s = apply_h(&ts, s);
        let d = apply_h(&td, d);
        let r = 2 * k;
        let row0 = [-s.x, -s.y, -1.0, 0.0, 0.0, 0.0, d.x * s.x, d.x * s.y, d.x];
        let row1 = [0.0, 0.0, 0.0, -s.x, -s.y, -1.0, d.y * s.x, d.y * s.y, d.y];
        for c in 0..9 {
            a[(r, c)] = row0[c];
            a[(r + 1, c)] = row1[c];
        }
    }
    let svd = a.svd(false, true);
    let vt = svd.v_t?;
    let h = vt.row(8);
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let h = td.try_inverse()? * hn * ts;
    h.iter().all(|v| v.is_finite()).then_some(h)
}

/// Pose of a planar target from the homography between its plane (`z = 0` of `target_from_plane`)
/// and normalized image coordinates: `H ~ [r1 r2 t]` (Zhang 2000, Sec. 3.1).
fn pose_from_plane_homography(h: &Matrix3<f64>) -> Option<Isometry3> {
    let h1 = h.column(0).into_owned();
    let h2 = h.column(1).into_owned();
    let h3 = h.column(2).into_owned();
    let norm = 0.5 * (h1.norm() + h2.norm());
    if norm < 1e-300 {
        return None;
    }
    let mut lambda = 1.0 / norm;
    if h3.z * lambda < 0.0 {
        lambda = -lambda; // the target must be in front of the camera
    }
    let r1 = h1 * lambda;
    let r2 = h2 * lambda;
    let r3 = r1.cross(&r2);
    let r = nearest_rotation(&Matrix3::from_columns(&[r1, r2, r3]));
    Some(Isometry3::from_parts(Translation3::from(h3 * lambda), r))
}

/// Closed-form pose of coplanar target points from normalized image coordinates.
pub fn pnp_planar(object_points: &[Point3<f64>], normalized: &[Vector2<f64>]) -> Option<Isometry3> {
    let target_from_plane = plane_frame(object_points)?;
    let plane_from_target = target_from_plane.inverse();
    let src: Vec<Vector2<f64>> = object_points
        .iter()
        .map(|p| {
            let q = plane_from_target * p;
            Vector2::new(q.x, q.y)
        })
        .collect();
    let h = homography_dlt(&src, normalized)?;
    let camera_from_plane = pose_from_plane_homography(&h)?;
    Some(camera_from_plane * plane_from_target)
}

/// Rigid transform `R, t` minimising `sum |R p + t - q|^2` (Kabsch / Horn 1987).
pub fn absolute_orientation(p: &[Vector3<f64>], q: &[Vector3<f64>]) -> Option<Isometry3> {
    if p.len() < 3 || p.len() != q.len() {
        return None;
    }
    let n = p.len() as f64;
    let pc = p.iter().fold(Vector3::zeros(), |a, v| a + v) / n;
    let qc = q.iter().fold(Vector3::zeros(), |a, v| a + v) / n;
    let mut m = Matrix3::zeros();
    for (a, b) in p.iter().zip(q) {
        m += (b - qc) * (a - pc).transpose();
    }
    let r = nearest_rotation(&m);
    let t = qc - r * pc;
    Some(Isometry3::from_parts(Translation3::from(t), r))
}

/// EPnP (Lepetit et al. 2009) for non-planar points and normalized image coordinates: the points
/// are written in barycentric coordinates of four control points (centroid + principal axes),
/// the camera coordinates of the control points lie in the null space of the `2n x 12` matrix
/// `M` (eq. 7); the cases N = 1, 2, 3 of the null-space dimension are solved with the
/// linearised distance constraints (Sec. 3.3) and the one with the lowest reprojection error is
/// kept. Needs at least 6 points.
pub fn epnp(object_points: &[Point3<f64>], normalized: &[Vector2<f64>]) -> Option<Isometry3> {
    let n = object_points.len();
    if n < 6 || normalized.len() != n {
        return None;
    }
    if !object_points
        .iter()
        .all(|p| p.coords.iter().all(|v| v.is_finite()))
        || !normalized
            .iter()
            .all(|v| v.x.is_finite() && v.y.is_finite())
    {
        return None;
    }
    let pts: Vec<Vector3<f64>> = object_points.iter().map(|p| p.coords).collect();
    let c0 = pts.iter().fold(Vector3::zeros(), |a, v| a + v) / n as f64;
    let mut cov = Matrix3::zeros();
    for p in &pts {
        let d = p - c0;
        cov += d * d.transpose();
    }
    let eig = cov.symmetric_eigen();
    let mut ctrl = [c0; 4];
    for k in 0..3 {
        let s = (eig.eigenvalues[k].max(0.0) / n as f64).sqrt();
        if s < 1e-12 {
            return None; // planar or degenerate: use the homography
        }
        ctrl[k + 1] = c0 + eig.eigenvectors.column(k) * s;
    }
    let cm = Matrix3::from_columns(&[ctrl[1] - c0, ctrl[2] - c0, ctrl[3] - c0]);
    let cinv = cm.try_inverse()?;
    let alphas: Vec<[f64; 4]> = pts
        .iter()
        .map(|p| {
            let a = cinv * (p - c0);
            [1.0 - a.x - a.y - a.z, a.x, a.y, a.z]
        })
        .collect();
    let mut mtm = SMatrix::<f64, 12, 12>::zeros();
    for (al, uv) in alphas.iter().zip(normalized) {
        let mut r0 = [0.0; 12];
        let mut r1 = [0.0; 12];
        for j in 0..4 {
            r0[3 * j] = al[j];
            r0[3 * j + 2] = -al[j] * uv.x;
            r1[3 * j + 1] = al[j];
            r1[3 * j + 2] = -al[j] * uv.y;
        }
        let v0 = SMatrix::<f64, 12, 1>::from_column_slice(&r0);
        let v1 = SMatrix::<f64, 12, 1>::from_column_slice(&r1);
        mtm += v0 * v0.transpose() + v1 * v1.transpose();
    }
    let e = mtm.symmetric_eigen();
    let mut order: Vec<usize> = (0..12).collect();
    order.sort_by(|&a, &b| e.eigenvalues[a].total_cmp(&e.eigenvalues[b]));
    let null: Vec<SMatrix<f64, 12, 1>> = order[..3]
        .iter()
        .map(|&k| e.eigenvectors.column(k).into_owned())
        .collect();
    let pairs = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)];
    let dw: Vec<f64> = pairs
        .iter()
        .map(|&(i, j)| (ctrl[i] - ctrl[j]).norm_squared())
        .collect();
    let ctrl_of =
        |x: &SMatrix<f64, 12, 1>, k: usize| Vector3::new(x[3 * k], x[3 * k + 1], x[3 * k + 2]);
    let mut candidates: Vec<SMatrix<f64, 12, 1>> = Vec::new();
    // N = 1..3: unknowns beta_ab (a <= b) of |sum_a beta_a d_a|^2 = dw for the 6 control pairs.
    for dim in 1..=3usize {
        let vs = &null[..dim];
        let terms: Vec<(usize, usize)> = (0..dim)
            .flat_map(|a| (a..dim).map(move |b| (a, b)))
            .collect();
        let mut l = DMatrix::zeros(6, terms.len());
        for (r, &(i, j)) in pairs.iter().enumerate() {
            let d: Vec<Vector3<f64>> = vs.iter().map(|v| ctrl_of(v, i) - ctrl_of(v, j)).collect();
            for (c, &(a, b)) in terms.iter().enumerate() {
                l[(r, c)] = if a == b {
                    d[a].dot(&d[a])
                } else {
                    2.0 * d[a].dot(&d[b])
                };
            }
        }
        let rhs = DVector::from_vec(dw.clone());
        let Ok(sol) = l.clone().svd(true, true).solve(&rhs, 1e-14) else {
            continue;
        };
        // beta_a from the diagonal terms, signs from the cross terms with beta_0.
        let mut beta = vec![0.0; dim];
        let b00 = sol[0];
        if b00 <= 0.0 {
            continue;
        }
        beta[0] = b00.sqrt();
        for a in 1..dim {
            let diag = terms
                .iter()
                .position(|&t| t == (a, a))
                .map_or(0.0, |k| sol[k]);
            let cross = terms
                .iter()
                .position(|&t| t == (0, a))
                .map_or(0.0, |k| sol[k]);
            beta[a] = diag.abs().sqrt() * if cross < 0.0 { -1.0 } else { 1.0 };
        }
        let mut x = SMatrix::<f64, 12, 1>::zeros();
        for a in 0..dim {
            x += vs[a] * beta[a];
        }
        candidates.push(x);
    }
    let mut best: Option<(f64, Isometry3)> = None;
    for x in candidates {
        let cc: Vec<Vector3<f64>> = (0..4).map(|k| ctrl_of(&x, k)).collect();
        let mut pc: Vec<Vector3<f64>> = alphas
            .iter()
            .map(|a| cc[0] * a[0] + cc[1] * a[1] + cc[2] * a[2] + cc[3] * a[3])
            .collect();
        if pc.iter().map(|p| p.z).sum::<f64>() < 0.0 {
            for p in &mut pc {
                *p = -*p;
            }
        }
        let Some(pose) = absolute_orientation(&pts, &pc) else {
            continue;
        };
        let err = normalized_error(&pose, object_points, normalized);
        if best.as_ref().is_none_or(|(e, _)| err < *e) {
            best = Some((err, pose));
        }
    }
    best.map(|(_, p)| p)
}

fn normalized_error(pose: &Isometry3, obj: &[Point3<f64>], nrm: &[Vector2<f64>]) -> f64 {
    obj.iter()
        .zip(nrm)
        .map(|(p, u)| {
            let q = pose * p;
            if q.z <= 0.0 {
                1e6
            } else {
                (Vector2::new(q.x / q.z, q.y / q.z) - u).norm_squared()
            }
        })
        .sum()
}

/// Closed-form start: homography for coplanar points, EPnP otherwise.
pub fn pnp_closed_form(
    object_points: &[Point3<f64>],
    normalized: &[Vector2<f64>],
) -> Option<(Isometry3, PnpInit)> {
    if plane_frame(object_points).is_some() {
        pnp_planar(object_points, normalized).map(|p| (p, PnpInit::Homography))
    } else {
        epnp(object_points, normalized).map(|p| (p, PnpInit::Epnp))
    }
}

/// Reprojection residuals of one pose (pixels), parameterised with [`pose_plus`].
struct PnpProblem<'a> {
    camera: &'a CameraModel,
    object: Vec<Point3<f64>>,
    image: Vec<Point2<f64>>,
}

/// Residual of a point behind the camera: large, so that LM rejects steps that go there.
pub(crate) const BEHIND_CAMERA_PX: f64 = 1.0e4;

pub(crate) fn push_reprojection(
    camera: &CameraModel,
    camera_from_target: &Isometry3,
    object: &[Point3<f64>],
    image: &[Point2<f64>],
    r: &mut Vec<f64>,
) {
    for (p, uv) in object.iter().zip(image) {
        match camera.project(&(camera_from_target * p)) {
            Some(q) => {
                r.push(q.x - uv.x);
                r.push(q.y - uv.y);
            }
            None => {
                r.push(BEHIND_CAMERA_PX);
                r.push(BEHIND_CAMERA_PX);
            }
        }
    }
}

impl Problem for PnpProblem<'_> {
    fn num_params(&self) -> usize {
        6
    }
    fn residuals(&self, x: &DVector<f64>, r: &mut Vec<f64>) {
        r.clear();
        let pose = unpack_pose(x.as_slice());
        push_reprojection(self.camera, &pose, &self.object, &self.image, r);
    }
    fn plus(&self, x: &DVector<f64>, delta: &DVector<f64>) -> DVector<f64> {
        let pose = pose_plus(&unpack_pose(x.as_slice()), delta.as_slice());
        let mut v = Vec::with_capacity(7);
        pack_pose(&pose, &mut v);
        DVector::from_vec(v)
    }
}

/// Levenberg–Marquardt refinement of a pose on the reprojection error (pixels, with the lens
/// distortion); returns the pose, the covariance of `[rotation, translation]` and the RMS.
pub fn refine_pnp(
    object_points: &[Point3<f64>],
    image_points: &[Point2<f64>],
    camera: &CameraModel,
    initial: &Isometry3,
) -> (Isometry3, Option<Matrix6<f64>>, f64) {
    let problem = PnpProblem {
        camera,
        object: object_points.to_vec(),
        image: image_points.to_vec(),
    };
    let mut x0 = Vec::with_capacity(7);
    pack_pose(initial, &mut x0);
    let opts = lm::Options {
        max_iterations: 200,
        ..lm::Options::default()
    };
    let report = lm::levenberg_marquardt(&problem, DVector::from_vec(x0), &opts);
    let pose = unpack_pose(report.x.as_slice());
    let cov = lm::covariance(&problem, &report).map(|c| Matrix6::from_iterator(c.iter().copied()));
    (pose, cov, report.rms() * std::f64::consts::SQRT_2)
}

/// Pixel reprojection errors of all points.
fn pixel_errors(
    camera: &CameraModel,
    pose: &Isometry3,
    object: &[Point3<f64>],
    image: &[Point2<f64>],
) -> Vec<f64> {
    object
        .iter()
        .zip(image)
        .map(|(p, uv)| match camera.project(&(pose * p)) {
            Some(q) => (q - uv).norm(),
            None => f64::INFINITY,
        })
        .collect()
}

/// Pose of a target from correspondences (see the module doc for the pipeline).
///
/// `rms_px` is the root mean square of the per-point pixel distances.
pub fn solve_pnp(
    object_points: &[Point3<f64>],
    image_points: &[Point2<f64>],
    camera: &CameraModel,
    options: &PnpOptions,
) -> Result<PnpResult, HandEyeError> {
    let n = object_points.len();
    if n != image_points.len() {
        return Err(HandEyeError::PnpInput(format!(
            "{n} object points but {} image points",
            image_points.len()
        )));
    }
    camera.validate().map_err(HandEyeError::PnpInput)?;
    if object_points
        .iter()
        .any(|p| !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()))
        || image_points
            .iter()
            .any(|p| !(p.x.is_finite() && p.y.is_finite()))
    {
        return Err(HandEyeError::PnpInput("non-finite coordinates".into()));
    }
    let planar = plane_frame(object_points).is_some();
    let min_points = if planar { 4 } else { 6 };
    if n < min_points {
        return Err(HandEyeError::PnpInput(format!(
            "{n} correspondences; a {} target needs at least {min_points}",
            if planar { "planar" } else { "non-planar" }
        )));
    }
    let mut normalized = Vec::with_capacity(n);
    for (k, uv) in image_points.iter().enumerate() {
        normalized.push(camera.pixel_to_normalized(*uv).ok_or_else(|| {
            HandEyeError::PnpInput(format!(
                "image point {k} ({:.2}, {:.2}) cannot be undistorted (the distortion folds there)",
                uv.x, uv.y
            ))
        })?);
    }
    let mut inliers = vec![true; n];
    let (start, init) = match &options.ransac {
        None => pnp_closed_form(object_points, &normalized).ok_or_else(|| {
            HandEyeError::PnpInput("closed-form PnP failed (degenerate points)".into())
        })?,
        Some(ro) => {
            let (pose, init, inl) = ransac(
                object_points,
                image_points,
                &normalized,
                camera,
                min_points,
                ro,
            )?;
            inliers = inl;
            (pose, init)
        }
    };
    let select = |mask: &[bool]| -> (Vec<Point3<f64>>, Vec<Point2<f64>>) {
        object_points
            .iter()
            .zip(image_points)
            .zip(mask)
            .filter(|(_, m)| **m)
            .map(|((o, i), _)| (*o, *i))
            .unzip()
    };
    let (obj, img) = select(&inliers);
    let (mut pose, mut cov, mut rms) = refine_pnp(&obj, &img, camera, &start);
    if let Some(ro) = &options.ransac {
        // Re-classify with the refined pose and refit once on the final inlier set.
        let errs = pixel_errors(camera, &pose, object_points, image_points);
        let new: Vec<bool> = errs.iter().map(|e| *e < ro.threshold_px).collect();
        if new != inliers && new.iter().filter(|v| **v).count() >= min_points {
            inliers = new;
            let (obj, img) = select(&inliers);
            (pose, cov, rms) = refine_pnp(&obj, &img, camera, &pose);
        }
    }
    if !rms.is_finite() {
        return Err(HandEyeError::PnpInput("refinement diverged".into()));
    }
    Ok(PnpResult {
        camera_from_target: pose,
        covariance: cov,
        rms_px: rms,
        inliers,
        init,
    })
}

fn ransac(
    object_points: &[Point3<f64>],
    image_points: &[Point2<f64>],
    normalized: &[Vector2<f64>],
    camera: &CameraModel,
    sample_size: usize,
    ro: &RansacOptions,
) -> Result<(Isometry3, PnpInit, Vec<bool>), HandEyeError> {
    let n = object_points.len();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(ro.seed);
    let mut best: Option<(usize, f64, Isometry3, PnpInit)> = None;
    let mut needed = ro.max_iterations;
    let mut it = 0;
    let mut sample = Vec::with_capacity(sample_size);
    while it < needed.min(ro.max_iterations) {
        it += 1;
        sample.clear();
        while sample.len() < sample_size {
            let k = rng.random_range(0..n);
            if !sample.contains(&k) {
                sample.push(k);
            }
        }
        let obj: Vec<Point3<f64>> = sample.iter().map(|&k| object_points[k]).collect();
        let nrm: Vec<Vector2<f64>> = sample.iter().map(|&k| normalized[k]).collect();
        let Some((pose, init)) = pnp_closed_form(&obj, &nrm) else {
            continue;
        };
        let errs = pixel_errors(camera, &pose, object_points, image_points);
        let count = errs.iter().filter(|e| **e < ro.threshold_px).count();
        let score: f64 = errs.iter().map(|e| e.min(ro.threshold_px).powi(2)).sum();
        let better = match &best {
            None => true,
            Some((c, s, _, _)) => count > *c || (count == *c && score < *s),
        };
        if better {
            best = Some((count, score, pose, init));
            let w = count as f64 / n as f64;
            let p_good = w.powi(sample_size as i32);
            needed = if p_good >= 1.0 - 1e-12 {
                it
            } else if p_good <= 1e-12 {
                ro.max_iterations
            } else {
                ((1.0 - ro.confidence).ln() / (1.0 - p_good).ln()).ceil() as usize
            };
        }
    }
    let Some((count, _, pose, init)) = best else {
        return Err(HandEyeError::PnpInput("RANSAC found no pose".into()));
    };
    if count < sample_size {
        return Err(HandEyeError::PnpInput(format!(
            "RANSAC: best pose has {count} inliers of {n} (threshold {} px)",
            ro.threshold_px
        )));
    }
    let errs = pixel_errors(camera, &pose, object_points, image_points);
    let inliers: Vec<bool> = errs.iter().map(|e| *e < ro.threshold_px).collect();
    Ok((pose, init, inliers))
}
