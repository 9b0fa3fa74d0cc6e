//! Raster images: 8-bit grey, 8-bit RGB and 16-bit depth, row-major, top-left origin.

/// A row-major image with `width * height` pixels of type `T`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Image<T> {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Pixels, row after row.
    pub data: Vec<T>,
}

/// 8-bit grey image.
pub type GrayImage = Image<u8>;
/// 8-bit RGB image.
pub type RgbImage = Image<[u8; 3]>;
/// 16-bit depth image (raw sensor units; multiply by a depth scale to get metres).
pub type DepthImage = Image<u16>;

impl<T: Copy + Default> Image<T> {
    /// An image filled with `T::default()`.
    pub fn new(width: usize, height: usize) -> Self {
        Image {
            width,
            height,
            data: vec![T::default(); width * height],
        }
    }

    /// Pixel at column `x`, row `y` (panics out of bounds, like slice indexing).
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> T {
        self.data[y * self.width + x]
    }

    /// Sets the pixel at column `x`, row `y`.
    #[inline]
    pub fn set(&mut self, x: usize, y: usize, v: T) {
        self.data[y * self.width + x] = v;
    }

    /// Pixel if inside the image.
    #[inline]
    pub fn get_checked(&self, x: i64, y: i64) -> Option<T> {
        (x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height)
            .then(|| self.get(x as usize, y as usize))
    }
}

impl RgbImage {
    /// Luma (ITU-R BT.601: 0.299 R + 0.587 G + 0.114 B), rounded.
    pub fn to_gray(&self) -> GrayImage {
        Image {
            width: self.width,
            height: self.height,
            data: self
                .data
                .iter()
                .map(|&[r, g, b]| {
                    ((299 * r as u32 + 587 * g as u32 + 114 * b as u32 + 500) / 1000) as u8
                })
                .collect(),
        }
    }
}
