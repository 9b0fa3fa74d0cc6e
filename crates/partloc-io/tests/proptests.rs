//! Property tests: write -> read round trips on random clouds, LZF round trips on random bytes,
//! and parsers that never panic on mutated valid files (stand-in for coverage-guided fuzzing,
//! which needs a nightly compiler; see `fuzz/`).
#![allow(clippy::unwrap_used, clippy::expect_used)]

use partloc_core::{Point3f, PointCloud, TriangleMesh, Vector3f};
use partloc_io::pcd::{PcdEncoding, lzf_compress, lzf_decompress, parse_pcd, to_pcd_bytes};
use partloc_io::ply::{PlyEncoding, parse_ply, to_ply_bytes};
use proptest::prelude::*;

/// Equality that treats any two NaNs as equal (ASCII does not keep NaN payloads).
fn same_f32(a: f32, b: f32) -> bool {
    (a.is_nan() && b.is_nan()) || a.to_bits() == b.to_bits()
}

fn same_cloud(a: &PointCloud, b: &PointCloud) -> bool {
    fn same_vecs(a: &[Vector3f], b: &[Vector3f]) -> bool {
        a.len() == b.len()
            && a.iter()
                .zip(b)
                .all(|(x, y)| (0..3).all(|k| same_f32(x[k], y[k])))
    }
    let pts = |c: &PointCloud| c.points.iter().map(|p| p.coords).collect::<Vec<_>>();
    a.width == b.width
        && a.height == b.height
        && same_vecs(&pts(a), &pts(b))
        && match (&a.normals, &b.normals) {
            (Some(x), Some(y)) => same_vecs(x, y),
            (None, None) => true,
            _ => false,
        }
        && a.colors == b.colors
        && match (&a.intensity, &b.intensity) {
            (Some(x), Some(y)) => {
                x.len() == y.len() && x.iter().zip(y).all(|(p, q)| same_f32(*p, *q))
            }
            (None, None) => true,
            _ => false,
        }
}

prop_compose! {
    fn random_cloud()(n in 0usize..120, rows in 1usize..4, normals: bool, colors: bool,
                      intensity: bool, seed in any::<u64>())
        -> PointCloud {
        // Values derived from the seed: cheaper than a strategy per value, still covering
        // arbitrary bit patterns.
        let n = n - n % rows;
        let mut state = seed | 1;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let value = |r: u64| match r % 10 {
            0 => f32::from_bits((r >> 32) as u32),
            1 => f32::NAN,
            2 => -0.0,
            _ => ((r >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 20.0,
        };
        let points: Vec<Point3f> =
            (0..n).map(|_| Point3f::new(value(next()), value(next()), value(next()))).collect();
        let mut c = PointCloud::from_points(points);
        if normals {
            c.normals = Some(
                (0..n).map(|_| Vector3f::new(value(next()), value(next()), value(next()))).collect(),
            );
        }
        if colors {
            c.colors = Some(
                (0..n)
                    .map(|_| {
                        let r = next();
                        [r as u8, (r >> 8) as u8, (r >> 16) as u8]
                    })
                    .collect(),
            );
        }
        if intensity {
            c.intensity = Some((0..n).map(|_| value(next())).collect());
        }
        if n > 0 {
            c.width = n / rows;
            c.height = rows;
        }
        c
    }
}

/// Applies byte-level mutations: overwrite, insert, delete, truncate, splice of a digit run.
fn mutate(mut bytes: Vec<u8>, ops: &[(u8, usize, u8)]) -> Vec<u8> {
    for &(op, pos, val) in ops {
        let len = bytes.len();
        let at = if len == 0 { 0 } else { pos % len };
        match op % 6 {
            0 if len > 0 => bytes[at] = val,
            1 => bytes.insert(at, val),
            2 if len > 0 => {
                bytes.remove(at);
            }
            3 => bytes.truncate(at),
            4 => {
                // Large numbers where small ones were: stresses size checks.
                for (k, d) in b"99999999999".iter().enumerate() {
                    bytes.insert((at + k).min(bytes.len()), *d);
                }
            }
            5 if len > 0 => bytes[at] = b"0123456789 -.\n\re"[val as usize % 16],
            _ => {}
        }
    }
    bytes
}

fn small_cloud() -> PointCloud {
    let mut c = PointCloud::from_points(
        (0..6)
            .map(|i| Point3f::new(i as f32 * 0.5, 1.0 - i as f32, 0.25))
            .collect(),
    );
    c.normals = Some(vec![Vector3f::new(0.0, 0.0, 1.0); 6]);
    c.colors = Some(vec![[10, 20, 30]; 6]);
    c.intensity = Some((0..6).map(|i| i as f32).collect());
    c.width = 3;
    c.height = 2;
    c
}

fn small_mesh() -> TriangleMesh {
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

/// Valid files of every parsed format, the seeds the mutations start from.
fn seeds() -> Vec<(&'static str, Vec<u8>)> {
    let c = small_cloud();
    let m = small_mesh();
    let mut out = Vec::new();
    for enc in [
        PcdEncoding::Ascii,
        PcdEncoding::Binary,
        PcdEncoding::BinaryCompressed,
    ] {
        out.push(("pcd", to_pcd_bytes(&c, enc).unwrap()));
    }
    let mc = PointCloud::from_points(m.vertices.clone());
    for enc in [
        PlyEncoding::Ascii,
        PlyEncoding::BinaryLittleEndian,
        PlyEncoding::BinaryBigEndian,
    ] {
        out.push(("ply", to_ply_bytes(&c, None, enc).unwrap()));
        out.push(("ply", to_ply_bytes(&mc, Some(&m.triangles), enc).unwrap()));
    }
    out.push(("stl", partloc_io::stl::to_stl_bytes(&m).unwrap()));
    out.push((
        "stl",
        b"solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n\
          endloop\nendfacet\nendsolid t\n"
            .to_vec(),
    ));
    out.push(("obj", partloc_io::obj::to_obj_bytes(&m).unwrap()));
    out
}

/// Runs the parser of `kind`; only a panic (or a hang) fails.
fn parse_any(kind: &str, bytes: &[u8]) {
    match kind {
        "pcd" => {
            if let Ok(c) = parse_pcd(bytes) {
                assert!(c.validate().is_ok());
            }
        }
        "ply" => {
            if let Ok(d) = parse_ply(bytes) {
                assert!(d.cloud.validate().is_ok());
                if let Some(m) = d.mesh {
                    assert!(m.validate().is_ok());
                }
            }
        }
        "stl" => {
            if let Ok(m) = partloc_io::stl::parse_stl(bytes) {
                assert!(m.validate().is_ok());
            }
        }
        _ => {
            if let Ok(m) = partloc_io::obj::parse_obj(bytes) {
                // OBJ faces may refer to vertices defined later; the result is still valid.
                assert!(m.validate().is_ok());
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn pcd_round_trips_every_encoding(c in random_cloud()) {
        for enc in [PcdEncoding::Ascii, PcdEncoding::Binary, PcdEncoding::BinaryCompressed] {
            let back = parse_pcd(&to_pcd_bytes(&c, enc).unwrap()).unwrap();
            prop_assert!(same_cloud(&c, &back), "{:?}", enc);
        }
    }

    #[test]
    fn ply_round_trips_every_encoding(c in random_cloud()) {
        // PLY clouds are unorganized.
        let mut c = c;
        c.width = c.len();
        c.height = 1;
        for enc in [PlyEncoding::Ascii, PlyEncoding::BinaryLittleEndian, PlyEncoding::BinaryBigEndian] {
            let back = parse_ply(&to_ply_bytes(&c, None, enc).unwrap()).unwrap();
            prop_assert!(same_cloud(&c, &back.cloud), "{:?}", enc);
        }
    }

    #[test]
    fn lzf_round_trips_random_bytes(
        data in prop_oneof![
            prop::collection::vec(any::<u8>(), 0..3000),
            // Small alphabets give long matches and overlapping references.
            prop::collection::vec(0u8..3, 0..20000),
        ]
    ) {
        let packed = lzf_compress(&data);
        prop_assert!(packed.len() <= data.len() + data.len() / 32 + 1);
        prop_assert_eq!(lzf_decompress(&packed, data.len()).unwrap(), data);
    }

    #[test]
    fn lzf_decompress_never_panics(data in prop::collection::vec(any::<u8>(), 0..200), len in 0usize..5000) {
        let _ = lzf_decompress(&data, len);
    }
}

/// Mutation cases: 20 000 by default (well under a second); `PARTLOC_MUTATION_CASES` runs more.
fn mutation_cases() -> u32 {
    std::env::var("PARTLOC_MUTATION_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20_000)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(mutation_cases()))]

    #[test]
    fn parsers_never_panic_on_mutated_files(
        seed in 0usize..1000,
        ops in prop::collection::vec((any::<u8>(), any::<usize>(), any::<u8>()), 1..8)
    ) {
        let seeds = seeds();
        let (kind, bytes) = &seeds[seed % seeds.len()];
        let mutated = mutate(bytes.clone(), &ops);
        parse_any(kind, &mutated);
        // Every parser must also survive every other format.
        for other in ["pcd", "ply", "stl", "obj"] {
            parse_any(other, &mutated);
        }
    }
}

/// A real JPEG from the shared data, when present (read, never copied into the repository).
fn jpeg_seed() -> Option<Vec<u8>> {
    let p = std::env::var_os("PARTLOC_DATA")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| {
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data")
        })
        .join("calib/astra_rgb_8x9_opencv/images/img-01.jpg");
    std::fs::read(p).ok()
}

fn png_seeds() -> Vec<Vec<u8>> {
    let mut rgb = partloc_core::image::RgbImage::new(9, 7);
    for (i, px) in rgb.data.iter_mut().enumerate() {
        *px = [i as u8, (i * 3) as u8, 200];
    }
    let mut depth = partloc_core::image::DepthImage::new(5, 4);
    for (i, d) in depth.data.iter_mut().enumerate() {
        *d = (i * 1000) as u16;
    }
    vec![
        partloc_io::image::encode_png_rgb(&rgb).unwrap(),
        partloc_io::image::encode_png_gray(&rgb.to_gray()).unwrap(),
        partloc_io::image::encode_depth_png(&depth).unwrap(),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn image_decoders_never_panic_on_mutated_files(
        seed in 0usize..4,
        ops in prop::collection::vec((any::<u8>(), any::<usize>(), any::<u8>()), 1..6)
    ) {
        let mut seeds = png_seeds();
        if let Some(j) = jpeg_seed() {
            seeds.push(j);
        }
        let bytes = &seeds[seed % seeds.len()];
        // Mutations in the first kilobyte hit the headers, where size checks live.
        let ops: Vec<(u8, usize, u8)> = ops
            .into_iter()
            .map(|(o, p, v)| (o, p % bytes.len().min(1024), v))
            .collect();
        let mutated = mutate(bytes.clone(), &ops);
        let _ = partloc_io::image::decode_image(&mutated);
    }
}
