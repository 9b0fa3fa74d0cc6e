//! Reading and writing a full D415 scene cloud (~299 k points, binary PCD) from PARTLOC_DATA.
//! Skips (prints a notice) when the shared data is missing.
//!
//! `cargo bench -p partloc-io --bench io`
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::sync::LazyLock;

use divan::Bencher;
use partloc_core::PointCloud;
use partloc_io::pcd::{PcdEncoding, parse_pcd, to_pcd_bytes};

fn data_dir() -> Option<PathBuf> {
    let p = std::env::var_os("PARTLOC_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"));
    p.is_dir().then_some(p)
}

/// The scene file's bytes, and the cloud.
static SCENE: LazyLock<Option<(Vec<u8>, PointCloud)>> = LazyLock::new(|| {
    let path = data_dir()?.join("clouds/d415_x_sweep/scene_0_base_link.pcd");
    let bytes = std::fs::read(&path).ok()?;
    let cloud = parse_pcd(&bytes).unwrap();
    Some((bytes, cloud))
});

fn main() {
    if SCENE.is_none() {
        eprintln!("skipping benches: shared data (PARTLOC_DATA) not found");
        return;
    }
    divan::main();
}

#[divan::bench]
fn parse_binary_pcd(b: Bencher) {
    let (bytes, _) = SCENE.as_ref().unwrap();
    b.bench(|| parse_pcd(divan::black_box(bytes)).unwrap());
}

#[divan::bench(args = [PcdEncoding::Binary, PcdEncoding::BinaryCompressed, PcdEncoding::Ascii])]
fn encode_pcd(b: Bencher, enc: PcdEncoding) {
    let (_, cloud) = SCENE.as_ref().unwrap();
    b.bench(|| to_pcd_bytes(divan::black_box(cloud), enc).unwrap());
}

#[divan::bench(args = [PcdEncoding::BinaryCompressed, PcdEncoding::Ascii])]
fn parse_pcd_encoding(b: Bencher, enc: PcdEncoding) {
    let (_, cloud) = SCENE.as_ref().unwrap();
    let bytes = to_pcd_bytes(cloud, enc).unwrap();
    b.bench(|| parse_pcd(divan::black_box(&bytes)).unwrap());
}

#[divan::bench]
fn read_pcd_file(b: Bencher) {
    let path = data_dir()
        .unwrap()
        .join("clouds/d415_x_sweep/scene_0_base_link.pcd");
    b.bench(|| partloc_io::pcd::read_pcd(&path).unwrap());
}

#[divan::bench]
fn lzf_decompress_scene_columns(b: Bencher) {
    let (bytes, _) = SCENE.as_ref().unwrap();
    // The binary data of the scene as LZF input (x y z records, not columns; close enough).
    let header_end = bytes
        .windows(12)
        .position(|w| w == b"DATA binary\n")
        .unwrap()
        + 12;
    let raw = &bytes[header_end..];
    let packed = partloc_io::pcd::lzf_compress(raw);
    b.bench(|| partloc_io::pcd::lzf_decompress(divan::black_box(&packed), raw.len()).unwrap());
}
