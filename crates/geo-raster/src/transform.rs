//! The north-up affine georeference and the coordinate reference system.

use crate::GeoError;

/// A north-up affine map from pixel *corner* coordinates to map
/// coordinates:
///
/// ```text
/// easting  = origin_easting  + col · pixel_width
/// northing = origin_northing − row · pixel_height
/// ```
///
/// `(col, row) = (0, 0)` is the upper-left corner of the upper-left pixel,
/// so the centre of pixel `(c, r)` is at `(c + ½, r + ½)` (GeoTIFF's
/// `PixelIsArea`, GDAL's geotransform). Both sizes are positive: columns
/// run east, rows run south. Rotated or sheared grids are not represented
/// (reading one is [`GeoError::BadTag`]).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct GeoTransform {
    /// Easting of the upper-left corner, map units.
    pub origin_easting: f64,
    /// Northing of the upper-left corner, map units.
    pub origin_northing: f64,
    /// Ground width of a pixel (east), map units, > 0.
    pub pixel_width: f64,
    /// Ground height of a pixel (south), map units, > 0.
    pub pixel_height: f64,
}

/// A map-coordinate rectangle, map units.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct MapBounds {
    /// West edge.
    pub min_easting: f64,
    /// East edge.
    pub max_easting: f64,
    /// South edge.
    pub min_northing: f64,
    /// North edge.
    pub max_northing: f64,
}

impl MapBounds {
    /// The common part of two rectangles, `None` when they do not overlap
    /// in a positive area.
    #[must_use]
    pub fn intersection(&self, other: &MapBounds) -> Option<MapBounds> {
        let b = MapBounds {
            min_easting: self.min_easting.max(other.min_easting),
            max_easting: self.max_easting.min(other.max_easting),
            min_northing: self.min_northing.max(other.min_northing),
            max_northing: self.max_northing.min(other.max_northing),
        };
        (b.min_easting < b.max_easting && b.min_northing < b.max_northing).then_some(b)
    }
}

impl GeoTransform {
    /// A transform from its four numbers.
    ///
    /// # Errors
    /// [`GeoError::InvalidTransform`] for a non-finite value or a pixel size
    /// that is not positive.
    pub fn new(
        origin_easting: f64,
        origin_northing: f64,
        pixel_width: f64,
        pixel_height: f64,
    ) -> Result<Self, GeoError> {
        for (field, value) in [
            ("origin_easting", origin_easting),
            ("origin_northing", origin_northing),
        ] {
            if !value.is_finite() {
                return Err(GeoError::InvalidTransform {
                    field,
                    value,
                    reason: "must be finite",
                });
            }
        }
        for (field, value) in [("pixel_width", pixel_width), ("pixel_height", pixel_height)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(GeoError::InvalidTransform {
                    field,
                    value,
                    reason: "must be finite and > 0",
                });
            }
        }
        Ok(Self {
            origin_easting,
            origin_northing,
            pixel_width,
            pixel_height,
        })
    }

    /// Map coordinates `(easting, northing)` of pixel corner coordinates
    /// `(col, row)` (the centre of pixel `(c, r)` is `(c + 0.5, r + 0.5)`).
    #[must_use]
    pub fn pixel_to_map(&self, col: f64, row: f64) -> (f64, f64) {
        (
            self.origin_easting + col * self.pixel_width,
            self.origin_northing - row * self.pixel_height,
        )
    }

    /// Pixel corner coordinates `(col, row)` of `(easting, northing)`: the
    /// inverse of [`GeoTransform::pixel_to_map`].
    #[must_use]
    pub fn map_to_pixel(&self, easting: f64, northing: f64) -> (f64, f64) {
        (
            (easting - self.origin_easting) / self.pixel_width,
            (self.origin_northing - northing) / self.pixel_height,
        )
    }

    /// The rectangle a `width × height` raster covers (pixel edges).
    #[must_use]
    pub fn bounds(&self, width: u32, height: u32) -> MapBounds {
        let (min_easting, max_northing) = self.pixel_to_map(0.0, 0.0);
        let (max_easting, min_northing) = self.pixel_to_map(f64::from(width), f64::from(height));
        MapBounds {
            min_easting,
            max_easting,
            min_northing,
            max_northing,
        }
    }

    /// Whether the pixels are square to a relative `1e-9`.
    #[must_use]
    pub fn has_square_pixels(&self) -> bool {
        (self.pixel_width - self.pixel_height).abs()
            <= SQUARE_TOLERANCE * self.pixel_width.max(self.pixel_height)
    }
}

/// Relative tolerance of [`GeoTransform::has_square_pixels`].
pub const SQUARE_TOLERANCE: f64 = 1e-9;

/// The coordinate reference system, as the GeoKey directory names it by
/// EPSG code. No reprojection is done anywhere: two rasters are comparable
/// only when their `Crs` are equal.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
pub enum Crs {
    /// `ProjectedCSTypeGeoKey` (3072): a projected system, map units are
    /// its linear unit (metres for UTM, e.g. EPSG 32625 = WGS 84 / UTM 25N).
    Projected(u16),
    /// `GeographicTypeGeoKey` (2048): longitude/latitude, map units are
    /// degrees (e.g. EPSG 4326).
    Geographic(u16),
}

impl Crs {
    /// The EPSG code.
    #[must_use]
    pub fn epsg(&self) -> u16 {
        match *self {
            Crs::Projected(code) | Crs::Geographic(code) => code,
        }
    }
}

impl std::fmt::Display for Crs {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "EPSG:{}", self.epsg())
    }
}

/// Where a raster lies: its transform and, when the file names one, its CRS.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct GeoReference {
    /// Pixel corners to map coordinates.
    pub transform: GeoTransform,
    /// The CRS, `None` when the GeoKey directory is absent or names a
    /// user-defined system.
    pub crs: Option<Crs>,
}

impl GeoReference {
    /// The EPSG code of the CRS, if known.
    #[must_use]
    pub fn epsg(&self) -> Option<u16> {
        self.crs.map(|c| c.epsg())
    }
}
