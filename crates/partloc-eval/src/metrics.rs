//! Pose-error functions of one estimate against one ground-truth pose (BOP definitions:
//! Hodaň et al., "BOP: Benchmark for 6D Object Pose Estimation", ECCV 2018, and the BOP 2019
//! challenge's MSSD / MSPD; ADD and ADD-S from Hinterstoisser et al., ACCV 2012).
//!
//! With model points `x` (model frame), estimate `P_e = (R_e, t_e)`, truth `P_g = (R_g, t_g)` and
//! the object's symmetry transforms `S` (identity included):
//! - rotation error `min_S acos((tr(R_e^T R_g R_S) - 1) / 2)`, degrees;
//! - translation error `|t_e - t_g|` (no symmetry), mm;
//! - ADD `mean_x |P_e x - P_g x|`, ADD-S `mean_x min_y |P_e x - P_g y|`, mm;
//! - MSSD `min_S max_x |P_e x - P_g S x|`, mm; MSPD the same on projected pixels, px.
//!
//! The rotation error uses the trace formula as BOP does; `acos` near 1 limits its resolution
//! to about 1e-6 degrees, so identical rotations may show up to that much error.

use crate::model::EvalModel;
use nalgebra::{Matrix3, Point3, Vector3};
use partloc_core::Point3f;
use partloc_core::knn::NearestNeighbors;

/// Errors of one estimate against one ground-truth instance.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PoseErrors {
    /// Rotation error, degrees (minimum over symmetries).
    pub rot_deg: f64,
    /// Translation error, mm.
    pub trans_mm: f64,
    /// ADD, mm.
    pub add_mm: f64,
    /// ADD-S, mm.
    pub adds_mm: f64,
    /// MSSD, mm.
    pub mssd_mm: f64,
    /// MSPD, pixels.
    pub mspd_px: f64,
}

/// A pose as a plain rotation matrix and translation (metres): the form the metrics use, so
/// that values read from files are used as written.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Rotation.
    pub r: Matrix3<f64>,
    /// Translation, metres.
    pub t: Vector3<f64>,
}

impl From<&partloc_core::Isometry3> for Pose {
    fn from(p: &partloc_core::Isometry3) -> Self {
        Pose {
            r: p.rotation.to_rotation_matrix().into_inner(),
            t: p.translation.vector,
        }
    }
}

impl Pose {
    fn apply(&self, x: &Point3<f64>) -> Vector3<f64> {
        self.r * x.coords + self.t
    }
}

/// Pinhole intrinsics for MSPD (`fx, fy, cx, cy`, pixels).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Focal length x.
    pub fx: f64,
    /// Focal length y.
    pub fy: f64,
    /// Principal point x.
    pub cx: f64,
    /// Principal point y.
    pub cy: f64,
}

/// Projection as the reference does it: `z` with `|z| < 1e-9 mm` is replaced by `1e-9 mm`.
fn project(k: &Intrinsics, p: &Vector3<f64>) -> [f64; 2] {
    let z = if p.z.abs() < 1e-12 { 1e-12 } else { p.z };
    [k.fx * p.x / z + k.cx, k.fy * p.y / z + k.cy]
}

/// `acos((tr(A^T B) - 1) / 2)` in degrees, the argument clamped to `[-1, 1]`.
pub fn rotation_error_deg(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    let tr = (a.transpose() * b).trace();
    ((tr - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees()
}

/// Nearest-neighbour index over a model's points in its own frame, for ADD-S.
///
/// ADD-S is evaluated in the ground-truth model frame: `|P_e x - P_g y| = |R_g^T (P_e x - t_g) - y|`,
/// so one tree per model serves every pose. The kd-tree stores `f32`; the candidate set is
/// widened by 1 µm (far above `f32` rounding of model-sized coordinates) and the final
/// distance is computed in `f64`, so the result is the exact `f64` nearest neighbour.
#[derive(Debug)]
pub struct ModelIndex {
    tree: partloc_cloud::KdTree,
    points_m: Vec<Point3<f64>>,
}

impl ModelIndex {
    /// Indexes the model points.
    pub fn new(model: &EvalModel) -> Result<Self, crate::EvalError> {
        let pts: Vec<Point3f> = model.points_m.iter().map(|p| p.cast::<f32>()).collect();
        let tree = partloc_cloud::KdTree::new(&pts).map_err(|e| crate::EvalError::Model {
            obj_id: model.obj_id,
            reason: e.to_string(),
        })?;
        Ok(ModelIndex {
            tree,
            points_m: model.points_m.clone(),
        })
    }

    /// Exact distance from `q` (model frame, metres) to the nearest model point.
    pub fn nearest_distance(
        &self,
        q: &Point3<f64>,
        scratch: &mut Vec<partloc_core::knn::Neighbor>,
    ) -> f64 {
        let qf = q.cast::<f32>();
        self.tree.knn(&qf, 2, scratch);
        let Some(&n) = scratch.first() else {
            return f64::INFINITY;
        };
        // A clear winner in f32 (runner-up more than the 1 µm margin farther) is the f64
        // nearest too; only near-ties need the ball.
        if scratch
            .get(1)
            .is_none_or(|m| m.dist2.sqrt() > n.dist2.sqrt() + 1e-6)
        {
            return (self.points_m[n.index] - q).norm();
        }
        let r = n.dist2.sqrt() + 1e-6;
        self.tree.within_radius(&qf, r, scratch);
        let mut best = (self.points_m[n.index] - q).norm_squared();
        for c in scratch.iter() {
            best = best.min((self.points_m[c.index] - q).norm_squared());
        }
        best.sqrt()
    }
}

/// All errors of `est` against `gt` for `model`.
pub fn pose_errors(
    model: &EvalModel,
    index: &ModelIndex,
    k: &Intrinsics,
    est: &Pose,
    gt: &Pose,
) -> PoseErrors {
    let x = &model.points_m;
    let pe: Vec<Vector3<f64>> = x.iter().map(|p| est.apply(p)).collect();
    let pe2: Vec<[f64; 2]> = pe.iter().map(|p| project(k, p)).collect();
    let n = x.len() as f64;
    let mut add = 0.0;
    let mut adds = 0.0;
    let mut scratch = Vec::new();
    let rgt = gt.r.transpose();
    for (xi, pei) in x.iter().zip(&pe) {
        add += (pei - gt.apply(xi)).norm();
        let q = Point3::from(rgt * (pei - gt.t));
        adds += index.nearest_distance(&q, &mut scratch);
    }
    let (mut rot, mut mssd, mut mspd) = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
    for (rs, ts) in &model.symmetries {
        let gs = Pose {
            r: gt.r * rs,
            t: gt.r * ts + gt.t,
        };
        rot = rot.min(rotation_error_deg(&est.r, &gs.r));
        let (mut s, mut p) = (0.0f64, 0.0f64);
        for ((xi, pei), pe2i) in x.iter().zip(&pe).zip(&pe2) {
            let g = gs.apply(xi);
            s = s.max((pei - g).norm_squared());
            let g2 = project(k, &g);
            p = p.max((pe2i[0] - g2[0]).powi(2) + (pe2i[1] - g2[1]).powi(2));
        }
        mssd = mssd.min(s.sqrt());
        mspd = mspd.min(p.sqrt());
    }
    PoseErrors {
        rot_deg: rot,
        trans_mm: (est.t - gt.t).norm() * 1e3,
        add_mm: add / n * 1e3,
        adds_mm: adds / n * 1e3,
        mssd_mm: mssd * 1e3,
        mspd_px: mspd,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{MeshF64, ModelPoints};
    use nalgebra::{Rotation3, Translation3, UnitQuaternion};
    use partloc_io::bop::{ContinuousSymmetry, ModelInfo};
    use proptest::prelude::*;

    fn cube_model(symmetric: bool) -> EvalModel {
        let m = partloc_core::shapes::cuboid([-20.0, -20.0, -30.0], [20.0, 20.0, 30.0]);
        let mesh = MeshF64 {
            vertices: m.vertices.iter().map(|p| p.cast::<f64>()).collect(),
            triangles: m.triangles.clone(),
        };
        let info = ModelInfo {
            obj_id: 1,
            diameter_mm: (40.0f64 * 40.0 * 2.0 + 3600.0).sqrt(),
            min_mm: [-20.0, -20.0, -30.0],
            size_mm: [40.0, 40.0, 60.0],
            symmetries_discrete: vec![],
            symmetries_continuous: if symmetric {
                vec![ContinuousSymmetry {
                    axis: Vector3::z(),
                    offset_mm: Vector3::zeros(),
                }]
            } else {
                vec![]
            },
        };
        EvalModel::new(&info, &mesh, ModelPoints::Surface { n: 500, seed: 3 }).unwrap()
    }

    const K: Intrinsics = Intrinsics {
        fx: 600.0,
        fy: 600.0,
        cx: 320.0,
        cy: 240.0,
    };

    fn pose(rx: f64, ry: f64, rz: f64, t: [f64; 3]) -> Pose {
        Pose::from(&partloc_core::Isometry3::from_parts(
            Translation3::new(t[0], t[1], t[2]),
            UnitQuaternion::from_euler_angles(rx, ry, rz),
        ))
    }

    #[test]
    fn identical_poses_have_zero_error() {
        let m = cube_model(false);
        let idx = ModelIndex::new(&m).unwrap();
        let p = pose(0.3, -0.2, 1.0, [0.01, -0.02, 0.6]);
        let e = pose_errors(&m, &idx, &K, &p, &p);
        assert!(e.rot_deg < 2e-6, "{e:?}");
        assert!(e.trans_mm == 0.0 && e.add_mm < 1e-9 && e.adds_mm < 1e-9 && e.mssd_mm < 1e-9);
        assert!(e.mspd_px < 1e-9);
    }

    #[test]
    fn pure_translation_gives_the_offset_for_add_and_mssd() {
        let m = cube_model(false);
        let idx = ModelIndex::new(&m).unwrap();
        let g = pose(0.3, -0.2, 1.0, [0.01, -0.02, 0.6]);
        let mut e = g;
        e.t += Vector3::new(0.003, 0.0, -0.004);
        let r = pose_errors(&m, &idx, &K, &e, &g);
        assert!((r.trans_mm - 5.0).abs() < 1e-9);
        assert!((r.add_mm - 5.0).abs() < 1e-9 && (r.mssd_mm - 5.0).abs() < 1e-9);
        // ADD-S never exceeds ADD.
        assert!(r.adds_mm <= r.add_mm + 1e-12);
    }

    #[test]
    fn symmetric_object_forgives_rotation_about_its_axis() {
        let g = pose(0.3, -0.2, 1.0, [0.01, -0.02, 0.6]);
        // A rotation about the model z axis (the symmetry axis) by 40 degrees.
        let spin = Rotation3::from_axis_angle(&Vector3::z_axis(), 40f64.to_radians());
        let e = Pose {
            r: g.r * spin.matrix(),
            t: g.t,
        };
        let plain = cube_model(false);
        let sym = cube_model(true);
        let rp = pose_errors(&plain, &ModelIndex::new(&plain).unwrap(), &K, &e, &g);
        let rs = pose_errors(&sym, &ModelIndex::new(&sym).unwrap(), &K, &e, &g);
        assert!((rp.rot_deg - 40.0).abs() < 1e-9, "{rp:?}");
        // Sampled every 2 pi / 315: within half a step (0.57 deg) of an exact symmetry.
        assert!(rs.rot_deg < 0.58, "{rs:?}");
        assert!(rs.mssd_mm < rp.mssd_mm * 0.05);
        assert_eq!(rs.add_mm, rp.add_mm);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]
        #[test]
        fn adds_equals_brute_force(a in -3.0f64..3.0, b in -1.5f64..1.5, c in -3.0f64..3.0,
                                   dx in -0.05f64..0.05, dz in -0.05f64..0.05) {
            let m = cube_model(false);
            let idx = ModelIndex::new(&m).unwrap();
            let g = pose(0.1, 0.2, 0.3, [0.0, 0.0, 0.5]);
            let e = pose(a, b, c, [dx, 0.01, 0.5 + dz]);
            let r = pose_errors(&m, &idx, &K, &e, &g);
            let mut brute = 0.0;
            for x in &m.points_m {
                let pe = e.apply(x);
                let d = m.points_m.iter().map(|y| (pe - g.apply(y)).norm()).fold(f64::INFINITY, f64::min);
                brute += d;
            }
            brute = brute / m.points_m.len() as f64 * 1e3;
            prop_assert!((r.adds_mm - brute).abs() < 1e-9 * brute.max(1.0));
            prop_assert!(r.adds_mm <= r.add_mm + 1e-9);
            prop_assert!(r.mssd_mm + 1e-9 >= r.add_mm);
        }
    }
}
