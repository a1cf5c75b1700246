//! The crate's one error type.

/// Everything that can go wrong in this crate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum EntropyError {
    /// An image with a zero dimension.
    #[error("image is empty ({width}x{height})")]
    EmptyImage {
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
    },
    /// A sample buffer whose length is not width × height.
    #[error("sample buffer holds {actual} values, expected {expected}")]
    SizeMismatch {
        /// width × height.
        expected: usize,
        /// Length given.
        actual: usize,
    },
    /// A NaN or infinite sample.
    #[error("non-finite sample at pixel ({x}, {y})")]
    NonFinite {
        /// Column.
        x: u32,
        /// Row.
        y: u32,
    },
}
