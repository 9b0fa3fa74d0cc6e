//! Cross-checks against independent readers: ply-rs-bw (PLY), stl_io (STL) and tobj (OBJ) read
//! the shared data and our writers' output, and must agree with our parsers value for value.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use partloc_testdata::data_dir;
use std::io::Cursor;
use std::path::{Path, PathBuf};

use partloc_core::{Point3f, PointCloud, TriangleMesh, Vector3f};
use partloc_io::ply::{PlyEncoding, parse_ply, to_ply_bytes};
use ply_rs_bw::ply::{DefaultElement, Property};

fn scalar(p: &Property) -> f64 {
    match *p {
        Property::Char(v) => v as f64,
        Property::UChar(v) => v as f64,
        Property::Short(v) => v as f64,
        Property::UShort(v) => v as f64,
        Property::Int(v) => v as f64,
        Property::UInt(v) => v as f64,
        Property::Float(v) => v as f64,
        Property::Double(v) => v,
        _ => panic!("not a scalar: {p:?}"),
    }
}

fn list(p: &Property) -> Vec<u32> {
    match p {
        Property::ListInt(v) => v.iter().map(|&i| i as u32).collect(),
        Property::ListUInt(v) => v.clone(),
        Property::ListUChar(v) => v.iter().map(|&i| i as u32).collect(),
        Property::ListUShort(v) => v.iter().map(|&i| i as u32).collect(),
        _ => panic!("not an integer list: {p:?}"),
    }
}

/// Vertices (x y z, and nx ny nz / red green blue when present) and fan-triangulated faces as
/// read by ply-rs-bw.
fn read_with_ply_rs(bytes: &[u8]) -> (PointCloud, Vec<[u32; 3]>) {
    let parser = ply_rs_bw::parser::Parser::<DefaultElement>::new();
    let ply = parser.read_ply(&mut Cursor::new(bytes)).unwrap();
    let verts = &ply.payload["vertex"];
    let get = |e: &DefaultElement, k: &str| e.get(k).map(scalar);
    let mut c = PointCloud::from_points(
        verts
            .iter()
            .map(|e| {
                Point3f::new(
                    get(e, "x").unwrap() as f32,
                    get(e, "y").unwrap() as f32,
                    get(e, "z").unwrap() as f32,
                )
            })
            .collect(),
    );
    if verts.first().is_some_and(|e| e.contains_key("nx")) {
        c.normals = Some(
            verts
                .iter()
                .map(|e| {
                    Vector3f::new(
                        get(e, "nx").unwrap() as f32,
                        get(e, "ny").unwrap() as f32,
                        get(e, "nz").unwrap() as f32,
                    )
                })
                .collect(),
        );
    }
    if verts.first().is_some_and(|e| e.contains_key("red")) {
        c.colors = Some(
            verts
                .iter()
                .map(|e| ["red", "green", "blue"].map(|k| get(e, k).unwrap() as u8))
                .collect(),
        );
    }
    let mut tris = Vec::new();
    if let Some(faces) = ply.payload.get("face") {
        for f in faces {
            let idx = list(f.get("vertex_indices").or(f.get("vertex_index")).unwrap());
            for k in 1..idx.len() - 1 {
                tris.push([idx[0], idx[k], idx[k + 1]]);
            }
        }
    }
    (c, tris)
}

fn files_with_extension(dir: &Path, ext: &str, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.is_dir() {
            files_with_extension(&p, ext, out);
        } else if p.extension().is_some_and(|e| e.eq_ignore_ascii_case(ext)) {
            out.push(p);
        }
    }
}

#[test]
fn real_ply_files_agree_with_ply_rs_bw() {
    let Some(data) = data_dir() else { return };
    let mut plys = Vec::new();
    files_with_extension(&data.join("clouds"), "ply", &mut plys);
    assert!(!plys.is_empty());
    for p in &plys {
        let bytes = std::fs::read(p).unwrap();
        let ours = parse_ply(&bytes).unwrap();
        let (theirs, tris) = read_with_ply_rs(&bytes);
        assert_eq!(ours.cloud.points, theirs.points, "{}", p.display());
        assert_eq!(
            ours.mesh.map(|m| m.triangles).unwrap_or_default(),
            tris,
            "{}",
            p.display()
        );
    }
}

#[test]
fn our_ply_output_reads_the_same_in_ply_rs_bw() {
    let n = 50;
    let mut c = PointCloud::from_points(
        (0..n)
            .map(|i| Point3f::new(i as f32 * 0.37, -(i as f32) / 9.0, 1e-5 * i as f32))
            .collect(),
    );
    c.normals = Some((0..n).map(|i| Vector3f::new(0.6, -0.8, i as f32)).collect());
    c.colors = Some((0..n).map(|i| [i as u8 * 5, 255 - i as u8, 9]).collect());
    let tris: Vec<[u32; 3]> = (0..n as u32 - 2).map(|i| [i, i + 1, i + 2]).collect();
    for enc in [
        PlyEncoding::Ascii,
        PlyEncoding::BinaryLittleEndian,
        PlyEncoding::BinaryBigEndian,
    ] {
        let bytes = to_ply_bytes(&c, Some(&tris), enc).unwrap();
        let (theirs, their_tris) = read_with_ply_rs(&bytes);
        assert_eq!(theirs, c, "{enc:?}");
        assert_eq!(their_tris, tris, "{enc:?}");
    }
}

fn cad_mesh() -> Option<TriangleMesh> {
    let data = data_dir()?;
    Some(partloc_io::read_mesh(data.join("clouds/models/relay_cad_mesh_m.ply")).unwrap())
}

#[test]
fn our_stl_output_reads_the_same_in_stl_io() {
    let Some(m) = cad_mesh() else { return };
    let bytes = partloc_io::stl::to_stl_bytes(&m).unwrap();
    let theirs = stl_io::read_stl(&mut Cursor::new(&bytes)).unwrap();
    assert_eq!(theirs.faces.len(), m.triangles.len());
    assert_eq!(theirs.vertices.len(), m.vertices.len());
    let ours = partloc_io::stl::parse_stl(&bytes).unwrap();
    for (f, t) in theirs.faces.iter().zip(&ours.triangles) {
        for k in 0..3 {
            let a = theirs.vertices[f.vertices[k]].0;
            let b = ours.vertices[t[k] as usize];
            assert_eq!(a, [b.x, b.y, b.z]);
        }
    }
}

#[test]
fn our_obj_output_reads_the_same_in_tobj() {
    let Some(m) = cad_mesh() else { return };
    let bytes = partloc_io::obj::to_obj_bytes(&m).unwrap();
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ..Default::default()
    };
    let (models, _) = tobj::load_obj_buf(&mut Cursor::new(&bytes), &opts, |_| {
        Err(tobj::LoadError::OpenFileFailed)
    })
    .unwrap();
    assert_eq!(models.len(), 1);
    let mesh = &models[0].mesh;
    let positions: Vec<Point3f> = mesh
        .positions
        .chunks_exact(3)
        .map(|p| Point3f::new(p[0], p[1], p[2]))
        .collect();
    let tris: Vec<[u32; 3]> = mesh
        .indices
        .chunks_exact(3)
        .map(|t| [t[0], t[1], t[2]])
        .collect();
    // tobj may re-index; compare triangle corners.
    assert_eq!(tris.len(), m.triangles.len());
    for (a, b) in tris.iter().zip(&m.triangles) {
        for k in 0..3 {
            assert_eq!(positions[a[k] as usize], m.vertices[b[k] as usize]);
        }
    }
}
