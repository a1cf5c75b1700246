//! The one error type of the crate.

/// Why a global alignment could not be computed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GlobalError {
    /// An image has a zero dimension.
    #[error("the {image} image is empty ({width}x{height})")]
    EmptyImage {
        /// `"reference"` or `"live"`.
        image: &'static str,
        /// Its width.
        width: u32,
        /// Its height.
        height: u32,
    },
    /// The two images differ in size.
    #[error(
        "reference {ref_width}x{ref_height} and live {live_width}x{live_height} differ in size"
    )]
    SizeMismatch {
        /// Reference width.
        ref_width: u32,
        /// Reference height.
        ref_height: u32,
        /// Live width.
        live_width: u32,
        /// Live height.
        live_height: u32,
    },
    /// The images (or their downsampled working copies) are too small for
    /// a meaningful correlation.
    #[error("{width}x{height} is too small: each side needs at least {min_side} pixels")]
    TooSmall {
        /// Width of the offending image.
        width: u32,
        /// Height of the offending image.
        height: u32,
        /// The smallest side accepted.
        min_side: u32,
    },
    /// A sample is NaN or infinite.
    #[error("the {image} image has a non-finite sample at ({x}, {y})")]
    NonFinite {
        /// `"reference"` or `"live"`.
        image: &'static str,
        /// Column of the first offending sample.
        x: u32,
        /// Row of the first offending sample.
        y: u32,
    },
    /// A configuration value is out of its range.
    #[error("config field {field} = {value} is out of range ({expected})")]
    InvalidConfig {
        /// The field's name.
        field: &'static str,
        /// Its value.
        value: f64,
        /// The accepted range, in words.
        expected: &'static str,
    },
    /// The FFT library refused a buffer (an internal bug, reported rather
    /// than panicking).
    #[error("FFT of length {len} failed: {detail}")]
    Fft {
        /// The transform length.
        len: usize,
        /// The library's message.
        detail: String,
    },
}
