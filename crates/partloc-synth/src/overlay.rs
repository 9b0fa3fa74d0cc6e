//! Pictures for people: a model drawn at a pose over an image, and depth as colour.
//!
//! [`draw_model`] paints the projected surface of a mesh (z-buffered by [`crate::render`]) or
//! the projected points of a cloud as a semi-transparent tint, its silhouette as a bright
//! two-pixel outline with a dark halo (visible on any background), and a small axes triad at
//! the model origin (x red, y green, z blue). [`OverlayStyle::found`] tints green;
//! [`OverlayStyle::rejected`] tints red and frames the whole picture in red, so an accepted
//! pose and a rejected best guess cannot be confused without reading any label.
//!
//! The camera is the pinhole part of a [`CameraModel`] (as in [`crate::render`]): distortion is
//! ignored. The image may be larger or smaller than the camera's `width x height`; pixel
//! coordinates are shared and whatever falls outside the image is dropped.
//!
//! [`depth_colormap`] turns depth into a rainbow picture (near blue, far dark red; invalid
//! black), [`organized_depth`] and [`splat_points`] make the depth image of an organized or an
//! unorganized cloud for a camera, and [`look_at`] places a virtual camera.

use crate::render::{NEAR_PLANE_M, RenderObject, render};
use nalgebra::{Point3, Vector3};
use partloc_core::camera::CameraModel;
use partloc_core::image::{Image, RgbImage};
use partloc_core::{Isometry3, Point3f, PointCloud, TriangleMesh};

/// What to draw.
#[derive(Debug, Clone, Copy)]
pub enum OverlayModel<'a> {
    /// A triangle mesh (metres, model frame): its visible surface is filled.
    Mesh(&'a TriangleMesh),
    /// Points (metres, model frame), e.g. a recorded template view: each is a small disc.
    Points(&'a [Point3f]),
}

impl OverlayModel<'_> {
    fn vertices(&self) -> &[Point3f] {
        match self {
            OverlayModel::Mesh(m) => &m.vertices,
            OverlayModel::Points(p) => p,
        }
    }
}

/// Colours of one overlay.
#[derive(Debug, Clone, PartialEq)]
pub struct OverlayStyle {
    /// Tint of the model's surface.
    pub fill: [u8; 3],
    /// Opacity of the tint, 0..1.
    pub fill_alpha: f32,
    /// Silhouette colour.
    pub outline: [u8; 3],
    /// A frame around the whole picture (the "rejected" marker), if any.
    pub border: Option<[u8; 3]>,
    /// Draw the axes triad at the model origin.
    pub axes: bool,
}

impl OverlayStyle {
    /// An accepted pose: green tint, bright green outline, no frame.
    pub fn found() -> Self {
        OverlayStyle {
            fill: [0, 230, 60],
            fill_alpha: 0.45,
            outline: [80, 255, 80],
            border: None,
            axes: true,
        }
    }

    /// The best candidate of a part that was not found: red tint, red outline and a red frame.
    pub fn rejected() -> Self {
        OverlayStyle {
            fill: [255, 30, 30],
            fill_alpha: 0.45,
            outline: [255, 40, 40],
            border: Some([230, 0, 0]),
            axes: true,
        }
    }
}

/// Colour of the dark halo around outlines and axes.
const HALO: [u8; 3] = [0, 0, 0];
/// Thickness of the "rejected" frame, pixels.
pub const BORDER_PX: usize = 6;

/// What [`draw_model`] painted.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OverlayStats {
    /// Pixels tinted (the projected model).
    pub filled_pixels: usize,
    /// Pixels of the outline.
    pub outline_pixels: usize,
    /// Inclusive pixel bounds `[x0, y0, x1, y1]` of the projected model, if any is visible.
    pub bbox: Option<[usize; 4]>,
    /// Pixel of the model origin, when in front of the camera.
    pub origin_px: Option<[f64; 2]>,
}

/// The camera with the image's size (pixel coordinates unchanged).
fn camera_for(image_w: usize, image_h: usize, camera: &CameraModel) -> CameraModel {
    let mut c = camera.clone();
    c.width = image_w as u32;
    c.height = image_h as u32;
    c
}

/// Pinhole projection of a camera-frame point; `None` behind the near plane.
fn project_cam(camera: &CameraModel, p: &Point3<f64>) -> Option<[f64; 2]> {
    (p.z > NEAR_PLANE_M).then(|| {
        [
            camera.fx * p.x / p.z + camera.cx,
            camera.fy * p.y / p.z + camera.cy,
        ]
    })
}

/// Coverage and shading (0..1) of the model in the image: `Some(shade)` per covered pixel.
/// Meshes are rendered with the z-buffer (shade from the normal's angle to the view); points
/// are discs about one point spacing wide, nearest first.
pub fn model_coverage(
    width: usize,
    height: usize,
    camera: &CameraModel,
    camera_from_scene: &Isometry3,
    model: OverlayModel,
    scene_from_model: &Isometry3,
) -> Image<Option<f32>> {
    let cam = camera_for(width, height, camera);
    let mut cover: Image<Option<f32>> = Image::new(width, height);
    match model {
        OverlayModel::Mesh(mesh) => {
            let out = render(
                &[RenderObject::new(mesh, *scene_from_model, 1)],
                &cam,
                camera_from_scene,
            );
            for (k, (&id, n)) in out
                .object_id
                .data
                .iter()
                .zip(&out.normal_cam.data)
                .enumerate()
            {
                if id == 1 {
                    cover.data[k] = Some(0.45 + 0.55 * n[2].abs());
                }
            }
        }
        OverlayModel::Points(points) => {
            let spacing = point_spacing(points);
            let camera_from_model = camera_from_scene * scene_from_model;
            let mut zbuf = vec![f32::INFINITY; width * height];
            for p in points {
                if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) {
                    continue;
                }
                let pc = camera_from_model * p.cast::<f64>();
                let Some([u, v]) = project_cam(&cam, &pc) else {
                    continue;
                };
                let r = (0.5 * cam.fx.max(cam.fy) * spacing / pc.z).clamp(0.5, 6.0);
                let ri = r.ceil() as i64;
                let (ui, vi) = (u.round() as i64, v.round() as i64);
                for dy in -ri..=ri {
                    for dx in -ri..=ri {
                        if ((dx * dx + dy * dy) as f64) > r * r + 0.5 {
                            continue;
                        }
                        let (x, y) = (ui + dx, vi + dy);
                        if x < 0 || y < 0 || x as usize >= width || y as usize >= height {
                            continue;
                        }
                        let k = y as usize * width + x as usize;
                        let z = pc.z as f32;
                        if z < zbuf[k] {
                            zbuf[k] = z;
                            cover.data[k] = Some(1.0);
                        }
                    }
                }
            }
        }
    }
    cover
}

/// Typical distance between neighbouring points: the median nearest-neighbour distance of up
/// to 200 evenly spaced points (brute force; deterministic).
fn point_spacing(points: &[Point3f]) -> f64 {
    let finite: Vec<&Point3f> = points
        .iter()
        .filter(|p| p.x.is_finite() && p.y.is_finite() && p.z.is_finite())
        .collect();
    if finite.len() < 2 {
        return 0.0;
    }
    let step = finite.len().div_ceil(200).max(1);
    let mut d: Vec<f32> = finite
        .iter()
        .enumerate()
        .step_by(step)
        .map(|(i, p)| {
            finite
                .iter()
                .enumerate()
                .filter(|&(j, _)| j != i)
                .map(|(_, q)| (**p - **q).norm_squared())
                .fold(f32::INFINITY, f32::min)
                .sqrt()
        })
        .collect();
    d.sort_unstable_by(f32::total_cmp);
    d[d.len() / 2] as f64
}

/// Length of the drawn axes: 1.2 times the median distance of the vertices from their
/// centroid (about half the part's size, and blind to the few stray points of a recorded
/// view), at least 1 cm.
fn axis_length(vertices: &[Point3f]) -> f64 {
    let finite: Vec<Vector3<f64>> = vertices
        .iter()
        .filter(|p| p.x.is_finite() && p.y.is_finite() && p.z.is_finite())
        .map(|p| p.coords.cast::<f64>())
        .collect();
    if finite.is_empty() {
        return 0.01;
    }
    let c = finite.iter().sum::<Vector3<f64>>() / finite.len() as f64;
    let mut d: Vec<f64> = finite.iter().map(|p| (p - c).norm()).collect();
    d.sort_unstable_by(f64::total_cmp);
    (1.2 * d[d.len() / 2]).max(0.01)
}

/// 8-neighbour dilation.
fn dilate(m: &Image<bool>) -> Image<bool> {
    let (w, h) = (m.width, m.height);
    let mut out = Image::new(w, h);
    for y in 0..h {
        for x in 0..w {
            if !m.get(x, y) {
                continue;
            }
            for yy in y.saturating_sub(1)..=(y + 1).min(h - 1) {
                for xx in x.saturating_sub(1)..=(x + 1).min(w - 1) {
                    out.set(xx, yy, true);
                }
            }
        }
    }
    out
}

/// 8-neighbour erosion (outside the image counts as empty).
fn erode(m: &Image<bool>) -> Image<bool> {
    let (w, h) = (m.width, m.height);
    let mut out = Image::new(w, h);
    for y in 1..h.saturating_sub(1) {
        for x in 1..w.saturating_sub(1) {
            let all = (y - 1..=y + 1).all(|yy| (x - 1..=x + 1).all(|xx| m.get(xx, yy)));
            out.set(x, y, all);
        }
    }
    out
}

fn blend(a: [u8; 3], b: [u8; 3], alpha: f32) -> [u8; 3] {
    let mix = |p: u8, q: u8| (p as f32 * (1.0 - alpha) + q as f32 * alpha).round() as u8;
    [mix(a[0], b[0]), mix(a[1], b[1]), mix(a[2], b[2])]
}

/// Draws `model` at `scene_from_model` over `image`, seen by `camera` at `camera_from_scene`
/// (see the module doc for what is drawn).
pub fn draw_model(
    image: &mut RgbImage,
    camera: &CameraModel,
    camera_from_scene: &Isometry3,
    model: OverlayModel,
    scene_from_model: &Isometry3,
    style: &OverlayStyle,
) -> OverlayStats {
    let (w, h) = (image.width, image.height);
    let mut stats = OverlayStats::default();
    if w < 3 || h < 3 || image.data.len() != w * h {
        return stats;
    }
    let cover = model_coverage(w, h, camera, camera_from_scene, model, scene_from_model);
    let mut mask = Image {
        width: w,
        height: h,
        data: cover.data.iter().map(Option::is_some).collect(),
    };
    let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
    for y in 0..h {
        for x in 0..w {
            if let Some(shade) = cover.get(x, y) {
                let tint = style.fill.map(|c| (c as f32 * shade).round() as u8);
                let k = y * w + x;
                image.data[k] = blend(image.data[k], tint, style.fill_alpha);
                stats.filled_pixels += 1;
                (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
            }
        }
    }
    if stats.filled_pixels > 0 {
        stats.bbox = Some([x0, y0, x1, y1]);
    }
    if matches!(model, OverlayModel::Points(_)) {
        // Close the gaps between splats so that the outline is the silhouette, not the
        // boundary of every disc.
        mask = erode(&erode(&dilate(&dilate(&mask))));
        for (m, c) in mask.data.iter_mut().zip(&cover.data) {
            *m |= c.is_some();
        }
    }
    // Outline: the mask's inner boundary plus one pixel outside; halo: one more pixel out.
    let d1 = dilate(&mask);
    let d2 = dilate(&d1);
    let inner = erode(&mask);
    for k in 0..w * h {
        if d1.data[k] && !inner.data[k] {
            image.data[k] = style.outline;
            stats.outline_pixels += 1;
        } else if d2.data[k] && !d1.data[k] {
            image.data[k] = HALO;
        }
    }
    let camera_from_model = camera_from_scene * scene_from_model;
    stats.origin_px = project_cam(camera, &(camera_from_model * Point3::origin()));
    if style.axes {
        draw_axes(
            image,
            camera,
            &camera_from_model,
            axis_length(model.vertices()),
        );
    }
    if let Some(c) = style.border {
        draw_border(image, c, BORDER_PX);
    }
    stats
}

/// Draws the x (red), y (green) and z (blue) axes of `camera_from_model`, `length_m` long,
/// three pixels wide with a dark halo. Axes are clipped just in front of the near plane.
pub fn draw_axes(
    image: &mut RgbImage,
    camera: &CameraModel,
    camera_from_model: &Isometry3,
    length_m: f64,
) {
    let o = camera_from_model * Point3::origin();
    let axes = [
        (Vector3::x(), [255, 0, 0]),
        (Vector3::y(), [0, 255, 0]),
        (Vector3::z(), [40, 90, 255]),
    ];
    let mut segments = Vec::new();
    for (axis, colour) in axes {
        let e = camera_from_model * Point3::from(axis * length_m);
        // Clip the segment to z >= near.
        let near = 2.0 * NEAR_PLANE_M;
        let (mut a, mut b) = (o, e);
        if a.z <= near && b.z <= near {
            continue;
        }
        if a.z < near {
            a = a + (b - a) * ((near - a.z) / (b.z - a.z));
        } else if b.z < near {
            b = a + (b - a) * ((near - a.z) / (b.z - a.z));
        }
        if let (Some(pa), Some(pb)) = (project_cam(camera, &a), project_cam(camera, &b)) {
            segments.push((pa, pb, colour));
        }
    }
    for &(a, b, _) in &segments {
        draw_line(image, a, b, HALO, 2.5);
    }
    for &(a, b, c) in &segments {
        draw_line(image, a, b, c, 1.5);
    }
}

/// Draws a line from `a` to `b` (pixel coordinates) as a chain of discs of radius `radius`.
/// Segments are clipped to a generous window around the image so that far-away ends cost
/// nothing.
pub fn draw_line(image: &mut RgbImage, a: [f64; 2], b: [f64; 2], colour: [u8; 3], radius: f64) {
    let (w, h) = (image.width as f64, image.height as f64);
    let limit = 4.0 * (w + h);
    if !(a.iter().chain(&b).all(|v| v.is_finite() && v.abs() < limit)) {
        return;
    }
    let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
    let steps = (len * 2.0).ceil().max(1.0) as usize;
    let ri = radius.ceil() as i64;
    for s in 0..=steps {
        let t = s as f64 / steps as f64;
        let (u, v) = (a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t);
        let (ui, vi) = (u.round() as i64, v.round() as i64);
        for dy in -ri..=ri {
            for dx in -ri..=ri {
                let (x, y) = (ui + dx, vi + dy);
                let (fx, fy) = (x as f64 - u, y as f64 - v);
                if fx * fx + fy * fy <= radius * radius
                    && x >= 0
                    && y >= 0
                    && (x as usize) < image.width
                    && (y as usize) < image.height
                {
                    image.set(x as usize, y as usize, colour);
                }
            }
        }
    }
}

/// Paints a frame `thickness` pixels wide around the image.
pub fn draw_border(image: &mut RgbImage, colour: [u8; 3], thickness: usize) {
    let (w, h) = (image.width, image.height);
    for y in 0..h {
        for x in 0..w {
            if x < thickness || y < thickness || x + thickness >= w || y + thickness >= h {
                image.set(x, y, colour);
            }
        }
    }
}

/// Rainbow colour map in the manner of "turbo": dark blue at 0 through cyan, green, yellow and
/// orange to dark red at 1 (piecewise linear between nine hand-picked colours; values outside
/// 0..1 are clamped, NaN gives black).
pub fn turbo(t: f64) -> [u8; 3] {
    const STOPS: [[f64; 3]; 9] = [
        [48.0, 18.0, 59.0],
        [66.0, 70.0, 180.0],
        [60.0, 140.0, 250.0],
        [30.0, 205.0, 215.0],
        [75.0, 245.0, 130.0],
        [165.0, 250.0, 60.0],
        [245.0, 200.0, 55.0],
        [240.0, 110.0, 30.0],
        [125.0, 8.0, 4.0],
    ];
    if t.is_nan() {
        return [0, 0, 0];
    }
    let x = t.clamp(0.0, 1.0) * (STOPS.len() - 1) as f64;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - i as f64;
    let c = |k: usize| (STOPS[i][k] * (1.0 - f) + STOPS[i + 1][k] * f).round() as u8;
    [c(0), c(1), c(2)]
}

/// Depth (metres; 0, negative or non-finite = invalid) as colour: near blue, far red, the
/// range stretched between the 2nd and 98th percentile of the valid depths so that a few
/// far-away points do not wash the picture out; invalid pixels black.
pub fn depth_colormap(depth: &Image<f32>) -> RgbImage {
    let mut valid: Vec<f32> = depth
        .data
        .iter()
        .copied()
        .filter(|d| d.is_finite() && *d > 0.0)
        .collect();
    let mut out = RgbImage {
        width: depth.width,
        height: depth.height,
        data: vec![[0, 0, 0]; depth.data.len()],
    };
    if valid.is_empty() {
        return out;
    }
    valid.sort_unstable_by(f32::total_cmp);
    let lo = valid[valid.len() * 2 / 100] as f64;
    let hi = valid[(valid.len() * 98 / 100).min(valid.len() - 1)] as f64;
    let span = (hi - lo).max(1e-6);
    for (o, &d) in out.data.iter_mut().zip(&depth.data) {
        if d.is_finite() && d > 0.0 {
            *o = turbo((d as f64 - lo) / span);
        }
    }
    out
}

/// Depth image of an organized cloud: pixel `(u, v)` holds the z of point `v * width + u` in
/// the camera frame (`camera_from_scene`), 0 for non-finite points, points equal to `invalid`
/// and points behind the camera. An unorganized cloud gives a `len x 1` image.
pub fn organized_depth(
    cloud: &PointCloud,
    camera_from_scene: &Isometry3,
    invalid: Option<Point3f>,
) -> Image<f32> {
    let m = camera_from_scene.cast::<f32>();
    Image {
        width: cloud.width,
        height: cloud.height,
        data: cloud
            .points
            .iter()
            .map(|p| {
                if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) || Some(*p) == invalid {
                    return 0.0;
                }
                let z = (m * p).z;
                if z > 0.0 { z } else { 0.0 }
            })
            .collect(),
    }
}

/// The colours of an organized cloud as an image (black where a point is invalid), if it has
/// colours and a consistent shape.
pub fn organized_colors(cloud: &PointCloud, invalid: Option<Point3f>) -> Option<RgbImage> {
    let colors = cloud.colors.as_ref()?;
    if colors.len() != cloud.width * cloud.height || colors.len() != cloud.len() {
        return None;
    }
    Some(Image {
        width: cloud.width,
        height: cloud.height,
        data: colors
            .iter()
            .enumerate()
            .map(|(i, &c)| {
                if cloud.is_finite(i) && Some(cloud.points[i]) != invalid {
                    c
                } else {
                    [0, 0, 0]
                }
            })
            .collect(),
    })
}

/// Projects `points` (scene frame) into `camera` at `camera_from_scene` with a z-buffer, each
/// point a 3x3 pixel splat (a cloud seen from a slightly different viewpoint has gaps between
/// single pixels): the depth image and, when `colors` are given, the colour of the nearest
/// point per pixel (black elsewhere). Points equal to `invalid` or not finite are skipped.
pub fn splat_points(
    points: &[Point3f],
    colors: Option<&[[u8; 3]]>,
    camera: &CameraModel,
    camera_from_scene: &Isometry3,
    invalid: Option<Point3f>,
) -> (Image<f32>, Option<RgbImage>) {
    let (w, h) = (camera.width as usize, camera.height as usize);
    let mut depth: Image<f32> = Image::new(w, h);
    let mut rgb = colors.map(|_| RgbImage::new(w, h));
    let m = camera_from_scene.cast::<f32>();
    // Nearest splat first: a point's own pixel beats the neighbours of another point.
    let mut key = vec![f32::INFINITY; w * h];
    for (i, p) in points.iter().enumerate() {
        if !(p.x.is_finite() && p.y.is_finite() && p.z.is_finite()) || Some(*p) == invalid {
            continue;
        }
        let pc = m * p;
        if (pc.z as f64) <= NEAR_PLANE_M {
            continue;
        }
        let u = (camera.fx * pc.x as f64 / pc.z as f64 + camera.cx).round() as i64;
        let v = (camera.fy * pc.y as f64 / pc.z as f64 + camera.cy).round() as i64;
        for dy in -1i64..=1 {
            for dx in -1i64..=1 {
                let (x, y) = (u + dx, v + dy);
                if x < 0 || y < 0 || x as usize >= w || y as usize >= h {
                    continue;
                }
                let k = y as usize * w + x as usize;
                // Centre pixels win over neighbours at the same depth (a small penalty).
                let penalty = if dx == 0 && dy == 0 { 0.0 } else { 2e-3 };
                let score = pc.z + penalty;
                if score < key[k] {
                    key[k] = score;
                    depth.data[k] = pc.z;
                    if let (Some(img), Some(c)) = (rgb.as_mut(), colors.and_then(|c| c.get(i))) {
                        img.data[k] = *c;
                    }
                }
            }
        }
    }
    (depth, rgb)
}

/// `camera_from_scene` of a camera at `eye` looking at `target`, with `up` (scene frame)
/// towards the top of the image. `None` when `eye == target` or `up` is parallel to the view.
pub fn look_at(eye: &Point3<f64>, target: &Point3<f64>, up: &Vector3<f64>) -> Option<Isometry3> {
    let z = (target - eye).try_normalize(1e-12)?;
    // Image y points down: the part of -up perpendicular to the view.
    let y = (-up + z * up.dot(&z)).try_normalize(1e-9)?;
    let x = y.cross(&z);
    let r = nalgebra::Matrix3::from_rows(&[x.transpose(), y.transpose(), z.transpose()]);
    let rot = nalgebra::UnitQuaternion::from_rotation_matrix(
        &nalgebra::Rotation3::from_matrix_unchecked(r),
    );
    let t = -(rot * eye.coords);
    Some(Isometry3::from_parts(nalgebra::Translation3::from(t), rot))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube(half: f32) -> TriangleMesh {
        crate::primitives::box_mesh([2.0 * half; 3])
    }

    fn cam() -> CameraModel {
        CameraModel::pinhole(160, 120, 200.0, 200.0, 79.5, 59.5)
    }

    #[test]
    fn a_cube_facing_the_camera_tints_its_square_and_outlines_it() {
        // A 0.1 m cube centred 1 m in front of the camera, faces axis-aligned: its front face
        // (z = 0.95) projects to u in 79.5 +- 200 * 0.05 / 0.95 = 79.5 +- 10.53, i.e. pixel
        // centres 69..=90, the same around 59.5 in v (49..=70); the back face hides behind it.
        let mesh = cube(0.05);
        let mut img = RgbImage {
            width: 160,
            height: 120,
            data: vec![[100, 100, 100]; 160 * 120],
        };
        let pose = Isometry3::translation(0.0, 0.0, 1.0);
        let style = OverlayStyle {
            axes: false,
            ..OverlayStyle::found()
        };
        let stats = draw_model(
            &mut img,
            &cam(),
            &Isometry3::identity(),
            OverlayModel::Mesh(&mesh),
            &pose,
            &style,
        );
        // Inside: tinted towards green (not the outline colour).
        let inside = img.get(80, 60);
        assert!(
            inside[1] > 150 && inside[0] < 100 && inside[2] < 100,
            "{inside:?}"
        );
        assert_ne!(inside, style.outline);
        assert_eq!(stats.bbox, Some([69, 49, 90, 70]));
        assert_eq!(stats.filled_pixels, 22 * 22);
        // Outline on the boundary and one pixel outside, halo beyond, background untouched.
        assert_eq!(img.get(69, 60), style.outline);
        assert_eq!(img.get(68, 60), style.outline);
        assert_eq!(img.get(67, 60), HALO);
        assert_eq!(img.get(60, 60), [100, 100, 100]);
        assert_eq!(img.get(5, 5), [100, 100, 100]);
        // Ring of the 24 x 24 square minus the 20 x 20 interior.
        assert_eq!(stats.outline_pixels, 24 * 24 - 20 * 20);
        assert_eq!(stats.origin_px, Some([79.5, 59.5]));
    }

    #[test]
    fn rejected_style_frames_the_picture_and_axes_are_coloured() {
        let mesh = cube(0.05);
        let mut img = RgbImage::new(160, 120);
        // Rotated about z by 30 degrees, 1 m away: the x axis goes right and down.
        let pose = Isometry3::from_parts(
            nalgebra::Translation3::new(0.0, 0.0, 1.0),
            nalgebra::UnitQuaternion::from_euler_angles(0.0, 0.0, 30f64.to_radians()),
        );
        let style = OverlayStyle::rejected();
        draw_model(
            &mut img,
            &cam(),
            &Isometry3::identity(),
            OverlayModel::Mesh(&mesh),
            &pose,
            &style,
        );
        assert_eq!(img.get(0, 0), [230, 0, 0]);
        assert_eq!(img.get(159, 119), [230, 0, 0]);
        assert_eq!(img.get(BORDER_PX, 60), [0, 0, 0]);
        // The x axis (1.2 x the 0.087 m corner distance = 0.104 m): at 5 cm along it the
        // pixel is (79.5 + 200 * 0.05 cos30, 59.5 + 200 * 0.05 sin30) ~ (88.2, 64.5).
        assert_eq!(img.get(88, 64), [255, 0, 0]);
        // The z axis points away from the camera, straight into the image centre.
        assert_eq!(img.get(80, 60), [40, 90, 255]);
    }

    #[test]
    fn points_model_is_drawn_with_a_closed_outline() {
        // A 10 cm x 10 cm grid of points 1 mm apart, 1 m away: a square of 21 x 21 pixels.
        let mut pts = Vec::new();
        for i in 0..=100 {
            for j in 0..=100 {
                pts.push(Point3f::new(
                    -0.05 + i as f32 * 1e-3,
                    -0.05 + j as f32 * 1e-3,
                    0.0,
                ));
            }
        }
        let mut img = RgbImage::new(160, 120);
        let style = OverlayStyle {
            axes: false,
            ..OverlayStyle::found()
        };
        let stats = draw_model(
            &mut img,
            &cam(),
            &Isometry3::identity(),
            OverlayModel::Points(&pts),
            &Isometry3::translation(0.0, 0.0, 1.0),
            &style,
        );
        let [x0, y0, x1, y1] = stats.bbox.unwrap();
        assert!(
            (68..=70).contains(&x0) && (89..=91).contains(&x1),
            "{x0} {x1}"
        );
        assert!(
            (48..=50).contains(&y0) && (69..=71).contains(&y1),
            "{y0} {y1}"
        );
        // No outline inside the square: the interior is all tint.
        for y in (y0 + 2)..=(y1 - 2) {
            for x in (x0 + 2)..=(x1 - 2) {
                assert_ne!(img.get(x, y), style.outline, "{x},{y}");
            }
        }
        assert_eq!(img.get(x0, 60), style.outline);
    }

    #[test]
    fn colormap_runs_from_blue_to_red_and_marks_invalid_black() {
        assert_eq!(turbo(0.0), [48, 18, 59]);
        assert_eq!(turbo(1.0), [125, 8, 4]);
        assert_eq!(turbo(-3.0), turbo(0.0));
        assert_eq!(turbo(f64::NAN), [0, 0, 0]);
        let mid = turbo(0.5);
        assert!(mid[1] > 200, "{mid:?}");
        let depth = Image {
            width: 102,
            height: 1,
            data: (0..102)
                .map(|i| if i < 2 { 0.0 } else { 0.5 + i as f32 * 0.01 })
                .collect(),
        };
        let img = depth_colormap(&depth);
        assert_eq!(img.get(0, 0), [0, 0, 0]);
        assert_eq!(img.get(1, 0), [0, 0, 0]);
        // Near end blue-ish, far end red-ish.
        let near = img.get(2, 0);
        let far = img.get(101, 0);
        assert!(near[2] > near[0], "{near:?}");
        assert!(far[0] > far[2], "{far:?}");
        assert_eq!(depth_colormap(&Image::new(3, 2)).data, vec![[0, 0, 0]; 6]);
    }

    #[test]
    fn organized_depth_and_splat_agree_with_the_camera() {
        let c = cam();
        let mut pts = Vec::new();
        for v in 0..120 {
            for u in 0..160 {
                let z = 1.0 + 0.001 * u as f64;
                let p = Point3::new(
                    (u as f64 - c.cx) / c.fx * z,
                    (v as f64 - c.cy) / c.fy * z,
                    z,
                );
                pts.push(p.cast::<f32>());
            }
        }
        pts[5] = Point3f::origin();
        let mut cloud = PointCloud::from_points(pts);
        cloud.width = 160;
        cloud.height = 120;
        let d = organized_depth(&cloud, &Isometry3::identity(), Some(Point3f::origin()));
        assert_eq!(d.get(5, 0), 0.0);
        assert!((d.get(100, 7) - 1.1).abs() < 1e-6);
        let (s, rgb) = splat_points(&cloud.points, None, &c, &Isometry3::identity(), None);
        assert!(rgb.is_none());
        assert!((s.get(100, 7) - 1.1).abs() < 1e-6);
        // The invalid point (origin) is skipped: its pixel is filled by neighbours' splats.
        assert!(s.get(5, 0) > 0.9);
    }

    #[test]
    fn colours_of_a_cloud_become_the_background() {
        let c = cam();
        let pts: Vec<Point3f> = (0..160 * 120)
            .map(|i| {
                let (u, v) = ((i % 160) as f64, (i / 160) as f64);
                Point3::new((u - c.cx) / c.fx, (v - c.cy) / c.fy, 1.0).cast::<f32>()
            })
            .collect();
        let mut cloud = PointCloud::from_points(pts);
        cloud.colors = Some((0..160 * 120).map(|i| [(i % 160) as u8, 7, 9]).collect());
        cloud.width = 160;
        cloud.height = 120;
        cloud.points[161] = Point3f::origin();
        let img = organized_colors(&cloud, Some(Point3f::origin())).unwrap();
        assert_eq!(img.get(37, 50), [37, 7, 9]);
        assert_eq!(img.get(1, 1), [0, 0, 0]);
        // The same colours splatted through the same camera land on the same pixels.
        let (_, rgb) = splat_points(
            &cloud.points,
            cloud.colors.as_deref(),
            &c,
            &Isometry3::identity(),
            Some(Point3f::origin()),
        );
        assert_eq!(rgb.unwrap().get(37, 50), [37, 7, 9]);
    }

    #[test]
    fn look_at_points_the_optical_axis_at_the_target() {
        let eye = Point3::new(1.0, 0.0, 0.5);
        let target = Point3::new(0.4, 0.1, 0.0);
        let cfs = look_at(&eye, &target, &Vector3::z()).unwrap();
        let t = cfs * target;
        assert!(t.x.abs() < 1e-12 && t.y.abs() < 1e-12 && t.z > 0.0);
        // Something above the target appears higher in the image (smaller y).
        let above = cfs * Point3::new(0.4, 0.1, 0.1);
        assert!(above.y < 0.0);
        assert!((cfs * eye).coords.norm() < 1e-12);
        assert!(look_at(&eye, &eye, &Vector3::z()).is_none());
        assert!(look_at(&eye, &Point3::new(1.0, 0.0, 0.0), &Vector3::z()).is_none());
    }
}
