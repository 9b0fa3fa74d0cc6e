//! Prepared models saved as bytes: [`Model::to_bytes`] and [`Model::from_bytes`], so that a
//! robot cell loads the sampled points, normals, features, point pair table and symmetry data
//! computed offline instead of preparing them at every start.
//!
//! ## Format (version 1), all little-endian, no padding
//! 1. Magic `PARTLOCM` (8 bytes).
//! 2. Format version, `u32` ([`MODEL_FILE_VERSION`]; a newer version is refused).
//! 3. Header length `H`, `u32`, then `H` bytes of UTF-8 JSON: format name, partloc version,
//!    model name, kind, unit (always `"metres"`), voxel, diameter, the configuration keys the
//!    prepared data depends on, the symmetry axis, the point pair table's configuration and
//!    every array's length. Real numbers in the header are strings in Rust's shortest
//!    round-trip notation, so that they load back bit for bit whatever JSON parser reads them.
//! 4. The arrays, in this order, each exactly as long as the header says:
//!    `dense_points`, `dense_normals` (`3 x f32` each), `points`, `normals` (`3 x f32`),
//!    `features` (`33 x f32`), `ambiguities` (`7 x f64`: translation x y z, then the unit
//!    quaternion i j k w), point pair table `points`, `normals` (`3 x f32`), `offsets` (`u32`),
//!    `entries` (`u32` reference index, `f32` angle). Nothing may follow.
//!
//! A file prepared with other values of the keys listed by `prepared_config_keys` (seed,
//! voxel size, normal and FPFH radii, global method, point pair keys) is refused with the name
//! of the first differing key: the data would differ from what [`Model::from_mesh`] gives under
//! the current configuration, and the point pair table carries the voting settings it was built
//! with. Re-prepare the model with the current configuration.
//!
//! Every malformed input is an error, never a panic: every array's byte length is checked
//! against the bytes left before anything is allocated, and loaded values are checked (finite,
//! unit quaternions, a consistent point pair table via `PpfModel::from_parts`).

use crate::symmetry::SymmetryAxis;
use crate::{AutoLength, GlobalMethod, LocateConfig, LocateError, Model, ModelKind};
use partloc_core::{Isometry3, Point3f, Vector3f};
#[cfg(feature = "ppf")]
use partloc_registration::{PpfConfig, PpfModel, PpfParts};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The first bytes of a prepared model file.
pub const MODEL_FILE_MAGIC: &[u8; 8] = b"PARTLOCM";
/// The format version written, and the newest one read.
pub const MODEL_FILE_VERSION: u32 = 1;

/// A real number written as a string in Rust's shortest round-trip notation.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Exact(f64);

impl Serialize for Exact {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.0.to_string())
    }
}

impl<'de> Deserialize<'de> for Exact {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        text.parse::<f64>()
            .map(Exact)
            .map_err(|_| serde::de::Error::custom(format!("'{text}' is not a number")))
    }
}

/// The same for `f32` values.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Exact32(f32);

impl Serialize for Exact32 {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.0.to_string())
    }
}

impl<'de> Deserialize<'de> for Exact32 {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        text.parse::<f32>()
            .map(Exact32)
            .map_err(|_| serde::de::Error::custom(format!("'{text}' is not a number")))
    }
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Header {
    format: String,
    partloc_version: String,
    name: String,
    kind: ModelKind,
    unit: String,
    voxel: Exact,
    diameter: Exact,
    config: BTreeMap<String, String>,
    symmetry_axis: Option<AxisHeader>,
    ppf: Option<PpfHeader>,
    counts: Counts,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct AxisHeader {
    point: [Exact; 3],
    direction: [Exact; 3],
    mean_deviation: Exact,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PpfHeader {
    distance_step: Exact,
    angle_bins: usize,
    rotation_bins: usize,
    spread_votes: bool,
    coplanar_tolerance: Option<Exact>,
    max_bucket_factor: Option<Exact>,
    reference_stride: usize,
    peaks_per_reference: usize,
    cluster_rotation: Exact,
    cluster_translation: Exact,
    max_hypotheses: usize,
    max_distance: Exact32,
    distance_bins: usize,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Counts {
    dense_points: usize,
    points: usize,
    features: usize,
    ambiguities: usize,
    ppf_points: usize,
    ppf_offsets: usize,
    ppf_entries: usize,
}

const FORMAT_NAME: &str = "partloc prepared model";

/// The configuration keys the prepared data depends on, with their values as text.
fn prepared_config_keys(config: &LocateConfig) -> Vec<(&'static str, String)> {
    let voxel = match config.features.voxel_size {
        AutoLength::Auto => "auto".to_string(),
        AutoLength::Metres(v) => v.to_string(),
    };
    let method = match config.global.method {
        GlobalMethod::Ppf => "ppf",
        GlobalMethod::Fpfh => "fpfh",
    };
    vec![
        ("seed", config.seed.to_string()),
        ("features.voxel_size", voxel),
        (
            "features.normal_radius_factor",
            config.features.normal_radius_factor.to_string(),
        ),
        (
            "features.fpfh_radius_factor",
            config.features.fpfh_radius_factor.to_string(),
        ),
        ("global.method", method.to_string()),
        (
            "global.ppf_step_factor",
            config.global.ppf_step_factor.to_string(),
        ),
        (
            "global.ppf_reference_stride",
            config.global.ppf_reference_stride.to_string(),
        ),
        (
            "global.ppf_hypotheses",
            config.global.ppf_hypotheses.to_string(),
        ),
        (
            "global.ppf_max_bucket_factor",
            config.global.ppf_max_bucket_factor.to_string(),
        ),
    ]
}

fn put_f32s(out: &mut Vec<u8>, v: &[f32]) {
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

/// The point pair table's header, array lengths (points, offsets, entries) and bytes.
#[cfg(feature = "ppf")]
fn ppf_section(model: &Model) -> (Option<PpfHeader>, [usize; 3], Vec<u8>) {
    let parts = model.ppf.as_ref().map(PpfModel::to_parts);
    let header = parts.as_ref().map(|p| PpfHeader {
        distance_step: Exact(p.config.distance_step),
        angle_bins: p.config.angle_bins,
        rotation_bins: p.config.rotation_bins,
        spread_votes: p.config.spread_votes,
        coplanar_tolerance: p.config.coplanar_tolerance.map(Exact),
        max_bucket_factor: p.config.max_bucket_factor.map(Exact),
        reference_stride: p.config.reference_stride,
        peaks_per_reference: p.config.peaks_per_reference,
        cluster_rotation: Exact(p.config.cluster_rotation),
        cluster_translation: Exact(p.config.cluster_translation),
        max_hypotheses: p.config.max_hypotheses,
        max_distance: Exact32(p.max_distance),
        distance_bins: p.distance_bins,
    });
    let counts = parts.as_ref().map_or([0; 3], |p| {
        [p.points.len(), p.offsets.len(), p.entries.len()]
    });
    let mut out = Vec::new();
    if let Some(p) = &parts {
        for q in &p.points {
            put_f32s(&mut out, q.coords.as_slice());
        }
        for n in &p.normals {
            put_f32s(&mut out, n.as_slice());
        }
        for o in &p.offsets {
            out.extend_from_slice(&o.to_le_bytes());
        }
        for (i, a) in &p.entries {
            out.extend_from_slice(&i.to_le_bytes());
            out.extend_from_slice(&a.to_le_bytes());
        }
    }
    (header, counts, out)
}

/// Without the `ppf` feature a model holds no point pair table.
#[cfg(not(feature = "ppf"))]
fn ppf_section(_model: &Model) -> (Option<PpfHeader>, [usize; 3], Vec<u8>) {
    (None, [0; 3], Vec::new())
}

/// The point pair table of a file, checked against the settings this partloc derives from
/// `config`.
#[cfg(feature = "ppf")]
fn read_ppf_section(
    h: &Header,
    r: &mut Reader<'_>,
    diameter: f64,
    config: &LocateConfig,
) -> Result<Option<PpfModel>, LocateError> {
    let c = &h.counts;
    let ppf = match &h.ppf {
        None => None,
        Some(p) => {
            let ppf_points = r.vec3s(c.ppf_points, "ppf points")?;
            let ppf_normals = r.vec3s(c.ppf_points, "ppf normals")?;
            let offsets = r.records(c.ppf_offsets, 4, "ppf offsets", |b| {
                u32::from_le_bytes([b[0], b[1], b[2], b[3]])
            })?;
            let entries = r.records(c.ppf_entries, 8, "ppf entries", |b| {
                (u32::from_le_bytes([b[0], b[1], b[2], b[3]]), f32_at(b, 4))
            })?;
            let parts = PpfParts {
                config: PpfConfig {
                    distance_step: p.distance_step.0,
                    angle_bins: p.angle_bins,
                    rotation_bins: p.rotation_bins,
                    spread_votes: p.spread_votes,
                    coplanar_tolerance: p.coplanar_tolerance.map(|x| x.0),
                    max_bucket_factor: p.max_bucket_factor.map(|x| x.0),
                    reference_stride: p.reference_stride,
                    peaks_per_reference: p.peaks_per_reference,
                    cluster_rotation: p.cluster_rotation.0,
                    cluster_translation: p.cluster_translation.0,
                    max_hypotheses: p.max_hypotheses,
                },
                points: points_of(ppf_points),
                normals: vectors_of(ppf_normals),
                max_distance: p.max_distance.0,
                distance_bins: p.distance_bins,
                offsets,
                entries,
            };
            // The voting settings travel with the table; they must be the ones this
            // partloc derives from the configuration (as `from_mesh` would use them).
            if parts.config != crate::model::ppf_config(diameter, config) {
                return Err(bad(format!(
                    "point pair settings {:?} differ from this partloc's for the \
                     configuration (prepared by partloc {}): prepare the model again",
                    parts.config, h.partloc_version
                )));
            }
            Some(PpfModel::from_parts(parts).map_err(|e| bad(format!("point pair table: {e}")))?)
        }
    };
    Ok(ppf)
}

/// A build without the `ppf` feature cannot use a file's point pair table: refused, saying why.
#[cfg(not(feature = "ppf"))]
fn refuse_ppf_section(h: &Header) -> Result<(), LocateError> {
    match h.ppf {
        Some(_) => Err(bad(
            "the file holds a point pair table, and this partloc was built without the `ppf` \
             feature: prepare the model again with global.method = \"fpfh\"",
        )),
        None => Ok(()),
    }
}

fn bad(reason: impl Into<String>) -> LocateError {
    LocateError::BadModelFile(reason.into())
}

/// Reads the byte string front to back; every read is bounds-checked.
struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], LocateError> {
        let left = self.bytes.len() - self.pos;
        if n > left {
            return Err(bad(format!(
                "truncated: {what} needs {n} bytes at byte {}, {left} left",
                self.pos
            )));
        }
        let s = &self.bytes[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn u32(&mut self, what: &str) -> Result<u32, LocateError> {
        let b = self.take(4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    /// `count` records of `size` bytes, decoded by `decode`; the byte length is checked
    /// against what is left before anything is allocated.
    fn records<T>(
        &mut self,
        count: usize,
        size: usize,
        what: &str,
        decode: impl Fn(&[u8]) -> T,
    ) -> Result<Vec<T>, LocateError> {
        let n = count
            .checked_mul(size)
            .ok_or_else(|| bad(format!("{what}: count {count} is impossibly large")))?;
        let bytes = self.take(n, what)?;
        Ok(bytes.chunks_exact(size).map(decode).collect())
    }

    fn vec3s(&mut self, count: usize, what: &str) -> Result<Vec<[f32; 3]>, LocateError> {
        self.records(count, 12, what, |b| {
            [f32_at(b, 0), f32_at(b, 4), f32_at(b, 8)]
        })
    }
}

fn f32_at(b: &[u8], at: usize) -> f32 {
    f32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn f64_at(b: &[u8], at: usize) -> f64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[at..at + 8]);
    f64::from_le_bytes(a)
}

fn finite3(v: &[[f32; 3]], what: &str) -> Result<(), LocateError> {
    match v.iter().position(|p| p.iter().any(|x| !x.is_finite())) {
        Some(i) => Err(bad(format!("{what} {i} is not finite"))),
        None => Ok(()),
    }
}

fn points_of(v: Vec<[f32; 3]>) -> Vec<Point3f> {
    v.into_iter().map(Point3f::from).collect()
}

fn vectors_of(v: Vec<[f32; 3]>) -> Vec<Vector3f> {
    v.into_iter().map(Vector3f::from).collect()
}

fn positive(value: f64, what: &str) -> Result<f64, LocateError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(bad(format!(
            "{what} = {value}: must be a finite number > 0"
        )))
    }
}

/// A unit vector or quaternion, as stored: its norm must be 1 to single precision.
fn is_unit(components: &[f64]) -> bool {
    let n2: f64 = components.iter().map(|c| c * c).sum();
    n2.is_finite() && (n2 - 1.0).abs() < 1e-6
}

impl Model {
    /// The prepared model as bytes (format in the [module doc](crate::model_file)), recording
    /// the keys of `config` it was prepared with (pass the configuration given to
    /// [`Model::from_mesh`] / [`Model::from_cloud`]).
    pub fn to_bytes(&self, config: &LocateConfig) -> Vec<u8> {
        let (ppf_header, ppf_counts, ppf_bytes) = ppf_section(self);
        let header = Header {
            format: FORMAT_NAME.into(),
            partloc_version: env!("CARGO_PKG_VERSION").into(),
            name: self.name.clone(),
            kind: self.kind,
            unit: "metres".into(),
            voxel: Exact(self.voxel),
            diameter: Exact(self.diameter),
            config: prepared_config_keys(config)
                .into_iter()
                .map(|(k, v)| (k.to_string(), v))
                .collect(),
            symmetry_axis: self.symmetry_axis.map(|a| AxisHeader {
                point: [Exact(a.point.x), Exact(a.point.y), Exact(a.point.z)],
                direction: [
                    Exact(a.direction.x),
                    Exact(a.direction.y),
                    Exact(a.direction.z),
                ],
                mean_deviation: Exact(a.mean_deviation),
            }),
            ppf: ppf_header,
            counts: Counts {
                dense_points: self.dense_points.len(),
                points: self.points.len(),
                features: self.features.len(),
                ambiguities: self.ambiguities.len(),
                ppf_points: ppf_counts[0],
                ppf_offsets: ppf_counts[1],
                ppf_entries: ppf_counts[2],
            },
        };
        // Serializing plain structs of strings, numbers and maps cannot fail.
        let json = serde_json::to_vec(&header).unwrap_or_default();
        let mut out = Vec::new();
        out.extend_from_slice(MODEL_FILE_MAGIC);
        out.extend_from_slice(&MODEL_FILE_VERSION.to_le_bytes());
        out.extend_from_slice(&(json.len() as u32).to_le_bytes());
        out.extend_from_slice(&json);
        for p in &self.dense_points {
            put_f32s(&mut out, p.coords.as_slice());
        }
        for n in &self.dense_normals {
            put_f32s(&mut out, n.as_slice());
        }
        for p in &self.points {
            put_f32s(&mut out, p.coords.as_slice());
        }
        for n in &self.normals {
            put_f32s(&mut out, n.as_slice());
        }
        for f in &self.features {
            put_f32s(&mut out, f);
        }
        for a in &self.ambiguities {
            let t = a.translation.vector;
            let q = a.rotation.coords; // i j k w
            for x in [t.x, t.y, t.z, q.x, q.y, q.z, q.w] {
                out.extend_from_slice(&x.to_le_bytes());
            }
        }
        out.extend_from_slice(&ppf_bytes);
        out
    }

    /// A prepared model from bytes written by [`Model::to_bytes`].
    ///
    /// Errors ([`LocateError::BadModelFile`]) on a wrong magic, a newer format version, a
    /// truncated or overlong input, lengths that disagree, non-finite values and an
    /// inconsistent point pair table; [`LocateError::PreparedWithOtherConfig`] when `config`
    /// differs from the preparation's in a key the data depends on.
    pub fn from_bytes(bytes: &[u8], config: &LocateConfig) -> Result<Model, LocateError> {
        let mut r = Reader { bytes, pos: 0 };
        if r.take(8, "magic")? != MODEL_FILE_MAGIC {
            return Err(bad("not a prepared partloc model (no PARTLOCM magic)"));
        }
        let version = r.u32("format version")?;
        if version == 0 || version > MODEL_FILE_VERSION {
            return Err(bad(format!(
                "format version {version} (this partloc reads 1 to {MODEL_FILE_VERSION}): \
                 prepare the model again with this partloc"
            )));
        }
        let header_len = r.u32("header length")? as usize;
        let header_bytes = r.take(header_len, "header")?;
        let h: Header =
            serde_json::from_slice(header_bytes).map_err(|e| bad(format!("header: {e}")))?;
        if h.format != FORMAT_NAME {
            return Err(bad(format!("header: format '{}'", h.format)));
        }
        if h.unit != "metres" {
            return Err(bad(format!("header: unit '{}' (expected metres)", h.unit)));
        }
        for (key, current) in prepared_config_keys(config) {
            let in_file = h.config.get(key);
            if in_file != Some(&current) {
                return Err(LocateError::PreparedWithOtherConfig {
                    name: h.name.clone(),
                    key,
                    prepared: in_file.cloned().unwrap_or_else(|| "(missing)".into()),
                    current,
                });
            }
        }
        let voxel = positive(h.voxel.0, "voxel")?;
        let diameter = positive(h.diameter.0, "diameter")?;
        if voxel.to_bits() != config.features.voxel_for_diameter(diameter).to_bits() {
            return Err(bad(format!(
                "voxel {voxel} is not the one features.voxel_size gives for diameter {diameter}"
            )));
        }
        let c = &h.counts;
        if c.dense_points == 0 || c.points == 0 {
            return Err(bad("no points"));
        }
        if c.features != 0 && c.features != c.points {
            return Err(bad(format!(
                "{} features for {} points",
                c.features, c.points
            )));
        }
        if h.ppf.is_none() && (c.ppf_points, c.ppf_offsets, c.ppf_entries) != (0, 0, 0) {
            return Err(bad("point pair arrays without a point pair table"));
        }
        let dense_points = r.vec3s(c.dense_points, "dense_points")?;
        let dense_normals = r.vec3s(c.dense_points, "dense_normals")?;
        let points = r.vec3s(c.points, "points")?;
        let normals = r.vec3s(c.points, "normals")?;
        finite3(&dense_points, "dense point")?;
        finite3(&dense_normals, "dense normal")?;
        finite3(&points, "point")?;
        finite3(&normals, "normal")?;
        let features = r.records(c.features, 33 * 4, "features", |b| {
            let mut f = [0f32; 33];
            for (k, v) in f.iter_mut().enumerate() {
                *v = f32_at(b, 4 * k);
            }
            f
        })?;
        if let Some(i) = features
            .iter()
            .position(|f| f.iter().any(|x| !x.is_finite()))
        {
            return Err(bad(format!("feature {i} is not finite")));
        }
        let raw_ambiguities = r.records(c.ambiguities, 7 * 8, "ambiguities", |b| {
            let mut v = [0f64; 7];
            for (k, x) in v.iter_mut().enumerate() {
                *x = f64_at(b, 8 * k);
            }
            v
        })?;
        let mut ambiguities = Vec::with_capacity(raw_ambiguities.len());
        for (i, v) in raw_ambiguities.iter().enumerate() {
            if v[..3].iter().any(|x| !x.is_finite()) || !is_unit(&v[3..]) {
                return Err(bad(format!(
                    "ambiguity {i}: translation not finite or rotation not a unit quaternion"
                )));
            }
            let q = nalgebra::Quaternion::new(v[6], v[3], v[4], v[5]);
            ambiguities.push(Isometry3::from_parts(
                nalgebra::Translation3::new(v[0], v[1], v[2]),
                // Not renormalized: the stored quaternion is loaded bit for bit.
                nalgebra::UnitQuaternion::new_unchecked(q),
            ));
        }
        let symmetry_axis = match &h.symmetry_axis {
            None => None,
            Some(a) => {
                let p = a.point.map(|x| x.0);
                let d = a.direction.map(|x| x.0);
                if p.iter().any(|x| !x.is_finite())
                    || !is_unit(&d)
                    || !(a.mean_deviation.0.is_finite() && a.mean_deviation.0 >= 0.0)
                {
                    return Err(bad(
                        "symmetry axis: point not finite, direction not unit or deviation < 0",
                    ));
                }
                Some(SymmetryAxis {
                    point: nalgebra::Point3::from(p),
                    direction: nalgebra::Unit::new_unchecked(nalgebra::Vector3::from(d)),
                    mean_deviation: a.mean_deviation.0,
                })
            }
        };
        #[cfg(feature = "ppf")]
        let ppf = read_ppf_section(&h, &mut r, diameter, config)?;
        #[cfg(not(feature = "ppf"))]
        refuse_ppf_section(&h)?;
        if r.pos != bytes.len() {
            return Err(bad(format!(
                "{} bytes after the last array (at byte {})",
                bytes.len() - r.pos,
                r.pos
            )));
        }
        #[cfg(feature = "ppf")]
        let has_ppf = ppf.is_some();
        #[cfg(not(feature = "ppf"))]
        let has_ppf = false;
        match config.global.method {
            GlobalMethod::Ppf if !has_ppf => {
                return Err(bad("global method ppf but no point pair table"));
            }
            GlobalMethod::Fpfh if features.is_empty() => {
                return Err(bad("global method fpfh but no features"));
            }
            _ => {}
        }
        Ok(Model {
            name: h.name,
            kind: h.kind,
            voxel,
            diameter,
            dense_points: points_of(dense_points),
            dense_normals: vectors_of(dense_normals),
            points: points_of(points),
            normals: vectors_of(normals),
            features,
            #[cfg(feature = "ppf")]
            ppf,
            symmetry_axis,
            ambiguities,
            indexes: Default::default(),
        })
    }
}

// The tests' model carries a point pair table.
#[cfg(all(test, feature = "ppf"))]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;
    use crate::{Scene, locate};

    fn assert_same(a: &Model, b: &Model) {
        assert_eq!(a.name, b.name);
        assert_eq!(a.kind, b.kind);
        assert_eq!(a.voxel.to_bits(), b.voxel.to_bits());
        assert_eq!(a.diameter.to_bits(), b.diameter.to_bits());
        assert_eq!(a.dense_points, b.dense_points);
        assert_eq!(a.dense_normals, b.dense_normals);
        assert_eq!(a.points, b.points);
        assert_eq!(a.normals, b.normals);
        assert_eq!(a.features, b.features);
        assert_eq!(
            a.ppf.as_ref().map(PpfModel::to_parts),
            b.ppf.as_ref().map(PpfModel::to_parts)
        );
        assert_eq!(a.symmetry_axis, b.symmetry_axis);
        assert_eq!(a.ambiguities, b.ambiguities);
    }

    /// A hand-made model that uses every array (features, ambiguities, a symmetry axis and a
    /// point pair table) and is small enough to truncate at every byte.
    fn tiny_model() -> Model {
        let points: Vec<Point3f> = (0..8)
            .map(|i| {
                Point3f::new(
                    0.01 * (i & 1) as f32,
                    0.013 * ((i >> 1) & 1) as f32,
                    0.017 * (i >> 2) as f32,
                )
            })
            .collect();
        let normals: Vec<Vector3f> = points
            .iter()
            .map(|p| (p.coords - Vector3f::new(0.005, 0.0065, 0.0085)).normalize())
            .collect();
        let diameter = 0.0236;
        let pc = crate::model::ppf_config(diameter, &tiny_config());
        let ppf = PpfModel::new(&points, &normals, &pc).unwrap();
        assert!(ppf.pair_count() > 0);
        Model {
            name: "tiny".into(),
            kind: ModelKind::Surface,
            voxel: tiny_config().features.voxel_for_diameter(diameter),
            diameter,
            dense_points: points.iter().map(|p| p * 0.5).collect(),
            dense_normals: normals.clone(),
            features: (0..points.len()).map(|i| [i as f32 * 0.25; 33]).collect(),
            points,
            normals,
            ppf: Some(ppf),
            symmetry_axis: Some(SymmetryAxis {
                point: nalgebra::Point3::new(0.1, -0.2, 0.3),
                direction: nalgebra::Unit::new_normalize(nalgebra::Vector3::new(0.3, 0.4, 1.0)),
                mean_deviation: 1e-4,
            }),
            ambiguities: vec![Isometry3::from_parts(
                nalgebra::Translation3::new(0.001, 0.002, -0.003),
                nalgebra::UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3),
            )],
            indexes: Default::default(),
        }
    }

    /// The configuration of the tiny model: point pair bins of half its diameter keep the
    /// table (one offset per feature bin) small.
    fn tiny_config() -> LocateConfig {
        let mut c = LocateConfig::default();
        c.global.ppf_step_factor = 0.5;
        c
    }

    /// The header as JSON and the bytes after it.
    fn split(bytes: &[u8]) -> (serde_json::Value, Vec<u8>) {
        let len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
        let header = serde_json::from_slice(&bytes[16..16 + len]).unwrap();
        (header, bytes[16 + len..].to_vec())
    }

    fn join(header: &serde_json::Value, arrays: &[u8]) -> Vec<u8> {
        let json = serde_json::to_vec(header).unwrap();
        let mut out = MODEL_FILE_MAGIC.to_vec();
        out.extend_from_slice(&MODEL_FILE_VERSION.to_le_bytes());
        out.extend_from_slice(&(json.len() as u32).to_le_bytes());
        out.extend_from_slice(&json);
        out.extend_from_slice(arrays);
        out
    }

    #[test]
    fn tiny_model_round_trips() {
        let config = tiny_config();
        let model = tiny_model();
        let bytes = model.to_bytes(&config);
        assert_eq!(&bytes[..8], b"PARTLOCM");
        let back = Model::from_bytes(&bytes, &config).unwrap();
        assert_same(&model, &back);
        assert_eq!(back.to_bytes(&config), bytes);
    }

    /// A CAD model prepared by `from_mesh`, saved and loaded, gives the same locate results bit
    /// for bit on a noisy synthetic scene.
    #[test]
    fn prepared_mesh_round_trips_and_locates_identically() {
        let part = partloc_core::shapes::demo_part();
        let config = LocateConfig::default();
        let model = Model::from_mesh("demo", &part, &config).unwrap();
        assert!(model.ppf.is_some());
        let bytes = model.to_bytes(&config);
        let back = Model::from_bytes(&bytes, &config).unwrap();
        assert_same(&model, &back);

        let params = partloc_synth::SynthParams {
            mode: partloc_synth::SynthMode::Single,
            images: 1,
            ..partloc_synth::SynthParams::default()
        };
        let images = partloc_synth::synthesize(&params, std::slice::from_ref(&part), 7).unwrap();
        let img = &images[0];
        let cloud = partloc_io::depth::depth_to_cloud(
            &img.depth,
            &img.camera,
            img.depth_scale_mm * 1e-3,
            None,
        )
        .unwrap();
        let scene = Scene::prepare(&cloud, model.voxel, &config).unwrap();
        let a = locate(&scene, std::slice::from_ref(&model), &config).unwrap();
        let b = locate(&scene, std::slice::from_ref(&back), &config).unwrap();
        assert!(!a.candidates.is_empty());
        assert_eq!(a.found, b.found);
        assert_eq!(a.candidates, b.candidates);
    }

    #[test]
    fn other_config_is_refused_with_the_key() {
        let config = tiny_config();
        let bytes = tiny_model().to_bytes(&config);
        let mut other = config.clone();
        other.features.voxel_size = AutoLength::Metres(0.005);
        match Model::from_bytes(&bytes, &other) {
            Err(e @ LocateError::PreparedWithOtherConfig { key, .. }) => {
                assert_eq!(key, "features.voxel_size");
                assert!(e.to_string().contains("features.voxel_size = auto"), "{e}");
            }
            r => panic!("expected a config mismatch, got {:?}", r.map(|m| m.name)),
        }
        let mut other = config.clone();
        other.seed = 43;
        assert!(matches!(
            Model::from_bytes(&bytes, &other),
            Err(LocateError::PreparedWithOtherConfig { key: "seed", .. })
        ));
        let mut other = config.clone();
        other.global.ppf_reference_stride = 3;
        assert!(matches!(
            Model::from_bytes(&bytes, &other),
            Err(LocateError::PreparedWithOtherConfig {
                key: "global.ppf_reference_stride",
                ..
            })
        ));
        // Keys used only at match time (refinement, decision) may change freely.
        let mut other = config;
        other.decision.min_fitness = 0.5;
        other.refine.fine_distance = 0.004;
        assert!(Model::from_bytes(&bytes, &other).is_ok());
    }

    #[test]
    fn every_truncation_and_a_trailing_byte_are_errors() {
        let config = tiny_config();
        let bytes = tiny_model().to_bytes(&config);
        for n in 0..bytes.len() {
            assert!(
                Model::from_bytes(&bytes[..n], &config).is_err(),
                "truncated to {n} of {} bytes accepted",
                bytes.len()
            );
        }
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(Model::from_bytes(&longer, &config).is_err());
    }

    #[test]
    fn single_byte_corruptions_never_panic() {
        let config = tiny_config();
        let bytes = tiny_model().to_bytes(&config);
        // One value per byte, cycling through zero, all ones and one flipped bit (all three on
        // every byte would triple the time and add little).
        let mut b = bytes.clone();
        for i in 0..bytes.len() {
            b[i] = [0x00, 0xff, bytes[i] ^ 0x10][i % 3];
            let _ = Model::from_bytes(&b, &config);
            b[i] = bytes[i];
        }
    }

    #[test]
    fn corrupt_headers_and_values_are_errors() {
        let config = tiny_config();
        let bytes = tiny_model().to_bytes(&config);
        let err = |b: &[u8]| match Model::from_bytes(b, &config) {
            Err(e) => e.to_string(),
            Ok(_) => panic!("accepted"),
        };
        let mut b = bytes.clone();
        b[0] = b'X';
        assert!(err(&b).contains("magic"));
        let mut b = bytes.clone();
        b[8..12].copy_from_slice(&2u32.to_le_bytes());
        assert!(err(&b).contains("version 2"));
        let mut b = bytes.clone();
        b[12..16].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(err(&b).contains("truncated"));

        let (header, arrays) = split(&bytes);
        let with = |path: &[&str], value: serde_json::Value| {
            let mut h = header.clone();
            let mut v = &mut h;
            for p in path {
                v = v.get_mut(*p).unwrap();
            }
            *v = value;
            join(&h, &arrays)
        };
        // Huge counts must fail on the length check, before any allocation.
        for key in ["dense_points", "points", "features", "ambiguities"] {
            let e = err(&with(&["counts", key], serde_json::json!(1u64 << 60)));
            assert!(e.contains("truncated") || e.contains("large") || e.contains("features"));
            let n = header["counts"][key].as_u64().unwrap();
            err(&with(&["counts", key], serde_json::json!(n + 1)));
            err(&with(&["counts", key], serde_json::json!(n - 1)));
        }
        for key in ["ppf_points", "ppf_offsets", "ppf_entries"] {
            let n = header["counts"][key].as_u64().unwrap();
            err(&with(&["counts", key], serde_json::json!(usize::MAX)));
            err(&with(&["counts", key], serde_json::json!(n + 1)));
            err(&with(&["counts", key], serde_json::json!(n - 1)));
        }
        err(&with(&["counts", "points"], serde_json::json!(-1)));
        err(&with(&["voxel"], serde_json::json!("NaN")));
        err(&with(&["diameter"], serde_json::json!("-1")));
        err(&with(&["voxel"], serde_json::json!(0.004)));
        err(&with(&["unit"], serde_json::json!("millimetres")));
        err(&with(&["ppf", "distance_bins"], serde_json::json!(1000)));
        err(&with(&["ppf", "angle_bins"], serde_json::json!(4)));
        err(&with(
            &["ppf", "peaks_per_reference"],
            serde_json::json!(u64::MAX),
        ));
        err(&with(&["ppf", "max_distance"], serde_json::json!("3e38")));
        err(&with(&["voxel"], serde_json::json!("0.0041")));
        err(&with(&["ppf"], serde_json::Value::Null));
        err(&with(
            &["symmetry_axis", "direction"],
            serde_json::json!(["1", "1", "0"]),
        ));
        let mut h = header.clone();
        h.as_object_mut()
            .unwrap()
            .insert("extra".into(), serde_json::json!(1));
        err(&join(&h, &arrays));
        err(&join(&serde_json::json!([1, 2]), &arrays));

        // A NaN coordinate in the first point, an out-of-range pair index in the last entry.
        let mut a = arrays.clone();
        a[..4].copy_from_slice(&f32::NAN.to_le_bytes());
        assert!(err(&join(&header, &a)).contains("not finite"));
        let mut a = arrays.clone();
        let at = a.len() - 8;
        a[at..at + 4].copy_from_slice(&100u32.to_le_bytes());
        assert!(err(&join(&header, &a)).contains("point pair table"));
        // Sanity: the unmodified split and join load.
        assert!(Model::from_bytes(&join(&header, &arrays), &config).is_ok());
    }

    /// The fuzz seed `fuzz/seeds/fuzz_model_file/tiny.model` is the tiny model's bytes:
    /// `PARTLOC_WRITE_FUZZ_SEEDS=1` (re)writes it; otherwise it is checked to be current.
    #[test]
    fn fuzz_seed_is_current() {
        let bytes = tiny_model().to_bytes(&tiny_config());
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/seeds");
        let path = root.join("fuzz_model_file/tiny.model");
        if std::env::var_os("PARTLOC_WRITE_FUZZ_SEEDS").is_some() {
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
            std::fs::write(&path, &bytes).unwrap();
        } else if root.is_dir() {
            let committed = std::fs::read(&path)
                .unwrap_or_else(|e| panic!("{}: {e}; regenerate the seeds", path.display()));
            assert!(
                committed == bytes,
                "{} is stale; regenerate the seeds",
                path.display()
            );
        }
    }
}
