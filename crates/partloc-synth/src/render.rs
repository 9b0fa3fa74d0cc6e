//! Triangle rasteriser with a z-buffer: depth, object id and normal images.
//!
//! The camera is the pinhole part of a [`CameraModel`] (`u = fx x/z + cx`, `v = fy y/z + cy`);
//! lens distortion is ignored, so render with a distortion-free camera (or undistort the images
//! you compare against). Pixel `(x, y)` is sampled at its centre, the integer coordinate `(x, y)`
//! (OpenCV convention), exactly like a ray caster shooting one ray through each pixel centre.
//!
//! Depth is perspective-correct: `1/z` is affine in screen space, so it is interpolated with the
//! screen-space barycentric weights and inverted per pixel. A plane therefore renders to its
//! analytic depth up to floating-point rounding.
//!
//! Triangles are rendered two-sided (the z-buffer keeps the nearest surface, which for a closed
//! mesh is always a front face), so meshes with inconsistent winding still render correctly;
//! the output normal is the face normal turned towards the camera. Triangles are clipped
//! against the near plane `z = NEAR_PLANE_M` before projection.
//!
//! Work is split into fixed bands of image rows rendered in parallel; every pixel sees the
//! triangles in the same order on any thread count (ties keep the first triangle), so the output
//! is bit-identical.

use nalgebra::{Point3, Vector3};
use partloc_core::camera::CameraModel;
use partloc_core::image::Image;
use partloc_core::{Isometry3, TriangleMesh};
use rayon::prelude::*;

/// Near clipping plane (metres in the camera frame).
pub const NEAR_PLANE_M: f64 = 1.0e-3;

/// Rows per parallel work unit.
const BAND_ROWS: usize = 8;

/// One mesh placed in the world.
#[derive(Debug, Clone, Copy)]
pub struct RenderObject<'a> {
    /// The mesh, in metres, in its own frame.
    pub mesh: &'a TriangleMesh,
    /// Pose of the mesh in the world.
    pub world_from_object: Isometry3,
    /// Identifier written into [`RenderOutput::object_id`]; use ids >= 1 (0 is background).
    pub id: u32,
    /// Skip triangles facing away from the camera. Only correct for closed meshes with
    /// outward winding (see [`is_closed_outward`]), where a back face is always hidden behind a
    /// front face; it halves the work. `false` renders both sides.
    pub cull_back_faces: bool,
}

impl<'a> RenderObject<'a> {
    /// A two-sided object (works for any mesh).
    pub fn new(mesh: &'a TriangleMesh, world_from_object: Isometry3, id: u32) -> Self {
        RenderObject {
            mesh,
            world_from_object,
            id,
            cull_back_faces: false,
        }
    }

    /// Culls back faces when the mesh is closed with outward winding (checked here, `O(T)`).
    pub fn auto(mesh: &'a TriangleMesh, world_from_object: Isometry3, id: u32) -> Self {
        RenderObject {
            cull_back_faces: is_closed_outward(mesh),
            ..Self::new(mesh, world_from_object, id)
        }
    }
}

/// Whether every edge of `mesh` is shared by exactly two triangles traversing it in opposite
/// directions (closed, consistently oriented) and the enclosed signed volume is positive
/// (outward winding).
pub fn is_closed_outward(mesh: &TriangleMesh) -> bool {
    if mesh.validate().is_err() || mesh.triangles.is_empty() {
        return false;
    }
    let mut edges: Vec<(u32, u32)> = Vec::with_capacity(3 * mesh.triangles.len());
    let mut vol = 0.0f64;
    for t in &mesh.triangles {
        for k in 0..3 {
            edges.push((t[k], t[(k + 1) % 3]));
        }
        let p = |i: u32| mesh.vertices[i as usize].coords.cast::<f64>();
        vol += p(t[0]).dot(&p(t[1]).cross(&p(t[2])));
    }
    edges.sort_unstable();
    // Each directed edge once, and its twin present.
    if edges.windows(2).any(|w| w[0] == w[1]) {
        return false;
    }
    edges
        .iter()
        .all(|&(a, b)| edges.binary_search(&(b, a)).is_ok())
        && vol > 0.0
}

/// Images rendered by [`render`].
#[derive(Debug, Clone, PartialEq)]
pub struct RenderOutput {
    /// z-depth in metres along the optical axis (not ray length); 0 where there is no surface.
    pub depth_m: Image<f32>,
    /// Id of the visible object; 0 for background.
    pub object_id: Image<u32>,
    /// Unit surface normal in the camera frame, facing the camera; zero for background.
    pub normal_cam: Image<[f32; 3]>,
}

/// A clipped, projected triangle ready for rasterisation.
#[derive(Debug, Clone, Copy)]
struct ScreenTriangle {
    /// Barycentric weight functions (see [`edge_coefficients`]).
    edges: [(f64, f64, f64); 3],
    /// `1/z = a u + b v + c` over the triangle (affine in screen space).
    inv_z_plane: [f64; 3],
    /// Face normal in the camera frame, facing the camera.
    normal: [f32; 3],
    id: u32,
    /// Inclusive pixel bounds.
    x0: usize,
    x1: usize,
    y0: usize,
    y1: usize,
}

/// Calls `f(x, y, [l0, l1, l2])` for every pixel centre `(x, y)` inside the 2-D triangle `p`
/// with `x` in `xr` and `y` in `yr` (inclusive ranges), where `l` are the barycentric weights
/// of the pixel centre. Edges are inclusive (a centre on a shared edge is visited by both
/// triangles; the z-test decides). Degenerate triangles visit nothing.
pub(crate) fn raster_triangle(
    p: &[[f64; 2]; 3],
    xr: (usize, usize),
    yr: (usize, usize),
    mut f: impl FnMut(usize, usize, [f64; 3]),
) {
    let Some(e) = edge_coefficients(p) else {
        return;
    };
    for y in yr.0..=yr.1 {
        let yf = y as f64;
        let Some((xa, xb)) = row_span(&e, yf, xr) else {
            continue;
        };
        for x in xa..=xb {
            let xf = x as f64;
            let l = [
                e[0].0 * xf + e[0].1 * yf + e[0].2,
                e[1].0 * xf + e[1].1 * yf + e[1].2,
                e[2].0 * xf + e[2].1 * yf + e[2].2,
            ];
            f(x, y, l);
        }
    }
}

/// Clips a camera-frame triangle against `z >= NEAR_PLANE_M` (Sutherland–Hodgman, one plane):
/// a polygon of up to 4 corners and its corner count.
fn clip_near(tri: &[Point3<f64>; 3]) -> ([Point3<f64>; 4], usize) {
    let mut out = [Point3::origin(); 4];
    let mut n = 0;
    for i in 0..3 {
        let a = tri[i];
        let b = tri[(i + 1) % 3];
        let a_in = a.z >= NEAR_PLANE_M;
        let b_in = b.z >= NEAR_PLANE_M;
        if a_in {
            out[n] = a;
            n += 1;
        }
        if a_in != b_in {
            let t = (NEAR_PLANE_M - a.z) / (b.z - a.z);
            out[n] = a + (b - a) * t;
            n += 1;
        }
    }
    (out, n)
}

/// Coefficients `(a, b, c)` of the affine function `f(u, v) = a u + b v + c` taking the values
/// `f` at the 2-D points `p`; `None` for a degenerate triangle.
fn affine_plane(p: &[[f64; 2]; 3], f: [f64; 3]) -> Option<[f64; 3]> {
    let (e1, e2) = (
        [p[1][0] - p[0][0], p[1][1] - p[0][1]],
        [p[2][0] - p[0][0], p[2][1] - p[0][1]],
    );
    let det = e1[0] * e2[1] - e1[1] * e2[0];
    if det.abs() < 1e-12 || !det.is_finite() {
        return None;
    }
    let (d1, d2) = (f[1] - f[0], f[2] - f[0]);
    let a = (d1 * e2[1] - d2 * e1[1]) / det;
    let b = (e1[0] * d2 - e2[0] * d1) / det;
    Some([a, b, f[0] - a * p[0][0] - b * p[0][1]])
}

/// Inclusive column span `[xa, xb]` of pixel centres on row `y` inside the 2-D triangle `p`,
/// clamped to `xr`; `None` when the row misses it. `edges` are from [`edge_coefficients`].
#[inline]
fn row_span(edges: &[(f64, f64, f64); 3], y: f64, xr: (usize, usize)) -> Option<(usize, usize)> {
    const EPS: f64 = -1e-10;
    let mut lo = xr.0 as f64;
    let mut hi = xr.1 as f64;
    for &(a, b, c) in edges {
        let r = b * y + c; // weight = a x + r
        if a.abs() < 1e-300 {
            if r < EPS {
                return None;
            }
        } else if a > 0.0 {
            lo = lo.max((EPS - r) / a);
        } else {
            hi = hi.min((EPS - r) / a);
        }
    }
    if lo.is_nan() || hi.is_nan() || lo > hi {
        return None;
    }
    let xa = lo.ceil().max(xr.0 as f64);
    let xb = hi.floor().min(xr.1 as f64);
    (xb >= xa).then_some((xa as usize, xb as usize))
}

/// Barycentric weight functions of triangle `p`: weight `i` is `a x + b y + c` for the `i`-th
/// tuple; `None` when degenerate.
fn edge_coefficients(p: &[[f64; 2]; 3]) -> Option<[(f64, f64, f64); 3]> {
    let area =
        (p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[1][1] - p[0][1]) * (p[2][0] - p[0][0]);
    if area.abs() < 1e-12 || !area.is_finite() {
        return None;
    }
    let inv_area = 1.0 / area;
    let coef = |i: usize, j: usize| {
        let a = -(p[j][1] - p[i][1]) * inv_area;
        let b = (p[j][0] - p[i][0]) * inv_area;
        let c = -(a * p[i][0] + b * p[i][1]);
        (a, b, c)
    };
    Some([coef(1, 2), coef(2, 0), coef(0, 1)])
}

/// Projects and clips every triangle of the scene.
fn setup_triangles(
    scene: &[RenderObject],
    camera: &CameraModel,
    camera_from_world: &Isometry3,
) -> Vec<ScreenTriangle> {
    let (w, h) = (camera.width as usize, camera.height as usize);
    let mut out = Vec::new();
    if w == 0 || h == 0 {
        return out;
    }
    let (fx, fy, cx, cy) = (camera.fx, camera.fy, camera.cx, camera.cy);
    for obj in scene {
        let camera_from_object = camera_from_world * obj.world_from_object;
        let verts: Vec<Point3<f64>> = obj
            .mesh
            .vertices
            .iter()
            .map(|v| camera_from_object * v.cast::<f64>())
            .collect();
        for t in &obj.mesh.triangles {
            let (Some(&a), Some(&b), Some(&c)) = (
                verts.get(t[0] as usize),
                verts.get(t[1] as usize),
                verts.get(t[2] as usize),
            ) else {
                continue;
            };
            if a.z < NEAR_PLANE_M && b.z < NEAR_PLANE_M && c.z < NEAR_PLANE_M {
                continue;
            }
            let mut n: Vector3<f64> = (b - a).cross(&(c - a));
            let len = n.norm();
            if len.is_nan() || len <= 0.0 || !len.is_finite() {
                continue;
            }
            n /= len;
            // Two-sided: turn the normal towards the camera centre (the origin).
            if n.dot(&a.coords) > 0.0 {
                if obj.cull_back_faces {
                    continue;
                }
                n = -n;
            }
            let normal = [n.x as f32, n.y as f32, n.z as f32];
            let (poly, n_poly) = clip_near(&[a, b, c]);
            if n_poly < 3 {
                continue;
            }
            let mut proj = [([0.0f64; 2], 0.0f64); 4];
            for (q, p) in proj.iter_mut().zip(&poly[..n_poly]) {
                *q = ([fx * p.x / p.z + cx, fy * p.y / p.z + cy], 1.0 / p.z);
            }
            for k in 1..n_poly - 1 {
                let corners = [proj[0], proj[k], proj[k + 1]];
                let uv = [corners[0].0, corners[1].0, corners[2].0];
                let umin = uv[0][0].min(uv[1][0]).min(uv[2][0]);
                let umax = uv[0][0].max(uv[1][0]).max(uv[2][0]);
                let vmin = uv[0][1].min(uv[1][1]).min(uv[2][1]);
                let vmax = uv[0][1].max(uv[1][1]).max(uv[2][1]);
                if !(umax >= 0.0 && vmax >= 0.0 && umin <= (w - 1) as f64 && vmin <= (h - 1) as f64)
                {
                    continue;
                }
                let x0 = umin.max(0.0).ceil() as usize;
                let x1 = umax.min((w - 1) as f64).floor();
                let y0 = vmin.max(0.0).ceil() as usize;
                let y1 = vmax.min((h - 1) as f64).floor();
                if x1 < x0 as f64 || y1 < y0 as f64 {
                    continue;
                }
                let Some(inv_z_plane) =
                    affine_plane(&uv, [corners[0].1, corners[1].1, corners[2].1])
                else {
                    continue;
                };
                let Some(edges) = edge_coefficients(&uv) else {
                    continue;
                };
                out.push(ScreenTriangle {
                    edges,
                    inv_z_plane,
                    normal,
                    id: obj.id,
                    x0,
                    x1: x1 as usize,
                    y0,
                    y1: y1 as usize,
                });
            }
        }
    }
    out
}

/// Renders depth, object ids and normals of `scene` seen by `camera` at `camera_from_world`.
pub fn render(
    scene: &[RenderObject],
    camera: &CameraModel,
    camera_from_world: &Isometry3,
) -> RenderOutput {
    let (w, h) = (camera.width as usize, camera.height as usize);
    let tris = setup_triangles(scene, camera, camera_from_world);
    let n_bands = h.div_ceil(BAND_ROWS);
    // Bin triangles into row bands, in scene order (keeps per-pixel order deterministic).
    let mut bands: Vec<Vec<u32>> = vec![Vec::new(); n_bands];
    for (i, t) in tris.iter().enumerate() {
        for b in (t.y0 / BAND_ROWS)..=(t.y1 / BAND_ROWS) {
            bands[b].push(i as u32);
        }
    }
    // 1/z per pixel (0 = empty), converted to depth in place at the end.
    let mut inv_z_buf = vec![0.0f32; w * h];
    let mut ids = vec![0u32; w * h];
    let mut normals = vec![[0.0f32; 3]; w * h];
    inv_z_buf
        .par_chunks_mut(BAND_ROWS * w.max(1))
        .zip(ids.par_chunks_mut(BAND_ROWS * w.max(1)))
        .zip(normals.par_chunks_mut(BAND_ROWS * w.max(1)))
        .zip(bands.par_iter())
        .enumerate()
        .for_each(|(band, (((zb, idb), nb), list))| {
            let row0 = band * BAND_ROWS;
            let row1 = (row0 + BAND_ROWS - 1).min(h - 1);
            for &ti in list {
                let t = &tris[ti as usize];
                let yr = (t.y0.max(row0), t.y1.min(row1));
                if yr.0 > yr.1 {
                    continue;
                }
                let [pa, pb, pc] = t.inv_z_plane;
                for y in yr.0..=yr.1 {
                    let yf = y as f64;
                    let Some((xa, xb)) = row_span(&t.edges, yf, (t.x0, t.x1)) else {
                        continue;
                    };
                    let row = (y - row0) * w;
                    let base = pb * yf + pc;
                    for x in xa..=xb {
                        let iz = (pa * x as f64 + base) as f32;
                        let k = row + x;
                        if iz > zb[k] {
                            zb[k] = iz;
                            idb[k] = t.id;
                            nb[k] = t.normal;
                        }
                    }
                }
            }
        });
    let mut depth = inv_z_buf;
    for d in depth.iter_mut() {
        *d = if *d > 0.0 { 1.0 / *d } else { 0.0 };
    }
    RenderOutput {
        depth_m: Image {
            width: w,
            height: h,
            data: depth,
        },
        object_id: Image {
            width: w,
            height: h,
            data: ids,
        },
        normal_cam: Image {
            width: w,
            height: h,
            data: normals,
        },
    }
}

/// Pixels whose surface point cannot be seen from a second camera displaced by `baseline_m`
/// along the camera's +x axis (the IR projector / right imager of an active stereo sensor):
/// `true` = in the stereo shadow. Both views are rectified (same rows), so the point of pixel
/// `(x, y)` at depth `z` appears in the second view at `u2 = x - fx b / z` in row `y`; it is
/// visible when no surface of the second view's depth map lies in front of it. The second view
/// is rendered with extra columns on the left so points near the image border are still judged.
pub fn stereo_shadow(
    scene: &[RenderObject],
    camera: &CameraModel,
    camera_from_world: &Isometry3,
    depth_m: &Image<f32>,
    baseline_m: f64,
    z_min_m: f64,
) -> Image<bool> {
    let (w, h) = (depth_m.width, depth_m.height);
    let mut shadow = Image::new(w, h);
    if baseline_m <= 0.0 || w == 0 || h == 0 {
        return shadow;
    }
    // Largest disparity of a visible point: fx b / z_min.
    let zmin = z_min_m.max(0.05);
    let margin = (camera.fx * baseline_m / zmin).ceil().min(4.0 * w as f64) as u32;
    let mut cam2 = camera.clone();
    cam2.width = camera.width + margin;
    cam2.cx = camera.cx + margin as f64;
    // p_cam2 = p_cam1 - (b, 0, 0).
    let cam2_from_cam1 = Isometry3::translation(-baseline_m, 0.0, 0.0);
    let second = render(scene, &cam2, &(cam2_from_cam1 * camera_from_world));
    let d2 = &second.depth_m;
    for y in 0..h {
        for x in 0..w {
            let z = depth_m.get(x, y) as f64;
            if z <= 0.0 {
                continue;
            }
            let u2 = x as f64 + margin as f64 - camera.fx * baseline_m / z;
            if u2 < 0.0 || u2 > (d2.width - 1) as f64 {
                continue;
            }
            let ua = u2.floor() as usize;
            let ub = (ua + 1).min(d2.width - 1);
            // The surface through the point lies between the depths at the two neighbouring
            // pixel centres; an occluder makes both of them clearly nearer.
            let near_a = d2.get(ua, y) as f64;
            let near_b = d2.get(ub, y) as f64;
            let reach = |d: f64| if d > 0.0 { d } else { f64::INFINITY };
            let tol = 1.0e-3 + 2.0e-3 * z;
            if z > reach(near_a).max(reach(near_b)) + tol {
                shadow.set(x, y, true);
            }
        }
    }
    shadow
}

#[cfg(test)]
mod tests {
    use super::*;
    use partloc_core::Point3f;

    fn cam() -> CameraModel {
        CameraModel::pinhole(64, 48, 50.0, 50.0, 31.5, 23.5)
    }

    fn quad(z: f32, half: f32) -> TriangleMesh {
        TriangleMesh {
            vertices: vec![
                Point3f::new(-half, -half, z),
                Point3f::new(half, -half, z),
                Point3f::new(half, half, z),
                Point3f::new(-half, half, z),
            ],
            triangles: vec![[0, 1, 2], [0, 2, 3]],
        }
    }

    #[test]
    fn raster_covers_each_centre_of_a_split_square_once_or_twice_on_the_diagonal() {
        let a = [[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]];
        let b = [[0.0, 0.0], [4.0, 4.0], [0.0, 4.0]];
        let mut count = [[0u32; 5]; 5];
        raster_triangle(&a, (0, 4), (0, 4), |x, y, _| count[y][x] += 1);
        raster_triangle(&b, (0, 4), (0, 4), |x, y, _| count[y][x] += 1);
        for y in 0..5 {
            for x in 0..5 {
                let expect = if x == y { 2 } else { 1 };
                assert_eq!(count[y][x], expect, "pixel {x},{y}");
            }
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(32))]
        #[test]
        fn any_plane_renders_its_analytic_depth(
            rx in -1.0f64..1.0, ry in -1.0f64..1.0, rz in -3.0f64..3.0,
            tx in -0.1f64..0.1, ty in -0.1f64..0.1, tz in 0.3f64..2.0,
        ) {
            let c = cam();
            let plane = quad(0.0, 5.0);
            let pose = Isometry3::from_parts(
                nalgebra::Translation3::new(tx, ty, tz),
                nalgebra::UnitQuaternion::from_euler_angles(rx, ry, rz),
            );
            let out = render(&[RenderObject::new(&plane, pose, 1)], &c, &Isometry3::identity());
            let n = pose.rotation * Vector3::z();
            let p0 = pose.translation.vector;
            for y in 0..c.height as usize {
                for x in 0..c.width as usize {
                    let r = Vector3::new((x as f64 - c.cx) / c.fx, (y as f64 - c.cy) / c.fy, 1.0);
                    let z = n.dot(&p0) / n.dot(&r);
                    let got = out.depth_m.get(x, y) as f64;
                    let q = pose.inverse() * Point3::from(r * z);
                    if z > NEAR_PLANE_M && q.x.abs() < 4.99 && q.y.abs() < 4.99 {
                        proptest::prop_assert!((got - z).abs() < 1e-5 * z.max(1.0), "{} vs {}", got, z);
                    } else if !(q.x.abs() < 5.01 && q.y.abs() < 5.01 && z > 0.0) {
                        proptest::prop_assert_eq!(got, 0.0);
                    }
                }
            }
        }
    }

    #[test]
    fn nearer_object_wins_and_ids_are_written() {
        let far = quad(1.0, 1.0);
        let near = quad(0.5, 0.05);
        let scene = [
            RenderObject::new(&far, Isometry3::identity(), 1),
            RenderObject::new(&near, Isometry3::identity(), 2),
        ];
        let out = render(&scene, &cam(), &Isometry3::identity());
        assert_eq!(out.object_id.get(31, 23), 2);
        assert!((out.depth_m.get(31, 23) - 0.5).abs() < 1e-6);
        assert_eq!(out.object_id.get(0, 0), 1);
        assert!((out.depth_m.get(0, 0) - 1.0).abs() < 1e-6);
        // Normal faces the camera.
        assert!(out.normal_cam.get(0, 0)[2] < -0.999);
    }

    #[test]
    fn triangle_crossing_the_camera_plane_is_clipped() {
        // A floor plane y = 0.1 from z = -1 to z = 3: half behind the camera.
        let floor = TriangleMesh {
            vertices: vec![
                Point3f::new(-1.0, 0.1, -1.0),
                Point3f::new(1.0, 0.1, -1.0),
                Point3f::new(1.0, 0.1, 3.0),
                Point3f::new(-1.0, 0.1, 3.0),
            ],
            triangles: vec![[0, 1, 2], [0, 2, 3]],
        };
        let c = cam();
        let out = render(
            &[RenderObject::new(&floor, Isometry3::identity(), 1)],
            &c,
            &Isometry3::identity(),
        );
        // Row v at the bottom of the image sees the floor at z = fy * 0.1 / (v - cy).
        let v = 47usize;
        let expect = c.fy * 0.1 / (v as f64 - c.cy);
        let got = out.depth_m.get(31, v) as f64;
        assert!((got - expect).abs() < 1e-6, "{got} vs {expect}");
        // Above the horizon nothing.
        assert_eq!(out.depth_m.get(31, 10), 0.0);
    }

    #[test]
    fn stereo_shadow_behind_a_step() {
        // A small plate in front of a wall: the wall region just to the right of the plate (in
        // the image) is hidden from a camera displaced along +x... the shadow falls on the side
        // of the plate facing away from the second camera, i.e. to the left in the image.
        let wall = quad(1.0, 2.0);
        let plate = quad(0.5, 0.1);
        let scene = [
            RenderObject::new(&wall, Isometry3::identity(), 1),
            RenderObject::new(&plate, Isometry3::identity(), 2),
        ];
        let c = CameraModel::pinhole(200, 100, 100.0, 100.0, 99.5, 49.5);
        let out = render(&scene, &c, &Isometry3::identity());
        let s = stereo_shadow(&scene, &c, &Isometry3::identity(), &out.depth_m, 0.05, 0.1);
        // Plate spans u in [99.5 - 20, 99.5 + 20] at z 0.5. Wall point at u is seen in view 2
        // at u - 5 (z = 1); the plate occupies u2 in [79.5-10, 119.5-10] there. So wall pixels
        // with u - 5 in [69.5, 109.5] -> u in [74.5, 114.5] behind the plate: the visible wall
        // pixels u in [75, 79] are shadowed, u = 121 is not.
        for u in 75..=79 {
            assert!(s.get(u, 50), "u {u}");
        }
        assert!(!s.get(70, 50));
        assert!(!s.get(121, 50));
        assert!(!s.get(100, 50), "plate itself is visible");
    }
}
