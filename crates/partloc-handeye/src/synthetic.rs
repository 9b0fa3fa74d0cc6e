//! Synthetic hand-eye data with exact ground truth, for tests and demonstrations.
//!
//! The camera sees a checkerboard-like grid of points; target poses are drawn in front of the
//! camera (board facing it, tilted and spun), and the robot poses follow from the chain
//! `A_i X = Z B_i` of the chosen [`Setup`], so both set-ups get the same image geometry.

use crate::Setup;
use crate::geometry::gaussian;
use nalgebra::{Matrix3, Point2, Point3, Translation3, UnitQuaternion, Vector3};
use partloc_core::Isometry3;
use partloc_core::camera::{CameraModel, DistortionModel};
use rand::{RngExt, SeedableRng};

/// Kind of robot motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    /// Rotations about all axes and translations.
    General,
    /// One orientation, translations only (degenerate for AX = XB).
    TranslationOnly,
    /// Rotations about a single axis only (degenerate for AX = XB).
    SingleAxis,
}

/// Settings of [`generate`].
#[derive(Debug, Clone)]
pub struct SyntheticOptions {
    /// Number of poses.
    pub n: usize,
    /// Seed (Pcg64).
    pub seed: u64,
    /// Board inner corners per row.
    pub cols: usize,
    /// Board rows of inner corners.
    pub rows: usize,
    /// Square size, metres.
    pub square: f64,
    /// Camera used for projection.
    pub camera: CameraModel,
    /// Board distance range, metres.
    pub distance: (f64, f64),
    /// Largest board tilt away from facing the camera, degrees.
    pub max_tilt_deg: f64,
    /// Largest spin about the board normal, degrees.
    pub max_spin_deg: f64,
    /// Corner noise per coordinate, pixels (Gaussian sigma).
    pub pixel_noise: f64,
    /// Robot pose noise per axis in the TCP frame: rotation degrees, translation metres.
    pub robot_noise: (f64, f64),
    /// Motion kind.
    pub motion: Motion,
    /// Draw random mountings (true) or use the fixed scene of `handeye_synth_v1` (false).
    pub random_mounts: bool,
}

impl Default for SyntheticOptions {
    fn default() -> Self {
        SyntheticOptions {
            n: 20,
            seed: 1,
            cols: 8,
            rows: 9,
            square: 0.02,
            camera: CameraModel {
                width: 640,
                height: 480,
                fx: 630.502008,
                fy: 633.083577,
                cx: 321.816337,
                cy: 239.328291,
                model: DistortionModel::PlumbBob,
                distortion: vec![0.135824, -0.338182, 0.004157, -0.006478, 0.1],
            },
            distance: (0.3, 0.8),
            max_tilt_deg: 35.0,
            max_spin_deg: 25.0,
            pixel_noise: 0.0,
            robot_noise: (0.0, 0.0),
            motion: Motion::General,
            random_mounts: false,
        }
    }
}

/// A generated data set.
#[derive(Debug, Clone)]
pub struct SyntheticData {
    /// Set-up the robot poses were made for.
    pub setup: Setup,
    /// Measured `base_from_tcp` (with robot noise).
    pub base_from_tcp: Vec<Isometry3>,
    /// True `camera_from_target` per pose.
    pub camera_from_target: Vec<Isometry3>,
    /// Board corners in the target frame (corner `r * cols + c` at `(c s, r s, 0)`).
    pub object_points: Vec<Point3<f64>>,
    /// Projected corners with pixel noise, per pose.
    pub corners: Vec<Vec<Point2<f64>>>,
    /// True tool-side unknown (eye-to-hand `tcp_from_target`, eye-in-hand `tcp_from_camera`).
    pub x: Isometry3,
    /// True base-side unknown (eye-to-hand `base_from_camera`, eye-in-hand `base_from_target`).
    pub z: Isometry3,
    /// Camera used.
    pub camera: CameraModel,
}

fn random_rotation<R: rand::Rng>(rng: &mut R) -> UnitQuaternion<f64> {
    let q = nalgebra::Quaternion::new(gaussian(rng), gaussian(rng), gaussian(rng), gaussian(rng));
    UnitQuaternion::from_quaternion(q)
}

fn exp_deg(v: Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::from_scaled_axis(v.map(f64::to_radians))
}

/// The fixed scene of `handeye_synth_v1` (eye-to-hand): `(base_from_camera, tcp_from_target)`.
pub fn bench_scene() -> (Isometry3, Isometry3) {
    // Camera at (1.0, 0.12, 0.55) looking at (0.42, 0.02, 0.18), then a small mounting rotation.
    let pos = Vector3::new(1.0, 0.12, 0.55);
    let z = (Vector3::new(0.42, 0.02, 0.18) - pos).normalize();
    let x = z.cross(&Vector3::z()).normalize();
    let y = z.cross(&x);
    let r = UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(
        Matrix3::from_columns(&[x, y, z]),
    )) * exp_deg(Vector3::new(1.3, -0.7, 2.1));
    let base_from_camera = Isometry3::from_parts(Translation3::from(pos), r);
    let rt = exp_deg(Vector3::new(0.0, 0.0, -90.0)) * exp_deg(Vector3::new(90.0, 0.0, 0.0));
    let tcp_from_target = Isometry3::from_parts(Translation3::new(0.025, -0.110, 0.060), rt);
    (base_from_camera, tcp_from_target)
}

/// Generates a data set for a set-up.
pub fn generate(setup: Setup, o: &SyntheticOptions) -> SyntheticData {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(o.seed);
    let (mut z, mut x) = match setup {
        Setup::EyeToHand => bench_scene(),
        Setup::EyeInHand => {
            // Camera 10 cm in front of the flange, looking along the tool z axis.
            let tcp_from_camera = Isometry3::from_parts(
                Translation3::new(0.03, -0.05, 0.08),
                exp_deg(Vector3::new(2.0, -1.0, 90.0)),
            );
            let base_from_target = Isometry3::from_parts(
                Translation3::new(0.6, 0.1, 0.02),
                exp_deg(Vector3::new(0.0, 0.0, 30.0)),
            );
            (base_from_target, tcp_from_camera)
        }
    };
    if o.random_mounts {
        let t = |rng: &mut rand_pcg::Pcg64, s: f64| {
            Vector3::new(gaussian(rng), gaussian(rng), gaussian(rng)) * s
        };
        z = Isometry3::from_parts(
            Translation3::from(t(&mut rng, 0.5)),
            random_rotation(&mut rng),
        );
        x = Isometry3::from_parts(
            Translation3::from(t(&mut rng, 0.1)),
            random_rotation(&mut rng),
        );
    }
    let cam = &o.camera;
    let object_points: Vec<Point3<f64>> = (0..o.rows)
        .flat_map(|r| (0..o.cols).map(move |c| (r, c)))
        .map(|(r, c)| Point3::new(c as f64 * o.square, r as f64 * o.square, 0.0))
        .collect();
    let centre = Vector3::new(
        (o.cols as f64 - 1.0) * o.square / 2.0,
        (o.rows as f64 - 1.0) * o.square / 2.0,
        0.0,
    );
    let mut fixed_rotation: Option<UnitQuaternion<f64>> = None;
    let single_axis_base = exp_deg(Vector3::new(12.0, -15.0, 0.0));
    let mut base_from_tcp = Vec::new();
    let mut camera_from_target = Vec::new();
    let mut corners = Vec::new();
    let mut tries = 0;
    while camera_from_target.len() < o.n && tries < 100_000 {
        tries += 1;
        let u = rng.random_range(0.3 * cam.width as f64..0.7 * cam.width as f64);
        let v = rng.random_range(0.3 * cam.height as f64..0.7 * cam.height as f64);
        let ray = Vector3::new((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0).normalize();
        let d = rng.random_range(o.distance.0..o.distance.1);
        let zb = ray;
        let xb = Vector3::y().cross(&zb).normalize();
        let yb = zb.cross(&xb);
        let r0 = UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(
            Matrix3::from_columns(&[xb, yb, zb]),
        ));
        let tilt = o.max_tilt_deg.to_radians() * rng.random::<f64>().sqrt();
        let phi = rng.random_range(0.0..std::f64::consts::TAU);
        let spin = rng
            .random_range(-o.max_spin_deg..o.max_spin_deg)
            .to_radians();
        let mut r =
            r0 * UnitQuaternion::from_scaled_axis(Vector3::new(
                phi.cos() * tilt,
                phi.sin() * tilt,
                0.0,
            )) * UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.0, spin));
        match o.motion {
            Motion::General => {}
            Motion::TranslationOnly => r = *fixed_rotation.get_or_insert(r),
            Motion::SingleAxis => {
                r = single_axis_base * UnitQuaternion::from_scaled_axis(Vector3::z() * spin * 1.5)
            }
        }
        let t = ray * d - r * centre;
        let cft = Isometry3::from_parts(Translation3::from(t), r);
        let proj: Option<Vec<Point2<f64>>> = object_points
            .iter()
            .map(|p| cam.project(&(cft * p)))
            .collect();
        let Some(mut px) = proj else { continue };
        let margin = 10.0;
        if px.iter().any(|p| {
            p.x < margin
                || p.y < margin
                || p.x > cam.width as f64 - margin
                || p.y > cam.height as f64 - margin
        }) {
            continue;
        }
        for p in &mut px {
            p.x += gaussian(&mut rng) * o.pixel_noise;
            p.y += gaussian(&mut rng) * o.pixel_noise;
        }
        let b = match setup {
            Setup::EyeToHand => cft,
            Setup::EyeInHand => cft.inverse(),
        };
        let a_true = z * b * x.inverse();
        let (sr, st) = o.robot_noise;
        let noise = Isometry3::from_parts(
            Translation3::new(
                gaussian(&mut rng) * st,
                gaussian(&mut rng) * st,
                gaussian(&mut rng) * st,
            ),
            exp_deg(Vector3::new(gaussian(&mut rng), gaussian(&mut rng), gaussian(&mut rng)) * sr),
        );
        base_from_tcp.push(a_true * noise);
        camera_from_target.push(cft);
        corners.push(px);
    }
    SyntheticData {
        setup,
        base_from_tcp,
        camera_from_target,
        object_points,
        corners,
        x,
        z,
        camera: o.camera.clone(),
    }
}
