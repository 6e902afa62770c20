//! Row-major single-channel images and PNG input/output.

use crate::error::{Result, StereoTsdfError};

/// A row-major single-channel image: sample `(u, v)` is `data[v * width + u]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Image<T> {
    width: usize,
    height: usize,
    data: Vec<T>,
}

/// 8-bit grayscale image.
pub type GrayImage = Image<u8>;

impl<T: Copy> Image<T> {
    /// An image filled with `value`.
    pub fn filled(width: usize, height: usize, value: T) -> Self {
        Self {
            width,
            height,
            data: vec![value; width * height],
        }
    }

    /// Wraps a row-major buffer; fails when `data.len() != width * height`.
    pub fn from_vec(width: usize, height: usize, data: Vec<T>) -> Result<Self> {
        if data.len() != width * height {
            return Err(StereoTsdfError::BufferSize {
                width,
                height,
                len: data.len(),
            });
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// `(width, height)`.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// The row-major samples.
    pub fn data(&self) -> &[T] {
        &self.data
    }

    /// The row-major samples, mutable.
    pub fn data_mut(&mut self) -> &mut [T] {
        &mut self.data
    }

    /// Sample at `(u, v)`; panics when out of bounds (internal indexing helper).
    #[inline]
    pub fn at(&self, u: usize, v: usize) -> T {
        self.data[v * self.width + u]
    }

    /// Sample at `(u, v)` or `None` outside the image.
    #[inline]
    pub fn get(&self, u: usize, v: usize) -> Option<T> {
        (u < self.width && v < self.height).then(|| self.data[v * self.width + u])
    }

    /// Sets sample `(u, v)`.
    #[inline]
    pub fn set(&mut self, u: usize, v: usize, value: T) {
        self.data[v * self.width + u] = value;
    }

    /// Resizes (contents unspecified afterwards, filled with `value` where new).
    pub(crate) fn resize(&mut self, width: usize, height: usize, value: T) {
        self.width = width;
        self.height = height;
        self.data.clear();
        self.data.resize(width * height, value);
    }

    /// Takes `data` (`width * height` samples, row-major) as the image's samples and leaves
    /// the previous buffer in `data` (a swap, no copy).
    pub(crate) fn swap_data(&mut self, width: usize, height: usize, data: &mut Vec<T>) {
        debug_assert_eq!(data.len(), width * height);
        self.width = width;
        self.height = height;
        std::mem::swap(&mut self.data, data);
    }

    /// Consumes the image and returns its buffer.
    pub fn into_vec(self) -> Vec<T> {
        self.data
    }
}

impl GrayImage {
    /// Converts a float image (0 = black, 1 = white unless `scale` says otherwise) to 8 bits,
    /// `round(clamp(x * scale, 0, 255))`; NaN maps to 0.
    pub fn from_f32(width: usize, height: usize, data: &[f32], scale: f32) -> Result<Self> {
        if data.len() != width * height {
            return Err(StereoTsdfError::BufferSize {
                width,
                height,
                len: data.len(),
            });
        }
        let data = data
            .iter()
            .map(|&x| {
                let y = x * scale;
                if y.is_nan() {
                    0
                } else {
                    y.clamp(0.0, 255.0).round() as u8
                }
            })
            .collect();
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// Loads a PNG (any colour type; converted to 8-bit luma).
    pub fn load_png(path: impl AsRef<std::path::Path>) -> Result<Self> {
        let path = path.as_ref();
        let img = image::open(path).map_err(|e| StereoTsdfError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        let luma = img.to_luma8();
        let (w, h) = (luma.width() as usize, luma.height() as usize);
        Self::from_vec(w, h, luma.into_raw())
    }

    /// Saves as an 8-bit grayscale PNG.
    pub fn save_png(&self, path: impl AsRef<std::path::Path>) -> Result<()> {
        let path = path.as_ref();
        image::save_buffer(
            path,
            &self.data,
            self.width as u32,
            self.height as u32,
            image::ExtendedColorType::L8,
        )
        .map_err(|e| StereoTsdfError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })
    }
}
