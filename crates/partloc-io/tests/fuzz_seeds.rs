//! Seed corpus of the cargo-fuzz targets in `fuzz/`: small valid files of every format and
//! encoding, generated here (never copied data). `PARTLOC_WRITE_FUZZ_SEEDS=1 cargo test -p
//! partloc-io --test fuzz_seeds` (re)writes `fuzz/seeds/<target>/`; without it the test checks
//! that the committed seeds are the ones generated and that each parses.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;

use partloc_core::{Point3f, PointCloud, TriangleMesh, Vector3f};
use partloc_io::pcd::{PcdEncoding, to_pcd_bytes};
use partloc_io::ply::{PlyEncoding, mesh_to_ply_bytes, to_ply_bytes};

fn cloud() -> PointCloud {
    let mut c = PointCloud::from_points(
        (0..8)
            .map(|i| Point3f::new(i as f32 * 0.01, -0.02 * i as f32, 0.5 + 0.001 * i as f32))
            .collect(),
    );
    c.points[3] = Point3f::new(f32::NAN, f32::NAN, f32::NAN);
    c.normals = Some(vec![Vector3f::new(0.0, 0.0, 1.0); 8]);
    c.colors = Some((0..8).map(|i| [i * 30, 255 - i * 30, 7]).collect());
    c.intensity = Some((0..8).map(|i| i as f32).collect());
    c.width = 4;
    c.height = 2;
    c
}

fn mesh() -> TriangleMesh {
    // A unit cube: 8 vertices, 12 triangles.
    let v = (0..8)
        .map(|i| Point3f::new((i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32))
        .collect();
    TriangleMesh {
        vertices: v,
        triangles: vec![
            [0, 2, 1],
            [1, 2, 3],
            [4, 5, 6],
            [5, 7, 6],
            [0, 1, 4],
            [1, 5, 4],
            [2, 6, 3],
            [3, 6, 7],
            [0, 4, 2],
            [2, 4, 6],
            [1, 3, 5],
            [3, 7, 5],
        ],
    }
}

/// `(target, file name, bytes)` of every seed.
fn seeds() -> Vec<(&'static str, String, Vec<u8>)> {
    let mut out = Vec::new();
    let c = cloud();
    let mut xyz = PointCloud::from_points(c.points.clone());
    xyz.width = 4;
    xyz.height = 2;
    for enc in [
        PcdEncoding::Ascii,
        PcdEncoding::Binary,
        PcdEncoding::BinaryCompressed,
    ] {
        let name = enc.keyword();
        out.push((
            "fuzz_pcd",
            format!("{name}_full.pcd"),
            to_pcd_bytes(&c, enc).unwrap(),
        ));
        out.push((
            "fuzz_pcd",
            format!("{name}_xyz.pcd"),
            to_pcd_bytes(&xyz, enc).unwrap(),
        ));
    }
    let mut flat = c.clone();
    flat.width = flat.len();
    flat.height = 1;
    let m = mesh();
    for enc in [
        PlyEncoding::Ascii,
        PlyEncoding::BinaryLittleEndian,
        PlyEncoding::BinaryBigEndian,
    ] {
        let name = enc.keyword();
        out.push((
            "fuzz_ply",
            format!("{name}_cloud.ply"),
            to_ply_bytes(&flat, None, enc).unwrap(),
        ));
        out.push((
            "fuzz_ply",
            format!("{name}_mesh.ply"),
            mesh_to_ply_bytes(&m, enc).unwrap(),
        ));
    }
    out.push((
        "fuzz_stl",
        "binary.stl".into(),
        partloc_io::stl::to_stl_bytes(&m).unwrap(),
    ));
    let mut ascii = String::from("solid cube\n");
    for t in &m.triangles {
        ascii.push_str("  facet normal 0 0 0\n    outer loop\n");
        for &i in t {
            let p = m.vertices[i as usize];
            ascii.push_str(&format!("      vertex {} {} {}\n", p.x, p.y, p.z));
        }
        ascii.push_str("    endloop\n  endfacet\n");
    }
    ascii.push_str("endsolid cube\n");
    out.push(("fuzz_stl", "ascii.stl".into(), ascii.into_bytes()));
    out.push((
        "fuzz_obj",
        "cube.obj".into(),
        partloc_io::obj::to_obj_bytes(&m).unwrap(),
    ));
    let mut rgb = partloc_core::image::RgbImage::new(6, 5);
    for (i, px) in rgb.data.iter_mut().enumerate() {
        *px = [(i * 9) as u8, 255 - i as u8, 40];
    }
    let mut depth = partloc_core::image::DepthImage::new(4, 3);
    for (i, d) in depth.data.iter_mut().enumerate() {
        *d = (i * 3000) as u16;
    }
    use partloc_io::image::{encode_depth_png, encode_png_gray, encode_png_rgb};
    out.push((
        "fuzz_image",
        "rgb.png".into(),
        encode_png_rgb(&rgb).unwrap(),
    ));
    out.push((
        "fuzz_image",
        "gray.png".into(),
        encode_png_gray(&rgb.to_gray()).unwrap(),
    ));
    out.push((
        "fuzz_image",
        "depth.png".into(),
        encode_depth_png(&depth).unwrap(),
    ));
    out.push((
        "fuzz_obj",
        "corners.obj".into(),
        b"o quad\nv 0 0 0\nv 1 0 0\nv 1 1 0 1\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1/1 2//1 3/1 -1\n"
            .to_vec(),
    ));
    out
}

#[test]
fn fuzz_seeds_parse_and_are_committed() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/seeds");
    let write = std::env::var_os("PARTLOC_WRITE_FUZZ_SEEDS").is_some();
    for (target, name, bytes) in seeds() {
        match target {
            "fuzz_pcd" => drop(partloc_io::pcd::parse_pcd(&bytes).unwrap()),
            "fuzz_ply" => drop(partloc_io::ply::parse_ply(&bytes).unwrap()),
            "fuzz_stl" => drop(partloc_io::stl::parse_stl(&bytes).unwrap()),
            "fuzz_image" => drop(partloc_io::image::decode_image(&bytes).unwrap()),
            _ => drop(partloc_io::obj::parse_obj(&bytes).unwrap()),
        }
        let path = root.join(target).join(&name);
        if write {
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
            std::fs::write(&path, &bytes).unwrap();
        } else if root.is_dir() {
            let committed = std::fs::read(&path)
                .unwrap_or_else(|e| panic!("{}: {e}; regenerate the seeds", path.display()));
            assert_eq!(
                committed,
                bytes,
                "{} is stale; regenerate the seeds",
                path.display()
            );
        }
    }
}
