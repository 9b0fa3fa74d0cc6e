//! # partloc-io
//!
//! Converts files to and from the core types of `partloc-core`; no algorithm lives here.
//!
//! ## Entry points
//! - [`pcd`], [`ply`], [`stl`], [`obj`]: point clouds and meshes.
//! - [`image`], [`depth`]: images, and depth images to organized clouds.
//! - [`camera_info`]: camera intrinsics (ROS, OpenCV, JSON).
//! - [`robot_poses`]: robot pose files.
//! - [`bop`]: BOP datasets.
//!
//! ## Conventions
//! - Readers never panic on malformed input: they return an error naming the file, line or field.
//! - Readers return the file's numbers unchanged (no unit conversion); units are the caller's
//!   decision, reported to the user.

pub mod bop;
pub mod camera_info;
pub mod depth;
pub mod error;
pub mod image;
pub mod obj;
pub mod pcd;
pub mod ply;
pub mod robot_poses;
pub mod stl;

pub use error::{Error, FormatError, Result, ShapeError};
