//! Reads every cloud and mesh of the shared data set and checks the documented counts.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use partloc_core::PointCloud;

fn data_dir() -> Option<PathBuf> {
    let p = std::env::var_os("PARTLOC_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"));
    if p.is_dir() {
        return Some(p);
    }
    if std::env::var_os("CI").is_some() {
        panic!("PARTLOC_DATA folder {} missing", p.display());
    }
    eprintln!("skipping: shared data not found at {}", p.display());
    None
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
