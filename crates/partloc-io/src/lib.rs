//! # partloc-io
//!
//! Converts files to and from the core types of `partloc-core`; no algorithm lives here.
//!
//! ## Entry points
//! - [`read_cloud`] (PCD, PLY) and [`read_mesh`] (PLY with faces, STL, OBJ): pick the format by
//!   extension; [`pcd`], [`ply`], [`stl`], [`obj`] hold the readers and writers, each with an
//!   in-memory `parse_*` that never panics (fuzzed).
//! - [`image`], [`depth`]: images, and depth images to organized clouds.
//! - [`camera_info`]: camera intrinsics (ROS, OpenCV, JSON).
//! - [`robot_poses`]: robot pose files.
//! - [`bop`]: BOP datasets.
//!
//! ## Conventions
//! - Readers never panic on malformed input: they return an error naming the file, line or field.
//! - Readers return the file's numbers unchanged (no unit conversion); units are the caller's
//!   decision, reported to the user.
//! - Errors: in-memory parsers return [`FormatError`] (format, line, field); path-based functions
//!   return [`Error`], which adds the file name.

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

use std::path::Path;

use partloc_core::{PointCloud, TriangleMesh};

/// Lower-case extension of a path ("" when there is none).
fn extension(path: &Path) -> String {
    path.extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase()
}

/// Reads a point cloud from a `.pcd` or `.ply` file (extension case-insensitive). A PLY mesh
/// gives its vertices.
pub fn read_cloud(path: impl AsRef<Path>) -> Result<PointCloud> {
    let path = path.as_ref();
    match extension(path).as_str() {
        "pcd" => pcd::read_pcd(path),
        "ply" => ply::read_ply(path).map(|d| d.cloud),
        other => Err(Error::UnsupportedExtension {
            path: path.to_path_buf(),
            extension: other.to_string(),
            expected: "a point cloud: .pcd or .ply",
        }),
    }
}

/// Reads a triangle mesh from a `.ply` (with a `face` element), `.stl` or `.obj` file
/// (extension case-insensitive).
pub fn read_mesh(path: impl AsRef<Path>) -> Result<TriangleMesh> {
    let path = path.as_ref();
    match extension(path).as_str() {
        "ply" => {
            let data = ply::read_ply(path)?;
            data.mesh.ok_or_else(|| Error::Format {
                path: path.to_path_buf(),
                source: FormatError::new(
                    "PLY",
                    "the file has no faces (a point cloud, not a mesh)",
                ),
            })
        }
        "stl" => stl::read_stl(path),
        "obj" => obj::read_obj(path),
        other => Err(Error::UnsupportedExtension {
            path: path.to_path_buf(),
            extension: other.to_string(),
            expected: "a mesh: .ply, .stl or .obj",
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use partloc_core::Point3f;

    #[test]
    fn dispatch_by_extension() {
        let dir = std::env::temp_dir().join(format!("partloc-io-lib-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mesh = TriangleMesh {
            vertices: vec![
                Point3f::new(0.0, 0.0, 0.0),
                Point3f::new(1.0, 0.0, 0.0),
                Point3f::new(0.0, 1.0, 0.0),
            ],
            triangles: vec![[0, 1, 2]],
        };
        let cloud = PointCloud::from_points(mesh.vertices.clone());
        pcd::write_pcd(dir.join("a.PCD"), &cloud, pcd::PcdEncoding::Binary).unwrap();
        ply::write_ply_mesh(dir.join("m.Ply"), &mesh, ply::PlyEncoding::Ascii).unwrap();
        ply::write_ply_cloud(dir.join("c.ply"), &cloud, ply::PlyEncoding::Ascii).unwrap();
        stl::write_stl(dir.join("m.stl"), &mesh).unwrap();
        obj::write_obj(dir.join("m.OBJ"), &mesh).unwrap();
        assert_eq!(read_cloud(dir.join("a.PCD")).unwrap(), cloud);
        assert_eq!(read_cloud(dir.join("m.Ply")).unwrap(), cloud);
        for m in ["m.Ply", "m.stl", "m.OBJ"] {
            assert_eq!(read_mesh(dir.join(m)).unwrap(), mesh, "{m}");
        }
        let e = read_mesh(dir.join("c.ply")).unwrap_err().to_string();
        assert!(e.contains("c.ply") && e.contains("no faces"), "{e}");
        let e = read_cloud(dir.join("x.xyz")).unwrap_err().to_string();
        assert!(e.contains("x.xyz") && e.contains("'xyz'"), "{e}");
        let e = read_mesh(dir.join("noext")).unwrap_err().to_string();
        assert!(e.contains("noext"), "{e}");
        let e = read_cloud(dir.join("missing.pcd")).unwrap_err().to_string();
        assert!(e.contains("missing.pcd"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
