//! PCD point clouds (ascii, binary, binary_compressed).
//!
//! Reads the Point Cloud Library's PCD format, v0.7 and the older v0.5/v0.6 headers (which may
//! call `FIELDS` `COLUMNS` and omit `VERSION`, `TYPE`, `COUNT`, `WIDTH`/`HEIGHT` or `POINTS`).
//! Any field layout is accepted: `x y z` (required), `normal_x normal_y normal_z`, `rgb` / `rgba`
//! (packed `0x00RRGGBB` / `0xAARRGGBB` in a 4-byte field of any type, the float flavour
//! reinterpreted bit for bit), `intensity`; every other field (`curvature`, padding `_`, fields
//! with `COUNT > 1`, ...) is skipped. Types `F` (4, 8 bytes), `U` and `I` (1, 2, 4, 8 bytes).
//!
//! `binary` stores the points one after the other (little endian); `binary_compressed` stores
//! `u32` compressed size, `u32` uncompressed size, then LZF-compressed data holding the fields
//! column by column (all values of the first field, then of the second, ...).
//!
//! Organized clouds (`HEIGHT > 1`) stay organized and NaN points are kept. Every size computed
//! from a header is checked against overflow and against the data actually present before
//! anything is allocated.

use std::fmt::Write as _;
use std::path::Path;

use partloc_core::{Point3f, PointCloud, Vector3f};

use crate::error::{FormatError, Result, ShapeError, in_file, read_file, write_file};

const FMT: &str = "PCD";

fn err(msg: impl Into<String>) -> FormatError {
    FormatError::new(FMT, msg)
}

/// How the point data of a PCD file is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PcdEncoding {
    /// One text line per point.
    Ascii,
    /// Little-endian records, one per point.
    Binary,
    /// LZF-compressed, column-wise little-endian data.
    BinaryCompressed,
}

impl PcdEncoding {
    /// The word after `DATA` in the header.
    pub fn keyword(self) -> &'static str {
        match self {
            PcdEncoding::Ascii => "ascii",
            PcdEncoding::Binary => "binary",
            PcdEncoding::BinaryCompressed => "binary_compressed",
        }
    }
}

/// Storage type of one value (`TYPE` letter and `SIZE`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PcdScalar {
    /// `F 4`.
    F32,
    /// `F 8`.
    F64,
    /// `U 1`.
    U8,
    /// `U 2`.
    U16,
    /// `U 4`.
    U32,
    /// `U 8`.
    U64,
    /// `I 1`.
    I8,
    /// `I 2`.
    I16,
    /// `I 4`.
    I32,
    /// `I 8`.
    I64,
}

impl PcdScalar {
    fn from_type_size(ty: char, size: usize) -> Option<Self> {
        Some(match (ty, size) {
            ('F', 4) => PcdScalar::F32,
            ('F', 8) => PcdScalar::F64,
            ('U', 1) => PcdScalar::U8,
            ('U', 2) => PcdScalar::U16,
            ('U', 4) => PcdScalar::U32,
            ('U', 8) => PcdScalar::U64,
            ('I', 1) => PcdScalar::I8,
            ('I', 2) => PcdScalar::I16,
            ('I', 4) => PcdScalar::I32,
            ('I', 8) => PcdScalar::I64,
            _ => return None,
        })
    }

    /// Bytes per value.
    pub fn size(self) -> usize {
        match self {
            PcdScalar::U8 | PcdScalar::I8 => 1,
            PcdScalar::U16 | PcdScalar::I16 => 2,
            PcdScalar::F32 | PcdScalar::U32 | PcdScalar::I32 => 4,
            PcdScalar::F64 | PcdScalar::U64 | PcdScalar::I64 => 8,
        }
    }

    /// The `TYPE` letter.
    pub fn type_letter(self) -> char {
        match self {
            PcdScalar::F32 | PcdScalar::F64 => 'F',
            PcdScalar::U8 | PcdScalar::U16 | PcdScalar::U32 | PcdScalar::U64 => 'U',
            _ => 'I',
        }
    }

    /// Value of the little-endian bytes `b` (at least `size()` of them) as f64.
    #[inline]
    fn read_le(self, b: &[u8]) -> f64 {
        fn arr<const N: usize>(b: &[u8]) -> [u8; N] {
            let mut a = [0u8; N];
            a.copy_from_slice(&b[..N]);
            a
        }
        match self {
            PcdScalar::F32 => f32::from_le_bytes(arr(b)) as f64,
            PcdScalar::F64 => f64::from_le_bytes(arr(b)),
            PcdScalar::U8 => b[0] as f64,
            PcdScalar::U16 => u16::from_le_bytes(arr(b)) as f64,
            PcdScalar::U32 => u32::from_le_bytes(arr(b)) as f64,
            PcdScalar::U64 => u64::from_le_bytes(arr(b)) as f64,
            PcdScalar::I8 => b[0] as i8 as f64,
            PcdScalar::I16 => i16::from_le_bytes(arr(b)) as f64,
            PcdScalar::I32 => i32::from_le_bytes(arr(b)) as f64,
            PcdScalar::I64 => i64::from_le_bytes(arr(b)) as f64,
        }
    }

    /// Parses an ASCII token of this type as f64.
    fn parse_text(self, tok: &str) -> Option<f64> {
        match self {
            PcdScalar::F32 | PcdScalar::F64 => tok.parse::<f64>().ok(),
            // Integers are sometimes written with a decimal point; accept what is a number.
            _ => tok
                .parse::<i64>()
                .map(|v| v as f64)
                .or_else(|_| tok.parse::<u64>().map(|v| v as f64))
                .or_else(|_| tok.parse::<f64>())
                .ok(),
        }
    }
}

/// One field (column group) of a PCD header.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PcdField {
    /// Field name (`x`, `rgb`, `normal_x`, `_` for padding, ...).
    pub name: String,
    /// Storage type.
    pub scalar: PcdScalar,
    /// Values per point.
    pub count: usize,
}

/// A parsed PCD header.
#[derive(Debug, Clone, PartialEq)]
pub struct PcdHeader {
    /// `VERSION` (empty when absent).
    pub version: String,
    /// The fields in file order.
    pub fields: Vec<PcdField>,
    /// Columns (`WIDTH`).
    pub width: usize,
    /// Rows (`HEIGHT`); 1 for an unorganized cloud.
    pub height: usize,
    /// `VIEWPOINT` tx ty tz qw qx qy qz (identity when absent). Not applied to the points.
    pub viewpoint: [f64; 7],
    /// `POINTS`.
    pub points: usize,
    /// How the data is stored.
    pub encoding: PcdEncoding,
    /// Byte offset of the data in the file.
    pub data_offset: usize,
    /// 1-based line number of the first data line (for ASCII error messages).
    pub data_line: usize,
}

impl PcdHeader {
    /// Bytes per point in the binary encodings (overflow-checked).
    pub fn point_size(&self) -> Option<usize> {
        self.fields.iter().try_fold(0usize, |acc, f| {
            f.scalar
                .size()
                .checked_mul(f.count)
                .and_then(|s| acc.checked_add(s))
        })
    }
}

/// Splits off the next line of `bytes` from `pos`; returns `(line, next_pos)`.
fn next_line(bytes: &[u8], pos: usize) -> Option<(&[u8], usize)> {
    if pos >= bytes.len() {
        return None;
    }
    let rest = &bytes[pos..];
    match rest.iter().position(|&b| b == b'\n') {
        Some(i) => Some((&rest[..i], pos + i + 1)),
        None => Some((rest, bytes.len())),
    }
}

fn parse_usize(tok: &str, line: usize, keyword: &str) -> Result<usize, FormatError> {
    tok.parse::<usize>().map_err(|_| {
        err(format!("'{tok}' is not a non-negative integer"))
            .at_line(line)
            .in_field(keyword)
    })
}

/// Parses the header of a PCD file.
pub fn parse_pcd_header(bytes: &[u8]) -> Result<PcdHeader, FormatError> {
    let mut version = String::new();
    let mut names: Option<Vec<String>> = None;
    let mut sizes: Option<Vec<usize>> = None;
    let mut types: Option<Vec<char>> = None;
    let mut counts: Option<Vec<usize>> = None;
    let mut width: Option<usize> = None;
    let mut height: Option<usize> = None;
    let mut points: Option<usize> = None;
    let mut viewpoint = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0];
    let mut pos = 0;
    let mut line_no = 0;
    let (encoding, data_offset, data_line) = loop {
        let Some((raw, next)) = next_line(bytes, pos) else {
            return Err(err("header ends without a DATA line"));
        };
        pos = next;
        line_no += 1;
        if line_no > 1000 {
            return Err(err(
                "no DATA line in the first 1000 lines (not a PCD file?)",
            ));
        }
        let text = std::str::from_utf8(raw)
            .map_err(|_| err("header line is not text").at_line(line_no))?;
        let text = text.trim();
        if text.is_empty() || text.starts_with('#') {
            continue;
        }
        let mut toks = text.split_ascii_whitespace();
        let keyword = toks.next().unwrap_or_default().to_ascii_uppercase();
        let rest: Vec<&str> = toks.collect();
        let one = |k: &str| -> Result<&str, FormatError> {
            match rest.as_slice() {
                [v] => Ok(*v),
                _ => Err(err(format!("expected one value, found {}", rest.len()))
                    .at_line(line_no)
                    .in_field(k)),
            }
        };
        match keyword.as_str() {
            "VERSION" => version = rest.join(" "),
            "FIELDS" | "COLUMNS" => {
                if rest.is_empty() {
                    return Err(err("no field names").at_line(line_no).in_field("FIELDS"));
                }
                names = Some(rest.iter().map(|s| s.to_string()).collect());
            }
            "SIZE" => {
                let v = rest
                    .iter()
                    .map(|t| parse_usize(t, line_no, "SIZE"))
                    .collect::<Result<Vec<_>, _>>()?;
                sizes = Some(v);
            }
            "TYPE" => {
                let v = rest
                    .iter()
                    .map(|t| {
                        let mut c = t.chars();
                        match (c.next(), c.next()) {
                            (Some(ch @ ('F' | 'U' | 'I' | 'f' | 'u' | 'i')), None) => {
                                Ok(ch.to_ascii_uppercase())
                            }
                            _ => Err(err(format!("unknown type '{t}' (expected F, U or I)"))
                                .at_line(line_no)
                                .in_field("TYPE")),
                        }
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                types = Some(v);
            }
            "COUNT" => {
                let v = rest
                    .iter()
                    .map(|t| parse_usize(t, line_no, "COUNT"))
                    .collect::<Result<Vec<_>, _>>()?;
                if v.contains(&0) {
                    return Err(err("a field has COUNT 0")
                        .at_line(line_no)
                        .in_field("COUNT"));
                }
                counts = Some(v);
            }
            "WIDTH" => width = Some(parse_usize(one("WIDTH")?, line_no, "WIDTH")?),
            "HEIGHT" => height = Some(parse_usize(one("HEIGHT")?, line_no, "HEIGHT")?),
            "POINTS" => points = Some(parse_usize(one("POINTS")?, line_no, "POINTS")?),
            "VIEWPOINT" => {
                if rest.len() != 7 {
                    return Err(err(format!("expected 7 values, found {}", rest.len()))
                        .at_line(line_no)
                        .in_field("VIEWPOINT"));
                }
                for (v, t) in viewpoint.iter_mut().zip(&rest) {
                    *v = t.parse::<f64>().map_err(|_| {
                        err(format!("'{t}' is not a number"))
                            .at_line(line_no)
                            .in_field("VIEWPOINT")
                    })?;
                }
            }
            "DATA" => {
                let enc = match one("DATA")?.to_ascii_lowercase().as_str() {
                    "ascii" => PcdEncoding::Ascii,
                    "binary" => PcdEncoding::Binary,
                    "binary_compressed" => PcdEncoding::BinaryCompressed,
                    other => {
                        return Err(err(format!(
                            "unknown encoding '{other}' (expected ascii, binary or binary_compressed)"
                        ))
                        .at_line(line_no)
                        .in_field("DATA"));
                    }
                };
                break (enc, pos, line_no + 1);
            }
            other => {
                return Err(err(format!("unknown header keyword '{other}'")).at_line(line_no));
            }
        }
    };

    let names = names.ok_or_else(|| err("header has no FIELDS line"))?;
    let n = names.len();
    let check_len = |what: &str, len: usize| -> Result<(), FormatError> {
        if len == n {
            Ok(())
        } else {
            Err(err(format!("{len} {what} entries for {n} fields")).in_field(what))
        }
    };
    let types = match types {
        Some(t) => {
            check_len("TYPE", t.len())?;
            t
        }
        // Headers before v0.7 may omit TYPE; their data is float.
        None => vec!['F'; n],
    };
    let sizes = match sizes {
        Some(s) => {
            check_len("SIZE", s.len())?;
            s
        }
        None => vec![4; n],
    };
    let counts = match counts {
        Some(c) => {
            check_len("COUNT", c.len())?;
            c
        }
        None => vec![1; n],
    };
    let mut fields = Vec::with_capacity(n);
    for i in 0..n {
        let scalar = PcdScalar::from_type_size(types[i], sizes[i]).ok_or_else(|| {
            err(format!(
                "TYPE {} with SIZE {} is not supported",
                types[i], sizes[i]
            ))
            .in_field(names[i].clone())
        })?;
        fields.push(PcdField {
            name: names[i].clone(),
            scalar,
            count: counts[i],
        });
    }
    let (width, height, points) = match (width, height, points) {
        (Some(w), h, p) => {
            let h = h.unwrap_or(1);
            let wh = w
                .checked_mul(h)
                .ok_or_else(|| err(format!("WIDTH {w} x HEIGHT {h} overflows")))?;
            let p = p.unwrap_or(wh);
            (w, h, p)
        }
        (None, h, Some(p)) => {
            let h = h.unwrap_or(1);
            if h == 0 || p % h != 0 {
                return Err(err(format!("POINTS {p} is not a multiple of HEIGHT {h}")));
            }
            (p / h, h, p)
        }
        (None, _, None) => return Err(err("header has neither WIDTH nor POINTS")),
    };
    if width.checked_mul(height) != Some(points) {
        return Err(err(format!(
            "WIDTH {width} x HEIGHT {height} does not match POINTS {points}"
        )));
    }
    let header = PcdHeader {
        version,
        fields,
        width,
        height,
        viewpoint,
        points,
        encoding,
        data_offset,
        data_line,
    };
    if header.point_size().is_none() {
        return Err(err("point size overflows").in_field("SIZE"));
    }
    Ok(header)
}

/// What a field's values become in the cloud.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    Coord(usize),
    Normal(usize),
    Color,
    Intensity,
}

/// Where the value of a used field is: its role, type, and byte offset within a binary record
/// (or token index within an ASCII line).
#[derive(Debug, Clone, Copy)]
struct Slot {
    role: Role,
    scalar: PcdScalar,
    byte_offset: usize,
    token: usize,
    /// Index of the field in the header (for binary_compressed column offsets).
    field: usize,
}

struct Layout {
    slots: Vec<Slot>,
    has_normals: bool,
    has_color: bool,
    has_intensity: bool,
}

fn layout(h: &PcdHeader) -> Result<Layout, FormatError> {
    let mut slots = Vec::new();
    let (mut byte_offset, mut token) = (0usize, 0usize);
    let mut seen = [false; 3];
    let mut normals = [false; 3];
    let mut has_color = false;
    let mut has_intensity = false;
    for (fi, f) in h.fields.iter().enumerate() {
        let role = match f.name.as_str() {
            "x" => Some(Role::Coord(0)),
            "y" => Some(Role::Coord(1)),
            "z" => Some(Role::Coord(2)),
            "normal_x" => Some(Role::Normal(0)),
            "normal_y" => Some(Role::Normal(1)),
            "normal_z" => Some(Role::Normal(2)),
            "rgb" | "rgba" if f.scalar.size() == 4 && f.count == 1 && !has_color => {
                Some(Role::Color)
            }
            "intensity" if f.count == 1 && !has_intensity => Some(Role::Intensity),
            _ => None,
        };
        if let Some(role) = role {
            let dup = match role {
                Role::Coord(k) => std::mem::replace(&mut seen[k], true),
                Role::Normal(k) => std::mem::replace(&mut normals[k], true),
                Role::Color => std::mem::replace(&mut has_color, true),
                Role::Intensity => std::mem::replace(&mut has_intensity, true),
            };
            if dup {
                return Err(err("field appears twice").in_field(f.name.clone()));
            }
            if f.count != 1 {
                return Err(err(format!("COUNT {} (expected 1)", f.count)).in_field(f.name.clone()));
            }
            slots.push(Slot {
                role,
                scalar: f.scalar,
                byte_offset,
                token,
                field: fi,
            });
        }
        // point_size() succeeded, so these sums do not overflow.
        byte_offset += f.scalar.size() * f.count;
        token += f.count;
    }
    if let Some(k) = seen.iter().position(|s| !s) {
        return Err(err(format!(
            "the cloud has no '{}' field",
            ["x", "y", "z"][k]
        )));
    }
    let has_normals = normals.iter().all(|&b| b);
    if !has_normals {
        // An incomplete normal is no normal.
        slots.retain(|s| !matches!(s.role, Role::Normal(_)));
    }
    Ok(Layout {
        slots,
        has_normals,
        has_color,
        has_intensity,
    })
}

/// Accumulates the per-point values into the cloud's arrays.
struct Builder {
    points: Vec<Point3f>,
    normals: Option<Vec<Vector3f>>,
    colors: Option<Vec<[u8; 3]>>,
    intensity: Option<Vec<f32>>,
}

impl Builder {
    fn new(l: &Layout, n: usize) -> Self {
        Builder {
            points: Vec::with_capacity(n),
            normals: l.has_normals.then(|| Vec::with_capacity(n)),
            colors: l.has_color.then(|| Vec::with_capacity(n)),
            intensity: l.has_intensity.then(|| Vec::with_capacity(n)),
        }
    }

    fn finish(self, h: &PcdHeader) -> PointCloud {
        PointCloud {
            points: self.points,
            normals: self.normals,
            colors: self.colors,
            intensity: self.intensity,
            width: h.width,
            height: h.height,
            sensor_origin: sensor_origin(&h.viewpoint),
        }
    }
}

/// Unpacks `0x??RRGGBB`.
#[inline]
fn unpack_rgb(bits: u32) -> [u8; 3] {
    [(bits >> 16) as u8, (bits >> 8) as u8, bits as u8]
}

/// Raw 32 bits of a 4-byte colour field.
#[inline]
fn color_bits(b: &[u8]) -> u32 {
    u32::from_le_bytes([b[0], b[1], b[2], b[3]])
}

/// Calls `value(slot)` for the slots of one point and pushes the point. `value` returns the
/// number (for coordinates, normals, intensity) and `bits` the packed colour.
#[inline]
fn push_point(
    b: &mut Builder,
    slots: &[Slot],
    mut value: impl FnMut(&Slot) -> Result<f64, FormatError>,
    mut bits: impl FnMut(&Slot) -> Result<u32, FormatError>,
) -> Result<(), FormatError> {
    let mut p = [0f32; 3];
    let mut nrm = [0f32; 3];
    let mut color = [0u8; 3];
    let mut inten = 0f32;
    for s in slots {
        match s.role {
            Role::Coord(k) => p[k] = value(s)? as f32,
            Role::Normal(k) => nrm[k] = value(s)? as f32,
            Role::Intensity => inten = value(s)? as f32,
            Role::Color => color = unpack_rgb(bits(s)?),
        }
    }
    b.points.push(Point3f::new(p[0], p[1], p[2]));
    if let Some(v) = &mut b.normals {
        v.push(Vector3f::new(nrm[0], nrm[1], nrm[2]));
    }
    if let Some(v) = &mut b.colors {
        v.push(color);
    }
    if let Some(v) = &mut b.intensity {
        v.push(inten);
    }
    Ok(())
}

fn parse_binary(h: &PcdHeader, l: &Layout, data: &[u8]) -> Result<PointCloud, FormatError> {
    let stride = h.point_size().ok_or_else(|| err("point size overflows"))?;
    let need = stride
        .checked_mul(h.points)
        .ok_or_else(|| err(format!("{} points of {stride} bytes overflow", h.points)))?;
    if data.len() < need {
        return Err(err(format!(
            "binary data has {} bytes, {} points of {stride} bytes need {need}",
            data.len(),
            h.points
        )));
    }
    let mut b = Builder::new(l, h.points);
    if stride == 0 {
        // No bytes per point (cannot happen with x, y, z present, kept for safety).
        return Ok(b.finish(h));
    }
    // Fast path for the common `x y z` float layout (scene clouds): no per-value dispatch.
    if let [x, y, z] = l.slots[..]
        && [x, y, z].iter().all(|s| s.scalar == PcdScalar::F32)
        && (x.role, y.role, z.role) == (Role::Coord(0), Role::Coord(1), Role::Coord(2))
    {
        let f =
            |rec: &[u8], o: usize| f32::from_le_bytes([rec[o], rec[o + 1], rec[o + 2], rec[o + 3]]);
        b.points
            .extend(data[..need].chunks_exact(stride).map(|rec| {
                Point3f::new(
                    f(rec, x.byte_offset),
                    f(rec, y.byte_offset),
                    f(rec, z.byte_offset),
                )
            }));
        return Ok(b.finish(h));
    }
    for rec in data[..need].chunks_exact(stride) {
        push_point(
            &mut b,
            &l.slots,
            |s| Ok(s.scalar.read_le(&rec[s.byte_offset..])),
            |s| Ok(color_bits(&rec[s.byte_offset..])),
        )?;
    }
    Ok(b.finish(h))
}

fn parse_compressed(h: &PcdHeader, l: &Layout, data: &[u8]) -> Result<PointCloud, FormatError> {
    if data.len() < 8 {
        return Err(err("binary_compressed data lacks its 8-byte size prefix"));
    }
    let compressed = u32::from_le_bytes([data[0], data[1], data[2], data[3]]) as usize;
    let uncompressed = u32::from_le_bytes([data[4], data[5], data[6], data[7]]) as usize;
    let body = &data[8..];
    if compressed > body.len() {
        return Err(err(format!(
            "binary_compressed data declares {compressed} compressed bytes, {} present",
            body.len()
        )));
    }
    let stride = h.point_size().ok_or_else(|| err("point size overflows"))?;
    let need = stride
        .checked_mul(h.points)
        .ok_or_else(|| err(format!("{} points of {stride} bytes overflow", h.points)))?;
    if uncompressed != need {
        return Err(err(format!(
            "binary_compressed data declares {uncompressed} uncompressed bytes, {} points of \
             {stride} bytes need {need}",
            h.points
        )));
    }
    let raw = lzf_decompress(&body[..compressed], uncompressed)?;
    // Column starts: field i's values for all points are contiguous.
    let mut col_start = Vec::with_capacity(h.fields.len());
    let mut off = 0usize;
    for f in &h.fields {
        col_start.push(off);
        off += f.scalar.size() * f.count * h.points;
    }
    let mut b = Builder::new(l, h.points);
    for i in 0..h.points {
        let at = |s: &Slot| col_start[s.field] + i * s.scalar.size();
        push_point(
            &mut b,
            &l.slots,
            |s| Ok(s.scalar.read_le(&raw[at(s)..])),
            |s| Ok(color_bits(&raw[at(s)..])),
        )?;
    }
    Ok(b.finish(h))
}

fn parse_ascii(h: &PcdHeader, l: &Layout, data: &[u8]) -> Result<PointCloud, FormatError> {
    // point_size() succeeded and every value has at least one byte, so this sum cannot
    // overflow; it can still be huge (a malicious COUNT), so it never sizes an allocation.
    let tokens_per_point: usize = h.fields.iter().map(|f| f.count).sum();
    // A point takes at least two bytes per token ("0 "): bound the allocation by the data.
    let cap = h
        .points
        .min(data.len() / tokens_per_point.saturating_mul(2).max(1) + 1);
    let mut b = Builder::new(l, cap);
    let mut pos = 0;
    let mut line_no = h.data_line - 1;
    let mut toks: Vec<&str> = Vec::new();
    while b.points.len() < h.points {
        let Some((raw, next)) = next_line(data, pos) else {
            return Err(err(format!(
                "ascii data ends after {} of {} points",
                b.points.len(),
                h.points
            ))
            .at_line(line_no + 1));
        };
        pos = next;
        line_no += 1;
        let text = std::str::from_utf8(raw).map_err(|_| err("not text").at_line(line_no))?;
        toks.clear();
        toks.extend(text.split_ascii_whitespace());
        if toks.is_empty() {
            continue;
        }
        if toks.len() != tokens_per_point {
            return Err(err(format!(
                "{} values, expected {tokens_per_point}",
                toks.len()
            ))
            .at_line(line_no));
        }
        let name = |s: &Slot| h.fields[s.field].name.clone();
        push_point(
            &mut b,
            &l.slots,
            |s| {
                let t = toks[s.token];
                s.scalar.parse_text(t).ok_or_else(|| {
                    err(format!("'{t}' is not a number"))
                        .at_line(line_no)
                        .in_field(name(s))
                })
            },
            |s| {
                let t = toks[s.token];
                // PCL writes packed colours as the integer value of their bits even for TYPE F;
                // other writers print the float whose bits hold the colour.
                t.parse::<u32>()
                    .ok()
                    .or_else(|| t.parse::<i64>().ok().map(|v| v as u32))
                    .or_else(|| t.parse::<f32>().ok().map(f32::to_bits))
                    .ok_or_else(|| {
                        err(format!("'{t}' is not a packed colour"))
                            .at_line(line_no)
                            .in_field(name(s))
                    })
            },
        )?;
    }
    Ok(b.finish(h))
}

/// Parses a PCD file held in memory. Never panics; errors name the line or field.
pub fn parse_pcd(bytes: &[u8]) -> Result<PointCloud, FormatError> {
    let h = parse_pcd_header(bytes)?;
    let l = layout(&h)?;
    let data = &bytes[h.data_offset.min(bytes.len())..];
    match h.encoding {
        PcdEncoding::Ascii => parse_ascii(&h, &l, data),
        PcdEncoding::Binary => parse_binary(&h, &l, data),
        PcdEncoding::BinaryCompressed => parse_compressed(&h, &l, data),
    }
}

/// The sensor position a `VIEWPOINT` records: `None` for the default `0 0 0 1 0 0 0`, which
/// writers put in whether or not they know where the sensor was (PCL, ROS's `pcl_ros`); any
/// other value, a rotation alone included, states the pose, so its translation is the sensor.
fn sensor_origin(viewpoint: &[f64; 7]) -> Option<nalgebra::Point3<f64>> {
    const DEFAULT: [f64; 7] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0];
    let finite = viewpoint.iter().all(|v| v.is_finite());
    (finite && *viewpoint != DEFAULT)
        .then(|| nalgebra::Point3::new(viewpoint[0], viewpoint[1], viewpoint[2]))
}

/// Reads a PCD file; errors name the file.
pub fn read_pcd(path: impl AsRef<Path>) -> Result<PointCloud> {
    let path = path.as_ref();
    let bytes = read_file(path)?;
    in_file(path, parse_pcd(&bytes))
}

/// Gives an unorganized cloud the image shape `width x height` (row-major, as the Astra cloud,
/// which declares `WIDTH 307200 HEIGHT 1` for a 640 x 480 raster).
pub fn reshape_organized(
    cloud: &mut PointCloud,
    width: usize,
    height: usize,
) -> Result<(), ShapeError> {
    if width.checked_mul(height) != Some(cloud.len()) {
        return Err(ShapeError {
            points: cloud.len(),
            width,
            height,
        });
    }
    cloud.width = width;
    cloud.height = height;
    Ok(())
}

/// Encodes a cloud as PCD v0.7 with fields `x y z [normal_x normal_y normal_z] [rgb]
/// [intensity]` (coordinates, normals and intensity `F 4`; `rgb` packed `0x00RRGGBB` as `U 4`).
pub fn to_pcd_bytes(cloud: &PointCloud, encoding: PcdEncoding) -> Result<Vec<u8>, FormatError> {
    cloud.validate().map_err(err)?;
    let n = cloud.len();
    let mut names = vec!["x", "y", "z"];
    if cloud.normals.is_some() {
        names.extend(["normal_x", "normal_y", "normal_z"]);
    }
    if cloud.colors.is_some() {
        names.push("rgb");
    }
    if cloud.intensity.is_some() {
        names.push("intensity");
    }
    let types: Vec<&str> = names
        .iter()
        .map(|&f| if f == "rgb" { "U" } else { "F" })
        .collect();
    let k = names.len();
    let mut out = String::new();
    let _ = writeln!(out, "# .PCD v0.7 - Point Cloud Data file format");
    let _ = writeln!(out, "VERSION 0.7");
    let _ = writeln!(out, "FIELDS {}", names.join(" "));
    let _ = writeln!(out, "SIZE {}", vec!["4"; k].join(" "));
    let _ = writeln!(out, "TYPE {}", types.join(" "));
    let _ = writeln!(out, "COUNT {}", vec!["1"; k].join(" "));
    let _ = writeln!(out, "WIDTH {}", cloud.width);
    let _ = writeln!(out, "HEIGHT {}", cloud.height);
    match cloud.sensor_origin {
        Some(o) if o != nalgebra::Point3::origin() => {
            let _ = writeln!(out, "VIEWPOINT {} {} {} 1 0 0 0", o.x, o.y, o.z);
        }
        _ => {
            let _ = writeln!(out, "VIEWPOINT 0 0 0 1 0 0 0");
        }
    }
    let _ = writeln!(out, "POINTS {n}");
    let _ = writeln!(out, "DATA {}", encoding.keyword());
    // The 4-byte words of point i, in field order.
    let words = |i: usize, w: &mut Vec<u32>| {
        w.clear();
        let p = cloud.points[i];
        w.extend([p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]);
        if let Some(ns) = &cloud.normals {
            let v = ns[i];
            w.extend([v.x.to_bits(), v.y.to_bits(), v.z.to_bits()]);
        }
        if let Some(cs) = &cloud.colors {
            let [r, g, b] = cs[i];
            w.push(((r as u32) << 16) | ((g as u32) << 8) | b as u32);
        }
        if let Some(v) = &cloud.intensity {
            w.push(v[i].to_bits());
        }
    };
    let mut w = Vec::with_capacity(k);
    match encoding {
        PcdEncoding::Ascii => {
            for i in 0..n {
                words(i, &mut w);
                for (j, (&bits, &ty)) in w.iter().zip(&types).enumerate() {
                    if j > 0 {
                        out.push(' ');
                    }
                    // Rust's float Display is the shortest text that reads back bit-exactly.
                    let _ = if ty == "U" {
                        write!(out, "{bits}")
                    } else {
                        write!(out, "{}", f32::from_bits(bits))
                    };
                }
                out.push('\n');
            }
            Ok(out.into_bytes())
        }
        PcdEncoding::Binary => {
            let mut bytes = out.into_bytes();
            bytes.reserve(n * k * 4);
            for i in 0..n {
                words(i, &mut w);
                for &bits in &w {
                    bytes.extend_from_slice(&bits.to_le_bytes());
                }
            }
            Ok(bytes)
        }
        PcdEncoding::BinaryCompressed => {
            let mut cols = vec![0u8; n * k * 4];
            for i in 0..n {
                words(i, &mut w);
                for (j, &bits) in w.iter().enumerate() {
                    let at = (j * n + i) * 4;
                    cols[at..at + 4].copy_from_slice(&bits.to_le_bytes());
                }
            }
            let packed = lzf_compress(&cols);
            let (Ok(csize), Ok(usize_)) = (u32::try_from(packed.len()), u32::try_from(cols.len()))
            else {
                return Err(err("binary_compressed data exceeds 4 GiB"));
            };
            let mut bytes = out.into_bytes();
            bytes.extend_from_slice(&csize.to_le_bytes());
            bytes.extend_from_slice(&usize_.to_le_bytes());
            bytes.extend_from_slice(&packed);
            Ok(bytes)
        }
    }
}

/// Writes a cloud as a PCD file (see [`to_pcd_bytes`]).
pub fn write_pcd(path: impl AsRef<Path>, cloud: &PointCloud, encoding: PcdEncoding) -> Result<()> {
    let path = path.as_ref();
    let bytes = in_file(path, to_pcd_bytes(cloud, encoding))?;
    write_file(path, &bytes)
}

// ---------------------------------------------------------------------------------------------
// LZF (Marc Lehmann's liblzf format, as used by PCL's binary_compressed).
//
// The stream is a sequence of items, each starting with a control byte `c`:
// - `c < 32`: a literal run; the next `c + 1` bytes are copied to the output.
// - otherwise a back-reference: length `L = c >> 5` (if `L == 7`, the next byte is added), and
//   offset `((c & 31) << 8 | next byte) + 1` back from the current output end; `L + 2` bytes are
//   copied from there (the source may overlap the bytes being written).

/// Longest back-reference: 7 + 255 + 2 bytes.
const LZF_MAX_MATCH: usize = 264;
/// Farthest back-reference.
const LZF_MAX_OFFSET: usize = 1 << 13;
/// Longest literal run.
const LZF_MAX_LITERAL: usize = 32;

/// Decompresses LZF data that must expand to exactly `expected_len` bytes.
///
/// `expected_len` is checked against the best possible compression ratio (a 3-byte item
/// yields at most 264 bytes) before anything is allocated.
pub fn lzf_decompress(input: &[u8], expected_len: usize) -> Result<Vec<u8>, FormatError> {
    let e = |m: String| FormatError::new("LZF", m);
    let bound = input.len().saturating_mul(LZF_MAX_MATCH / 3 + 1);
    if expected_len > bound {
        return Err(e(format!(
            "{} compressed bytes cannot expand to {expected_len} bytes",
            input.len()
        )));
    }
    let mut out: Vec<u8> = Vec::with_capacity(expected_len);
    let mut ip = 0;
    while ip < input.len() {
        let ctrl = input[ip] as usize;
        ip += 1;
        if ctrl < 32 {
            let len = ctrl + 1;
            if ip + len > input.len() {
                return Err(e(format!(
                    "literal run of {len} bytes past the end at byte {ip}"
                )));
            }
            if out.len() + len > expected_len {
                return Err(e(format!("output exceeds {expected_len} bytes")));
            }
            out.extend_from_slice(&input[ip..ip + len]);
            ip += len;
        } else {
            let mut len = ctrl >> 5;
            if len == 7 {
                let Some(&extra) = input.get(ip) else {
                    return Err(e("back-reference length past the end".into()));
                };
                len += extra as usize;
                ip += 1;
            }
            len += 2;
            let Some(&low) = input.get(ip) else {
                return Err(e("back-reference offset past the end".into()));
            };
            ip += 1;
            let offset = ((ctrl & 0x1f) << 8 | low as usize) + 1;
            if offset > out.len() {
                return Err(e(format!(
                    "back-reference {offset} bytes back, only {} written",
                    out.len()
                )));
            }
            if out.len() + len > expected_len {
                return Err(e(format!("output exceeds {expected_len} bytes")));
            }
            let start = out.len() - offset;
            if offset >= len {
                out.extend_from_within(start..start + len);
            } else {
                // Overlapping copy: repeats the last `offset` bytes.
                for k in 0..len {
                    let v = out[start + k];
                    out.push(v);
                }
            }
        }
    }
    if out.len() != expected_len {
        return Err(e(format!(
            "data expands to {} bytes, expected {expected_len}",
            out.len()
        )));
    }
    Ok(out)
}

/// Compresses bytes into the LZF format read by [`lzf_decompress`] and PCL.
///
/// Greedy matching with a hash table of the last position of each 3-byte prefix; the output of
/// incompressible data is at most `len + len / 32 + 1` bytes.
pub fn lzf_compress(input: &[u8]) -> Vec<u8> {
    const HASH_BITS: u32 = 14;
    let n = input.len();
    let mut out = Vec::with_capacity(n / 2 + 16);
    let mut table = vec![usize::MAX; 1 << HASH_BITS];
    let hash = |i: usize| -> usize {
        let v = (input[i] as u32) << 16 | (input[i + 1] as u32) << 8 | input[i + 2] as u32;
        // Multiplicative hashing (Knuth) of the 3-byte prefix.
        (v.wrapping_mul(2_654_435_761) >> (32 - HASH_BITS)) as usize
    };
    let flush_literals = |out: &mut Vec<u8>, lit: &[u8]| {
        for chunk in lit.chunks(LZF_MAX_LITERAL) {
            out.push((chunk.len() - 1) as u8);
            out.extend_from_slice(chunk);
        }
    };
    let mut lit_start = 0;
    let mut ip = 0;
    while ip + 2 < n {
        let h = hash(ip);
        let cand = table[h];
        table[h] = ip;
        if cand != usize::MAX
            && ip - cand <= LZF_MAX_OFFSET
            && input[cand..cand + 3] == input[ip..ip + 3]
        {
            let max = LZF_MAX_MATCH.min(n - ip);
            let mut len = 3;
            while len < max && input[cand + len] == input[ip + len] {
                len += 1;
            }
            flush_literals(&mut out, &input[lit_start..ip]);
            let off = ip - cand - 1;
            let l = len - 2;
            if l < 7 {
                out.push(((l << 5) | (off >> 8)) as u8);
            } else {
                out.push(((7 << 5) | (off >> 8)) as u8);
                out.push((l - 7) as u8);
            }
            out.push((off & 0xff) as u8);
            // Index the positions inside the match so later data can refer to them.
            let end = ip + len;
            let mut j = ip + 1;
            while j < end && j + 2 < n {
                table[hash(j)] = j;
                j += 1;
            }
            ip = end;
            lit_start = ip;
        } else {
            ip += 1;
        }
    }
    flush_literals(&mut out, &input[lit_start..]);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_cloud(n: usize) -> PointCloud {
        let pts: Vec<Point3f> = (0..n)
            .map(|i| Point3f::new(i as f32 * 0.25, -(i as f32) / 3.0, 1.0 + i as f32 * 1e-3))
            .collect();
        let mut c = PointCloud::from_points(pts);
        c.normals = Some(
            (0..n)
                .map(|i| Vector3f::new(0.0, (i % 2) as f32, 1.0))
                .collect(),
        );
        c.colors = Some((0..n).map(|i| [i as u8, 255 - i as u8, 7]).collect());
        c.intensity = Some((0..n).map(|i| i as f32 * 0.5).collect());
        c
    }

    #[test]
    fn round_trips_every_encoding() {
        let c = sample_cloud(50);
        for enc in [
            PcdEncoding::Ascii,
            PcdEncoding::Binary,
            PcdEncoding::BinaryCompressed,
        ] {
            let bytes = to_pcd_bytes(&c, enc).unwrap();
            let back = parse_pcd(&bytes).unwrap();
            assert_eq!(back, c, "{enc:?}");
        }
    }

    /// The sensor origin travels through `VIEWPOINT`; the default header means unknown, and a
    /// rotation alone states a pose (its translation, the origin, is the sensor).
    #[test]
    fn viewpoint_is_the_sensor_origin_and_the_default_is_unknown() {
        let mut c = sample_cloud(5);
        assert_eq!(
            parse_pcd(&to_pcd_bytes(&c, PcdEncoding::Ascii).unwrap())
                .unwrap()
                .sensor_origin,
            None
        );
        c.sensor_origin = Some(nalgebra::Point3::new(0.9637014, 0.02123857, -0.5));
        for enc in [PcdEncoding::Ascii, PcdEncoding::Binary] {
            let back = parse_pcd(&to_pcd_bytes(&c, enc).unwrap()).unwrap();
            let o = back.sensor_origin.unwrap();
            assert!(
                (o - c.sensor_origin.unwrap()).norm() < 1e-12,
                "{enc:?}: {o}"
            );
        }
        let text = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 1\nHEIGHT 1\n\
                    VIEWPOINT 0 0 0 0 1 0 0\nPOINTS 1\nDATA ascii\n1 2 3\n";
        let back = parse_pcd(text.as_bytes()).unwrap();
        assert_eq!(back.sensor_origin, Some(nalgebra::Point3::origin()));
    }

    #[test]
    fn organized_nan_cloud_stays_organized() {
        let mut c = PointCloud::from_points(vec![
            Point3f::new(1.0, 2.0, 3.0),
            Point3f::new(f32::NAN, f32::NAN, f32::NAN),
            Point3f::new(4.0, 5.0, 6.0),
            Point3f::new(7.0, 8.0, 9.0),
            Point3f::new(f32::NAN, 0.0, 1.0),
            Point3f::new(0.0, 0.0, 0.0),
        ]);
        reshape_organized(&mut c, 3, 2).unwrap();
        for enc in [
            PcdEncoding::Ascii,
            PcdEncoding::Binary,
            PcdEncoding::BinaryCompressed,
        ] {
            let back = parse_pcd(&to_pcd_bytes(&c, enc).unwrap()).unwrap();
            assert_eq!((back.width, back.height), (3, 2));
            assert!(back.points[1].x.is_nan() && back.points[4].x.is_nan());
            assert_eq!(back.points[3], c.points[3]);
        }
        assert!(reshape_organized(&mut c, 4, 2).is_err());
    }

    #[test]
    fn reads_mixed_layout_with_skipped_fields() {
        // x as double, padding with COUNT 3, rgba U4, a u16 intensity, an i8 label, curvature.
        let header = "# comment\nVERSION .7\nFIELDS x y z _ rgba intensity label curvature\n\
                      SIZE 8 4 4 1 4 2 1 4\nTYPE F F F U U U I F\nCOUNT 1 1 1 3 1 1 1 1\n\
                      WIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 2\nDATA binary\n";
        let mut bytes = header.as_bytes().to_vec();
        for i in 0..2u8 {
            bytes.extend_from_slice(&(0.5f64 + i as f64).to_le_bytes());
            bytes.extend_from_slice(&2.0f32.to_le_bytes());
            bytes.extend_from_slice(&(-3.0f32).to_le_bytes());
            bytes.extend_from_slice(&[9, 9, 9]);
            bytes.extend_from_slice(&0xff10_2030u32.to_le_bytes());
            bytes.extend_from_slice(&(1000u16 + i as u16).to_le_bytes());
            bytes.push(0xfe);
            bytes.extend_from_slice(&0.1f32.to_le_bytes());
        }
        let c = parse_pcd(&bytes).unwrap();
        assert_eq!(
            c.points,
            vec![Point3f::new(0.5, 2.0, -3.0), Point3f::new(1.5, 2.0, -3.0)]
        );
        assert_eq!(c.colors.unwrap(), vec![[0x10, 0x20, 0x30]; 2]);
        assert_eq!(c.intensity.unwrap(), vec![1000.0, 1001.0]);
        assert!(c.normals.is_none());
    }

    #[test]
    fn reads_ascii_rgb_as_integer_or_float_bits_and_old_headers() {
        let packed = 0x00ff_8001u32;
        let as_float = f32::from_bits(packed);
        let text = format!(
            "COLUMNS x y z rgb\nSIZE 4 4 4 4\nPOINTS 2\nDATA ascii\n1 2 3 {packed}\n\r\n4 5 6 {as_float:e}\n"
        );
        let c = parse_pcd(text.as_bytes()).unwrap();
        assert_eq!((c.width, c.height), (2, 1));
        assert_eq!(c.colors.unwrap(), vec![[0xff, 0x80, 0x01]; 2]);
        assert_eq!(c.points[1], Point3f::new(4.0, 5.0, 6.0));
    }

    #[test]
    fn errors_name_line_and_field() {
        let text = "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\n\
                    POINTS 2\nDATA ascii\n1 2 3\n4 oops 6\n";
        let e = parse_pcd(text.as_bytes()).unwrap_err();
        assert_eq!(e.line, Some(10));
        assert_eq!(e.field.as_deref(), Some("y"));
        let e = parse_pcd(b"FIELDS x y\nSIZE 4 4\nPOINTS 1\nDATA ascii\n1 2\n").unwrap_err();
        assert!(e.message.contains("'z'"), "{e}");
        let e =
            parse_pcd(b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F Q\nPOINTS 1\nDATA ascii\n").unwrap_err();
        assert_eq!((e.line, e.field.as_deref()), (Some(3), Some("TYPE")));
    }

    #[test]
    fn huge_point_counts_fail_before_allocating() {
        for enc in ["binary", "ascii", "binary_compressed"] {
            let h = format!(
                "FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 1000000000000\n\
                 HEIGHT 1\nPOINTS 1000000000000\nDATA {enc}\n"
            );
            let mut bytes = h.into_bytes();
            bytes.extend_from_slice(&[0x10, 0, 0, 0, 0xff, 0xff, 0xff, 0xff]);
            assert!(parse_pcd(&bytes).is_err(), "{enc}");
        }
        let h = "FIELDS x y z\nSIZE 8 8 8\nTYPE F F F\nCOUNT 1 1 4611686018427387904\nWIDTH 1\n\
                 POINTS 1\nDATA binary\n";
        assert!(parse_pcd(h.as_bytes()).is_err());
        let h = "FIELDS x y z\nWIDTH 4294967296\nHEIGHT 4294967296\nDATA binary\n";
        assert!(parse_pcd(h.as_bytes()).is_err());
    }

    #[test]
    fn lzf_known_stream_and_round_trip() {
        // "abcabcabcabc": literal "abc", then a 9-byte back-reference 3 bytes back.
        let stream = [2, b'a', b'b', b'c', (7 << 5), 0, 2];
        assert_eq!(lzf_decompress(&stream, 12).unwrap(), b"abcabcabcabc");
        assert!(lzf_decompress(&stream, 11).is_err());
        assert!(lzf_decompress(&[0x20, 5], 10).is_err()); // reference before the start
        let data: Vec<u8> = (0..5000u32)
            .map(|i| ((i * 7) % 13 + i / 100) as u8)
            .collect();
        let packed = lzf_compress(&data);
        assert!(packed.len() < data.len() / 2);
        assert_eq!(lzf_decompress(&packed, data.len()).unwrap(), data);
        assert_eq!(
            lzf_decompress(&lzf_compress(&[]), 0).unwrap(),
            Vec::<u8>::new()
        );
    }
}
