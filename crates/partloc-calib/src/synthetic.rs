//! Checkerboard images rendered through a known camera, with exact corner positions.
//!
//! Used by the tests of this crate (and of any crate that needs calibration images with known
//! truth). Each pixel is the mean of `supersample^2` rays: a ray is undistorted exactly (the
//! normalized coordinates are computed on the pixel lattice with [`CameraModel::undistort`] and
//! interpolated bilinearly inside a pixel, where the distortion is linear to far below 1e-4 px),
//! intersected with the board plane and shaded. Then the image is blurred (Gaussian, optics and
//! demosaicing), lit with a linear gradient, and Gaussian noise is added before rounding to 8 bit.

use crate::board::BoardSpec;
use nalgebra::{Isometry3, Point2, Point3, Vector2, Vector3};
use partloc_core::camera::CameraModel;
use partloc_core::image::GrayImage;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

/// How to render a view.
#[derive(Debug, Clone)]
pub struct RenderOptions {
    /// Rays per pixel along each axis.
    pub supersample: usize,
    /// Gaussian blur sigma in pixels (0 = none).
    pub blur_sigma: f64,
    /// Standard deviation of additive noise in grey levels.
    pub noise_sigma: f64,
    /// Grey level of the dark squares (0..255).
    pub black: f64,
    /// Grey level of the bright squares and margin (0..255).
    pub white: f64,
    /// White margin around the squares, in squares.
    pub margin_squares: f64,
    /// Relative brightness change from the left to the right image edge.
    pub gradient: f64,
    /// Number of random grey rectangles in the background (clutter with corners).
    pub clutter: usize,
    /// Seed of the noise and the clutter.
    pub seed: u64,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            supersample: 4,
            blur_sigma: 0.7,
            noise_sigma: 2.0,
            black: 30.0,
            white: 220.0,
            margin_squares: 1.0,
            gradient: 0.2,
            clutter: 12,
            seed: 1,
        }
    }
}

/// A rendered view and its truth.
#[derive(Debug, Clone)]
pub struct SyntheticView {
    /// The 8-bit image.
    pub image: GrayImage,
    /// True pixel position of every inner corner, in corner order ([`BoardSpec`]).
    pub corners: Vec<Point2<f64>>,
    /// True when every corner lies inside the image by at least 3 pixels.
    pub all_visible: bool,
}

/// Renders `board` seen by `camera` at pose `camera_from_board`.
pub fn render_board(
    camera: &CameraModel,
    board: &BoardSpec,
    camera_from_board: &Isometry3<f64>,
    opts: &RenderOptions,
) -> SyntheticView {
    let w = camera.width as usize;
    let h = camera.height as usize;
    let ss = opts.supersample.max(1);
    let mut rng = Pcg64::seed_from_u64(opts.seed);
    let background = background_image(w, h, opts.clutter, &mut rng);
    let board_from_camera = camera_from_board.inverse();
    let s = board.square;
    let m = opts.margin_squares * s;
    let (x0, x1) = (-s - m, board.cols as f64 * s + m);
    let (y0, y1) = (-s - m, board.rows as f64 * s + m);
    // Shade of a board point: None outside the board.
    let shade = |x: f64, y: f64| -> Option<f64> {
        if x < x0 || x > x1 || y < y0 || y > y1 {
            return None;
        }
        let inside = x >= -s && x < board.cols as f64 * s && y >= -s && y < board.rows as f64 * s;
        if inside && ((x / s).floor() as i64 + (y / s).floor() as i64) % 2 == 0 {
            Some(opts.black)
        } else {
            Some(opts.white)
        }
    };
    // Normalized ray of every pixel-lattice point (pixel centres at integers).
    let mut lattice: Vec<Option<Vector2<f64>>> = Vec::with_capacity((w + 1) * (h + 1));
    for j in 0..=h {
        for i in 0..=w {
            let uv = Point2::new(i as f64 - 0.5, j as f64 - 0.5);
            lattice.push(camera.pixel_to_normalized(uv));
        }
    }
    let mut img = vec![0.0f64; w * h];
    for v in 0..h {
        for u in 0..w {
            let l = |i: usize, j: usize| lattice[j * (w + 1) + i];
            let (Some(a), Some(b), Some(c), Some(d)) =
                (l(u, v), l(u + 1, v), l(u, v + 1), l(u + 1, v + 1))
            else {
                img[v * w + u] = background[v * w + u];
                continue;
            };
            let mut acc = 0.0;
            for sy in 0..ss {
                let fy = (sy as f64 + 0.5) / ss as f64;
                for sx in 0..ss {
                    let fx = (sx as f64 + 0.5) / ss as f64;
                    let n = a * ((1.0 - fx) * (1.0 - fy))
                        + b * (fx * (1.0 - fy))
                        + c * ((1.0 - fx) * fy)
                        + d * (fx * fy);
                    let origin = board_from_camera * Point3::origin();
                    let dir = board_from_camera * Vector3::new(n.x, n.y, 1.0);
                    if dir.z.abs() > 1e-12 {
                        let t = -origin.z / dir.z;
                        if t > 0.0 {
                            let p = origin + dir * t;
                            if let Some(g) = shade(p.x, p.y) {
                                acc += g;
                                continue;
                            }
                        }
                    }
                    acc += background[v * w + u];
                }
            }
            img[v * w + u] = acc / (ss * ss) as f64;
        }
    }
    let mut img = if opts.blur_sigma > 0.0 {
        gaussian_blur_f64(&img, w, h, opts.blur_sigma)
    } else {
        img
    };
    for v in 0..h {
        for u in 0..w {
            let g = 1.0 + opts.gradient * (u as f64 / w as f64 - 0.5);
            let noise = if opts.noise_sigma > 0.0 {
                opts.noise_sigma * gaussian(&mut rng)
            } else {
                0.0
            };
            let val = &mut img[v * w + u];
            *val = *val * g + noise;
        }
    }
    let image = GrayImage {
        width: w,
        height: h,
        data: img
            .iter()
            .map(|v| v.round().clamp(0.0, 255.0) as u8)
            .collect(),
    };
    let mut all_visible = true;
    let corners: Vec<Point2<f64>> = board
        .object_points()
        .iter()
        .map(|p| {
            let pc = camera_from_board * p;
            match camera.project(&pc) {
                Some(uv) => {
                    if uv.x < 3.0 || uv.y < 3.0 || uv.x > w as f64 - 4.0 || uv.y > h as f64 - 4.0 {
                        all_visible = false;
                    }
                    uv
                }
                None => {
                    all_visible = false;
                    Point2::new(f64::NAN, f64::NAN)
                }
            }
        })
        .collect();
    SyntheticView {
        image,
        corners,
        all_visible,
    }
}

/// Standard normal sample (Box–Muller).
fn gaussian(rng: &mut Pcg64) -> f64 {
    let u1: f64 = rng.random::<f64>().max(1e-300);
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// A smooth grey background with `clutter` random rectangles.
fn background_image(w: usize, h: usize, clutter: usize, rng: &mut Pcg64) -> Vec<f64> {
    let mut bg = vec![0.0; w * h];
    for v in 0..h {
        for u in 0..w {
            let (x, y) = (u as f64, v as f64);
            bg[v * w + u] =
                110.0 + 40.0 * (x / 37.0).sin() * (y / 53.0).cos() + 25.0 * ((x + y) / 91.0).sin();
        }
    }
    for _ in 0..clutter {
        let cw = rng.random_range(10..(w / 4).max(11));
        let ch = rng.random_range(10..(h / 4).max(11));
        let cu = rng.random_range(0..w.saturating_sub(cw).max(1));
        let cv = rng.random_range(0..h.saturating_sub(ch).max(1));
        let g: f64 = rng.random_range(0.0..255.0);
        for v in cv..(cv + ch).min(h) {
            for u in cu..(cu + cw).min(w) {
                bg[v * w + u] = g;
            }
        }
    }
    bg
}

/// Separable Gaussian blur with clamped borders.
pub(crate) fn gaussian_blur_f64(src: &[f64], w: usize, h: usize, sigma: f64) -> Vec<f64> {
    let r = (3.0 * sigma).ceil() as i64;
    let k: Vec<f64> = (-r..=r)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let sum: f64 = k.iter().sum();
    let k: Vec<f64> = k.iter().map(|v| v / sum).collect();
    let mut tmp = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0;
            for (t, kv) in k.iter().enumerate() {
                let xx = (x as i64 + t as i64 - r).clamp(0, w as i64 - 1) as usize;
                acc += kv * src[y * w + xx];
            }
            tmp[y * w + x] = acc;
        }
    }
    let mut out = vec![0.0; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut acc = 0.0;
            for (t, kv) in k.iter().enumerate() {
                let yy = (y as i64 + t as i64 - r).clamp(0, h as i64 - 1) as usize;
                acc += kv * tmp[yy * w + x];
            }
            out[y * w + x] = acc;
        }
    }
    out
}

/// A pose of the board `distance` metres in front of the camera, centred on the optical axis,
/// tilted by `tilt_x`, `tilt_y` (radians, about the board's centre) and spun by `spin` about the
/// viewing direction. Handy for building test sets.
pub fn board_pose(
    board: &BoardSpec,
    distance: f64,
    offset: Vector2<f64>,
    tilt_x: f64,
    tilt_y: f64,
    spin: f64,
) -> Isometry3<f64> {
    let centre = Vector3::new(
        (board.cols - 1) as f64 * board.square / 2.0,
        (board.rows - 1) as f64 * board.square / 2.0,
        0.0,
    );
    let rot = nalgebra::UnitQuaternion::from_euler_angles(tilt_x, tilt_y, spin);
    // camera_from_board: p_c = R (p_b - centre) + (offset, distance)
    let t = Vector3::new(offset.x, offset.y, distance) - rot * centre;
    Isometry3::from_parts(t.into(), rot)
}
