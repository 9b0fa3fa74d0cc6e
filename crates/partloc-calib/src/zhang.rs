//! Closed-form initialisation: plane-to-image homographies and Zhang's method.
//!
//! Z. Zhang, "A flexible new technique for camera calibration", IEEE TPAMI 22(11), 2000:
//! every view of the plane gives a homography `H = lambda K [r1 r2 t]`; the orthonormality of
//! `r1`, `r2` gives two linear constraints `h1^T B h2 = 0`, `h1^T B h1 = h2^T B h2` on the image of
//! the absolute conic `B = K^-T K^-1` (Zhang's eq. 3-4, 8-9). partloc assumes zero skew, so `B12`
//! is dropped and two non-parallel views suffice. The closed-form intrinsics follow Zhang's
//! Appendix B with `gamma = 0`; the poses follow his eq. 11, orthonormalised by SVD.

use nalgebra::{DMatrix, Isometry3, Matrix3, Point2, Translation3, UnitQuaternion, Vector3};
use partloc_core::transform::project_to_rotation;

/// Hartley normalisation of 2D points: centroid to the origin, mean distance sqrt(2).
fn normalisation(pts: &[Point2<f64>]) -> Matrix3<f64> {
    let n = pts.len().max(1) as f64;
    let (mut mx, mut my) = (0.0, 0.0);
    for p in pts {
        mx += p.x;
        my += p.y;
    }
    mx /= n;
    my /= n;
    let mut d = 0.0;
    for p in pts {
        d += ((p.x - mx).powi(2) + (p.y - my).powi(2)).sqrt();
    }
    d /= n;
    let s = if d > 1e-12 {
        std::f64::consts::SQRT_2 / d
    } else {
        1.0
    };
    Matrix3::new(s, 0.0, -s * mx, 0.0, s, -s * my, 0.0, 0.0, 1.0)
}

/// The homography mapping plane points `(x, y)` to pixels, by the normalised DLT (Hartley &
/// Zisserman, *Multiple View Geometry*, 2nd ed., Alg. 4.2). `None` for fewer than 4 points or a
/// degenerate configuration. Scaled so that `H[(2, 2)] = 1` where possible.
pub fn homography(plane: &[Point2<f64>], image: &[Point2<f64>]) -> Option<Matrix3<f64>> {
    if plane.len() < 4 || plane.len() != image.len() {
        return None;
    }
    let tp = normalisation(plane);
    let ti = normalisation(image);
    let n = plane.len();
    let mut a = DMatrix::<f64>::zeros(2 * n, 9);
    for k in 0..n {
        let p = tp * plane[k].to_homogeneous();
        let q = ti * image[k].to_homogeneous();
        let (x, y) = (p.x / p.z, p.y / p.z);
        let (u, v) = (q.x / q.z, q.y / q.z);
        let r0 = [-x, -y, -1.0, 0.0, 0.0, 0.0, u * x, u * y, u];
        let r1 = [0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v];
        for c in 0..9 {
            a[(2 * k, c)] = r0[c];
            a[(2 * k + 1, c)] = r1[c];
        }
    }
    let h = smallest_right_singular_vector(&a)?;
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let hm = ti.try_inverse()? * hn * tp;
    let s = hm[(2, 2)];
    let hm = if s.abs() > 1e-12 { hm / s } else { hm };
    hm.iter().all(|v| v.is_finite()).then_some(hm)
}

/// Right singular vector of the smallest singular value (via the eigen-decomposition of `A^T A`,
/// which is small here).
fn smallest_right_singular_vector(a: &DMatrix<f64>) -> Option<Vec<f64>> {
    let ata = a.tr_mul(a);
    let eig = ata.symmetric_eigen();
    let (imin, _) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .min_by(|x, y| x.1.total_cmp(y.1))?;
    Some(eig.eigenvectors.column(imin).iter().copied().collect())
}

/// Zhang's closed-form intrinsics `(fx, fy, cx, cy)` from homographies (zero skew).
///
/// The homographies are first expressed in a normalised pixel frame (`(u - w/2) / s`,
/// `(v - h/2) / s`, `s = (w + h) / 2`) for conditioning. Returns `None` when the constraints do
/// not determine a positive-definite conic (too few or parallel views, or heavy noise).
pub fn zhang_intrinsics(
    homographies: &[Matrix3<f64>],
    width: f64,
    height: f64,
) -> Option<(f64, f64, f64, f64)> {
    if homographies.len() < 2 {
        return None;
    }
    let s = 0.5 * (width + height);
    let n = Matrix3::new(
        1.0 / s,
        0.0,
        -0.5 * width / s,
        0.0,
        1.0 / s,
        -0.5 * height / s,
        0.0,
        0.0,
        1.0,
    );
    // Unknowns b = (B11, B22, B13, B23, B33) (B12 = 0 for zero skew).
    let vij = |h: &Matrix3<f64>, i: usize, j: usize| -> [f64; 5] {
        let (hi, hj) = (h.column(i), h.column(j));
        [
            hi[0] * hj[0],
            hi[1] * hj[1],
            hi[2] * hj[0] + hi[0] * hj[2],
            hi[2] * hj[1] + hi[1] * hj[2],
            hi[2] * hj[2],
        ]
    };
    let m = homographies.len();
    let mut v = DMatrix::<f64>::zeros(2 * m, 5);
    for (k, h) in homographies.iter().enumerate() {
        let hn = n * h;
        let hn = hn / hn.norm();
        let v12 = vij(&hn, 0, 1);
        let v11 = vij(&hn, 0, 0);
        let v22 = vij(&hn, 1, 1);
        for c in 0..5 {
            v[(2 * k, c)] = v12[c];
            v[(2 * k + 1, c)] = v11[c] - v22[c];
        }
    }
    let b = smallest_right_singular_vector(&v)?;
    let (mut b11, mut b22, mut b13, mut b23, mut b33) = (b[0], b[1], b[2], b[3], b[4]);
    if b11 < 0.0 {
        b11 = -b11;
        b22 = -b22;
        b13 = -b13;
        b23 = -b23;
        b33 = -b33;
    }
    if b11 <= 0.0 || b22 <= 0.0 {
        return None;
    }
    let v0 = -b23 / b22;
    let lambda = b33 - b13 * b13 / b11 + v0 * b23;
    let alpha2 = lambda / b11;
    let beta2 = lambda / b22;
    if alpha2 <= 0.0 || beta2 <= 0.0 || !alpha2.is_finite() || !beta2.is_finite() {
        return None;
    }
    let u0 = -b13 * alpha2 / lambda;
    // Back from the normalised frame.
    let fx = alpha2.sqrt() * s;
    let fy = beta2.sqrt() * s;
    let cx = u0 * s + 0.5 * width;
    let cy = v0 * s + 0.5 * height;
    [fx, fy, cx, cy]
        .iter()
        .all(|x| x.is_finite())
        .then_some((fx, fy, cx, cy))
}

/// Focal lengths with the principal point held at `(cx, cy)` (the image centre in practice):
/// Zhang's two constraints per view become linear in `1/fx^2` and `1/fy^2`. The fallback for
/// views that do not determine the principal point (the strategy of OpenCV's initialisation).
pub fn focal_with_principal_point(
    homographies: &[Matrix3<f64>],
    cx: f64,
    cy: f64,
) -> Option<(f64, f64)> {
    let t = Matrix3::new(1.0, 0.0, -cx, 0.0, 1.0, -cy, 0.0, 0.0, 1.0);
    let mut ata = nalgebra::Matrix2::<f64>::zeros();
    let mut atb = nalgebra::Vector2::<f64>::zeros();
    for h in homographies {
        let h = t * h;
        let h = h / h.norm();
        let (h1, h2) = (h.column(0), h.column(1));
        // h1^T B h2 = 0 and h1^T B h1 - h2^T B h2 = 0 with B = diag(a, b, 1), a = 1/fx^2.
        let rows = [
            ([h1[0] * h2[0], h1[1] * h2[1]], -h1[2] * h2[2]),
            (
                [h1[0] * h1[0] - h2[0] * h2[0], h1[1] * h1[1] - h2[1] * h2[1]],
                -(h1[2] * h1[2] - h2[2] * h2[2]),
            ),
        ];
        for (a, b) in rows {
            let a = nalgebra::Vector2::new(a[0], a[1]);
            ata += a * a.transpose();
            atb += a * b;
        }
    }
    let x = ata.try_inverse()? * atb;
    if x[0] <= 0.0 || x[1] <= 0.0 {
        return None;
    }
    Some((1.0 / x[0].sqrt(), 1.0 / x[1].sqrt()))
}

/// `camera_from_board` from a homography and the camera matrix (Zhang's eq. 11), with the
/// rotation projected onto SO(3) and the board in front of the camera.
pub fn pose_from_homography(h: &Matrix3<f64>, k: &Matrix3<f64>) -> Option<Isometry3<f64>> {
    let kinv = k.try_inverse()?;
    let m = kinv * h;
    let (c1, c2, c3) = (
        m.column(0).into_owned(),
        m.column(1).into_owned(),
        m.column(2).into_owned(),
    );
    let mut lambda = 2.0 / (c1.norm() + c2.norm());
    if !lambda.is_finite() {
        return None;
    }
    if c3.z * lambda < 0.0 {
        lambda = -lambda;
    }
    let r1 = c1 * lambda;
    let r2 = c2 * lambda;
    let r3 = r1.cross(&r2);
    let r = Matrix3::from_columns(&[r1, r2, r3]);
    let rot = project_to_rotation(&r);
    let t: Vector3<f64> = c3 * lambda;
    Some(Isometry3::from_parts(
        Translation3::from(t),
        UnitQuaternion::from_rotation_matrix(&rot),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn k() -> Matrix3<f64> {
        Matrix3::new(600.0, 0.0, 320.0, 0.0, 610.0, 240.0, 0.0, 0.0, 1.0)
    }

    fn project(k: &Matrix3<f64>, pose: &Isometry3<f64>, p: &Point2<f64>) -> Point2<f64> {
        let pc = pose * nalgebra::Point3::new(p.x, p.y, 0.0);
        let q = k * pc.coords;
        Point2::new(q.x / q.z, q.y / q.z)
    }

    fn grid() -> Vec<Point2<f64>> {
        (0..9)
            .flat_map(|r| (0..8).map(move |c| Point2::new(c as f64 * 0.02, r as f64 * 0.02)))
            .collect()
    }

    fn pose(a: f64, b: f64, c: f64, z: f64) -> Isometry3<f64> {
        Isometry3::new(Vector3::new(-0.07, -0.08, z), Vector3::new(a, b, c))
    }

    proptest! {
        #[test]
        fn homography_is_exact_on_noise_free_points(a in -0.6f64..0.6, b in -0.6f64..0.6,
                                                    c in -3.0f64..3.0, z in 0.3f64..1.5) {
            let g = grid();
            let ps = pose(a, b, c, z);
            let img: Vec<Point2<f64>> = g.iter().map(|p| project(&k(), &ps, p)).collect();
            let h = homography(&g, &img).unwrap();
            for (p, q) in g.iter().zip(&img) {
                let m = h * p.to_homogeneous();
                let e = ((m.x / m.z - q.x).powi(2) + (m.y / m.z - q.y).powi(2)).sqrt();
                prop_assert!(e < 1e-6, "{}", e);
            }
        }

        #[test]
        fn zhang_recovers_camera_from_noise_free_views(a in 0.2f64..0.6, b in 0.2f64..0.6,
                                                       c in -1.0f64..1.0) {
            let g = grid();
            let poses = [pose(a, 0.1, c, 0.5), pose(-0.1, b, -c, 0.6), pose(-a, -b, 0.3, 0.7)];
            let hs: Vec<Matrix3<f64>> = poses
                .iter()
                .map(|ps| {
                    let img: Vec<Point2<f64>> = g.iter().map(|p| project(&k(), ps, p)).collect();
                    homography(&g, &img).unwrap()
                })
                .collect();
            let (fx, fy, cx, cy) = zhang_intrinsics(&hs, 640.0, 480.0).unwrap();
            prop_assert!((fx - 600.0).abs() < 1e-6 * 600.0, "fx {}", fx);
            prop_assert!((fy - 610.0).abs() < 1e-6 * 610.0, "fy {}", fy);
            prop_assert!((cx - 320.0).abs() < 1e-6 * 320.0, "cx {}", cx);
            prop_assert!((cy - 240.0).abs() < 1e-6 * 240.0, "cy {}", cy);
            for (h, ps) in hs.iter().zip(&poses) {
                let est = pose_from_homography(h, &k()).unwrap();
                let (ang, dist) = partloc_core::transform::pose_error(&est, ps);
                prop_assert!(ang < 1e-6 && dist < 1e-6, "{} {}", ang, dist);
            }
            let (fx2, fy2) = focal_with_principal_point(&hs, 320.0, 240.0).unwrap();
            prop_assert!((fx2 - 600.0).abs() < 1e-6 * 600.0 && (fy2 - 610.0).abs() < 1e-6 * 610.0);
        }
    }
}
