//! [`GeoRaster`]: one band in memory; reading it from a GeoTIFF.

use std::fs::File;
use std::io::{BufReader, Read, Seek};
use std::path::Path;

use tiff::decoder::{Decoder, DecodingResult, DecodingSampleType};
use tiff::tags::Tag;

use crate::tags::{RawGeoTags, georeference};
use crate::{GeoError, GeoReference};

/// `PlanarConfiguration` value of band-sequential storage.
const PLANAR_SEPARATE: u16 = 2;

/// How the file stores a sample (all bands of a file share it).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
pub enum SampleFormat {
    /// 8-bit unsigned.
    U8,
    /// 16-bit unsigned.
    U16,
    /// 32-bit unsigned (values above 2²⁴ lose precision as `f32`).
    U32,
    /// 8-bit signed.
    I8,
    /// 16-bit signed.
    I16,
    /// 32-bit signed (values beyond ±2²⁴ lose precision as `f32`).
    I32,
    /// 32-bit float.
    F32,
    /// 64-bit float (held as `f32` in memory).
    F64,
}

impl SampleFormat {
    /// Every format, in a fixed order.
    pub const ALL: [SampleFormat; 8] = [
        SampleFormat::U8,
        SampleFormat::U16,
        SampleFormat::U32,
        SampleFormat::I8,
        SampleFormat::I16,
        SampleFormat::I32,
        SampleFormat::F32,
        SampleFormat::F64,
    ];

    /// Bits per sample.
    #[must_use]
    pub fn bits(&self) -> u16 {
        match self {
            SampleFormat::U8 | SampleFormat::I8 => 8,
            SampleFormat::U16 | SampleFormat::I16 => 16,
            SampleFormat::U32 | SampleFormat::I32 | SampleFormat::F32 => 32,
            SampleFormat::F64 => 64,
        }
    }

    fn from_decoding(sample: DecodingSampleType, bits: u8) -> Result<Self, GeoError> {
        let format = match sample {
            DecodingSampleType::U8 => SampleFormat::U8,
            DecodingSampleType::U16 => SampleFormat::U16,
            DecodingSampleType::U32 => SampleFormat::U32,
            DecodingSampleType::I8 => SampleFormat::I8,
            DecodingSampleType::I16 => SampleFormat::I16,
            DecodingSampleType::I32 => SampleFormat::I32,
            DecodingSampleType::F32 => SampleFormat::F32,
            DecodingSampleType::F64 => SampleFormat::F64,
            other => {
                return Err(GeoError::UnsupportedSampleFormat {
                    what: format!("{other:?} samples"),
                });
            }
        };
        if u16::from(bits) == format.bits() {
            Ok(format)
        } else {
            Err(GeoError::UnsupportedSampleFormat {
                what: format!("{bits}-bit samples"),
            })
        }
    }
}

/// What a file holds, without decoding its pixels ([`read_info`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RasterInfo {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Samples per pixel (bands).
    pub bands: u16,
    /// The sample format of every band.
    pub sample: SampleFormat,
    /// Bands stored one plane after the other (`PlanarConfiguration` 2)
    /// rather than interleaved.
    pub planar: bool,
    /// The georeference, if the file has one.
    pub georef: Option<GeoReference>,
}

/// One band of a raster: `width × height` samples row-major (row 0 north),
/// as `f32` whatever the file stores (`sample` says what that was), and
/// where it lies.
#[derive(Clone, Debug, PartialEq)]
pub struct GeoRaster {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `data[row · width + col]`.
    pub data: Vec<f32>,
    /// The file's sample format (the writer writes this one back).
    pub sample: SampleFormat,
    /// The georeference, `None` for a plain TIFF.
    pub georef: Option<GeoReference>,
}

impl GeoRaster {
    /// A raster from its parts.
    ///
    /// # Errors
    /// [`GeoError::Shape`] when `data.len() != width · height` or a side is 0.
    pub fn new(
        width: u32,
        height: u32,
        data: Vec<f32>,
        sample: SampleFormat,
        georef: Option<GeoReference>,
    ) -> Result<Self, GeoError> {
        let raster = Self {
            width,
            height,
            data,
            sample,
            georef,
        };
        raster.check_shape()?;
        Ok(raster)
    }

    pub(crate) fn check_shape(&self) -> Result<(), GeoError> {
        let expected = self.width as usize * self.height as usize;
        if self.width == 0 || self.height == 0 || self.data.len() != expected {
            return Err(GeoError::Shape {
                reason: format!(
                    "{} samples for {}x{} pixels",
                    self.data.len(),
                    self.width,
                    self.height
                ),
            });
        }
        Ok(())
    }

    /// The sample at `(col, row)`, `None` outside.
    #[must_use]
    pub fn get(&self, col: u32, row: u32) -> Option<f32> {
        (col < self.width && row < self.height)
            .then(|| self.data[row as usize * self.width as usize + col as usize])
    }

    /// The smallest and largest sample (NaN samples skipped), `None` if
    /// every sample is NaN.
    #[must_use]
    pub fn min_max(&self) -> Option<(f32, f32)> {
        self.data
            .iter()
            .filter(|v| !v.is_nan())
            .fold(None, |acc, &v| match acc {
                None => Some((v, v)),
                Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
            })
    }
}

fn open(path: &Path) -> Result<BufReader<File>, GeoError> {
    File::open(path)
        .map(BufReader::new)
        .map_err(|source| GeoError::Open {
            path: path.to_path_buf(),
            source,
        })
}

/// Band `band` (numbered from 1, as GDAL numbers them) of the GeoTIFF at
/// `path`.
///
/// # Errors
/// See [`from_reader`]; [`GeoError::Open`] when the file cannot be opened.
pub fn read(path: impl AsRef<Path>, band: u16) -> Result<GeoRaster, GeoError> {
    from_reader(open(path.as_ref())?, band)
}

/// Size, bands, sample format and georeference of the GeoTIFF at `path`,
/// without decoding its pixels.
///
/// # Errors
/// As [`info_from_reader`]; [`GeoError::Open`].
pub fn read_info(path: impl AsRef<Path>) -> Result<RasterInfo, GeoError> {
    info_from_reader(open(path.as_ref())?)
}

fn find_f64s<R: Read + Seek>(
    decoder: &mut Decoder<R>,
    tag: Tag,
    name: &'static str,
) -> Result<Option<Vec<f64>>, GeoError> {
    match decoder.find_tag(tag)? {
        None => Ok(None),
        Some(value) => value
            .into_f64_vec()
            .map(Some)
            .map_err(|error| GeoError::BadTag {
                tag: name,
                reason: format!("not a list of doubles ({error})"),
            }),
    }
}

fn info_of<R: Read + Seek>(decoder: &mut Decoder<R>) -> Result<RasterInfo, GeoError> {
    let (width, height) = decoder.dimensions()?;
    let bands = decoder
        .find_tag_unsigned::<u16>(Tag::SamplesPerPixel)?
        .unwrap_or(1);
    let planar = decoder
        .find_tag_unsigned::<u16>(Tag::PlanarConfiguration)?
        .unwrap_or(1)
        == PLANAR_SEPARATE;
    let bits = decoder.colortype()?.bit_depth();
    let layout = decoder.image_buffer_layout()?;
    let sample = match layout.sample_type {
        Some(sample) => SampleFormat::from_decoding(sample, bits)?,
        None => {
            return Err(GeoError::UnsupportedSampleFormat {
                what: format!("{:?} at {bits} bits", layout.sample_format),
            });
        }
    };
    let geo_keys = match decoder.find_tag(Tag::GeoKeyDirectoryTag)? {
        None => None,
        Some(value) => Some(value.into_u16_vec().map_err(|error| GeoError::BadTag {
            tag: crate::tags::GEO_KEYS,
            reason: format!("not a list of shorts ({error})"),
        })?),
    };
    let raw = RawGeoTags {
        pixel_scale: find_f64s(decoder, Tag::ModelPixelScaleTag, crate::tags::PIXEL_SCALE)?,
        tiepoint: find_f64s(decoder, Tag::ModelTiepointTag, crate::tags::TIEPOINT)?,
        transformation: find_f64s(
            decoder,
            Tag::ModelTransformationTag,
            crate::tags::TRANSFORMATION,
        )?,
        geo_keys,
    };
    Ok(RasterInfo {
        width,
        height,
        bands,
        sample,
        planar,
        georef: georeference(&raw)?,
    })
}

/// As [`read_info`], from any seekable stream.
///
/// # Errors
/// [`GeoError::Tiff`] for a stream that is not a decodable TIFF;
/// [`GeoError::BadTag`] naming a GeoTIFF tag that is present but
/// unusable (see [`GeoReference`] rules in the crate docs);
/// [`GeoError::UnsupportedSampleFormat`].
pub fn info_from_reader<R: Read + Seek>(reader: R) -> Result<RasterInfo, GeoError> {
    let mut decoder = Decoder::new(reader)?;
    info_of(&mut decoder)
}

/// Band `band` (from 1) of a GeoTIFF in any seekable stream: the first
/// image of the file, interleaved (chunky) or band-sequential (planar),
/// strips or tiles, any compression the `tiff` crate decodes.
///
/// # Errors
/// As [`info_from_reader`], and [`GeoError::BandOutOfRange`] for `band` 0
/// or beyond the file's bands.
pub fn from_reader<R: Read + Seek>(reader: R, band: u16) -> Result<GeoRaster, GeoError> {
    let mut decoder = Decoder::new(reader)?;
    let info = info_of(&mut decoder)?;
    if band == 0 || band > info.bands {
        return Err(GeoError::BandOutOfRange {
            band,
            bands: info.bands,
        });
    }
    let mut buffer = DecodingResult::U8(Vec::new());
    decoder.read_image_to_buffer(&mut buffer)?;
    let pixels = info.width as usize * info.height as usize;
    let bands = usize::from(info.bands);
    let index = usize::from(band - 1);
    // Planar: plane `b` starts at `b · pixels`; chunky: sample `b` of pixel
    // `p` is at `p · bands + b`.
    let (start, step) = if info.planar {
        (index * pixels, 1)
    } else {
        (index, bands)
    };
    let pick = |len: usize| -> Result<(), GeoError> {
        let needed = if pixels == 0 {
            0
        } else {
            start + (pixels - 1) * step + 1
        };
        if len < needed {
            Err(GeoError::Shape {
                reason: format!(
                    "decoded {len} samples, band {band} of {}x{}x{bands} needs {needed} (a planar file too large for the decoder's limits?)",
                    info.width, info.height
                ),
            })
        } else {
            Ok(())
        }
    };
    macro_rules! band_of {
        ($values:expr, $convert:expr) => {{
            let values = $values;
            pick(values.len())?;
            values
                .iter()
                .skip(start)
                .step_by(step)
                .take(pixels)
                .map($convert)
                .collect::<Vec<f32>>()
        }};
    }
    #[allow(clippy::cast_precision_loss, clippy::cast_possible_truncation)]
    let data = match &buffer {
        DecodingResult::U8(v) => band_of!(v, |&x| f32::from(x)),
        DecodingResult::U16(v) => band_of!(v, |&x| f32::from(x)),
        DecodingResult::U32(v) => band_of!(v, |&x| x as f32),
        DecodingResult::I8(v) => band_of!(v, |&x| f32::from(x)),
        DecodingResult::I16(v) => band_of!(v, |&x| f32::from(x)),
        DecodingResult::I32(v) => band_of!(v, |&x| x as f32),
        DecodingResult::F32(v) => band_of!(v, |&x| x),
        DecodingResult::F64(v) => band_of!(v, |&x| x as f32),
        _ => {
            return Err(GeoError::UnsupportedSampleFormat {
                what: "16-bit float or 64-bit integer samples".into(),
            });
        }
    };
    GeoRaster::new(info.width, info.height, data, info.sample, info.georef)
}
