//! One band of a GeoTIFF with its georeference: read it, check it, write
//! it back. Pure Rust over the [`tiff`] crate (no GDAL, no own TIFF
//! parser); no reprojection.
//!
//! # What is read
//!
//! - **Pixels**: any band (numbered from 1, as GDAL does) of the file's
//!   first image, interleaved or band-sequential, strips or tiles, any
//!   compression `tiff` decodes (none, LZW, Deflate, PackBits, JPEG);
//!   8/16/32-bit unsigned and signed integers and 32/64-bit floats, held as
//!   `f32` ([`GeoRaster::data`], row-major, row 0 north) with the file's
//!   [`SampleFormat`] beside them.
//! - **Where**: a north-up [`GeoTransform`] from either GeoTIFF form —
//!   `ModelPixelScaleTag` (33550) + `ModelTiepointTag` (33922), or
//!   `ModelTransformationTag` (34264) — and the [`Crs`] by EPSG code from
//!   the `GeoKeyDirectoryTag` (34735): `ProjectedCSTypeGeoKey` (3072),
//!   else `GeographicTypeGeoKey` (2048); a user-defined system (32767)
//!   gives no code. `PixelIsPoint` rasters (`GTRasterTypeGeoKey` 2) are
//!   shifted by half a pixel to the corner convention, as GDAL does.
//! - **Checks**: a present tag that cannot be used is [`GeoError::BadTag`]
//!   naming it — zero, negative or non-finite pixel size, rotation or shear
//!   terms, NaN or infinite values, a wrong count, a tie point without a
//!   pixel scale (or the reverse), both forms at once, a malformed key
//!   directory. A file with none of the tags is a plain raster
//!   (`georef: None`).
//!
//! # What is written
//!
//! [`write()`] / [`write_bands`]: uncompressed, one strip per band plane,
//! the raster's sample format, its transform in the chosen [`TagForm`] and
//! its CRS in a GeoKey directory (`PixelIsArea`). Enough for round trips,
//! tests and small exports; not a general GeoTIFF writer (no compression,
//! no overviews, no nodata tag, no BigTIFF).
//!
//! # Examples
//!
//! ```
//! use geo_raster::{Crs, GeoRaster, GeoReference, GeoTransform, SampleFormat};
//!
//! // A 3 × 2 int16 raster of 30 m pixels in UTM zone 25 south (EPSG 32725).
//! let transform = GeoTransform::new(285_000.0, 9_120_000.0, 30.0, 30.0)?;
//! let georef = GeoReference { transform, crs: Some(Crs::Projected(32725)) };
//! let raster = GeoRaster::new(3, 2, vec![1.0, 2.0, 3.0, -4.0, 5.0, 6.0], SampleFormat::I16, Some(georef))?;
//!
//! let path = std::env::temp_dir().join(format!("geo-raster-doc-{}.tif", std::process::id()));
//! geo_raster::write(&path, &raster)?;
//! let back = geo_raster::read(&path, 1)?;
//! std::fs::remove_file(&path)?;
//! assert_eq!(back, raster);
//!
//! let georef = back.georef.ok_or("no georeference")?;
//! assert_eq!(georef.epsg(), Some(32725));
//! // the centre of pixel (col 1, row 1)
//! assert_eq!(georef.transform.pixel_to_map(1.5, 1.5), (285_045.0, 9_119_955.0));
//! assert_eq!(georef.transform.map_to_pixel(285_045.0, 9_119_955.0), (1.5, 1.5));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod error;
mod raster;
mod resample;
mod tags;
mod transform;
mod write;

pub use error::GeoError;
pub use raster::{
    GeoRaster, RasterInfo, SampleFormat, from_reader, info_from_reader, read, read_info,
};
pub use transform::{Crs, GeoReference, GeoTransform, MapBounds, SQUARE_TOLERANCE};
pub use write::{Interleave, TagForm, WriteOptions, to_writer, write, write_bands};
