//! The camera behind an organized point cloud, recovered from the cloud itself.
//!
//! An organized cloud stores the point seen through pixel `(u, v)` at index `v * width + u`,
//! so every valid point is a correspondence `(u, v) <-> X` of a pinhole camera whose pose may be
//! anything (a cloud saved in the robot base frame still carries its sensor's raster). The 3x4
//! projection matrix `P ~ K [R | t]` is fitted by the normalized direct linear transform
//! (Hartley & Zisserman, *Multiple View Geometry*, 2nd ed., Alg. 7.1: points translated to
//! their centroid and scaled to mean distance `sqrt 2` (pixels) and `sqrt 3` (3-D) before the
//! homogeneous least-squares solve, which makes the linear system well conditioned), then split
//! into intrinsics and pose by an RQ decomposition of its left 3x3 block (ibid., Sec. 6.2.4).
//!
//! Everything is in `f64`; accumulation is sequential, so the fit is deterministic.

use nalgebra::{Matrix3, Matrix3x4, Matrix4, Point3, SMatrix, SymmetricEigen, Vector3, Vector4};
use partloc_core::camera::CameraModel;
use partloc_core::{Isometry3, Point3f, PointCloud};

/// Most correspondences one fit uses (an even sample of the valid pixels).
const MAX_FIT_POINTS: usize = 6000;

/// Fits `P` (3x4, up to scale) with `[u v 1]^T ~ P [X 1]^T` to at least 6 correspondences by
/// the normalized DLT. `None` when there are fewer than 6 pairs, the solution is not unique
/// (all points on a plane or a line) or a value is not finite.
pub fn fit_projection(pixels: &[[f64; 2]], points: &[Point3<f64>]) -> Option<Matrix3x4<f64>> {
    let n = pixels.len();
    if n < 6 || points.len() != n {
        return None;
    }
    if pixels
        .iter()
        .any(|p| !(p[0].is_finite() && p[1].is_finite()))
        || points
            .iter()
            .any(|p| !p.coords.iter().all(|c| c.is_finite()))
    {
        return None;
    }
    // Similarity normalizations (H&Z Sec. 4.4.4).
    let c2 = pixels
        .iter()
        .fold([0.0, 0.0], |a, p| [a[0] + p[0], a[1] + p[1]]);
    let c2 = [c2[0] / n as f64, c2[1] / n as f64];
    let d2 = pixels
        .iter()
        .map(|p| ((p[0] - c2[0]).powi(2) + (p[1] - c2[1]).powi(2)).sqrt())
        .sum::<f64>()
        / n as f64;
    let c3 = points
        .iter()
        .fold(Vector3::zeros(), |a: Vector3<f64>, p| a + p.coords)
        / n as f64;
    let d3 = points.iter().map(|p| (p.coords - c3).norm()).sum::<f64>() / n as f64;
    if !(d2 > 0.0 && d3 > 0.0) {
        return None;
    }
    let s2 = std::f64::consts::SQRT_2 / d2;
    let s3 = 3f64.sqrt() / d3;
    // Normal equations A^T A of the 2n x 12 DLT system, accumulated row by row.
    let mut ata = SMatrix::<f64, 12, 12>::zeros();
    for (px, pt) in pixels.iter().zip(points) {
        let u = (px[0] - c2[0]) * s2;
        let v = (px[1] - c2[1]) * s2;
        let x = (pt.coords - c3) * s3;
        let xh = [x.x, x.y, x.z, 1.0];
        // Row 1: [0, -X, v X]; row 2: [X, 0, -u X] (H&Z eq. 7.2).
        let mut r1 = [0.0f64; 12];
        let mut r2 = [0.0f64; 12];
        for k in 0..4 {
            r1[4 + k] = -xh[k];
            r1[8 + k] = v * xh[k];
            r2[k] = xh[k];
            r2[8 + k] = -u * xh[k];
        }
        for i in 0..12 {
            for j in i..12 {
                ata[(i, j)] += r1[i] * r1[j] + r2[i] * r2[j];
            }
        }
    }
    for i in 0..12 {
        for j in 0..i {
            ata[(i, j)] = ata[(j, i)];
        }
    }
    let eig = SymmetricEigen::new(ata);
    let mut order: Vec<usize> = (0..12).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    // A unique solution needs a one-dimensional null space: points on a plane or a line
    // leave (at least) a second eigenvalue at zero.
    let largest = eig.eigenvalues[order[11]];
    let second = eig.eigenvalues[order[1]];
    if second.is_nan() || second <= 1e-10 * largest {
        return None;
    }
    let p = eig.eigenvectors.column(order[0]);
    let pn = Matrix3x4::from_fn(|r, c| p[4 * r + c]);
    // Undo the normalizations: P = T2^-1 Pn T3.
    let t2_inv = Matrix3::new(1.0 / s2, 0.0, c2[0], 0.0, 1.0 / s2, c2[1], 0.0, 0.0, 1.0);
    let mut t3 = Matrix4::identity() * s3;
    t3[(3, 3)] = 1.0;
    for k in 0..3 {
        t3[(k, 3)] = -s3 * c3[k];
    }
    let out = t2_inv * pn * t3;
    out.iter().all(|v| v.is_finite()).then_some(out)
}

/// Pixel of `x` under `p`; `None` behind the camera's principal plane (or on it).
pub fn project(p: &Matrix3x4<f64>, x: &Point3<f64>) -> Option<[f64; 2]> {
    let h = p * Vector4::new(x.x, x.y, x.z, 1.0);
    (h.z.abs() > 1e-12).then(|| [h.x / h.z, h.y / h.z])
}

/// Intrinsics and pose of a projection matrix.
#[derive(Debug, Clone, PartialEq)]
pub struct DecomposedProjection {
    /// Upper-triangular K with positive diagonal and `K[2][2] = 1`.
    pub k: Matrix3<f64>,
    /// `camera_from_scene`: `[R | t]` with `P ~ K [R | t]`, the camera in front (`z > 0`) of
    /// the points that were fitted.
    pub camera_from_scene: Isometry3,
}

/// Splits `P` into `K [R | t]` by RQ decomposition of its left 3x3 block. The overall sign of
/// `P` is chosen so that `reference` (a fitted point) lies in front of the camera. `None` when
/// the block is singular.
pub fn decompose_projection(
    p: &Matrix3x4<f64>,
    reference: &Point3<f64>,
) -> Option<DecomposedProjection> {
    let mut p = *p;
    let m = p.fixed_view::<3, 3>(0, 0).into_owned();
    if m.determinant().abs() < 1e-300 || !m.determinant().is_finite() {
        return None;
    }
    // Depth sign: with det(M) > 0 the third row of P gives z up to a positive factor.
    if m.determinant() < 0.0 {
        p = -p;
    }
    let w = (p * Vector4::new(reference.x, reference.y, reference.z, 1.0)).z;
    if w < 0.0 {
        // A det(M) > 0 camera with the points behind it: flipping P would make det(M) < 0 and
        // R a reflection, so such a P is no camera looking at the points.
        return None;
    }
    let m = p.fixed_view::<3, 3>(0, 0).into_owned();
    let (k, r) = rq(&m)?;
    let scale = k[(2, 2)];
    let k_unit = k / scale;
    let t = k.try_inverse()? * p.column(3);
    let rot = nalgebra::Rotation3::from_matrix_unchecked(r);
    let q = nalgebra::UnitQuaternion::from_rotation_matrix(&rot);
    Some(DecomposedProjection {
        k: k_unit,
        camera_from_scene: Isometry3::from_parts(nalgebra::Translation3::from(t), q),
    })
}

/// RQ decomposition `m = K R` with K upper-triangular, positive diagonal, R orthonormal
/// (`det R = sign det m`), via QR of the row-reversed transpose.
fn rq(m: &Matrix3<f64>) -> Option<(Matrix3<f64>, Matrix3<f64>)> {
    // J (row reversal) is its own inverse. (J m)^T = Q' R'  =>  m = (J R'^T J)(J Q'^T).
    let j = Matrix3::new(0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0);
    let qr = (j * m).transpose().qr();
    let (q, r) = (qr.q(), qr.r());
    let mut k = j * r.transpose() * j;
    let mut rot = j * q.transpose();
    // Make the diagonal of K positive: K D, D R with D = diag(sign K_ii).
    for i in 0..3 {
        if k[(i, i)] < 0.0 {
            for row in 0..3 {
                k[(row, i)] = -k[(row, i)];
            }
            for col in 0..3 {
                rot[(i, col)] = -rot[(i, col)];
            }
        } else if k[(i, i)] == 0.0 {
            return None;
        }
    }
    Some((k, rot))
}

/// The pinhole camera of an organized cloud, see [`camera_of_organized_cloud`].
#[derive(Debug, Clone, PartialEq)]
pub struct FittedCamera {
    /// The projection matrix (pixels from scene points).
    pub projection: Matrix3x4<f64>,
    /// Intrinsics (`width x height` of the cloud's raster, no distortion; the fitted skew is
    /// in [`FittedCamera::skew`]).
    pub camera: CameraModel,
    /// `camera_from_scene`.
    pub camera_from_scene: Isometry3,
    /// `K[0][1]` of the decomposition (0 for a real sensor's raster), pixels.
    pub skew: f64,
    /// Median reprojection error of the sampled correspondences, pixels.
    pub median_error_px: f64,
    /// Correspondences used in the final fit.
    pub inliers: usize,
    /// Correspondences sampled.
    pub sampled: usize,
}

/// Fits the camera that recorded an organized cloud (`height > 1`): up to 6000 valid pixels,
/// sampled evenly, are fitted by [`fit_projection`]; those reprojecting more than
/// `max(3 median, 0.5 px)` away (flying pixels, a cloud that was edited) are dropped and the
/// fit repeated once. Points that are not finite or equal to `invalid` (a recorder's marker for
/// "no depth", e.g. the camera origin) are skipped, and so is any position that three or more
/// sampled pixels share (such a marker, unnamed). `None` for an unorganized cloud, fewer than
/// 100 valid points, or a degenerate fit.
pub fn camera_of_organized_cloud(
    cloud: &PointCloud,
    invalid: Option<Point3f>,
) -> Option<FittedCamera> {
    if !cloud.is_organized() || cloud.width * cloud.height != cloud.len() {
        return None;
    }
    let valid: Vec<usize> = (0..cloud.len())
        .filter(|&i| cloud.is_finite(i) && Some(cloud.points[i]) != invalid)
        .collect();
    if valid.len() < 100 {
        return None;
    }
    let step = valid.len().div_ceil(MAX_FIT_POINTS).max(1);
    let sample: Vec<usize> = valid.iter().copied().step_by(step).collect();
    // One 3-D position seen through several pixels is no camera ray: a "no depth" marker
    // that was not named (e.g. every invalid pixel written as the camera origin). Positions
    // repeated three times or more in the sample are dropped.
    let key = |i: usize| {
        let p = cloud.points[i];
        [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]
    };
    let mut keys: Vec<[u32; 3]> = sample.iter().map(|&i| key(i)).collect();
    keys.sort_unstable();
    let mut repeated: Vec<[u32; 3]> = keys
        .windows(3)
        .filter(|w| w[0] == w[2])
        .map(|w| w[0])
        .collect();
    repeated.dedup();
    let sample: Vec<usize> = sample
        .into_iter()
        .filter(|&i| repeated.binary_search(&key(i)).is_err())
        .collect();
    if sample.len() < 100 {
        return None;
    }
    let pix: Vec<[f64; 2]> = sample
        .iter()
        .map(|&i| [(i % cloud.width) as f64, (i / cloud.width) as f64])
        .collect();
    let pts: Vec<Point3<f64>> = sample
        .iter()
        .map(|&i| cloud.points[i].cast::<f64>())
        .collect();
    let errors = |p: &Matrix3x4<f64>| -> Vec<f64> {
        pix.iter()
            .zip(&pts)
            .map(|(uv, x)| {
                project(p, x).map_or(f64::INFINITY, |q| {
                    ((q[0] - uv[0]).powi(2) + (q[1] - uv[1]).powi(2)).sqrt()
                })
            })
            .collect()
    };
    let first = fit_projection(&pix, &pts)?;
    let e = errors(&first);
    let med = median(&e)?;
    let gate = (3.0 * med).max(0.5);
    let keep: Vec<usize> = (0..e.len()).filter(|&k| e[k] <= gate).collect();
    let p = if keep.len() < e.len() && keep.len() >= 6 {
        let kp: Vec<[f64; 2]> = keep.iter().map(|&k| pix[k]).collect();
        let kx: Vec<Point3<f64>> = keep.iter().map(|&k| pts[k]).collect();
        fit_projection(&kp, &kx)?
    } else {
        first
    };
    let e = errors(&p);
    let median_error_px = median(&e)?;
    let inliers = e.iter().filter(|&&v| v <= gate).count();
    let dec = decompose_projection(&p, &pts[pts.len() / 2])?;
    let k = dec.k;
    let camera = CameraModel::pinhole(
        cloud.width as u32,
        cloud.height as u32,
        k[(0, 0)],
        k[(1, 1)],
        k[(0, 2)],
        k[(1, 2)],
    );
    Some(FittedCamera {
        projection: p,
        camera,
        camera_from_scene: dec.camera_from_scene,
        skew: k[(0, 1)],
        median_error_px,
        inliers,
        sampled: pix.len(),
    })
}

fn median(v: &[f64]) -> Option<f64> {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| !x.is_nan()).collect();
    if s.is_empty() {
        return None;
    }
    s.sort_unstable_by(f64::total_cmp);
    Some(s[s.len() / 2])
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn truth() -> (CameraModel, Isometry3) {
        let cam = CameraModel::pinhole(640, 480, 615.0, 612.0, 321.5, 238.0);
        // A camera above a table looking down and forward, as in the robot base frame.
        let camera_from_scene = Isometry3::from_parts(
            nalgebra::Translation3::new(0.05, 0.2, 0.7),
            nalgebra::UnitQuaternion::from_euler_angles(2.3, 0.15, -1.4),
        );
        (cam, camera_from_scene)
    }

    /// An organized cloud of a bumpy surface seen by `cam`, in the scene frame.
    fn organized(cam: &CameraModel, camera_from_scene: &Isometry3, noise_m: f64) -> PointCloud {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        let scene_from_camera = camera_from_scene.inverse();
        let (w, h) = (cam.width as usize, cam.height as usize);
        let mut pts = Vec::with_capacity(w * h);
        for v in 0..h {
            for u in 0..w {
                let z = 0.6 + 0.2 * ((u as f64) / 90.0).sin() * ((v as f64) / 70.0).cos();
                let dir = Vector3::new(
                    (u as f64 - cam.cx) / cam.fx,
                    (v as f64 - cam.cy) / cam.fy,
                    1.0,
                );
                let dz = if noise_m > 0.0 {
                    noise_m * (rng.random::<f64>() * 2.0 - 1.0)
                } else {
                    0.0
                };
                // Depth noise moves the point along its pixel's ray.
                let pc = Point3::from(dir * (z + dz));
                if (u + 3 * v) % 11 == 0 {
                    pts.push(Point3f::new(f32::NAN, f32::NAN, f32::NAN));
                } else {
                    pts.push((scene_from_camera * pc).cast::<f32>());
                }
            }
        }
        let mut c = PointCloud::from_points(pts);
        c.width = w;
        c.height = h;
        c
    }

    #[test]
    fn dlt_recovers_an_exact_projection() {
        let (cam, pose) = truth();
        let p_true = cam.k_matrix() * pose.to_homogeneous().fixed_view::<3, 4>(0, 0);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(1);
        let pts: Vec<Point3<f64>> = (0..50)
            .map(|_| {
                let pc = Point3::new(
                    rng.random::<f64>() - 0.5,
                    rng.random::<f64>() - 0.5,
                    0.4 + rng.random::<f64>(),
                );
                pose.inverse() * pc
            })
            .collect();
        let pix: Vec<[f64; 2]> = pts.iter().map(|x| project(&p_true, x).unwrap()).collect();
        let p = fit_projection(&pix, &pts).unwrap();
        for (x, uv) in pts.iter().zip(&pix) {
            let q = project(&p, x).unwrap();
            assert!((q[0] - uv[0]).abs() < 1e-8 && (q[1] - uv[1]).abs() < 1e-8);
        }
        let d = decompose_projection(&p, &pts[0]).unwrap();
        assert!((d.k - cam.k_matrix()).abs().max() < 1e-7, "{}", d.k);
        let (rot_err, t_err) = partloc_core::transform::pose_error(&d.camera_from_scene, &pose);
        assert!(rot_err < 1e-9 && t_err < 1e-9, "{rot_err} {t_err}");
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]
        #[test]
        fn any_camera_is_recovered_from_exact_correspondences(
            f in 200.0f64..1500.0, aspect in 0.9f64..1.1, cx in 100.0f64..500.0,
            cy in 100.0f64..400.0, rx in -3.0f64..3.0, ry in -1.5f64..1.5, rz in -3.0f64..3.0,
            tx in -2.0f64..2.0, ty in -2.0f64..2.0, tz in -2.0f64..2.0, seed in 0u64..1000,
        ) {
            let k = Matrix3::new(f, 0.0, cx, 0.0, f * aspect, cy, 0.0, 0.0, 1.0);
            let pose = Isometry3::from_parts(
                nalgebra::Translation3::new(tx, ty, tz),
                nalgebra::UnitQuaternion::from_euler_angles(rx, ry, rz),
            );
            let p_true = k * pose.to_homogeneous().fixed_view::<3, 4>(0, 0);
            let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
            let pts: Vec<Point3<f64>> = (0..30)
                .map(|_| {
                    let pc = Point3::new(
                        rng.random::<f64>() - 0.5,
                        rng.random::<f64>() - 0.5,
                        0.3 + 2.0 * rng.random::<f64>(),
                    );
                    pose.inverse() * pc
                })
                .collect();
            let pix: Vec<[f64; 2]> = pts.iter().map(|x| project(&p_true, x).unwrap()).collect();
            let p = fit_projection(&pix, &pts).unwrap();
            let d = decompose_projection(&p, &pts[0]).unwrap();
            proptest::prop_assert!((d.k - k).abs().max() < 1e-6 * f, "{}", d.k);
            let (r, t) = partloc_core::transform::pose_error(&d.camera_from_scene, &pose);
            proptest::prop_assert!(r < 1e-8 && t < 1e-8, "{} {}", r, t);
        }
    }

    #[test]
    fn dlt_rejects_too_few_and_planar_points() {
        let pix = [[0.0, 0.0]; 5];
        let pts = [Point3::origin(); 5];
        assert!(fit_projection(&pix, &pts).is_none());
        // Coplanar points: the DLT has a 4-dimensional null space, no unique camera.
        let pts: Vec<Point3<f64>> = (0..20)
            .map(|i| Point3::new((i % 5) as f64, (i / 5) as f64, 0.0))
            .collect();
        let pix: Vec<[f64; 2]> = pts.iter().map(|p| [p.x * 10.0, p.y * 10.0]).collect();
        assert!(fit_projection(&pix, &pts).is_none());
    }

    #[test]
    fn organized_cloud_gives_back_its_camera() {
        let (cam, pose) = truth();
        let cloud = organized(&cam, &pose, 0.0);
        let fit = camera_of_organized_cloud(&cloud, None).unwrap();
        assert!(fit.median_error_px < 1e-3, "{}", fit.median_error_px);
        assert!((fit.camera.fx - cam.fx).abs() < 1e-2, "{:?}", fit.camera);
        assert!((fit.camera.cy - cam.cy).abs() < 1e-2, "{:?}", fit.camera);
        assert!(fit.skew.abs() < 1e-3);
        let (r, t) = partloc_core::transform::pose_error(&fit.camera_from_scene, &pose);
        assert!(r < 1e-5 && t < 1e-5, "{r} {t}");
        assert!(camera_of_organized_cloud(&cloud.remove_non_finite(), None).is_none());
        // Invalid pixels written as one marker point (the camera origin in the scene frame,
        // as the thesis recorder did) are recognized without being named.
        let mut marked = cloud.clone();
        let origin = pose.inverse() * Point3::origin();
        for p in marked.points.iter_mut().filter(|p| !p.x.is_finite()) {
            *p = origin.cast::<f32>();
        }
        let fit = camera_of_organized_cloud(&marked, None).unwrap();
        assert!(fit.median_error_px < 1e-3, "{}", fit.median_error_px);
    }

    #[test]
    fn organized_cloud_with_depth_noise_fits_within_the_noise() {
        // +-2 mm depth noise at 0.6 m moves a point along its own ray only, so the pixel
        // correspondences stay exact in direction; the fit is then within a few hundredths of
        // a pixel and K within a fraction of a percent.
        let (cam, pose) = truth();
        let cloud = organized(&cam, &pose, 0.002);
        let fit = camera_of_organized_cloud(&cloud, None).unwrap();
        assert!(fit.median_error_px < 0.05, "{}", fit.median_error_px);
        assert!(
            (fit.camera.fx / cam.fx - 1.0).abs() < 5e-3,
            "{:?}",
            fit.camera
        );
        assert!((fit.camera.cx - cam.cx).abs() < 2.0, "{:?}", fit.camera);
        let (r, t) = partloc_core::transform::pose_error(&fit.camera_from_scene, &pose);
        assert!(r < 5e-3 && t < 5e-3, "{r} {t}");
    }

    #[test]
    fn pixel_noise_is_averaged_out() {
        // Correspondences with +-0.5 px uniform pixel noise (sigma ~0.29 px): 600 points give
        // K within ~1 px and reprojection of noise-free points within ~0.3 px.
        let (cam, pose) = truth();
        let p_true = cam.k_matrix() * pose.to_homogeneous().fixed_view::<3, 4>(0, 0);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(9);
        let pts: Vec<Point3<f64>> = (0..600)
            .map(|_| {
                let pc = Point3::new(
                    rng.random::<f64>() * 0.8 - 0.4,
                    rng.random::<f64>() * 0.6 - 0.3,
                    0.5 + 0.5 * rng.random::<f64>(),
                );
                pose.inverse() * pc
            })
            .collect();
        let pix: Vec<[f64; 2]> = pts
            .iter()
            .map(|x| {
                let q = project(&p_true, x).unwrap();
                [
                    q[0] + rng.random::<f64>() - 0.5,
                    q[1] + rng.random::<f64>() - 0.5,
                ]
            })
            .collect();
        let p = fit_projection(&pix, &pts).unwrap();
        let worst = pts
            .iter()
            .map(|x| {
                let (a, b) = (project(&p, x).unwrap(), project(&p_true, x).unwrap());
                ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
            })
            .fold(0.0f64, f64::max);
        assert!(worst < 0.3, "{worst}");
        let d = decompose_projection(&p, &pts[0]).unwrap();
        assert!((d.k[(0, 0)] - cam.fx).abs() < 3.0, "{}", d.k);
    }
}
