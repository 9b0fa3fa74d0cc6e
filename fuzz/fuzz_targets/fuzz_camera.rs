//! Camera files (ROS camera_info YAML, OpenCV YAML, partloc / Open3D / BOP JSON): must never
//! panic; a parsed camera must be valid.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    if let Ok(camera) = partloc_io::camera_info::parse_camera(&text) {
        assert!(camera.validate().is_ok());
    }
});
