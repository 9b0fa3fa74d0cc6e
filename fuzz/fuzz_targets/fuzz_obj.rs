//! OBJ parser: must never panic; a parsed mesh must be consistent.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(mesh) = partloc_io::obj::parse_obj(data) {
        assert!(mesh.validate().is_ok());
    }
});
