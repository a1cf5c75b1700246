//! A small GeoTIFF writer: uncompressed, one strip per band plane, the
//! georeference in either GeoTIFF form.

use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::Path;

use tiff::encoder::{TiffEncoder, TiffKindStandard};
use tiff::tags::Tag;

use crate::tags::{
    KEY_GEOGRAPHIC_TYPE, KEY_MODEL_TYPE, KEY_PROJECTED_CS_TYPE, KEY_RASTER_TYPE,
    MODEL_TYPE_GEOGRAPHIC, MODEL_TYPE_PROJECTED, RASTER_PIXEL_IS_AREA,
};
use crate::{Crs, GeoError, GeoRaster, GeoReference, SampleFormat};

/// Which GeoTIFF tags carry the transform.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[non_exhaustive]
pub enum TagForm {
    /// `ModelPixelScaleTag` + one `ModelTiepointTag` at pixel corner (0, 0)
    /// (what most GeoTIFFs use).
    #[default]
    PixelScaleTiepoint,
    /// The 4 × 4 `ModelTransformationTag`.
    Transformation,
}

/// How several bands are laid out.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[non_exhaustive]
pub enum Interleave {
    /// Samples of one pixel together (`PlanarConfiguration` 1).
    #[default]
    Chunky,
    /// One plane per band (`PlanarConfiguration` 2).
    Planar,
}

/// Options of [`write_bands`] / [`to_writer`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WriteOptions {
    /// The transform's tag form.
    pub tag_form: TagForm,
    /// The band layout (irrelevant for one band).
    pub interleave: Interleave,
}

/// Writes `raster` as a one-band GeoTIFF at `path` in its
/// [`SampleFormat`] (integer formats round and saturate the `f32` values),
/// with its georeference as `ModelPixelScaleTag` + `ModelTiepointTag` and
/// its CRS in the GeoKey directory (`PixelIsArea`).
///
/// # Errors
/// [`GeoError::Open`] when the file cannot be created, [`GeoError::Shape`]
/// for a raster whose data and size disagree, [`GeoError::Tiff`] /
/// [`GeoError::Io`] for a failed write.
pub fn write(path: impl AsRef<Path>, raster: &GeoRaster) -> Result<(), GeoError> {
    write_bands(path, std::slice::from_ref(raster), &WriteOptions::default())
}

/// Writes `bands` (same size and sample format; the first band's
/// georeference) as one multi-band GeoTIFF.
///
/// # Errors
/// As [`write()`]; [`GeoError::Shape`] also for no bands or bands that differ.
pub fn write_bands(
    path: impl AsRef<Path>,
    bands: &[GeoRaster],
    options: &WriteOptions,
) -> Result<(), GeoError> {
    let path = path.as_ref();
    let file = File::create(path).map_err(|source| GeoError::Open {
        path: path.to_path_buf(),
        source,
    })?;
    let mut out = BufWriter::new(file);
    to_writer(&mut out, bands, options)?;
    out.flush()?;
    Ok(())
}

fn convert<T>(data: &[f32], f: impl Fn(f32) -> T) -> Vec<T> {
    data.iter().map(|&v| f(v)).collect()
}

#[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
fn write_plane<W: Write + Seek>(
    dir: &mut tiff::encoder::DirectoryEncoder<'_, W, TiffKindStandard>,
    sample: SampleFormat,
    data: &[f32],
) -> Result<u64, GeoError> {
    // `as` from f32 to an integer saturates (NaN → 0).
    Ok(match sample {
        SampleFormat::U8 => dir.write_data(&convert(data, |v| v.round() as u8)[..])?,
        SampleFormat::U16 => dir.write_data(&convert(data, |v| v.round() as u16)[..])?,
        SampleFormat::U32 => dir.write_data(&convert(data, |v| v.round() as u32)[..])?,
        SampleFormat::I8 => dir.write_data(&convert(data, |v| v.round() as i8)[..])?,
        SampleFormat::I16 => dir.write_data(&convert(data, |v| v.round() as i16)[..])?,
        SampleFormat::I32 => dir.write_data(&convert(data, |v| v.round() as i32)[..])?,
        SampleFormat::F32 => dir.write_data(data)?,
        SampleFormat::F64 => dir.write_data(&convert(data, f64::from)[..])?,
    })
}

/// TIFF `SampleFormat` codes.
fn sample_format_code(sample: SampleFormat) -> u16 {
    match sample {
        SampleFormat::U8 | SampleFormat::U16 | SampleFormat::U32 => 1,
        SampleFormat::I8 | SampleFormat::I16 | SampleFormat::I32 => 2,
        SampleFormat::F32 | SampleFormat::F64 => 3,
    }
}

/// The GeoKey directory of `georef` (version 1.1.0).
fn geo_keys(georef: &GeoReference) -> Vec<u16> {
    let mut keys: Vec<[u16; 4]> = Vec::new();
    match georef.crs {
        Some(Crs::Projected(code)) => {
            keys.push([KEY_MODEL_TYPE, 0, 1, MODEL_TYPE_PROJECTED]);
            keys.push([KEY_RASTER_TYPE, 0, 1, RASTER_PIXEL_IS_AREA]);
            keys.push([KEY_PROJECTED_CS_TYPE, 0, 1, code]);
        }
        Some(Crs::Geographic(code)) => {
            keys.push([KEY_MODEL_TYPE, 0, 1, MODEL_TYPE_GEOGRAPHIC]);
            keys.push([KEY_RASTER_TYPE, 0, 1, RASTER_PIXEL_IS_AREA]);
            keys.push([KEY_GEOGRAPHIC_TYPE, 0, 1, code]);
        }
        None => keys.push([KEY_RASTER_TYPE, 0, 1, RASTER_PIXEL_IS_AREA]),
    }
    let mut out = vec![1, 1, 0, keys.len() as u16];
    out.extend(keys.iter().flatten());
    out
}

/// As [`write_bands`], to any seekable stream.
///
/// # Errors
/// As [`write_bands`].
pub fn to_writer<W: Write + Seek>(
    writer: W,
    bands: &[GeoRaster],
    options: &WriteOptions,
) -> Result<(), GeoError> {
    let Some(first) = bands.first() else {
        return Err(GeoError::Shape {
            reason: "no bands to write".into(),
        });
    };
    for band in bands {
        band.check_shape()?;
        if (band.width, band.height, band.sample) != (first.width, first.height, first.sample) {
            return Err(GeoError::Shape {
                reason: format!(
                    "bands differ: {}x{} {:?} and {}x{} {:?}",
                    first.width, first.height, first.sample, band.width, band.height, band.sample
                ),
            });
        }
    }
    let n_bands = u16::try_from(bands.len()).map_err(|_| GeoError::Shape {
        reason: format!("{} bands (at most 65535)", bands.len()),
    })?;
    let sample = first.sample;
    let mut encoder = TiffEncoder::new(writer)?;
    let mut dir = encoder.image_directory()?;
    let bytes_per_sample = u32::from(sample.bits() / 8);
    let plane_bytes = first.width * first.height * bytes_per_sample;
    let (offsets, counts): (Vec<u32>, Vec<u32>) = match options.interleave {
        Interleave::Planar => {
            let mut offsets = Vec::with_capacity(bands.len());
            for band in bands {
                offsets.push(to_u32(write_plane(&mut dir, sample, &band.data)?)?);
            }
            (offsets, vec![plane_bytes; bands.len()])
        }
        Interleave::Chunky => {
            let pixels = first.data.len();
            let mut interleaved = Vec::with_capacity(pixels * bands.len());
            for p in 0..pixels {
                interleaved.extend(bands.iter().map(|b| b.data[p]));
            }
            let offset = to_u32(write_plane(&mut dir, sample, &interleaved)?)?;
            (vec![offset], vec![plane_bytes * u32::from(n_bands)])
        }
    };
    dir.write_tag(Tag::ImageWidth, first.width)?;
    dir.write_tag(Tag::ImageLength, first.height)?;
    dir.write_tag(Tag::BitsPerSample, &vec![sample.bits(); bands.len()][..])?;
    dir.write_tag(Tag::Compression, 1_u16)?;
    dir.write_tag(Tag::PhotometricInterpretation, 1_u16)?;
    dir.write_tag(Tag::StripOffsets, &offsets[..])?;
    dir.write_tag(Tag::SamplesPerPixel, n_bands)?;
    dir.write_tag(Tag::RowsPerStrip, first.height)?;
    dir.write_tag(Tag::StripByteCounts, &counts[..])?;
    let planar: u16 = match options.interleave {
        Interleave::Chunky => 1,
        Interleave::Planar => 2,
    };
    dir.write_tag(Tag::PlanarConfiguration, planar)?;
    if n_bands > 1 {
        dir.write_tag(Tag::ExtraSamples, &vec![0_u16; bands.len() - 1][..])?;
    }
    dir.write_tag(
        Tag::SampleFormat,
        &vec![sample_format_code(sample); bands.len()][..],
    )?;
    if let Some(georef) = &first.georef {
        let t = georef.transform;
        match options.tag_form {
            TagForm::PixelScaleTiepoint => {
                dir.write_tag(
                    Tag::ModelPixelScaleTag,
                    &[t.pixel_width, t.pixel_height, 0.0][..],
                )?;
                dir.write_tag(
                    Tag::ModelTiepointTag,
                    &[0.0, 0.0, 0.0, t.origin_easting, t.origin_northing, 0.0][..],
                )?;
            }
            TagForm::Transformation => {
                #[rustfmt::skip]
                let matrix = [
                    t.pixel_width, 0.0, 0.0, t.origin_easting,
                    0.0, -t.pixel_height, 0.0, t.origin_northing,
                    0.0, 0.0, 0.0, 0.0,
                    0.0, 0.0, 0.0, 1.0,
                ];
                dir.write_tag(Tag::ModelTransformationTag, &matrix[..])?;
            }
        }
        dir.write_tag(Tag::GeoKeyDirectoryTag, &geo_keys(georef)[..])?;
    }
    dir.finish()?;
    Ok(())
}

fn to_u32(offset: u64) -> Result<u32, GeoError> {
    u32::try_from(offset).map_err(|_| GeoError::Shape {
        reason: format!("offset {offset} beyond a classic TIFF's 4 GiB"),
    })
}
