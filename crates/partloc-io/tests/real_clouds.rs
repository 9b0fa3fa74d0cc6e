//! Reads every cloud and mesh of the shared data set and checks the documented counts.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use partloc_testdata::data_dir;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

use partloc_core::PointCloud;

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

/// `scene -> total points` from every `pipeline_reference.csv` under `clouds/`.
fn reference_totals(clouds: &Path) -> HashMap<PathBuf, usize> {
    let mut csvs = Vec::new();
    files_with_extension(clouds, "csv", &mut csvs);
    let mut out = HashMap::new();
    for csv in csvs
        .iter()
        .filter(|p| p.file_name().unwrap() == "pipeline_reference.csv")
    {
        let text = std::fs::read_to_string(csv).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let col = header.iter().position(|&h| h == "scene_points").unwrap();
        for line in lines.filter(|l| !l.trim().is_empty()) {
            let cols: Vec<&str> = line.split(',').collect();
            let file = csv
                .parent()
                .unwrap()
                .join(format!("{}_base_link.pcd", cols[0]));
            out.insert(file, cols[col].trim().parse().unwrap());
        }
    }
    out
}

/// The most frequent point and how often it occurs.
fn most_frequent_point(c: &PointCloud) -> ([f32; 3], usize) {
    let mut counts: HashMap<[u32; 3], usize> = HashMap::new();
    for p in &c.points {
        *counts
            .entry([p.x.to_bits(), p.y.to_bits(), p.z.to_bits()])
            .or_default() += 1;
    }
    let (bits, n) = counts.into_iter().max_by_key(|&(_, n)| n).unwrap();
    (bits.map(f32::from_bits), n)
}

fn all_finite(c: &PointCloud) -> bool {
    (0..c.len()).all(|i| c.is_finite(i))
}

#[test]
fn every_pcd_reads_and_matches_reference_counts() {
    let Some(data) = data_dir() else { return };
    let clouds = data.join("clouds");
    let totals = reference_totals(&clouds);
    assert!(totals.len() >= 10, "only {} reference rows", totals.len());
    let mut pcds = Vec::new();
    files_with_extension(&clouds, "pcd", &mut pcds);
    assert!(pcds.len() >= 20, "only {} PCD files", pcds.len());
    let mut checked = 0;
    for p in &pcds {
        let c = partloc_io::pcd::read_pcd(p).unwrap();
        c.validate().unwrap();
        assert!(!c.is_empty(), "{}", p.display());
        assert!(all_finite(&c), "{} has NaN/Inf", p.display());
        if let Some(&n) = totals.get(p) {
            assert_eq!(c.len(), n, "{}", p.display());
            checked += 1;
        }
        let name = p.file_name().unwrap().to_str().unwrap();
        let parent = p.parent().unwrap().file_name().unwrap().to_str().unwrap();
        if parent.starts_with("d415") && name.ends_with("_base_link.pcd") {
            let (origin, n) = most_frequent_point(&c);
            eprintln!("{}: {n} invalid points", p.display());
            // README: "about 40-46 k points per cloud" (scene_08 has 46 225).
            assert!(
                (40_000..=47_000).contains(&n),
                "{}: {n} invalid points",
                p.display()
            );
            let expected = [0.963_701_4f32, 0.021_238_57, 0.334_661_65];
            for k in 0..3 {
                assert!((origin[k] - expected[k]).abs() < 1e-6, "{origin:?}");
            }
        }
        match name {
            "relay_cad_sampled_m.pcd" => assert_eq!(c.len(), 15200),
            "relay_cad_centered_sampled_m.pcd" => assert_eq!(c.len(), 10200),
            "astra_multiway_merged_a.pcd" => assert_eq!(c.len(), 1063),
            "astra_multiway_merged_b.pcd" => assert_eq!(c.len(), 2638),
            "scene_1_object.pcd" if parent == "astra_scene" => assert_eq!(c.len(), 1411),
            _ => {}
        }
    }
    assert_eq!(
        checked,
        totals.len(),
        "some reference scenes were not found"
    );
}

#[test]
fn astra_scene_reshapes_to_640x480() {
    let Some(data) = data_dir() else { return };
    let p = data.join("clouds/astra_scene/scene_1_base_link.pcd");
    let mut c = partloc_io::pcd::read_pcd(&p).unwrap();
    assert_eq!((c.width, c.height), (307_200, 1));
    partloc_io::pcd::reshape_organized(&mut c, 640, 480).unwrap();
    assert!(c.is_organized());
    c.validate().unwrap();
    let (origin, n) = most_frequent_point(&c);
    assert!((60_000..=72_000).contains(&n), "{n} invalid points");
    let expected = [1.205_632f32, 0.115_590_01, 0.553_039_95];
    for k in 0..3 {
        assert!((origin[k] - expected[k]).abs() < 1e-6, "{origin:?}");
    }
}

#[test]
fn d415_scene_survives_every_pcd_encoding() {
    let Some(data) = data_dir() else { return };
    let p = data.join("clouds/d415_x_sweep/scene_0_base_link.pcd");
    let c = partloc_io::pcd::read_pcd(&p).unwrap();
    use partloc_io::pcd::{PcdEncoding, parse_pcd, to_pcd_bytes};
    for enc in [
        PcdEncoding::Binary,
        PcdEncoding::BinaryCompressed,
        PcdEncoding::Ascii,
    ] {
        let bytes = to_pcd_bytes(&c, enc).unwrap();
        assert_eq!(parse_pcd(&bytes).unwrap(), c, "{enc:?}");
    }
}

#[test]
fn every_ply_reads_with_documented_counts() {
    let Some(data) = data_dir() else { return };
    let clouds = data.join("clouds");
    let mut plys = Vec::new();
    files_with_extension(&clouds, "ply", &mut plys);
    assert!(plys.len() >= 10, "only {} PLY files", plys.len());
    for p in &plys {
        let d = partloc_io::ply::read_ply(p).unwrap();
        d.cloud.validate().unwrap();
        assert!(all_finite(&d.cloud), "{} has NaN/Inf", p.display());
        if let Some(m) = &d.mesh {
            m.validate().unwrap();
        }
        let name = p.file_name().unwrap().to_str().unwrap();
        let expected: Option<(usize, Option<usize>)> = match name {
            "relay_cad_mesh_m.ply"
            | "relay_cad_mesh_centered_m.ply"
            | "relay_cad_mesh_freecad_mm.ply" => Some((555, Some(1150))),
            "relay_cad_mesh_v1_m.ply" => Some((499, Some(994))),
            "astra_partial_view_base_link.ply" | "astra_partial_view_template.ply" => {
                Some((1375, None))
            }
            "template1.ply" => Some((6285, None)),
            "template2.ply" => Some((7183, None)),
            "template3.ply" => Some((6796, None)),
            "template4.ply" => Some((6615, None)),
            _ => None,
        };
        let (nv, nf) = expected.unwrap_or_else(|| panic!("unexpected file {}", p.display()));
        assert_eq!(d.cloud.len(), nv, "{}", p.display());
        assert_eq!(
            d.mesh.as_ref().map(|m| m.triangles.len()),
            nf,
            "{}",
            p.display()
        );
    }
}

/// Extent of a mesh in its own units.
fn extent(m: &partloc_core::TriangleMesh) -> [f32; 3] {
    let b = m.bounds().unwrap();
    let e = b.extent();
    [e.x, e.y, e.z]
}

#[test]
fn cad_meshes_in_metres_and_millimetres_agree() {
    let Some(data) = data_dir() else { return };
    let models = data.join("clouds/models");
    let m = partloc_io::read_mesh(models.join("relay_cad_mesh_m.ply")).unwrap();
    let mm_path = models.join("relay_cad_mesh_freecad_mm.ply");
    let header = std::fs::read(&mm_path).unwrap();
    assert!(
        header
            .windows(27)
            .any(|w| w == b"format binary_little_endian"),
        "the FreeCAD mesh should be binary"
    );
    let mm = partloc_io::read_mesh(&mm_path).unwrap();
    let (em, emm) = (extent(&m), extent(&mm));
    // README: 18.0 x 92.1 x 64.1 mm (metres file), 18.0 x 92.06 x 64.1 mm (FreeCAD file).
    let readme_mm = [18.0f32, 92.06, 64.1];
    for k in 0..3 {
        assert!((emm[k] - readme_mm[k]).abs() < 0.06, "mm extent {emm:?}");
        assert!((em[k] * 1000.0 - emm[k]).abs() < 0.1, "{em:?} vs {emm:?}");
    }
    let b = m.bounds().unwrap();
    // README: 0..0.018, 0..0.092, 0.0003..0.0644 m (rounded to 0.1 mm).
    let (lo, hi) = ([0.0f32, 0.0, 0.0003], [0.018f32, 0.092, 0.0644]);
    for k in 0..3 {
        assert!((b.min[k] - lo[k]).abs() < 1e-4, "{b:?}");
        assert!((b.max[k] - hi[k]).abs() < 1e-4, "{b:?}");
    }
    // Watertight: every undirected edge is shared by exactly two triangles.
    for mesh in [&m, &mm] {
        let mut edges: HashMap<(u32, u32), usize> = HashMap::new();
        for t in &mesh.triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                *edges.entry((a.min(b), a.max(b))).or_default() += 1;
            }
        }
        assert!(edges.values().all(|&n| n == 2), "mesh not watertight");
    }
}

#[test]
fn cad_mesh_survives_ply_stl_and_obj_round_trips() {
    let Some(data) = data_dir() else { return };
    let m = partloc_io::read_mesh(data.join("clouds/models/relay_cad_mesh_m.ply")).unwrap();
    use partloc_io::ply::{PlyEncoding, mesh_to_ply_bytes, parse_ply};
    for enc in [
        PlyEncoding::Ascii,
        PlyEncoding::BinaryLittleEndian,
        PlyEncoding::BinaryBigEndian,
    ] {
        let back = parse_ply(&mesh_to_ply_bytes(&m, enc).unwrap()).unwrap();
        assert_eq!(back.mesh.unwrap(), m, "{enc:?}");
    }
    let obj = partloc_io::obj::parse_obj(&partloc_io::obj::to_obj_bytes(&m).unwrap()).unwrap();
    assert_eq!(obj, m);
    // STL re-indexes by first appearance; the CAD mesh has no duplicate vertex positions, so the
    // vertex count survives.
    let stl = partloc_io::stl::parse_stl(&partloc_io::stl::to_stl_bytes(&m).unwrap()).unwrap();
    assert_eq!(stl.vertices.len(), m.vertices.len());
    assert_eq!(stl.triangles.len(), m.triangles.len());
    assert!((stl.area() - m.area()).abs() < 1e-9);
}

#[test]
fn dispatcher_reads_every_cloud() {
    let Some(data) = data_dir() else { return };
    let mut files = Vec::new();
    files_with_extension(&data.join("clouds/models"), "pcd", &mut files);
    files_with_extension(&data.join("clouds/d415_templates"), "ply", &mut files);
    for p in &files {
        assert!(!partloc_io::read_cloud(p).unwrap().is_empty());
    }
}

#[test]
fn pcd_values_match_a_naive_decoding() {
    let Some(data) = data_dir() else { return };
    // Binary: x y z F4 records straight after the DATA line.
    let p = data.join("clouds/d415_x_sweep/scene_0_base_link.pcd");
    let bytes = std::fs::read(&p).unwrap();
    let start = bytes
        .windows(12)
        .position(|w| w == b"DATA binary\n")
        .unwrap()
        + 12;
    let naive: Vec<[f32; 3]> = bytes[start..]
        .chunks_exact(12)
        .map(|r| {
            let f = |o: usize| f32::from_le_bytes(r[o..o + 4].try_into().unwrap());
            [f(0), f(4), f(8)]
        })
        .collect();
    let c = partloc_io::pcd::read_pcd(&p).unwrap();
    assert_eq!(c.len(), naive.len());
    assert!(
        c.points
            .iter()
            .zip(&naive)
            .all(|(a, b)| [a.x, a.y, a.z] == *b)
    );
    // ASCII: the text of the lines after the DATA line.
    let p = data.join("clouds/astra_scene/scene_1_object.pcd");
    let text = std::fs::read_to_string(&p).unwrap();
    let body = text.split("DATA ascii\n").nth(1).unwrap();
    let naive: Vec<[f32; 3]> = body
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let v: Vec<f32> = l.split_whitespace().map(|t| t.parse().unwrap()).collect();
            [v[0], v[1], v[2]]
        })
        .collect();
    let c = partloc_io::pcd::read_pcd(&p).unwrap();
    assert_eq!(c.len(), naive.len());
    assert!(
        c.points
            .iter()
            .zip(&naive)
            .all(|(a, b)| [a.x, a.y, a.z] == *b)
    );
}
