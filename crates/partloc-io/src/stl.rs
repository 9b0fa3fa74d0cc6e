//! STL meshes (ascii and binary).
//!
//! STL stores each triangle with its own three corners; the reader merges corners with exactly
//! equal coordinates (`-0` and `+0` count as equal) so that the mesh comes out indexed, with
//! vertices in order of first appearance. Facet normals are ignored (they are recomputed from
//! the winding where needed).
//!
//! A file is binary when its length is `84 + 50 * n` for the triangle count `n` in bytes 80..84
//! (some binary files begin with the word `solid` too); otherwise it must be ASCII
//! (`solid ... facet normal ... outer loop vertex ... endloop endfacet ... endsolid`).

use std::collections::HashMap;
use std::path::Path;

use partloc_core::{Point3f, TriangleMesh};

use crate::error::{FormatError, Result, in_file, read_file, write_file};

const FMT: &str = "STL";

fn err(msg: impl Into<String>) -> FormatError {
    FormatError::new(FMT, msg)
}

/// Builds an indexed mesh from triangle corners, merging identical positions.
struct Indexer {
    map: HashMap<[u32; 3], u32>,
    mesh: TriangleMesh,
}

impl Indexer {
    fn new(triangles: usize) -> Self {
        Indexer {
            // A closed mesh has about half as many vertices as triangles.
            map: HashMap::with_capacity(triangles / 2 + 1),
            mesh: TriangleMesh {
                vertices: Vec::with_capacity(triangles / 2 + 1),
                triangles: Vec::with_capacity(triangles),
            },
        }
    }

    fn vertex(&mut self, p: [f32; 3]) -> Result<u32, FormatError> {
        if !p.iter().all(|v| v.is_finite()) {
            return Err(err(format!("vertex {p:?} is not finite")));
        }
        // Adding +0 turns -0 into +0, so both merge.
        let key = p.map(|v| (v + 0.0).to_bits());
        if let Some(&i) = self.map.get(&key) {
            return Ok(i);
        }
        let i =
            u32::try_from(self.mesh.vertices.len()).map_err(|_| err("more than 2^32 vertices"))?;
        self.mesh.vertices.push(Point3f::new(p[0], p[1], p[2]));
        self.map.insert(key, i);
        Ok(i)
    }

    fn triangle(&mut self, c: [[f32; 3]; 3]) -> Result<(), FormatError> {
        let t = [self.vertex(c[0])?, self.vertex(c[1])?, self.vertex(c[2])?];
        self.mesh.triangles.push(t);
        Ok(())
    }
}

fn f32_at(b: &[u8], at: usize) -> f32 {
    f32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn parse_binary(bytes: &[u8], n: usize) -> Result<TriangleMesh, FormatError> {
    let mut ix = Indexer::new(n);
    for (t, rec) in bytes[84..84 + 50 * n].chunks_exact(50).enumerate() {
        let mut c = [[0f32; 3]; 3];
        for (k, corner) in c.iter_mut().enumerate() {
            for (j, v) in corner.iter_mut().enumerate() {
                *v = f32_at(rec, 12 + 12 * k + 4 * j);
            }
        }
        ix.triangle(c).map_err(|e| FormatError {
            message: format!("triangle {t}: {}", e.message),
            ..e
        })?;
    }
    Ok(ix.mesh)
}

/// Whitespace-separated words with their 1-based line numbers.
struct Words<'a> {
    text: &'a [u8],
    pos: usize,
    line: usize,
}

impl<'a> Words<'a> {
    fn next(&mut self) -> Option<(&'a str, usize)> {
        while self.pos < self.text.len() && self.text[self.pos].is_ascii_whitespace() {
            if self.text[self.pos] == b'\n' {
                self.line += 1;
            }
            self.pos += 1;
        }
        let start = self.pos;
        while self.pos < self.text.len() && !self.text[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
        if start == self.pos {
            return None;
        }
        // Non-UTF-8 words become an empty word that matches no keyword.
        Some((
            std::str::from_utf8(&self.text[start..self.pos]).unwrap_or(""),
            self.line,
        ))
    }

    fn skip_line(&mut self) {
        while self.pos < self.text.len() && self.text[self.pos] != b'\n' {
            self.pos += 1;
        }
    }

    fn expect(&mut self, word: &str) -> Result<(), FormatError> {
        match self.next() {
            Some((w, _)) if w.eq_ignore_ascii_case(word) => Ok(()),
            Some((w, l)) => Err(err(format!("expected '{word}', found '{w}'")).at_line(l)),
            None => Err(err(format!("file ends where '{word}' was expected")).at_line(self.line)),
        }
    }

    fn number(&mut self) -> Result<f32, FormatError> {
        match self.next() {
            Some((w, l)) => w
                .parse::<f32>()
                .map_err(|_| err(format!("'{w}' is not a number")).at_line(l)),
            None => Err(err("file ends where a number was expected").at_line(self.line)),
        }
    }
}

fn parse_ascii(bytes: &[u8]) -> Result<TriangleMesh, FormatError> {
    let mut w = Words {
        text: bytes,
        pos: 0,
        line: 1,
    };
    let mut ix = Indexer::new(bytes.len() / 256);
    let mut in_solid = false;
    let mut corners: Vec<[f32; 3]> = Vec::with_capacity(3);
    while let Some((word, line)) = w.next() {
        match word.to_ascii_lowercase().as_str() {
            "solid" if !in_solid => {
                in_solid = true;
                w.skip_line(); // the name
            }
            "endsolid" if in_solid => {
                in_solid = false;
                w.skip_line();
            }
            "facet" if in_solid => {
                w.expect("normal")?;
                for _ in 0..3 {
                    w.number()?;
                }
                w.expect("outer")?;
                w.expect("loop")?;
                corners.clear();
                loop {
                    match w.next() {
                        Some((v, _)) if v.eq_ignore_ascii_case("vertex") => {
                            corners.push([w.number()?, w.number()?, w.number()?]);
                        }
                        Some((v, _)) if v.eq_ignore_ascii_case("endloop") => break,
                        Some((v, l)) => {
                            return Err(err(format!(
                                "expected 'vertex' or 'endloop', found '{v}'"
                            ))
                            .at_line(l));
                        }
                        None => return Err(err("file ends inside a facet").at_line(w.line)),
                    }
                }
                w.expect("endfacet")?;
                if corners.len() < 3 {
                    return Err(err(format!("facet with {} vertices", corners.len())).at_line(line));
                }
                // Polygons (non-standard) are fanned.
                for k in 1..corners.len() - 1 {
                    ix.triangle([corners[0], corners[k], corners[k + 1]])
                        .map_err(|e| e.at_line(line))?;
                }
            }
            _ => {
                return Err(err(format!(
                    "unexpected '{word}' (expected {})",
                    if in_solid {
                        "'facet' or 'endsolid'"
                    } else {
                        "'solid'"
                    }
                ))
                .at_line(line));
            }
        }
    }
    if in_solid {
        return Err(err("missing 'endsolid'").at_line(w.line));
    }
    if ix.mesh.triangles.is_empty() && !bytes.trim_ascii_start().starts_with(b"solid") {
        return Err(err("not an STL file"));
    }
    Ok(ix.mesh)
}

/// Parses an ASCII or binary STL held in memory. Never panics.
pub fn parse_stl(bytes: &[u8]) -> Result<TriangleMesh, FormatError> {
    if bytes.len() >= 84 {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
        let need = 84 + 50 * n; // n < 2^32: no overflow on 64-bit
        if bytes.len() == need {
            return parse_binary(bytes, n);
        }
        let ascii = bytes.trim_ascii_start().starts_with(b"solid");
        if !ascii {
            if bytes.len() > need {
                // Trailing bytes after the triangles (some exporters pad): tolerated.
                return parse_binary(bytes, n);
            }
            return Err(err(format!(
                "binary STL declares {n} triangles ({need} bytes), the file has {}",
                bytes.len()
            )));
        }
    }
    parse_ascii(bytes)
}

/// Reads an STL file; errors name the file.
pub fn read_stl(path: impl AsRef<Path>) -> Result<TriangleMesh> {
    let path = path.as_ref();
    let bytes = read_file(path)?;
    in_file(path, parse_stl(&bytes))
}

/// Encodes a mesh as binary STL (facet normals from the winding).
pub fn to_stl_bytes(mesh: &TriangleMesh) -> Result<Vec<u8>, FormatError> {
    mesh.validate().map_err(err)?;
    let n = u32::try_from(mesh.triangles.len()).map_err(|_| err("more than 2^32 triangles"))?;
    let mut out = Vec::with_capacity(84 + 50 * mesh.triangles.len());
    let mut header = [b' '; 80];
    header[..19].copy_from_slice(b"binary STL, partloc");
    out.extend_from_slice(&header);
    out.extend_from_slice(&n.to_le_bytes());
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|i| mesh.vertices[i as usize]);
        let nrm = (b - a).cross(&(c - a));
        let len = nrm.norm();
        let nrm = if len > 0.0 { nrm / len } else { nrm };
        for v in [nrm.x, nrm.y, nrm.z] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        for p in [a, b, c] {
            for v in [p.x, p.y, p.z] {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
        out.extend_from_slice(&[0, 0]);
    }
    Ok(out)
}

/// Writes a mesh as binary STL.
pub fn write_stl(path: impl AsRef<Path>, mesh: &TriangleMesh) -> Result<()> {
    let path = path.as_ref();
    let bytes = in_file(path, to_stl_bytes(mesh))?;
    write_file(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tetrahedron() -> TriangleMesh {
        TriangleMesh {
            vertices: vec![
                Point3f::new(0.0, 0.0, 0.0),
                Point3f::new(1.0, 0.0, 0.0),
                Point3f::new(0.0, 1.0, 0.0),
                Point3f::new(0.0, 0.0, 1.0),
            ],
            triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        }
    }

    #[test]
    fn binary_round_trip_merges_vertices() {
        let m = tetrahedron();
        let back = parse_stl(&to_stl_bytes(&m).unwrap()).unwrap();
        // Vertices come in order of first appearance; the corners of each triangle must match.
        assert_eq!(back.vertices.len(), 4);
        let corners = |m: &TriangleMesh| -> Vec<[Point3f; 3]> {
            m.triangles
                .iter()
                .map(|t| t.map(|i| m.vertices[i as usize]))
                .collect()
        };
        assert_eq!(corners(&back), corners(&m));
        // Reading it back again is stable.
        assert_eq!(parse_stl(&to_stl_bytes(&back).unwrap()).unwrap(), back);
    }

    #[test]
    fn ascii_with_negative_zero_and_solid_names() {
        let text = "solid my part\n facet normal 0 0 -1\n  outer loop\n   vertex 0 0 0\n\
                    vertex 0 1 0\n   vertex 1 0 0\n  endloop\n endfacet\n\
                    facet normal 0 -1 0\nouter loop\nvertex -0 0 0\nvertex 1 0 0\n\
                    vertex 0 0 1\nendloop\nendfacet\nendsolid my part\n";
        let m = parse_stl(text.as_bytes()).unwrap();
        assert_eq!(m.vertices.len(), 4);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
    }

    #[test]
    fn binary_starting_with_solid_is_binary() {
        let mut bytes = to_stl_bytes(&tetrahedron()).unwrap();
        bytes[..5].copy_from_slice(b"solid");
        assert_eq!(parse_stl(&bytes).unwrap().triangles.len(), 4);
    }

    #[test]
    fn malformed_files_are_errors_with_lines() {
        let e = parse_stl(b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 q\n").unwrap_err();
        assert_eq!(e.line, Some(4));
        assert!(parse_stl(b"solid x\nfacet normal 0 0 1\n").is_err());
        assert!(parse_stl(b"hello").is_err());
        let mut bytes = to_stl_bytes(&tetrahedron()).unwrap();
        bytes[80] = 200; // declares more triangles than present
        assert!(parse_stl(&bytes).is_err());
        let mut bytes = to_stl_bytes(&tetrahedron()).unwrap();
        bytes[84 + 12..84 + 16].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(parse_stl(&bytes).is_err());
    }
}
