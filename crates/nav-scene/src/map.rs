//! The ground map: a plane, its metres per pixel, and the summed-area table
//! the camera integrates over.

use entropy_image::Plane;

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
}

impl std::fmt::Debug for Map {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Map")
            .field("width", &self.plane.width())
            .field("height", &self.plane.height())
            .field("metres_per_px", &self.metres_per_px)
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
        if let Some(index) = plane.as_raw().iter().position(|v| !v.is_finite()) {
            return Err(SceneError::NonFinite {
                what: "map",
                x: (index % width) as u32,
                y: (index / width) as u32,
            });
        }
        let sat = summed_area_table(&plane);
        Ok(Self {
            plane,
            metres_per_px,
            sat,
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
