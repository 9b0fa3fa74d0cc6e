//! PNG and JPEG decoding (png and zune-jpeg behind partloc's size checks): must never panic;
//! a decoded image must hold width x height pixels.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(img) = partloc_io::image::decode_image(data) {
        let (w, h) = (img.width(), img.height());
        assert_eq!(img.into_rgb().data.len(), w * h);
    }
});
