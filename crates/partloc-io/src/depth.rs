//! Depth images (16-bit PNG) to organized clouds.
//!
//! A depth pixel holds the distance along the optical axis (`z`, as RealSense, Kinect and the
//! BOP datasets store it) in sensor units; `depth_scale_m` converts it to metres (0.001 for
//! millimetre depth). The point of pixel `(u, v)` is `z * ray(u, v)`, where `ray` is the viewing
//! ray through the pixel centre at `z = 1`, from [`CameraModel::unproject`] (so lens distortion
//! is undone). Reading the PNG itself is [`crate::image::read_depth_png`].

use nalgebra::{Point2, Vector3};
use partloc_core::PointCloud;
use partloc_core::camera::CameraModel;
use partloc_core::image::{DepthImage, RgbImage};
use partloc_core::{Point3f, Vector3f};

/// Why a depth image cannot be turned into a cloud.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DepthError {
    /// An image does not have the camera's size (or its pixel count does not match its size).
    #[error("{what} is {found_width} x {found_height}, expected {width} x {height}")]
    SizeMismatch {
        /// Which image.
        what: &'static str,
        /// Expected columns.
        width: usize,
        /// Expected rows.
        height: usize,
        /// Found columns.
        found_width: usize,
        /// Found rows.
        found_height: usize,
    },
    /// The depth scale is not a positive finite number.
    #[error("depth scale {0} m per unit must be positive and finite")]
    InvalidScale(f64),
    /// The camera model is invalid.
    #[error("invalid camera model: {0}")]
    InvalidCamera(String),
}

/// Precomputed viewing rays of every pixel of a camera, for converting many depth frames.
#[derive(Debug, Clone)]
pub struct DepthProjector {
    width: usize,
    height: usize,
    /// Ray at `z = 1` per pixel, row-major; NaN where the distortion cannot be inverted.
    rays: Vec<Vector3f>,
}

impl DepthProjector {
    /// Computes the ray through every pixel centre of `camera`.
    pub fn new(camera: &CameraModel) -> Result<Self, DepthError> {
        camera.validate().map_err(DepthError::InvalidCamera)?;
        let (width, height) = (camera.width as usize, camera.height as usize);
        let mut rays = Vec::with_capacity(width * height);
        for v in 0..height {
            for u in 0..width {
                let ray = camera
                    .unproject(Point2::new(u as f64, v as f64))
                    .unwrap_or(Vector3::new(f64::NAN, f64::NAN, f64::NAN));
                rays.push(ray.cast::<f32>());
            }
        }
        Ok(DepthProjector {
            width,
            height,
            rays,
        })
    }

    /// The viewing ray (at `z = 1`) of pixel `(u, v)`; NaN where the distortion folds.
    pub fn ray(&self, u: usize, v: usize) -> Option<Vector3f> {
        (u < self.width && v < self.height).then(|| self.rays[v * self.width + u])
    }

    /// Converts a depth image (and optionally the registered colour image) to an organized
    /// cloud in the camera optical frame; pixels with depth 0 become NaN points.
    pub fn cloud(
        &self,
        depth: &DepthImage,
        depth_scale_m: f64,
        rgb: Option<&RgbImage>,
    ) -> Result<PointCloud, DepthError> {
        if !(depth_scale_m.is_finite() && depth_scale_m > 0.0) {
            return Err(DepthError::InvalidScale(depth_scale_m));
        }
        let mismatch = |what, w: usize, h: usize| DepthError::SizeMismatch {
            what,
            width: self.width,
            height: self.height,
            found_width: w,
            found_height: h,
        };
        let n = self.width * self.height;
        if depth.width != self.width || depth.height != self.height || depth.data.len() != n {
            return Err(mismatch("depth image", depth.width, depth.height));
        }
        if let Some(c) = rgb
            && (c.width != self.width || c.height != self.height || c.data.len() != n)
        {
            return Err(mismatch("colour image", c.width, c.height));
        }
        let nan = Point3f::new(f32::NAN, f32::NAN, f32::NAN);
        let points = depth
            .data
            .iter()
            .zip(&self.rays)
            .map(|(&d, ray)| {
                if d == 0 {
                    nan
                } else {
                    let z = d as f64 * depth_scale_m;
                    Point3f::from((ray.cast::<f64>() * z).cast::<f32>())
                }
            })
            .collect();
        Ok(PointCloud {
            points,
            normals: None,
            colors: rgb.map(|c| c.data.clone()),
            intensity: None,
            width: self.width,
            height: self.height,
            // A depth image's points are in the camera frame: the sensor is at the origin.
            sensor_origin: Some(nalgebra::Point3::origin()),
        })
    }
}

/// Converts a depth image to an organized cloud in the camera optical frame (see
/// [`DepthProjector::cloud`]). Computes the pixel rays each call; use a [`DepthProjector`] for
/// many frames of one camera.
pub fn depth_to_cloud(
    depth: &DepthImage,
    camera: &CameraModel,
    depth_scale_m: f64,
    rgb: Option<&RgbImage>,
) -> Result<PointCloud, DepthError> {
    // Check the size before the (costly) ray computation.
    if depth.width != camera.width as usize || depth.height != camera.height as usize {
        return Err(DepthError::SizeMismatch {
            what: "depth image",
            width: camera.width as usize,
            height: camera.height as usize,
            found_width: depth.width,
            found_height: depth.height,
        });
    }
    DepthProjector::new(camera)?.cloud(depth, depth_scale_m, rgb)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point3;
    use partloc_core::camera::DistortionModel;

    fn camera() -> CameraModel {
        CameraModel {
            width: 64,
            height: 48,
            fx: 60.0,
            fy: 61.0,
            cx: 31.5,
            cy: 24.2,
            model: DistortionModel::PlumbBob,
            distortion: vec![0.1, -0.2, 0.003, -0.002, 0.05],
        }
    }

    #[test]
    fn points_project_back_to_their_pixels() {
        let cam = camera();
        let mut depth = DepthImage::new(64, 48);
        for (i, d) in depth.data.iter_mut().enumerate() {
            *d = 500 + (i % 700) as u16;
        }
        depth.data[100] = 0;
        let mut rgb = RgbImage::new(64, 48);
        rgb.data[7] = [1, 2, 3];
        let c = depth_to_cloud(&depth, &cam, 0.001, Some(&rgb)).unwrap();
        assert_eq!((c.width, c.height), (64, 48));
        c.validate().unwrap();
        assert!(!c.is_finite(100));
        assert_eq!(c.colors.as_ref().unwrap()[7], [1, 2, 3]);
        for v in 0..48 {
            for u in 0..64 {
                let i = v * 64 + u;
                if i == 100 {
                    continue;
                }
                let p = c.points[i];
                // z is the stored depth; f32 storage limits the precision to ~1e-7 relative.
                let z = depth.data[i] as f64 * 0.001;
                assert!((p.z as f64 - z).abs() < 1e-6);
                let uv = cam.project(&Point3::from(p.coords.cast::<f64>())).unwrap();
                assert!((uv.x - u as f64).abs() < 1e-4 && (uv.y - v as f64).abs() < 1e-4);
            }
        }
    }

    #[test]
    fn sizes_and_scale_are_checked() {
        let cam = camera();
        assert!(matches!(
            depth_to_cloud(&DepthImage::new(64, 47), &cam, 0.001, None),
            Err(DepthError::SizeMismatch { .. })
        ));
        let d = DepthImage::new(64, 48);
        assert!(depth_to_cloud(&d, &cam, 0.001, Some(&RgbImage::new(32, 48))).is_err());
        assert!(depth_to_cloud(&d, &cam, 0.0, None).is_err());
        assert!(depth_to_cloud(&d, &cam, f64::NAN, None).is_err());
        let mut bad = cam.clone();
        bad.fx = -1.0;
        assert!(matches!(
            depth_to_cloud(&d, &bad, 0.001, None),
            Err(DepthError::InvalidCamera(_))
        ));
    }
}
