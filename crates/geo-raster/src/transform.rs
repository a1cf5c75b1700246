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

#[cfg(test)]
mod proptests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// `map_to_pixel ∘ pixel_to_map` is the identity, to a tolerance
        /// scaled to the coordinates' size, and `pixel_to_map` matches the
        /// naive affine.
        #[test]
        fn pixel_map_round_trip(
            e0 in -1e7..1e7_f64, n0 in -1e7..1e7_f64,
            pw in 1e-3..1e3_f64, ph in 1e-3..1e3_f64,
            col in -1e4..1e5_f64, row in -1e4..1e5_f64,
        ) {
            let t = GeoTransform::new(e0, n0, pw, ph).unwrap();
            let (e, n) = t.pixel_to_map(col, row);
            prop_assert!((e - (e0 + col * pw)).abs() <= 1e-9 * (e0.abs() + (col * pw).abs() + 1.0));
            prop_assert!((n - (n0 - row * ph)).abs() <= 1e-9 * (n0.abs() + (row * ph).abs() + 1.0));
            let (c, r) = t.map_to_pixel(e, n);
            let tol_c = 4.0 * f64::EPSILON * (e0.abs() + e.abs()) / pw + 1e-9;
            let tol_r = 4.0 * f64::EPSILON * (n0.abs() + n.abs()) / ph + 1e-9;
            prop_assert!((c - col).abs() <= tol_c, "col {} → {}", col, c);
            prop_assert!((r - row).abs() <= tol_r, "row {} → {}", row, r);
        }
    }

    #[test]
    fn new_rejects_bad_values() {
        for (e, n, w, h) in [
            (f64::NAN, 0.0, 1.0, 1.0),
            (0.0, f64::INFINITY, 1.0, 1.0),
            (0.0, 0.0, 0.0, 1.0),
            (0.0, 0.0, 1.0, -1.0),
            (0.0, 0.0, f64::NAN, 1.0),
        ] {
            assert!(matches!(
                GeoTransform::new(e, n, w, h),
                Err(GeoError::InvalidTransform { .. })
            ));
        }
    }

    #[test]
    fn bounds_and_intersection() {
        let t = GeoTransform::new(100.0, 1000.0, 10.0, 20.0).unwrap();
        let b = t.bounds(3, 2);
        assert_eq!(
            b,
            MapBounds {
                min_easting: 100.0,
                max_easting: 130.0,
                min_northing: 960.0,
                max_northing: 1000.0
            }
        );
        let moved = GeoTransform::new(125.0, 1000.0, 10.0, 20.0)
            .unwrap()
            .bounds(3, 2);
        assert_eq!(
            b.intersection(&moved)
                .map(|i| (i.min_easting, i.max_easting)),
            Some((125.0, 130.0))
        );
        let far = GeoTransform::new(130.0, 1000.0, 10.0, 20.0)
            .unwrap()
            .bounds(3, 2);
        assert_eq!(b.intersection(&far), None);
    }
}
