//! PNG and JPEG images to and from core image types.
//!
//! Decoding keeps what the file holds ([`DecodedImage`]); [`read_rgb`], [`read_gray`] and
//! [`read_depth_png`] convert to the type the caller needs. Alpha channels are dropped (not
//! composited); 16-bit colour is reduced to 8 bits by keeping the high byte; colour becomes grey
//! with [`RgbImage::to_gray`] (BT.601 luma). The format is chosen by the file's magic bytes, not
//! by its extension.

use std::io::Cursor;
use std::path::Path;

use partloc_core::image::{DepthImage, GrayImage, Image, RgbImage};

use crate::error::{Error, FormatError, Result, in_file, read_file, write_file};

/// Decoded pixel buffers larger than this are refused (a corrupt header must not make us
/// allocate gigabytes).
const MAX_DECODED_BYTES: usize = 1 << 30;

/// An image as stored in the file.
#[derive(Debug, Clone, PartialEq)]
pub enum DecodedImage {
    /// 8-bit grey (also low-bit-depth grey, expanded, and grey with alpha, alpha dropped).
    Gray(GrayImage),
    /// 16-bit grey (depth images), alpha dropped.
    Gray16(DepthImage),
    /// 8-bit colour (also palette, RGBA and 16-bit colour, reduced).
    Rgb(RgbImage),
}

impl DecodedImage {
    /// Columns.
    pub fn width(&self) -> usize {
        match self {
            DecodedImage::Gray(i) => i.width,
            DecodedImage::Gray16(i) => i.width,
            DecodedImage::Rgb(i) => i.width,
        }
    }

    /// Rows.
    pub fn height(&self) -> usize {
        match self {
            DecodedImage::Gray(i) => i.height,
            DecodedImage::Gray16(i) => i.height,
            DecodedImage::Rgb(i) => i.height,
        }
    }

    /// 8-bit grey: colour through BT.601 luma, 16-bit grey by its high byte.
    pub fn into_gray(self) -> GrayImage {
        match self {
            DecodedImage::Gray(i) => i,
            DecodedImage::Gray16(i) => map_image(&i, |v| (v >> 8) as u8),
            DecodedImage::Rgb(i) => i.to_gray(),
        }
    }

    /// 8-bit RGB: grey is replicated into the three channels.
    pub fn into_rgb(self) -> RgbImage {
        match self {
            DecodedImage::Gray(i) => map_image(&i, |v| [v, v, v]),
            DecodedImage::Gray16(i) => map_image(&i, |v| {
                let g = (v >> 8) as u8;
                [g, g, g]
            }),
            DecodedImage::Rgb(i) => i,
        }
    }
}

fn map_image<T: Copy, U>(img: &Image<T>, f: impl Fn(T) -> U) -> Image<U> {
    Image {
        width: img.width,
        height: img.height,
        data: img.data.iter().map(|&v| f(v)).collect(),
    }
}

/// The PNG signature.
const PNG_MAGIC: &[u8] = &[0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];

/// Decodes a PNG (8- or 16-bit; grey, grey-alpha, RGB, RGBA or palette; interlaced or not).
pub fn decode_png(bytes: &[u8]) -> Result<DecodedImage, FormatError> {
    let err = |m: String| FormatError::new("PNG", m);
    let mut decoder = png::Decoder::new(Cursor::new(bytes));
    // EXPAND: palette to RGB(A), 1/2/4-bit grey to 8 bits, tRNS to alpha. 16 bits are kept so
    // that depth images survive; colour is reduced below.
    decoder.set_transformations(png::Transformations::EXPAND);
    let mut reader = decoder.read_info().map_err(|e| err(e.to_string()))?;
    let size = reader
        .output_buffer_size()
        .filter(|&s| s <= MAX_DECODED_BYTES)
        .ok_or_else(|| {
            let (w, h) = reader.info().size();
            err(format!("image of {w} x {h} pixels is too large"))
        })?;
    let mut buf = vec![0u8; size];
    let frame = reader
        .next_frame(&mut buf)
        .map_err(|e| err(e.to_string()))?;
    let (width, height) = (frame.width as usize, frame.height as usize);
    let channels = match frame.color_type {
        png::ColorType::Grayscale => 1,
        png::ColorType::GrayscaleAlpha => 2,
        png::ColorType::Rgb => 3,
        png::ColorType::Rgba => 4,
        png::ColorType::Indexed => {
            return Err(err("palette was not expanded".into()));
        }
    };
    let bytes_per_sample = match frame.bit_depth {
        png::BitDepth::Eight => 1,
        png::BitDepth::Sixteen => 2,
        other => {
            return Err(err(format!(
                "unexpected bit depth {other:?} after expansion"
            )));
        }
    };
    let pixel_bytes = channels * bytes_per_sample;
    let pixels = width
        .checked_mul(height)
        .ok_or_else(|| err("image size overflows".into()))?;
    let needed = pixels
        .checked_mul(pixel_bytes)
        .ok_or_else(|| err("image size overflows".into()))?;
    // Rows are packed without padding at 8 and 16 bits per sample.
    if frame.line_size != width * pixel_bytes || buf.len() < needed {
        return Err(err(format!(
            "decoded buffer of {} bytes does not hold {width} x {height} pixels",
            buf.len()
        )));
    }
    let data = &buf[..needed];
    let img = match (channels, bytes_per_sample) {
        (1 | 2, 1) => DecodedImage::Gray(Image {
            width,
            height,
            data: data.chunks_exact(pixel_bytes).map(|p| p[0]).collect(),
        }),
        (1 | 2, _) => DecodedImage::Gray16(Image {
            width,
            height,
            data: data
                .chunks_exact(pixel_bytes)
                .map(|p| u16::from_be_bytes([p[0], p[1]]))
                .collect(),
        }),
        (_, b) => DecodedImage::Rgb(Image {
            width,
            height,
            // PNG samples are big-endian: the high byte of a 16-bit sample comes first.
            data: data
                .chunks_exact(pixel_bytes)
                .map(|p| [p[0], p[b], p[2 * b]])
                .collect(),
        }),
    };
    Ok(img)
}

/// Decodes a baseline or progressive JPEG (grey or colour) with zune-jpeg.
pub fn decode_jpeg(bytes: &[u8]) -> Result<DecodedImage, FormatError> {
    use zune_jpeg::zune_core::colorspace::ColorSpace;
    use zune_jpeg::zune_core::options::DecoderOptions;
    let err = |m: String| FormatError::new("JPEG", m);
    let mut probe = zune_jpeg::JpegDecoder::new(bytes);
    probe.decode_headers().map_err(|e| err(e.to_string()))?;
    let gray_input = matches!(
        probe.get_input_colorspace(),
        Some(ColorSpace::Luma | ColorSpace::LumaA)
    );
    let out = if gray_input {
        ColorSpace::Luma
    } else {
        ColorSpace::RGB
    };
    let opts = DecoderOptions::default().jpeg_set_out_colorspace(out);
    let mut decoder = zune_jpeg::JpegDecoder::new_with_options(bytes, opts);
    decoder.decode_headers().map_err(|e| err(e.to_string()))?;
    let (width, height) = decoder
        .dimensions()
        .ok_or_else(|| err("no image dimensions".into()))?;
    let size = decoder
        .output_buffer_size()
        .filter(|&s| s <= MAX_DECODED_BYTES)
        .ok_or_else(|| err(format!("image of {width} x {height} pixels is too large")))?;
    let mut buf = vec![0u8; size];
    decoder
        .decode_into(&mut buf)
        .map_err(|e| err(e.to_string()))?;
    let channels = if gray_input { 1 } else { 3 };
    let pixels = width * height;
    if buf.len() < pixels * channels {
        return Err(err(format!(
            "decoded buffer of {} bytes does not hold {width} x {height} pixels",
            buf.len()
        )));
    }
    let data = &buf[..pixels * channels];
    Ok(if gray_input {
        DecodedImage::Gray(Image {
            width,
            height,
            data: data.to_vec(),
        })
    } else {
        DecodedImage::Rgb(Image {
            width,
            height,
            data: data.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect(),
        })
    })
}

/// Decodes a PNG or JPEG, recognised by its magic bytes.
pub fn decode_image(bytes: &[u8]) -> Result<DecodedImage, FormatError> {
    if bytes.starts_with(PNG_MAGIC) {
        decode_png(bytes)
    } else if bytes.starts_with(&[0xff, 0xd8]) {
        decode_jpeg(bytes)
    } else {
        Err(FormatError::new(
            "image",
            "neither a PNG nor a JPEG (unknown magic bytes)",
        ))
    }
}

/// Reads a PNG or JPEG file as stored.
pub fn read_image(path: impl AsRef<Path>) -> Result<DecodedImage> {
    let path = path.as_ref();
    let bytes = read_file(path)?;
    in_file(path, decode_image(&bytes))
}

/// Reads a PNG or JPEG file as 8-bit RGB (grey replicated).
pub fn read_rgb(path: impl AsRef<Path>) -> Result<RgbImage> {
    read_image(path).map(DecodedImage::into_rgb)
}

/// Reads a PNG or JPEG file as 8-bit grey (colour through BT.601 luma).
pub fn read_gray(path: impl AsRef<Path>) -> Result<GrayImage> {
    read_image(path).map(DecodedImage::into_gray)
}

/// Reads a 16-bit grey PNG depth image (raw sensor units); any other kind of image is an error.
pub fn read_depth_png(path: impl AsRef<Path>) -> Result<DepthImage> {
    let path = path.as_ref();
    let bytes = read_file(path)?;
    let decoded = in_file(path, decode_png(&bytes))?;
    match decoded {
        DecodedImage::Gray16(d) => Ok(d),
        other => Err(Error::Format {
            path: path.to_path_buf(),
            source: FormatError::new(
                "PNG",
                format!(
                    "a depth image must be 16-bit grey, this is {}",
                    match other {
                        DecodedImage::Gray(_) => "8-bit grey",
                        _ => "colour",
                    }
                ),
            ),
        }),
    }
}

/// Checks the image shape before encoding and returns `(width, height)` as PNG wants them.
fn png_size<T>(img: &Image<T>) -> Result<(u32, u32), FormatError> {
    let err = |m: String| FormatError::new("PNG", m);
    if img.width == 0 || img.height == 0 {
        return Err(err(format!(
            "cannot encode an empty {} x {} image",
            img.width, img.height
        )));
    }
    if img.width.checked_mul(img.height) != Some(img.data.len()) {
        return Err(err(format!(
            "image of {} x {} has {} pixels",
            img.width,
            img.height,
            img.data.len()
        )));
    }
    let w = u32::try_from(img.width).map_err(|_| err("width exceeds 2^32".into()))?;
    let h = u32::try_from(img.height).map_err(|_| err("height exceeds 2^32".into()))?;
    Ok((w, h))
}

fn encode_png_raw(
    width: u32,
    height: u32,
    color: png::ColorType,
    depth: png::BitDepth,
    data: &[u8],
) -> Result<Vec<u8>, FormatError> {
    let err = |e: png::EncodingError| FormatError::new("PNG", e.to_string());
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, width, height);
        enc.set_color(color);
        enc.set_depth(depth);
        let mut writer = enc.write_header().map_err(err)?;
        writer.write_image_data(data).map_err(err)?;
        writer.finish().map_err(err)?;
    }
    Ok(out)
}

/// Encodes an 8-bit RGB PNG.
pub fn encode_png_rgb(img: &RgbImage) -> Result<Vec<u8>, FormatError> {
    let (w, h) = png_size(img)?;
    let data: Vec<u8> = img.data.iter().flatten().copied().collect();
    encode_png_raw(w, h, png::ColorType::Rgb, png::BitDepth::Eight, &data)
}

/// Encodes an 8-bit grey PNG.
pub fn encode_png_gray(img: &GrayImage) -> Result<Vec<u8>, FormatError> {
    let (w, h) = png_size(img)?;
    encode_png_raw(
        w,
        h,
        png::ColorType::Grayscale,
        png::BitDepth::Eight,
        &img.data,
    )
}

/// Encodes a 16-bit grey PNG (depth image).
pub fn encode_depth_png(img: &DepthImage) -> Result<Vec<u8>, FormatError> {
    let (w, h) = png_size(img)?;
    let data: Vec<u8> = img.data.iter().flat_map(|v| v.to_be_bytes()).collect();
    encode_png_raw(
        w,
        h,
        png::ColorType::Grayscale,
        png::BitDepth::Sixteen,
        &data,
    )
}

/// Writes an 8-bit RGB PNG file.
pub fn write_png_rgb(path: impl AsRef<Path>, img: &RgbImage) -> Result<()> {
    let path = path.as_ref();
    let bytes = in_file(path, encode_png_rgb(img))?;
    write_file(path, &bytes)
}

/// Writes an 8-bit grey PNG file.
pub fn write_png_gray(path: impl AsRef<Path>, img: &GrayImage) -> Result<()> {
    let path = path.as_ref();
    let bytes = in_file(path, encode_png_gray(img))?;
    write_file(path, &bytes)
}

/// Writes a 16-bit grey PNG depth file.
pub fn write_depth_png(path: impl AsRef<Path>, img: &DepthImage) -> Result<()> {
    let path = path.as_ref();
    let bytes = in_file(path, encode_depth_png(img))?;
    write_file(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rgb_test_image() -> RgbImage {
        let mut img = RgbImage::new(7, 5);
        for y in 0..5 {
            for x in 0..7 {
                img.set(x, y, [(x * 30) as u8, (y * 50) as u8, (x * y) as u8]);
            }
        }
        img
    }

    #[test]
    fn png_round_trips() {
        let rgb = rgb_test_image();
        let back = decode_png(&encode_png_rgb(&rgb).unwrap()).unwrap();
        assert_eq!(back, DecodedImage::Rgb(rgb.clone()));

        let gray = rgb.to_gray();
        let back = decode_png(&encode_png_gray(&gray).unwrap()).unwrap();
        assert_eq!(back, DecodedImage::Gray(gray));

        let mut depth = DepthImage::new(3, 2);
        depth.data = vec![0, 1, 255, 256, 40000, 65535];
        let back = decode_png(&encode_depth_png(&depth).unwrap()).unwrap();
        assert_eq!(back, DecodedImage::Gray16(depth));
    }

    #[test]
    fn rgba_palette_and_16_bit_colour_are_reduced() {
        // RGBA: alpha dropped.
        let rgba = [10u8, 20, 30, 40, 50, 60, 70, 80];
        let bytes =
            encode_png_raw(2, 1, png::ColorType::Rgba, png::BitDepth::Eight, &rgba).unwrap();
        let img = decode_png(&bytes).unwrap().into_rgb();
        assert_eq!(img.data, vec![[10, 20, 30], [50, 60, 70]]);

        // 16-bit RGB: high bytes kept.
        let rgb16 = [1u8, 2, 3, 4, 5, 6];
        let bytes =
            encode_png_raw(1, 1, png::ColorType::Rgb, png::BitDepth::Sixteen, &rgb16).unwrap();
        assert_eq!(decode_png(&bytes).unwrap().into_rgb().data, vec![[1, 3, 5]]);

        // Palette: indices expanded.
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, 3, 1);
            enc.set_color(png::ColorType::Indexed);
            enc.set_depth(png::BitDepth::Eight);
            enc.set_palette(vec![255u8, 0, 0, 0, 255, 0, 0, 0, 255]);
            let mut w = enc.write_header().unwrap();
            w.write_image_data(&[2, 0, 1]).unwrap();
            w.finish().unwrap();
        }
        assert_eq!(
            decode_png(&out).unwrap().into_rgb().data,
            vec![[0, 0, 255], [255, 0, 0], [0, 255, 0]]
        );

        // Grey-alpha: grey kept.
        let ga = [100u8, 7, 200, 9];
        let bytes = encode_png_raw(
            2,
            1,
            png::ColorType::GrayscaleAlpha,
            png::BitDepth::Eight,
            &ga,
        )
        .unwrap();
        assert_eq!(decode_png(&bytes).unwrap().into_gray().data, vec![100, 200]);
    }

    #[test]
    fn colour_to_gray_uses_luma() {
        let img = decode_png(&encode_png_rgb(&rgb_test_image()).unwrap()).unwrap();
        assert_eq!(img.into_gray(), rgb_test_image().to_gray());
    }

    #[test]
    fn garbage_is_an_error() {
        assert!(decode_png(b"\x89PNG\r\n\x1a\nthis is not a png").is_err());
        assert!(decode_jpeg(&[0xff, 0xd8, 0xff, 0x00, 1, 2, 3]).is_err());
        assert!(decode_image(b"GIF89a").is_err());
        assert!(decode_image(&[]).is_err());
    }

    #[test]
    fn truncated_png_is_an_error() {
        let bytes = encode_png_rgb(&rgb_test_image()).unwrap();
        for cut in [8, 20, 33, bytes.len() / 2, bytes.len() - 13] {
            assert!(decode_png(&bytes[..cut]).is_err(), "cut at {cut}");
        }
    }

    #[test]
    fn encoding_checks_shape() {
        let bad = RgbImage {
            width: 3,
            height: 3,
            data: vec![[0; 3]; 8],
        };
        assert!(encode_png_rgb(&bad).is_err());
        assert!(encode_png_gray(&GrayImage::new(0, 4)).is_err());
    }

    #[test]
    fn depth_reader_rejects_8_bit() {
        let dir = std::env::temp_dir().join(format!("partloc-io-img-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p8 = dir.join("gray8.png");
        write_png_gray(&p8, &rgb_test_image().to_gray()).unwrap();
        let e = read_depth_png(&p8).unwrap_err().to_string();
        assert!(e.contains("gray8.png") && e.contains("16-bit"), "{e}");
        let p16 = dir.join("depth.png");
        let mut depth = DepthImage::new(4, 3);
        depth.data[5] = 1234;
        write_depth_png(&p16, &depth).unwrap();
        assert_eq!(read_depth_png(&p16).unwrap(), depth);
        assert!(read_rgb(dir.join("missing.png")).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
