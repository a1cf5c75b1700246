//! Bilinear sampling of an `f32` plane: at `f64` coordinates with an inside
//! test or clamped to the border ([`PlaneView`]), along a line in 32.32 fixed
//! point ([`FixedPointWalk`]), and as `f32` weights over a window of a padded
//! pyramid level ([`BilinearWeights`]).
//!
//! Pixel centres are at integer coordinates. With `(x₀, y₀)` the cell's
//! top-left sample (`x₀ = min(⌊x⌋, w − 2)`) and `(f_x, f_y)` the fractions,
//! the first two evaluate the same lerps, in this order, in `f32`:
//!
//! ```text
//! top = a + f_x·(b − a),   bottom = c + f_x·(d − c),   value = top + f_y·(bottom − top)
//! ```
//!
//! with `a, b` the samples at `(x₀, y₀)`, `(x₀+1, y₀)` and `c, d` the row
//! below. [`BilinearWeights`] uses the weighted form
//! `w₀₀·a + w₀₁·b + w₁₀·c + w₁₁·d` (`w₀₀ = (1 − f_x)(1 − f_y)`, …) with `f32`
//! coordinates, which rounds differently: it is the one Lucas–Kanade's
//! numbers were made with, so it stays a separate, named sampler.
//!
//! # Examples
//!
//! ```
//! use entropy_image::sample::{FixedPointWalk, PlaneView};
//!
//! // A 3 × 2 plane: 0 1 2 / 10 11 12.
//! let data = [0.0, 1.0, 2.0, 10.0, 11.0, 12.0];
//! let view = PlaneView::new(&data, 3, 2).ok_or("short data")?;
//! assert_eq!(view.bilinear(0.5, 0.5), Some(5.5));
//! assert_eq!(view.bilinear(2.5, 0.0), None); // outside [0, w − 1]
//! assert_eq!(view.bilinear_clamped(2.5, -1.0), 2.0);
//!
//! // The same samples along a row, in fixed point.
//! let mut walk = FixedPointWalk::new((0.25, 0.5), (0.5, 0.0));
//! let mut row = Vec::new();
//! for _ in 0..4 {
//!     row.push(walk.sample(&view).ok_or("outside")?);
//!     walk.advance();
//! }
//! assert_eq!(row, [5.25, 5.75, 6.25, 6.75]);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::Plane;
use crate::pyramid::Level;

/// One in 32.32 fixed point.
const FIXED_ONE: f64 = 4_294_967_296.0;
/// The weight of one fixed-point unit.
const FIXED_STEP: f32 = 1.0 / 4_294_967_296.0;
/// Bits of the fraction in 32.32 fixed point.
const FIXED_BITS: u32 = 32;

/// The bilinear lerps of one cell: `a, b` the top samples, `c, d` the bottom
/// ones, `(fx, fy)` the fractions.
#[inline(always)]
fn lerp_cell(a: f32, b: f32, c: f32, d: f32, fx: f32, fy: f32) -> f32 {
    let top = a + fx * (b - a);
    let bottom = c + fx * (d - c);
    top + fy * (bottom - top)
}

/// A borrowed `width × height` plane of `f32` samples, row `y` starting at
/// `y·stride` of its slice (a [`Plane`], or the inside of a padded
/// [`Level`]).
#[derive(Clone, Copy, Debug)]
pub struct PlaneView<'a> {
    data: &'a [f32],
    width: usize,
    height: usize,
    stride: usize,
}

impl<'a> PlaneView<'a> {
    /// Row-major samples with rows `width` apart; `None` when `data` holds
    /// fewer than `width·height` samples or a side is zero.
    #[must_use]
    pub fn new(data: &'a [f32], width: usize, height: usize) -> Option<Self> {
        (width > 0 && height > 0 && data.len() >= width * height)
            .then(|| Self::strided(data, width, height, width))
    }

    /// A plane's samples; `None` for an empty plane.
    #[must_use]
    pub fn of_plane(plane: &'a Plane) -> Option<Self> {
        Self::new(
            plane.as_raw(),
            plane.width() as usize,
            plane.height() as usize,
        )
    }

    /// Rows `stride` apart (the caller guarantees the slice holds them).
    pub(crate) fn strided(data: &'a [f32], width: usize, height: usize, stride: usize) -> Self {
        Self {
            data,
            width,
            height,
            stride,
        }
    }

    /// Samples per row.
    #[inline]
    #[must_use]
    pub fn width(&self) -> usize {
        self.width
    }

    /// Rows.
    #[inline]
    #[must_use]
    pub fn height(&self) -> usize {
        self.height
    }

    /// Row `y` (`width` samples); the caller keeps `y < height`.
    #[inline]
    pub(crate) fn row(&self, y: usize) -> &'a [f32] {
        &self.data[y * self.stride..y * self.stride + self.width]
    }

    /// Sample `(x, y)`, `None` outside.
    #[inline]
    #[must_use]
    pub fn get(&self, x: usize, y: usize) -> Option<f32> {
        if x < self.width && y < self.height {
            self.data.get(y * self.stride + x).copied()
        } else {
            None
        }
    }

    /// `(x, y)` lies in `[0, w − 1] × [0, h − 1]`, where bilinear sampling
    /// needs no border (false for NaN).
    #[inline]
    #[must_use]
    pub fn contains(&self, x: f64, y: f64) -> bool {
        (0.0..=self.width as f64 - 1.0).contains(&x)
            && (0.0..=self.height as f64 - 1.0).contains(&y)
    }

    /// The bilinear sample at `(x, y)`, `None` outside
    /// [`PlaneView::contains`].
    #[inline]
    #[must_use]
    pub fn bilinear(&self, x: f64, y: f64) -> Option<f32> {
        self.contains(x, y).then(|| self.lerp(x, y))
    }

    /// The bilinear sample at `(x, y)` clamped into `[0, w − 1] × [0, h − 1]`
    /// (the border extends outward; NaN gives NaN).
    #[inline]
    #[must_use]
    pub fn bilinear_clamped(&self, x: f64, y: f64) -> f32 {
        let x = x.clamp(0.0, self.width.saturating_sub(1) as f64);
        let y = y.clamp(0.0, self.height.saturating_sub(1) as f64);
        self.lerp(x, y)
    }

    /// The lerps of the cell of `(x, y)`, which the callers keep inside.
    #[inline(always)]
    fn lerp(&self, x: f64, y: f64) -> f32 {
        // `as usize` truncates toward zero and saturates below at 0, which
        // for every input (negative and NaN included) equals
        // `floor() as usize` — without a libm call per sample on targets
        // without SSE4.1
        let x0 = (x as usize).min(self.width.saturating_sub(2));
        let y0 = (y as usize).min(self.height.saturating_sub(2));
        let fx = (x - x0 as f64) as f32;
        let fy = (y - y0 as f64) as f32;
        let i = y0 * self.stride + x0;
        if self.width >= 2 && self.height >= 2 {
            // the usual case: one bounds check for the whole cell
            let stride = self.stride;
            if let Some(q) = self.data.get(i..i + stride + 2) {
                return lerp_cell(q[0], q[1], q[stride], q[stride + 1], fx, fy);
            }
        }
        let dx = usize::from(x0 + 1 < self.width);
        let dy = if y0 + 1 < self.height { self.stride } else { 0 };
        let at = |k: usize| self.data.get(k).copied().unwrap_or(f32::NAN);
        lerp_cell(at(i), at(i + dx), at(i + dy), at(i + dy + dx), fx, fy)
    }
}

impl PlaneView<'_> {
    /// [`PlaneView::bilinear_clamped`] at `out.len()` points of a line:
    /// `out[k]` is the sample at `(a.0 + b.0·c, a.1 + b.1·c)` with
    /// `c = (first + k·step) as f64`, four to an AVX2 vector when the CPU has
    /// it (the same `f64` positions, clamps, cells and fractions, and the
    /// same `f32` lerps, so the same bits; property test
    /// `bilinear_clamped_line_equals_the_point_samples`).
    pub fn bilinear_clamped_line(
        &self,
        a: (f64, f64),
        b: (f64, f64),
        first: usize,
        step: usize,
        out: &mut [f32],
    ) {
        #[cfg(target_arch = "x86_64")]
        if let Some(v3) = pulp::x86::V3::try_new() {
            // finite coefficients (no NaN position), columns exact in f64,
            // cells and indices in i32
            let limit = 1_usize << 30;
            let fits = [a.0, a.1, b.0, b.1].iter().all(|v| v.is_finite())
                && self.width >= 2
                && self.height >= 2
                && first
                    .checked_add(step.saturating_mul(out.len()))
                    .is_some_and(|c| c < limit)
                && self
                    .height
                    .checked_mul(self.stride)
                    .is_some_and(|v| v < limit);
            if fits {
                return pulp::Simd::vectorize(
                    v3,
                    line::LineV3 {
                        v3,
                        view: *self,
                        a,
                        b,
                        first,
                        step,
                        out,
                    },
                );
            }
        }
        self.bilinear_clamped_line_scalar(a, b, first, step, out);
    }

    /// [`PlaneView::bilinear_clamped_line`] one point at a time (the reference).
    fn bilinear_clamped_line_scalar(
        &self,
        a: (f64, f64),
        b: (f64, f64),
        first: usize,
        step: usize,
        out: &mut [f32],
    ) {
        for (k, o) in out.iter_mut().enumerate() {
            let c = (first + k * step) as f64;
            *o = self.bilinear_clamped(a.0 + b.0 * c, a.1 + b.1 * c);
        }
    }
}

/// The AVX2 lanes of [`PlaneView::bilinear_clamped_line`]: positions,
/// clamps (Rust's `clamp`: a compare and a select each, so `−0.0` stays),
/// cells (truncation, as `as usize` on `[0, w − 1]`) and fractions in four
/// `f64` lanes, the cells' samples loaded one by one, the lerps in four
/// `f32` lanes.
#[cfg(target_arch = "x86_64")]
mod line {
    use pulp::bytemuck::cast;
    use pulp::x86::V3;
    use std::arch::x86_64::{__m128, __m256d, _CMP_GT_OQ, _CMP_LT_OQ};

    use super::PlaneView;

    pub(super) struct LineV3<'a, 'v> {
        pub(super) v3: V3,
        pub(super) view: PlaneView<'v>,
        pub(super) a: (f64, f64),
        pub(super) b: (f64, f64),
        pub(super) first: usize,
        pub(super) step: usize,
        pub(super) out: &'a mut [f32],
    }

    /// `v.clamp(0.0, max)` in lanes (for non-NaN `v`).
    #[inline(always)]
    fn clamp(v3: V3, v: __m256d, max: __m256d) -> __m256d {
        let avx = v3.avx;
        let zero = avx._mm256_setzero_pd();
        let v = avx._mm256_blendv_pd(v, zero, avx._mm256_cmp_pd::<_CMP_LT_OQ>(v, zero));
        avx._mm256_blendv_pd(v, max, avx._mm256_cmp_pd::<_CMP_GT_OQ>(v, max))
    }

    /// `a + f·(b − a)` in four `f32` lanes (not fused).
    #[inline(always)]
    fn lerp(v3: V3, a: __m128, b: __m128, f: __m128) -> __m128 {
        let sse = v3.sse;
        sse._mm_add_ps(a, sse._mm_mul_ps(f, sse._mm_sub_ps(b, a)))
    }

    impl pulp::WithSimd for LineV3<'_, '_> {
        type Output = ();

        #[inline(always)]
        fn with_simd<S: pulp::Simd>(self, _simd: S) {
            let LineV3 {
                v3,
                view,
                a,
                b,
                first,
                step,
                out,
            } = self;
            let (avx, sse2, sse41) = (v3.avx, v3.sse2, v3.sse4_1);
            let (w, h, stride) = (view.width, view.height, view.stride);
            let (max_x, max_y) = (
                avx._mm256_set1_pd(w as f64 - 1.0),
                avx._mm256_set1_pd(h as f64 - 1.0),
            );
            // the callers keep every cell below 2³⁰
            let (last_x, last_y) = (
                sse2._mm_set1_epi32((w - 2) as i32),
                sse2._mm_set1_epi32((h - 2) as i32),
            );
            let stride_lanes = sse2._mm_set1_epi32(stride as i32);
            let (ax, ay) = (avx._mm256_set1_pd(a.0), avx._mm256_set1_pd(a.1));
            let (bx, by) = (avx._mm256_set1_pd(b.0), avx._mm256_set1_pd(b.1));
            let column = |k: usize| (first + k * step) as f64;
            let mut c: __m256d = cast([column(0), column(1), column(2), column(3)]);
            let advance = avx._mm256_set1_pd((4 * step) as f64);
            let (whole, tail) = out.as_chunks_mut::<4>();
            let done = 4 * whole.len();
            for (block, o) in whole.iter_mut().enumerate() {
                let x = clamp(v3, avx._mm256_add_pd(ax, avx._mm256_mul_pd(bx, c)), max_x);
                let y = clamp(v3, avx._mm256_add_pd(ay, avx._mm256_mul_pd(by, c)), max_y);
                c = avx._mm256_add_pd(c, advance);
                let x0 = sse41._mm_min_epi32(avx._mm256_cvttpd_epi32(x), last_x);
                let y0 = sse41._mm_min_epi32(avx._mm256_cvttpd_epi32(y), last_y);
                let fx = avx._mm256_cvtpd_ps(avx._mm256_sub_pd(x, avx._mm256_cvtepi32_pd(x0)));
                let fy = avx._mm256_cvtpd_ps(avx._mm256_sub_pd(y, avx._mm256_cvtepi32_pd(y0)));
                let index: [i32; 4] =
                    cast(sse2._mm_add_epi32(sse41._mm_mullo_epi32(y0, stride_lanes), x0));
                let mut corners = [[0.0_f32; 4]; 4];
                let mut inside = true;
                for (lane, &i) in index.iter().enumerate() {
                    let i = i as usize;
                    match view.data.get(i..i + stride + 2) {
                        Some(q) => {
                            corners[0][lane] = q[0];
                            corners[1][lane] = q[1];
                            corners[2][lane] = q[stride];
                            corners[3][lane] = q[stride + 1];
                        }
                        None => inside = false,
                    }
                }
                if inside {
                    let [ca, cb, cc, cd] = corners.map(cast::<[f32; 4], __m128>);
                    let top = lerp(v3, ca, cb, fx);
                    let bottom = lerp(v3, cc, cd, fx);
                    *o = cast(lerp(v3, top, bottom, fy));
                } else {
                    // (a view whose slice ends short of a cell) point by point
                    view.bilinear_clamped_line_scalar(a, b, first + 4 * block * step, step, o);
                }
            }
            view.bilinear_clamped_line_scalar(a, b, first + done * step, step, tail);
        }
    }
}

/// Bilinear samples at equal steps along a line, the position kept in 32.32
/// fixed point (the integer part is the cell, the fraction its weight, 2⁻³²
/// px per unit), so that a row of samples costs two integer adds per step
/// and no float-to-int conversion. The cell is clamped to the plane; the
/// caller keeps the positions inside (see [`PlaneView::contains`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FixedPointWalk {
    x: i64,
    y: i64,
    dx: i64,
    dy: i64,
}

impl FixedPointWalk {
    /// Start at `start = (x, y)`, move by `step = (dx, dy)` per
    /// [`FixedPointWalk::advance`] (both rounded to 2⁻³² px).
    #[must_use]
    pub fn new(start: (f64, f64), step: (f64, f64)) -> Self {
        let fixed = |v: f64| (v * FIXED_ONE).round() as i64;
        Self {
            x: fixed(start.0),
            y: fixed(start.1),
            dx: fixed(step.0),
            dy: fixed(step.1),
        }
    }

    /// Move one step.
    #[inline(always)]
    pub fn advance(&mut self) {
        self.x += self.dx;
        self.y += self.dy;
    }

    /// The bilinear sample of `view` at the current position; `None` when
    /// its cell is not inside the view's slice.
    #[inline(always)]
    #[must_use]
    pub fn sample(&self, view: &PlaneView<'_>) -> Option<f32> {
        let (max_x, max_y) = (view.width as i64 - 2, view.height as i64 - 2);
        let x0 = (self.x >> FIXED_BITS).min(max_x).max(0);
        let y0 = (self.y >> FIXED_BITS).min(max_y).max(0);
        let fx = (self.x - (x0 << FIXED_BITS)) as f32 * FIXED_STEP;
        let fy = (self.y - (y0 << FIXED_BITS)) as f32 * FIXED_STEP;
        let stride = view.stride;
        let i = y0 as usize * stride + x0 as usize;
        let q = view.data.get(i..i + stride + 2)?;
        Some(lerp_cell(q[0], q[1], q[stride], q[stride + 1], fx, fy))
    }

    /// The samples at this position and the next `out.len() − 1` steps into
    /// `out` (the walk itself does not move): exactly
    /// [`FixedPointWalk::sample`] then [`FixedPointWalk::advance`], repeated,
    /// in one tight loop. `false` (with `out` partly written) when a cell is
    /// not inside the view's slice.
    ///
    /// ```
    /// use entropy_image::sample::{FixedPointWalk, PlaneView};
    ///
    /// let data = [0.0, 1.0, 2.0, 10.0, 11.0, 12.0];
    /// let view = PlaneView::new(&data, 3, 2).ok_or("short data")?;
    /// let mut row = [0.0; 4];
    /// assert!(FixedPointWalk::new((0.25, 0.5), (0.5, 0.0)).sample_row(&view, &mut row));
    /// assert_eq!(row, [5.25, 5.75, 6.25, 6.75]);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    #[inline]
    #[must_use]
    pub fn sample_row(&self, view: &PlaneView<'_>, out: &mut [f32]) -> bool {
        let (max_x, max_y) = (view.width as i64 - 2, view.height as i64 - 2);
        let stride = view.stride;
        let data = view.data;
        let (mut x, mut y) = (self.x, self.y);
        for o in out.iter_mut() {
            let x0 = (x >> FIXED_BITS).min(max_x).max(0);
            let y0 = (y >> FIXED_BITS).min(max_y).max(0);
            let fx = (x - (x0 << FIXED_BITS)) as f32 * FIXED_STEP;
            let fy = (y - (y0 << FIXED_BITS)) as f32 * FIXED_STEP;
            let i = y0 as usize * stride + x0 as usize;
            let Some(q) = data.get(i..i + stride + 2) else {
                return false;
            };
            *o = lerp_cell(q[0], q[1], q[stride], q[stride + 1], fx, fy);
            x += self.dx;
            y += self.dy;
        }
        true
    }
}

/// The four samples of each cell along a row, kept by the caller of
/// [`FixedPointWalk::sample_row_lanes`] so that a row costs no allocation.
/// Stored in blocks of eight cells: the block's top-left samples,
/// then its top-right, bottom-left and bottom-right ones, so that the
/// gathering loop writes through one pointer and the lanes read whole
/// vectors.
#[derive(Clone, Debug, Default)]
pub struct RowCorners {
    blocks: Vec<f32>,
}

/// Cells per block of [`RowCorners`] (a multiple of every lane count).
const CORNER_BLOCK: usize = 8;

/// Bits of the fraction kept by [`FixedPointWalk::sample_row_lanes`]: 23, the
/// mantissa of an `f32` in `[1, 2)`.
const LANE_FRACTION_BITS: u32 = 23;
/// The bits of `1.0_f32`, or-ed with a 23-bit fraction to make `1 + f`.
const ONE_BITS_F32: u32 = 0x3F80_0000;

/// The lerps of a row in SIMD lanes, for each of `P` planes of one walk:
/// `out[p] = lerp_cell(a, b, c, d, fx, fy)` with the corners of plane `p`
/// and the fractions (made once, shared by the planes) in lanes from the
/// low 32 bits of the fixed-point positions (`frac(x_k) = x_lo + k·dx_lo`
/// wrapping, its top 23 bits as `(1 + f) − 1`, exact).
struct LerpRow<'a, const P: usize> {
    /// Per plane, [`RowCorners`]' blocks for `out[p].len()` cells.
    corners: [&'a [f32]; P],
    /// Low 32 bits of the start and of the step, x then y.
    fraction: [u32; 4],
    /// Per plane, the row (all of one length).
    out: [&'a mut [f32]; P],
}

/// `(1 + f) − 1` from the top [`LANE_FRACTION_BITS`] of each lane's 32-bit
/// fraction `bits` (exact: the subtraction is of two nearby floats).
#[inline(always)]
fn lane_fraction<S: pulp::Simd>(
    simd: S,
    bits: S::u32s,
    shift: S::u32s,
    one_bits: S::u32s,
    one: S::f32s,
) -> S::f32s {
    let one_plus = simd.or_u32s(simd.wrapping_dyn_shr_u32s(bits, shift), one_bits);
    simd.sub_f32s(simd.transmute_f32s_u32s(one_plus), one)
}

/// [`lerp_cell`] in lanes (separate multiplies and adds, never fused, so
/// that every instruction set gives the same bits).
#[inline(always)]
fn lerp_lanes<S: pulp::Simd>(
    simd: S,
    [a, b, c, d]: [S::f32s; 4],
    fx: S::f32s,
    fy: S::f32s,
) -> S::f32s {
    let top = simd.add_f32s(a, simd.mul_f32s(fx, simd.sub_f32s(b, a)));
    let bottom = simd.add_f32s(c, simd.mul_f32s(fx, simd.sub_f32s(d, c)));
    simd.add_f32s(top, simd.mul_f32s(fy, simd.sub_f32s(bottom, top)))
}

impl<const P: usize> pulp::WithSimd for LerpRow<'_, P> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        let [x_lo, dx_lo, y_lo, dy_lo] = self.fraction;
        let lanes = S::F32_LANES;
        if lanes == 0 || !CORNER_BLOCK.is_multiple_of(lanes) {
            lerp_row_scalar(self);
            return;
        }
        // vectors per block
        let per = CORNER_BLOCK / lanes;
        // lane l of the first vector at position l
        let (mut iota_x, mut iota_y) = ([0_u32; CORNER_BLOCK], [0_u32; CORNER_BLOCK]);
        for (k, (ix, iy)) in iota_x.iter_mut().zip(iota_y.iter_mut()).enumerate() {
            *ix = x_lo.wrapping_add(dx_lo.wrapping_mul(k as u32));
            *iy = y_lo.wrapping_add(dy_lo.wrapping_mul(k as u32));
        }
        let mut fx_bits = simd.partial_load_u32s(&iota_x[..lanes]);
        let mut fy_bits = simd.partial_load_u32s(&iota_y[..lanes]);
        let step_x = simd.splat_u32s(dx_lo.wrapping_mul(lanes as u32));
        let step_y = simd.splat_u32s(dy_lo.wrapping_mul(lanes as u32));
        let (shift, one_bits) = (
            simd.splat_u32s(32 - LANE_FRACTION_BITS),
            simd.splat_u32s(ONE_BITS_F32),
        );
        let one = simd.splat_f32s(1.0);
        let fraction = |bits| lane_fraction(simd, bits, shift, one_bits, one);
        let corners = self.corners.map(|c| S::as_simd_f32s(c).0);
        // vector t of the row: corner q of it at block·4·per + q·per + v
        let corner = |corners: &[S::f32s], t: usize| {
            let at = (t / per) * 4 * per + t % per;
            [
                corners[at],
                corners[at + per],
                corners[at + 2 * per],
                corners[at + 3 * per],
            ]
        };
        let mut outs = self.out.map(|o| S::as_mut_simd_f32s(o));
        let whole = outs.first().map_or(0, |(head, _)| head.len());
        for t in 0..whole {
            let (fx, fy) = (fraction(fx_bits), fraction(fy_bits));
            for ((head, _), plane) in outs.iter_mut().zip(&corners) {
                head[t] = lerp_lanes(simd, corner(plane, t), fx, fy);
            }
            fx_bits = simd.add_u32s(fx_bits, step_x);
            fy_bits = simd.add_u32s(fy_bits, step_y);
        }
        // the last cells through the same lane arithmetic (one partial vector)
        let (fx, fy) = (fraction(fx_bits), fraction(fy_bits));
        for ((_, tail), plane) in outs.iter_mut().zip(&corners) {
            if !tail.is_empty() {
                let value = lerp_lanes(simd, corner(plane, whole), fx, fy);
                simd.partial_store_f32s(tail, value);
            }
        }
    }
}

/// [`LerpRow`] one cell at a time, for a lane count that does not divide
/// [`CORNER_BLOCK`] (none of pulp's today): the same operations, so the same bits.
fn lerp_row_scalar<const P: usize>(row: LerpRow<'_, P>) {
    let [x_lo, dx_lo, y_lo, dy_lo] = row.fraction;
    let fraction =
        |bits: u32| f32::from_bits((bits >> (32 - LANE_FRACTION_BITS)) | ONE_BITS_F32) - 1.0;
    for (out, corners) in row.out.into_iter().zip(row.corners) {
        for (k, o) in out.iter_mut().enumerate() {
            let at = (k / CORNER_BLOCK) * 4 * CORNER_BLOCK + k % CORNER_BLOCK;
            let q = |corner: usize| corners[at + corner * CORNER_BLOCK];
            let fx = fraction(x_lo.wrapping_add(dx_lo.wrapping_mul(k as u32)));
            let fy = fraction(y_lo.wrapping_add(dy_lo.wrapping_mul(k as u32)));
            *o = lerp_cell(q(0), q(1), q(2), q(3), fx, fy);
        }
    }
}

/// The gather of [`FixedPointWalk::sample_row_lanes`] for each of `P`
/// planes of one walk: the four samples of each of the row's `n` cells
/// into each plane's [`RowCorners`] blocks. The cells' plane indices
/// `⌊y⌋·stride + ⌊x⌋` are made once, in 32-bit lanes (the 32.32 positions
/// as low and high words, the low words' carries added to the high ones:
/// the same integers as the 64-bit walk), then the loads are scalar (no
/// safe gather instruction), plane by plane. Only for a row whose cells
/// are all unclamped, whose indices fit in 32 bits and whose cells lie
/// inside every plane's `data` (the caller checks all three: the lanes
/// clamp an index to the last cell instead of checking it). The same
/// samples as [`gather_scalar`], so the same bits (property test
/// `corner_gather_equals_the_scalar_gather`).
struct CornerGather<'a, const P: usize> {
    /// Per plane, its samples (rows `stride` apart).
    data: [&'a [f32]; P],
    stride: usize,
    /// The first cell's position, x then y, in 32.32 fixed point.
    start: [i64; 2],
    /// The step per cell, x then y.
    step: [i64; 2],
    /// Cells in the row.
    n: usize,
    /// Per plane, `n.div_ceil(CORNER_BLOCK)` blocks of `4·CORNER_BLOCK`
    /// samples.
    blocks: [&'a mut [f32]; P],
}

/// [`CornerGather`] one cell at a time with 64-bit positions (the reference
/// of the lanes, and the path of a lane count that does not divide
/// [`CORNER_BLOCK`]); `false` when a cell is outside a plane's `data`.
fn gather_scalar<const P: usize>(g: CornerGather<'_, P>) -> bool {
    let CornerGather {
        data,
        stride,
        start: [mut x, mut y],
        step: [dx, dy],
        n,
        mut blocks,
    } = g;
    for b in 0..n.div_ceil(CORNER_BLOCK) {
        let cells = n.saturating_sub(b * CORNER_BLOCK).min(CORNER_BLOCK);
        for lane in 0..cells {
            let i = (y >> FIXED_BITS) as usize * stride + (x >> FIXED_BITS) as usize;
            for (plane, blocks) in data.iter().zip(blocks.iter_mut()) {
                let Some(q) = plane.get(i..i + stride + 2) else {
                    return false;
                };
                let block = &mut blocks[b * 4 * CORNER_BLOCK..][..4 * CORNER_BLOCK];
                block[lane] = q[0];
                block[CORNER_BLOCK + lane] = q[1];
                block[2 * CORNER_BLOCK + lane] = q[stride];
                block[3 * CORNER_BLOCK + lane] = q[stride + 1];
            }
            x += dx;
            y += dy;
        }
    }
    true
}

/// A 32.32 coordinate in lanes: low and high words.
#[derive(Clone, Copy)]
struct FixedLanes<S: pulp::Simd> {
    lo: S::u32s,
    hi: S::u32s,
}

impl<S: pulp::Simd> FixedLanes<S> {
    /// Lane `l` at `start + l·step` (wrapping, as the 64-bit walk's bits).
    #[inline(always)]
    fn new(simd: S, start: i64, step: i64) -> Self {
        let (mut lo, mut hi) = ([0_u32; CORNER_BLOCK], [0_u32; CORNER_BLOCK]);
        for (k, (l, h)) in lo.iter_mut().zip(hi.iter_mut()).enumerate() {
            let v = start.wrapping_add(step.wrapping_mul(k as i64));
            *l = v as u32;
            *h = (v >> FIXED_BITS) as u32;
        }
        let lanes = S::U32_LANES.min(CORNER_BLOCK);
        Self {
            lo: simd.partial_load_u32s(&lo[..lanes]),
            hi: simd.partial_load_u32s(&hi[..lanes]),
        }
    }

    /// Add `(lo, hi)`, a 64-bit step split in words: the low words wrap,
    /// their carry goes into the high words.
    #[inline(always)]
    fn add(self, simd: S, step: Self) -> Self {
        let lo = simd.add_u32s(self.lo, step.lo);
        // a carry out of the low word: the sum wrapped below an addend
        let carry = simd.select_u32s(
            simd.less_than_u32s(lo, self.lo),
            simd.splat_u32s(1),
            simd.splat_u32s(0),
        );
        let hi = simd.add_u32s(simd.add_u32s(self.hi, step.hi), carry);
        Self { lo, hi }
    }
}

impl<const P: usize> pulp::WithSimd for CornerGather<'_, P> {
    type Output = bool;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) -> bool {
        let lanes = S::U32_LANES;
        if lanes == 0 || !CORNER_BLOCK.is_multiple_of(lanes) {
            return gather_scalar(self);
        }
        let CornerGather {
            data,
            stride,
            start,
            step,
            n,
            mut blocks,
        } = self;
        // vectors per block
        let per = CORNER_BLOCK / lanes;
        // the largest index whose cell is inside every plane's `data`
        let Some(last) = data
            .iter()
            .map(|d| d.len())
            .min()
            .and_then(|len| len.checked_sub(stride + 2))
        else {
            return false;
        };
        let mut x = FixedLanes::new(simd, start[0], step[0]);
        let mut y = FixedLanes::new(simd, start[1], step[1]);
        let split = |v: i64| FixedLanes::<S> {
            lo: simd.splat_u32s(v as u32),
            hi: simd.splat_u32s((v >> FIXED_BITS) as u32),
        };
        let (step_x, step_y) = (
            split(step[0].wrapping_mul(lanes as i64)),
            split(step[1].wrapping_mul(lanes as i64)),
        );
        let stride_lanes = simd.splat_u32s(stride as u32);
        let mut index = [0_u32; CORNER_BLOCK];
        for b in 0..n.div_ceil(CORNER_BLOCK) {
            let cells = n.saturating_sub(b * CORNER_BLOCK).min(CORNER_BLOCK);
            let (vectors, _) = S::as_mut_simd_u32s(&mut index);
            for v in vectors.iter_mut().take(per) {
                *v = simd.add_u32s(simd.mul_u32s(y.hi, stride_lanes), x.hi);
                x = x.add(simd, step_x);
                y = y.add(simd, step_y);
            }
            for (plane, blocks) in data.iter().zip(blocks.iter_mut()) {
                let block = &mut blocks[b * 4 * CORNER_BLOCK..][..4 * CORNER_BLOCK];
                for (lane, &i) in index.iter().enumerate().take(cells) {
                    // a no-op (every cell's index is at most `last`, checked
                    // by the caller) that lets the compiler drop the bounds
                    // checks
                    let i = (i as usize).min(last);
                    let q = &plane[i..][..stride + 2];
                    block[lane] = q[0];
                    block[CORNER_BLOCK + lane] = q[1];
                    block[2 * CORNER_BLOCK + lane] = q[stride];
                    block[3 * CORNER_BLOCK + lane] = q[stride + 1];
                }
            }
        }
        true
    }
}

/// [`FixedPointWalk::sample_row_lanes`] (and its multi-plane form) on AVX2
/// in one pass: per block of eight cells the plane indices and the
/// fractions in lanes (once for every plane), then per plane the four
/// corners into registers, the lerps ([`lerp_lanes`]) and the store, with
/// no corner buffer in between. A block whose cells all lie within
/// [`window::REACH`] samples of its first one's (a row through the plane at
/// a scale up to about 1.85 and no row change inside the block, the usual
/// case of a near-identity warp) takes its corners from two 16-sample
/// windows, the block's top and bottom rows, by in-register permutes; any
/// other block (a row change, a larger step, the partial last block, a
/// window past the end of a plane's `data`) loads them cell by cell as
/// [`CornerGather`] does, out of line. The same corners, the same fractions
/// ([`lane_fraction`] of the positions' low words, as [`LerpRow`]) and the
/// same lane arithmetic, so the same bits as the two-pass path (property
/// test `sample_row_lanes_is_the_same_on_every_instruction_set`).
#[cfg(target_arch = "x86_64")]
mod window {
    use pulp::Simd;
    use pulp::bytemuck::cast;
    use pulp::x86::V3;
    use std::arch::x86_64::{__m256, __m256i};

    use super::{
        CORNER_BLOCK, FIXED_BITS, FixedLanes, LANE_FRACTION_BITS, ONE_BITS_F32, lane_fraction,
        lerp_lanes,
    };

    /// Samples per window (two vectors).
    const WINDOW: usize = 16;
    /// The largest offset of a cell from the block's first one that the
    /// window serves (its right neighbour is the window's last sample).
    pub(super) const REACH: u32 = WINDOW as u32 - 2;

    /// One row of samples of each of `P` planes: the cells of the 32.32
    /// walk from `start` by `step`, each cell inside every plane's `data`
    /// (rows `stride` apart) and unclamped, every index below 2³² (the
    /// caller checks all three); the rows `out` all of one length.
    pub(super) struct WindowRow<'a, const P: usize> {
        pub(super) v3: V3,
        pub(super) data: [&'a [f32]; P],
        pub(super) stride: usize,
        pub(super) start: [i64; 2],
        pub(super) step: [i64; 2],
        pub(super) out: [&'a mut [f32]; P],
    }

    /// The samples at `offsets` (each at most 15) of a 16-sample window.
    #[inline(always)]
    fn pick(v3: V3, window: &[f32; WINDOW], offsets: __m256i) -> __m256 {
        let (avx, avx2) = (v3.avx, v3.avx2);
        let [low, high]: [__m256; 2] = cast(*window);
        let low = avx2._mm256_permutevar8x32_ps(low, offsets);
        let high = avx2._mm256_permutevar8x32_ps(high, offsets);
        let upper = cast(avx2._mm256_cmpgt_epi32(offsets, avx._mm256_set1_epi32(7)));
        avx._mm256_blendv_ps(low, high, upper)
    }

    /// The four corners of a block's first `cells` cells in one plane's
    /// `data`, loaded one by one (the other lanes 0): the single-plane
    /// row's [`load_cells_planes`], inline (one plane makes no addresses
    /// ahead of the windows' test).
    #[inline(always)]
    fn load_cells(
        data: &[f32],
        stride: usize,
        last: usize,
        index: &[u32; CORNER_BLOCK],
        cells: usize,
    ) -> [[f32; CORNER_BLOCK]; 4] {
        let mut corners = [[0.0_f32; CORNER_BLOCK]; 4];
        for (lane, &i) in index.iter().enumerate().take(cells) {
            // a no-op (every cell's index is at most `last`, checked by the
            // caller) that lets the compiler drop the bounds checks
            let i = (i as usize).min(last);
            let q = &data[i..][..stride + 2];
            corners[0][lane] = q[0];
            corners[1][lane] = q[1];
            corners[2][lane] = q[stride];
            corners[3][lane] = q[stride + 1];
        }
        corners
    }

    /// Per plane, the four corners of a block's first `cells` cells (of
    /// plane indices `index`), loaded one by one into `out` (the other
    /// lanes left as they are): the blocks the windows do not serve. Out
    /// of line, so that the eight cells' addresses are made only for these
    /// blocks (inlined, the compiler makes them for every block, ahead of
    /// the windows' test).
    #[cold]
    #[inline(never)]
    fn load_cells_planes<const P: usize>(
        data: &[&[f32]; P],
        stride: usize,
        index: &[u32; CORNER_BLOCK],
        cells: usize,
        out: &mut [[[f32; CORNER_BLOCK]; 4]; P],
    ) {
        for (lane, &i) in index.iter().enumerate().take(cells) {
            let i = i as usize;
            for (corners, plane) in out.iter_mut().zip(data) {
                // never `None`: every cell lies inside every plane's data
                // (checked by the caller)
                let Some(q) = plane.get(i..i + stride + 2) else {
                    continue;
                };
                corners[0][lane] = q[0];
                corners[1][lane] = q[1];
                corners[2][lane] = q[stride];
                corners[3][lane] = q[stride + 1];
            }
        }
    }

    /// What a block's corners need of its cells' plane indices alone,
    /// made once for every plane: the first cell's index, each cell's
    /// offset from it and its right neighbour's, and whether the windows
    /// serve the block (all eight cells within [`REACH`] of the first).
    #[derive(Clone, Copy)]
    struct BlockPlan {
        first: usize,
        offsets: __m256i,
        right: __m256i,
        windowed: bool,
    }

    impl BlockPlan {
        /// The plan of a block's first `cells` cells, of plane indices `index`.
        #[inline(always)]
        fn new(v3: V3, index: &[u32; CORNER_BLOCK], cells: usize) -> Self {
            let (avx, avx2) = (v3.avx, v3.avx2);
            let first = index[0] as usize;
            let reach = avx._mm256_set1_epi32(REACH as i32);
            // each cell's offset from the first, unsigned: a cell before the
            // first wraps to a large offset
            let offsets = avx2._mm256_sub_epi32(cast(*index), avx._mm256_set1_epi32(first as i32));
            let near = avx2._mm256_cmpeq_epi32(avx2._mm256_max_epu32(offsets, reach), reach);
            Self {
                first,
                offsets,
                right: avx2._mm256_add_epi32(offsets, avx._mm256_set1_epi32(1)),
                windowed: cells == CORNER_BLOCK && avx._mm256_movemask_ps(cast(near)) == 0xFF,
            }
        }

        /// The four corners of the block's cells in one plane's `data`
        /// from its two windows (`None` when a window is not inside `data`).
        #[inline(always)]
        fn window_corners(self, v3: V3, data: &[f32], stride: usize) -> Option<[pulp::f32x8; 4]> {
            let first = self.first;
            let top = data.get(first..).and_then(<[f32]>::first_chunk::<WINDOW>)?;
            let bottom = data
                .get(first + stride..)
                .and_then(<[f32]>::first_chunk::<WINDOW>)?;
            Some(
                [
                    pick(v3, top, self.offsets),
                    pick(v3, top, self.right),
                    pick(v3, bottom, self.offsets),
                    pick(v3, bottom, self.right),
                ]
                .map(cast),
            )
        }
    }

    /// Per plane, the lerps of one block's first `cells` cells (of plane
    /// indices `index`, fractions `fx`, `fy`) into `rows[p][..cells]`: the
    /// corners from the windows when the plan says so and every plane's
    /// windows are inside its data, else loaded cell by cell.
    #[allow(clippy::too_many_arguments)] // the block's parts, all in registers
    #[inline(always)]
    fn lerp_block<const P: usize>(
        v3: V3,
        data: &[&[f32]; P],
        stride: usize,
        index: &[u32; CORNER_BLOCK],
        cells: usize,
        [fx, fy]: [pulp::f32x8; 2],
        mut store: impl FnMut(usize, pulp::f32x8),
    ) {
        let plan = BlockPlan::new(v3, index, cells);
        if plan.windowed {
            let mut all = [[cast([0.0_f32; CORNER_BLOCK]); 4]; P];
            let mut inside = true;
            for (corners, &plane) in all.iter_mut().zip(data) {
                match plan.window_corners(v3, plane, stride) {
                    Some(c) => *corners = c,
                    None => inside = false,
                }
            }
            if inside {
                for (p, corners) in all.into_iter().enumerate() {
                    store(p, cast(lerp_lanes(v3, corners, cast(fx), cast(fy))));
                }
                return;
            }
        }
        if let [plane] = &data[..] {
            // the largest index whose cell is inside `data` (never `None`:
            // the row checked that a plane holds a cell, and that every
            // cell's index is at most this)
            let Some(last) = plane.len().checked_sub(stride + 2) else {
                return;
            };
            let corners = load_cells(plane, stride, last, index, cells).map(cast);
            store(0, cast(lerp_lanes(v3, corners, cast(fx), cast(fy))));
            return;
        }
        let mut all = [[[0.0_f32; CORNER_BLOCK]; 4]; P];
        load_cells_planes(data, stride, index, cells, &mut all);
        for (p, corners) in all.into_iter().enumerate() {
            store(
                p,
                cast(lerp_lanes(v3, corners.map(cast), cast(fx), cast(fy))),
            );
        }
    }

    impl<const P: usize> pulp::WithSimd for WindowRow<'_, P> {
        type Output = bool;

        /// `false` (nothing written) when a plane's `data` cannot hold a
        /// cell.
        #[inline(always)]
        fn with_simd<S: Simd>(self, _simd: S) -> bool {
            let WindowRow {
                v3,
                data,
                stride,
                start,
                step,
                out,
            } = self;
            // a plane too short for any cell
            if data.iter().any(|d| d.len() < stride + 2) {
                return false;
            }
            let mut x = FixedLanes::new(v3, start[0], step[0]);
            let mut y = FixedLanes::new(v3, start[1], step[1]);
            let split = |v: i64| FixedLanes::<V3> {
                lo: v3.splat_u32s(v as u32),
                hi: v3.splat_u32s((v >> FIXED_BITS) as u32),
            };
            let lanes = CORNER_BLOCK as i64;
            let (step_x, step_y) = (
                split(step[0].wrapping_mul(lanes)),
                split(step[1].wrapping_mul(lanes)),
            );
            let stride_lanes = v3.splat_u32s(stride as u32);
            let (shift, one_bits, one_f32) = (
                v3.splat_u32s(32 - LANE_FRACTION_BITS),
                v3.splat_u32s(ONE_BITS_F32),
                v3.splat_f32s(1.0),
            );
            let mut rows = out.map(<[f32]>::as_chunks_mut::<CORNER_BLOCK>);
            let (whole, tail) = rows
                .first()
                .map_or((0, 0), |(whole, tail)| (whole.len(), tail.len()));
            // (no closures here: a closure is not compiled for the
            // dispatched instruction set unless inlined)
            for b in 0..whole {
                let index = v3.add_u32s(v3.mul_u32s(y.hi, stride_lanes), x.hi);
                let fx = lane_fraction(v3, x.lo, shift, one_bits, one_f32);
                let fy = lane_fraction(v3, y.lo, shift, one_bits, one_f32);
                x = x.add(v3, step_x);
                y = y.add(v3, step_y);
                let index: [u32; CORNER_BLOCK] = cast(index);
                lerp_block(
                    v3,
                    &data,
                    stride,
                    &index,
                    CORNER_BLOCK,
                    [fx, fy].map(cast),
                    |p, v| {
                        rows[p].0[b] = cast(v);
                    },
                );
            }
            if tail > 0 {
                let index = v3.add_u32s(v3.mul_u32s(y.hi, stride_lanes), x.hi);
                let fx = lane_fraction(v3, x.lo, shift, one_bits, one_f32);
                let fy = lane_fraction(v3, y.lo, shift, one_bits, one_f32);
                let index: [u32; CORNER_BLOCK] = cast(index);
                lerp_block(
                    v3,
                    &data,
                    stride,
                    &index,
                    tail,
                    [fx, fy].map(cast),
                    |p, v| {
                        let value: [f32; CORNER_BLOCK] = cast(v);
                        rows[p].1.copy_from_slice(&value[..tail]);
                    },
                );
            }
            true
        }
    }
}

impl FixedPointWalk {
    /// Whether the `n` cells from here all lie inside `view` without the
    /// clamp of [`FixedPointWalk::sample`] (the rows the lanes take).
    fn row_unclamped(&self, view: &PlaneView<'_>, n: usize) -> bool {
        let (max_x, max_y) = (view.width as i64 - 2, view.height as i64 - 2);
        // the cells move monotonically along the row: both ends inside
        // without a clamp means every cell is
        let last = |start: i64, step: i64| {
            step.checked_mul(n as i64 - 1)
                .and_then(|s| s.checked_add(start))
        };
        let unclamped =
            |v: Option<i64>, max: i64| v.is_some_and(|v| (0..=max).contains(&(v >> FIXED_BITS)));
        unclamped(Some(self.x), max_x)
            && unclamped(Some(self.y), max_y)
            && unclamped(last(self.x, self.dx), max_x)
            && unclamped(last(self.y, self.dy), max_y)
    }

    /// [`FixedPointWalk::sample_row`] with the lerps in SIMD lanes
    /// (`pulp`, runtime dispatch; the same bits on every instruction set):
    /// the cells' plane indices are made in 32-bit lanes and the four
    /// samples of each cell loaded from them into `corners` (the same
    /// samples as a 64-bit scalar walk: property test
    /// `corner_gather_equals_the_scalar_gather`), then the fractions and the
    /// lerps run eight to a vector
    /// (property test `sample_row_lanes_is_the_same_on_every_instruction_set`).
    /// The fractions are the positions' fixed-point fractions **truncated to
    /// 23 bits** (not rounded to an `f32` as in [`FixedPointWalk::sample`]),
    /// so a sample differs from [`FixedPointWalk::sample`]'s by at most
    /// `2⁻²³·(|b − a| + |d − c| + |bottom − top|)` plus an ulp or two of
    /// the lerps' roundings (property test
    /// `sample_row_lanes_is_within_a_fraction_ulp_of_sample_row`). A row
    /// whose first or last cell needs the clamp of
    /// [`FixedPointWalk::sample`] (a position on the last column or row) or
    /// lies outside is handed to [`FixedPointWalk::sample_row`]; `false` as
    /// there.
    ///
    /// ```
    /// use entropy_image::sample::{FixedPointWalk, PlaneView, RowCorners};
    ///
    /// let data = [0.0, 1.0, 2.0, 10.0, 11.0, 12.0];
    /// let view = PlaneView::new(&data, 3, 2).ok_or("short data")?;
    /// let (mut corners, mut row) = (RowCorners::default(), [0.0; 3]);
    /// let walk = FixedPointWalk::new((0.25, 0.5), (0.5, 0.0));
    /// assert!(walk.sample_row_lanes(&view, &mut corners, &mut row));
    /// assert_eq!(row, [5.25, 5.75, 6.25]);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    #[must_use]
    pub fn sample_row_lanes(
        &self,
        view: &PlaneView<'_>,
        corners: &mut RowCorners,
        out: &mut [f32],
    ) -> bool {
        let [sampled] = self.rows_lanes([view], corners, [out]);
        sampled
    }

    /// [`FixedPointWalk::sample_row_lanes`] of `P` planes along one walk,
    /// plane `p` into `outs[p]`: per plane **the same bits and the same
    /// answer** as `sample_row_lanes(views[p], corners, outs[p])` (property
    /// tests `sample_planes_row_lanes_equals_one_plane_at_a_time` on the
    /// dispatched instruction set and pulp's portable one), with the work
    /// that depends only on the walk done once: the cells' plane indices,
    /// the fractions and (on AVX2) whether a block's corners come from the
    /// windows. For planes of one size, stride and slice length (the
    /// channels of one image, or one pyramid level of each) and rows of one
    /// length; other planes are sampled one after the other.
    ///
    /// ```
    /// use entropy_image::sample::{FixedPointWalk, PlaneView, RowCorners};
    ///
    /// let (a, b) = ([0.0, 1.0, 2.0, 10.0, 11.0, 12.0], [5.0, 4.0, 3.0, 2.0, 1.0, 0.0]);
    /// let views = [&PlaneView::new(&a, 3, 2).ok_or("short")?, &PlaneView::new(&b, 3, 2).ok_or("short")?];
    /// let (mut corners, mut row_a, mut row_b) = (RowCorners::default(), [0.0; 3], [0.0; 3]);
    /// let walk = FixedPointWalk::new((0.25, 0.5), (0.5, 0.0));
    /// let sampled = walk.sample_planes_row_lanes(views, &mut corners, [&mut row_a, &mut row_b]);
    /// assert_eq!(sampled, [true, true]);
    /// assert_eq!(row_a, [5.25, 5.75, 6.25]);
    /// assert_eq!(row_b, [3.25, 2.75, 2.25]);
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    #[must_use]
    pub fn sample_planes_row_lanes<const P: usize>(
        &self,
        views: [&PlaneView<'_>; P],
        corners: &mut RowCorners,
        outs: [&mut [f32]; P],
    ) -> [bool; P] {
        let alike = |v: &&PlaneView<'_>| {
            let w = views[0];
            (v.width, v.height, v.stride, v.data.len())
                == (w.width, w.height, w.stride, w.data.len())
        };
        let n = outs.first().map_or(0, |o| o.len());
        if views.iter().all(alike) && outs.iter().all(|o| o.len() == n) {
            return self.rows_lanes(views, corners, outs);
        }
        let mut sampled = [false; P];
        for ((s, view), out) in sampled.iter_mut().zip(views).zip(outs) {
            *s = self.sample_row_lanes(view, corners, out);
        }
        sampled
    }

    /// [`FixedPointWalk::sample_planes_row_lanes`] of planes of one size,
    /// stride and slice length and rows of one length (the caller checks).
    #[inline(always)]
    fn rows_lanes<const P: usize>(
        &self,
        views: [&PlaneView<'_>; P],
        corners: &mut RowCorners,
        outs: [&mut [f32]; P],
    ) -> [bool; P] {
        let Some(&view) = views.first() else {
            return [true; P];
        };
        let n = outs.first().map_or(0, |o| o.len());
        if n == 0 {
            return [true; P];
        }
        // the planes one by one, through the scalar walk
        let one_by_one = |outs: [&mut [f32]; P]| {
            let mut sampled = [false; P];
            for ((s, view), out) in sampled.iter_mut().zip(views).zip(outs) {
                *s = self.sample_row(view, out);
            }
            sampled
        };
        if !self.row_unclamped(view, n) {
            return one_by_one(outs);
        }
        let (max_x, max_y) = (view.width as i64 - 2, view.height as i64 - 2);
        // the cells' indices in 32-bit lanes when every cell's fits, and
        // its cell lies inside the data (the lanes do not check)
        let fits = (max_y as u64)
            .checked_mul(view.stride as u64)
            .and_then(|v| v.checked_add(max_x as u64 + view.stride as u64 + 2))
            .is_some_and(|v| v <= u64::from(u32::MAX) && v <= view.data.len() as u64);
        #[cfg(target_arch = "x86_64")]
        if let (true, Some(v3)) = (fits, pulp::x86::V3::try_new()) {
            let mut outs = outs;
            let row = window::WindowRow {
                v3,
                data: views.map(|v| v.data),
                stride: view.stride,
                start: [self.x, self.y],
                step: [self.dx, self.dy],
                out: outs.each_mut().map(|o| &mut **o),
            };
            if pulp::Simd::vectorize(v3, row) {
                return [true; P];
            }
            return one_by_one(outs);
        }
        let len = n.div_ceil(CORNER_BLOCK) * 4 * CORNER_BLOCK;
        corners.blocks.resize(P * len, 0.0);
        let mut rest = &mut corners.blocks[..];
        let blocks: [&mut [f32]; P] = std::array::from_fn(|_| {
            let (block, tail) = std::mem::take(&mut rest).split_at_mut(len);
            rest = tail;
            block
        });
        let gather = CornerGather {
            data: views.map(|v| v.data),
            stride: view.stride,
            start: [self.x, self.y],
            step: [self.dx, self.dy],
            n,
            blocks,
        };
        let gathered = if fits {
            pulp::Arch::new().dispatch(gather)
        } else {
            gather_scalar(gather)
        };
        if !gathered {
            return one_by_one(outs);
        }
        // the low 32 bits: the fraction of each position (the cells are unclamped)
        let low = |v: i64| v as u32;
        let blocks = &corners.blocks;
        pulp::Arch::new().dispatch(LerpRow {
            corners: std::array::from_fn(|p| &blocks[p * len..][..len]),
            fraction: [low(self.x), low(self.dx), low(self.y), low(self.dy)],
            out: outs,
        });
        [true; P]
    }
}

impl FixedPointWalk {
    /// [`FixedPointWalk::sample`] at `out.len()` consecutive positions from
    /// this one into `out` (NaN where the cell is not inside the view's
    /// slice), the constants of the view hoisted out of the loop; the same
    /// values as sampling and advancing one by one. Unlike
    /// [`FixedPointWalk::sample_row`], it fills the whole row even when a
    /// cell on it is outside.
    pub fn sample_row_or_nan(self, view: &PlaneView<'_>, out: &mut [f32]) {
        let (max_x, max_y) = (view.width as i64 - 2, view.height as i64 - 2);
        let stride = view.stride;
        let (mut x, mut y) = (self.x, self.y);
        // a scalar loop (the early exit keeps the vectoriser from emulating
        // 64-bit lanes on SSE2, which costs several times more)
        for (k, o) in out.iter_mut().enumerate() {
            let x0 = (x >> FIXED_BITS).min(max_x).max(0);
            let y0 = (y >> FIXED_BITS).min(max_y).max(0);
            let fx = (x - (x0 << FIXED_BITS)) as f32 * FIXED_STEP;
            let fy = (y - (y0 << FIXED_BITS)) as f32 * FIXED_STEP;
            let i = y0 as usize * stride + x0 as usize;
            let Some(q) = view.data.get(i..i + stride + 2) else {
                // outside from here on or not: sample the rest one by one
                let rest = FixedPointWalk { x, y, ..self };
                *o = f32::NAN;
                if let Some(tail) = out.get_mut(k + 1..) {
                    let mut walk = rest;
                    for t in tail {
                        walk.advance();
                        *t = walk.sample(view).unwrap_or(f32::NAN);
                    }
                }
                return;
            };
            *o = lerp_cell(q[0], q[1], q[stride], q[stride + 1], fx, fy);
            x += self.dx;
            y += self.dy;
        }
    }
}

/// The bilinear weights and integer corner of an `f32` position, applied to
/// whole windows of a padded [`Level`] (Lucas–Kanade's sampler).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BilinearWeights {
    ix: isize,
    iy: isize,
    w00: f32,
    w01: f32,
    w10: f32,
    w11: f32,
}

impl BilinearWeights {
    /// The weights at `(x, y)`: corner `(⌊x⌋, ⌊y⌋)`, `w₀₀ = (1 − f_x)(1 − f_y)`,
    /// `w₀₁ = f_x(1 − f_y)`, `w₁₀ = (1 − f_x)f_y`, `w₁₁ = f_x·f_y`.
    #[must_use]
    pub fn at(x: f32, y: f32) -> Self {
        let (fx0, fy0) = (x.floor(), y.floor());
        let (fx, fy) = (x - fx0, y - fy0);
        Self {
            ix: fx0 as isize,
            iy: fy0 as isize,
            w00: (1.0 - fx) * (1.0 - fy),
            w01: fx * (1.0 - fy),
            w10: (1.0 - fx) * fy,
            w11: fx * fy,
        }
    }

    /// The position is a sample (no interpolation needed).
    #[must_use]
    pub fn is_integer(&self) -> bool {
        self.w00 == 1.0
    }

    /// Write the `n × n` window (`n = 2·radius + 1`, row-major) centred on
    /// this position's corner of `level` into `out`, interpolated at its
    /// fraction; the window may reach into the border. Returns `false` (and
    /// leaves `out` as it was) when the window, or `out`, is too small.
    #[must_use]
    pub fn window(&self, level: &Level, radius: usize, out: &mut [f32]) -> bool {
        let n = 2 * radius + 1;
        let (pad, r) = (level.pad() as isize, radius as isize);
        let fits =
            |corner: isize, len: usize| corner - r >= -pad && corner + r + 1 < len as isize + pad;
        if out.len() < n * n || !fits(self.ix, level.width()) || !fits(self.iy, level.height()) {
            return false;
        }
        let stride = level.stride();
        let data = level.data();
        let exact = self.is_integer();
        for (row, dst) in out.chunks_exact_mut(n).enumerate() {
            let base = level.index(self.ix - r, self.iy - r + row as isize);
            if exact {
                dst.copy_from_slice(&data[base..base + n]);
                continue;
            }
            let (a0, a1) = (&data[base..base + n], &data[base + 1..base + n + 1]);
            let (b0, b1) = (
                &data[base + stride..base + stride + n],
                &data[base + stride + 1..base + stride + n + 1],
            );
            for k in 0..n {
                dst[k] = self.w00 * a0[k] + self.w01 * a1[k] + self.w10 * b0[k] + self.w11 * b1[k];
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;
    use crate::{Mapped, PixelMap, plane_from_vec};

    /// The textbook formula in f64.
    fn naive(data: &[f32], width: usize, height: usize, x: f64, y: f64) -> f64 {
        let at = |i: usize, j: usize| f64::from(data[j.min(height - 1) * width + i.min(width - 1)]);
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        let (fx, fy) = (x - x0 as f64, y - y0 as f64);
        (1.0 - fx) * (1.0 - fy) * at(x0, y0)
            + fx * (1.0 - fy) * at(x0 + 1, y0)
            + (1.0 - fx) * fy * at(x0, y0 + 1)
            + fx * fy * at(x0 + 1, y0 + 1)
    }

    /// The paths of [`CornerGather`] the property test compares.
    #[derive(Clone, Copy)]
    enum Gather {
        /// [`gather_scalar`], the reference.
        Scalar,
        /// The generic lanes at the dispatched instruction set.
        Dispatched,
        /// The generic lanes on pulp's portable scalar path.
        Portable,
    }

    fn bits(values: &[f32]) -> Vec<u32> {
        values.iter().map(|v| v.to_bits()).collect()
    }

    /// [`FixedPointWalk::sample_row_lanes`]' two passes on the portable
    /// path: the corners by [`gather_scalar`], the lerps by [`LerpRow`] on
    /// `pulp::Scalar` (checked against [`lerp_row_scalar`]); `None` for a
    /// row the lanes do not take (a clamped cell).
    fn two_pass_portable(
        walk: &FixedPointWalk,
        view: &PlaneView<'_>,
        n: usize,
    ) -> Option<Vec<f32>> {
        if n == 0 || !walk.row_unclamped(view, n) {
            return None;
        }
        let mut blocks = vec![0.0_f32; n.div_ceil(CORNER_BLOCK) * 4 * CORNER_BLOCK];
        let gather = CornerGather {
            data: [view.data],
            stride: view.stride,
            start: [walk.x, walk.y],
            step: [walk.dx, walk.dy],
            n,
            blocks: [&mut blocks],
        };
        assert!(gather_scalar(gather));
        let fraction = [walk.x as u32, walk.dx as u32, walk.y as u32, walk.dy as u32];
        let mut portable = vec![f32::NAN; n];
        pulp::WithSimd::with_simd(
            LerpRow {
                corners: [&blocks],
                fraction,
                out: [&mut portable],
            },
            pulp::Scalar::new(),
        );
        let mut one_by_one = vec![f32::NAN; n];
        lerp_row_scalar(LerpRow {
            corners: [&blocks],
            fraction,
            out: [&mut one_by_one],
        });
        assert_eq!(bits(&portable), bits(&one_by_one));
        Some(portable)
    }

    /// The generic two-pass lanes of `P` planes (the gather, then the
    /// lerps: the path of a machine without AVX2) on pulp's portable
    /// scalar set (`portable`) or the dispatched one; `None` for a row the
    /// lanes do not take (a clamped cell).
    fn two_pass_planes<const P: usize>(
        walk: &FixedPointWalk,
        views: [&PlaneView<'_>; P],
        n: usize,
        portable: bool,
    ) -> Option<[Vec<f32>; P]> {
        if n == 0 || !walk.row_unclamped(views[0], n) {
            return None;
        }
        let len = n.div_ceil(CORNER_BLOCK) * 4 * CORNER_BLOCK;
        let mut blocks: [Vec<f32>; P] = std::array::from_fn(|_| vec![0.0; len]);
        let gather = CornerGather {
            data: views.map(|v| v.data),
            stride: views[0].stride,
            start: [walk.x, walk.y],
            step: [walk.dx, walk.dy],
            n,
            blocks: blocks.each_mut().map(|b| &mut b[..]),
        };
        let gathered = if portable {
            pulp::WithSimd::with_simd(gather, pulp::Scalar::new())
        } else {
            pulp::Arch::new().dispatch(gather)
        };
        assert!(gathered);
        let mut outs: [Vec<f32>; P] = std::array::from_fn(|_| vec![f32::NAN; n]);
        let lerp = LerpRow {
            corners: blocks.each_ref().map(|b| &b[..]),
            fraction: [walk.x as u32, walk.dx as u32, walk.y as u32, walk.dy as u32],
            out: outs.each_mut().map(|o| &mut o[..]),
        };
        if portable {
            pulp::WithSimd::with_simd(lerp, pulp::Scalar::new());
        } else {
            pulp::Arch::new().dispatch(lerp);
        }
        Some(outs)
    }

    /// Three planes of `stride × h` samples (different values each).
    fn three_planes(stride: usize, h: usize) -> [Vec<f32>; 3] {
        let wave = |a: f32, b: f32| -> Vec<f32> {
            (0..stride * h).map(|k| a * (k as f32 * b).sin()).collect()
        };
        [wave(1.0, 0.37), wave(3.0, 0.91), wave(0.25, 1.73)]
    }

    fn plane_strategy() -> impl Strategy<Value = (usize, usize, Vec<f32>)> {
        (1_usize..9, 1_usize..9).prop_flat_map(|(w, h)| {
            (
                Just(w),
                Just(h),
                proptest::collection::vec(-4.0_f32..4.0, w * h),
            )
        })
    }

    /// A walk of `n` samples from a start at `u` (fractions of the room
    /// left) that keeps the row's both ends unclamped (as the caller
    /// checks), or `None` when no start does.
    fn interior_walk(
        w: usize,
        h: usize,
        u: (f64, f64),
        step: (f64, f64),
        n: usize,
    ) -> Option<FixedPointWalk> {
        let (max_x, max_y) = ((w - 2) as f64, (h - 2) as f64);
        let (dx, dy) = step;
        let last = (n - 1) as f64;
        let lo = |d: f64| (-d * last).max(0.0);
        let hi = |d: f64, max: f64| max + 0.999 - (d * last).max(0.0);
        let (x0, x1, y0, y1) = (lo(dx), hi(dx, max_x), lo(dy), hi(dy, max_y));
        (x0 < x1 && y0 < y1)
            .then(|| FixedPointWalk::new((x0 + u.0 * (x1 - x0), y0 + u.1 * (y1 - y0)), step))
    }

    /// The walk steps (x, y per cell) the sampler property tests draw: any
    /// direction up to 1.7 cells, near-horizontal rows (a near-identity warp's,
    /// the windows' case), and the identity's exact unit step.
    fn walk_steps() -> impl Strategy<Value = (f64, f64)> {
        prop_oneof![
            (-1.7_f64..1.7, -1.7_f64..1.7),
            (0.5_f64..2.1, -0.03_f64..0.03),
            (Just(1.0_f64), Just(0.0_f64)),
        ]
    }

    /// A row of the one-pass and several-plane tests: a `w × h` plane (row
    /// stride `w + pad`), the walk's start `u` (as a fraction of the interior)
    /// and step, `n` cells.
    fn interior_rows() -> impl Strategy<Value = (usize, usize, usize, (f64, f64), (f64, f64), usize)>
    {
        (
            2_usize..120,
            2_usize..12,
            0_usize..3,
            (0.0_f64..1.0, 0.0_f64..1.0),
            walk_steps(),
            1_usize..100,
        )
    }

    proptest! {
        #[test]
        fn bilinear_matches_the_naive_formula(
            (w, h, data) in plane_strategy(),
            u in 0.0_f64..=1.0,
            v in 0.0_f64..=1.0,
        ) {
            let view = PlaneView::new(&data, w, h).unwrap();
            let (x, y) = (u * (w - 1) as f64, v * (h - 1) as f64);
            let got = view.bilinear(x, y).unwrap();
            let want = naive(&data, w, h, x, y);
            prop_assert!((f64::from(got) - want).abs() <= 1e-5 * (1.0 + want.abs()), "{got} vs {want}");
        }

        #[test]
        fn clamped_is_the_sample_at_the_clamped_point(
            (w, h, data) in plane_strategy(),
            x in -5.0_f64..15.0,
            y in -5.0_f64..15.0,
        ) {
            let view = PlaneView::new(&data, w, h).unwrap();
            let (cx, cy) = (x.clamp(0.0, (w - 1) as f64), y.clamp(0.0, (h - 1) as f64));
            prop_assert_eq!(view.bilinear(x, y).is_some(), (cx, cy) == (x, y));
            prop_assert_eq!(view.bilinear_clamped(x, y), view.bilinear(cx, cy).unwrap());
        }

        #[test]
        fn fixed_point_walk_equals_bilinear_on_dyadic_positions(
            (w, h, data) in plane_strategy(),
            start in (0_u32..1 << 16, 0_u32..1 << 16),
            step in (0_u32..1 << 14, 0_u32..1 << 14),
        ) {
            prop_assume!(w >= 2 && h >= 2);
            let view = PlaneView::new(&data, w, h).unwrap();
            // positions on a 2⁻¹⁶ grid are exact in both forms
            let unit = f64::from(1_u32 << 16);
            let (x, y) = (f64::from(start.0) / unit, f64::from(start.1) / unit);
            let (dx, dy) = (f64::from(step.0) / unit, f64::from(step.1) / unit);
            let mut walk = FixedPointWalk::new((x, y), (dx, dy));
            for k in 0..8 {
                let (px, py) = (x + dx * f64::from(k), y + dy * f64::from(k));
                if let Some(want) = view.bilinear(px, py) {
                    prop_assert_eq!(walk.sample(&view), Some(want));
                }
                walk.advance();
            }
        }

        #[test]
        fn sample_row_equals_sample_then_advance(
            (w, h, data) in plane_strategy(),
            start in (-0.5_f64..9.0, -0.5_f64..9.0),
            step in (-0.7_f64..0.7, -0.7_f64..0.7),
            n in 0_usize..12,
        ) {
            let view = PlaneView::new(&data, w, h).unwrap();
            let walk = FixedPointWalk::new(start, step);
            let mut want = Vec::new();
            let mut at = walk;
            for _ in 0..n {
                want.push(at.sample(&view));
                at.advance();
            }
            let mut got = vec![f32::NAN; n];
            let all = walk.sample_row(&view, &mut got);
            prop_assert_eq!(all, want.iter().all(Option::is_some));
            for (g, wv) in got.iter().zip(&want).take_while(|(_, wv)| wv.is_some()) {
                prop_assert_eq!(g.to_bits(), wv.unwrap_or(f32::NAN).to_bits());
            }
        }

        #[test]
        fn sample_row_lanes_is_within_a_fraction_ulp_of_sample_row(
            (w, h, data) in plane_strategy(),
            start in (-0.5_f64..9.0, -0.5_f64..9.0),
            step in (-0.7_f64..0.7, -0.7_f64..0.7),
            n in 0_usize..40,
        ) {
            let view = PlaneView::new(&data, w, h).unwrap();
            let walk = FixedPointWalk::new(start, step);
            let mut want = vec![f32::NAN; n];
            let all = walk.sample_row(&view, &mut want);
            let mut got = vec![f32::NAN; n];
            let mut corners = RowCorners::default();
            prop_assert_eq!(walk.sample_row_lanes(&view, &mut corners, &mut got), all);
            if all {
                let spread = data.iter().fold(0.0_f32, |m, v| m.max(v.abs()));
                // |Δf| ≤ 2⁻²³ on each of three lerps of differences ≤ 2·spread,
                // and a few roundings of values ≤ spread
                let bound = 3.0 * 2.0 * spread * 2.0_f32.powi(-23) + 4.0 * spread * f32::EPSILON;
                for (g, wv) in got.iter().zip(&want) {
                    prop_assert!((g - wv).abs() <= bound, "{} vs {} (bound {})", g, wv, bound);
                }
            }
        }

        #[test]
        fn sample_row_lanes_is_the_same_on_every_instruction_set(
            (w, h, data) in plane_strategy(),
            start in (0.0_f64..8.0, 0.0_f64..8.0),
            step in (-0.7_f64..0.7, -0.7_f64..0.7),
            n in 0_usize..40,
        ) {
            let view = PlaneView::new(&data, w, h).unwrap();
            let walk = FixedPointWalk::new(start, step);
            let mut corners = RowCorners::default();
            let mut dispatched = vec![f32::NAN; n];
            let ok = walk.sample_row_lanes(&view, &mut corners, &mut dispatched);
            // (a row with a clamped cell is handed to `sample_row`)
            if let Some(want) = two_pass_portable(&walk, &view, n) {
                prop_assert!(ok);
                prop_assert_eq!(bits(&dispatched), bits(&want));
            }
        }

        /// The AVX2 one-pass rows (windows and cell-by-cell blocks) on
        /// planes wide enough for the windows, near-identity warps among
        /// them, against the portable two-pass lanes.
        #[test]
        fn one_pass_rows_equal_the_portable_two_pass_lanes(
            (w, h, pad, u, step, n) in interior_rows(),
        ) {
            let stride = w + pad;
            let data: Vec<f32> = (0..stride * h).map(|k| (k as f32 * 0.37).sin()).collect();
            let view = PlaneView { data: &data, width: w, height: h, stride };
            let walk = interior_walk(w, h, u, step, n);
            prop_assume!(walk.is_some());
            let Some(walk) = walk else { return Ok(()) };
            let want = two_pass_portable(&walk, &view, n);
            prop_assert!(want.is_some());
            let mut got = vec![f32::NAN; n];
            prop_assert!(walk.sample_row_lanes(&view, &mut RowCorners::default(), &mut got));
            prop_assert_eq!(bits(&got), bits(&want.unwrap_or_default()));
        }

        /// The public multi-plane row against one plane at a time: planes
        /// of one geometry (the shared walk; on AVX2 the windows) and of
        /// different strides (sampled one after the other), rows inside,
        /// clamped (a border cell) and partly outside, bit for bit,
        /// answers and partly written rows included.
        #[test]
        fn sample_planes_row_lanes_equals_one_plane_at_a_time(
            w in 2_usize..120,
            h in 2_usize..12,
            pads in (0_usize..3, prop_oneof![Just(None), (0_usize..3).prop_map(Some)]),
            u in (-0.1_f64..1.1, -0.1_f64..1.1),
            step in walk_steps(),
            n in 0_usize..100,
        ) {
            let (pad, other_pad) = pads;
            let stride = w + pad;
            let other_stride = w + other_pad.unwrap_or(pad);
            let [a, b, c] = three_planes(stride, h);
            let [_, b_other, _] = three_planes(other_stride, h);
            let b_data = if other_pad.is_some() { &b_other } else { &b };
            let views = [(&a, stride), (b_data, other_stride), (&c, stride)]
                .map(|(data, stride)| PlaneView { data, width: w, height: h, stride });
            let start = (u.0 * w as f64, u.1 * h as f64);
            let walk = FixedPointWalk::new(start, step);
            let single = |v: &PlaneView<'_>| {
                let mut out = vec![f32::NAN; n];
                let ok = walk.sample_row_lanes(v, &mut RowCorners::default(), &mut out);
                (ok, bits(&out))
            };
            let want = views.each_ref().map(single);
            let mut corners = RowCorners::default();
            let (mut ra, mut rb, mut rc) = (vec![f32::NAN; n], vec![f32::NAN; n], vec![f32::NAN; n]);
            let got = walk.sample_planes_row_lanes(
                [&views[0], &views[1], &views[2]],
                &mut corners,
                [&mut ra, &mut rb, &mut rc],
            );
            for (k, (ok, row)) in [(got[0], &ra), (got[1], &rb), (got[2], &rc)].into_iter().enumerate() {
                prop_assert_eq!(ok, want[k].0);
                prop_assert_eq!(bits(row), want[k].1.clone());
            }
            // two planes, the corners' storage reused
            let (mut ra, mut rc) = (vec![f32::NAN; n], vec![f32::NAN; n]);
            let got = walk.sample_planes_row_lanes([&views[0], &views[2]], &mut corners, [&mut ra, &mut rc]);
            prop_assert_eq!(got, [want[0].0, want[2].0]);
            prop_assert_eq!(bits(&ra), want[0].1.clone());
            prop_assert_eq!(bits(&rc), want[2].1.clone());
        }

        /// The generic two-pass lanes of three planes (one walk) against
        /// each plane alone, on the dispatched and the portable instruction
        /// sets, and against the public single-plane row (on AVX2 the
        /// one-pass windows).
        #[test]
        fn two_pass_planes_equal_one_plane_at_a_time_on_every_instruction_set(
            (w, h, pad, u, step, n) in interior_rows(),
        ) {
            let stride = w + pad;
            let planes = three_planes(stride, h);
            let views = planes.each_ref().map(|d| PlaneView { data: d, width: w, height: h, stride });
            let walk = interior_walk(w, h, u, step, n);
            prop_assume!(walk.is_some());
            let Some(walk) = walk else { return Ok(()) };
            for portable in [false, true] {
                let together = two_pass_planes(&walk, views.each_ref(), n, portable);
                prop_assert!(together.is_some());
                let together = together.unwrap_or_default();
                for (view, got) in views.iter().zip(&together) {
                    let alone = two_pass_planes(&walk, [view], n, portable);
                    let [alone] = alone.unwrap_or_default();
                    prop_assert_eq!(bits(got), bits(&alone));
                    let mut public = vec![f32::NAN; n];
                    prop_assert!(walk.sample_row_lanes(view, &mut RowCorners::default(), &mut public));
                    prop_assert_eq!(bits(got), bits(&public));
                }
            }
        }

        #[test]
        fn bilinear_clamped_line_equals_the_point_samples(
            (w, h, data) in plane_strategy(),
            a in (-3.0_f64..12.0, -3.0_f64..12.0),
            b in (-1.5_f64..1.5, -1.5_f64..1.5),
            first in 0_usize..5,
            step in 1_usize..4,
            n in 0_usize..40,
        ) {
            let view = PlaneView::new(&data, w, h).unwrap();
            let mut got = vec![f32::NAN; n];
            view.bilinear_clamped_line(a, b, first, step, &mut got);
            let want: Vec<f32> = (0..n)
                .map(|k| {
                    let c = (first + k * step) as f64;
                    view.bilinear_clamped(a.0 + b.0 * c, a.1 + b.1 * c)
                })
                .collect();
            prop_assert_eq!(bits(&got), bits(&want));
        }

        #[test]
        fn corner_gather_equals_the_scalar_gather(
            w in 2_usize..90,
            h in 2_usize..40,
            pad in 0_usize..3,
            u in (0.0_f64..1.0, 0.0_f64..1.0),
            // any direction, and near-identity warps (the window path's)
            step in walk_steps(),
            n in 1_usize..80,
        ) {
            let stride = w + pad;
            let data: Vec<f32> = (0..stride * h).map(|k| k as f32).collect();
            let view = PlaneView { data: &data, width: w, height: h, stride };
            // a start that keeps the row's both ends unclamped (as the caller checks)
            let walk = interior_walk(w, h, u, step, n);
            prop_assume!(walk.is_some());
            let Some(walk) = walk else { return Ok(()) };
            let len = n.div_ceil(CORNER_BLOCK) * 4 * CORNER_BLOCK;
            let run = |path: Gather| {
                let mut blocks = vec![0.0_f32; len];
                let gather = CornerGather {
                    data: [view.data],
                    stride,
                    start: [walk.x, walk.y],
                    step: [walk.dx, walk.dy],
                    n,
                    blocks: [&mut blocks],
                };
                let ok = match path {
                    Gather::Scalar => gather_scalar(gather),
                    Gather::Dispatched => pulp::Arch::new().dispatch(gather),
                    Gather::Portable => pulp::WithSimd::with_simd(gather, pulp::Scalar::new()),
                };
                (ok, blocks)
            };
            let want = run(Gather::Scalar);
            prop_assert!(want.0);
            let bits = |b: &[f32]| b.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            for got in [run(Gather::Dispatched), run(Gather::Portable)] {
                prop_assert_eq!(got.0, want.0);
                prop_assert_eq!(bits(&got.1), bits(&want.1));
            }
        }

        #[test]
        fn sample_row_or_nan_equals_sample_and_advance(
            (w, h, data) in plane_strategy(),
            start in (-1.0_f64..9.0, -1.0_f64..9.0),
            step in (-1.5_f64..1.5, -1.5_f64..1.5),
        ) {
            prop_assume!(w >= 2 && h >= 2);
            let view = PlaneView::new(&data, w, h).unwrap();
            let walk = FixedPointWalk::new(start, step);
            let mut row = [0.0_f32; 12];
            walk.sample_row_or_nan(&view, &mut row);
            let mut one = walk;
            for got in row {
                let want = one.sample(&view).unwrap_or(f32::NAN);
                prop_assert_eq!(got.to_bits(), want.to_bits());
                one.advance();
            }
        }

        #[test]
        fn window_weights_match_the_naive_formula(
            (w, h, data) in plane_strategy(),
            u in 0.0_f32..=1.0,
            v in 0.0_f32..=1.0,
        ) {
            let plane = plane_from_vec(w as u32, h as u32, data.clone()).unwrap();
            let mapped = Mapped { plane, map: PixelMap::identity(w as u32, h as u32) };
            let radius = 1;
            let level = Level::from_mapped(&mapped, radius + 2);
            let (x, y) = (u * (w - 1) as f32, v * (h - 1) as f32);
            let weights = BilinearWeights::at(x, y);
            let mut out = [0.0_f32; 9];
            prop_assert!(weights.window(&level, radius, &mut out));
            // the centre of the window is the sample at (x, y), border replicated
            let want = naive(&data, w, h, f64::from(x), f64::from(y));
            prop_assert!((f64::from(out[4]) - want).abs() <= 1e-5 * (1.0 + want.abs()));
        }
    }

    /// The multi-plane row is held to the single-plane row's bits, not to
    /// a tolerance: on this row the same lerps with fused multiply-adds
    /// (one rounding fewer per lerp, a few ulps apart) give other bits, so
    /// a fused or reordered variant of the shared walk would fail
    /// `sample_planes_row_lanes_equals_one_plane_at_a_time`.
    #[test]
    fn the_planes_row_is_held_to_the_bits_of_one_plane() {
        let (w, h, n) = (96, 6, 80);
        let [a, b, _] = three_planes(w, h);
        let views = [&a, &b].map(|d| PlaneView {
            data: d,
            width: w,
            height: h,
            stride: w,
        });
        let walk = FixedPointWalk::new((3.3, 1.7), (1.013, 0.021));
        let (mut ra, mut rb) = (vec![f32::NAN; n], vec![f32::NAN; n]);
        let sampled = walk.sample_planes_row_lanes(
            [&views[0], &views[1]],
            &mut RowCorners::default(),
            [&mut ra, &mut rb],
        );
        assert_eq!(sampled, [true, true]);
        let fraction =
            |bits: u32| f32::from_bits((bits >> (32 - LANE_FRACTION_BITS)) | ONE_BITS_F32) - 1.0;
        for (view, got) in views.iter().zip([&ra, &rb]) {
            let mut alone = vec![f32::NAN; n];
            assert!(walk.sample_row_lanes(view, &mut RowCorners::default(), &mut alone));
            assert_eq!(bits(got), bits(&alone));
            let mut at = walk;
            let fused: Vec<f32> = (0..n)
                .map(|_| {
                    let i = (at.y >> FIXED_BITS) as usize * w + (at.x >> FIXED_BITS) as usize;
                    let q = &view.data[i..];
                    let (fx, fy) = (fraction(at.x as u32), fraction(at.y as u32));
                    let top = fx.mul_add(q[1] - q[0], q[0]);
                    let bottom = fx.mul_add(q[w + 1] - q[w], q[w]);
                    at.advance();
                    fy.mul_add(bottom - top, top)
                })
                .collect();
            let spread = view.data.iter().fold(0.0_f32, |m, v| m.max(v.abs()));
            for (f, g) in fused.iter().zip(got) {
                assert!((f - g).abs() <= 8.0 * spread * f32::EPSILON, "{f} vs {g}");
            }
            assert_ne!(
                bits(&fused),
                bits(got),
                "the fused lerps round alike on this row"
            );
        }
    }

    #[test]
    fn window_refuses_to_leave_the_border() {
        let plane = plane_from_vec(4, 4, vec![1.0; 16]).unwrap();
        let level = Level::from_mapped(
            &Mapped {
                plane,
                map: PixelMap::identity(4, 4),
            },
            1,
        );
        let mut out = [0.0_f32; 9];
        assert!(BilinearWeights::at(0.0, 0.0).window(&level, 1, &mut out));
        assert!(!BilinearWeights::at(-0.5, 0.0).window(&level, 1, &mut out));
        assert!(!BilinearWeights::at(3.0, 3.0).window(&level, 1, &mut out));
        assert!(!BilinearWeights::at(1.0, 1.0).window(&level, 1, &mut out[..8]));
    }

    #[test]
    fn empty_views_are_refused() {
        assert!(PlaneView::new(&[], 0, 3).is_none());
        assert!(PlaneView::new(&[1.0; 5], 3, 2).is_none());
        let view = PlaneView::new(&[2.0], 1, 1).unwrap();
        assert_eq!(view.bilinear(0.0, 0.0), Some(2.0));
        assert_eq!(view.bilinear_clamped(3.0, -1.0), 2.0);
    }
}
