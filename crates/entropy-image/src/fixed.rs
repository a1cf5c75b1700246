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
//! `10⁻⁶`), with the table logarithm of `crate::tablelog` (for `f ln f`
//! too), whose error is within that of the Cephes `logf` it replaces here.
//! Box sums of blocks up to [`DIRECT_MAX_WIDTH`] wide are taken directly,
//! without the prefix: the same integers, so the same bits.

use crate::Block;
use crate::sliding::zeroed;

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

/// Entropy blocks up to this width (stride 1) take their horizontal box
/// sums directly, `c[j] + … + c[j + w − 1]` in eight lanes, instead of as
/// differences of the row prefix: the same exact integers (so the same
/// bits), without the prefix's in-register scan and carry chain; wider
/// blocks keep the prefix, so the cost per pixel stays bounded whatever the
/// block.
pub(crate) const DIRECT_MAX_WIDTH: usize = 16;

/// The fixed-point scale for an entropy block with contrast floor `floor`
/// (a fraction of the half-range), or `None` when the floor is 0 or the
/// error bound exceeds [`FIXED_POINT_TOLERANCE`].
pub(crate) fn fixed_scale(entropy: Block, floor: f32) -> Option<FixedScale> {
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
    let e = 0.5 * (-f64::from(bits)).exp2();
    let bound = e * (2.0 + (-kappa.ln()).max(std::f64::consts::LN_2)) / (kappa * n.ln());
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

    /// The state of [`FixedBox::new`]`(width, block)`, taken out of `slot`
    /// with its buffers (new when empty): every buffer zeroed at its length,
    /// no row pushed, so the sums are the same as from a new state.
    pub(crate) fn reuse(slot: &mut Option<Self>, width: usize, block: Block) -> Self {
        let Some(mut state) = slot.take() else {
            return Self::new(width, block);
        };
        let rows = block.size[1];
        state.block = block;
        state.width = width;
        zeroed(&mut state.ring_f, width * rows);
        zeroed(&mut state.ring_t, width * rows);
        zeroed(&mut state.col_f, width);
        zeroed(&mut state.col_t, width);
        zeroed(&mut state.pre_f, width + 1);
        zeroed(&mut state.pre_t, width + 1);
        state.pushed = 0;
        state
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
        for (((cf, ct), (rf, rt)), (&fv, &tv)) in
            cols.zip(rings).zip(f[done..].iter().zip(&t[done..]))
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
        let block_w = self.block.size[0];
        let stride = self.block.stride[0];
        if stride == 1 && block_w <= DIRECT_MAX_WIDTH {
            // Exact integers: the direct sums are the prefix differences.
            for (out, col) in [(sf, &self.col_f), (st, &self.col_t)] {
                let done = match fast {
                    #[cfg(target_arch = "x86_64")]
                    Some(v3) => lanes::direct(v3, col, block_w, out, inv_scale),
                    _ => 0,
                };
                for (j, o) in out.iter_mut().enumerate().skip(done) {
                    let sum = col[j..j + block_w]
                        .iter()
                        .fold(0i32, |acc, &c| acc.wrapping_add(c));
                    *o = sum as f32 * inv_scale;
                }
            }
            return;
        }
        let width = self.width;
        let done = match fast {
            #[cfg(target_arch = "x86_64")]
            Some(v3) => lanes::prefix(
                v3,
                &self.col_f,
                &self.col_t,
                &mut self.pre_f,
                &mut self.pre_t,
            ),
            _ => 0,
        };
        self.pre_f[0] = 0;
        self.pre_t[0] = 0;
        for j in done..width {
            self.pre_f[j + 1] = self.pre_f[j].wrapping_add(self.col_f[j]);
            self.pre_t[j + 1] = self.pre_t[j].wrapping_add(self.col_t[j]);
        }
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

/// The AVX2 loops: eight `i32` (or f32) lanes per register. Each returns how
/// many leading elements it did; the scalar loop finishes the rest.
#[cfg(target_arch = "x86_64")]
mod lanes {
    use pulp::bytemuck::cast;
    use pulp::x86::V3;
    use std::arch::x86_64::{__m256, __m256i};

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
        let quantize = |v: &[f32]| {
            v3.avx
                ._mm256_cvtps_epi32(v3.avx._mm256_mul_ps(load_f(v), scale_v))
        };
        let values = f[..n].chunks_exact(8).zip(t[..n].chunks_exact(8));
        let rings = ring_f[..n]
            .chunks_exact_mut(8)
            .zip(ring_t[..n].chunks_exact_mut(8));
        let cols = col_f[..n]
            .chunks_exact_mut(8)
            .zip(col_t[..n].chunks_exact_mut(8));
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
        let x = v3
            .avx2
            ._mm256_add_epi32(x, v3.avx2._mm256_slli_si256::<4>(x));
        let x = v3
            .avx2
            ._mm256_add_epi32(x, v3.avx2._mm256_slli_si256::<8>(x));
        // Lane 3's total into the upper four lanes.
        let low_total = v3.avx2._mm256_shuffle_epi32::<0xFF>(x);
        let carry = v3
            .avx2
            ._mm256_permute2x128_si256::<0x08>(low_total, low_total);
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
        let pres = pre_f[1..=n]
            .chunks_exact_mut(8)
            .zip(pre_t[1..=n].chunks_exact_mut(8));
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

    /// `out[j] = (col[j] + … + col[j + w − 1]) as f32 · inv_scale` (wrapping)
    /// over whole vectors, `w ≤ DIRECT_MAX_WIDTH`; returns the outputs done.
    #[inline(always)]
    pub(super) fn direct(v3: V3, col: &[i32], w: usize, out: &mut [f32], inv_scale: f32) -> usize {
        match w {
            2 => direct_w::<2>(v3, col, out, inv_scale),
            3 => direct_w::<3>(v3, col, out, inv_scale),
            4 => direct_w::<4>(v3, col, out, inv_scale),
            5 => direct_w::<5>(v3, col, out, inv_scale),
            6 => direct_w::<6>(v3, col, out, inv_scale),
            7 => direct_w::<7>(v3, col, out, inv_scale),
            8 => direct_w::<8>(v3, col, out, inv_scale),
            9 => direct_w::<9>(v3, col, out, inv_scale),
            10 => direct_w::<10>(v3, col, out, inv_scale),
            11 => direct_w::<11>(v3, col, out, inv_scale),
            12 => direct_w::<12>(v3, col, out, inv_scale),
            13 => direct_w::<13>(v3, col, out, inv_scale),
            14 => direct_w::<14>(v3, col, out, inv_scale),
            15 => direct_w::<15>(v3, col, out, inv_scale),
            16 => direct_w::<16>(v3, col, out, inv_scale),
            _ => 0,
        }
    }

    /// [`direct`] for a constant width (the sums unroll).
    #[inline(always)]
    fn direct_w<const W: usize>(v3: V3, col: &[i32], out: &mut [f32], inv_scale: f32) -> usize {
        // Every load `col[j + k .. j + k + 8]` stays inside the columns.
        let n = out.len().min((col.len() + 1).saturating_sub(W)) / 8 * 8;
        let inv = v3.avx._mm256_set1_ps(inv_scale);
        for (q, o) in out[..n].chunks_exact_mut(8).enumerate() {
            let window = &col[8 * q..8 * q + W + 7];
            let mut sum = load_i(&window[..8]);
            for k in 1..W {
                sum = v3.avx2._mm256_add_epi32(sum, load_i(&window[k..k + 8]));
            }
            store_f(o, v3.avx._mm256_mul_ps(v3.avx._mm256_cvtepi32_ps(sum), inv));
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
        let pres = pre[block_w..block_w + n]
            .chunks_exact(8)
            .zip(pre[..n].chunks_exact(8));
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
        let s = fixed_scale(Block::square(9), 0.15).unwrap_or_else(|| panic!("9x9 at 0.15"));
        assert_eq!(s.bits, 24);
        assert!(s.bound < 2e-7, "{}", s.bound);
        let s = fixed_scale(Block::square(33), 0.15).unwrap_or_else(|| panic!("33x33"));
        assert_eq!(s.bits, 20);
        assert!(s.bound < 2e-6, "{}", s.bound);
        assert!(fixed_scale(Block::square(9), 0.0).is_none());
        assert!(fixed_scale(Block::square(9), 1e-4).is_none());
        // Every box sum fits: n·(max value·2^s + 1/2) ≤ i32::MAX.
        for side in [2usize, 3, 5, 9, 17, 33, 64] {
            for floor in [0.05f32, 0.15, 0.5, 1.0] {
                if let Some(s) = fixed_scale(Block::square(side), floor) {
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
        let scale = fixed_scale(Block::square(9), 0.15).unwrap_or_else(|| panic!("scale"));
        let fast = fast_lanes();
        let (mut a, mut b) = (FixedBox::new(width, block), FixedBox::new(width, block));
        let out_w = width - 4;
        let mut rows = Vec::new();
        for r in 0..9 {
            let f: Vec<f32> = (0..width)
                .map(|j| 0.15 + ((j * 31 + r * 17) % 97) as f32 / 97.0)
                .collect();
            rows.push(f.clone());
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
                // Against f64 sums of the window's last three rows: within
                // the rounding of 15 values and one f32 rounding.
                for j in [0, 40, out_w - 1] {
                    let exact: f64 = rows[r - 2..=r]
                        .iter()
                        .flat_map(|row| &row[j..j + 5])
                        .map(|&v| f64::from(v))
                        .sum();
                    let tol = 15.0 * 0.5 * f64::from(scale.inv_scale) + exact * 1.2e-7;
                    assert!((f64::from(sa[j]) - exact).abs() <= tol, "{j}");
                }
            }
        }
    }
}
