//! A small frame graph and the rotation conversions users meet in robot cells.
//!
//! [`FrameGraph`] holds named frames connected by rigid transforms (`target_from_source`) and
//! answers `target_from_source` for any two connected frames by composing and inverting along
//! the path. The conversion helpers complete `partloc_core::transform` (matrices, quaternions in
//! both orders, rpy) with intrinsic ZYX and XYZ Euler angles that handle gimbal lock, and
//! axis + angle pairs.

use crate::error::HandEyeError;
use nalgebra::{Unit, UnitQuaternion, Vector3};
use partloc_core::Isometry3;
pub use partloc_core::transform::{
    axis_angle, isometry_from_row_major, quaternion_from_wxyz, quaternion_from_xyzw,
    rotation_from_axis_angle, row_major, wxyz, xyzw,
};
use std::collections::VecDeque;

/// Named frames and the transforms between them (a forest: adding a transform that would close
/// a loop is refused, so every answer is unique).
#[derive(Debug, Clone, Default)]
pub struct FrameGraph {
    names: Vec<String>,
    /// `(target, source, target_from_source)`.
    edges: Vec<(usize, usize, Isometry3)>,
}

impl FrameGraph {
    /// An empty graph.
    pub fn new() -> Self {
        FrameGraph::default()
    }

    /// The frame names, in the order they were first mentioned.
    pub fn frames(&self) -> Vec<&str> {
        self.names.iter().map(String::as_str).collect()
    }

    /// True when a frame of that name exists.
    pub fn contains(&self, name: &str) -> bool {
        self.id(name).is_some()
    }

    fn id(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    fn id_or_insert(&mut self, name: &str) -> usize {
        match self.id(name) {
            Some(i) => i,
            None => {
                self.names.push(name.to_string());
                self.names.len() - 1
            }
        }
    }

    /// Adds `target_from_source` (`p_target = T * p_source`). Replaces an existing transform
    /// between the same two frames (in either direction); refuses one that would make a second
    /// path between frames that are already connected.
    pub fn add_transform(
        &mut self,
        target: &str,
        source: &str,
        target_from_source: Isometry3,
    ) -> Result<(), HandEyeError> {
        if target == source {
            return Err(HandEyeError::Frames(format!(
                "a transform from '{source}' to itself"
            )));
        }
        if let (Some(t), Some(s)) = (self.id(target), self.id(source)) {
            if let Some(e) = self
                .edges
                .iter_mut()
                .find(|e| (e.0 == t && e.1 == s) || (e.0 == s && e.1 == t))
            {
                *e = (t, s, target_from_source);
                return Ok(());
            }
            if self.path_ids(t, s).is_some() {
                return Err(HandEyeError::Frames(format!(
                    "'{target}' and '{source}' are already connected (via {}); a second path \
                     would make the answer ambiguous",
                    self.path(target, source).unwrap_or_default().join(" -> ")
                )));
            }
        }
        let t = self.id_or_insert(target);
        let s = self.id_or_insert(source);
        self.edges.push((t, s, target_from_source));
        Ok(())
    }

    /// Frames from `target` to `source` along the connecting path.
    fn path_ids(&self, target: usize, source: usize) -> Option<Vec<usize>> {
        let n = self.names.len();
        let mut prev = vec![usize::MAX; n];
        let mut queue = VecDeque::from([target]);
        prev[target] = target;
        while let Some(f) = queue.pop_front() {
            if f == source {
                let mut path = vec![source];
                let mut c = source;
                while c != target {
                    c = prev[c];
                    path.push(c);
                }
                path.reverse();
                return Some(path);
            }
            for e in &self.edges {
                let next = if e.0 == f {
                    e.1
                } else if e.1 == f {
                    e.0
                } else {
                    continue;
                };
                if prev[next] == usize::MAX {
                    prev[next] = f;
                    queue.push_back(next);
                }
            }
        }
        None
    }

    fn known(&self, name: &str) -> Result<usize, HandEyeError> {
        self.id(name).ok_or_else(|| {
            HandEyeError::Frames(format!(
                "unknown frame '{name}' (known: {})",
                self.names.join(", ")
            ))
        })
    }

    /// Frame names along the path from `target` to `source`.
    pub fn path(&self, target: &str, source: &str) -> Result<Vec<String>, HandEyeError> {
        let (t, s) = (self.known(target)?, self.known(source)?);
        self.path_ids(t, s)
            .map(|p| p.into_iter().map(|i| self.names[i].clone()).collect())
            .ok_or_else(|| {
                HandEyeError::Frames(format!(
                    "no chain of transforms from '{source}' to '{target}'"
                ))
            })
    }

    /// `target_from_source`, composed along the path (inverting edges walked backwards).
    pub fn lookup(&self, target: &str, source: &str) -> Result<Isometry3, HandEyeError> {
        let (t, s) = (self.known(target)?, self.known(source)?);
        let path = self.path_ids(t, s).ok_or_else(|| {
            HandEyeError::Frames(format!(
                "no chain of transforms from '{source}' to '{target}'"
            ))
        })?;
        let mut acc = Isometry3::identity();
        for w in path.windows(2) {
            let (a, b) = (w[0], w[1]);
            // acc = target_from_a; append a_from_b.
            let a_from_b = self
                .edges
                .iter()
                .find_map(|e| {
                    if e.0 == a && e.1 == b {
                        Some(e.2)
                    } else if e.0 == b && e.1 == a {
                        Some(e.2.inverse())
                    } else {
                        None
                    }
                })
                .ok_or_else(|| HandEyeError::Frames("internal: edge vanished".into()))?;
            acc *= a_from_b;
        }
        Ok(acc)
    }
}

/// Euler-angle conventions. Angles are radians, listed in the order the convention names them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Euler {
    /// `[roll, pitch, yaw]`, `R = Rz(yaw) Ry(pitch) Rx(roll)`: ROS `rpy`, URDF, extrinsic XYZ
    /// (the convention of `partloc_core::transform::rpy`).
    Rpy,
    /// `[a, b, c]`, intrinsic Z-Y'-X'': `R = Rz(a) Ry(b) Rx(c)` (KUKA `A B C`, ABB `EulerZYX`
    /// argument order); the same rotation as `Rpy` with the angles reversed.
    Zyx,
    /// `[a, b, c]`, intrinsic X-Y'-Z'': `R = Rx(a) Ry(b) Rz(c)` (Stäubli, many CAD systems).
    Xyz,
}

fn rx(a: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), a)
}
fn ry(a: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::y_axis(), a)
}
fn rz(a: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a)
}

/// Rotation from Euler angles.
pub fn rotation_from_euler(convention: Euler, angles: [f64; 3]) -> UnitQuaternion<f64> {
    let [a, b, c] = angles;
    match convention {
        Euler::Rpy => rz(c) * ry(b) * rx(a),
        Euler::Zyx => rz(a) * ry(b) * rx(c),
        Euler::Xyz => rx(a) * ry(b) * rz(c),
    }
}

/// Euler angles of a rotation, middle angle in `[-pi/2, pi/2]`. At gimbal lock (middle angle
/// `+-pi/2`) the first angle is set to 0 and the third takes the whole rotation about the
/// remaining axis.
pub fn euler_from_rotation(convention: Euler, q: &UnitQuaternion<f64>) -> [f64; 3] {
    let m = q.to_rotation_matrix().into_inner();
    let lock = 1.0 - 1e-12;
    match convention {
        Euler::Rpy | Euler::Zyx => {
            // R = Rz(z) Ry(y) Rx(x): R20 = -sin y.
            let s = (-m[(2, 0)]).clamp(-1.0, 1.0);
            let (z, y, x) = if s.abs() > lock {
                // y = +-pi/2: only z - x (or z + x) is defined; put it in x.
                let y = s.signum() * std::f64::consts::FRAC_PI_2;
                let x = if s > 0.0 {
                    m[(0, 1)].atan2(m[(1, 1)])
                } else {
                    (-m[(0, 1)]).atan2(m[(1, 1)])
                };
                (0.0, y, x)
            } else {
                let y = s.atan2((m[(0, 0)].powi(2) + m[(1, 0)].powi(2)).sqrt());
                (m[(1, 0)].atan2(m[(0, 0)]), y, m[(2, 1)].atan2(m[(2, 2)]))
            };
            if convention == Euler::Rpy {
                [x, y, z]
            } else {
                [z, y, x]
            }
        }
        Euler::Xyz => {
            // R = Rx(a) Ry(b) Rz(c): R02 = sin b.
            let s = m[(0, 2)].clamp(-1.0, 1.0);
            if s.abs() > lock {
                let b = s.signum() * std::f64::consts::FRAC_PI_2;
                // With a = 0: R10 = sin c, R11 = cos c.
                [0.0, b, m[(1, 0)].atan2(m[(1, 1)])]
            } else {
                let b = s.atan2((m[(1, 2)].powi(2) + m[(2, 2)].powi(2)).sqrt());
                [
                    (-m[(1, 2)]).atan2(m[(2, 2)]),
                    b,
                    (-m[(0, 1)]).atan2(m[(0, 0)]),
                ]
            }
        }
    }
}

/// Rotation from a unit axis and an angle (radians); fails for a zero or non-finite axis.
pub fn rotation_from_axis_and_angle(
    axis: Vector3<f64>,
    angle: f64,
) -> Result<UnitQuaternion<f64>, HandEyeError> {
    if !(axis.iter().all(|v| v.is_finite()) && angle.is_finite()) {
        return Err(HandEyeError::Frames("axis or angle is not finite".into()));
    }
    let unit = Unit::try_new(axis, 1e-12)
        .ok_or_else(|| HandEyeError::Frames(format!("rotation axis {axis:?} has no direction")))?;
    Ok(UnitQuaternion::from_axis_angle(&unit, angle))
}

/// Unit axis and angle in `[0, pi]` of a rotation (axis `z` for the identity).
pub fn axis_and_angle(q: &UnitQuaternion<f64>) -> (Vector3<f64>, f64) {
    match q.axis_angle() {
        Some((axis, angle)) => (axis.into_inner(), angle),
        None => (Vector3::z(), 0.0),
    }
}

/// Pose from a translation (metres) and a `[w, x, y, z]` quaternion.
pub fn isometry_from_t_wxyz(t: [f64; 3], q: [f64; 4]) -> Result<Isometry3, HandEyeError> {
    let rot = quaternion_from_wxyz(q).map_err(HandEyeError::Frames)?;
    Ok(Isometry3::from_parts(t.into(), rot))
}

/// Pose from a translation (metres) and an `[x, y, z, w]` quaternion.
pub fn isometry_from_t_xyzw(t: [f64; 3], q: [f64; 4]) -> Result<Isometry3, HandEyeError> {
    let rot = quaternion_from_xyzw(q).map_err(HandEyeError::Frames)?;
    Ok(Isometry3::from_parts(t.into(), rot))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{pose_distance, rotation_distance};
    use proptest::prelude::*;

    fn iso(a: f64, b: f64, c: f64, x: f64, y: f64, z: f64) -> Isometry3 {
        Isometry3::new(Vector3::new(x, y, z), Vector3::new(a, b, c))
    }

    #[test]
    fn graph_composes_and_inverts() {
        let base_from_tcp = iso(0.1, 0.2, -0.3, 0.5, 0.1, 0.4);
        let tcp_from_target = iso(1.5, -0.2, 0.1, 0.02, -0.1, 0.06);
        let base_from_camera = iso(-2.0, 0.4, 0.3, 1.0, 0.12, 0.55);
        let mut g = FrameGraph::new();
        g.add_transform("base", "tcp", base_from_tcp).unwrap();
        g.add_transform("tcp", "target", tcp_from_target).unwrap();
        g.add_transform("base", "camera", base_from_camera).unwrap();
        let camera_from_target = g.lookup("camera", "target").unwrap();
        let expect = base_from_camera.inverse() * base_from_tcp * tcp_from_target;
        let (r, t) = pose_distance(&camera_from_target, &expect);
        assert!(r < 1e-15 && t < 1e-15);
        let (r, t) = pose_distance(&g.lookup("target", "camera").unwrap(), &expect.inverse());
        assert!(r < 1e-15 && t < 1e-15);
        assert_eq!(
            g.path("camera", "target").unwrap(),
            ["camera", "base", "tcp", "target"]
        );
        assert!(g.lookup("base", "base").unwrap().rotation.angle() == 0.0);
        // A loop is refused, a replacement is not.
        let e = g
            .add_transform("camera", "tcp", Isometry3::identity())
            .unwrap_err();
        assert!(e.to_string().contains("already connected"), "{e}");
        g.add_transform("tcp", "base", base_from_tcp.inverse())
            .unwrap();
        let e = g.lookup("camera", "flange").unwrap_err().to_string();
        assert!(
            e.contains("unknown frame 'flange'") && e.contains("camera"),
            "{e}"
        );
        g.add_transform("world", "table", Isometry3::identity())
            .unwrap();
        assert!(
            g.lookup("world", "camera")
                .unwrap_err()
                .to_string()
                .contains("no chain")
        );
    }

    #[test]
    fn euler_conventions_by_hand() {
        let (a, b, c) = (0.3, -0.4, 1.1);
        let xyz = rotation_from_euler(Euler::Xyz, [a, b, c]);
        let m =
            rx(a).to_rotation_matrix() * ry(b).to_rotation_matrix() * rz(c).to_rotation_matrix();
        assert!((xyz.to_rotation_matrix().matrix() - m.matrix()).norm() < 1e-15);
        let rpy = rotation_from_euler(Euler::Rpy, [a, b, c]);
        assert!(
            rotation_distance(&rpy, &partloc_core::transform::rotation_from_rpy(a, b, c)) < 1e-15
        );
        assert!(rotation_distance(&rpy, &rotation_from_euler(Euler::Zyx, [c, b, a])) < 1e-15);
        // 90 deg about z: rpy yaw = pi/2.
        let e = euler_from_rotation(Euler::Rpy, &rz(std::f64::consts::FRAC_PI_2));
        assert!((e[2] - std::f64::consts::FRAC_PI_2).abs() < 1e-15 && e[0].abs() < 1e-15);
    }

    #[test]
    fn axis_angle_pairs() {
        let q = rotation_from_axis_and_angle(Vector3::new(0.0, 2.0, 0.0), 0.5).unwrap();
        let (axis, angle) = axis_and_angle(&q);
        assert!((axis - Vector3::y()).norm() < 1e-15 && (angle - 0.5).abs() < 1e-15);
        assert!(rotation_from_axis_and_angle(Vector3::zeros(), 1.0).is_err());
        assert_eq!(axis_and_angle(&UnitQuaternion::identity()).1, 0.0);
    }

    proptest! {
        #[test]
        fn euler_round_trips(a in -3.1f64..3.1, b in -1.55f64..1.55, c in -3.1f64..3.1, k in 0usize..3) {
            let conv = [Euler::Rpy, Euler::Zyx, Euler::Xyz][k];
            let q = rotation_from_euler(conv, [a, b, c]);
            let e = euler_from_rotation(conv, &q);
            prop_assert!(rotation_distance(&q, &rotation_from_euler(conv, e)) < 1e-12);
            prop_assert!((e[0] - a).abs() < 1e-9 && (e[1] - b).abs() < 1e-9 && (e[2] - c).abs() < 1e-9);
        }

        #[test]
        fn euler_gimbal_lock_keeps_the_rotation(a in -3.1f64..3.1, c in -3.1f64..3.1, up in proptest::bool::ANY, k in 0usize..3) {
            let conv = [Euler::Rpy, Euler::Zyx, Euler::Xyz][k];
            let b = if up { std::f64::consts::FRAC_PI_2 } else { -std::f64::consts::FRAC_PI_2 };
            let q = rotation_from_euler(conv, [a, b, c]);
            let e = euler_from_rotation(conv, &q);
            prop_assert!(rotation_distance(&q, &rotation_from_euler(conv, e)) < 1e-7);
        }

        #[test]
        fn quaternion_matrix_axis_angle_round_trips(a in -3.0f64..3.0, b in -3.0f64..3.0, c in -3.0f64..3.0,
                                                    x in -2.0f64..2.0, y in -2.0f64..2.0, z in -2.0f64..2.0) {
            let p = iso(a, b, c, x, y, z);
            let t = [x, y, z];
            let p1 = isometry_from_t_wxyz(t, wxyz(&p.rotation)).unwrap();
            let p2 = isometry_from_t_xyzw(t, xyzw(&p.rotation)).unwrap();
            let p3 = isometry_from_row_major(&row_major(&p)).unwrap();
            for q in [p1, p2] {
                let (r, d) = pose_distance(&q, &p);
                prop_assert!(r < 1e-14 && d < 1e-15);
            }
            let (r, d) = pose_distance(&p3, &p);
            prop_assert!(r < 1e-9 && d < 1e-15);
            let (axis, angle) = axis_and_angle(&p.rotation);
            let back = rotation_from_axis_and_angle(axis, angle).unwrap();
            prop_assert!(rotation_distance(&back, &p.rotation) < 1e-14);
            prop_assert!(rotation_distance(&rotation_from_axis_angle(axis_angle(&p.rotation)), &p.rotation) < 1e-14);
            // Inversion is consistent with the matrix inverse.
            let inv = p.inverse().to_homogeneous();
            prop_assert!((inv * p.to_homogeneous() - nalgebra::Matrix4::identity()).norm() < 1e-14);
        }
    }
}
