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
    /// A block with a zero side.
    #[error("{what} {block_w}x{block_h} has a zero side")]
    ZeroBlock {
        /// Which block ("entropy block", "contrast block").
        what: &'static str,
        /// Block width (columns).
        block_w: usize,
        /// Block height (rows).
        block_h: usize,
    },
    /// A stride of zero, or larger than the block along that axis.
    #[error(
        "{what} stride {stride_x}x{stride_y} must be at least 1 and at most the block {block_w}x{block_h}"
    )]
    InvalidStride {
        /// Which block.
        what: &'static str,
        /// Stride along x.
        stride_x: usize,
        /// Stride along y.
        stride_y: usize,
        /// Block width.
        block_w: usize,
        /// Block height.
        block_h: usize,
    },
    /// An entropy block of a single pixel: its entropy is 0/0.
    #[error("{what} {block_w}x{block_h} must hold at least 2 pixels to have an entropy")]
    SinglePixelBlock {
        /// Which block.
        what: &'static str,
        /// Block width.
        block_w: usize,
        /// Block height.
        block_h: usize,
    },
    /// A block that does not fit in the plane it is applied to.
    #[error("{what} {block_w}x{block_h} does not fit in a {width}x{height} image")]
    BlockTooLarge {
        /// Which block.
        what: &'static str,
        /// Block width.
        block_w: usize,
        /// Block height.
        block_h: usize,
        /// Width of the plane the block is applied to.
        width: usize,
        /// Height of the plane the block is applied to.
        height: usize,
    },
    /// A threshold outside [0, 1], or NaN.
    #[error("threshold {threshold} is outside [0, 1]")]
    ThresholdOutOfRange {
        /// The threshold given.
        threshold: f32,
    },
    /// A CEI contrast floor that is negative, above 1 or NaN.
    #[error("contrast floor {floor} is outside [0, 1] (a fraction of the image's half-range)")]
    ContrastFloorOutOfRange {
        /// The floor given.
        floor: f32,
    },
    /// A histogram with too few or too many bins.
    #[error("histogram bins {bins} outside the supported range {min}..={max}")]
    BinsOutOfRange {
        /// Bins given.
        bins: usize,
        /// Smallest supported count.
        min: usize,
        /// Largest supported count.
        max: usize,
    },
    /// A negative sample where the model needs non-negative values (the
    /// proportional model reads samples as masses).
    #[error(
        "negative sample {value} at pixel ({x}, {y}); the proportional model needs non-negative values"
    )]
    NegativeInput {
        /// Column.
        x: u32,
        /// Row.
        y: u32,
        /// The sample.
        value: f32,
    },
    /// A gradient-magnitude normalisation radius of zero.
    #[error("gradient normalisation radius must be at least 1, got {radius}")]
    ZeroRadius {
        /// The radius given.
        radius: usize,
    },
}
