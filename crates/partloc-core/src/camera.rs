//! Pinhole cameras with OpenCV-compatible lens distortion.
//!
//! Frame: optical, x right, y down, z forward. Pixel centres are at integer coordinates (OpenCV's
//! convention: the top-left pixel's centre is (0, 0)).
//!
//! Distortion of a normalized point `(x, y)` (`x = X/Z`, `y = Y/Z`), with `r2 = x^2 + y^2`:
//! ```text
//! radial = (1 + k1 r2 + k2 r2^2 + k3 r2^3) / (1 + k4 r2 + k5 r2^2 + k6 r2^3)
//! x_d = x radial + 2 p1 x y + p2 (r2 + 2 x^2)
//! y_d = y radial + p1 (r2 + 2 y^2) + 2 p2 x y
//! u = fx x_d + cx,  v = fy y_d + cy
//! ```
//! Coefficient order is OpenCV's `k1 k2 p1 p2 k3 k4 k5 k6`.

use nalgebra::{Matrix2, Point2, Point3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Lens distortion model (ROS `distortion_model` names).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DistortionModel {
    /// No distortion.
    None,
    /// Brown–Conrady with `k1 k2 p1 p2 k3` (ROS `plumb_bob`).
    PlumbBob,
    /// OpenCV's rational model `k1 k2 p1 p2 k3 k4 k5 k6` (ROS `rational_polynomial`).
    RationalPolynomial,
}

impl DistortionModel {
    /// Number of coefficients the model uses.
    pub fn num_coefficients(self) -> usize {
        match self {
            DistortionModel::None => 0,
            DistortionModel::PlumbBob => 5,
            DistortionModel::RationalPolynomial => 8,
        }
    }

    /// The ROS name.
    pub fn ros_name(self) -> &'static str {
        match self {
            DistortionModel::None => "none",
            DistortionModel::PlumbBob => "plumb_bob",
            DistortionModel::RationalPolynomial => "rational_polynomial",
        }
    }
}

/// Intrinsics of a pinhole camera with distortion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraModel {
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Focal length in x, pixels.
    pub fx: f64,
    /// Focal length in y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
    /// Distortion model.
    pub model: DistortionModel,
    /// Coefficients in OpenCV order (`model.num_coefficients()` of them; missing ones are 0).
    pub distortion: Vec<f64>,
}

impl CameraModel {
    /// A camera without distortion.
    pub fn pinhole(width: u32, height: u32, fx: f64, fy: f64, cx: f64, cy: f64) -> Self {
        CameraModel {
            width,
            height,
            fx,
            fy,
            cx,
            cy,
            model: DistortionModel::None,
            distortion: Vec::new(),
        }
    }

    /// The 3x3 camera matrix K.
    pub fn k_matrix(&self) -> nalgebra::Matrix3<f64> {
        nalgebra::Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    /// Coefficient `i` in OpenCV order, 0 when absent.
    fn coef(&self, i: usize) -> f64 {
        self.distortion.get(i).copied().unwrap_or(0.0)
    }

    /// Checks focal lengths, principal point and coefficient count.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.fx.is_finite() && self.fx > 0.0 && self.fy.is_finite() && self.fy > 0.0) {
            return Err(format!(
                "focal lengths must be positive (fx {}, fy {})",
                self.fx, self.fy
            ));
        }
        if !(self.cx.is_finite() && self.cy.is_finite()) {
            return Err("principal point is not finite".into());
        }
        if self.distortion.len() > self.model.num_coefficients()
            && self.model != DistortionModel::None
        {
            return Err(format!(
                "{} distortion coefficients for model {} (at most {})",
                self.distortion.len(),
                self.model.ros_name(),
                self.model.num_coefficients()
            ));
        }
        if self.distortion.iter().any(|v| !v.is_finite()) {
            return Err("distortion coefficients are not finite".into());
        }
        Ok(())
    }

    /// Applies distortion to a normalized point.
    pub fn distort(&self, p: Vector2<f64>) -> Vector2<f64> {
        if self.model == DistortionModel::None {
            return p;
        }
        let (x, y) = (p.x, p.y);
        let (k1, k2, p1, p2, k3) = (
            self.coef(0),
            self.coef(1),
            self.coef(2),
            self.coef(3),
            self.coef(4),
        );
        let (k4, k5, k6) = (self.coef(5), self.coef(6), self.coef(7));
        let r2 = x * x + y * y;
        let r4 = r2 * r2;
        let r6 = r4 * r2;
        let radial = (1.0 + k1 * r2 + k2 * r4 + k3 * r6) / (1.0 + k4 * r2 + k5 * r4 + k6 * r6);
        Vector2::new(
            x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
        )
    }

    /// Jacobian of [`CameraModel::distort`] with respect to the normalized point.
    pub fn distort_jacobian(&self, p: Vector2<f64>) -> Matrix2<f64> {
        if self.model == DistortionModel::None {
            return Matrix2::identity();
        }
        let (x, y) = (p.x, p.y);
        let (k1, k2, p1, p2, k3) = (
            self.coef(0),
            self.coef(1),
            self.coef(2),
            self.coef(3),
            self.coef(4),
        );
        let (k4, k5, k6) = (self.coef(5), self.coef(6), self.coef(7));
        let r2 = x * x + y * y;
        let r4 = r2 * r2;
        let r6 = r4 * r2;
        let num = 1.0 + k1 * r2 + k2 * r4 + k3 * r6;
        let den = 1.0 + k4 * r2 + k5 * r4 + k6 * r6;
        let dnum = k1 + 2.0 * k2 * r2 + 3.0 * k3 * r4; // d num / d r2
        let dden = k4 + 2.0 * k5 * r2 + 3.0 * k6 * r4;
        let radial = num / den;
        let dradial = (dnum * den - num * dden) / (den * den); // d radial / d r2
        // d r2/dx = 2x, d r2/dy = 2y
        let dxd_dx = radial + x * dradial * 2.0 * x + 2.0 * p1 * y + p2 * (2.0 * x + 4.0 * x);
        let dxd_dy = x * dradial * 2.0 * y + 2.0 * p1 * x + p2 * 2.0 * y;
        let dyd_dx = y * dradial * 2.0 * x + p1 * 2.0 * x + 2.0 * p2 * y;
        let dyd_dy = radial + y * dradial * 2.0 * y + p1 * (2.0 * y + 4.0 * y) + 2.0 * p2 * x;
        Matrix2::new(dxd_dx, dxd_dy, dyd_dx, dyd_dy)
    }

    /// Inverts the distortion by Gauss–Newton from the distorted point (converges to 1e-15 in
    /// normalized units inside the image for realistic lenses). Returns `None` when it does not
    /// converge (the distortion folds there).
    pub fn undistort(&self, pd: Vector2<f64>) -> Option<Vector2<f64>> {
        if self.model == DistortionModel::None {
            return Some(pd);
        }
        let mut p = pd;
        for _ in 0..50 {
            let r = self.distort(p) - pd;
            if r.norm() < 1e-15 {
                return Some(p);
            }
            let j = self.distort_jacobian(p);
            let step = j.try_inverse()? * r;
            p -= step;
            if !p.x.is_finite() || !p.y.is_finite() {
                return None;
            }
        }
        let r = self.distort(p) - pd;
        (r.norm() < 1e-10).then_some(p)
    }

    /// Normalized (undistorted) coordinates to pixel.
    pub fn normalized_to_pixel(&self, p: Vector2<f64>) -> Point2<f64> {
        let d = self.distort(p);
        Point2::new(self.fx * d.x + self.cx, self.fy * d.y + self.cy)
    }

    /// Pixel to normalized (undistorted) coordinates.
    pub fn pixel_to_normalized(&self, uv: Point2<f64>) -> Option<Vector2<f64>> {
        let pd = Vector2::new((uv.x - self.cx) / self.fx, (uv.y - self.cy) / self.fy);
        self.undistort(pd)
    }

    /// Projects a point in the camera frame; `None` behind the camera.
    pub fn project(&self, p: &Point3<f64>) -> Option<Point2<f64>> {
        if p.z <= 0.0 || !p.z.is_finite() {
            return None;
        }
        Some(self.normalized_to_pixel(Vector2::new(p.x / p.z, p.y / p.z)))
    }

    /// The viewing ray of a pixel, as the point on it at depth `z = 1`.
    pub fn unproject(&self, uv: Point2<f64>) -> Option<Vector3<f64>> {
        self.pixel_to_normalized(uv)
            .map(|n| Vector3::new(n.x, n.y, 1.0))
    }

    /// Checks that the distortion is invertible over the image: the radial mapping must grow
    /// monotonically from the centre to the farthest image corner. Returns the normalized radius
    /// where it folds, if it does.
    pub fn distortion_fold_radius(&self) -> Option<f64> {
        if self.model == DistortionModel::None {
            return None;
        }
        // The farthest image corner, undistorted by the linear part only, with a 20 % margin.
        let corners = [
            (0.0, 0.0),
            (self.width as f64, 0.0),
            (0.0, self.height as f64),
            (self.width as f64, self.height as f64),
        ];
        let rmax = corners
            .iter()
            .map(|&(u, v)| {
                let x = (u - self.cx) / self.fx;
                let y = (v - self.cy) / self.fy;
                (x * x + y * y).sqrt()
            })
            .fold(0.0, f64::max)
            * 1.2;
        let steps = 2000;
        for dir in 0..16 {
            let a = dir as f64 * std::f64::consts::PI / 8.0;
            let (c, s) = (a.cos(), a.sin());
            let mut prev = 0.0;
            for i in 1..=steps {
                let r = rmax * i as f64 / steps as f64;
                let d = self.distort(Vector2::new(r * c, r * s));
                let rd = d.dot(&Vector2::new(c, s));
                if rd <= prev {
                    return Some(r);
                }
                prev = rd;
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn d415_like() -> CameraModel {
        CameraModel {
            width: 640,
            height: 480,
            fx: 615.0,
            fy: 614.0,
            cx: 322.0,
            cy: 238.0,
            model: DistortionModel::PlumbBob,
            distortion: vec![0.1, -0.22, 0.003, -0.002, 0.05],
        }
    }

    proptest! {
        #[test]
        fn distort_undistort_round_trip(u in 0.0f64..640.0, v in 0.0f64..480.0) {
            let cam = d415_like();
            let n = cam.pixel_to_normalized(Point2::new(u, v)).unwrap();
            let back = cam.normalized_to_pixel(n);
            prop_assert!((back.x - u).abs() < 1e-9 && (back.y - v).abs() < 1e-9);
        }

        #[test]
        fn project_unproject_round_trip(u in 0.0f64..640.0, v in 0.0f64..480.0, z in 0.2f64..3.0) {
            let cam = d415_like();
            let ray = cam.unproject(Point2::new(u, v)).unwrap();
            let p = Point3::from(ray * z);
            let uv = cam.project(&p).unwrap();
            prop_assert!((uv.x - u).abs() < 1e-9 && (uv.y - v).abs() < 1e-9);
        }

        #[test]
        fn jacobian_matches_finite_differences(x in -0.6f64..0.6, y in -0.5f64..0.5) {
            let mut cam = d415_like();
            cam.model = DistortionModel::RationalPolynomial;
            cam.distortion = vec![0.1, -0.2, 0.003, -0.002, 0.05, 0.01, -0.02, 0.03];
            let p = Vector2::new(x, y);
            let j = cam.distort_jacobian(p);
            let h = 1e-6;
            for k in 0..2 {
                let mut dp = Vector2::zeros();
                dp[k] = h;
                let fd = (cam.distort(p + dp) - cam.distort(p - dp)) / (2.0 * h);
                prop_assert!((fd - j.column(k)).norm() < 1e-7);
            }
        }
    }

    #[test]
    fn realistic_lens_does_not_fold() {
        assert_eq!(d415_like().distortion_fold_radius(), None);
    }

    #[test]
    fn strong_barrel_folds() {
        let mut cam = d415_like();
        cam.distortion = vec![-0.9, 0.0, 0.0, 0.0, 0.0];
        assert!(cam.distortion_fold_radius().is_some());
    }
}
