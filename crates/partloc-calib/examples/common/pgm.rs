// Tiny binary-PGM reader for development examples (the images were converted with OpenCV).
#![allow(dead_code)]
pub fn read_pgm(path: &str) -> partloc_core::image::GrayImage {
    let b = std::fs::read(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let mut fields = Vec::new();
    let mut i = 0;
    while fields.len() < 4 {
        while b[i].is_ascii_whitespace() {
            i += 1;
        }
        let s = i;
        while !b[i].is_ascii_whitespace() {
            i += 1;
        }
        fields.push(String::from_utf8_lossy(&b[s..i]).to_string());
    }
    i += 1;
    let w: usize = fields[1].parse().unwrap();
    let h: usize = fields[2].parse().unwrap();
    partloc_core::image::GrayImage {
        width: w,
        height: h,
        data: b[i..i + w * h].to_vec(),
    }
}
