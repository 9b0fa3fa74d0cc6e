//! PLY parser: must never panic; a parsed cloud and mesh must be consistent.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(ply) = partloc_io::ply::parse_ply(data) {
        assert!(ply.cloud.validate().is_ok());
        if let Some(mesh) = ply.mesh {
            assert!(mesh.validate().is_ok());
        }
    }
});
