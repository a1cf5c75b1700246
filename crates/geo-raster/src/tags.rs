//! The GeoTIFF tags → [`GeoReference`], checked.

use crate::{Crs, GeoError, GeoReference, GeoTransform};

/// GeoTIFF names of the tags, as the errors give them.
pub(crate) const PIXEL_SCALE: &str = "ModelPixelScaleTag";
pub(crate) const TIEPOINT: &str = "ModelTiepointTag";
pub(crate) const TRANSFORMATION: &str = "ModelTransformationTag";
pub(crate) const GEO_KEYS: &str = "GeoKeyDirectoryTag";

/// GeoKey ids and values used here (GeoTIFF 1.1, OGC 19-008r4).
pub(crate) const KEY_MODEL_TYPE: u16 = 1024;
pub(crate) const KEY_RASTER_TYPE: u16 = 1025;
pub(crate) const KEY_GEOGRAPHIC_TYPE: u16 = 2048;
pub(crate) const KEY_PROJECTED_CS_TYPE: u16 = 3072;
pub(crate) const MODEL_TYPE_PROJECTED: u16 = 1;
pub(crate) const MODEL_TYPE_GEOGRAPHIC: u16 = 2;
pub(crate) const RASTER_PIXEL_IS_AREA: u16 = 1;
pub(crate) const RASTER_PIXEL_IS_POINT: u16 = 2;
/// "User-defined" code of a CRS key: no EPSG code.
pub(crate) const USER_DEFINED: u16 = 32767;

/// The raw tag values of one image directory (`None` = absent).
#[derive(Clone, Debug, Default)]
pub(crate) struct RawGeoTags {
    pub pixel_scale: Option<Vec<f64>>,
    pub tiepoint: Option<Vec<f64>>,
    pub transformation: Option<Vec<f64>>,
    pub geo_keys: Option<Vec<u16>>,
}

fn bad(tag: &'static str, reason: String) -> GeoError {
    GeoError::BadTag { tag, reason }
}

fn check_finite(tag: &'static str, values: &[f64]) -> Result<(), GeoError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(bad(
            tag,
            format!("value {i} is {} (must be finite)", values[i]),
        )),
        None => Ok(()),
    }
}

/// What the GeoKey directory says that matters here.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct GeoKeys {
    pub crs: Option<Crs>,
    pub pixel_is_point: bool,
}

/// Parse the GeoKey directory: a header `[version 1, revision, minor,
/// n_keys]`, then `n_keys` entries `[id, location, count, value]`; a
/// location 0 holds the value inline (all keys read here are inline shorts).
pub(crate) fn parse_geo_keys(keys: &[u16]) -> Result<GeoKeys, GeoError> {
    let [version, _, _, n_keys, ..] = *keys else {
        return Err(bad(
            GEO_KEYS,
            format!("{} values, the header alone needs 4", keys.len()),
        ));
    };
    if version != 1 {
        return Err(bad(
            GEO_KEYS,
            format!("key directory version {version} (only 1 exists)"),
        ));
    }
    let needed = 4 + 4 * usize::from(n_keys);
    if keys.len() < needed {
        return Err(bad(
            GEO_KEYS,
            format!("{} values for {n_keys} keys (needs {needed})", keys.len()),
        ));
    }
    let mut model_type = None;
    let mut projected = None;
    let mut geographic = None;
    let mut pixel_is_point = false;
    for entry in keys[4..needed].chunks_exact(4) {
        let [id, location, _count, value] = *entry else {
            continue;
        };
        let inline = |name: &str| -> Result<u16, GeoError> {
            if location == 0 {
                Ok(value)
            } else {
                Err(bad(
                    GEO_KEYS,
                    format!("key {name} ({id}) is not an inline short (location {location})"),
                ))
            }
        };
        match id {
            KEY_MODEL_TYPE => model_type = Some(inline("GTModelTypeGeoKey")?),
            KEY_RASTER_TYPE => {
                pixel_is_point = match inline("GTRasterTypeGeoKey")? {
                    RASTER_PIXEL_IS_AREA => false,
                    RASTER_PIXEL_IS_POINT => true,
                    other => {
                        return Err(bad(
                            GEO_KEYS,
                            format!(
                                "GTRasterTypeGeoKey = {other} (1 = PixelIsArea, 2 = PixelIsPoint)"
                            ),
                        ));
                    }
                };
            }
            KEY_PROJECTED_CS_TYPE => projected = Some(inline("ProjectedCSTypeGeoKey")?),
            KEY_GEOGRAPHIC_TYPE => geographic = Some(inline("GeographicTypeGeoKey")?),
            _ => {}
        }
    }
    let known = |code: Option<u16>| code.filter(|&c| c != 0 && c != USER_DEFINED);
    // A projected system names its datum's geographic system too: the
    // projected code is the one positions are in.
    let crs = match (known(projected), known(geographic), model_type) {
        (Some(code), _, _) => Some(Crs::Projected(code)),
        (None, Some(code), Some(MODEL_TYPE_GEOGRAPHIC) | None) => Some(Crs::Geographic(code)),
        // projected model type without an EPSG projected code: user-defined
        (None, Some(_), Some(MODEL_TYPE_PROJECTED)) => None,
        _ => None,
    };
    Ok(GeoKeys {
        crs,
        pixel_is_point,
    })
}

/// The georeference of the tags, `None` when the file has none.
///
/// Rules: `ModelPixelScaleTag` (≥ 2 values, X and Y positive and finite)
/// with `ModelTiepointTag` (a multiple of 6, ≥ 6 finite values; the first
/// tie point is used), or `ModelTransformationTag` (16 finite values, no
/// rotation or shear terms, positive X scale, negative Y scale), never
/// both. `PixelIsPoint` rasters are shifted by half a pixel to the corner
/// convention of [`GeoTransform`] (as GDAL does).
pub(crate) fn georeference(raw: &RawGeoTags) -> Result<Option<GeoReference>, GeoError> {
    let keys = match &raw.geo_keys {
        Some(keys) => parse_geo_keys(keys)?,
        None => GeoKeys::default(),
    };
    let transform = match (&raw.pixel_scale, &raw.tiepoint, &raw.transformation) {
        (None, None, None) => return Ok(None),
        (None, None, Some(matrix)) => from_transformation(matrix)?,
        (_, _, Some(_)) => {
            return Err(bad(
                TRANSFORMATION,
                format!("given together with {PIXEL_SCALE}/{TIEPOINT}: use one form"),
            ));
        }
        (Some(scale), Some(tiepoint), None) => from_scale_tiepoint(scale, tiepoint)?,
        (None, Some(_), None) => {
            return Err(bad(
                TIEPOINT,
                format!(
                    "without {PIXEL_SCALE} (several tie points without a scale are a warp, not supported)"
                ),
            ));
        }
        (Some(_), None, None) => {
            return Err(bad(PIXEL_SCALE, format!("without {TIEPOINT}")));
        }
    };
    let transform = if keys.pixel_is_point {
        GeoTransform {
            origin_easting: transform.origin_easting - 0.5 * transform.pixel_width,
            origin_northing: transform.origin_northing + 0.5 * transform.pixel_height,
            ..transform
        }
    } else {
        transform
    };
    Ok(Some(GeoReference {
        transform,
        crs: keys.crs,
    }))
}

fn from_scale_tiepoint(scale: &[f64], tiepoint: &[f64]) -> Result<GeoTransform, GeoError> {
    if scale.len() < 2 {
        return Err(bad(
            PIXEL_SCALE,
            format!("{} value(s), needs (ScaleX, ScaleY, ScaleZ)", scale.len()),
        ));
    }
    check_finite(PIXEL_SCALE, scale)?;
    for (axis, value) in [("X", scale[0]), ("Y", scale[1])] {
        if value <= 0.0 {
            return Err(bad(
                PIXEL_SCALE,
                format!("pixel size {axis} = {value} (must be > 0)"),
            ));
        }
    }
    if tiepoint.len() < 6 || !tiepoint.len().is_multiple_of(6) {
        return Err(bad(
            TIEPOINT,
            format!(
                "{} value(s), needs a multiple of 6 (I, J, K, X, Y, Z)",
                tiepoint.len()
            ),
        ));
    }
    check_finite(TIEPOINT, tiepoint)?;
    let (i, j, x, y) = (tiepoint[0], tiepoint[1], tiepoint[3], tiepoint[4]);
    Ok(GeoTransform {
        origin_easting: x - i * scale[0],
        origin_northing: y + j * scale[1],
        pixel_width: scale[0],
        pixel_height: scale[1],
    })
}

/// Number of values of the 4 × 4 `ModelTransformationTag`.
const TRANSFORMATION_LEN: usize = 16;

fn from_transformation(m: &[f64]) -> Result<GeoTransform, GeoError> {
    if m.len() != TRANSFORMATION_LEN {
        return Err(bad(
            TRANSFORMATION,
            format!("{} value(s), needs 16 (a 4 × 4 matrix)", m.len()),
        ));
    }
    check_finite(TRANSFORMATION, m)?;
    // X = a·I + b·J + d, Y = e·I + f·J + h (row-major, rows 0 and 1)
    let (a, b, d, e, f, h) = (m[0], m[1], m[3], m[4], m[5], m[7]);
    if b != 0.0 || e != 0.0 {
        return Err(bad(
            TRANSFORMATION,
            format!(
                "rotation/shear terms [0][1] = {b}, [1][0] = {e} (only north-up grids are supported)"
            ),
        ));
    }
    if a <= 0.0 {
        return Err(bad(
            TRANSFORMATION,
            format!("pixel size X = [0][0] = {a} (must be > 0)"),
        ));
    }
    if f >= 0.0 {
        return Err(bad(
            TRANSFORMATION,
            format!(
                "[1][1] = {f}: pixel size Y = {} (must be > 0, rows running south)",
                -f
            ),
        ));
    }
    Ok(GeoTransform {
        origin_easting: d,
        origin_northing: h,
        pixel_width: a,
        pixel_height: -f,
    })
}
