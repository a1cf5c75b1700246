//! Pyramid levels: an `f32` plane stored inside a replicated border, with
//! the [`PixelMap`] that places its pixels in the source image; the two ways
//! of halving it (2×2 box mean, binomial blur) and its spatial gradients
//! (central differences, Scharr); box means by any factor and Gaussian
//! pre-smoothing.
//!
//! A level is `width × height` samples inside a border of `pad` replicated
//! pixels on each side, so windows near (or, at coarse levels, slightly
//! beyond) the border are read with plain indexing. Sample `(x, y)`, with
//! `x ∈ −pad..width+pad`, is at `(y + pad)·stride + (x + pad)` of
//! [`Level::data`], `stride = width + 2·pad`.
//!
//! **Box level** ([`Level::box_down`]): pixel `(j, i)` of the result is the
//! mean of the 2×2 block `(2j..2j+1, 2i..2i+1)`, size `⌊w/2⌋ × ⌊h/2⌋`, so its
//! centre is at `(2j + 0.5, 2i + 0.5)` of the finer level.
//! **Binomial level** ([`Level::binomial_down`]): the separable blur
//! `[1 4 6 4 1]/16` (border replicated) sampled at even pixels, size
//! `⌈w/2⌉ × ⌈h/2⌉`; coarse pixel `(x, y)` sits at fine pixel `(2x, 2y)`.
//! Either way the level's map is the finer map followed by the halving.
//! [`box_reduce`] is the box mean by any integer factor on a plain view.
//!
//! **Pre-smoothing** ([`gaussian_blur`], [`Level::gaussian_blurred`]): the
//! separable Gaussian `g_k ∝ exp(−k²/2σ²)`, `|k| ≤ ⌈3σ⌉`, edges replicated —
//! the optics of a simulated camera and the ECC estimator's noise filter.
//!
//! # Examples
//!
//! ```
//! use entropy_image::pyramid::{Level, box_pyramid};
//! use entropy_image::{Mapped, PixelMap, plane_from_vec};
//!
//! let plane = plane_from_vec(8, 6, (0..48).map(|v| v as f32).collect())?;
//! let mapped = Mapped { plane, map: PixelMap::identity(8, 6) };
//! let levels = box_pyramid(Level::from_mapped(&mapped, 0), 3, 2);
//! // 8 × 6 → 4 × 3; the next (2 × 1) would be smaller than 2 on a side.
//! assert_eq!(levels.len(), 2);
//! assert_eq!((levels[1].width(), levels[1].height()), (4, 3));
//! // Pixel (0, 0) of level 1 is the mean of samples 0, 1, 8 and 9 and sits
//! // at source pixel (0.5, 0.5).
//! assert_eq!(levels[1].view().get(0, 0), Some(4.5));
//! assert_eq!(levels[1].map().to_source(0.0, 0.0), (0.5, 0.5));
//!
//! // Gradients per level pixel: a ramp of slope 1 along x.
//! let (gx, gy) = levels[0].central_gradients([0.5, 0.5]);
//! assert_eq!(gx.view().get(3, 2), Some(1.0));
//! assert_eq!(gy.view().get(3, 2), Some(8.0));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::sample::PlaneView;
use crate::{Mapped, PixelMap, Plane};

/// The binomial kernel `[1 4 6 4 1]/16`.
const BINOMIAL: [f32; 5] = [1.0 / 16.0, 4.0 / 16.0, 6.0 / 16.0, 4.0 / 16.0, 1.0 / 16.0];
/// The padding the binomial halving reads (two pixels each side).
const BINOMIAL_PAD: usize = 2;
/// Scharr's derivative weights: the outer and the middle row (`3/32`, `10/32`).
const SCHARR_OUTER: f32 = 3.0 / 32.0;
const SCHARR_MIDDLE: f32 = 10.0 / 32.0;

/// One pyramid level: samples inside a replicated border, and where they sit
/// in the source image. See the [module docs](self).
#[derive(Clone, Debug, PartialEq)]
pub struct Level {
    width: usize,
    height: usize,
    pad: usize,
    stride: usize,
    data: Vec<f32>,
    map: PixelMap,
}

impl Default for Level {
    /// The empty level (0 × 0, no border, the identity map of a 0 × 0
    /// image): storage for [`Level::assign_mapped`] and the other `_into`
    /// methods to fill.
    fn default() -> Self {
        Self::from_samples(&[], 0, 0, 0, PixelMap::identity(0, 0))
    }
}

impl Level {
    /// The plane of `mapped` (with its map) inside a replicated border of
    /// `pad` pixels.
    #[must_use]
    pub fn from_mapped(mapped: &Mapped, pad: usize) -> Self {
        Self::from_samples(
            mapped.plane.as_raw(),
            mapped.plane.width() as usize,
            mapped.plane.height() as usize,
            pad,
            mapped.map,
        )
    }

    /// A padded copy of row-major `samples` (`width × height`; a short slice
    /// leaves the missing rows zero).
    fn from_samples(
        samples: &[f32],
        width: usize,
        height: usize,
        pad: usize,
        map: PixelMap,
    ) -> Self {
        let stride = width + 2 * pad;
        let mut data = vec![0.0; stride * (height + 2 * pad)];
        if width > 0 {
            for (y, row) in samples.chunks_exact(width).take(height).enumerate() {
                let start = (y + pad) * stride + pad;
                data[start..start + width].copy_from_slice(row);
            }
        }
        let mut level = Self {
            width,
            height,
            pad,
            stride,
            data,
            map,
        };
        level.replicate_border();
        level
    }

    /// Samples per row inside the border.
    #[inline]
    #[must_use]
    pub fn width(&self) -> usize {
        self.width
    }

    /// Rows inside the border.
    #[inline]
    #[must_use]
    pub fn height(&self) -> usize {
        self.height
    }

    /// Replicated pixels on each side.
    #[inline]
    #[must_use]
    pub fn pad(&self) -> usize {
        self.pad
    }

    /// Distance between rows of [`Level::data`], `width + 2·pad`.
    #[inline]
    #[must_use]
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// All stored samples, border included, row-major with [`Level::stride`].
    #[inline]
    #[must_use]
    pub fn data(&self) -> &[f32] {
        &self.data
    }

    /// Where the level's pixels sit in the source image.
    #[inline]
    #[must_use]
    pub fn map(&self) -> &PixelMap {
        &self.map
    }

    /// Index in [`Level::data`] of sample `(x, y)`; the caller keeps `x, y`
    /// inside the border (`−pad ≤ x < width + pad`, likewise `y`).
    #[inline]
    #[must_use]
    pub fn index(&self, x: isize, y: isize) -> usize {
        (y + self.pad as isize) as usize * self.stride + (x + self.pad as isize) as usize
    }

    /// The `width × height` samples inside the border, for sampling.
    #[must_use]
    pub fn view(&self) -> PlaneView<'_> {
        let start = (self.pad * self.stride + self.pad).min(self.data.len());
        PlaneView::strided(&self.data[start..], self.width, self.height, self.stride)
    }

    /// Fill the border by replicating the outermost samples.
    fn replicate_border(&mut self) {
        let (w, h, pad, stride) = (self.width, self.height, self.pad, self.stride);
        if pad == 0 || w == 0 || h == 0 {
            return;
        }
        for y in pad..pad + h {
            let row = &mut self.data[y * stride..(y + 1) * stride];
            let (left, right) = (row[pad], row[pad + w - 1]);
            row[..pad].fill(left);
            row[pad + w..].fill(right);
        }
        for y in 0..pad {
            let (top, rest) = self.data.split_at_mut(pad * stride);
            top[y * stride..(y + 1) * stride].copy_from_slice(&rest[..stride]);
        }
        let last = (pad + h - 1) * stride;
        for y in pad + h..h + 2 * pad {
            let (head, tail) = self.data.split_at_mut(y * stride);
            tail[..stride].copy_from_slice(&head[last..last + stride]);
        }
    }

    /// The same samples inside a border of `pad` pixels.
    fn repadded(&self, pad: usize) -> Self {
        let mut samples = Vec::with_capacity(self.width * self.height);
        for y in 0..self.height {
            let start = self.index(0, y as isize);
            samples.extend_from_slice(&self.data[start..start + self.width]);
        }
        Self::from_samples(&samples, self.width, self.height, pad, self.map)
    }

    /// The next coarser level by 2×2 averaging: `⌊w/2⌋ × ⌊h/2⌋`, pixel
    /// `(j, i)` the mean of `(2j..2j+1, 2i..2i+1)`, centred at
    /// `(2j + 0.5, 2i + 0.5)` of this level; same border width.
    #[must_use]
    pub fn box_down(&self) -> Self {
        let (w, h) = (self.width / 2, self.height / 2);
        let mut data = vec![0.0; w * h];
        box_reduce(&self.view(), 2, &mut data);
        let half = PixelMap {
            origin: [0.5, 0.5],
            step: [2.0, 2.0],
            source_size: self.map.source_size,
        };
        Self::from_samples(&data, w, h, self.pad, self.map.then(&half))
    }

    /// The same level smoothed by [`gaussian_blur`] (standard deviation
    /// `sigma_px` level pixels; `sigma_px ≤ 0` or not finite is no blur),
    /// with the same border width and map.
    #[must_use]
    pub fn gaussian_blurred(&self, sigma_px: f64) -> Self {
        let mut samples = Vec::with_capacity(self.width * self.height);
        for y in 0..self.height {
            let start = self.index(0, y as isize);
            samples.extend_from_slice(&self.data[start..start + self.width]);
        }
        blur_samples(&mut samples, self.width, self.height, sigma_px);
        Self::from_samples(&samples, self.width, self.height, self.pad, self.map)
    }

    /// The next coarser level by the binomial blur `[1 4 6 4 1]/16`
    /// (separable, border replicated) sampled at even pixels: `⌈w/2⌉ × ⌈h/2⌉`,
    /// coarse pixel `(x, y)` at fine pixel `(2x, 2y)`; same border width.
    #[must_use]
    pub fn binomial_down(&self) -> Self {
        if self.pad < BINOMIAL_PAD {
            return self
                .repadded(BINOMIAL_PAD)
                .binomial_down()
                .repadded(self.pad);
        }
        let k = BINOMIAL;
        let (w, h, pad, stride) = (self.width, self.height, self.pad, self.stride);
        let (cw, ch) = (w.div_ceil(2), h.div_ceil(2));
        // Horizontal pass at even columns, for every fine row -2..h+2.
        let rows = h + 4;
        let mut tmp = vec![0.0_f32; rows * cw];
        for r in 0..rows {
            let src = &self.data[(r + pad - 2) * stride..(r + pad - 1) * stride];
            let out = &mut tmp[r * cw..(r + 1) * cw];
            for (x, o) in out.iter_mut().enumerate() {
                let c = pad + 2 * x;
                let s = &src[c - 2..c + 3];
                *o = k[0] * (s[0] + s[4]) + k[1] * (s[1] + s[3]) + k[2] * s[2];
            }
        }
        let mut coarse = vec![0.0_f32; cw * ch];
        for (y, out) in coarse.chunks_exact_mut(cw.max(1)).enumerate() {
            let r = 2 * y + 2; // tmp row of fine row 2y
            let t0 = &tmp[(r - 2) * cw..(r - 1) * cw];
            let t1 = &tmp[(r - 1) * cw..r * cw];
            let t2 = &tmp[r * cw..(r + 1) * cw];
            let t3 = &tmp[(r + 1) * cw..(r + 2) * cw];
            let t4 = &tmp[(r + 2) * cw..(r + 3) * cw];
            for x in 0..cw {
                out[x] = k[0] * (t0[x] + t4[x]) + k[1] * (t1[x] + t3[x]) + k[2] * t2[x];
            }
        }
        let even = PixelMap {
            origin: [0.0, 0.0],
            step: [2.0, 2.0],
            source_size: self.map.source_size,
        };
        Self::from_samples(&coarse, cw, ch, pad, self.map.then(&even))
    }

    /// [`Level::from_mapped`] into `self`, reusing its storage (no
    /// allocation once it is large enough): the same level, bit for bit.
    pub fn assign_mapped(&mut self, mapped: &Mapped, pad: usize) {
        self.assign_plane(&mapped.plane, mapped.map, pad);
    }

    /// [`Level::assign_mapped`] of `plane` with the map `map`, without a
    /// [`Mapped`] to hold them (no copy of the plane but the level's own).
    pub fn assign_plane(&mut self, plane: &Plane, map: PixelMap, pad: usize) {
        let (width, height) = (plane.width() as usize, plane.height() as usize);
        let stride = width + 2 * pad;
        let len = stride * (height + 2 * pad);
        // Every sample is written below (the plane, then the replicated
        // border) unless the plane is empty: only then, or on a size
        // change, is the storage zeroed first.
        if self.data.len() != len || width == 0 || height == 0 {
            self.data.clear();
            self.data.resize(len, 0.0);
        }
        if width > 0 {
            for (y, row) in plane.as_raw().chunks_exact(width).take(height).enumerate() {
                let start = (y + pad) * stride + pad;
                self.data[start..start + width].copy_from_slice(row);
            }
        }
        (self.width, self.height, self.pad, self.stride, self.map) =
            (width, height, pad, stride, map);
        self.replicate_border();
    }

    /// [`Level::box_down`] into `out`, reusing its storage when this level
    /// has no border (else as [`Level::box_down`]): the same level, bit for
    /// bit.
    pub fn box_down_into(&self, out: &mut Level) {
        if self.pad != 0 {
            *out = self.box_down();
            return;
        }
        let (w, h) = (self.width / 2, self.height / 2);
        // box_reduce writes every one of the w·h samples: the storage is
        // zeroed only when its length changes
        if out.data.len() != w * h {
            out.data.clear();
            out.data.resize(w * h, 0.0);
        }
        box_reduce(&self.view(), 2, &mut out.data);
        let half = PixelMap {
            origin: [0.5, 0.5],
            step: [2.0, 2.0],
            source_size: self.map.source_size,
        };
        (out.width, out.height, out.pad, out.stride, out.map) = (w, h, 0, w, self.map.then(&half));
    }

    /// [`Level::central_gradients`] into `gx` and `gy`, reusing their
    /// storage: the same levels, bit for bit.
    pub fn central_gradients_into(&self, scale: [f32; 2], gx: &mut Level, gy: &mut Level) {
        let [sx, sy] = scale;
        let (len, stride) = (self.data.len(), self.stride);
        let rows = len.checked_div(stride).unwrap_or(0);
        for g in [&mut *gx, &mut *gy] {
            if g.data.len() == len && rows >= 2 && stride >= 2 {
                // the stencil writes every sample but the outermost ring
                zero_ring(&mut g.data, stride);
            } else {
                g.data.clear();
                g.data.resize(len, 0.0);
            }
            (g.width, g.height, g.pad, g.stride, g.map) =
                (self.width, self.height, self.pad, self.stride, self.map);
        }
        self.stencil_into(&mut gx.data, &mut gy.data, |up, mid, down, x| {
            (sx * (mid[x + 1] - mid[x - 1]), sy * (down[x] - up[x]))
        });
    }

    /// Central differences `(s_x·(f(x+1) − f(x−1)), s_y·(f(y+1) − f(y−1)))`
    /// over every stored sample (border included), zero on the outermost
    /// ring of the storage; `scale = [0.5, 0.5]` is the derivative per level
    /// pixel, `0.5 / step` per source pixel. Same layout and map as `self`.
    #[must_use]
    pub fn central_gradients(&self, scale: [f32; 2]) -> (Level, Level) {
        let [sx, sy] = scale;
        self.stencil(|up, mid, down, x| (sx * (mid[x + 1] - mid[x - 1]), sy * (down[x] - up[x])))
    }

    /// Scharr's 3×3 derivative `(3·[1 0 −1] + 10·[1 0 −1] + 3·[1 0 −1])/32`
    /// per level pixel, over every stored sample, zero on the outermost ring
    /// of the storage. Same layout and map as `self`.
    #[must_use]
    pub fn scharr_gradients(&self) -> (Level, Level) {
        let (a, b) = (SCHARR_OUTER, SCHARR_MIDDLE);
        self.stencil(|up, mid, down, x| {
            (
                a * (up[x + 1] - up[x - 1] + down[x + 1] - down[x - 1])
                    + b * (mid[x + 1] - mid[x - 1]),
                a * (down[x - 1] - up[x - 1] + down[x + 1] - up[x + 1]) + b * (down[x] - up[x]),
            )
        })
    }

    /// A 3×3 stencil `(up, mid, down, x) → (∂x, ∂y)` over the storage.
    fn stencil(&self, at: impl Fn(&[f32], &[f32], &[f32], usize) -> (f32, f32)) -> (Level, Level) {
        let stride = self.stride;
        let mut gx = vec![0.0_f32; self.data.len()];
        let mut gy = vec![0.0_f32; self.data.len()];
        self.stencil_into(&mut gx, &mut gy, at);
        let like = |data| Level {
            width: self.width,
            height: self.height,
            pad: self.pad,
            stride,
            data,
            map: self.map,
        };
        (like(gx), like(gy))
    }

    /// The stencil of [`Level::stencil`] into zeroed buffers of the storage's
    /// length (the outermost ring stays zero).
    fn stencil_into(
        &self,
        gx: &mut [f32],
        gy: &mut [f32],
        at: impl Fn(&[f32], &[f32], &[f32], usize) -> (f32, f32),
    ) {
        let stride = self.stride;
        let rows = self.data.len().checked_div(stride).unwrap_or(0);
        let d = &self.data;
        for y in 1..rows.saturating_sub(1) {
            let up = &d[(y - 1) * stride..y * stride];
            let mid = &d[y * stride..(y + 1) * stride];
            let down = &d[(y + 1) * stride..(y + 2) * stride];
            let ox = &mut gx[y * stride..(y + 1) * stride];
            let oy = &mut gy[y * stride..(y + 1) * stride];
            for x in 1..stride.saturating_sub(1) {
                (ox[x], oy[x]) = at(up, mid, down, x);
            }
        }
    }
}

/// Zero the outermost ring (first and last row, first and last column) of
/// `data`, rows of `stride ≥ 2` samples.
fn zero_ring(data: &mut [f32], stride: usize) {
    let len = data.len();
    data[..stride].fill(0.0);
    data[len - stride..].fill(0.0);
    for row in data.chunks_exact_mut(stride) {
        row[0] = 0.0;
        row[stride - 1] = 0.0;
    }
}

/// Box-average `src` by the integer `factor` into `out`, row-major
/// `⌊w/f⌋ × ⌊h/f⌋` (the remainder columns and rows are dropped): output
/// pixel `(j, i)` is the mean of the `f × f` block at `(f·j, f·i)`, the
/// 2×2 case as `(a + b + c + d)·¼` in `f32`. `factor` 0 or an `out` shorter
/// than the result leaves `out` (or its tail) untouched.
///
/// # Examples
///
/// ```
/// use entropy_image::pyramid::box_reduce;
/// use entropy_image::sample::PlaneView;
///
/// let data: Vec<f32> = (0..12).map(|v| v as f32).collect(); // 4 × 3
/// let view = PlaneView::new(&data, 4, 3).ok_or("short data")?;
/// let mut out = [0.0; 2];
/// box_reduce(&view, 2, &mut out); // 2 × 1; the last row is dropped
/// assert_eq!(out, [2.5, 4.5]);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn box_reduce(src: &PlaneView<'_>, factor: usize, out: &mut [f32]) {
    if factor == 0 {
        return;
    }
    let (out_w, out_h) = (src.width() / factor, src.height() / factor);
    if out_w == 0 {
        return;
    }
    let rows = out.chunks_exact_mut(out_w).take(out_h).enumerate();
    if factor == 1 {
        for (y, row_out) in rows {
            row_out.copy_from_slice(&src.row(y)[..out_w]);
        }
        return;
    }
    let inv = 1.0 / (factor * factor) as f32;
    if factor == 2 {
        for (y, row_out) in rows {
            let (top, bottom) = (src.row(2 * y), src.row(2 * y + 1));
            for (x, value) in row_out.iter_mut().enumerate() {
                *value = (top[2 * x] + top[2 * x + 1] + bottom[2 * x] + bottom[2 * x + 1]) * inv;
            }
        }
        return;
    }
    for (y, row_out) in rows {
        row_out.fill(0.0);
        for dy in 0..factor {
            let row = &src.row(y * factor + dy)[..out_w * factor];
            // the same left-to-right sums either way (`Sum` starts at −0.0,
            // which adds exactly); the common factor 4 unrolled
            if factor == 4 {
                for (value, c) in row_out.iter_mut().zip(row.chunks_exact(4)) {
                    *value += c[0] + c[1] + c[2] + c[3];
                }
            } else {
                for (value, c) in row_out.iter_mut().zip(row.chunks_exact(factor)) {
                    *value += c.iter().sum::<f32>();
                }
            }
        }
        for value in row_out.iter_mut() {
            *value *= inv;
        }
    }
}

/// Separable Gaussian blur of standard deviation `sigma_px` pixels, edges
/// replicated: the kernel `g_k = exp(−k²/2σ²) / Σ exp(−k²/2σ²)` for
/// `k ∈ −r..=r`, `r = ⌈3σ⌉` (normalised in `f64`, applied in `f32`), along
/// rows then columns, each output the sum `Σ_k g_k·I(x + k)` in order of `k`
/// with `x + k` clamped into the image. `sigma_px ≤ 0` or not finite returns
/// the plane unchanged.
///
/// # Examples
///
/// ```
/// use entropy_image::pyramid::gaussian_blur;
/// use entropy_image::plane_from_vec;
///
/// // A constant stays constant; a spike spreads, keeping its sum.
/// let flat = gaussian_blur(&plane_from_vec(5, 4, vec![2.0; 20])?, 1.0);
/// assert!(flat.as_raw().iter().all(|v| (v - 2.0).abs() < 1e-6));
/// let mut spike = vec![0.0; 81];
/// spike[40] = 1.0;
/// let blurred = gaussian_blur(&plane_from_vec(9, 9, spike)?, 0.8);
/// let total: f32 = blurred.as_raw().iter().sum();
/// assert!((total - 1.0).abs() < 1e-5 && blurred.as_raw()[40] < 0.5);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[must_use]
pub fn gaussian_blur(plane: &Plane, sigma_px: f64) -> Plane {
    let mut out = plane.clone();
    let (w, h) = (plane.width() as usize, plane.height() as usize);
    let samples: &mut [f32] = out.as_mut();
    blur_samples(samples, w, h, sigma_px);
    out
}

/// [`gaussian_blur`] of row-major `w × h` samples, in place.
fn blur_samples(samples: &mut [f32], w: usize, h: usize, sigma: f64) {
    if !(sigma.is_finite() && sigma > 0.0) || w == 0 || h == 0 || samples.len() < w * h {
        return;
    }
    let radius = (3.0 * sigma).ceil().max(1.0) as usize;
    let mut kernel: Vec<f64> = (0..=2 * radius)
        .map(|k| {
            let d = k as f64 - radius as f64;
            (-0.5 * d * d / (sigma * sigma)).exp()
        })
        .collect();
    let total: f64 = kernel.iter().sum();
    for k in &mut kernel {
        *k /= total;
    }
    let kernel: Vec<f32> = kernel.into_iter().map(|k| k as f32).collect();
    // Horizontal pass over a row padded by replicating its end pixels.
    let mut horizontal = vec![0.0_f32; w * h];
    let mut padded = vec![0.0_f32; w + 2 * radius];
    for (row, out_row) in samples.chunks_exact(w).zip(horizontal.chunks_exact_mut(w)) {
        padded[..radius].fill(row[0]);
        padded[radius..radius + w].copy_from_slice(row);
        padded[radius + w..].fill(row[w - 1]);
        for (k, &weight) in kernel.iter().enumerate() {
            for (o, &p) in out_row.iter_mut().zip(&padded[k..k + w]) {
                *o += weight * p;
            }
        }
    }
    // Vertical pass: accumulate whole rows, clamping the row index.
    for (y, out_row) in samples.chunks_exact_mut(w).take(h).enumerate() {
        out_row.fill(0.0);
        for (k, &weight) in kernel.iter().enumerate() {
            let sy = (y + k).saturating_sub(radius).min(h - 1);
            for (o, &p) in out_row.iter_mut().zip(&horizontal[sy * w..(sy + 1) * w]) {
                *o += weight * p;
            }
        }
    }
}

/// Levels from `base` (finest first) halved by [`Level::box_down`] while
/// fewer than `max_levels` and the next level's smaller side is at least
/// `min_side`.
#[must_use]
pub fn box_pyramid(base: Level, max_levels: usize, min_side: usize) -> Vec<Level> {
    let mut out = vec![base];
    while out.len() < max_levels {
        let last = &out[out.len() - 1];
        if (last.width / 2).min(last.height / 2) < min_side {
            break;
        }
        let next = last.box_down();
        out.push(next);
    }
    out
}

/// [`box_pyramid`] of `Level::from_mapped(base, 0)` into `levels`, reusing
/// the storage of the levels already there (no allocation once they are
/// large enough): the same levels, bit for bit.
pub fn box_pyramid_into(
    base: &Mapped,
    max_levels: usize,
    min_side: usize,
    levels: &mut Vec<Level>,
) {
    let mut used = 0;
    while used < max_levels.max(1) {
        if used > 0 {
            let last = &levels[used - 1];
            if (last.width / 2).min(last.height / 2) < min_side {
                break;
            }
        }
        if levels.len() == used {
            levels.push(Level::from_samples(&[], 0, 0, 0, base.map));
        }
        if used == 0 {
            levels[0].assign_mapped(base, 0);
        } else {
            let (done, rest) = levels.split_at_mut(used);
            done[used - 1].box_down_into(&mut rest[0]);
        }
        used += 1;
    }
    levels.truncate(used);
}

/// `levels` levels from `base` (finest first, at least `base`) halved by
/// [`Level::binomial_down`].
#[must_use]
pub fn binomial_pyramid(base: Level, levels: usize) -> Vec<Level> {
    let mut out = Vec::with_capacity(levels.max(1));
    out.push(base);
    while out.len() < levels {
        let next = out[out.len() - 1].binomial_down();
        out.push(next);
    }
    out
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;
    use crate::plane_from_vec;

    #[test]
    fn reused_levels_and_gradients_equal_fresh_ones() {
        let mapped = |w: u32, h: u32, salt: u32| Mapped {
            plane: plane_from_vec(
                w,
                h,
                (0..w * h)
                    .map(|k| {
                        (k.wrapping_mul(2_654_435_761).wrapping_add(salt) % 1000) as f32 / 999.0
                    })
                    .collect(),
            )
            .unwrap(),
            map: PixelMap::identity(w, h),
        };
        let mut levels = Vec::new();
        let (mut gx, mut gy) = (
            Level::from_mapped(&mapped(3, 3, 0), 1),
            Level::from_mapped(&mapped(2, 5, 0), 0),
        );
        // growing, shrinking and odd sizes through the same storage
        for (w, h, salt) in [(40, 28, 1), (64, 64, 2), (17, 33, 3), (64, 64, 4)] {
            let m = mapped(w, h, salt);
            box_pyramid_into(&m, 5, 4, &mut levels);
            let fresh = box_pyramid(Level::from_mapped(&m, 0), 5, 4);
            assert_eq!(levels, fresh);
            for level in &fresh {
                level.central_gradients_into([0.5, 0.25], &mut gx, &mut gy);
                assert_eq!(
                    (gx.clone(), gy.clone()),
                    level.central_gradients([0.5, 0.25])
                );
            }
        }
    }

    /// Storage of the right size is overwritten, not zeroed first: what it
    /// held before (another plane of the same size) must not show.
    #[test]
    fn same_sized_reuse_leaves_nothing_of_the_former_content() {
        let samples = |w: usize, h: usize, salt: usize| -> Vec<f32> {
            (0..w * h)
                .map(|k| ((k * 7919 + salt * 104_729) % 997) as f32 / 996.0 + 1.0)
                .collect()
        };
        for (w, h, pad) in [(9, 7, 0), (9, 7, 2), (2, 2, 1), (1, 5, 0), (16, 3, 3)] {
            let (a, b) = (
                level(&samples(w, h, 1), w, h, pad),
                level(&samples(w, h, 2), w, h, pad),
            );
            let mut down = a.box_down();
            b.box_down_into(&mut down);
            assert_eq!(down, b.box_down(), "{w}x{h} pad {pad}");
            let (mut gx, mut gy) = a.central_gradients([0.5, 0.5]);
            b.central_gradients_into([0.5, 0.5], &mut gx, &mut gy);
            assert_eq!(
                (gx, gy),
                b.central_gradients([0.5, 0.5]),
                "{w}x{h} pad {pad}"
            );
            let mut reused = a.clone();
            let plane = plane_from_vec(w as u32, h as u32, samples(w, h, 2)).unwrap();
            let mapped = Mapped {
                plane,
                map: PixelMap::identity(w as u32, h as u32),
            };
            reused.assign_mapped(&mapped, pad);
            assert_eq!(
                reused,
                Level::from_mapped(&mapped, pad),
                "{w}x{h} pad {pad}"
            );
        }
    }

    fn level(samples: &[f32], w: usize, h: usize, pad: usize) -> Level {
        let plane = plane_from_vec(w as u32, h as u32, samples.to_vec()).unwrap();
        Level::from_mapped(
            &Mapped {
                plane,
                map: PixelMap::identity(w as u32, h as u32),
            },
            pad,
        )
    }

    #[test]
    fn padding_replicates_the_border() {
        let samples: Vec<f32> = (0..12).map(|v| v as f32).collect();
        let level = level(&samples, 4, 3, 2);
        assert_eq!(level.data()[level.index(-2, -2)], 0.0);
        assert_eq!(level.data()[level.index(5, -1)], 3.0);
        assert_eq!(level.data()[level.index(-1, 4)], 8.0);
        assert_eq!(level.data()[level.index(5, 4)], 11.0);
        assert_eq!(level.data()[level.index(2, 1)], 6.0);
        assert_eq!(level.view().get(2, 1), Some(6.0));
    }

    /// The binomial blur by its definition: a 5×5 kernel, border clamped.
    fn naive_binomial(samples: &[f32], w: usize, h: usize) -> Vec<f64> {
        let k = [1.0, 4.0, 6.0, 4.0, 1.0];
        let at = |x: isize, y: isize| {
            let x = x.clamp(0, w as isize - 1) as usize;
            let y = y.clamp(0, h as isize - 1) as usize;
            f64::from(samples[y * w + x])
        };
        let (cw, ch) = (w.div_ceil(2), h.div_ceil(2));
        let mut out = Vec::new();
        for cy in 0..ch as isize {
            for cx in 0..cw as isize {
                let mut sum = 0.0;
                for (j, kj) in k.iter().enumerate() {
                    for (i, ki) in k.iter().enumerate() {
                        sum += ki * kj * at(2 * cx + i as isize - 2, 2 * cy + j as isize - 2);
                    }
                }
                out.push(sum / 256.0);
            }
        }
        out
    }

    fn interior(level: &Level) -> Vec<f64> {
        let view = level.view();
        (0..level.height())
            .flat_map(|y| (0..level.width()).map(move |x| (x, y)))
            .map(|(x, y)| f64::from(view.get(x, y).unwrap()))
            .collect()
    }

    fn samples_strategy() -> impl Strategy<Value = (usize, usize, Vec<f32>)> {
        (1_usize..12, 1_usize..12).prop_flat_map(|(w, h)| {
            (
                Just(w),
                Just(h),
                proptest::collection::vec(-3.0_f32..3.0, w * h),
            )
        })
    }

    proptest! {
        #[test]
        fn binomial_down_matches_the_naive_blur((w, h, samples) in samples_strategy(), pad in 0_usize..4) {
            let coarse = level(&samples, w, h, pad).binomial_down();
            prop_assert_eq!((coarse.width(), coarse.height(), coarse.pad()), (w.div_ceil(2), h.div_ceil(2), pad));
            for (got, want) in interior(&coarse).iter().zip(naive_binomial(&samples, w, h)) {
                prop_assert!((got - want).abs() < 1e-5, "{got} vs {want}");
            }
            prop_assert_eq!(coarse.map().to_source(1.0, 1.0), (2.0, 2.0));
        }

        #[test]
        fn box_down_matches_the_naive_mean((w, h, samples) in samples_strategy(), pad in 0_usize..3) {
            let coarse = level(&samples, w, h, pad).box_down();
            let (cw, ch) = (w / 2, h / 2);
            prop_assert_eq!((coarse.width(), coarse.height()), (cw, ch));
            let view = coarse.view();
            for i in 0..ch {
                for j in 0..cw {
                    let at = |x: usize, y: usize| f64::from(samples[y * w + x]);
                    let want = 0.25 * (at(2 * j, 2 * i) + at(2 * j + 1, 2 * i) + at(2 * j, 2 * i + 1) + at(2 * j + 1, 2 * i + 1));
                    let got = f64::from(view.get(j, i).unwrap());
                    prop_assert!((got - want).abs() < 1e-5, "{got} vs {want}");
                }
            }
            prop_assert_eq!(coarse.map().to_source(1.0, 1.0), (2.5, 2.5));
        }
    }

    /// The Gaussian blur by its definition: the 2-D kernel, borders clamped, in f64.
    fn naive_gaussian(samples: &[f32], w: usize, h: usize, sigma: f64) -> Vec<f64> {
        let r = (3.0 * sigma).ceil() as isize;
        let g: Vec<f64> = (-r..=r)
            .map(|k| (-0.5 * (k * k) as f64 / (sigma * sigma)).exp())
            .collect();
        let total: f64 = g.iter().sum();
        let at = |x: isize, y: isize| {
            f64::from(
                samples
                    [y.clamp(0, h as isize - 1) as usize * w + x.clamp(0, w as isize - 1) as usize],
            )
        };
        let mut out = Vec::with_capacity(w * h);
        for y in 0..h as isize {
            for x in 0..w as isize {
                let mut sum = 0.0;
                for (j, gj) in g.iter().enumerate() {
                    for (i, gi) in g.iter().enumerate() {
                        sum += gi * gj * at(x + i as isize - r, y + j as isize - r);
                    }
                }
                out.push(sum / (total * total));
            }
        }
        out
    }

    proptest! {
        #[test]
        fn gaussian_blur_matches_the_naive_kernel(
            (w, h, samples) in samples_strategy(),
            sigma in 0.2_f64..3.0,
            pad in 0_usize..3,
        ) {
            let want = naive_gaussian(&samples, w, h, sigma);
            let plane = plane_from_vec(w as u32, h as u32, samples.clone()).unwrap();
            let blurred = gaussian_blur(&plane, sigma);
            let smoothed = level(&samples, w, h, pad).gaussian_blurred(sigma);
            prop_assert_eq!(smoothed.pad(), pad);
            for ((got, level_got), want) in blurred.as_raw().iter().zip(interior(&smoothed)).zip(want) {
                prop_assert!((f64::from(*got) - want).abs() < 1e-5, "{got} vs {want}");
                prop_assert_eq!(f64::from(*got), level_got);
            }
        }

        #[test]
        fn box_reduce_matches_the_naive_mean((w, h, samples) in samples_strategy(), factor in 1_usize..5) {
            let view = PlaneView::new(&samples, w, h).unwrap();
            let (cw, ch) = (w / factor, h / factor);
            let mut out = vec![f32::NAN; cw * ch];
            box_reduce(&view, factor, &mut out);
            for i in 0..ch {
                for j in 0..cw {
                    let mut sum = 0.0;
                    for dy in 0..factor {
                        for dx in 0..factor {
                            sum += f64::from(samples[(factor * i + dy) * w + factor * j + dx]);
                        }
                    }
                    let want = sum / (factor * factor) as f64;
                    let got = f64::from(out[i * cw + j]);
                    prop_assert!((got - want).abs() < 1e-5, "{got} vs {want}");
                }
            }
        }
    }

    #[test]
    fn no_blur_for_a_non_positive_sigma() {
        let plane = plane_from_vec(3, 2, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]).unwrap();
        for sigma in [0.0, -1.0, f64::NAN] {
            assert_eq!(gaussian_blur(&plane, sigma), plane);
        }
    }

    #[test]
    fn gradients_of_a_ramp_are_its_slope() {
        let (w, h) = (8, 6);
        let samples: Vec<f32> = (0..w * h)
            .map(|i| 0.5 * (i % w) as f32 - 0.25 * (i / w) as f32)
            .collect();
        for pad in [0, 2] {
            let level = level(&samples, w, h, pad);
            for (gx, gy) in [
                level.central_gradients([0.5, 0.5]),
                level.scharr_gradients(),
            ] {
                for y in 1..h - 1 {
                    for x in 1..w - 1 {
                        assert!((gx.view().get(x, y).unwrap() - 0.5).abs() < 1e-6);
                        assert!((gy.view().get(x, y).unwrap() + 0.25).abs() < 1e-6);
                    }
                }
                // zero on the outermost ring of the storage
                assert_eq!(gx.data()[0], 0.0);
                assert_eq!(gy.data()[gy.data().len() - 1], 0.0);
            }
        }
    }

    #[test]
    fn pyramids_stop_where_asked() {
        let samples = vec![1.0; 40 * 24];
        let base = level(&samples, 40, 24, 0);
        assert_eq!(box_pyramid(base.clone(), 10, 6).len(), 3); // 40×24, 20×12, 10×6
        assert_eq!(box_pyramid(base.clone(), 2, 1).len(), 2);
        assert_eq!(binomial_pyramid(base, 4).len(), 4);
    }
}
