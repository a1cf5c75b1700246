//! The ground map: a plane, its metres per pixel, and the summed-area table
//! the camera integrates over.

use entropy_image::Plane;
use geo_raster::{Crs, GeoRaster, GeoReference};

use crate::SceneError;

/// A ground texture: a [`Plane`] of reflectance-like values with a known
/// ground size of its pixels.
///
/// **Coordinates.** World `x` runs east along map columns, world `y` along map
/// rows (down the image), both in metres. The centre of map pixel
/// (column `c`, row `r`) is at `(c·m, r·m)` with `m` = [`Map::metres_per_px`],
/// so pixel `(c, r)` covers `[(c − ½)·m, (c + ½)·m] × [(r − ½)·m, (r + ½)·m]`
/// and the whole map covers `[−m/2, (W − ½)·m] × [−m/2, (H − ½)·m]`
/// ([`Map::bounds_m`]). The paper's positions "in map pixels" are thus
/// `metres / m`.
///
/// The map is read as piecewise constant (each pixel uniform over its
/// square); the camera averages that function exactly over each of its
/// pixels' footprints, through a summed-area table (`f64`, `(W+1)·(H+1)`
/// entries, built once here: 8 bytes per map pixel on top of the plane's 4).
#[derive(Clone)]
pub struct Map {
    plane: Plane,
    metres_per_px: f64,
    /// `sat[r·(W+1) + c]` = sum of the pixels in rows `< r` and columns `< c`.
    sat: Vec<f64>,
    /// Where the map lies in a real coordinate system, if known.
    georeference: Option<GeoReference>,
}

impl std::fmt::Debug for Map {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Map")
            .field("width", &self.plane.width())
            .field("height", &self.plane.height())
            .field("metres_per_px", &self.metres_per_px)
            .field("georeference", &self.georeference)
            .finish_non_exhaustive()
    }
}

impl Map {
    /// A map from a decoded image plane and its ground sampling, for example a
    /// real aerial photograph (`image::open(path)?.to_luma32f()`; this crate
    /// does no IO).
    ///
    /// # Errors
    /// [`SceneError::EmptyMap`] for a zero dimension, [`SceneError::NonFinite`]
    /// for a NaN or infinite sample, [`SceneError::InvalidParameter`] when
    /// `metres_per_px` is not finite and positive.
    pub fn from_plane(plane: Plane, metres_per_px: f64) -> Result<Self, SceneError> {
        if plane.width() == 0 || plane.height() == 0 {
            return Err(SceneError::EmptyMap {
                width: plane.width(),
                height: plane.height(),
            });
        }
        if !(metres_per_px.is_finite() && metres_per_px > 0.0) {
            return Err(SceneError::InvalidParameter {
                name: "metres_per_px",
                value: metres_per_px,
                reason: "must be finite and > 0",
            });
        }
        let width = plane.width() as usize;
        let sat = summed_area_table(&plane);
        // The table's last entry is the sum of every sample, finite exactly
        // when they all are (a NaN or an infinity propagates through the
        // running sums; 2^28 finite f32 samples cannot overflow an f64), so
        // the samples are scanned only to report a bad one.
        if !sat.last().is_some_and(|total| total.is_finite())
            && let Some(index) = plane.as_raw().iter().position(|v| !v.is_finite())
        {
            return Err(SceneError::NonFinite {
                what: "map",
                x: (index % width) as u32,
                y: (index / width) as u32,
            });
        }
        Ok(Self {
            plane,
            metres_per_px,
            sat,
            georeference: None,
        })
    }

    /// A map from one band of a GeoTIFF (`geo_raster::read`), its samples
    /// stretched linearly to `[0, 1]` (`(v − min) / (max − min)`; a
    /// constant raster becomes 0), so that the appearance model's noise σ
    /// and the entropy stages mean the same on any sample format and sensor.
    ///
    /// **Ground sampling.** A raster georeferenced in a projected CRS (or
    /// in none) has its pixel size as metres per pixel, and must have
    /// square pixels; `metres_per_px` is then ignored. A raster without
    /// georeference, or in a geographic CRS (degrees), needs
    /// `metres_per_px` (the `--map-gsd` case); a geographic one keeps its
    /// georeference, so [`Map::to_map_coordinates`] still gives its
    /// longitude/latitude.
    ///
    /// # Errors
    /// [`SceneError::NoGroundSampling`] when the sampling is unknown,
    /// [`SceneError::NonSquarePixels`], and as [`Map::from_plane`] (a NaN
    /// sample, e.g. nodata, is [`SceneError::NonFinite`]).
    pub fn from_geo_raster(
        raster: &GeoRaster,
        metres_per_px: Option<f64>,
    ) -> Result<Self, SceneError> {
        let expected = raster.width as usize * raster.height as usize;
        if raster.width == 0 || raster.height == 0 || raster.data.len() != expected {
            return Err(SceneError::EmptyMap {
                width: raster.width,
                height: raster.height,
            });
        }
        let in_metres = raster
            .georef
            .filter(|g| !matches!(g.crs, Some(Crs::Geographic(_))));
        let metres_per_px = match (in_metres, metres_per_px) {
            (Some(georef), _) => {
                let t = georef.transform;
                if !t.has_square_pixels() {
                    return Err(SceneError::NonSquarePixels {
                        width: t.pixel_width,
                        height: t.pixel_height,
                    });
                }
                t.pixel_width
            }
            (None, Some(m)) => m,
            (None, None) => {
                return Err(SceneError::NoGroundSampling {
                    epsg: raster.georef.and_then(|g| g.epsg()),
                });
            }
        };
        let (lo, hi) = raster.min_max().unwrap_or((0.0, 0.0));
        let range = hi - lo;
        let data = raster
            .data
            .iter()
            .map(|&v| if range > 0.0 { (v - lo) / range } else { 0.0 })
            .collect();
        let plane =
            Plane::from_raw(raster.width, raster.height, data).ok_or(SceneError::EmptyMap {
                width: raster.width,
                height: raster.height,
            })?;
        let mut map = Self::from_plane(plane, metres_per_px)?;
        map.georeference = raster.georef;
        Ok(map)
    }

    /// This map placed in a coordinate system: map pixel `(c, r)` (centre
    /// at `(c·m, r·m)` metres here) is the pixel `(c, r)` of `georeference`.
    /// The nav frame stays metres from pixel `(0, 0)`'s centre; the
    /// georeference only translates positions for reports.
    #[must_use]
    pub fn with_georeference(mut self, georeference: Option<GeoReference>) -> Self {
        self.georeference = georeference;
        self
    }

    /// The georeference, if the map has one.
    #[must_use]
    pub fn georeference(&self) -> Option<&GeoReference> {
        self.georeference.as_ref()
    }

    /// Map coordinates `(easting, northing)` (in the georeference's CRS and
    /// units) of the nav-frame position `(x_m, y_m)`, `None` without a
    /// georeference: `pixel_to_map(x_m/m + ½, y_m/m + ½)`.
    #[must_use]
    pub fn to_map_coordinates(&self, x_m: f64, y_m: f64) -> Option<(f64, f64)> {
        let m = self.metres_per_px;
        self.georeference
            .map(|g| g.transform.pixel_to_map(x_m / m + 0.5, y_m / m + 0.5))
    }

    /// The nav-frame position `(x_m, y_m)` of map coordinates
    /// `(easting, northing)`: the inverse of [`Map::to_map_coordinates`].
    #[must_use]
    pub fn from_map_coordinates(&self, easting: f64, northing: f64) -> Option<(f64, f64)> {
        let m = self.metres_per_px;
        self.georeference.map(|g| {
            let (col, row) = g.transform.map_to_pixel(easting, northing);
            ((col - 0.5) * m, (row - 0.5) * m)
        })
    }

    /// The map's pixels.
    #[must_use]
    pub fn plane(&self) -> &Plane {
        &self.plane
    }

    /// Give the plane back (dropping the summed-area table).
    #[must_use]
    pub fn into_plane(self) -> Plane {
        self.plane
    }

    /// Ground size of one map pixel, metres.
    #[must_use]
    pub fn metres_per_px(&self) -> f64 {
        self.metres_per_px
    }

    /// Width in map pixels.
    #[must_use]
    pub fn width(&self) -> u32 {
        self.plane.width()
    }

    /// Height in map pixels.
    #[must_use]
    pub fn height(&self) -> u32 {
        self.plane.height()
    }

    /// Ground extent `[min_x, max_x, min_y, max_y]` in metres (pixel edges,
    /// see the type's docs): `[−m/2, (W − ½)·m, −m/2, (H − ½)·m]`.
    #[must_use]
    pub fn bounds_m(&self) -> [f64; 4] {
        let m = self.metres_per_px;
        [
            -0.5 * m,
            (f64::from(self.width()) - 0.5) * m,
            -0.5 * m,
            (f64::from(self.height()) - 0.5) * m,
        ]
    }

    /// Sum of the map over `[0, ex] × [0, ey]` in *edge* coordinates
    /// (`e = pixel coordinate + ½`, so `[0, W] × [0, H]` is the whole map),
    /// the map being piecewise constant: exactly the bilinear interpolation of
    /// the summed-area table. Arguments are clamped into the map. (The camera
    /// inlines this with shared edges; kept as the reference for tests.)
    #[cfg(test)]
    pub(crate) fn integral(&self, ex: f64, ey: f64) -> f64 {
        let w = self.plane.width() as usize;
        let h = self.plane.height() as usize;
        let (ix, fx) = split(ex, w);
        let (iy, fy) = split(ey, h);
        let stride = w + 1;
        let top = iy * stride + ix;
        let bottom = top + stride;
        let s = &self.sat;
        let upper = s[top] + fx * (s[top + 1] - s[top]);
        let lower = s[bottom] + fx * (s[bottom + 1] - s[bottom]);
        upper + fy * (lower - upper)
    }

    /// The `(W+1)`-wide rows of the summed-area table (crate use).
    #[inline]
    pub(crate) fn sat(&self) -> &[f64] {
        &self.sat
    }
}

/// Split an edge coordinate into a cell index in `0..n` and a fraction in
/// `[0, 1]`, clamping into `[0, n]`.
#[inline]
pub(crate) fn split(e: f64, n: usize) -> (usize, f64) {
    let e = e.clamp(0.0, n as f64);
    let i = (e as usize).min(n - 1);
    (i, e - i as f64)
}

fn summed_area_table(plane: &Plane) -> Vec<f64> {
    let w = plane.width() as usize;
    let h = plane.height() as usize;
    let stride = w + 1;
    let mut sat = vec![0.0_f64; stride * (h + 1)];
    let raw = plane.as_raw();
    if w == 0 {
        return sat;
    }
    let arch = pulp::Arch::new();
    for (r, row) in raw.chunks_exact(w).enumerate() {
        let (done, rest) = sat.split_at_mut((r + 1) * stride);
        let previous = &done[r * stride + 1..];
        let current = &mut rest[1..stride];
        // the row's running sums, then the table row above added to them
        // (`previous + running`, the same two additions per entry as
        // `summed_area_table_reference`)
        let mut running = 0.0_f64;
        for (entry, &v) in current.iter_mut().zip(row) {
            running += f64::from(v);
            *entry = running;
        }
        arch.dispatch(AddRow { current, previous });
    }
    sat
}

/// `current[c] = previous[c] + current[c]`, compiled for the dispatched
/// instruction set.
struct AddRow<'a> {
    current: &'a mut [f64],
    previous: &'a [f64],
}

impl pulp::WithSimd for AddRow<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        for (c, &p) in self.current.iter_mut().zip(self.previous) {
            // (`p + c`: IEEE addition commutes exactly)
            *c += p;
        }
    }
}

/// [`summed_area_table`] as first written, one pass per row: the reference.
#[cfg(test)]
fn summed_area_table_reference(plane: &Plane) -> Vec<f64> {
    let w = plane.width() as usize;
    let h = plane.height() as usize;
    let stride = w + 1;
    let mut sat = vec![0.0_f64; stride * (h + 1)];
    let raw = plane.as_raw();
    for r in 0..h {
        let (done, rest) = sat.split_at_mut((r + 1) * stride);
        let previous = &done[r * stride..];
        let current = &mut rest[..stride];
        let mut running = 0.0_f64;
        for c in 0..w {
            running += f64::from(raw[r * w + c]);
            current[c + 1] = previous[c + 1] + running;
        }
    }
    sat
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn from_plane_validates() {
        let empty = Plane::new(0, 5);
        assert!(matches!(
            Map::from_plane(empty, 1.0),
            Err(SceneError::EmptyMap { .. })
        ));
        let plane = Plane::from_pixel(4, 4, image::Luma([0.5]));
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                Map::from_plane(plane.clone(), bad),
                Err(SceneError::InvalidParameter { .. })
            ));
        }
        let mut nan = plane.clone();
        nan.put_pixel(2, 3, image::Luma([f32::NAN]));
        assert_eq!(
            Map::from_plane(nan, 1.0).err(),
            Some(SceneError::NonFinite {
                what: "map",
                x: 2,
                y: 3
            })
        );
    }

    /// Any non-finite sample, wherever it is, is reported at its place
    /// (the check now reads the table's total first).
    #[test]
    fn from_plane_reports_every_non_finite_sample() {
        let plane = Plane::from_fn(7, 5, |x, y| image::Luma([(x * 5 + y) as f32 * 0.01]));
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            for (x, y) in [(0, 0), (6, 0), (0, 4), (6, 4), (3, 2)] {
                let mut broken = plane.clone();
                broken.put_pixel(x, y, image::Luma([bad]));
                assert_eq!(
                    Map::from_plane(broken, 1.0).err(),
                    Some(SceneError::NonFinite { what: "map", x, y }),
                    "{bad} at ({x}, {y})"
                );
            }
        }
        // +∞ and −∞ cancel to NaN in the sums, still caught
        let mut both = plane.clone();
        both.put_pixel(1, 1, image::Luma([f32::INFINITY]));
        both.put_pixel(2, 3, image::Luma([f32::NEG_INFINITY]));
        assert_eq!(
            Map::from_plane(both, 1.0).err(),
            Some(SceneError::NonFinite {
                what: "map",
                x: 1,
                y: 1
            })
        );
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]

        /// The two-pass table (running sums, then the row above added in
        /// lanes) has the bits of the one-pass reference.
        #[test]
        fn summed_area_table_equals_the_reference(
            width in 1_u32..70,
            height in 1_u32..20,
            seed in proptest::prelude::any::<u32>(),
        ) {
            let plane = Plane::from_fn(width, height, |x, y| {
                let h = (x.wrapping_mul(0x9E37_79B9) ^ y.wrapping_mul(0x85EB_CA6B) ^ seed)
                    .wrapping_mul(0xC2B2_AE35);
                image::Luma([f32::from_bits(0x3F80_0000 | (h >> 9)) - 1.0])
            });
            let fast: Vec<u64> = summed_area_table(&plane).iter().map(|v| v.to_bits()).collect();
            let reference: Vec<u64> = summed_area_table_reference(&plane)
                .iter()
                .map(|v| v.to_bits())
                .collect();
            proptest::prop_assert_eq!(fast, reference);
        }
    }

    #[test]
    fn from_geo_raster_stretches_and_georeferences() {
        let transform = geo_raster::GeoTransform::new(1000.0, 5000.0, 30.0, 30.0).unwrap();
        let georef = GeoReference {
            transform,
            crs: Some(Crs::Projected(32632)),
        };
        let raster = GeoRaster::new(
            3,
            2,
            vec![10.0, 20.0, 30.0, 40.0, 50.0, 60.0],
            geo_raster::SampleFormat::I16,
            Some(georef),
        )
        .unwrap();
        let map = Map::from_geo_raster(&raster, Some(99.0)).unwrap();
        assert_eq!(map.metres_per_px(), 30.0);
        assert_eq!(
            map.plane().as_raw().as_slice(),
            &[0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
        );
        // pixel (0, 0)'s centre is at (0, 0) m here and (1015, 4985) in the CRS
        assert_eq!(map.to_map_coordinates(0.0, 0.0), Some((1015.0, 4985.0)));
        assert_eq!(map.to_map_coordinates(60.0, 30.0), Some((1075.0, 4955.0)));
        assert_eq!(map.from_map_coordinates(1075.0, 4955.0), Some((60.0, 30.0)));
        // no georeference: the fallback, or an error
        let plain = GeoRaster {
            georef: None,
            ..raster.clone()
        };
        assert_eq!(
            Map::from_geo_raster(&plain, Some(2.0))
                .unwrap()
                .metres_per_px(),
            2.0
        );
        assert_eq!(
            Map::from_geo_raster(&plain, None).err(),
            Some(SceneError::NoGroundSampling { epsg: None })
        );
        assert_eq!(
            Map::from_geo_raster(&plain, Some(2.0))
                .unwrap()
                .to_map_coordinates(0.0, 0.0),
            None
        );
        // degrees need the fallback and keep their coordinates
        let degrees = GeoRaster {
            georef: Some(GeoReference {
                crs: Some(Crs::Geographic(4326)),
                transform: geo_raster::GeoTransform::new(10.0, 50.0, 0.5, 0.5).unwrap(),
            }),
            ..raster.clone()
        };
        assert_eq!(
            Map::from_geo_raster(&degrees, None).err(),
            Some(SceneError::NoGroundSampling { epsg: Some(4326) })
        );
        let map = Map::from_geo_raster(&degrees, Some(40.0)).unwrap();
        assert_eq!(map.to_map_coordinates(40.0, 0.0), Some((10.75, 49.75)));
        // non-square pixels
        let oblong = GeoRaster {
            georef: Some(GeoReference {
                crs: None,
                transform: geo_raster::GeoTransform::new(0.0, 0.0, 30.0, 15.0).unwrap(),
            }),
            ..raster
        };
        assert!(matches!(
            Map::from_geo_raster(&oblong, None),
            Err(SceneError::NonSquarePixels { .. })
        ));
    }

    #[test]
    fn integral_matches_brute_force() {
        let plane = Plane::from_fn(7, 5, |x, y| {
            image::Luma([(x * 3 + y * 5 % 7) as f32 / 10.0])
        });
        let map = Map::from_plane(plane.clone(), 2.0).unwrap();
        for (ex, ey) in [(0.0, 0.0), (7.0, 5.0), (2.25, 3.5), (6.9, 0.1), (3.0, 2.0)] {
            // brute force: overlap of [0, ex]x[0, ey] with each pixel square [c, c+1]x[r, r+1]
            let mut sum = 0.0;
            for r in 0..5 {
                for c in 0..7 {
                    let ox = (ex - c as f64).clamp(0.0, 1.0);
                    let oy = (ey - r as f64).clamp(0.0, 1.0);
                    sum += ox * oy * f64::from(plane.get_pixel(c, r)[0]);
                }
            }
            assert!((map.integral(ex, ey) - sum).abs() < 1e-9, "{ex} {ey}");
        }
    }
}
