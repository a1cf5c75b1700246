//! Area-weighted resampling of one north-up raster onto another grid.

use crate::{GeoError, GeoRaster, GeoReference, GeoTransform};

impl GeoRaster {
    /// This raster resampled onto the `width × height` grid of `target`
    /// (same CRS assumed: no reprojection): each target pixel is the exact
    /// area-weighted mean of this raster — read as piecewise constant, each
    /// pixel uniform over its square — over the part of the target pixel
    /// that this raster covers, and NaN where it covers none. Exact for any
    /// ratio of pixel sizes (down- and up-sampling) through a summed-area
    /// table; a target grid equal to this one gives the samples back (to
    /// `f32` rounding). The result keeps this raster's sample format and
    /// takes `target` as its transform with this raster's CRS.
    ///
    /// # Errors
    /// [`GeoError::Shape`] for a zero target size; [`GeoError::BadTag`]-free:
    /// a raster without georeference is [`GeoError::Shape`] too.
    pub fn resample_onto(
        &self,
        target: &GeoTransform,
        width: u32,
        height: u32,
    ) -> Result<GeoRaster, GeoError> {
        self.check_shape()?;
        let Some(georef) = self.georef else {
            return Err(GeoError::Shape {
                reason: "resampling needs a georeferenced source".into(),
            });
        };
        if width == 0 || height == 0 {
            return Err(GeoError::Shape {
                reason: format!("target grid {width}x{height}"),
            });
        }
        let source = georef.transform;
        let w = self.width as usize;
        let h = self.height as usize;
        let stride = w + 1;
        let mut sat = vec![0.0_f64; stride * (h + 1)];
        for r in 0..h {
            let mut running = 0.0;
            for c in 0..w {
                running += f64::from(self.data[r * w + c]);
                sat[(r + 1) * stride + c + 1] = sat[r * stride + c + 1] + running;
            }
        }
        // ∫ over [0, x] × [0, y] (source pixel-corner coordinates, clamped)
        let integral = |x: f64, y: f64| -> f64 {
            let x = x.clamp(0.0, w as f64);
            let y = y.clamp(0.0, h as f64);
            let ix = (x as usize).min(w - 1);
            let iy = (y as usize).min(h - 1);
            let (fx, fy) = (x - ix as f64, y - iy as f64);
            let top = iy * stride + ix;
            let bottom = top + stride;
            let upper = sat[top] + fx * (sat[top + 1] - sat[top]);
            let lower = sat[bottom] + fx * (sat[bottom + 1] - sat[bottom]);
            upper + fy * (lower - upper)
        };
        // smallest covered area (source pixels²) that counts as covered
        const MIN_AREA: f64 = 1e-9;
        let mut data = Vec::with_capacity(width as usize * height as usize);
        for r in 0..height {
            for c in 0..width {
                let (e0, n0) = target.pixel_to_map(f64::from(c), f64::from(r));
                let (e1, n1) = target.pixel_to_map(f64::from(c + 1), f64::from(r + 1));
                let (x0, y0) = source.map_to_pixel(e0, n0);
                let (x1, y1) = source.map_to_pixel(e1, n1);
                let (x0, x1) = (x0.clamp(0.0, w as f64), x1.clamp(0.0, w as f64));
                let (y0, y1) = (y0.clamp(0.0, h as f64), y1.clamp(0.0, h as f64));
                let area = (x1 - x0) * (y1 - y0);
                if area <= MIN_AREA {
                    data.push(f32::NAN);
                    continue;
                }
                let sum = integral(x1, y1) - integral(x0, y1) - integral(x1, y0) + integral(x0, y0);
                #[allow(clippy::cast_possible_truncation)]
                data.push((sum / area) as f32);
            }
        }
        GeoRaster::new(
            width,
            height,
            data,
            self.sample,
            Some(GeoReference {
                transform: *target,
                crs: georef.crs,
            }),
        )
    }
}
