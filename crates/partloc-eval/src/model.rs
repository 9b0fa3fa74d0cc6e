//! Models of the evaluated objects: double-precision geometry, evaluation points, diameter and
//! symmetry transforms.
//!
//! Why a PLY body decoder here: `partloc_io` stores vertices as `f32` (sensor precision), which
//! moves BOP models written in `double` by up to 2e-6 mm and changes which triangle a surface
//! sample falls in; the reference evaluator works in `float64`. The header is parsed by
//! [`partloc_io::ply::parse_ply_header`]; only `x y z` and the faces are decoded here, in `f64`.

use crate::EvalError;
use crate::npsample::sample_surface;
use nalgebra::{Matrix3, Point3, Vector3};
use partloc_io::bop::ModelInfo;
use partloc_io::ply::{PlyEncoding, PlyScalar, parse_ply_header};

/// A rigid symmetry of a model as rotation and translation in **metres** (model frame).
pub type Symmetry = (Matrix3<f64>, Vector3<f64>);

/// Which model points the metrics run over.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum ModelPoints {
    /// The mesh vertices (`bop_eval.py --points vertices`).
    Vertices,
    /// `n` uniform surface samples drawn like `bop_eval.py --points n` (its default: 2000,
    /// seed 0).
    Surface {
        /// Number of samples.
        n: usize,
        /// NumPy `default_rng` seed.
        seed: u64,
    },
}

impl Default for ModelPoints {
    fn default() -> Self {
        ModelPoints::Surface { n: 2000, seed: 0 }
    }
}

/// A model's geometry in double precision, as stored (BOP: millimetres).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MeshF64 {
    /// Vertex positions in file units.
    pub vertices: Vec<Point3<f64>>,
    /// Triangles (polygons fan-triangulated from their first vertex).
    pub triangles: Vec<[u32; 3]>,
}

/// Everything the metrics need about one object.
#[derive(Debug, Clone)]
pub struct EvalModel {
    /// BOP object id.
    pub obj_id: u32,
    /// Diameter from `models_info.json`, metres.
    pub diameter_m: f64,
    /// Evaluation points, model frame, metres.
    pub points_m: Vec<Point3<f64>>,
    /// Symmetry transforms, identity first (see [`symmetry_transforms`]).
    pub symmetries: Vec<Symmetry>,
    /// The mesh in millimetres (for VSD's depth rendering).
    pub mesh_mm: MeshF64,
}

impl EvalModel {
    /// Builds the model from its mesh in millimetres and its `models_info.json` entry.
    pub fn new(
        info: &ModelInfo,
        mesh_mm: &MeshF64,
        points: ModelPoints,
    ) -> Result<Self, EvalError> {
        let pts_mm = match points {
            ModelPoints::Vertices => mesh_mm.vertices.clone(),
            ModelPoints::Surface { n, seed } => {
                if let Some(bad) = mesh_mm
                    .triangles
                    .iter()
                    .flatten()
                    .find(|&&i| i as usize >= mesh_mm.vertices.len())
                {
                    return Err(EvalError::Model {
                        obj_id: info.obj_id,
                        reason: format!(
                            "triangle refers to vertex {bad} of {}",
                            mesh_mm.vertices.len()
                        ),
                    });
                }
                sample_surface(&mesh_mm.vertices, &mesh_mm.triangles, n, seed)
            }
        };
        if pts_mm.is_empty() {
            return Err(EvalError::Model {
                obj_id: info.obj_id,
                reason: "no model points (mesh without vertices or without area)".into(),
            });
        }
        if !(info.diameter_mm.is_finite() && info.diameter_mm > 0.0) {
            return Err(EvalError::Model {
                obj_id: info.obj_id,
                reason: format!("diameter {} mm in models_info.json", info.diameter_mm),
            });
        }
        Ok(EvalModel {
            obj_id: info.obj_id,
            diameter_m: info.diameter_mm * 1e-3,
            points_m: pts_mm.iter().map(|p| p * 1e-3).collect(),
            symmetries: symmetry_transforms(info, 0.01),
            mesh_mm: mesh_mm.clone(),
        })
    }
}

/// Rotation by `angle` about the unit `axis` (Rodrigues: `I + sin a K + (1 - cos a) K^2`).
fn rot_axis(axis: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    let a = axis / axis.norm();
    let k = Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0);
    Matrix3::identity() + k * angle.sin() + (k * k) * (1.0 - angle.cos())
}

/// The symmetry transforms the metrics minimise over, as `bop_eval.py` (and the BOP toolkit)
/// builds them: the identity and every discrete symmetry; when there are continuous ones, each
/// is discretised into `n = ceil(pi / max_step)` rotations by `i * 2 pi / n` (i = 0 included)
/// about its axis through its offset, and the result is every continuous rotation composed
/// with every discrete transform (`S = C * D`).
pub fn symmetry_transforms(info: &ModelInfo, max_step: f64) -> Vec<Symmetry> {
    let mut disc: Vec<Symmetry> = vec![(Matrix3::identity(), Vector3::zeros())];
    for s in &info.symmetries_discrete {
        disc.push((
            s.rotation.to_rotation_matrix().into_inner(),
            s.translation.vector,
        ));
    }
    let mut cont: Vec<Symmetry> = Vec::new();
    for c in &info.symmetries_continuous {
        let off = c.offset_mm * 1e-3;
        let n = (std::f64::consts::PI / max_step).ceil() as usize;
        for i in 0..n {
            let r = rot_axis(&c.axis, i as f64 * 2.0 * std::f64::consts::PI / n as f64);
            cont.push((r, -(r * off) + off));
        }
    }
    if cont.is_empty() {
        return disc;
    }
    let mut out = Vec::with_capacity(disc.len() * cont.len());
    for (rd, td) in &disc {
        for (rc, tc) in &cont {
            out.push((rc * rd, rc * td + tc));
        }
    }
    out
}

fn ply_err(msg: impl Into<String>) -> partloc_io::FormatError {
    partloc_io::FormatError::new("PLY", msg)
}

fn decode(s: PlyScalar, b: &[u8], be: bool) -> f64 {
    fn arr<const N: usize>(b: &[u8], be: bool) -> [u8; N] {
        let mut a = [0u8; N];
        a.copy_from_slice(&b[..N]);
        if be {
            a.reverse();
        }
        a
    }
    match s {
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

/// Reads values one at a time from a PLY body (binary or ASCII).
enum Body<'a> {
    Binary {
        data: &'a [u8],
        pos: usize,
        be: bool,
    },
    Ascii {
        tokens: std::str::SplitAsciiWhitespace<'a>,
    },
}

impl Body<'_> {
    fn next(&mut self, s: PlyScalar, what: &str) -> Result<f64, partloc_io::FormatError> {
        match self {
            Body::Binary { data, pos, be } => {
                let n = s.size();
                let b = data
                    .get(*pos..*pos + n)
                    .ok_or_else(|| ply_err("file ends inside the body").in_field(what))?;
                *pos += n;
                Ok(decode(s, b, *be))
            }
            Body::Ascii { tokens } => {
                let t = tokens
                    .next()
                    .ok_or_else(|| ply_err("file ends inside the body").in_field(what))?;
                t.parse::<f64>()
                    .map_err(|_| ply_err(format!("'{t}' is not a number")).in_field(what))
            }
        }
    }
}

/// Decodes the vertex positions (`f64`) and faces of a PLY file's bytes; other elements and
/// properties are skipped.
pub fn parse_ply_f64(bytes: &[u8]) -> Result<MeshF64, partloc_io::FormatError> {
    let h = parse_ply_header(bytes)?;
    let data = bytes.get(h.body_offset..).unwrap_or(&[]);
    let mut body = match h.encoding {
        PlyEncoding::Ascii => Body::Ascii {
            tokens: std::str::from_utf8(data)
                .map_err(|_| ply_err("ASCII body is not UTF-8"))?
                .split_ascii_whitespace(),
        },
        enc => Body::Binary {
            data,
            pos: 0,
            be: enc == PlyEncoding::BinaryBigEndian,
        },
    };
    let mut mesh = MeshF64::default();
    for el in &h.elements {
        let is_vertex = el.name == "vertex";
        let is_face = el.name == "face";
        let coord = |name: &str| match name {
            "x" => Some(0),
            "y" => Some(1),
            "z" => Some(2),
            _ => None,
        };
        if is_vertex {
            for c in ["x", "y", "z"] {
                if !el.properties.iter().any(|p| p.name == c) {
                    return Err(ply_err(format!("vertex has no '{c}' property")).in_field("vertex"));
                }
            }
        }
        for _ in 0..el.count {
            let mut xyz = [0.0f64; 3];
            for p in &el.properties {
                match p.list_count {
                    None => {
                        let v = body.next(p.scalar, &p.name)?;
                        if is_vertex && let Some(k) = coord(&p.name) {
                            xyz[k] = v;
                        }
                    }
                    Some(cs) => {
                        let n = body.next(cs, &p.name)?;
                        if !(n >= 0.0 && n.fract() == 0.0) {
                            return Err(ply_err(format!("list count {n}")).in_field(p.name.clone()));
                        }
                        let n = n as usize;
                        let mut idx = Vec::with_capacity(n);
                        for _ in 0..n {
                            let v = body.next(p.scalar, &p.name)?;
                            if !(v >= 0.0 && v.fract() == 0.0 && v <= u32::MAX as f64) {
                                return Err(
                                    ply_err(format!("vertex index {v}")).in_field(p.name.clone())
                                );
                            }
                            idx.push(v as u32);
                        }
                        let face_list = p.name == "vertex_indices" || p.name == "vertex_index";
                        if is_face && face_list {
                            for k in 1..n.saturating_sub(1) {
                                mesh.triangles.push([idx[0], idx[k], idx[k + 1]]);
                            }
                        }
                    }
                }
            }
            if is_vertex {
                mesh.vertices.push(Point3::new(xyz[0], xyz[1], xyz[2]));
            }
        }
    }
    let nv = mesh.vertices.len();
    if let Some(t) = mesh
        .triangles
        .iter()
        .find(|t| t.iter().any(|&i| i as usize >= nv))
    {
        return Err(
            ply_err(format!("face {t:?} refers past the {nv} vertices")).in_field("vertex_indices")
        );
    }
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;
    use partloc_io::bop::ContinuousSymmetry;

    fn info() -> ModelInfo {
        ModelInfo {
            obj_id: 3,
            diameter_mm: 10.0,
            min_mm: [0.0; 3],
            size_mm: [1.0; 3],
            symmetries_discrete: vec![],
            symmetries_continuous: vec![],
        }
    }

    #[test]
    fn ascii_and_binary_ply_decode_the_same_doubles() {
        let ascii = b"ply\nformat ascii 1.0\nelement vertex 4\nproperty double x\nproperty double y\nproperty double z\nproperty uchar red\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0.1 0.2 0.30000000000000004 5\n1 0 0 5\n1 1 0 5\n0 1 0 5\n4 0 1 2 3\n";
        let m = parse_ply_f64(ascii).unwrap();
        assert_eq!(m.vertices[0].z, 0.30000000000000004);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
        let mut bin = b"ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty double x\nproperty double y\nproperty double z\nproperty uchar red\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n".to_vec();
        for v in &m.vertices {
            for k in 0..3 {
                bin.extend_from_slice(&v[k].to_le_bytes());
            }
            bin.push(5);
        }
        bin.push(4);
        for i in [0i32, 1, 2, 3] {
            bin.extend_from_slice(&i.to_le_bytes());
        }
        assert_eq!(parse_ply_f64(&bin).unwrap(), m);
        bin.truncate(bin.len() - 2);
        let e = parse_ply_f64(&bin).unwrap_err().to_string();
        assert!(e.contains("ends"), "{e}");
    }

    #[test]
    fn continuous_symmetry_is_sampled_with_identity_first() {
        let mut i = info();
        i.symmetries_continuous.push(ContinuousSymmetry {
            axis: Vector3::z(),
            offset_mm: Vector3::new(1.0, 0.0, 0.0),
        });
        let s = symmetry_transforms(&i, 0.01);
        assert_eq!(s.len(), 315);
        assert!((s[0].0 - Matrix3::identity()).norm() < 1e-15 && s[0].1.norm() < 1e-15);
        // Every transform keeps the axis through the offset fixed.
        let on_axis = Vector3::new(1e-3, 0.0, 0.5);
        for (r, t) in &s {
            assert!((r * on_axis + t - on_axis).norm() < 1e-15);
        }
        assert_eq!(symmetry_transforms(&info(), 0.01).len(), 1);
    }
}
