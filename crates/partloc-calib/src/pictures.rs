//! Diagnostic pictures: detected corners with their order, and sensor coverage with residuals.

use crate::calibrate::Calibration;
use crate::detect::BoardDetection;
use nalgebra::{Point2, Vector2};
use partloc_core::image::{GrayImage, RgbImage};

/// Colour of row `r` of `n` (a hue ramp, red to blue, as in OpenCV's corner drawings).
fn row_colour(r: usize, n: usize) -> [u8; 3] {
    let t = if n > 1 {
        r as f64 / (n - 1) as f64
    } else {
        0.0
    };
    hue(0.75 * t)
}

/// A fully saturated colour of hue `h` in [0, 1).
fn hue(h: f64) -> [u8; 3] {
    let h6 = (h.rem_euclid(1.0)) * 6.0;
    let x = 1.0 - (h6 % 2.0 - 1.0).abs();
    let (r, g, b) = match h6 as u32 {
        0 => (1.0, x, 0.0),
        1 => (x, 1.0, 0.0),
        2 => (0.0, 1.0, x),
        3 => (0.0, x, 1.0),
        4 => (x, 0.0, 1.0),
        _ => (1.0, 0.0, x),
    };
    [(r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8]
}

fn put(img: &mut RgbImage, x: i64, y: i64, c: [u8; 3]) {
    if x >= 0 && y >= 0 && (x as usize) < img.width && (y as usize) < img.height {
        img.set(x as usize, y as usize, c);
    }
}

/// Bresenham line between two points (rounded to pixels).
pub(crate) fn line(img: &mut RgbImage, a: Point2<f64>, b: Point2<f64>, c: [u8; 3]) {
    if !(a.x.is_finite() && a.y.is_finite() && b.x.is_finite() && b.y.is_finite()) {
        return;
    }
    let lim = 1.0e5;
    let (mut x0, mut y0) = (
        a.x.clamp(-lim, lim).round() as i64,
        a.y.clamp(-lim, lim).round() as i64,
    );
    let (x1, y1) = (
        b.x.clamp(-lim, lim).round() as i64,
        b.y.clamp(-lim, lim).round() as i64,
    );
    let dx = (x1 - x0).abs();
    let dy = -(y1 - y0).abs();
    let sx = if x0 < x1 { 1 } else { -1 };
    let sy = if y0 < y1 { 1 } else { -1 };
    let mut err = dx + dy;
    for _ in 0..=(dx.max(-dy) as usize) {
        put(img, x0, y0, c);
        if x0 == x1 && y0 == y1 {
            break;
        }
        let e2 = 2 * err;
        if e2 >= dy {
            err += dy;
            x0 += sx;
        }
        if e2 <= dx {
            err += dx;
            y0 += sy;
        }
    }
}

/// Circle outline of radius `r` pixels.
fn circle(img: &mut RgbImage, p: Point2<f64>, r: f64, c: [u8; 3]) {
    if !(p.x.is_finite() && p.y.is_finite()) {
        return;
    }
    let n = ((2.0 * std::f64::consts::PI * r).ceil() as usize).max(8) * 2;
    for k in 0..n {
        let a = k as f64 / n as f64 * std::f64::consts::TAU;
        put(
            img,
            (p.x + r * a.cos()).round() as i64,
            (p.y + r * a.sin()).round() as i64,
            c,
        );
    }
}

/// Filled disc of radius `r` pixels.
fn disc(img: &mut RgbImage, p: Point2<f64>, r: f64, c: [u8; 3]) {
    if !(p.x.is_finite() && p.y.is_finite()) {
        return;
    }
    let ri = r.ceil() as i64;
    let (cx, cy) = (p.x.round() as i64, p.y.round() as i64);
    for dy in -ri..=ri {
        for dx in -ri..=ri {
            if (dx * dx + dy * dy) as f64 <= r * r {
                put(img, cx + dx, cy + dy, c);
            }
        }
    }
}

/// Arrow from `a` to `b`, three pixels wide, with a head of `head` pixels.
fn arrow(img: &mut RgbImage, a: Point2<f64>, b: Point2<f64>, head: f64, c: [u8; 3]) {
    let d = b - a;
    let n = d.norm();
    if n < 1e-9 || !n.is_finite() {
        return;
    }
    let u = d / n;
    let perp = Vector2::new(-u.y, u.x);
    for off in [-1.0, 0.0, 1.0] {
        let o = perp * off;
        line(img, a + o, b + o, c);
        line(img, b + o, b - u * head + perp * head * 0.5 + o, c);
        line(img, b + o, b - u * head - perp * head * 0.5 + o, c);
    }
}

/// The grey image as RGB, darkened so that drawings stand out.
fn backdrop(image: &GrayImage) -> RgbImage {
    RgbImage {
        width: image.width,
        height: image.height,
        data: image
            .data
            .iter()
            .map(|&v| {
                let g = (v as u16 * 3 / 4) as u8;
                [g, g, g]
            })
            .collect(),
    }
}

/// Detected corners drawn on the image: corners joined in their order (row after row, one hue
/// per row from red to blue), a circle on each, corner 0 as a white disc, and arrows along the
/// board axes from corner 0, two and a half squares long (red: +x towards corner 1, green: +y
/// towards corner `cols`).
pub fn draw_detection(
    image: &GrayImage,
    corners: &[Point2<f64>],
    cols: usize,
    rows: usize,
) -> RgbImage {
    let mut img = backdrop(image);
    if cols == 0 || rows == 0 || corners.len() != cols * rows {
        return img;
    }
    for r in 0..rows {
        let col = row_colour(r, rows);
        for c in 0..cols {
            let i = r * cols + c;
            if i + 1 < corners.len() {
                let next_col = if c + 1 == cols {
                    row_colour(r + 1, rows)
                } else {
                    col
                };
                line(&mut img, corners[i], corners[i + 1], next_col);
            }
            circle(&mut img, corners[i], 3.0, col);
        }
    }
    let o = corners[0];
    if cols > 1 {
        let x = corners[1] - o;
        arrow(&mut img, o, o + x * 2.5, 7.0, [255, 40, 40]);
    }
    if rows > 1 {
        let y = corners[cols] - o;
        arrow(&mut img, o, o + y * 2.5, 7.0, [40, 255, 40]);
    }
    disc(&mut img, o, 4.0, [255, 255, 255]);
    img
}

/// The measured corners of one view and their residuals (projected - measured), pixels.
pub type ViewResiduals = (Vec<Point2<f64>>, Vec<Vector2<f64>>);

/// [`draw_detection`] of a [`BoardDetection`]; corners that were not measured (partial
/// detections) are crossed out in grey at their predicted position.
pub fn draw_board_detection(image: &GrayImage, d: &BoardDetection) -> RgbImage {
    let mut img = draw_detection(image, &d.corners, d.cols, d.rows);
    for (p, _) in d.corners.iter().zip(&d.visible).filter(|(_, v)| !**v) {
        let grey = [160, 160, 160];
        disc(&mut img, *p, 3.5, [0, 0, 0]);
        line(
            &mut img,
            p + Vector2::new(-3.0, -3.0),
            p + Vector2::new(3.0, 3.0),
            grey,
        );
        line(
            &mut img,
            p + Vector2::new(-3.0, 3.0),
            p + Vector2::new(3.0, -3.0),
            grey,
        );
    }
    img
}

/// Where the corners of all views fell on the sensor, one hue per view, with each corner's
/// residual (projected - measured) drawn as a white line scaled by `residual_scale` (e.g. 50:
/// a 0.1 px error draws 5 px long). A frame marks the image border.
pub fn coverage_picture(
    width: usize,
    height: usize,
    views: &[ViewResiduals],
    residual_scale: f64,
) -> RgbImage {
    let mut img = RgbImage {
        width,
        height,
        data: vec![[24, 24, 24]; width * height],
    };
    let n = views.len().max(1);
    for (k, (pts, res)) in views.iter().enumerate() {
        let c = hue(k as f64 / n as f64);
        for p in pts {
            disc(&mut img, *p, 1.5, c);
        }
        for (p, r) in pts.iter().zip(res) {
            line(&mut img, *p, *p + r * residual_scale, [255, 255, 255]);
        }
    }
    let (w, h) = (width as f64 - 1.0, height as f64 - 1.0);
    let corners = [
        Point2::new(0.0, 0.0),
        Point2::new(w, 0.0),
        Point2::new(w, h),
        Point2::new(0.0, h),
    ];
    for i in 0..4 {
        line(&mut img, corners[i], corners[(i + 1) % 4], [90, 90, 90]);
    }
    img
}

/// [`coverage_picture`] of a calibration: the used corners of every used view and their final
/// residuals.
pub fn calibration_coverage(cal: &Calibration, residual_scale: f64) -> RgbImage {
    let data: Vec<ViewResiduals> = cal
        .image_points
        .iter()
        .zip(&cal.residuals)
        .filter(|(p, _)| !p.is_empty())
        .map(|(p, r)| (p.clone(), r.clone()))
        .collect();
    coverage_picture(
        cal.camera.width as usize,
        cal.camera.height as usize,
        &data,
        residual_scale,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn detection_picture_marks_origin_and_axes() {
        let img = GrayImage {
            width: 100,
            height: 80,
            data: vec![100; 8000],
        };
        let corners: Vec<Point2<f64>> = (0..3)
            .flat_map(|r| {
                (0..4).map(move |c| Point2::new(20.0 + 10.0 * c as f64, 20.0 + 10.0 * r as f64))
            })
            .collect();
        let p = draw_detection(&img, &corners, 4, 3);
        assert_eq!((p.width, p.height), (100, 80));
        assert_eq!(p.get(20, 20), [255, 255, 255]); // corner 0 disc
        // The +x arrow runs to the right of corner 1 (beyond the grid), red.
        assert_eq!(p.get(42, 20), [255, 40, 40]);
        // The +y arrow runs below the first column, green.
        assert_eq!(p.get(20, 42), [40, 255, 40]);
        // Untouched background is the darkened image.
        assert_eq!(p.get(90, 70), [75, 75, 75]);
    }

    #[test]
    fn coverage_draws_points_and_scaled_residuals() {
        let views = vec![(vec![Point2::new(10.0, 10.0)], vec![Vector2::new(0.2, 0.0)])];
        let p = coverage_picture(50, 40, &views, 50.0);
        assert_eq!(p.get(20, 10), [255, 255, 255]); // 0.2 px * 50 = 10 px to the right
        assert_eq!(p.get(30, 30), [24, 24, 24]);
        assert_ne!(p.get(10, 11), [24, 24, 24]); // the point's disc
    }
}
