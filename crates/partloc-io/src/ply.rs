//! PLY point clouds and meshes.
//!
//! A hand-written reader for the three PLY encodings (`ascii`, `binary_little_endian`,
//! `binary_big_endian`), so that malformed files give errors with a line or element position
//! and element counts are checked against the data before anything is allocated (a generic
//! reader builds one map per vertex; this one fills the cloud's arrays directly).
//!
//! From the `vertex` element it takes `x y z` (any numeric type), `nx ny nz` (or
//! `normal_x normal_y normal_z`), `red green blue` (8-bit integers, or floats in 0..1) and
//! `intensity`; from the `face` element the list `vertex_indices` (or `vertex_index`), with any
//! count and index types, polygons triangulated as fans. Other elements and properties are
//! skipped.

use std::fmt::Write as _;
use std::path::Path;

use partloc_core::{Point3f, PointCloud, TriangleMesh, Vector3f};

use crate::error::{FormatError, Result, in_file, read_file, write_file};

const FMT: &str = "PLY";

fn err(msg: impl Into<String>) -> FormatError {
    FormatError::new(FMT, msg)
}

/// How the body of a PLY file is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlyEncoding {
    /// Text, one element per line.
    Ascii,
    /// Little-endian binary.
    BinaryLittleEndian,
    /// Big-endian binary.
    BinaryBigEndian,
}

impl PlyEncoding {
    /// The word after `format` in the header.
    pub fn keyword(self) -> &'static str {
        match self {
            PlyEncoding::Ascii => "ascii",
            PlyEncoding::BinaryLittleEndian => "binary_little_endian",
            PlyEncoding::BinaryBigEndian => "binary_big_endian",
        }
    }
}

/// Contents of a PLY file: the vertices as a cloud (with their attributes) and, when the file
/// has faces, the triangle mesh over the same vertices.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PlyData {
    /// The vertices, unorganized.
    pub cloud: PointCloud,
    /// The triangles, when the file has a `face` element with at least one face.
    pub mesh: Option<TriangleMesh>,
}

/// Storage type of a PLY property.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlyScalar {
    /// `char` / `int8`.
    I8,
    /// `uchar` / `uint8`.
    U8,
    /// `short` / `int16`.
    I16,
    /// `ushort` / `uint16`.
    U16,
    /// `int` / `int32`.
    I32,
    /// `uint` / `uint32`.
    U32,
    /// `float` / `float32`.
    F32,
    /// `double` / `float64`.
    F64,
}

impl PlyScalar {
    fn from_name(s: &str) -> Option<Self> {
        Some(match s {
            "char" | "int8" => PlyScalar::I8,
            "uchar" | "uint8" => PlyScalar::U8,
            "short" | "int16" => PlyScalar::I16,
            "ushort" | "uint16" => PlyScalar::U16,
            "int" | "int32" => PlyScalar::I32,
            "uint" | "uint32" => PlyScalar::U32,
            "float" | "float32" => PlyScalar::F32,
            "double" | "float64" => PlyScalar::F64,
            _ => return None,
        })
    }

    /// Bytes per value.
    pub fn size(self) -> usize {
        match self {
            PlyScalar::I8 | PlyScalar::U8 => 1,
            PlyScalar::I16 | PlyScalar::U16 => 2,
            PlyScalar::I32 | PlyScalar::U32 | PlyScalar::F32 => 4,
            PlyScalar::F64 => 8,
        }
    }

    fn is_float(self) -> bool {
        matches!(self, PlyScalar::F32 | PlyScalar::F64)
    }

    /// Decodes `size()` bytes.
    #[inline]
    fn decode(self, b: &[u8], big_endian: bool) -> f64 {
        fn arr<const N: usize>(b: &[u8], be: bool) -> [u8; N] {
            let mut a = [0u8; N];
            a.copy_from_slice(&b[..N]);
            if be {
                a.reverse();
            }
            a
        }
        let be = big_endian;
        match self {
            PlyScalar::I8 => b[0] as i8 as f64,
            PlyScalar::U8 => b[0] as f64,
            PlyScalar::I16 => i16::from_le_bytes(arr(b, be)) as f64,
            PlyScalar::U16 => u16::from_le_bytes(arr(b, be)) as f64,
            PlyScalar::I32 => i32::from_le_bytes(arr(b, be)) as f64,
            PlyScalar::U32 => u32::from_le_bytes(arr(b, be)) as f64,
            PlyScalar::F32 => f32::from_le_bytes(arr(b, be)) as f64,
            PlyScalar::F64 => f64::from_le_bytes(arr(b, be)),
        }
    }
}

/// One property of an element.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlyProperty {
    /// Property name.
    pub name: String,
    /// `None` for a scalar; the count type for a list.
    pub list_count: Option<PlyScalar>,
    /// Value type (of the items, for a list).
    pub scalar: PlyScalar,
}

/// One element declaration.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlyElement {
    /// Element name (`vertex`, `face`, ...).
    pub name: String,
    /// Number of items.
    pub count: usize,
    /// Properties in file order.
    pub properties: Vec<PlyProperty>,
}

/// A parsed PLY header.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlyHeader {
    /// Body encoding.
    pub encoding: PlyEncoding,
    /// Elements in file order.
    pub elements: Vec<PlyElement>,
    /// Byte offset of the body.
    pub body_offset: usize,
    /// 1-based line of the first body line (ASCII).
    pub body_line: usize,
}

/// Parses the header of a PLY file.
pub fn parse_ply_header(bytes: &[u8]) -> Result<PlyHeader, FormatError> {
    let mut pos = 0;
    let mut line_no = 0;
    let mut encoding = None;
    let mut elements: Vec<PlyElement> = Vec::new();
    loop {
        if pos >= bytes.len() {
            return Err(err("header ends without end_header"));
        }
        let rest = &bytes[pos..];
        let (raw, next) = match rest.iter().position(|&b| b == b'\n') {
            Some(i) => (&rest[..i], pos + i + 1),
            None => (rest, bytes.len()),
        };
        pos = next;
        line_no += 1;
        let text = std::str::from_utf8(raw)
            .map_err(|_| err("header line is not text").at_line(line_no))?
            .trim();
        if line_no == 1 {
            if text != "ply" {
                return Err(err("not a PLY file (first line is not 'ply')").at_line(1));
            }
            continue;
        }
        let toks: Vec<&str> = text.split_ascii_whitespace().collect();
        let bad = |m: String| err(m).at_line(line_no);
        match toks.first().copied() {
            None | Some("comment") | Some("obj_info") => {}
            Some("format") => {
                encoding = Some(match toks.get(1).copied() {
                    Some("ascii") => PlyEncoding::Ascii,
                    Some("binary_little_endian") => PlyEncoding::BinaryLittleEndian,
                    Some("binary_big_endian") => PlyEncoding::BinaryBigEndian,
                    other => {
                        return Err(bad(format!("unknown format {:?}", other.unwrap_or(""))));
                    }
                });
            }
            Some("element") => {
                let [_, name, count] = toks[..] else {
                    return Err(bad("expected 'element <name> <count>'".into()));
                };
                let count = count.parse::<usize>().map_err(|_| {
                    bad(format!(
                        "element count '{count}' is not a non-negative integer"
                    ))
                    .in_field(name)
                })?;
                elements.push(PlyElement {
                    name: name.to_string(),
                    count,
                    properties: Vec::new(),
                });
            }
            Some("property") => {
                let Some(el) = elements.last_mut() else {
                    return Err(bad("property before any element".into()));
                };
                let prop = match toks[..] {
                    [_, "list", ct, it, name] => {
                        let c = PlyScalar::from_name(ct)
                            .filter(|c| !c.is_float())
                            .ok_or_else(|| {
                                bad(format!("list count type '{ct}' is not an integer type"))
                                    .in_field(name)
                            })?;
                        let i = PlyScalar::from_name(it)
                            .ok_or_else(|| bad(format!("unknown type '{it}'")).in_field(name))?;
                        PlyProperty {
                            name: name.to_string(),
                            list_count: Some(c),
                            scalar: i,
                        }
                    }
                    [_, ty, name] => PlyProperty {
                        name: name.to_string(),
                        list_count: None,
                        scalar: PlyScalar::from_name(ty)
                            .ok_or_else(|| bad(format!("unknown type '{ty}'")).in_field(name))?,
                    },
                    _ => {
                        return Err(bad(
                            "expected 'property <type> <name>' or 'property list <count type> \
                             <item type> <name>'"
                                .into(),
                        ));
                    }
                };
                el.properties.push(prop);
            }
            Some("end_header") => break,
            Some(other) => return Err(bad(format!("unknown header keyword '{other}'"))),
        }
    }
    let encoding = encoding.ok_or_else(|| err("header has no format line"))?;
    Ok(PlyHeader {
        encoding,
        elements,
        body_offset: pos,
        body_line: line_no + 1,
    })
}

/// Reads the values of the body one at a time, in whichever encoding.
enum Body<'a> {
    Ascii {
        text: &'a [u8],
        pos: usize,
        line: usize,
    },
    Binary {
        data: &'a [u8],
        pos: usize,
        big_endian: bool,
    },
}

impl Body<'_> {
    /// Where we are, for error messages.
    fn locate(&self, e: FormatError) -> FormatError {
        match self {
            Body::Ascii { line, .. } => e.at_line(*line),
            Body::Binary { pos, .. } => {
                let m = format!("{} (at body byte {pos})", e.message);
                FormatError { message: m, ..e }
            }
        }
    }

    /// Bytes left (binary) or characters left (ASCII).
    fn remaining(&self) -> usize {
        match self {
            Body::Ascii { text, pos, .. } => text.len().saturating_sub(*pos),
            Body::Binary { data, pos, .. } => data.len().saturating_sub(*pos),
        }
    }

    fn next(&mut self, ty: PlyScalar) -> Result<f64, FormatError> {
        match self {
            Body::Ascii { text, pos, line } => {
                // Skip whitespace, counting lines.
                while *pos < text.len() && text[*pos].is_ascii_whitespace() {
                    if text[*pos] == b'\n' {
                        *line += 1;
                    }
                    *pos += 1;
                }
                let start = *pos;
                while *pos < text.len() && !text[*pos].is_ascii_whitespace() {
                    *pos += 1;
                }
                if start == *pos {
                    return Err(err("data ends early").at_line(*line));
                }
                let tok = std::str::from_utf8(&text[start..*pos])
                    .map_err(|_| err("value is not text").at_line(*line))?;
                let v = if ty.is_float() {
                    tok.parse::<f64>().ok()
                } else {
                    tok.parse::<i64>()
                        .ok()
                        .map(|v| v as f64)
                        .or_else(|| tok.parse::<f64>().ok().filter(|v| v.fract() == 0.0))
                };
                v.ok_or_else(|| err(format!("'{tok}' is not a {:?} value", ty)).at_line(*line))
            }
            Body::Binary {
                data,
                pos,
                big_endian,
            } => {
                let n = ty.size();
                if *pos + n > data.len() {
                    return Err(err(format!(
                        "binary data ends early (at byte {pos} of {})",
                        data.len()
                    )));
                }
                let v = ty.decode(&data[*pos..*pos + n], *big_endian);
                *pos += n;
                Ok(v)
            }
        }
    }

    /// Reads a list length and checks it is a sane count.
    fn next_count(&mut self, ty: PlyScalar) -> Result<usize, FormatError> {
        let v = self.next(ty)?;
        if !(v >= 0.0 && v <= u32::MAX as f64) {
            return Err(self.locate(err(format!("list length {v} is invalid"))));
        }
        Ok(v as usize)
    }
}

/// What a vertex property becomes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum VertexRole {
    Coord(usize),
    Normal(usize),
    Color(usize),
    Intensity,
    Skip,
}

fn vertex_role(name: &str) -> VertexRole {
    match name {
        "x" => VertexRole::Coord(0),
        "y" => VertexRole::Coord(1),
        "z" => VertexRole::Coord(2),
        "nx" | "normal_x" => VertexRole::Normal(0),
        "ny" | "normal_y" => VertexRole::Normal(1),
        "nz" | "normal_z" => VertexRole::Normal(2),
        "red" | "r" | "diffuse_red" => VertexRole::Color(0),
        "green" | "g" | "diffuse_green" => VertexRole::Color(1),
        "blue" | "b" | "diffuse_blue" => VertexRole::Color(2),
        "intensity" => VertexRole::Intensity,
        _ => VertexRole::Skip,
    }
}

/// A colour channel value as 8 bits: floats are taken as 0..1, integers as 0..255.
fn color_u8(v: f64, ty: PlyScalar) -> u8 {
    let v = if ty.is_float() { v * 255.0 } else { v };
    if v.is_nan() {
        0
    } else {
        v.round().clamp(0.0, 255.0) as u8
    }
}

/// Smallest number of bytes (binary) or characters (ASCII) one item of `el` occupies.
fn min_item_size(el: &PlyElement, ascii: bool) -> usize {
    el.properties
        .iter()
        .map(|p| {
            if ascii {
                2 // one character and a separator
            } else {
                p.list_count.unwrap_or(p.scalar).size()
            }
        })
        .sum()
}

/// Parses a PLY file held in memory. Never panics; errors name the line (ASCII) or byte
/// position (binary) and the element.
pub fn parse_ply(bytes: &[u8]) -> Result<PlyData, FormatError> {
    let h = parse_ply_header(bytes)?;
    let data = &bytes[h.body_offset.min(bytes.len())..];
    let ascii = h.encoding == PlyEncoding::Ascii;
    let mut body = match h.encoding {
        PlyEncoding::Ascii => Body::Ascii {
            text: data,
            pos: 0,
            line: h.body_line,
        },
        enc => Body::Binary {
            data,
            pos: 0,
            big_endian: enc == PlyEncoding::BinaryBigEndian,
        },
    };

    let mut cloud = PointCloud::default();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    let mut have_vertices = false;
    let mut have_faces = false;
    let mut poly: Vec<u32> = Vec::new();

    for el in &h.elements {
        let min = min_item_size(el, ascii);
        if min == 0 {
            // Items without properties occupy nothing; there is nothing to read.
            continue;
        }
        if el.count > body.remaining() / min {
            return Err(err(format!(
                "{} {} items cannot fit in the {} bytes left",
                el.count,
                el.name,
                body.remaining()
            ))
            .in_field(el.name.clone()));
        }
        match el.name.as_str() {
            "vertex" if !have_vertices => {
                have_vertices = true;
                let roles: Vec<VertexRole> =
                    el.properties.iter().map(|p| vertex_role(&p.name)).collect();
                let has = |r: VertexRole| roles.contains(&r);
                for k in 0..3 {
                    if !has(VertexRole::Coord(k)) {
                        return Err(err(format!(
                            "vertex has no '{}' property",
                            ["x", "y", "z"][k]
                        ))
                        .in_field("vertex"));
                    }
                }
                for (p, r) in el.properties.iter().zip(&roles) {
                    if *r != VertexRole::Skip && p.list_count.is_some() {
                        return Err(err("is a list, expected a scalar").in_field(p.name.clone()));
                    }
                }
                let normals = (0..3).all(|k| has(VertexRole::Normal(k)));
                let colors = (0..3).all(|k| has(VertexRole::Color(k)));
                let intensity = has(VertexRole::Intensity);
                let n = el.count;
                cloud.points = Vec::with_capacity(n);
                let mut nv = normals.then(|| Vec::with_capacity(n));
                let mut cv = colors.then(|| Vec::with_capacity(n));
                let mut iv = intensity.then(|| Vec::with_capacity(n));
                for _ in 0..n {
                    let (mut p, mut nr, mut c, mut it) = ([0f32; 3], [0f32; 3], [0u8; 3], 0f32);
                    for (prop, role) in el.properties.iter().zip(&roles) {
                        if let Some(ct) = prop.list_count {
                            let len = body.next_count(ct)?;
                            for _ in 0..len {
                                body.next(prop.scalar)?;
                            }
                            continue;
                        }
                        let v = body.next(prop.scalar).map_err(|e| e.in_field(&prop.name))?;
                        match *role {
                            VertexRole::Coord(k) => p[k] = v as f32,
                            VertexRole::Normal(k) => nr[k] = v as f32,
                            VertexRole::Color(k) => c[k] = color_u8(v, prop.scalar),
                            VertexRole::Intensity => it = v as f32,
                            VertexRole::Skip => {}
                        }
                    }
                    cloud.points.push(Point3f::new(p[0], p[1], p[2]));
                    if let Some(v) = &mut nv {
                        v.push(Vector3f::new(nr[0], nr[1], nr[2]));
                    }
                    if let Some(v) = &mut cv {
                        v.push(c);
                    }
                    if let Some(v) = &mut iv {
                        v.push(it);
                    }
                }
                cloud.normals = nv;
                cloud.colors = cv;
                cloud.intensity = iv;
            }
            "face" if !have_faces => {
                have_faces = true;
                let list = el.properties.iter().position(|p| {
                    p.list_count.is_some()
                        && (p.name == "vertex_indices" || p.name == "vertex_index")
                });
                let Some(list) = list else {
                    return Err(err("face has no 'vertex_indices' list").in_field("face"));
                };
                if el.properties[list].scalar.is_float() {
                    return Err(err("face indices are floats").in_field("vertex_indices"));
                }
                // Most meshes are triangles; more are added as needed.
                triangles.reserve(el.count);
                for _ in 0..el.count {
                    for (pi, prop) in el.properties.iter().enumerate() {
                        match prop.list_count {
                            Some(ct) => {
                                let len = body.next_count(ct)?;
                                if pi == list {
                                    poly.clear();
                                }
                                for _ in 0..len {
                                    let v = body.next(prop.scalar)?;
                                    if pi == list {
                                        if !(v >= 0.0 && v < u32::MAX as f64) {
                                            return Err(body.locate(
                                                err(format!("vertex index {v} is invalid"))
                                                    .in_field(prop.name.clone()),
                                            ));
                                        }
                                        poly.push(v as u32);
                                    }
                                }
                                if pi == list {
                                    if poly.len() < 3 {
                                        return Err(body.locate(
                                            err(format!("a face has {} vertices", poly.len()))
                                                .in_field(prop.name.clone()),
                                        ));
                                    }
                                    // Fan triangulation around the first vertex.
                                    for k in 1..poly.len() - 1 {
                                        triangles.push([poly[0], poly[k], poly[k + 1]]);
                                    }
                                }
                            }
                            None => {
                                body.next(prop.scalar)?;
                            }
                        }
                    }
                }
            }
            _ => {
                for _ in 0..el.count {
                    for prop in &el.properties {
                        match prop.list_count {
                            Some(ct) => {
                                let len = body.next_count(ct)?;
                                for _ in 0..len {
                                    body.next(prop.scalar)?;
                                }
                            }
                            None => {
                                body.next(prop.scalar)?;
                            }
                        }
                    }
                }
            }
        }
    }
    if !have_vertices {
        return Err(err("file has no vertex element"));
    }
    cloud.width = cloud.points.len();
    cloud.height = 1;
    let mesh = if triangles.is_empty() {
        None
    } else {
        let mesh = TriangleMesh {
            vertices: cloud.points.clone(),
            triangles,
        };
        mesh.validate()
            .map_err(|m| err(m).in_field("vertex_indices"))?;
        Some(mesh)
    };
    Ok(PlyData { cloud, mesh })
}

/// Reads a PLY file; errors name the file.
pub fn read_ply(path: impl AsRef<Path>) -> Result<PlyData> {
    let path = path.as_ref();
    let bytes = read_file(path)?;
    in_file(path, parse_ply(&bytes))
}

/// Appends `v` in the byte order of `enc`.
fn put<const N: usize>(out: &mut Vec<u8>, le: [u8; N], enc: PlyEncoding) {
    if enc == PlyEncoding::BinaryBigEndian {
        out.extend(le.iter().rev());
    } else {
        out.extend_from_slice(&le);
    }
}

/// Encodes a cloud and optional triangles as PLY: vertex `x y z` (float), `nx ny nz` (float),
/// `red green blue` (uchar), `intensity` (float); faces as `list uchar int vertex_indices`.
/// The triangles index `cloud.points`.
pub fn to_ply_bytes(
    cloud: &PointCloud,
    triangles: Option<&[[u32; 3]]>,
    encoding: PlyEncoding,
) -> Result<Vec<u8>, FormatError> {
    cloud.validate().map_err(err)?;
    let n = cloud.len();
    let tris = triangles.unwrap_or(&[]);
    for (t, tri) in tris.iter().enumerate() {
        if let Some(&bad) = tri.iter().find(|&&i| i as usize >= n) {
            return Err(err(format!("triangle {t} refers to vertex {bad} of {n}")));
        }
        if tri.iter().any(|&i| i > i32::MAX as u32) {
            return Err(err("vertex index exceeds the int range"));
        }
    }
    let mut hdr = String::new();
    let _ = writeln!(hdr, "ply\nformat {} 1.0", encoding.keyword());
    let _ = writeln!(hdr, "comment written by partloc");
    let _ = writeln!(hdr, "element vertex {n}");
    hdr.push_str("property float x\nproperty float y\nproperty float z\n");
    if cloud.normals.is_some() {
        hdr.push_str("property float nx\nproperty float ny\nproperty float nz\n");
    }
    if cloud.colors.is_some() {
        hdr.push_str("property uchar red\nproperty uchar green\nproperty uchar blue\n");
    }
    if cloud.intensity.is_some() {
        hdr.push_str("property float intensity\n");
    }
    if triangles.is_some() {
        let _ = writeln!(hdr, "element face {}", tris.len());
        hdr.push_str("property list uchar int vertex_indices\n");
    }
    hdr.push_str("end_header\n");
    if encoding == PlyEncoding::Ascii {
        let mut s = hdr;
        for i in 0..n {
            let p = cloud.points[i];
            // Shortest text that reads back bit-exactly.
            let _ = write!(s, "{} {} {}", p.x, p.y, p.z);
            if let Some(v) = &cloud.normals {
                let _ = write!(s, " {} {} {}", v[i].x, v[i].y, v[i].z);
            }
            if let Some(v) = &cloud.colors {
                let _ = write!(s, " {} {} {}", v[i][0], v[i][1], v[i][2]);
            }
            if let Some(v) = &cloud.intensity {
                let _ = write!(s, " {}", v[i]);
            }
            s.push('\n');
        }
        for t in tris {
            let _ = writeln!(s, "3 {} {} {}", t[0], t[1], t[2]);
        }
        return Ok(s.into_bytes());
    }
    let mut out = hdr.into_bytes();
    out.reserve(n * 32 + tris.len() * 13);
    for i in 0..n {
        let p = cloud.points[i];
        for v in [p.x, p.y, p.z] {
            put(&mut out, v.to_le_bytes(), encoding);
        }
        if let Some(ns) = &cloud.normals {
            for v in [ns[i].x, ns[i].y, ns[i].z] {
                put(&mut out, v.to_le_bytes(), encoding);
            }
        }
        if let Some(cs) = &cloud.colors {
            out.extend_from_slice(&cs[i]);
        }
        if let Some(is) = &cloud.intensity {
            put(&mut out, is[i].to_le_bytes(), encoding);
        }
    }
    for t in tris {
        out.push(3);
        for &i in t {
            put(&mut out, (i as i32).to_le_bytes(), encoding);
        }
    }
    Ok(out)
}

/// Encodes a mesh as PLY (vertices `x y z`, faces `list uchar int vertex_indices`).
pub fn mesh_to_ply_bytes(
    mesh: &TriangleMesh,
    encoding: PlyEncoding,
) -> Result<Vec<u8>, FormatError> {
    let cloud = PointCloud::from_points(mesh.vertices.clone());
    to_ply_bytes(&cloud, Some(&mesh.triangles), encoding)
}

/// Writes a cloud (with its normals, colours and intensity) as a PLY file.
pub fn write_ply_cloud(
    path: impl AsRef<Path>,
    cloud: &PointCloud,
    encoding: PlyEncoding,
) -> Result<()> {
    let path = path.as_ref();
    let bytes = in_file(path, to_ply_bytes(cloud, None, encoding))?;
    write_file(path, &bytes)
}

/// Writes a triangle mesh as a PLY file.
pub fn write_ply_mesh(
    path: impl AsRef<Path>,
    mesh: &TriangleMesh,
    encoding: PlyEncoding,
) -> Result<()> {
    let path = path.as_ref();
    let bytes = in_file(path, mesh_to_ply_bytes(mesh, encoding))?;
    write_file(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    const ENCODINGS: [PlyEncoding; 3] = [
        PlyEncoding::Ascii,
        PlyEncoding::BinaryLittleEndian,
        PlyEncoding::BinaryBigEndian,
    ];

    fn sample_cloud(n: usize) -> PointCloud {
        let mut c = PointCloud::from_points(
            (0..n)
                .map(|i| Point3f::new(i as f32 / 7.0, -(i as f32), 1e-3 * i as f32))
                .collect(),
        );
        c.normals = Some((0..n).map(|i| Vector3f::new(1.0, 0.0, i as f32)).collect());
        c.colors = Some((0..n).map(|i| [i as u8, 3, 250]).collect());
        c.intensity = Some((0..n).map(|i| i as f32 * 0.125).collect());
        c
    }

    #[test]
    fn cloud_and_mesh_round_trip_every_encoding() {
        let c = sample_cloud(10);
        let tris = [[0u32, 1, 2], [2, 3, 9]];
        for enc in ENCODINGS {
            let d = parse_ply(&to_ply_bytes(&c, Some(&tris), enc).unwrap()).unwrap();
            assert_eq!(d.cloud, c, "{enc:?}");
            assert_eq!(d.mesh.unwrap().triangles, tris);
            let d = parse_ply(&to_ply_bytes(&c, None, enc).unwrap()).unwrap();
            assert!(d.mesh.is_none());
        }
    }

    #[test]
    fn reads_doubles_float_colours_polygons_and_skips_other_elements() {
        let text = "ply\nformat ascii 1.0\ncomment x\nelement vertex 5\nproperty double x\n\
                    property double y\nproperty double z\nproperty float red\nproperty float green\n\
                    property float blue\nproperty list uchar int extra\nelement face 1\n\
                    property uchar flags\nproperty list ushort uint vertex_index\n\
                    element edge 1\nproperty int a\nproperty int b\nend_header\n\
                    0 0 0 1 0 0 2 5 6\n1 0 0 0 1 0 0\n1 1 0 0 0 1 1 9\n0 1 0 .5 .5 .5 0\n\
                    0.5 2 0 0 0 0 0\n7 5 0 1 2 4 3\n0 1\n";
        let d = parse_ply(text.as_bytes()).unwrap();
        assert_eq!(d.cloud.len(), 5);
        assert_eq!(d.cloud.colors.as_ref().unwrap()[0], [255, 0, 0]);
        assert_eq!(d.cloud.colors.as_ref().unwrap()[3], [128, 128, 128]);
        assert_eq!(
            d.mesh.unwrap().triangles,
            vec![[0, 1, 2], [0, 2, 4], [0, 4, 3]]
        );
    }

    #[test]
    fn malformed_files_are_errors() {
        let good = to_ply_bytes(&sample_cloud(4), Some(&[[0, 1, 2]]), PlyEncoding::Ascii).unwrap();
        let good = String::from_utf8(good).unwrap();
        // Index out of range.
        let bad = good.replace("3 0 1 2", "3 0 1 7");
        assert!(
            parse_ply(bad.as_bytes())
                .unwrap_err()
                .to_string()
                .contains("vertex 7")
        );
        // A letter where a number belongs: the line is named.
        let bad = good.replacen("0.14285715", "zz", 1);
        let e = parse_ply(bad.as_bytes()).unwrap_err();
        assert_eq!(e.line, Some(19), "{e}");
        // Huge element count: refused before allocating.
        let bad = good.replace("element vertex 4", "element vertex 400000000000");
        assert!(parse_ply(bad.as_bytes()).is_err());
        assert!(
            parse_ply(b"ply\nformat ascii 1.0\nelement vertex 1\nend_header\n1 2 3\n").is_err()
        );
        assert!(parse_ply(b"plx\n").is_err());
        assert!(parse_ply(b"ply\nformat binary_little_endian 1.0\nend_header\n").is_err());
        // Truncated binary.
        let bin = to_ply_bytes(&sample_cloud(4), None, PlyEncoding::BinaryLittleEndian).unwrap();
        assert!(parse_ply(&bin[..bin.len() - 1]).is_err());
    }
}
