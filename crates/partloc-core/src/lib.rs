//! # partloc-core
//!
//! The types every other partloc crate speaks: point clouds, triangle meshes, rigid transforms,
//! pinhole cameras with lens distortion, the nearest-neighbour trait behind which the kd-tree
//! lives, and a small dense Levenberg–Marquardt solver.
//!
//! ## Entry points
//! - [`PointCloud`]: points with optional normals, colours and intensity; organized or not.
//! - [`TriangleMesh`]: vertices and triangles of a part model.
//! - [`transform`]: `Isometry3<f64>` helpers, quaternion / Euler / axis-angle conversions.
//! - [`camera::CameraModel`]: project, unproject, distort and undistort.
//! - [`knn::NearestNeighbors`]: k-nearest, radius and hybrid queries; [`knn::BruteForce`] is the
//!   reference implementation that the kd-tree is tested against.
//! - [`lm::levenberg_marquardt`]: small dense nonlinear least squares with covariance.
//! - [`sensor::SensorKind`]: the built-in depth camera profiles and their [`sensor::DepthNoise`].
//!
//! ## Conventions
//! - Units: metres and radians inside partloc. Files in millimetres are converted at the I/O
//!   boundary and the unit is reported.
//! - Transforms are named `target_from_source`: `p_target = target_from_source * p_source`, so
//!   chains read right to left: `base_from_part = base_from_camera * camera_from_part`.
//! - Camera optical frame: x right, y down, z forward (OpenCV / ROS `*_optical_frame`).
//! - Distortion coefficients in OpenCV order: k1, k2, p1, p2, k3 (`plumb_bob`), then k4, k5, k6
//!   (`rational_polynomial`).
//! - Point storage is `f32` (sensor precision, cache friendly); all estimation is in `f64`.
//! - Quaternions are written `wxyz` unless a name says otherwise.

pub mod camera;
pub mod cloud;
pub mod image;
pub mod knn;
pub mod lm;
pub mod mesh;
pub mod sensor;
pub mod shapes;
pub mod transform;

pub use cloud::PointCloud;
pub use mesh::TriangleMesh;

/// Single-precision point, the storage type of clouds.
pub type Point3f = nalgebra::Point3<f32>;
/// Single-precision vector (normals).
pub type Vector3f = nalgebra::Vector3<f32>;
/// A rigid transform in double precision, named `target_from_source` where it is stored.
pub type Isometry3 = nalgebra::Isometry3<f64>;

/// Length unit of a model or scene file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LengthUnit {
    /// Metres (partloc's internal unit).
    M,
    /// Millimetres (CAD exports, BOP models).
    Mm,
}

impl LengthUnit {
    /// Factor that converts a value in this unit to metres.
    pub fn to_metres(self) -> f32 {
        match self {
            LengthUnit::M => 1.0,
            LengthUnit::Mm => 1.0e-3,
        }
    }

    /// Guess the unit of a part from its bounding-box diagonal: robot-graspable parts are
    /// between 5 mm and 2 m. A diagonal above 5 (units) cannot be metres for such a part, so it is
    /// millimetres. Callers must report the guess to the user.
    pub fn detect_from_diagonal(diagonal: f32) -> LengthUnit {
        if diagonal > 5.0 {
            LengthUnit::Mm
        } else {
            LengthUnit::M
        }
    }
}

impl std::fmt::Display for LengthUnit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LengthUnit::M => write!(f, "m"),
            LengthUnit::Mm => write!(f, "mm"),
        }
    }
}

impl std::str::FromStr for LengthUnit {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "m" | "metre" | "meter" | "metres" | "meters" => Ok(LengthUnit::M),
            "mm" | "millimetre" | "millimeter" | "millimetres" | "millimeters" => {
                Ok(LengthUnit::Mm)
            }
            other => Err(format!(
                "unknown length unit '{other}' (expected 'm' or 'mm')"
            )),
        }
    }
}
