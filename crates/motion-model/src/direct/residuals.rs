//! The residual pass: `e = L(A(c)) − R(c)` along each row (a 32.32
//! fixed-point walk, the lerps and the sums in SIMD lanes), `ΣJᵀe` and `Σe²`
//! per row, and the MAD trimming mask.

use entropy_image::Par;
use entropy_image::pyramid::Level;
use entropy_image::sample::{FixedPointWalk, RowCorners};
use pulp::{Simd, WithSimd};
use rayon::prelude::*;

use super::pyramid::RefLevel;
use super::warp::PlaneWarp;
use crate::fit::mad_threshold;

/// Per-row sums of one Gauss–Newton pass.
#[derive(Clone, Copy, Default)]
pub(super) struct RowSums {
    pub(super) b: [f64; 6],
    pub(super) sse: f64,
    pub(super) count: usize,
}

/// Sums of one reference row over columns `j0..j1`.
#[inline(always)]
pub(super) fn row_sums<const MASKED: bool>(
    rl: &RefLevel<'_>,
    live: &Level,
    warp: &PlaneWarp,
    i: usize,
    (j0, j1): (usize, usize),
    mask: &[bool],
) -> RowSums {
    let w = rl.level.width();
    let mut out = RowSums::default();
    if j1 <= j0 {
        return out;
    }
    let (ax, ay) = (warp.x0 + warp.xy * i as f64, warp.y0 + warp.yy * i as f64);
    let (sx, sy) = (ax + warp.xx * j0 as f64, ay + warp.yx * j0 as f64);
    let base = i * w;
    let reference = &rl.level.data()[base + j0..base + j1];
    let gxs = &rl.gx.data()[base + j0..base + j1];
    let gys = &rl.gy.data()[base + j0..base + j1];
    let cxs = &rl.cx32[j0..j1];
    let masks = if MASKED {
        &mask[base + j0..base + j1]
    } else {
        &mask[..0]
    };
    let (mut s_gx, mut s_gxx, mut s_gy, mut s_gyx) = (0.0_f32, 0.0_f32, 0.0_f32, 0.0_f32);
    let mut sse = 0.0_f32;
    let mut count = 0usize;
    let view = live.view();
    // positions along the row in 32.32 fixed point (see `FixedPointWalk`)
    let mut walk = FixedPointWalk::new((sx, sy), (warp.xx, warp.yx));
    for (n, (((&r, &gx), &gy), &cx)) in reference.iter().zip(gxs).zip(gys).zip(cxs).enumerate() {
        let at = walk;
        walk.advance();
        if MASKED && !masks[n] {
            continue;
        }
        let Some(sample) = at.sample(&view) else {
            continue;
        };
        let e = sample - r;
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

/// The partial sums of the lane kernel: term `k` of a row goes to partial
/// `k mod 8`, whatever the SIMD width (one 8-lane vector with AVX2, eight
/// scalars on the portable path), so every instruction set gives the same
/// bits.
const PARTIALS: usize = 8;

/// The row buffers of the residual pass, kept by the caller so that the
/// iterations do not allocate.
#[derive(Default)]
pub(super) struct RowScratch {
    samples: Vec<f32>,
    corners: RowCorners,
}

/// The five per-pixel terms of a row, `e = s − r`:
/// `[gx·e, gx·e·cx, gy·e, gy·e·cx, e²]`.
#[inline(always)]
fn terms(s: f32, r: f32, gx: f32, gy: f32, cx: f32) -> [f32; 5] {
    let e = s - r;
    let (ex, ey) = (gx * e, gy * e);
    [ex, ex * cx, ey, ey * cx, e * e]
}

/// `partials[q]` summed in a fixed tree: `((p0 + p1) + (p2 + p3)) + ((p4 + p5) + (p6 + p7))`.
#[inline(always)]
fn fold_partials(p: &[f32; PARTIALS]) -> f32 {
    ((p[0] + p[1]) + (p[2] + p[3])) + ((p[4] + p[5]) + (p[6] + p[7]))
}

/// The row's five sums in the lanes' order, one term at a time: the
/// reference of [`LaneSums`] (bit for bit, property test
/// `lane_sums_equal_the_eight_partial_reference`).
pub(super) fn lane_sums_reference(
    s: &[f32],
    r: &[f32],
    gx: &[f32],
    gy: &[f32],
    cx: &[f32],
) -> [f32; 5] {
    let mut partials = [[0.0_f32; PARTIALS]; 5];
    for (k, ((((&s, &r), &gx), &gy), &cx)) in s.iter().zip(r).zip(gx).zip(gy).zip(cx).enumerate() {
        for (p, t) in partials.iter_mut().zip(terms(s, r, gx, gy, cx)) {
            p[k % PARTIALS] += t;
        }
    }
    partials.map(|p| fold_partials(&p))
}

/// `[Σ gx·e, Σ gx·e·cx, Σ gy·e, Σ gy·e·cx, Σ e²]` of a row (`e = s − r`) in
/// SIMD lanes: [`PARTIALS`] partial sums per term (see there), folded in a
/// fixed tree. A different order from a serial sum: the rounding error is
/// at most about `(n/8 + 6)·2⁻²⁴·Σ|term|` against the exact sum of the
/// terms (`n/8 + 3` additions deep and three roundings per term), below the
/// serial sum's `(n + 6)·2⁻²⁴·Σ|term|`; property test
/// `lane_sums_are_within_the_f32_bound_of_the_f64_sum`.
struct LaneSums<'a> {
    s: &'a [f32],
    r: &'a [f32],
    gx: &'a [f32],
    gy: &'a [f32],
    cx: &'a [f32],
}

/// One vector of terms added into the five accumulators.
#[inline(always)]
fn add_terms<S: Simd>(simd: S, acc: &mut [S::f32s; 5], [s, r, gx, gy, cx]: [S::f32s; 5]) {
    let e = simd.sub_f32s(s, r);
    let (ex, ey) = (simd.mul_f32s(gx, e), simd.mul_f32s(gy, e));
    acc[0] = simd.add_f32s(acc[0], ex);
    acc[1] = simd.add_f32s(acc[1], simd.mul_f32s(ex, cx));
    acc[2] = simd.add_f32s(acc[2], ey);
    acc[3] = simd.add_f32s(acc[3], simd.mul_f32s(ey, cx));
    acc[4] = simd.add_f32s(acc[4], simd.mul_f32s(e, e));
}

impl WithSimd for LaneSums<'_> {
    type Output = [f32; 5];

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) -> [f32; 5] {
        let Self { s, r, gx, gy, cx } = self;
        let lanes = S::F32_LANES;
        if lanes == 0 || !PARTIALS.is_multiple_of(lanes) || lanes > PARTIALS {
            return lane_sums_reference(s, r, gx, gy, cx);
        }
        // vectors per group of PARTIALS terms
        let per = PARTIALS / lanes;
        let n = s
            .len()
            .min(r.len())
            .min(gx.len())
            .min(gy.len())
            .min(cx.len());
        let whole = n - n % PARTIALS;
        let (sv, _) = S::as_simd_f32s(&s[..whole]);
        let (rv, _) = S::as_simd_f32s(&r[..whole]);
        let (gxv, _) = S::as_simd_f32s(&gx[..whole]);
        let (gyv, _) = S::as_simd_f32s(&gy[..whole]);
        let (cxv, _) = S::as_simd_f32s(&cx[..whole]);
        let zero = simd.splat_f32s(0.0);
        // acc[v] holds partials v·lanes .. (v + 1)·lanes
        let mut acc = [[zero; 5]; PARTIALS];
        for (k, ((((&s, &r), &gx), &gy), &cx)) in
            sv.iter().zip(rv).zip(gxv).zip(gyv).zip(cxv).enumerate()
        {
            add_terms(simd, &mut acc[k % per], [s, r, gx, gy, cx]);
        }
        let mut partials = [[0.0_f32; PARTIALS]; 5];
        for (v, a) in acc.iter().enumerate().take(per) {
            for (q, p) in partials.iter_mut().enumerate() {
                simd.partial_store_f32s(&mut p[v * lanes..(v + 1) * lanes], a[q]);
            }
        }
        // the last terms, in order, to partials 0, 1, …
        for (k, ((((&s, &r), &gx), &gy), &cx)) in s[whole..n]
            .iter()
            .zip(&r[whole..n])
            .zip(&gx[whole..n])
            .zip(&gy[whole..n])
            .zip(&cx[whole..n])
            .enumerate()
        {
            for (p, t) in partials.iter_mut().zip(terms(s, r, gx, gy, cx)) {
                p[k] += t;
            }
        }
        partials.map(|p| fold_partials(&p))
    }
}

/// [`row_sums`] without a mask, in lanes: the samples of the row into the
/// scratch ([`FixedPointWalk::sample_row_lanes`], the lerps in lanes), then
/// the sums in lanes ([`LaneSums`]). Not the same bits as [`row_sums`]: the
/// fractions are truncated to 23 bits and the sums run in another order (see
/// both for the bounds). A row with a cell outside the live view (never for
/// the rows' intervals) is handed to [`row_sums`].
pub(super) fn row_sums_fast(
    rl: &RefLevel<'_>,
    live: &Level,
    warp: &PlaneWarp,
    i: usize,
    (j0, j1): (usize, usize),
    scratch: &mut RowScratch,
) -> RowSums {
    let mut out = RowSums::default();
    if j1 <= j0 {
        return out;
    }
    let w = rl.level.width();
    let n = j1 - j0;
    let (ax, ay) = (warp.x0 + warp.xy * i as f64, warp.y0 + warp.yy * i as f64);
    let (sx, sy) = (ax + warp.xx * j0 as f64, ay + warp.yx * j0 as f64);
    let RowScratch { samples, corners } = scratch;
    samples.resize(n, 0.0);
    let samples = &mut samples[..n];
    let walk = FixedPointWalk::new((sx, sy), (warp.xx, warp.yx));
    if !walk.sample_row_lanes(&live.view(), corners, samples) {
        return row_sums::<false>(rl, live, warp, i, (j0, j1), &[]);
    }
    let base = i * w;
    let [s_gx, s_gxx, s_gy, s_gyx, sse] = pulp::Arch::new().dispatch(LaneSums {
        s: samples,
        r: &rl.level.data()[base + j0..base + j1],
        gx: &rl.gx.data()[base + j0..base + j1],
        gy: &rl.gy.data()[base + j0..base + j1],
        cx: &rl.cx32[j0..j1],
    });
    let cy = rl.cy[i];
    let (s_gx, s_gxx, s_gy, s_gyx) = (
        f64::from(s_gx),
        f64::from(s_gxx),
        f64::from(s_gy),
        f64::from(s_gyx),
    );
    out.b = [s_gxx, cy * s_gx, s_gx, s_gyx, cy * s_gy, s_gy];
    out.sse = f64::from(sse);
    out.count = n;
    out
}

/// The sums of one pass over all rows.
#[derive(Clone, Copy, Default)]
pub(super) struct PassSums {
    pub(super) b: [f64; 6],
    pub(super) sse: f64,
    pub(super) count: usize,
}

impl PassSums {
    /// Add one row's sums (rows are added in row order).
    fn add(&mut self, row: &RowSums) {
        for (acc, v) in self.b.iter_mut().zip(row.b) {
            *acc += v;
        }
        self.sse += row.sse;
        self.count += row.count;
    }
}

/// One pass: residuals at the current warp, `ΣJᵀe` and `Σe²` per row. Rows
/// are summed in f32 (a row is at most a few hundred terms; in lanes,
/// [`LaneSums`], unless masked) and the rows in f64, in row order whatever
/// `par`, so both paths give identical results.
/// `scratch` is the sequential path's row buffers (kept by the caller so
/// that the iterations do not allocate; each Rayon worker has its own).
pub(super) fn gradient_pass(
    rl: &RefLevel<'_>,
    live: &Level,
    warp: &PlaneWarp,
    intervals: &[(usize, usize)],
    mask: Option<&[bool]>,
    par: Par,
    scratch: &mut RowScratch,
) -> PassSums {
    let row = |i: usize, scratch: &mut RowScratch| -> RowSums {
        match mask {
            None => row_sums_fast(rl, live, warp, i, intervals[i], scratch),
            Some(m) => row_sums::<true>(rl, live, warp, i, intervals[i], m),
        }
    };
    let h = rl.level.height();
    let mut sums = PassSums::default();
    match par {
        Par::Seq => {
            for i in 0..h {
                sums.add(&row(i, scratch));
            }
        }
        Par::Rayon(_) => {
            let rows: Vec<RowSums> = (0..h)
                .into_par_iter()
                .map_init(RowScratch::default, |buffer, i| row(i, buffer))
                .collect();
            for r in &rows {
                sums.add(r);
            }
        }
    }
    sums
}

/// Absolute residuals `|e|` of every pixel (0 where unused) and a mask of the
/// pixels kept by the MAD threshold.
pub(super) fn trim_mask(
    rl: &RefLevel<'_>,
    live: &Level,
    warp: &PlaneWarp,
    intervals: &[(usize, usize)],
    k: f64,
) -> Vec<bool> {
    let w = rl.level.width();
    let view = live.view();
    let mut residuals = Vec::new();
    let mut all = vec![f64::INFINITY; w * rl.level.height()];
    let mut lives: Vec<f32> = Vec::new();
    for (i, &(j0, j1)) in intervals.iter().enumerate() {
        let (ax, ay) = (warp.x0 + warp.xy * i as f64, warp.y0 + warp.yy * i as f64);
        // the row's live samples at `(ax + xx·j, ay + yx·j)` in one pass (in
        // lanes; the same values as point by point); inside by construction
        // of the intervals, where clamping is a no-op
        lives.resize(j1.saturating_sub(j0), 0.0);
        view.bilinear_clamped_line((ax, ay), (warp.xx, warp.yx), j0, 1, &mut lives);
        for (j, &live) in (j0..j1).zip(lives.iter()) {
            let k = i * w + j;
            let e = f64::from(live - rl.level.data()[k]);
            all[k] = e.abs();
            residuals.push(e.abs());
        }
    }
    let threshold = mad_threshold(&residuals, k);
    all.iter().map(|r| *r <= threshold).collect()
}

#[cfg(test)]
mod tests {
    use entropy_image::{Mapped, PixelMap, plane_from_vec};
    use proptest::prelude::*;

    use super::*;
    use crate::Affine;
    use crate::direct::pyramid::LevelCoords;
    use crate::direct::warp::row_interval;

    fn mapped(w: usize, h: usize, data: Vec<f32>) -> Mapped {
        Mapped {
            plane: plane_from_vec(w as u32, h as u32, data).unwrap(),
            map: PixelMap::identity(w as u32, h as u32),
        }
    }

    /// Five slices of `n` values in `[-1, 1)` from a seed, and `cx` in
    /// `[-128, 128)` (centred coordinates of a 256-pixel row).
    fn row_inputs(n: usize, seed: u32) -> [Vec<f32>; 5] {
        let value = |k: usize, salt: u32| {
            let v = (k as u32)
                .wrapping_mul(2_654_435_761)
                .wrapping_add(seed.wrapping_mul(97).wrapping_add(salt))
                .wrapping_mul(40_503);
            (v >> 8) as f32 / (1 << 23) as f32 - 1.0
        };
        [0, 1, 2, 3, 4].map(|salt| {
            (0..n)
                .map(|k| {
                    let v = value(k, salt);
                    if salt == 4 { 128.0 * v } else { v }
                })
                .collect()
        })
    }

    proptest! {
        #[test]
        fn lane_sums_equal_the_eight_partial_reference(n in 0_usize..300, seed in 0_u32..1000) {
            let [s, r, gx, gy, cx] = row_inputs(n, seed);
            let want = lane_sums_reference(&s, &r, &gx, &gy, &cx);
            let kernel = || LaneSums { s: &s, r: &r, gx: &gx, gy: &gy, cx: &cx };
            // the dispatched instruction set and the portable one-lane path
            let dispatched = pulp::Arch::new().dispatch(kernel());
            let portable = kernel().with_simd(pulp::Scalar::new());
            prop_assert_eq!(dispatched.map(f32::to_bits), want.map(f32::to_bits));
            prop_assert_eq!(portable.map(f32::to_bits), want.map(f32::to_bits));
        }

        #[test]
        fn lane_sums_are_within_the_f32_bound_of_the_f64_sum(n in 0_usize..600, seed in 0_u32..1000) {
            let [s, r, gx, gy, cx] = row_inputs(n, seed);
            let got = pulp::Arch::new().dispatch(LaneSums { s: &s, r: &r, gx: &gx, gy: &gy, cx: &cx });
            // the terms in f64 from the same f32 inputs (no rounding at all)
            let mut exact = [0.0_f64; 5];
            let mut magnitude = [0.0_f64; 5];
            for k in 0..n {
                let e = f64::from(s[k]) - f64::from(r[k]);
                let (ex, ey) = (f64::from(gx[k]) * e, f64::from(gy[k]) * e);
                let c = f64::from(cx[k]);
                for (q, t) in [ex, ex * c, ey, ey * c, e * e].into_iter().enumerate() {
                    exact[q] += t;
                    magnitude[q] += t.abs();
                }
            }
            let unit = f64::from(f32::EPSILON) / 2.0;
            let depth = (n / PARTIALS + 6) as f64;
            let gamma = depth * unit / (1.0 - depth * unit);
            for q in 0..5 {
                let bound = gamma * magnitude[q] + f64::from(f32::MIN_POSITIVE);
                let err = (f64::from(got[q]) - exact[q]).abs();
                prop_assert!(err <= bound, "sum {}: {} vs {} (err {:e} > {:e})", q, got[q], exact[q], err, bound);
            }
        }

        #[test]
        fn fast_row_sums_stay_close_to_the_serial_reference(
            (w, h) in (4_usize..40, 4_usize..24),
            seed in 0_u32..1000,
            a in proptest::array::uniform6(-0.2_f64..0.2),
            shift in (-3.0_f64..3.0, -3.0_f64..3.0),
        ) {
            // a deterministic texture per seed
            let texture = |k: usize, salt: u32| {
                let v = (k as u32).wrapping_mul(2_654_435_761).wrapping_add(seed.wrapping_mul(97) + salt);
                (v % 1000) as f32 / 1000.0
            };
            let reference = mapped(w, h, (0..w * h).map(|k| texture(k, 0)).collect());
            let live = mapped(w, h, (0..w * h).map(|k| texture(k, 7)).collect());
            let (rl0, ll0) = (Level::from_mapped(&reference, 0), Level::from_mapped(&live, 0));
            let centre = reference.map.source_centre();
            let gradients = rl0.central_gradients([0.5, 0.5]);
            let mut coords = LevelCoords::default();
            coords.fill(&rl0, centre);
            let rl = RefLevel::new(&rl0, &gradients, &coords, centre, 0);
            let affine = Affine {
                a: [a[0], a[1], a[2] + shift.0, a[3], a[4], a[5] + shift.1],
            };
            let warp = PlaneWarp::new(&affine, rl0.map(), ll0.map(), centre);
            let mut scratch = RowScratch::default();
            for i in 0..h {
                let interval = row_interval(&rl, &ll0, &warp, i);
                let want = row_sums::<false>(&rl, &ll0, &warp, i, interval, &[]);
                let got = row_sums_fast(&rl, &ll0, &warp, i, interval, &mut scratch);
                prop_assert_eq!(got.count, want.count);
                // samples within 2⁻²⁰ (values in [0, 1)), gradients ≤ 1,
                // coordinates ≤ 20: both sums within a few 1e-5 per pixel
                let scale = 1e-5 * (got.count as f64 + 1.0) * (1.0 + rl.cy[i].abs()) * 20.0;
                for (g, wv) in got.b.iter().chain([&got.sse]).zip(want.b.iter().chain([&want.sse])) {
                    prop_assert!((g - wv).abs() <= scale, "{} vs {}", g, wv);
                }
            }
        }
    }
}
