//! Wavefront OBJ meshes.
//!
//! Reads the geometry of an OBJ file: `v x y z [w | r g b]` vertices and `f` faces whose corners
//! are `v`, `v/vt`, `v/vt/vn` or `v//vn` with 1-based or negative (relative) indices; polygons
//! are triangulated as fans. Texture coordinates, vertex normals, groups, materials (`mtllib`
//! is not opened), lines and points are ignored. Hand-written rather than `tobj` so that every
//! malformed line is an error naming that line and no other file is ever opened.

use std::fmt::Write as _;
use std::path::Path;

use partloc_core::{Point3f, TriangleMesh};

use crate::error::{FormatError, Result, in_file, read_file, write_file};

const FMT: &str = "OBJ";

fn err(msg: impl Into<String>) -> FormatError {
    FormatError::new(FMT, msg)
}

/// Parses an OBJ file held in memory. Never panics; errors name the line.
pub fn parse_obj(bytes: &[u8]) -> Result<TriangleMesh, FormatError> {
    let mut mesh = TriangleMesh::default();
    let mut poly: Vec<u32> = Vec::new();
    // The largest index referring to a vertex not yet defined, and its line (checked at the
    // end: the file must define that many vertices).
    let mut forward_ref: Option<(usize, i64)> = None;
    for (i, raw) in bytes.split(|&b| b == b'\n').enumerate() {
        let line_no = i + 1;
        let Ok(text) = std::str::from_utf8(raw) else {
            return Err(err("line is not UTF-8 text").at_line(line_no));
        };
        let text = text.split('#').next().unwrap_or("");
        let mut toks = text.split_ascii_whitespace();
        match toks.next() {
            Some("v") => {
                let mut c = [0f32; 3];
                for (k, v) in c.iter_mut().enumerate() {
                    let t = toks.next().ok_or_else(|| {
                        err("vertex with fewer than 3 coordinates").at_line(line_no)
                    })?;
                    *v = t.parse::<f32>().map_err(|_| {
                        err(format!("'{t}' is not a number"))
                            .at_line(line_no)
                            .in_field(["x", "y", "z"][k])
                    })?;
                }
                if mesh.vertices.len() >= u32::MAX as usize {
                    return Err(err("more than 2^32 vertices").at_line(line_no));
                }
                mesh.vertices.push(Point3f::new(c[0], c[1], c[2]));
            }
            Some("f") => {
                poly.clear();
                for t in toks {
                    let idx = t.split('/').next().unwrap_or("");
                    let v: i64 = idx
                        .parse()
                        .map_err(|_| err(format!("'{t}' is not a face corner")).at_line(line_no))?;
                    let n = mesh.vertices.len() as i64;
                    let zero_based = match v {
                        0 => {
                            return Err(err("vertex index 0 (indices start at 1)").at_line(line_no));
                        }
                        v if v < 0 => {
                            if -v > n {
                                return Err(err(format!(
                                    "relative index {v} with only {n} vertices defined"
                                ))
                                .at_line(line_no));
                            }
                            n + v
                        }
                        v => {
                            if v > n && forward_ref.is_none_or(|(_, max)| v > max) {
                                forward_ref = Some((line_no, v));
                            }
                            v - 1
                        }
                    };
                    let zero_based = u32::try_from(zero_based).map_err(|_| {
                        err(format!("vertex index {v} is out of range")).at_line(line_no)
                    })?;
                    poly.push(zero_based);
                }
                if poly.len() < 3 {
                    return Err(err(format!("face with {} corners", poly.len())).at_line(line_no));
                }
                for k in 1..poly.len() - 1 {
                    mesh.triangles.push([poly[0], poly[k], poly[k + 1]]);
                }
            }
            _ => {}
        }
    }
    if let Some((line, v)) = forward_ref
        && v > mesh.vertices.len() as i64
    {
        return Err(err(format!(
            "vertex index {v}, but the file has {} vertices",
            mesh.vertices.len()
        ))
        .at_line(line));
    }
    if mesh.vertices.is_empty() {
        return Err(err("no vertices"));
    }
    Ok(mesh)
}

/// Reads an OBJ file; errors name the file.
pub fn read_obj(path: impl AsRef<Path>) -> Result<TriangleMesh> {
    let path = path.as_ref();
    let bytes = read_file(path)?;
    in_file(path, parse_obj(&bytes))
}

/// Encodes a mesh as OBJ (`v` and `f` lines only).
pub fn to_obj_bytes(mesh: &TriangleMesh) -> Result<Vec<u8>, FormatError> {
    mesh.validate().map_err(err)?;
    let mut s = String::from("# written by partloc\n");
    for v in &mesh.vertices {
        let _ = writeln!(s, "v {} {} {}", v.x, v.y, v.z);
    }
    for t in &mesh.triangles {
        let _ = writeln!(s, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    Ok(s.into_bytes())
}

/// Writes a mesh as an OBJ file.
pub fn write_obj(path: impl AsRef<Path>, mesh: &TriangleMesh) -> Result<()> {
    let path = path.as_ref();
    let bytes = in_file(path, to_obj_bytes(mesh))?;
    write_file(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip() {
        let m = TriangleMesh {
            vertices: vec![
                Point3f::new(0.0, 0.0, 0.0),
                Point3f::new(1.5, 0.0, -0.0),
                Point3f::new(0.0, 1.0, 1e-7),
            ],
            triangles: vec![[0, 1, 2], [2, 1, 0]],
        };
        assert_eq!(parse_obj(&to_obj_bytes(&m).unwrap()).unwrap(), m);
    }

    #[test]
    fn corner_forms_negative_indices_and_polygons() {
        let text = "# quad\nmtllib none.mtl\no q\nv 0 0 0\nv 1 0 0 1.0\nv 1 1 0 0.5 0.5 0.5\n\
                    v 0 1 0\nvt 0 0\nvn 0 0 1\nusemtl m\nf 1/1/1 2//1 3/1 -1 # comment\nf 1 2 3\r\n";
        let m = parse_obj(text.as_bytes()).unwrap();
        assert_eq!(m.vertices.len(), 4);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3], [0, 1, 2]]);
    }

    #[test]
    fn bad_lines_are_errors() {
        let e = parse_obj(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n").unwrap_err();
        assert_eq!(e.line, Some(4));
        let e = parse_obj(b"v 0 0 0\nv 1 x 0\n").unwrap_err();
        assert_eq!((e.line, e.field.as_deref()), (Some(2), Some("y")));
        assert!(parse_obj(b"v 0 0 0\nf 1 0 1\n").is_err());
        assert!(parse_obj(b"v 0 0 0\nf -2 -1 -1\n").is_err());
        assert!(parse_obj(b"v 0 0 0\nf 1 1\n").is_err());
        assert!(parse_obj(b"").is_err());
        // Forward references are allowed, but every one must exist at the end (found by
        // fuzzing: only the first forward reference used to be checked).
        assert!(parse_obj(b"f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0\n").is_ok());
        let e = parse_obj(b"f 1 2 3\nf 1 2 9\nv 0 0 0\nv 1 0 0\nv 0 1 0\n").unwrap_err();
        assert_eq!(e.line, Some(2));
    }
}
