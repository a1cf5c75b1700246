//! The direct estimator: the six affine parameters solved straight from the
//! brightness (entropy) constancy constraint `Hx·u + Hy·v + Ht = 0` over all
//! pixels, coarse to fine with warping (Gauss–Newton), after Bergen, Anandan,
//! Hanna & Hingorani (1992), in the inverse-compositional form of Baker &
//! Matthews (2004).
//!
//! With `R` the reference plane and `L` the live plane, the estimate `A`
//! minimises `Σ_c [L(A(c)) − R(c)]²` over the reference pixels `c` (centred
//! **source** coordinates). Each Gauss–Newton step linearises about the
//! reference: `e(c) = L(A(c)) − R(c)`, `J(c) = ∇R(c)·∂(flow)/∂a =
//! [Rx·x, Rx·y, Rx, Ry·x, Ry·y, Ry]`, `Δa = (ΣJᵀJ)⁻¹ ΣJᵀe` — the flow
//! constraint with `Ht = e` summed over the image (paper eq. 4 with the
//! affine flow of eq. 8 substituted) — and the update composes inversely,
//! `A ← A ∘ (Δa)⁻¹`, so `ΣJᵀJ` depends on the reference only (it is kept
//! per row and updated only where the pixels whose warp lands inside the
//! live plane change).
//!
//! **Step gain.** The inverse-compositional step assumes the live plane
//! responds to motion as the reference does. Entropy planes of a noisy live
//! image and a clean reference do not: their contrast differs (on the
//! paper scenario the live CEI responds about 1.8× as strongly), and the
//! plain step overshoots, oscillating at a ratio `1 − k` per iteration. The
//! step is therefore taken as `g·Δa`, with the response `k` measured by the
//! secant of successive steps (`Δa' ≈ (1 − k·g)·Δa`, projected in the
//! `ΣJᵀJ` metric), `g = 1/k` clamped to [0.25, 2], carried from level to
//! level. A step that raises the mean squared residual is undone and retried
//! at half the gain (twice at most), unless it was already below 0.1 level
//! pixels, which is the noise floor.

use entropy_image::{Mapped, Par, PixelMap};
use rayon::prelude::*;

use crate::fit::mad_threshold;
use crate::linalg::SpdFactor;
use crate::{Affine, ModelKind, MotionError, MotionEstimate};

/// Settings of [`DirectEstimator`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DirectConfig {
    /// Pyramid levels at most (1 = full resolution only). Each level halves
    /// the plane by 2×2 averaging; a displacement of `d` source pixels is
    /// `d / 2^(levels−1)` at the coarsest level, where Gauss–Newton needs it
    /// to be about a pixel or two.
    pub levels: usize,
    /// A level is built only while its smaller side stays at least this.
    pub min_level_size: u32,
    /// Gauss–Newton iterations per level at most.
    pub max_iterations: usize,
    /// Stop a level when the update moves no corner of the image by more
    /// than this, in source pixels times the level's step.
    pub tolerance_px: f64,
    /// Smallest mean squared gradient `|∇R|²` (per source pixel²) over the
    /// used pixels of the finest level; below it the planes are textureless.
    pub min_gradient_energy: f64,
    /// Optional trimming at the finest level: after convergence, pixels with
    /// `|e| > median + k·1.4826·MAD` are dropped and the level re-run,
    /// `robust_rounds` times. `None` is plain least squares.
    pub robust_k: Option<f64>,
    /// Trimming rounds when `robust_k` is set.
    pub robust_rounds: usize,
}

impl DirectConfig {
    /// Defaults: 5 levels (down to 16² from 256², so ±20 px is ±1.25 px at
    /// the top), levels no smaller than 12 px, 30 iterations per level,
    /// tolerance 0.01 px (below the estimator's accuracy on rendered pairs,
    /// about 0.02 px; a tighter one only spends iterations at the noise
    /// floor), minimum gradient energy 1e-10, no trimming.
    #[must_use]
    pub fn defaults() -> Self {
        Self {
            levels: 5,
            min_level_size: 12,
            max_iterations: 30,
            tolerance_px: 1e-2,
            min_gradient_energy: 1e-10,
            robust_k: None,
            robust_rounds: 2,
        }
    }

    fn validate(&self) -> Result<(), MotionError> {
        if self.levels == 0 {
            return Err(MotionError::InvalidParameter {
                name: "levels",
                value: 0.0,
                why: "need at least one level",
            });
        }
        if self.max_iterations == 0 {
            return Err(MotionError::InvalidParameter {
                name: "max_iterations",
                value: 0.0,
                why: "need at least one iteration",
            });
        }
        if !(self.tolerance_px.is_finite() && self.tolerance_px >= 0.0) {
            return Err(MotionError::InvalidParameter {
                name: "tolerance_px",
                value: self.tolerance_px,
                why: "must be finite and non-negative",
            });
        }
        if let Some(k) = self.robust_k
            && !(k.is_finite() && k > 0.0)
        {
            return Err(MotionError::InvalidParameter {
                name: "robust_k",
                value: k,
                why: "must be finite and positive",
            });
        }
        Ok(())
    }
}

impl Default for DirectConfig {
    fn default() -> Self {
        Self::defaults()
    }
}

/// Estimates the affine between two planes directly (no flow field). See the
/// module docs for the formulation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DirectEstimator {
    /// Settings.
    pub config: DirectConfig,
}

/// A pyramid level: samples and where they sit in the source image.
struct Level {
    width: usize,
    height: usize,
    data: Vec<f32>,
    map: PixelMap,
}

impl Level {
    fn from_mapped(m: &Mapped) -> Self {
        Self {
            width: m.plane.width() as usize,
            height: m.plane.height() as usize,
            data: m.plane.as_raw().clone(),
            map: m.map,
        }
    }

    /// 2×2 average: pixel (j, i) of the result covers (2j..2j+1, 2i..2i+1),
    /// so its centre is at `(2j + 0.5, 2i + 0.5)` of this level.
    fn down(&self) -> Self {
        let (w, h) = (self.width / 2, self.height / 2);
        let mut data = Vec::with_capacity(w * h);
        for i in 0..h {
            let r0 = &self.data[2 * i * self.width..];
            let r1 = &self.data[(2 * i + 1) * self.width..];
            for j in 0..w {
                data.push(0.25 * (r0[2 * j] + r0[2 * j + 1] + r1[2 * j] + r1[2 * j + 1]));
            }
        }
        let half = PixelMap {
            origin: [0.5, 0.5],
            step: [2.0, 2.0],
            source_size: self.map.source_size,
        };
        Self {
            width: w,
            height: h,
            data,
            map: self.map.then(&half),
        }
    }
}

/// Bilinear sample at plane coordinates `(x, y)` known to be inside
/// `[0, w−1] × [0, h−1]`.
#[inline]
fn bilinear(data: &[f32], width: usize, height: usize, x: f64, y: f64) -> f32 {
    let x0 = (x.floor() as usize).min(width.saturating_sub(2));
    let y0 = (y.floor() as usize).min(height.saturating_sub(2));
    let fx = (x - x0 as f64) as f32;
    let fy = (y - y0 as f64) as f32;
    let i = y0 * width + x0;
    let top = data[i] + fx * (data[i + 1] - data[i]);
    let bottom = data[i + width] + fx * (data[i + width + 1] - data[i + width]);
    top + fy * (bottom - top)
}

/// The reference side of one level, fixed while the estimate moves.
struct RefLevel<'a> {
    level: &'a Level,
    /// Gradient per **source** pixel (central differences / step); zero on
    /// the border rows and columns, which are never used.
    gx: Vec<f32>,
    gy: Vec<f32>,
    /// Centred source coordinate of each column and row.
    cx: Vec<f64>,
    cy: Vec<f64>,
    /// `cx` in f32, for the per-pixel sums.
    cx32: Vec<f32>,
    /// Source centre.
    centre: (f64, f64),
    /// Pyramid level (0 = finest).
    index: usize,
}

impl<'a> RefLevel<'a> {
    fn new(level: &'a Level, centre: (f64, f64), index: usize) -> Self {
        let (w, h) = (level.width, level.height);
        let mut gx = vec![0.0; w * h];
        let mut gy = vec![0.0; w * h];
        let sx = (0.5 / level.map.step[0]) as f32;
        let sy = (0.5 / level.map.step[1]) as f32;
        let d = &level.data;
        for i in 1..h.saturating_sub(1) {
            for j in 1..w.saturating_sub(1) {
                let k = i * w + j;
                gx[k] = sx * (d[k + 1] - d[k - 1]);
                gy[k] = sy * (d[k + w] - d[k - w]);
            }
        }
        let cx: Vec<f64> = (0..w)
            .map(|j| level.map.to_source(j as f64, 0.0).0 - centre.0)
            .collect();
        let cx32 = cx.iter().map(|&v| v as f32).collect();
        let cy = (0..h)
            .map(|i| level.map.to_source(0.0, i as f64).1 - centre.1)
            .collect();
        Self {
            level,
            gx,
            gy,
            cx,
            cy,
            cx32,
            centre,
            index,
        }
    }
}

/// Per-row sums of one Gauss–Newton pass.
#[derive(Clone, Copy, Default)]
struct RowSums {
    b: [f64; 6],
    sse: f64,
    count: usize,
}

/// The interval of columns `[j0, j1)` of reference row `i` whose warp lands
/// inside the live plane (and which are not on the border).
fn row_interval(rl: &RefLevel<'_>, live: &Level, warp: &PlaneWarp, i: usize) -> (usize, usize) {
    let w = rl.level.width;
    let mut lo = 1.0_f64;
    let mut hi = w as f64 - 2.0;
    // live plane x = ax + bx·j, y = ay + by·j
    let (ax, bx) = (warp.x0 + warp.xy * i as f64, warp.xx);
    let (ay, by) = (warp.y0 + warp.yy * i as f64, warp.yx);
    for (a, b, max) in [
        (ax, bx, live.width as f64 - 1.0),
        (ay, by, live.height as f64 - 1.0),
    ] {
        // 0 ≤ a + b·j ≤ max
        if b.abs() < 1e-15 {
            if a < 0.0 || a > max {
                return (0, 0);
            }
        } else {
            let (t0, t1) = ((0.0 - a) / b, (max - a) / b);
            let (t0, t1) = if t0 <= t1 { (t0, t1) } else { (t1, t0) };
            lo = lo.max(t0);
            hi = hi.min(t1);
        }
    }
    // shrink by a hair so round-off never steps outside
    let j0 = (lo + 1e-9).ceil().max(1.0);
    let j1 = (hi - 1e-9).floor();
    if !(j0.is_finite() && j1.is_finite()) || j1 < j0 {
        return (0, 0);
    }
    (j0 as usize, j1 as usize + 1)
}

/// The current estimate as an affine from reference plane pixels `(j, i)` to
/// live plane pixels: `x = x0 + xx·j + xy·i`, `y = y0 + yx·j + yy·i`.
struct PlaneWarp {
    x0: f64,
    xx: f64,
    xy: f64,
    y0: f64,
    yx: f64,
    yy: f64,
}

impl PlaneWarp {
    fn new(affine: &Affine, reference: &PixelMap, live: &PixelMap, centre: (f64, f64)) -> Self {
        let (m, t) = affine.matrix();
        // source-centred c = o + k·p − centre; c' = M c + t; p' = (c' + centre − o')/k'
        let (ox, oy) = (
            reference.origin[0] - centre.0,
            reference.origin[1] - centre.1,
        );
        let (kx, ky) = (reference.step[0], reference.step[1]);
        let (lx, ly) = (live.step[0], live.step[1]);
        let (lox, loy) = (live.origin[0] - centre.0, live.origin[1] - centre.1);
        Self {
            x0: (m[0][0] * ox + m[0][1] * oy + t[0] - lox) / lx,
            xx: m[0][0] * kx / lx,
            xy: m[0][1] * ky / lx,
            y0: (m[1][0] * ox + m[1][1] * oy + t[1] - loy) / ly,
            yx: m[1][0] * kx / ly,
            yy: m[1][1] * ky / ly,
        }
    }
}

/// `ΣJᵀJ` kept per row as the moments `Σ g_ab·x^p` (ab ∈ {xx, xy, yy},
/// p = 0..2) over the row's current interval, so that when the intervals
/// move with the estimate only the columns that entered or left are summed
/// (the Hessian of the inverse-compositional step depends on the reference
/// and the pixel set only).
struct RowMoments {
    /// Current interval of each row.
    intervals: Vec<(usize, usize)>,
    /// `[g_xx·(1, x, x²), g_xy·(…), g_yy·(…)]` per row.
    moments: Vec<[f64; 9]>,
    /// Used pixels per row.
    counts: Vec<usize>,
}

impl RowMoments {
    fn new(height: usize) -> Self {
        Self {
            intervals: vec![(0, 0); height],
            moments: vec![[0.0; 9]; height],
            counts: vec![0; height],
        }
    }

    /// Signed moments of columns `a..b` of row `i`.
    fn add_columns(
        rl: &RefLevel<'_>,
        mask: Option<&[bool]>,
        i: usize,
        (a, b): (usize, usize),
        sign: f64,
        acc: &mut [f64; 9],
        count: &mut usize,
    ) {
        if b <= a {
            return;
        }
        let w = rl.level.width;
        let mut s = [0.0_f64; 9];
        let mut n = 0usize;
        for j in a..b {
            let k = i * w + j;
            if let Some(m) = mask
                && !m[k]
            {
                continue;
            }
            let (gx, gy) = (f64::from(rl.gx[k]), f64::from(rl.gy[k]));
            let x = rl.cx[j];
            let x2 = x * x;
            for (q, p) in [gx * gx, gx * gy, gy * gy].into_iter().enumerate() {
                s[3 * q] += p;
                s[3 * q + 1] += p * x;
                s[3 * q + 2] += p * x2;
            }
            n += 1;
        }
        for (a, v) in acc.iter_mut().zip(s) {
            *a += sign * v;
        }
        if sign > 0.0 {
            *count += n;
        } else {
            *count -= n;
        }
    }

    /// Move every row to its new interval.
    fn update(&mut self, rl: &RefLevel<'_>, intervals: &[(usize, usize)], mask: Option<&[bool]>) {
        for (i, &(n0, n1)) in intervals.iter().enumerate() {
            let (o0, o1) = self.intervals[i];
            let (o0, o1, n1) = (o0, o1.max(o0), n1.max(n0));
            if (o0, o1) == (n0, n1) {
                continue;
            }
            let (acc, count) = (&mut self.moments[i], &mut self.counts[i]);
            if o0 == o1 || n0 == n1 || n1 <= o0 || o1 <= n0 {
                // empty or disjoint: start the row afresh
                *acc = [0.0; 9];
                *count = 0;
                Self::add_columns(rl, mask, i, (n0, n1), 1.0, acc, count);
            } else {
                if n0 < o0 {
                    Self::add_columns(rl, mask, i, (n0, o0), 1.0, acc, count);
                } else {
                    Self::add_columns(rl, mask, i, (o0, n0), -1.0, acc, count);
                }
                if n1 > o1 {
                    Self::add_columns(rl, mask, i, (o1, n1), 1.0, acc, count);
                } else {
                    Self::add_columns(rl, mask, i, (n1, o1), -1.0, acc, count);
                }
            }
            self.intervals[i] = (n0, n1);
        }
    }

    /// Used pixels.
    fn count(&self) -> usize {
        self.counts.iter().sum()
    }

    /// `ΣJᵀJ` (6×6, row-major) from the row moments.
    fn hessian(&self, rl: &RefLevel<'_>) -> [f64; 36] {
        // blocks G_ab[φi φj], φ = (x, y, 1), for ab ∈ {xx, xy, yy}
        let mut g = [[0.0_f64; 9]; 3];
        for (sp, &y) in self.moments.iter().zip(&rl.cy) {
            for (q, gb) in g.iter_mut().enumerate() {
                let (s0, s1, s2) = (sp[3 * q], sp[3 * q + 1], sp[3 * q + 2]);
                // φφᵀ = [[x², xy, x], [xy, y², y], [x, y, 1]]
                let m = [s2, y * s1, s1, y * s1, y * y * s0, y * s0, s1, y * s0, s0];
                for (acc, v) in gb.iter_mut().zip(m) {
                    *acc += v;
                }
            }
        }
        let mut h = [0.0_f64; 36];
        for r in 0..3 {
            for c in 0..3 {
                h[r * 6 + c] = g[0][r * 3 + c];
                h[r * 6 + c + 3] = g[1][r * 3 + c];
                h[(r + 3) * 6 + c] = g[1][r * 3 + c];
                h[(r + 3) * 6 + c + 3] = g[2][r * 3 + c];
            }
        }
        h
    }
}

/// One in 32.32 fixed point.
const FIXED_ONE: f64 = 4_294_967_296.0;
/// The weight of one fixed-point unit.
const FIXED_STEP: f32 = 1.0 / 4_294_967_296.0;

/// Sums of one reference row over columns `j0..j1`.
#[inline(always)]
fn row_sums<const MASKED: bool>(
    rl: &RefLevel<'_>,
    live: &Level,
    warp: &PlaneWarp,
    i: usize,
    (j0, j1): (usize, usize),
    mask: &[bool],
) -> RowSums {
    let w = rl.level.width;
    let mut out = RowSums::default();
    if j1 <= j0 {
        return out;
    }
    let (ax, ay) = (warp.x0 + warp.xy * i as f64, warp.y0 + warp.yy * i as f64);
    let (sx, sy) = (ax + warp.xx * j0 as f64, ay + warp.yx * j0 as f64);
    let base = i * w;
    let reference = &rl.level.data[base + j0..base + j1];
    let gxs = &rl.gx[base + j0..base + j1];
    let gys = &rl.gy[base + j0..base + j1];
    let cxs = &rl.cx32[j0..j1];
    let masks = if MASKED {
        &mask[base + j0..base + j1]
    } else {
        &mask[..0]
    };
    let (mut s_gx, mut s_gxx, mut s_gy, mut s_gyx) = (0.0_f32, 0.0_f32, 0.0_f32, 0.0_f32);
    let mut sse = 0.0_f32;
    let mut count = 0usize;
    let (lw, lh) = (live.width, live.height);
    // positions along the row in 32.32 fixed point: the integer part is
    // the bilinear cell, the fraction its weight (2⁻³² px per step)
    let fixed = |v: f64| (v * FIXED_ONE).round() as i64;
    let (mut px, mut py) = (fixed(sx), fixed(sy));
    let (qx, qy) = (fixed(warp.xx), fixed(warp.yx));
    let (max_x, max_y) = (lw as i64 - 2, lh as i64 - 2);
    let data = &live.data[..];
    for (n, (((&r, &gx), &gy), &cx)) in reference.iter().zip(gxs).zip(gys).zip(cxs).enumerate() {
        let (x, y) = (px, py);
        px += qx;
        py += qy;
        if MASKED && !masks[n] {
            continue;
        }
        let x0 = (x >> 32).max(0).min(max_x);
        let y0 = (y >> 32).max(0).min(max_y);
        let fx = (x - (x0 << 32)) as f32 * FIXED_STEP;
        let fy = (y - (y0 << 32)) as f32 * FIXED_STEP;
        let i = y0 as usize * lw + x0 as usize;
        let Some(q) = data.get(i..i + lw + 2) else {
            continue;
        };
        let (a, b) = (q[0], q[1]);
        let (c, d) = (q[lw], q[lw + 1]);
        let top = a + fx * (b - a);
        let bottom = c + fx * (d - c);
        let e = top + fy * (bottom - top) - r;
        let (ex, ey) = (gx * e, gy * e);
        s_gx += ex;
        s_gxx += ex * cx;
        s_gy += ey;
        s_gyx += ey * cx;
        sse += e * e;
        if MASKED {
            count += 1;
        }
    }
    if !MASKED {
        count = j1 - j0;
    }
    let cy = rl.cy[i];
    let (s_gx, s_gxx, s_gy, s_gyx) = (
        f64::from(s_gx),
        f64::from(s_gxx),
        f64::from(s_gy),
        f64::from(s_gyx),
    );
    out.b = [s_gxx, cy * s_gx, s_gx, s_gyx, cy * s_gy, s_gy];
    out.sse = f64::from(sse);
    out.count = count;
    out
}

/// One pass: residuals at the current warp, `ΣJᵀe` and `Σe²` per row. Rows
/// are summed in f32 (a row is at most a few hundred terms) and the rows in
/// f64, in row order whatever `par`, so both paths give identical results.
fn gradient_pass(
    rl: &RefLevel<'_>,
    live: &Level,
    warp: &PlaneWarp,
    intervals: &[(usize, usize)],
    mask: Option<&[bool]>,
    par: Par,
) -> Vec<RowSums> {
    let row = |i: usize| -> RowSums {
        match mask {
            None => row_sums::<false>(rl, live, warp, i, intervals[i], &[]),
            Some(m) => row_sums::<true>(rl, live, warp, i, intervals[i], m),
        }
    };
    let h = rl.level.height;
    match par {
        Par::Seq => (0..h).map(row).collect(),
        Par::Rayon(_) => (0..h).into_par_iter().map(row).collect(),
    }
}

/// Absolute residuals `|e|` of every pixel (0 where unused) and a mask of the
/// pixels kept by the MAD threshold.
fn trim_mask(
    rl: &RefLevel<'_>,
    live: &Level,
    warp: &PlaneWarp,
    intervals: &[(usize, usize)],
    k: f64,
) -> Vec<bool> {
    let w = rl.level.width;
    let mut residuals = Vec::new();
    let mut all = vec![f64::INFINITY; w * rl.level.height];
    for (i, &(j0, j1)) in intervals.iter().enumerate() {
        let (ax, ay) = (warp.x0 + warp.xy * i as f64, warp.y0 + warp.yy * i as f64);
        for j in j0..j1 {
            let x = ax + warp.xx * j as f64;
            let y = ay + warp.yx * j as f64;
            let k = i * w + j;
            let e =
                f64::from(bilinear(&live.data, live.width, live.height, x, y) - rl.level.data[k]);
            all[k] = e.abs();
            residuals.push(e.abs());
        }
    }
    let threshold = mad_threshold(&residuals, k);
    all.iter().map(|r| *r <= threshold).collect()
}

/// Row intervals, the factor of `ΣJᵀJ` over them, its gradient energy, pixel count.
type CachedSystem = (Vec<(usize, usize)>, SpdFactor, f64, usize);

/// What one level returns.
struct LevelResult {
    affine: Affine,
    factor: SpdFactor,
    sse: f64,
    count: usize,
    gradient_energy: f64,
    /// The step gain reached (handed to the next finer level).
    gain: f64,
}

impl DirectEstimator {
    /// With [`DirectConfig::defaults`].
    #[must_use]
    pub fn new(config: DirectConfig) -> Self {
        Self { config }
    }

    /// Estimate the affine from `reference` to `live` (planes of the same
    /// transform, same size and pixel map), starting from the identity.
    ///
    /// # Errors
    /// Planes of different sizes or maps, non-finite samples, a plane too
    /// small, textureless planes, a singular system at the finest level.
    pub fn estimate(
        &self,
        reference: &Mapped,
        live: &Mapped,
        par: Par,
    ) -> Result<MotionEstimate, MotionError> {
        self.estimate_from(reference, live, &Affine::identity(), par)
    }

    /// As [`DirectEstimator::estimate`], starting from `initial`.
    ///
    /// # Errors
    /// As [`DirectEstimator::estimate`]; also a non-finite `initial`.
    pub fn estimate_from(
        &self,
        reference: &Mapped,
        live: &Mapped,
        initial: &Affine,
        par: Par,
    ) -> Result<MotionEstimate, MotionError> {
        self.config.validate()?;
        check_pair(reference, live)?;
        if !initial.is_finite() {
            return Err(MotionError::BadAffine {
                a: initial.a,
                why: "initial estimate is not finite",
            });
        }
        let min = self.config.min_level_size.max(4);
        if reference.plane.width() < 4 || reference.plane.height() < 4 {
            return Err(MotionError::PlaneTooSmall {
                width: reference.plane.width(),
                height: reference.plane.height(),
                min: 4,
                what: "direct estimator",
            });
        }
        let mut ref_levels = vec![Level::from_mapped(reference)];
        let mut live_levels = vec![Level::from_mapped(live)];
        while ref_levels.len() < self.config.levels {
            let last = &ref_levels[ref_levels.len() - 1];
            if (last.width / 2).min(last.height / 2) < min as usize {
                break;
            }
            let next_ref = last.down();
            let next_live = live_levels[live_levels.len() - 1].down();
            ref_levels.push(next_ref);
            live_levels.push(next_live);
        }
        let centre = reference.map.source_centre();
        let mut affine = *initial;
        let mut gain = 1.0;
        let n_levels = ref_levels.len();
        let mut finest = None;
        for level in (0..n_levels).rev() {
            let rl = RefLevel::new(&ref_levels[level], centre, level);
            let result = self.run_level(&rl, &live_levels[level], affine, gain, None, par);
            match result {
                Ok(r) => {
                    if level == 0 {
                        finest = Some((r, rl));
                    } else {
                        affine = r.affine;
                        gain = r.gain;
                    }
                }
                // a coarse level without enough structure is skipped
                Err(e) if level > 0 => {
                    let _ = e;
                }
                Err(e) => return Err(e),
            }
        }
        let Some((mut result, rl)) = finest else {
            return Err(MotionError::BadAffine {
                a: affine.a,
                why: "finest level produced no estimate",
            });
        };
        let n_points = result.count;
        if let Some(k) = self.config.robust_k {
            for _ in 0..self.config.robust_rounds {
                let warp =
                    PlaneWarp::new(&result.affine, &rl.level.map, &live_levels[0].map, centre);
                let intervals: Vec<_> = (0..rl.level.height)
                    .map(|i| row_interval(&rl, &live_levels[0], &warp, i))
                    .collect();
                let mask = trim_mask(&rl, &live_levels[0], &warp, &intervals, k);
                result = self.run_level(
                    &rl,
                    &live_levels[0],
                    result.affine,
                    result.gain,
                    Some(&mask),
                    par,
                )?;
            }
        }
        let dof = (result.count as f64 - 6.0).max(1.0);
        let variance = result.sse / dof;
        let inverse = result.factor.inverse();
        let mut covariance = [[0.0; 6]; 6];
        for (i, row) in covariance.iter_mut().enumerate() {
            for (j, value) in row.iter_mut().enumerate() {
                *value = variance * inverse[i * 6 + j];
            }
        }
        let rms_intensity = (result.sse / result.count.max(1) as f64).sqrt();
        finite_estimate(
            MotionEstimate {
                affine: result.affine,
                covariance,
                n_points,
                n_inliers: result.count,
                rms: rms_intensity / result.gradient_energy.sqrt(),
                model: ModelKind::Affine,
                status: crate::Status::Ok,
                confidence: 0.0,
            },
            "direct",
        )
    }

    fn run_level(
        &self,
        rl: &RefLevel<'_>,
        live: &Level,
        start: Affine,
        start_gain: f64,
        mask: Option<&[bool]>,
        par: Par,
    ) -> Result<LevelResult, MotionError> {
        let centre = rl.centre;
        let level_index_energy_floor = self.config.min_gradient_energy;
        let mut affine = start;
        let mut cached: Option<CachedSystem> = None;
        let mut moments = RowMoments::new(rl.level.height);
        let mut last_sse = 0.0;
        let mut last_count = 0;
        // the last accepted point: estimate, mean squared residual, raw step
        let mut previous: Option<Accepted> = None;
        let mut gain = start_gain;
        let mut backtracks = 0;
        let level_step = rl.level.map.step[0].max(rl.level.map.step[1]);
        let tol = self.config.tolerance_px * level_step;
        let small = NOISE_FLOOR_STEP_PX * level_step;
        let mut last_step = f64::INFINITY;
        let (half_w, half_h) = (
            f64::from(rl.level.map.source_size[0]) / 2.0,
            f64::from(rl.level.map.source_size[1]) / 2.0,
        );
        for _ in 0..self.config.max_iterations {
            let warp = PlaneWarp::new(&affine, &rl.level.map, &live.map, centre);
            let intervals: Vec<_> = (0..rl.level.height)
                .map(|i| row_interval(rl, live, &warp, i))
                .collect();
            let reuse = matches!(&cached, Some((iv, ..)) if *iv == intervals);
            if !reuse {
                moments.update(rl, &intervals, mask);
                let h = moments.hessian(rl);
                let count = moments.count();
                if count < 6 {
                    return Err(MotionError::TooFewPoints {
                        found: count,
                        needed: 6,
                        model: "direct",
                    });
                }
                let energy = (h[2 * 6 + 2] + h[5 * 6 + 5]) / count as f64;
                if energy.is_nan() || energy < level_index_energy_floor || energy == 0.0 {
                    return Err(MotionError::Textureless {
                        level: rl.index,
                        gradient_energy: energy,
                        n_pixels: count,
                        min_energy: level_index_energy_floor,
                    });
                }
                let factor = SpdFactor::new(6, &h, "direct")?;
                cached = Some((intervals.clone(), factor, energy, count));
            }
            let Some((_, factor, _, _)) = &cached else {
                break;
            };
            let rows = gradient_pass(rl, live, &warp, &intervals, mask, par);
            let mut b = [0.0_f64; 6];
            let mut sse = 0.0;
            let mut count = 0;
            for r in &rows {
                for (acc, v) in b.iter_mut().zip(r.b) {
                    *acc += v;
                }
                sse += r.sse;
                count += r.count;
            }
            let mean = sse / count.max(1) as f64;
            let raw: [f64; 6];
            match &mut previous {
                // safeguard: a step that raised the mean squared residual is
                // undone and retried at half the gain, twice at most
                Some(p) if mean > p.mean => {
                    backtracks += 1;
                    affine = p.affine;
                    // a small step that did not pay is the noise floor
                    if backtracks > 2 || last_step < small {
                        break;
                    }
                    gain *= 0.5;
                    p.gain = gain;
                    raw = p.raw;
                }
                _ => {
                    // secant estimate of the response: after the step
                    // `g·Δp` the new raw step is `Δ ≈ (1 − k·g)·Δp`; with
                    // `⟨Δ, Δp⟩_H = Δ·bp` this gives `k`, and the gain `1/k`
                    let delta = factor.solve(&b);
                    raw = [delta[0], delta[1], delta[2], delta[3], delta[4], delta[5]];
                    if let Some(p) = &previous {
                        let along: f64 = raw.iter().zip(&p.b).map(|(d, b)| d * b).sum();
                        let norm: f64 = p.raw.iter().zip(&p.b).map(|(d, b)| d * b).sum();
                        let k = (1.0 - along / norm) / p.gain;
                        if norm > 0.0 && k.is_finite() && k > 0.0 {
                            gain = (1.0 / k).clamp(MIN_GAIN, MAX_GAIN);
                        }
                    }
                    previous = Some(Accepted {
                        affine,
                        mean,
                        raw,
                        b,
                        gain,
                    });
                    last_sse = sse;
                    last_count = count;
                }
            }
            let step = Affine {
                a: raw.map(|v| v * gain),
            };
            let Some(step_inverse) = step.inverse() else {
                return Err(MotionError::BadAffine {
                    a: step.a,
                    why: "Gauss–Newton update is not invertible",
                });
            };
            let next = affine.compose(&step_inverse);
            if !next.is_finite() {
                return Err(MotionError::BadAffine {
                    a: next.a,
                    why: "Gauss–Newton diverged",
                });
            }
            affine = next;
            last_step = step.max_corner_flow(half_w, half_h);
            if last_step < tol {
                break;
            }
        }
        let Some((_, factor, energy, _)) = cached else {
            return Err(MotionError::TooFewPoints {
                found: 0,
                needed: 6,
                model: "direct",
            });
        };
        Ok(LevelResult {
            affine,
            factor,
            sse: last_sse,
            count: last_count,
            gradient_energy: energy,
            gain,
        })
    }
}

/// Smallest Gauss–Newton step gain.
const MIN_GAIN: f64 = 0.25;
/// Largest Gauss–Newton step gain.
const MAX_GAIN: f64 = 2.0;
/// A step below this (level pixels at the image corners) that raised the
/// mean squared residual ends the level without backtracking: it is the
/// noise floor, not an overshoot.
const NOISE_FLOOR_STEP_PX: f64 = 0.1;

/// The last accepted Gauss–Newton point of a level.
struct Accepted {
    affine: Affine,
    mean: f64,
    /// `(ΣJᵀJ)⁻¹ ΣJᵀe` there.
    raw: [f64; 6],
    /// `ΣJᵀe` there.
    b: [f64; 6],
    /// The gain the step from here was taken with.
    gain: f64,
}

/// Same size, same map, finite samples.
/// `estimate` if every number in it is finite, else
/// [`MotionError::NonFiniteEstimate`] naming the first bad part.
pub(crate) fn finite_estimate(
    estimate: MotionEstimate,
    model: &'static str,
) -> Result<MotionEstimate, MotionError> {
    let bad = [
        (
            "affine",
            estimate.affine.a.iter().copied().find(|v| !v.is_finite()),
        ),
        ("rms", Some(estimate.rms).filter(|v| !v.is_finite())),
        (
            "covariance",
            estimate
                .covariance
                .iter()
                .flatten()
                .copied()
                .find(|v| !v.is_finite()),
        ),
    ]
    .into_iter()
    .find_map(|(what, value)| value.map(|v| (what, v)));
    match bad {
        Some((what, value)) => Err(MotionError::NonFiniteEstimate { what, value, model }),
        None => Ok(estimate),
    }
}

pub(crate) fn check_pair(reference: &Mapped, live: &Mapped) -> Result<(), MotionError> {
    let (rw, rh) = reference.plane.dimensions();
    let (lw, lh) = live.plane.dimensions();
    if (rw, rh) != (lw, lh) {
        return Err(MotionError::SizeMismatch {
            reference_w: rw,
            reference_h: rh,
            live_w: lw,
            live_h: lh,
            what: "planes",
        });
    }
    if reference.map != live.map {
        return Err(MotionError::SizeMismatch {
            reference_w: reference.map.source_size[0],
            reference_h: reference.map.source_size[1],
            live_w: live.map.source_size[0],
            live_h: live.map.source_size[1],
            what: "pixel maps",
        });
    }
    for (which, m) in [("reference", reference), ("live", live)] {
        if let Some(index) = m.plane.as_raw().iter().position(|v| !v.is_finite()) {
            return Err(MotionError::NonFinitePlane {
                which,
                x: (index % rw as usize) as u32,
                y: (index / rw as usize) as u32,
            });
        }
    }
    Ok(())
}
