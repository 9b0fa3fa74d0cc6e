//! The ROS projection matrix of a monocular camera: the camera matrix of the rectified
//! (undistorted) image.

use nalgebra::{Point2, Vector2};
use partloc_core::camera::CameraModel;

/// The 3x4 row-major projection matrix `[K' | 0]` that ROS `camera_calibration` writes for a
/// monocular camera: `K'` is the new camera matrix of the undistorted image chosen with the free
/// scaling parameter `alpha` as in OpenCV's `getOptimalNewCameraMatrix` (the `alpha = 0` default
/// of ROS keeps only valid pixels; `alpha = 1` keeps every source pixel).
///
/// A 9x9 grid of pixels over the image is undistorted; the inner rectangle (largest box inside
/// the undistorted border) and the outer one (bounding box) are mapped onto the image and
/// blended by `alpha`. Returns `[K | 0]` when the distortion cannot be inverted at the border.
pub fn ros_projection_matrix(camera: &CameraModel, alpha: f64) -> [f64; 12] {
    let fallback = [
        camera.fx, 0.0, camera.cx, 0.0, 0.0, camera.fy, camera.cy, 0.0, 0.0, 0.0, 1.0, 0.0,
    ];
    const N: usize = 9;
    let (w, h) = (camera.width as f64, camera.height as f64);
    let mut grid = [[Vector2::zeros(); N]; N];
    for (i, row) in grid.iter_mut().enumerate() {
        for (j, g) in row.iter_mut().enumerate() {
            let uv = Point2::new(
                j as f64 * (w - 1.0) / (N - 1) as f64,
                i as f64 * (h - 1.0) / (N - 1) as f64,
            );
            match camera.pixel_to_normalized(uv) {
                Some(n) => *g = n,
                None => return fallback,
            }
        }
    }
    let (mut ox0, mut oy0, mut ox1, mut oy1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    let (mut ix0, mut iy0, mut ix1, mut iy1) = (f64::MIN, f64::MIN, f64::MAX, f64::MAX);
    for i in 0..N {
        for j in 0..N {
            let p = grid[i][j];
            ox0 = ox0.min(p.x);
            oy0 = oy0.min(p.y);
            ox1 = ox1.max(p.x);
            oy1 = oy1.max(p.y);
            if j == 0 {
                ix0 = ix0.max(p.x);
            }
            if j == N - 1 {
                ix1 = ix1.min(p.x);
            }
            if i == 0 {
                iy0 = iy0.max(p.y);
            }
            if i == N - 1 {
                iy1 = iy1.min(p.y);
            }
        }
    }
    if ix1 <= ix0 || iy1 <= iy0 {
        return fallback;
    }
    let map = |x0: f64, y0: f64, x1: f64, y1: f64| {
        let fx = (w - 1.0) / (x1 - x0);
        let fy = (h - 1.0) / (y1 - y0);
        (fx, fy, -fx * x0, -fy * y0)
    };
    let (fx0, fy0, cx0, cy0) = map(ix0, iy0, ix1, iy1);
    let (fx1, fy1, cx1, cy1) = map(ox0, oy0, ox1, oy1);
    let a = alpha.clamp(0.0, 1.0);
    let (fx, fy) = (fx0 * (1.0 - a) + fx1 * a, fy0 * (1.0 - a) + fy1 * a);
    let (cx, cy) = (cx0 * (1.0 - a) + cx1 * a, cy0 * (1.0 - a) + cy1 * a);
    [fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0]
}

#[cfg(test)]
mod tests {
    use super::*;
    use partloc_core::camera::DistortionModel;

    #[test]
    fn matches_the_projection_matrices_ros_wrote() {
        // data/calib/*/ost.yaml: camera matrix, distortion and the projection matrix ROS wrote
        // (getOptimalNewCameraMatrix with alpha = 0).
        let cases = [
            (
                [513.916180, 514.377333, 308.570130, 240.628363],
                [0.071388, -0.188724, -0.002271, 0.002146, 0.0],
                [513.562256, 517.924866, 309.223035, 239.837755],
            ),
            (
                [612.887735, 611.960865, 320.228350, 236.058156],
                [0.097671, -0.144345, 0.004314, -0.001817, 0.0],
                [624.633179, 623.184509, 319.211443, 237.766103],
            ),
        ];
        for (k, d, p) in cases {
            let cam = CameraModel {
                width: 640,
                height: 480,
                fx: k[0],
                fy: k[1],
                cx: k[2],
                cy: k[3],
                model: DistortionModel::PlumbBob,
                distortion: d.to_vec(),
            };
            let m = ros_projection_matrix(&cam, 0.0);
            // OpenCV samples the border the same way; agreement to a fraction of a pixel.
            assert!((m[0] - p[0]).abs() < 0.5, "fx' {} vs {}", m[0], p[0]);
            assert!((m[5] - p[1]).abs() < 0.5, "fy' {} vs {}", m[5], p[1]);
            assert!((m[2] - p[2]).abs() < 0.5, "cx' {} vs {}", m[2], p[2]);
            assert!((m[6] - p[3]).abs() < 0.5, "cy' {} vs {}", m[6], p[3]);
        }
    }

    #[test]
    fn pinhole_camera_keeps_its_matrix() {
        let cam = CameraModel::pinhole(640, 480, 600.0, 601.0, 319.5, 239.5);
        let m = ros_projection_matrix(&cam, 0.0);
        assert!((m[0] - 600.0).abs() < 1e-9 && (m[6] - 239.5).abs() < 1e-9);
    }
}
