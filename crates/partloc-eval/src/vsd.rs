//! Visible Surface Discrepancy (Hodaň et al., ECCV 2016 / BOP 2019 variant) as `bop_eval.py`
//! computes it: depth of the model at the estimated and true poses by ray casting through every
//! pixel centre, visibility against the test depth with tolerance `delta = 15 mm`, and the cost
//! `(#{inter: |d_g - d_e| >= tau d} + #(union \ inter)) / #union` for tau = 0.05 .. 0.5.

use crate::metrics::{Intrinsics, Pose};
use crate::model::MeshF64;
use nalgebra::Vector3;

/// Visibility tolerance, mm.
pub const DELTA_MM: f64 = 15.0;

/// Misalignment tolerances as fractions of the diameter.
pub fn taus() -> Vec<f64> {
    (1..=10).map(|i| 0.05 * i as f64).collect()
}

/// Correctness thresholds on the VSD cost.
pub fn thetas() -> Vec<f64> {
    (1..=10).map(|i| 0.05 * i as f64).collect()
}

/// A rendered depth (mm, z along the optical axis; 0 = no surface) over a window of the image.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthWindow {
    /// First column.
    pub x0: usize,
    /// First row.
    pub y0: usize,
    /// Columns.
    pub w: usize,
    /// Rows.
    pub h: usize,
    /// Depth in mm, row-major over the window.
    pub depth_mm: Vec<f64>,
}

impl DepthWindow {
    fn at(&self, x: usize, y: usize) -> f64 {
        if x < self.x0 || y < self.y0 || x >= self.x0 + self.w || y >= self.y0 + self.h {
            0.0
        } else {
            self.depth_mm[(y - self.y0) * self.w + (x - self.x0)]
        }
    }
}

/// Depth of `mesh_mm` (model frame, mm) at `pose` (metres), ray cast through the pixel
/// centres of a `width x height` image: the ray of pixel `(u, v)` has direction
/// `((u - cx)/fx, (v - cy)/fy, 1)`, so the hit parameter is the z depth (Möller and Trumbore
/// 1997 ray-triangle test, both faces).
pub fn render_depth(
    mesh_mm: &MeshF64,
    pose: &Pose,
    k: &Intrinsics,
    width: usize,
    height: usize,
) -> DepthWindow {
    let t_mm = pose.t * 1e3;
    let v: Vec<Vector3<f64>> = mesh_mm
        .vertices
        .iter()
        .map(|p| pose.r * p.coords + t_mm)
        .collect();
    let proj = |p: &Vector3<f64>| (k.fx * p.x / p.z + k.cx, k.fy * p.y / p.z + k.cy);
    // Window: the projected bounds of the vertices in front of the camera (all of the image
    // when part of the model is behind it).
    let (mut u0, mut u1, mut v0, mut v1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    let mut behind = false;
    for p in &v {
        if p.z <= 1e-9 {
            behind = true;
            continue;
        }
        let (u, w) = proj(p);
        u0 = u0.min(u);
        u1 = u1.max(u);
        v0 = v0.min(w);
        v1 = v1.max(w);
    }
    let clamp = |a: f64, n: usize| a.max(0.0).min(n as f64 - 1.0);
    let (x0, x1, y0, y1) = if behind || !u0.is_finite() {
        (0, width.saturating_sub(1), 0, height.saturating_sub(1))
    } else {
        (
            clamp((u0 - 1.0).floor(), width) as usize,
            clamp((u1 + 1.0).ceil(), width) as usize,
            clamp((v0 - 1.0).floor(), height) as usize,
            clamp((v1 + 1.0).ceil(), height) as usize,
        )
    };
    let (w, h) = (x1 + 1 - x0, y1 + 1 - y0);
    let mut depth = vec![f64::INFINITY; w * h];
    for t in &mesh_mm.triangles {
        let (a, b, c) = (v[t[0] as usize], v[t[1] as usize], v[t[2] as usize]);
        // Pixel range of this triangle.
        let (tx0, tx1, ty0, ty1) = if a.z > 1e-9 && b.z > 1e-9 && c.z > 1e-9 {
            let (pa, pb, pc) = (proj(&a), proj(&b), proj(&c));
            let lo_u = pa.0.min(pb.0).min(pc.0).floor().max(x0 as f64);
            let hi_u = pa.0.max(pb.0).max(pc.0).ceil().min(x1 as f64);
            let lo_v = pa.1.min(pb.1).min(pc.1).floor().max(y0 as f64);
            let hi_v = pa.1.max(pb.1).max(pc.1).ceil().min(y1 as f64);
            if lo_u > hi_u || lo_v > hi_v {
                continue;
            }
            (lo_u as usize, hi_u as usize, lo_v as usize, hi_v as usize)
        } else {
            (x0, x1, y0, y1)
        };
        let e1 = b - a;
        let e2 = c - a;
        for y in ty0..=ty1 {
            for x in tx0..=tx1 {
                let d = Vector3::new((x as f64 - k.cx) / k.fx, (y as f64 - k.cy) / k.fy, 1.0);
                let p = d.cross(&e2);
                let det = e1.dot(&p);
                if det.abs() < 1e-15 {
                    continue;
                }
                let inv = 1.0 / det;
                let s = -a;
                let bu = s.dot(&p) * inv;
                if !(0.0..=1.0).contains(&bu) {
                    continue;
                }
                let q = s.cross(&e1);
                let bv = d.dot(&q) * inv;
                if bv < 0.0 || bu + bv > 1.0 {
                    continue;
                }
                let tt = e2.dot(&q) * inv;
                let cell = &mut depth[(y - y0) * w + (x - x0)];
                if tt > 0.0 && tt < *cell {
                    *cell = tt;
                }
            }
        }
    }
    for d in &mut depth {
        if !d.is_finite() {
            *d = 0.0;
        }
    }
    DepthWindow {
        x0,
        y0,
        w,
        h,
        depth_mm: depth,
    }
}

/// Distance from the camera centre of the surface point seen at pixel `(x, y)` with depth `d`.
fn dist(k: &Intrinsics, x: usize, y: usize, d: f64) -> f64 {
    let px = (x as f64 - k.cx) * d / k.fx;
    let py = (y as f64 - k.cy) * d / k.fy;
    (px * px + py * py + d * d).sqrt()
}

/// VSD costs for every tau of [`taus`]: `test_mm(x, y)` is the test depth (mm, 0 = invalid).
pub fn vsd_costs(
    test_mm: &dyn Fn(usize, usize) -> f64,
    est: &DepthWindow,
    gt: &DepthWindow,
    k: &Intrinsics,
    diameter_mm: f64,
) -> Vec<f64> {
    let taus = taus();
    let x0 = est.x0.min(gt.x0);
    let y0 = est.y0.min(gt.y0);
    let x1 = (est.x0 + est.w).max(gt.x0 + gt.w);
    let y1 = (est.y0 + est.h).max(gt.y0 + gt.h);
    let (mut n_union, mut n_inter) = (0usize, 0usize);
    let mut over = vec![0usize; taus.len()];
    for y in y0..y1 {
        for x in x0..x1 {
            let (de, dg) = (est.at(x, y), gt.at(x, y));
            if de <= 0.0 && dg <= 0.0 {
                continue;
            }
            let dt = dist(k, x, y, test_mm(x, y));
            let de = dist(k, x, y, de);
            let dg = dist(k, x, y, dg);
            let vis_gt = (dg - dt <= DELTA_MM || dt == 0.0) && dg > 0.0;
            let mut vis_est = (de - dt <= DELTA_MM || dt == 0.0) && de > 0.0;
            vis_est |= vis_gt && de > 0.0;
            if vis_gt || vis_est {
                n_union += 1;
            }
            if vis_gt && vis_est {
                n_inter += 1;
                let dd = (dg - de).abs() / diameter_mm;
                for (o, tau) in over.iter_mut().zip(&taus) {
                    if dd >= *tau {
                        *o += 1;
                    }
                }
            }
        }
    }
    if n_union == 0 {
        return vec![1.0; taus.len()];
    }
    let comp = n_union - n_inter;
    over.iter()
        .map(|&o| (o + comp) as f64 / n_union as f64)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    fn cube_mm() -> MeshF64 {
        let m = partloc_core::shapes::cuboid([-20.0, -20.0, -20.0], [20.0, 20.0, 20.0]);
        MeshF64 {
            vertices: m.vertices.iter().map(|p| p.cast::<f64>()).collect(),
            triangles: m.triangles.clone(),
        }
    }

    const K: Intrinsics = Intrinsics {
        fx: 500.0,
        fy: 500.0,
        cx: 80.0,
        cy: 60.0,
    };

    #[test]
    fn cube_front_face_depth_and_silhouette() {
        let pose = Pose {
            r: Matrix3::identity(),
            t: Vector3::new(0.0, 0.0, 0.5),
        };
        let d = render_depth(&cube_mm(), &pose, &K, 160, 120);
        // Front face at z = 480 mm, half width 20 mm -> 500 * 20 / 480 = 20.8 px.
        assert_eq!(d.at(80, 60), 480.0);
        assert!((d.at(100, 60) - 480.0).abs() < 1e-9);
        assert_eq!(d.at(102, 60), 0.0);
        let inside = d.depth_mm.iter().filter(|&&v| v > 0.0).count();
        assert_eq!(inside, 41 * 41);
    }

    #[test]
    fn vsd_is_zero_for_the_truth_and_one_when_disjoint() {
        let g = Pose {
            r: Matrix3::identity(),
            t: Vector3::new(0.0, 0.0, 0.5),
        };
        let dg = render_depth(&cube_mm(), &g, &K, 160, 120);
        let test = |x: usize, y: usize| dg.at(x, y);
        let c = vsd_costs(&test, &dg, &dg, &K, 69.3);
        assert!(c.iter().all(|&v| v == 0.0), "{c:?}");
        let e = Pose {
            r: Matrix3::identity(),
            t: Vector3::new(0.1, 0.0, 0.5),
        };
        let de = render_depth(&cube_mm(), &e, &K, 160, 120);
        let c = vsd_costs(&test, &de, &dg, &K, 69.3);
        assert!(c.iter().all(|&v| v == 1.0), "{c:?}");
        // Depth off by 10 mm (0.144 d): costs 1 for tau <= 0.1, 0 above.
        let e = Pose {
            r: Matrix3::identity(),
            t: Vector3::new(0.0, 0.0, 0.51),
        };
        let test = |x: usize, y: usize| if dg.at(x, y) > 0.0 { 480.0 } else { 0.0 };
        let de = render_depth(&cube_mm(), &e, &K, 160, 120);
        let c = vsd_costs(&test, &de, &dg, &K, 69.3);
        assert!(c[0] > 0.9 && c[1] > 0.9 && c[2] < 0.2, "{c:?}");
    }
}
