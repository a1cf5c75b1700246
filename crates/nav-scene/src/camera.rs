//! The nadir camera: an `N × N` image of the map, each pixel the exact
//! average of the map over its ground footprint.

use entropy_image::Plane;

use crate::{Map, Pose, SceneError};

/// Camera parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraConfig {
    /// Image side `N`, pixels (the image is `N × N`).
    pub size_px: u32,
    /// Ground sampling per metre of altitude, `k` in `gsd(z) = k·z`
    /// (metres per pixel per metre).
    pub gsd_per_altitude: f64,
}

impl CameraConfig {
    /// Ground sampling of the paper's camera: 2.8 m per pixel at 2000 m.
    pub const PAPER_GSD_PER_ALTITUDE: f64 = 2.8 / 2000.0;

    /// The paper's camera: 256 × 256 pixels, `gsd(z) = 2.8 m · z / 2000 m`
    /// (one paper map pixel, 2.8 m, per image pixel at 2000 m; see the
    /// crate docs for the frames).
    #[must_use]
    pub fn paper() -> Self {
        Self {
            size_px: 256,
            gsd_per_altitude: Self::PAPER_GSD_PER_ALTITUDE,
        }
    }
}

impl Default for CameraConfig {
    /// [`CameraConfig::paper`].
    fn default() -> Self {
        Self::paper()
    }
}

/// A nadir camera of `N × N` pixels with ground sampling `gsd(z) = k·z`.
///
/// **Geometry.** With `c = (N − 1)/2` and `R(ψ) = [[cos ψ, −sin ψ], [sin ψ, cos ψ]]`,
/// camera pixel (row `i`, column `j`) is centred on the ground point
///
/// ```text
/// (x, y) = (x_m, y_m) + gsd(z) · R(yaw) · (j − c, i − c)
/// ```
///
/// so at zero yaw image columns run east (x) and image rows along the map's
/// rows (y), exactly like the map itself. (Because `y` points down the map
/// image, a positive yaw turns the footprint clockwise as the map is
/// displayed.) The image centre sees the pose's ground point.
///
/// **Area averaging.** Each camera pixel is the mean of the piecewise-constant
/// map over the square of side `gsd(z)` centred on its ground point, computed
/// exactly from the map's summed-area table (four bilinear table look-ups per
/// pixel, shared between neighbours at zero yaw). Nothing aliases as the
/// altitude changes, and at `gsd(z) = m` (the map's metres per pixel), zero
/// yaw and pixel centres on map pixel centres the image *is* the map patch.
/// At non-zero yaw the footprint square is kept axis-aligned with the map
/// (centred on the rotated ground point): it has the same area and the same
/// second moments as the rotated square (a square's inertia is isotropic), so
/// the blur is the same to second order; at yaw = a multiple of 90° it is
/// exact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    config: CameraConfig,
}

impl Default for Camera {
    fn default() -> Self {
        Self::paper()
    }
}

impl Camera {
    /// A camera from its configuration.
    ///
    /// # Errors
    /// [`SceneError::InvalidParameter`] for `size_px == 0` or a
    /// `gsd_per_altitude` that is not finite and positive.
    pub fn new(config: CameraConfig) -> Result<Self, SceneError> {
        if config.size_px == 0 {
            return Err(SceneError::InvalidParameter {
                name: "size_px",
                value: 0.0,
                reason: "must be at least 1",
            });
        }
        if !(config.gsd_per_altitude.is_finite() && config.gsd_per_altitude > 0.0) {
            return Err(SceneError::InvalidParameter {
                name: "gsd_per_altitude",
                value: config.gsd_per_altitude,
                reason: "must be finite and > 0",
            });
        }
        Ok(Self { config })
    }

    /// The paper's camera, [`CameraConfig::paper`].
    #[must_use]
    pub fn paper() -> Self {
        Self {
            config: CameraConfig::paper(),
        }
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> CameraConfig {
        self.config
    }

    /// Image side `N`, pixels.
    #[must_use]
    pub fn size(&self) -> u32 {
        self.config.size_px
    }

    /// The same camera with another image side (the rig renders larger
    /// snapshots with it).
    #[must_use]
    pub(crate) fn with_size(&self, size_px: u32) -> Self {
        Self {
            config: CameraConfig {
                size_px,
                ..self.config
            },
        }
    }

    /// Ground sampling at altitude `z_m`: `gsd(z) = k·z` metres per pixel.
    #[must_use]
    pub fn gsd(&self, z_m: f64) -> f64 {
        self.config.gsd_per_altitude * z_m
    }

    /// The ground rectangle `[min_x, max_x, min_y, max_y]` (metres) that the
    /// image's pixel footprints span.
    ///
    /// # Errors
    /// [`SceneError::InvalidPose`] for a non-finite pose or `z ≤ 0`.
    pub fn footprint_m(&self, pose: Pose) -> Result<[f64; 4], SceneError> {
        pose.validate()?;
        let gsd = self.gsd(pose.z_m);
        let (sin, cos) = pose.yaw_rad.sin_cos();
        let centre_span = (f64::from(self.config.size_px) - 1.0) / 2.0;
        let half = gsd * (centre_span * (cos.abs() + sin.abs()) + 0.5);
        Ok([
            pose.x_m - half,
            pose.x_m + half,
            pose.y_m - half,
            pose.y_m + half,
        ])
    }

    /// Whether the whole footprint of the image at `pose` lies on `map` (and
    /// the pose is valid): exactly when [`Camera::render`] succeeds.
    #[must_use]
    pub fn contains(&self, map: &Map, pose: Pose) -> bool {
        self.check_on_map(map, pose).is_ok()
    }

    fn check_on_map(&self, map: &Map, pose: Pose) -> Result<(), SceneError> {
        let f = self.footprint_m(pose)?;
        let b = map.bounds_m();
        let tolerance = 1e-9 * map.metres_per_px();
        if f[0] >= b[0] - tolerance
            && f[1] <= b[1] + tolerance
            && f[2] >= b[2] - tolerance
            && f[3] <= b[3] + tolerance
        {
            Ok(())
        } else {
            Err(SceneError::OutOfMap {
                x_m: pose.x_m,
                y_m: pose.y_m,
                z_m: pose.z_m,
                min_x_m: f[0],
                max_x_m: f[1],
                min_y_m: f[2],
                max_y_m: f[3],
                map_min_x_m: b[0],
                map_max_x_m: b[1],
                map_min_y_m: b[2],
                map_max_y_m: b[3],
            })
        }
    }

    /// Render the `N × N` image of `map` seen from `pose`.
    ///
    /// # Errors
    /// [`SceneError::InvalidPose`] for a non-finite pose or `z ≤ 0`;
    /// [`SceneError::OutOfMap`] when any pixel's footprint leaves the map.
    pub fn render(&self, map: &Map, pose: Pose) -> Result<Plane, SceneError> {
        let n = self.config.size_px;
        let mut out = Plane::new(n, n);
        self.render_into(map, pose, &mut out)?;
        Ok(out)
    }

    /// [`Camera::render`] into a buffer the caller owns (must be `N × N`).
    ///
    /// # Errors
    /// As [`Camera::render`], and [`SceneError::BufferSize`] for a buffer of
    /// the wrong size.
    pub fn render_into(&self, map: &Map, pose: Pose, out: &mut Plane) -> Result<(), SceneError> {
        let n = self.config.size_px;
        if out.width() != n || out.height() != n {
            return Err(SceneError::BufferSize {
                width: out.width(),
                height: out.height(),
                expected: n,
            });
        }
        self.check_on_map(map, pose)?;
        let m = map.metres_per_px();
        // Everything below in map pixels; edge coordinates e = pixel + 1/2.
        let g = self.gsd(pose.z_m) / m;
        let u0 = pose.x_m / m;
        let v0 = pose.y_m / m;
        if pose.yaw_rad == 0.0 {
            render_axis_aligned(map, u0, v0, g, n as usize, out.as_mut());
        } else {
            render_rotated(map, u0, v0, g, pose.yaw_rad, n as usize, out.as_mut());
        }
        Ok(())
    }
}

/// Zero yaw: the pixel squares tile a regular grid of `(N+1)²` corners, so
/// each corner's table value is computed once and each pixel is a
/// four-corner difference.
fn render_axis_aligned(map: &Map, u0: f64, v0: f64, g: f64, n: usize, out: &mut [f32]) {
    AXIS_ROWS.with(|cell| match cell.try_borrow_mut() {
        Ok(mut rows) => render_axis_aligned_in(map, u0, v0, g, n, out, &mut rows),
        // (not reentrant today; a nested render would get its own)
        Err(_) => render_axis_aligned_in(map, u0, v0, g, n, out, &mut AxisRows::default()),
    });
}

/// The row buffers of [`render_axis_aligned`] (the column edges' cells and
/// fractions, two rows of corners), kept in the thread's [`AXIS_ROWS`] from
/// image to image: every value is rewritten for each image, so the result
/// does not depend on them.
#[derive(Default)]
struct AxisRows {
    cells: Vec<usize>,
    fractions: Vec<f64>,
    previous: Vec<f64>,
    current: Vec<f64>,
}

thread_local! {
    /// The thread's [`AxisRows`].
    static AXIS_ROWS: std::cell::RefCell<AxisRows> = std::cell::RefCell::new(AxisRows::default());
}

/// [`render_axis_aligned`] with its rows in `rows`.
fn render_axis_aligned_in(
    map: &Map,
    u0: f64,
    v0: f64,
    g: f64,
    n: usize,
    out: &mut [f32],
    rows: &mut AxisRows,
) {
    let w = map.width() as usize;
    let h = map.height() as usize;
    let stride = w + 1;
    let half_n = n as f64 / 2.0;
    let AxisRows {
        cells,
        fractions,
        previous,
        current,
    } = rows;
    cells.clear();
    fractions.clear();
    for j in 0..=n {
        let (cell, fraction) = crate::map::split(u0 + 0.5 + g * (j as f64 - half_n), w);
        cells.push(cell);
        fractions.push(fraction);
    }
    let (cells, fractions) = (&cells[..], &fractions[..]);
    let sat = map.sat();
    let corner_row = |i: usize, row: &mut [f64]| {
        let (iy, fy) = crate::map::split(v0 + 0.5 + g * (i as f64 - half_n), h);
        let top = &sat[iy * stride..(iy + 1) * stride];
        let bottom = &sat[(iy + 1) * stride..(iy + 2) * stride];
        corner_lerps(CornerLerps {
            top,
            bottom,
            cells,
            fractions,
            fy,
            row,
        });
    };
    let inverse_area = 1.0 / (g * g);
    previous.clear();
    previous.resize(n + 1, 0.0);
    current.clear();
    current.resize(n + 1, 0.0);
    corner_row(0, previous);
    for (i, out_row) in out.chunks_exact_mut(n).enumerate() {
        corner_row(i + 1, current);
        pulp::Arch::new().dispatch(PixelRow {
            out: out_row,
            current,
            previous,
            inverse_area,
        });
        std::mem::swap(previous, current);
    }
}

/// One image row from its two corner rows: `out[j] = (current[j + 1] −
/// current[j] − previous[j + 1] + previous[j]) / g²`, compiled for the
/// dispatched instruction set (the same operations per pixel, so the same
/// bits on every one).
struct PixelRow<'a> {
    out: &'a mut [f32],
    current: &'a [f64],
    previous: &'a [f64],
    inverse_area: f64,
}

impl pulp::WithSimd for PixelRow<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let PixelRow {
            out,
            current,
            previous,
            inverse_area,
        } = self;
        // (slices of the row's corners: no bounds check per pixel)
        let pixels = out
            .iter_mut()
            .zip(current.windows(2))
            .zip(previous.windows(2));
        for ((pixel, c), p) in pixels {
            let sum = c[1] - c[0] - p[1] + p[0];
            *pixel = (sum * inverse_area) as f32;
        }
    }
}

/// One row of table corners: `row[j]` is the summed-area table bilinearly
/// interpolated at column edge `(cells[j], fractions[j])` between the table
/// rows `top` and `bottom` at row fraction `fy`,
///
/// ```text
/// upper = top[ix] + fx·(top[ix + 1] − top[ix]),   lower = (the same on bottom),
/// row[j] = upper + fy·(lower − upper)
/// ```
///
/// The cells are at most `top.len() − 2` (every column edge lies inside the
/// table), as the caller's `split` guarantees.
struct CornerLerps<'a> {
    top: &'a [f64],
    bottom: &'a [f64],
    cells: &'a [usize],
    fractions: &'a [f64],
    fy: f64,
    row: &'a mut [f64],
}

/// [`CornerLerps`] four corners to an AVX2 vector when the CPU has it
/// ([`lanes`]: the same `f64` operations in the same order, no fused
/// multiply-add, so the same bits; test `corner_lerps_in_lanes_equal_the_scalar_ones`),
/// else [`corner_lerps_scalar`].
fn corner_lerps(lerps: CornerLerps<'_>) {
    #[cfg(target_arch = "x86_64")]
    if let Some(v3) = pulp::x86::V3::try_new() {
        return pulp::Simd::vectorize(v3, lanes::CornerLerpsV3 { v3, lerps });
    }
    corner_lerps_scalar(lerps);
}

/// [`CornerLerps`] one corner at a time (the reference).
fn corner_lerps_scalar(lerps: CornerLerps<'_>) {
    let CornerLerps {
        top,
        bottom,
        cells,
        fractions,
        fy,
        row,
    } = lerps;
    for ((value, &ix), &fx) in row.iter_mut().zip(cells).zip(fractions) {
        let upper = top[ix] + fx * (top[ix + 1] - top[ix]);
        let lower = bottom[ix] + fx * (bottom[ix + 1] - bottom[ix]);
        *value = upper + fy * (lower - upper);
    }
}

/// The AVX2 corner lerps: each corner's two table samples of a row are
/// adjacent, so four corners take four 128-bit loads per table row,
/// interleaved into the `a` and `b` vectors of the lerp.
#[cfg(target_arch = "x86_64")]
mod lanes {
    use pulp::bytemuck::cast;
    use pulp::x86::V3;
    use std::arch::x86_64::{__m128d, __m256d};

    use super::{CornerLerps, corner_lerps_scalar};

    pub(super) struct CornerLerpsV3<'a> {
        pub(super) v3: V3,
        pub(super) lerps: CornerLerps<'a>,
    }

    /// `[line[ix], line[ix + 1]]`, with a no-op `min` (the caller keeps
    /// every cell at most `last = line.len() − 2`) that lets the compiler
    /// drop the bounds checks.
    #[inline(always)]
    fn pair(line: &[f64], last: usize, ix: usize) -> __m128d {
        let ix = ix.min(last);
        cast([line[ix], line[ix + 1]])
    }

    /// The pairs of four corners as `([a0, a1, a2, a3], [b0, b1, b2, b3])`.
    #[inline(always)]
    fn gather(v3: V3, line: &[f64], last: usize, ix: &[usize; 4]) -> (__m256d, __m256d) {
        let avx = v3.avx;
        let even = avx._mm256_set_m128d(pair(line, last, ix[2]), pair(line, last, ix[0]));
        let odd = avx._mm256_set_m128d(pair(line, last, ix[3]), pair(line, last, ix[1]));
        (
            avx._mm256_unpacklo_pd(even, odd),
            avx._mm256_unpackhi_pd(even, odd),
        )
    }

    /// `a + f·(b − a)`, a multiply and an add (not fused).
    #[inline(always)]
    fn lerp(v3: V3, a: __m256d, b: __m256d, f: __m256d) -> __m256d {
        let avx = v3.avx;
        avx._mm256_add_pd(a, avx._mm256_mul_pd(f, avx._mm256_sub_pd(b, a)))
    }

    impl pulp::WithSimd for CornerLerpsV3<'_> {
        type Output = ();

        #[inline(always)]
        fn with_simd<S: pulp::Simd>(self, _simd: S) {
            let CornerLerpsV3 { v3, lerps } = self;
            let CornerLerps {
                top,
                bottom,
                cells,
                fractions,
                fy,
                row,
            } = lerps;
            let avx = v3.avx;
            if top.len() < 2 || bottom.len() != top.len() {
                return corner_lerps_scalar(CornerLerps {
                    top,
                    bottom,
                    cells,
                    fractions,
                    fy,
                    row,
                });
            }
            // the largest cell whose right sample is inside the rows
            let last = top.len() - 2;
            let n = row.len().min(cells.len()).min(fractions.len());
            let whole = n - n % 4;
            let (row4, _) = row[..whole].as_chunks_mut::<4>();
            let (cells4, _) = cells[..whole].as_chunks::<4>();
            let (fractions4, _) = fractions[..whole].as_chunks::<4>();
            let fy_lanes = avx._mm256_set1_pd(fy);
            for ((value, ix), fx) in row4.iter_mut().zip(cells4).zip(fractions4) {
                let fx: __m256d = cast(*fx);
                let (a, b) = gather(v3, top, last, ix);
                let upper = lerp(v3, a, b, fx);
                let (c, d) = gather(v3, bottom, last, ix);
                let lower = lerp(v3, c, d, fx);
                *value = cast(lerp(v3, upper, lower, fy_lanes));
            }
            corner_lerps_scalar(CornerLerps {
                top,
                bottom,
                cells: &cells[whole..n],
                fractions: &fractions[whole..n],
                fy,
                row: &mut row[whole..n],
            });
        }
    }
}

/// [`crate::map::split`] for a coordinate already known to lie in `[0, n]`
/// up to rounding (and below 2^31): a tiny negative goes to cell 0 and
/// `min` keeps `n` in the last cell, so indices stay in bounds and the
/// fraction is off by at most the rounding slip.
#[inline]
fn split_inside(e: f64, n: usize) -> (usize, f64) {
    // via i32: a shorter conversion than the saturating f64 → u64 one
    let i = ((e as i32).max(0) as usize).min(n - 1);
    (i, e - i as f64)
}

/// Side of the pixel tiles the rotated render walks.
const ROTATED_TILE: usize = 16;

/// Non-zero yaw: each pixel's axis-aligned square around its rotated centre.
/// The square's two column edges and two row edges are split into table cells
/// once each; the four corner values then need sixteen table reads.
fn render_rotated(map: &Map, u0: f64, v0: f64, g: f64, yaw: f64, n: usize, out: &mut [f32]) {
    let w = map.width() as usize;
    let h = map.height() as usize;
    let stride = w + 1;
    let sat = map.sat();
    let (sin, cos) = yaw.sin_cos();
    let c = (n as f64 - 1.0) / 2.0;
    let half = g / 2.0;
    let inverse_area = 1.0 / (g * g);
    // The footprint check guarantees every edge lies in [0, W] x [0, H];
    // `split` clamps anyway, so a rounding slip cannot index out of bounds.
    let row_pair = |iy: usize, fy: f64, ix0: usize, fx0: f64, ix1: usize, fx1: f64| {
        let top = iy * stride;
        let bottom = top + stride;
        let lerp = |base: usize, ix: usize, fx: f64| {
            let a = sat[base + ix];
            a + fx * (sat[base + ix + 1] - a)
        };
        let upper0 = lerp(top, ix0, fx0);
        let upper1 = lerp(top, ix1, fx1);
        let lower0 = lerp(bottom, ix0, fx0);
        let lower1 = lerp(bottom, ix1, fx1);
        // I(x1, y) − I(x0, y) at this row edge
        let upper = upper1 - upper0;
        let lower = lower1 - lower0;
        upper + fy * (lower - upper)
    };
    // Tiles of camera pixels, so that the table rows a tile reads stay in
    // cache (a rotated image row crosses hundreds of table rows).
    let (du, dv) = (g * cos, g * sin);
    for tile_i in (0..n).step_by(ROTATED_TILE) {
        for tile_j in (0..n).step_by(ROTATED_TILE) {
            for i in tile_i..(tile_i + ROTATED_TILE).min(n) {
                let b = i as f64 - c;
                let a = tile_j as f64 - c;
                let mut eu = u0 + 0.5 + g * (cos * a - sin * b);
                let mut ev = v0 + 0.5 + g * (sin * a + cos * b);
                let row = &mut out[i * n..(i + 1) * n];
                for pixel in &mut row[tile_j..(tile_j + ROTATED_TILE).min(n)] {
                    let (ix0, fx0) = split_inside(eu - half, w);
                    let (ix1, fx1) = split_inside(eu + half, w);
                    let (iy0, fy0) = split_inside(ev - half, h);
                    let (iy1, fy1) = split_inside(ev + half, h);
                    let sum = row_pair(iy1, fy1, ix0, fx0, ix1, fx1)
                        - row_pair(iy0, fy0, ix0, fx0, ix1, fx1);
                    *pixel = (sum * inverse_area) as f32;
                    eu += du;
                    ev += dv;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    proptest! {
        /// The dispatched corner lerps (AVX2 here) give the scalar loop's bits.
        #[test]
        fn corner_lerps_in_lanes_equal_the_scalar_ones(
            width in 2_usize..60,
            seed in proptest::collection::vec(0.0_f64..1000.0, 122),
            edges in proptest::collection::vec((0.0_f64..1.0, 0.0_f64..1.0), 0..40),
            fy in 0.0_f64..1.0,
        ) {
            let top = &seed[..width];
            let bottom = &seed[61..61 + width];
            let (cells, fractions): (Vec<usize>, Vec<f64>) = edges
                .iter()
                .map(|&(at, f)| (((at * (width - 1) as f64) as usize).min(width - 2), f))
                .unzip();
            let run = |scalar: bool| {
                let mut row = vec![0.0_f64; cells.len()];
                let lerps = CornerLerps { top, bottom, cells: &cells, fractions: &fractions, fy, row: &mut row };
                if scalar { corner_lerps_scalar(lerps) } else { corner_lerps(lerps) }
                row.into_iter().map(f64::to_bits).collect::<Vec<_>>()
            };
            prop_assert_eq!(run(false), run(true));
        }
    }
}
