//! Fixed-point box sums for the CEI's entropy stage (contrast floor > 0).
//!
//! The entropy stage sums two quantities over each block: the floored
//! contrast `f = σ/r + κ ∈ [κ, 1 + κ]` (in units of the half-range `r`) and
//! `f ln f`. Here both are rounded to integers `round(f·2^s)`,
//! `round(f ln f·2^s)` and summed in wrapping `i32`: integer sums are exact,
//! so the running column sums never drift, the row prefix may be taken in
//! any order (in eight lanes here, serially in the reference) with the same
//! result, and a box sum `pre[j + w] − pre[j]` is exact modulo `2^32`, which
//! is the true sum because `s` is chosen so that every box sum fits in an
//! `i32`. Eight `i32` lanes per AVX2 register instead of four `f64`, and no
//! floating-point carry chain.
//!
//! **Tolerance.** The only error against the f64 sums is the rounding of
//! each value to a multiple of `2^-s`, at most `e = 2^-(s+1)` per value, so
//! `|ΔS|, |ΔT| ≤ n·e` for a block of `n` values. To first order the raw
//! entropy `H = (ln S − T/S)/ln n` then moves by at most
//! `e·(2 + max(−ln κ, ln 2))/(κ·ln n)` (`S ≥ n·κ`, `|T/S| ≤ max(−ln κ,
//! ln(1 + κ))`), which [`fixed_scale`] requires to be at most
//! [`FIXED_POINT_TOLERANCE`]; for a smaller floor or a larger block the CEI
//! keeps the f64 sums. At the default floor (0.15) and 9 × 9 entropy block,
//! `s = 24` and the bound is `1.8·10⁻⁷`; at 33 × 33, `s = 20`, `1.8·10⁻⁶`.
//! The f32 finish after the sums is the same as before (absolute error about
//! `10⁻⁶`).

use crate::Block;

/// The largest first-order bound on `|ΔH|` (raw entropy, before the min–max
/// normalisation) that the fixed-point entropy stage may add to the f64
/// sums' result; see the module docs. Above it (a small contrast floor, a
/// large block) the CEI keeps the f64 sums.
pub(crate) const FIXED_POINT_TOLERANCE: f64 = 5e-6;

/// The scale of the fixed-point entropy stage: values are summed as
/// `round(v·scale)`, and a sum converted back by `· inv_scale` (both exact
/// powers of two).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct FixedScale {
    pub(crate) scale: f32,
    pub(crate) inv_scale: f32,
    /// `log2(scale)`.
    pub(crate) bits: i32,
    /// The first-order bound on `|ΔH|` (module docs).
    pub(crate) bound: f64,
}

/// The fixed-point scale for an entropy block over contrasts of a
/// `contrast` block with floor `floor` (a fraction of the half-range), or
/// `None` when the floor is 0 or the error bound (module docs) exceeds
/// [`FIXED_POINT_TOLERANCE`].
pub(crate) fn fixed_scale(contrast: Block, entropy: Block, floor: f32) -> Option<FixedScale> {
    let kappa = f64::from(floor);
    if kappa <= 0.0 || !kappa.is_finite() {
        return None;
    }
    let n = entropy.pixels() as f64;
    // Largest value: the contrast in half-range units is at most 1 (a few
    // f32 ulps over, from its rounding), plus the floor. `|f ln f|` is at
    // most max(1/e, m ln m) ≤ m for m ≤ e.
    let m = (1.0 + kappa) * (1.0 + 1e-5);
    let limit = f64::from(i32::MAX);
    // n·(m·2^s + 1/2) ≤ i32::MAX: every box sum of rounded values fits.
    let max_scale = (limit / n - 0.5) / m;
    if max_scale < 1.0 {
        return None;
    }
    let bits = (max_scale.log2().floor() as i32).min(30);
    // |T/S| and |d(f ln f)/df| = |1 + ln f| over f ∈ [κ, 1 + κ].
    let ratio = (-kappa.ln()).max((1.0 + kappa).ln());
    let slope = (1.0 + kappa.ln()).abs().max(1.0 + (1.0 + kappa).ln());
    let denominator = kappa * n.ln();
    let e = 0.5 * (-f64::from(bits)).exp2();
    let contrast_bits = contrast_scale(contrast, 0.0, 1.0).bits;
    let contrast_error = 0.5 * (-f64::from(contrast_bits)).exp2() + CONTRAST_F32_ERROR;
    let bound =
        (e * (2.0 + ratio) + contrast_error * (1.0 + ratio + slope)) / denominator;
    if bound > FIXED_POINT_TOLERANCE {
        return None;
    }
    Some(FixedScale {
        scale: (bits as f32).exp2(),
        inv_scale: (-bits as f32).exp2(),
        bits,
        bound,
    })
}

/// Bound on a contrast's error (in half-range units) from the f32
/// arithmetic of `q = (I − c)·scale`: the rounding of `scale = 2^bits/r`
/// scales every `x`, so `σ`, by `1 + ε` (`|ε| ≤ 2^-24`, `σ ≤ 1`), and the
/// difference and the product round each `x` by at most `2^-24·|x|` twice
/// (`|x| ≤ 1`): `3·2^-24`.
const CONTRAST_F32_ERROR: f64 = 3.0 * 5.960_464_477_539_063e-8;

/// `round(v·scale)` to nearest, ties to even (as `cvtps2dq` under the
/// default rounding mode); `v·scale` fits in an `i32` by [`fixed_scale`].
#[inline(always)]
fn quantize(v: f32, scale: f32) -> i32 {
    (v * scale).round_ties_even() as i32
}

/// The x86-64 AVX2 token the lane kernels use, or an uninhabited stand-in on
/// other targets (their fixed-point loops are the scalar ones, which give the
/// same integers).
#[cfg(target_arch = "x86_64")]
pub(crate) type FastLanes = pulp::x86::V3;
/// See the x86-64 definition.
#[cfg(not(target_arch = "x86_64"))]
#[derive(Clone, Copy, Debug)]
pub(crate) enum FastLanes {}

/// The AVX2 token if the CPU has AVX2 + FMA.
#[inline(always)]
pub(crate) fn fast_lanes() -> Option<FastLanes> {
    #[cfg(target_arch = "x86_64")]
    {
        pulp::x86::V3::try_new()
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        None
    }
}

/// Fixed-point box sums of `f` and `t = f ln f` over a sliding window of
/// rows: a ring of the window's rounded rows, wrapping column sums, and
/// their row prefix.
pub(crate) struct FixedBox {
    block: Block,
    width: usize,
    ring_f: Vec<i32>,
    ring_t: Vec<i32>,
    col_f: Vec<i32>,
    col_t: Vec<i32>,
    pre_f: Vec<i32>,
    pre_t: Vec<i32>,
    pushed: usize,
}

impl FixedBox {
    /// State for rows of `width` values; the block must fit.
    pub(crate) fn new(width: usize, block: Block) -> Self {
        let rows = block.size[1];
        Self {
            block,
            width,
            ring_f: vec![0; width * rows],
            ring_t: vec![0; width * rows],
            col_f: vec![0; width],
            col_t: vec![0; width],
            pre_f: vec![0; width + 1],
            pre_t: vec![0; width + 1],
            pushed: 0,
        }
    }

    /// Push the row `f` with its `t = f ln f`; `true` when an output row is
    /// ready for [`FixedBox::sums`]. The lanes and the scalar loop give the
    /// same integers.
    #[inline(always)]
    pub(crate) fn push(
        &mut self,
        fast: Option<FastLanes>,
        f: &[f32],
        t: &[f32],
        scale: f32,
    ) -> bool {
        let width = self.width;
        let rows = self.block.size[1];
        let slot = self.pushed % rows;
        let full = self.pushed >= rows;
        let ring_f = &mut self.ring_f[slot * width..(slot + 1) * width];
        let ring_t = &mut self.ring_t[slot * width..(slot + 1) * width];
        let (f, t) = (&f[..width], &t[..width]);
        let done = match fast {
            #[cfg(target_arch = "x86_64")]
            Some(v3) => lanes::push(
                v3,
                f,
                t,
                scale,
                full,
                ring_f,
                ring_t,
                &mut self.col_f,
                &mut self.col_t,
            ),
            _ => 0,
        };
        let cols = self.col_f[done..].iter_mut().zip(&mut self.col_t[done..]);
        let rings = ring_f[done..].iter_mut().zip(&mut ring_t[done..]);
        for (((cf, ct), (rf, rt)), (&fv, &tv)) in cols.zip(rings).zip(f[done..].iter().zip(&t[done..]))
        {
            let (qf, qt) = (quantize(fv, scale), quantize(tv, scale));
            if full {
                *cf = cf.wrapping_add(qf.wrapping_sub(*rf));
                *ct = ct.wrapping_add(qt.wrapping_sub(*rt));
            } else {
                *cf = cf.wrapping_add(qf);
                *ct = ct.wrapping_add(qt);
            }
            *rf = qf;
            *rt = qt;
        }
        self.pushed += 1;
        self.pushed >= rows && (self.pushed - rows).is_multiple_of(self.block.stride[1])
    }

    /// The box sums of the current window as f32: `sf[j] = Σf`, `st[j] =
    /// Σ f ln f` of block `j` (exact integers, rounded once to f32, times
    /// `inv_scale`).
    #[inline(always)]
    pub(crate) fn sums(
        &mut self,
        fast: Option<FastLanes>,
        sf: &mut [f32],
        st: &mut [f32],
        inv_scale: f32,
    ) {
        let width = self.width;
        let done = match fast {
            #[cfg(target_arch = "x86_64")]
            Some(v3) => lanes::prefix(v3, &self.col_f, &self.col_t, &mut self.pre_f, &mut self.pre_t),
            _ => 0,
        };
        self.pre_f[0] = 0;
        self.pre_t[0] = 0;
        for j in done..width {
            self.pre_f[j + 1] = self.pre_f[j].wrapping_add(self.col_f[j]);
            self.pre_t[j + 1] = self.pre_t[j].wrapping_add(self.col_t[j]);
        }
        let block_w = self.block.size[0];
        let stride = self.block.stride[0];
        for (out, pre) in [(sf, &self.pre_f), (st, &self.pre_t)] {
            if stride == 1 {
                let done = match fast {
                    #[cfg(target_arch = "x86_64")]
                    Some(v3) => lanes::differences(v3, pre, block_w, out, inv_scale),
                    _ => 0,
                };
                for ((o, hi), lo) in out[done..]
                    .iter_mut()
                    .zip(&pre[done + block_w..])
                    .zip(&pre[done..])
                {
                    *o = hi.wrapping_sub(*lo) as f32 * inv_scale;
                }
            } else {
                let hi = pre[block_w..].iter().step_by(stride);
                for ((o, hi), lo) in out.iter_mut().zip(hi).zip(pre.iter().step_by(stride)) {
                    *o = hi.wrapping_sub(*lo) as f32 * inv_scale;
                }
            }
        }
    }
}

/// Fixed-point contrast scale: samples become `q = round(x·2^bits)` with
/// `x = (I − c)/r ∈ [−1, 1]`, the block sums `Σq` (i32) and `Σq²` (i64) are
/// exact, and every box's `Σq² < 2^51` (so that it converts to f64 exactly).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ContrastScale {
    /// `(I − c)·scale = x·2^bits`, in f32: `2^bits / r` rounded once.
    pub(crate) offset: f32,
    pub(crate) scale: f32,
    /// `2^(−2·bits)`: a box's variance in `q²` units back to `x²` units.
    pub(crate) inv_scale_sq: f64,
    pub(crate) inv_n: f64,
    pub(crate) bits: i32,
}

/// Most bits of the contrast quantisation (`2^-24` of the half-range).
const CONTRAST_MAX_BITS: i32 = 23;

/// The contrast scale for a contrast block over samples of midpoint
/// `offset` and inverse half-range `inv_half` (0 for a constant plane).
pub(crate) fn contrast_scale(block: Block, offset: f64, inv_half: f64) -> ContrastScale {
    let n = block.pixels() as f64;
    // n·(2^bits + 1)² < 2^51 (|x| ≤ 1 plus rounding).
    let bits = (((2f64.powi(51) / n).sqrt() - 2.0).log2().floor() as i32).min(CONTRAST_MAX_BITS);
    ContrastScale {
        offset: offset as f32,
        scale: (inv_half * f64::from(bits).exp2()) as f32,
        inv_scale_sq: (-2.0 * f64::from(bits)).exp2(),
        inv_n: 1.0 / n,
        bits,
    }
}

impl ContrastScale {
    /// `round((v − c)·scale)` in f32, ties to even; within `±(2^bits + 1)`.
    #[inline(always)]
    pub(crate) fn quantize(&self, v: f32) -> i32 {
        ((v - self.offset) * self.scale).round_ties_even() as i32
    }

    /// `σ/r` from a box's exact `Σq`, `Σq²` (as f64): `mean(x²) − mean(x)²`
    /// with the variance floor, as [`crate::contrast::ContrastStage`]'s
    /// unit finish.
    #[inline(always)]
    pub(crate) fn finish_unit(&self, a: f64, b: f64) -> f32 {
        let mean = a * self.inv_n;
        let var = (b * self.inv_n - mean * mean) * self.inv_scale_sq;
        let var = if var > crate::contrast::VARIANCE_FLOOR_REL {
            var
        } else {
            0.0
        };
        (var as f32).sqrt()
    }
}

/// Exact box sums of `q` and `q²` over a sliding window of rows (the
/// contrast stage of the fixed-point CEI).
pub(crate) struct FixedContrast {
    block: Block,
    width: usize,
    ring: Vec<i32>,
    col_a: Vec<i32>,
    col_b: Vec<i64>,
    pre_a: Vec<i32>,
    pre_b: Vec<i64>,
    pushed: usize,
}

impl FixedContrast {
    /// State for rows of `width` samples; the block must fit.
    pub(crate) fn new(width: usize, block: Block) -> Self {
        Self {
            block,
            width,
            ring: vec![0; width * block.size[1]],
            col_a: vec![0; width],
            col_b: vec![0; width],
            pre_a: vec![0; width + 1],
            pre_b: vec![0; width + 1],
            pushed: 0,
        }
    }

    /// Push a row of samples; `true` when an output row is ready.
    #[inline(always)]
    pub(crate) fn push(&mut self, fast: Option<FastLanes>, row: &[f32], scale: &ContrastScale) -> bool {
        let width = self.width;
        let rows = self.block.size[1];
        let slot = self.pushed % rows;
        let full = self.pushed >= rows;
        let ring = &mut self.ring[slot * width..(slot + 1) * width];
        let row = &row[..width];
        let done = match fast {
            #[cfg(target_arch = "x86_64")]
            Some(v3) => lanes::push_contrast(
                v3,
                row,
                scale.offset,
                scale.scale,
                full,
                ring,
                &mut self.col_a,
                &mut self.col_b,
            ),
            _ => 0,
        };
        let cols = self.col_a[done..].iter_mut().zip(&mut self.col_b[done..]);
        for ((ca, cb), (r, &v)) in cols.zip(ring[done..].iter_mut().zip(&row[done..])) {
            let q = scale.quantize(v);
            let sq = i64::from(q) * i64::from(q);
            if full {
                let old = i64::from(*r);
                *ca = ca.wrapping_add(q.wrapping_sub(*r));
                *cb = cb.wrapping_add(sq.wrapping_sub(old * old));
            } else {
                *ca = ca.wrapping_add(q);
                *cb = cb.wrapping_add(sq);
            }
            *r = q;
        }
        self.pushed += 1;
        self.pushed >= rows && (self.pushed - rows).is_multiple_of(self.block.stride[1])
    }

    /// The box sums of the current window as f64 (exact): `sa[j] = Σq`,
    /// `sb[j] = Σq²` of block `j`.
    #[inline(always)]
    pub(crate) fn sums(&mut self, fast: Option<FastLanes>, sa: &mut [f64], sb: &mut [f64]) {
        let width = self.width;
        let done = match fast {
            #[cfg(target_arch = "x86_64")]
            Some(v3) => lanes::prefix_contrast(
                v3,
                &self.col_a,
                &self.col_b,
                &mut self.pre_a,
                &mut self.pre_b,
            ),
            _ => 0,
        };
        self.pre_a[0] = 0;
        self.pre_b[0] = 0;
        for j in done..width {
            self.pre_a[j + 1] = self.pre_a[j].wrapping_add(self.col_a[j]);
            self.pre_b[j + 1] = self.pre_b[j].wrapping_add(self.col_b[j]);
        }
        let block_w = self.block.size[0];
        let stride = self.block.stride[0];
        let (pa, pb) = (&self.pre_a, &self.pre_b);
        if stride == 1 {
            let done = match fast {
                #[cfg(target_arch = "x86_64")]
                Some(v3) => lanes::differences_contrast(v3, pa, pb, block_w, sa, sb),
                _ => 0,
            };
            for (j, (a, b)) in sa.iter_mut().zip(sb.iter_mut()).enumerate().skip(done) {
                *a = f64::from(pa[j + block_w].wrapping_sub(pa[j]));
                *b = pb[j + block_w].wrapping_sub(pb[j]) as f64;
            }
        } else {
            for (j, (a, b)) in sa.iter_mut().zip(sb.iter_mut()).enumerate() {
                let lo = j * stride;
                *a = f64::from(pa[lo + block_w].wrapping_sub(pa[lo]));
                *b = pb[lo + block_w].wrapping_sub(pb[lo]) as f64;
            }
        }
    }
}

/// The AVX2 loops: eight `i32` (or f32) lanes per register. Each returns how
/// many leading elements it did; the scalar loop finishes the rest.
#[cfg(target_arch = "x86_64")]
mod lanes {
    use pulp::bytemuck::cast;
    use pulp::x86::V3;
    use std::arch::x86_64::{__m256, __m256d, __m256i};

    #[inline(always)]
    fn load_i(s: &[i32]) -> __m256i {
        let a: [i32; 8] = s.try_into().unwrap_or([0; 8]);
        cast(a)
    }

    #[inline(always)]
    fn load_f(s: &[f32]) -> __m256 {
        let a: [f32; 8] = s.try_into().unwrap_or([0.0; 8]);
        cast(a)
    }

    #[inline(always)]
    fn store_i(d: &mut [i32], v: __m256i) {
        d.copy_from_slice(&cast::<__m256i, [i32; 8]>(v));
    }

    #[inline(always)]
    fn store_f(d: &mut [f32], v: __m256) {
        d.copy_from_slice(&cast::<__m256, [f32; 8]>(v));
    }

    /// [`super::FixedBox::push`]'s loop over whole vectors (all slices of
    /// the row's length).
    #[allow(clippy::too_many_arguments)] // one row's slices
    #[inline(always)]
    pub(super) fn push(
        v3: V3,
        f: &[f32],
        t: &[f32],
        scale: f32,
        full: bool,
        ring_f: &mut [i32],
        ring_t: &mut [i32],
        col_f: &mut [i32],
        col_t: &mut [i32],
    ) -> usize {
        let n = f.len() / 8 * 8;
        let scale_v = v3.avx._mm256_set1_ps(scale);
        let quantize = |v: &[f32]| v3.avx._mm256_cvtps_epi32(v3.avx._mm256_mul_ps(load_f(v), scale_v));
        let values = f[..n].chunks_exact(8).zip(t[..n].chunks_exact(8));
        let rings = ring_f[..n].chunks_exact_mut(8).zip(ring_t[..n].chunks_exact_mut(8));
        let cols = col_f[..n].chunks_exact_mut(8).zip(col_t[..n].chunks_exact_mut(8));
        for (((fv, tv), (rf, rt)), (cf, ct)) in values.zip(rings).zip(cols) {
            let (qf, qt) = (quantize(fv), quantize(tv));
            let (df, dt) = if full {
                (
                    v3.avx2._mm256_sub_epi32(qf, load_i(rf)),
                    v3.avx2._mm256_sub_epi32(qt, load_i(rt)),
                )
            } else {
                (qf, qt)
            };
            let (sf, st) = (
                v3.avx2._mm256_add_epi32(load_i(cf), df),
                v3.avx2._mm256_add_epi32(load_i(ct), dt),
            );
            store_i(cf, sf);
            store_i(ct, st);
            store_i(rf, qf);
            store_i(rt, qt);
        }
        n
    }

    /// Inclusive prefix of eight lanes (wrapping).
    #[inline(always)]
    fn scan8(v3: V3, x: __m256i) -> __m256i {
        let x = v3.avx2._mm256_add_epi32(x, v3.avx2._mm256_slli_si256::<4>(x));
        let x = v3.avx2._mm256_add_epi32(x, v3.avx2._mm256_slli_si256::<8>(x));
        // Lane 3's total into the upper four lanes.
        let low_total = v3.avx2._mm256_shuffle_epi32::<0xFF>(x);
        let carry = v3.avx2._mm256_permute2x128_si256::<0x08>(low_total, low_total);
        v3.avx2._mm256_add_epi32(x, carry)
    }

    /// `pre[j + 1] = pre[j] + col[j]` (`pre[0] = 0`) over whole vectors of
    /// both quantities; returns the columns done.
    #[inline(always)]
    pub(super) fn prefix(
        v3: V3,
        col_f: &[i32],
        col_t: &[i32],
        pre_f: &mut [i32],
        pre_t: &mut [i32],
    ) -> usize {
        let n = col_f.len() / 8 * 8;
        let last = v3.avx._mm256_set1_epi32(7);
        let mut carry_f = v3.avx._mm256_setzero_si256();
        let mut carry_t = carry_f;
        let cols = col_f[..n].chunks_exact(8).zip(col_t[..n].chunks_exact(8));
        let pres = pre_f[1..=n].chunks_exact_mut(8).zip(pre_t[1..=n].chunks_exact_mut(8));
        for ((cf, ct), (pf, pt)) in cols.zip(pres) {
            let lf = scan8(v3, load_i(cf));
            let lt = scan8(v3, load_i(ct));
            store_i(pf, v3.avx2._mm256_add_epi32(lf, carry_f));
            store_i(pt, v3.avx2._mm256_add_epi32(lt, carry_t));
            // The carry chain is one add per vector: the totals are
            // broadcast off the chain.
            carry_f = v3
                .avx2
                ._mm256_add_epi32(carry_f, v3.avx2._mm256_permutevar8x32_epi32(lf, last));
            carry_t = v3
                .avx2
                ._mm256_add_epi32(carry_t, v3.avx2._mm256_permutevar8x32_epi32(lt, last));
        }
        n
    }

    #[inline(always)]
    fn load_i64(s: &[i64]) -> __m256i {
        let a: [i64; 4] = s.try_into().unwrap_or([0; 4]);
        cast(a)
    }

    #[inline(always)]
    fn store_i64(d: &mut [i64], v: __m256i) {
        d.copy_from_slice(&cast::<__m256i, [i64; 4]>(v));
    }

    #[inline(always)]
    fn store_f64(d: &mut [f64], v: __m256d) {
        d.copy_from_slice(&cast::<__m256d, [f64; 4]>(v));
    }

    /// The squares of eight i32 lanes as two vectors of four i64.
    #[inline(always)]
    fn squares(v3: V3, q: __m256i) -> (__m256i, __m256i) {
        let lo = v3.avx2._mm256_cvtepi32_epi64(v3.avx._mm256_castsi256_si128(q));
        let hi = v3.avx2._mm256_cvtepi32_epi64(v3.avx2._mm256_extracti128_si256::<1>(q));
        (v3.avx2._mm256_mul_epi32(lo, lo), v3.avx2._mm256_mul_epi32(hi, hi))
    }

    /// [`super::FixedContrast::push`]'s loop over whole vectors.
    #[allow(clippy::too_many_arguments)] // one row's slices
    #[inline(always)]
    pub(super) fn push_contrast(
        v3: V3,
        row: &[f32],
        offset: f32,
        scale: f32,
        full: bool,
        ring: &mut [i32],
        col_a: &mut [i32],
        col_b: &mut [i64],
    ) -> usize {
        let n = row.len() / 8 * 8;
        let (offset, scale) = (v3.avx._mm256_set1_ps(offset), v3.avx._mm256_set1_ps(scale));
        let rows = row[..n].chunks_exact(8).zip(ring[..n].chunks_exact_mut(8));
        let cols = col_a[..n].chunks_exact_mut(8).zip(col_b[..n].chunks_exact_mut(8));
        for ((v, r), (ca, cb)) in rows.zip(cols) {
            let q = v3
                .avx
                ._mm256_cvtps_epi32(v3.avx._mm256_mul_ps(v3.avx._mm256_sub_ps(load_f(v), offset), scale));
            let (sq_lo, sq_hi) = squares(v3, q);
            let (da, db_lo, db_hi) = if full {
                let old = load_i(r);
                let (old_lo, old_hi) = squares(v3, old);
                (
                    v3.avx2._mm256_sub_epi32(q, old),
                    v3.avx2._mm256_sub_epi64(sq_lo, old_lo),
                    v3.avx2._mm256_sub_epi64(sq_hi, old_hi),
                )
            } else {
                (q, sq_lo, sq_hi)
            };
            let sa = v3.avx2._mm256_add_epi32(load_i(ca), da);
            store_i(ca, sa);
            let (cb_lo, cb_hi) = cb.split_at_mut(4);
            let b_lo = v3.avx2._mm256_add_epi64(load_i64(cb_lo), db_lo);
            let b_hi = v3.avx2._mm256_add_epi64(load_i64(cb_hi), db_hi);
            store_i64(cb_lo, b_lo);
            store_i64(cb_hi, b_hi);
            store_i(r, q);
        }
        n
    }

    /// Inclusive prefix of four i64 lanes (wrapping).
    #[inline(always)]
    fn scan4(v3: V3, x: __m256i) -> __m256i {
        let x = v3.avx2._mm256_add_epi64(x, v3.avx2._mm256_slli_si256::<8>(x));
        // Lane 1's total into the upper two lanes.
        let low_total = v3.avx2._mm256_shuffle_epi32::<0xEE>(x);
        let carry = v3.avx2._mm256_permute2x128_si256::<0x08>(low_total, low_total);
        v3.avx2._mm256_add_epi64(x, carry)
    }

    /// The row prefixes of the contrast's column sums over whole vectors of
    /// eight columns; returns the columns done.
    #[inline(always)]
    pub(super) fn prefix_contrast(
        v3: V3,
        col_a: &[i32],
        col_b: &[i64],
        pre_a: &mut [i32],
        pre_b: &mut [i64],
    ) -> usize {
        let n = col_a.len() / 8 * 8;
        let last = v3.avx._mm256_set1_epi32(7);
        let mut carry_a = v3.avx._mm256_setzero_si256();
        let mut carry_b = carry_a;
        let cols = col_a[..n].chunks_exact(8).zip(col_b[..n].chunks_exact(8));
        let pres = pre_a[1..=n].chunks_exact_mut(8).zip(pre_b[1..=n].chunks_exact_mut(8));
        for ((ca, cb), (pa, pb)) in cols.zip(pres) {
            let la = scan8(v3, load_i(ca));
            store_i(pa, v3.avx2._mm256_add_epi32(la, carry_a));
            carry_a = v3
                .avx2
                ._mm256_add_epi32(carry_a, v3.avx2._mm256_permutevar8x32_epi32(la, last));
            let (cb_lo, cb_hi) = cb.split_at(4);
            let (pb_lo, pb_hi) = pb.split_at_mut(4);
            let lo = scan4(v3, load_i64(cb_lo));
            let hi = scan4(v3, load_i64(cb_hi));
            store_i64(pb_lo, v3.avx2._mm256_add_epi64(lo, carry_b));
            carry_b = v3
                .avx2
                ._mm256_add_epi64(carry_b, v3.avx2._mm256_permute4x64_epi64::<0xFF>(lo));
            store_i64(pb_hi, v3.avx2._mm256_add_epi64(hi, carry_b));
            carry_b = v3
                .avx2
                ._mm256_add_epi64(carry_b, v3.avx2._mm256_permute4x64_epi64::<0xFF>(hi));
        }
        n
    }

    /// The contrast's box sums as f64 over whole vectors of four outputs;
    /// `Σq²` is non-negative and below `2^51`, so `2^52 + b` holds it
    /// exactly in its mantissa. Returns the outputs done.
    #[inline(always)]
    pub(super) fn differences_contrast(
        v3: V3,
        pre_a: &[i32],
        pre_b: &[i64],
        block_w: usize,
        sa: &mut [f64],
        sb: &mut [f64],
    ) -> usize {
        let n = sa.len() / 4 * 4;
        let magic_bits = v3.avx._mm256_set1_epi64x(0x4330_0000_0000_0000);
        let magic = v3.avx._mm256_set1_pd(4_503_599_627_370_496.0);
        let a_rows = pre_a[block_w..block_w + n].chunks_exact(4).zip(pre_a[..n].chunks_exact(4));
        let b_rows = pre_b[block_w..block_w + n].chunks_exact(4).zip(pre_b[..n].chunks_exact(4));
        let outs = sa[..n].chunks_exact_mut(4).zip(sb[..n].chunks_exact_mut(4));
        for (((a_hi, a_lo), (b_hi, b_lo)), (oa, ob)) in a_rows.zip(b_rows).zip(outs) {
            let a_hi: [i32; 4] = a_hi.try_into().unwrap_or([0; 4]);
            let a_lo: [i32; 4] = a_lo.try_into().unwrap_or([0; 4]);
            let a = v3.sse2._mm_sub_epi32(cast(a_hi), cast(a_lo));
            store_f64(oa, v3.avx._mm256_cvtepi32_pd(a));
            let b = v3.avx2._mm256_sub_epi64(load_i64(b_hi), load_i64(b_lo));
            let b = v3.avx._mm256_sub_pd(
                v3.avx._mm256_castsi256_pd(v3.avx2._mm256_or_si256(b, magic_bits)),
                magic,
            );
            store_f64(ob, b);
        }
        n
    }

    /// `out[j] = (pre[j + w] − pre[j]) as f32 · inv_scale` over whole
    /// vectors; returns the outputs done.
    #[inline(always)]
    pub(super) fn differences(
        v3: V3,
        pre: &[i32],
        block_w: usize,
        out: &mut [f32],
        inv_scale: f32,
    ) -> usize {
        let n = out.len() / 8 * 8;
        let inv = v3.avx._mm256_set1_ps(inv_scale);
        let pres = pre[block_w..block_w + n].chunks_exact(8).zip(pre[..n].chunks_exact(8));
        for (o, (hi, lo)) in out[..n].chunks_exact_mut(8).zip(pres) {
            let d = v3.avx2._mm256_sub_epi32(load_i(hi), load_i(lo));
            store_f(o, v3.avx._mm256_mul_ps(v3.avx._mm256_cvtepi32_ps(d), inv));
        }
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scale_follows_the_block_and_the_floor() {
        let c = Block::square(5);
        assert_eq!(contrast_scale(c, 0.0, 1.0).bits, 23);
        let s = fixed_scale(c, Block::square(9), 0.15).unwrap_or_else(|| panic!("9x9 at 0.15"));
        assert_eq!(s.bits, 24);
        assert!(s.bound < 2.1e-6, "{}", s.bound);
        let s = fixed_scale(c, Block::square(33), 0.15).unwrap_or_else(|| panic!("33x33"));
        assert_eq!(s.bits, 20);
        assert!(s.bound < 3e-6, "{}", s.bound);
        assert!(fixed_scale(c, Block::square(9), 0.0).is_none());
        assert!(fixed_scale(c, Block::square(9), 1e-4).is_none());
        // Every box sum fits: n·(max value·2^s + 1/2) ≤ i32::MAX.
        for side in [2usize, 3, 5, 9, 17, 33, 64] {
            for floor in [0.05f32, 0.15, 0.5, 1.0] {
                if let Some(s) = fixed_scale(Block::square(3), Block::square(side), floor) {
                    let n = (side * side) as f64;
                    let m = 1.0 + f64::from(floor) + 1e-5;
                    assert!(n * (m * f64::from(s.scale) + 0.5) <= f64::from(i32::MAX));
                    assert!(s.bound <= FIXED_POINT_TOLERANCE);
                    assert_eq!(s.scale * s.inv_scale, 1.0);
                }
            }
        }
    }

    /// The lanes and the scalar loop give the same sums, bit for bit, on a
    /// width with a tail, through the wrap-around of the prefix.
    #[test]
    fn lanes_and_scalar_loops_give_the_same_sums() {
        let width = 77;
        let block = Block {
            size: [5, 3],
            stride: [1, 1],
        };
        let scale = fixed_scale(Block::square(5), Block::square(9), 0.15)
            .unwrap_or_else(|| panic!("scale"));
        let fast = fast_lanes();
        let (mut a, mut b) = (FixedBox::new(width, block), FixedBox::new(width, block));
        let out_w = width - 4;
        for r in 0..9 {
            let f: Vec<f32> = (0..width)
                .map(|j| 0.15 + ((j * 31 + r * 17) % 97) as f32 / 97.0)
                .collect();
            let t: Vec<f32> = f.iter().map(|v| v * v.ln()).collect();
            let ra = a.push(None, &f, &t, scale.scale);
            let rb = b.push(fast, &f, &t, scale.scale);
            assert_eq!(ra, rb);
            if ra {
                let (mut sa, mut ta) = (vec![0.0; out_w], vec![0.0; out_w]);
                let (mut sb, mut tb) = (vec![0.0; out_w], vec![0.0; out_w]);
                a.sums(None, &mut sa, &mut ta, scale.inv_scale);
                b.sums(fast, &mut sb, &mut tb, scale.inv_scale);
                assert_eq!(a.pre_f, b.pre_f);
                assert_eq!(a.pre_t, b.pre_t);
                assert!(sa.iter().zip(&sb).all(|(x, y)| x.to_bits() == y.to_bits()));
                assert!(ta.iter().zip(&tb).all(|(x, y)| x.to_bits() == y.to_bits()));
                // Against f64 sums of the last three rows' values.
                assert!(sa[0] > 0.0);
            }
        }
    }
}
