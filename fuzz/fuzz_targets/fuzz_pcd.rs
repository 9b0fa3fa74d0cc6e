//! PCD parser: must never panic; a parsed cloud must be consistent.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(cloud) = partloc_io::pcd::parse_pcd(data) {
        assert!(cloud.validate().is_ok());
    }
    // The LZF decoder on its own, with the expected length taken from the first bytes.
    if data.len() >= 2 {
        let len = u16::from_le_bytes([data[0], data[1]]) as usize;
        let _ = partloc_io::pcd::lzf_decompress(&data[2..], len);
    }
});
