//! The crate's error type.

use thiserror::Error;

/// Everything that can go wrong on user input.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum StereoTsdfError {
    /// An image buffer does not hold `width * height` samples.
    #[error("image buffer holds {len} samples, expected {width}x{height} = {}", width * height)]
    BufferSize {
        /// Declared width.
        width: usize,
        /// Declared height.
        height: usize,
        /// Samples actually given.
        len: usize,
    },
    /// Two images that must match have different sizes.
    #[error("image sizes differ: {left:?} vs {right:?}")]
    SizeMismatch {
        /// (width, height) of the first image.
        left: (usize, usize),
        /// (width, height) of the second image.
        right: (usize, usize),
    },
    /// An image is too small for the algorithm.
    #[error("image {width}x{height} is too small (at least {min}x{min} needed)")]
    ImageTooSmall {
        /// Width.
        width: usize,
        /// Height.
        height: usize,
        /// Minimal side length.
        min: usize,
    },
    /// The disparity search range is empty or does not fit the image.
    #[error("disparity range [{min}, {max}] is invalid for an image {width} pixels wide")]
    DisparityRange {
        /// Minimal disparity.
        min: i32,
        /// Maximal disparity.
        max: i32,
        /// Image width.
        width: usize,
    },
    /// A parameter is out of its admissible range (NaN, Inf, negative, ...).
    #[error("parameter `{name}` = {value} is invalid: {reason}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// The offending value.
        value: f64,
        /// What is expected.
        reason: &'static str,
    },
    /// A pose or point is not finite.
    #[error("non-finite {what}")]
    NonFinite {
        /// What was not finite.
        what: &'static str,
    },
    /// Reading or writing a file failed.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: String,
        /// The reason.
        message: String,
    },
    /// A PFM file is malformed.
    #[error("malformed PFM: {0}")]
    Pfm(String),
}

/// Shorthand result type.
pub type Result<T> = std::result::Result<T, StereoTsdfError>;

/// Checks that a parameter is finite and strictly positive.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(StereoTsdfError::InvalidParameter {
            name,
            value,
            reason: "must be finite and > 0",
        })
    }
}
