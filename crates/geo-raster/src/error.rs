//! The crate's one error type.

use std::path::PathBuf;

/// Everything that can go wrong reading, checking or writing a raster.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GeoError {
    /// The file cannot be opened or created.
    #[error("cannot open {path}: {source}")]
    Open {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Reading or writing the stream failed.
    #[error("i/o: {0}")]
    Io(#[from] std::io::Error),
    /// The TIFF structure itself cannot be decoded or encoded (the `tiff`
    /// crate's message).
    #[error("tiff: {0}")]
    Tiff(#[from] tiff::TiffError),
    /// A GeoTIFF tag is present but unusable; `tag` is its GeoTIFF name.
    #[error("{tag}: {reason}")]
    BadTag {
        /// `ModelPixelScaleTag`, `ModelTiepointTag`, `ModelTransformationTag`
        /// or `GeoKeyDirectoryTag`.
        tag: &'static str,
        /// What is wrong, with the values.
        reason: String,
    },
    /// A band number outside `1..=bands`.
    #[error("band {band} does not exist: the file has {bands} band(s), numbered from 1")]
    BandOutOfRange {
        /// The band asked for (1-based).
        band: u16,
        /// Bands in the file.
        bands: u16,
    },
    /// Samples this crate does not read (16/64-bit float, 64-bit integers,
    /// bilevel or packed samples).
    #[error("unsupported sample format: {what}")]
    UnsupportedSampleFormat {
        /// The format, in words.
        what: String,
    },
    /// A transform parameter outside its domain (constructing a
    /// [`crate::GeoTransform`] by hand).
    #[error("invalid {field} = {value}: {reason}")]
    InvalidTransform {
        /// Which field.
        field: &'static str,
        /// The value given.
        value: f64,
        /// What it must be.
        reason: &'static str,
    },
    /// A raster whose size and data disagree, or bands of different shape
    /// or sample format given to one writer.
    #[error("raster shape: {reason}")]
    Shape {
        /// What disagrees.
        reason: String,
    },
}
