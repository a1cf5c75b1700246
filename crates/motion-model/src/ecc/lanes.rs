//! The ECC pass's row sums and the reference rows' moments in SIMD lanes
//! (`pulp`, runtime dispatch).
//!
//! Both keep [`PARTIALS`] partial sums per quantity — term `k` of a row goes
//! to partial `k % PARTIALS`, in order — whatever the instruction set, so an
//! AVX2, an SSE and the portable [`pulp::Scalar`] path give the same bits
//! (every product and sum a separate `f32` operation, never fused; property
//! tests below).
//!
//! - [`WeightedSums`] is exactly the fused loop the ECC pass ran before (its
//!   eight partials folded left to right), so it changes no bit of the pass.
//! - [`RowMoments`] replaces a serial `f32` sum over the row by the eight
//!   partials folded in a tree: the rounding error is at most about
//!   `(n/8 + 4)·2⁻²⁴·Σ|term|` against the exact sum of the terms, below the
//!   serial sum's `(n + 1)·2⁻²⁴·Σ|term|` (property test
//!   `row_moments_are_within_the_f32_bound_of_the_f64_sum`).

use pulp::{Simd, WithSimd};

/// Partial sums per quantity (a multiple of every lane count of `pulp`'s
/// `f32` vectors up to AVX2).
pub(super) const PARTIALS: usize = 8;

/// The weights of the pass beside `L`: `Rx`, `Rx·x`, `Ry`, `Ry·x`, `R`.
pub(super) const N_WEIGHTS: usize = 5;

/// `Σ_j q_j·l_j` for each of the [`N_WEIGHTS`] rows `q` of `inputs`, and
/// `Σ l`, `Σ l²` (all slices have the length of `l`, or more).
pub(super) struct WeightedSums<'a> {
    pub(super) inputs: [&'a [f32]; N_WEIGHTS],
    pub(super) l: &'a [f32],
}

/// The sums of [`WeightedSums`], one term at a time in the lanes' order: its
/// reference, bit for bit (and the pass's loop before the lanes).
pub(super) fn weighted_sums_reference(
    inputs: [&[f32]; N_WEIGHTS],
    l: &[f32],
) -> ([f32; N_WEIGHTS], f32, f32) {
    let mut partials = [[0.0_f32; PARTIALS]; N_WEIGHTS + 2];
    for (k, &lv) in l.iter().enumerate() {
        let lane = k % PARTIALS;
        for (p, q) in partials.iter_mut().zip(&inputs) {
            p[lane] += q[k] * lv;
        }
        partials[N_WEIGHTS][lane] += lv;
        partials[N_WEIGHTS + 1][lane] += lv * lv;
    }
    let total = |p: &[f32; PARTIALS]| p.iter().sum::<f32>();
    (
        std::array::from_fn(|q| total(&partials[q])),
        total(&partials[N_WEIGHTS]),
        total(&partials[N_WEIGHTS + 1]),
    )
}

impl WithSimd for WeightedSums<'_> {
    type Output = ([f32; N_WEIGHTS], f32, f32);

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) -> Self::Output {
        let Self { inputs, l } = self;
        let lanes = S::F32_LANES;
        if lanes == 0 || lanes > PARTIALS || !PARTIALS.is_multiple_of(lanes) {
            return weighted_sums_reference(inputs, l);
        }
        // vectors per group of PARTIALS terms
        let per = PARTIALS / lanes;
        let n = l.len();
        let whole = n - n % PARTIALS;
        let (lv, _) = S::as_simd_f32s(&l[..whole]);
        let [q0, q1, q2, q3, q4] = inputs.map(|q| S::as_simd_f32s(&q[..whole]).0);
        let zero = simd.splat_f32s(0.0);
        // acc[v] holds partials v·lanes .. (v + 1)·lanes
        let mut acc = [[zero; N_WEIGHTS + 2]; PARTIALS];
        for (k, (((((&l, &a), &b), &c), &d), &e)) in lv
            .iter()
            .zip(q0)
            .zip(q1)
            .zip(q2)
            .zip(q3)
            .zip(q4)
            .enumerate()
        {
            let s = &mut acc[k % per];
            for (s, q) in s.iter_mut().zip([a, b, c, d, e]) {
                *s = simd.add_f32s(*s, simd.mul_f32s(q, l));
            }
            s[N_WEIGHTS] = simd.add_f32s(s[N_WEIGHTS], l);
            s[N_WEIGHTS + 1] = simd.add_f32s(s[N_WEIGHTS + 1], simd.mul_f32s(l, l));
        }
        let mut partials = [[0.0_f32; PARTIALS]; N_WEIGHTS + 2];
        for (v, a) in acc.iter().enumerate().take(per) {
            for (p, &s) in partials.iter_mut().zip(a) {
                simd.partial_store_f32s(&mut p[v * lanes..(v + 1) * lanes], s);
            }
        }
        // the last terms, in order, to partials 0, 1, …
        for (t, &lv) in l[whole..].iter().enumerate() {
            for (p, q) in partials.iter_mut().zip(&inputs) {
                p[t] += q[whole + t] * lv;
            }
            partials[N_WEIGHTS][t] += lv;
            partials[N_WEIGHTS + 1][t] += lv * lv;
        }
        let total = |p: &[f32; PARTIALS]| p.iter().sum::<f32>();
        (
            std::array::from_fn(|q| total(&partials[q])),
            total(&partials[N_WEIGHTS]),
            total(&partials[N_WEIGHTS + 1]),
        )
    }
}

/// The doubled-angle pair's two rows `[re, im]` turned by `−2θ` in place
/// (`[cos, sin]` of `2θ`: `re ← cos·re + sin·im`, `im ← (−sin)·re +
/// cos·im`, each product and sum a separate `f32` operation), then each
/// row's [`WeightedSums`] against its own channel's weights: the same bits
/// as the turn one sample at a time followed by two [`WeightedSums`]
/// (property test `remixed_pair_sums_are_the_turn_then_the_sums`), the
/// turn in the dispatched instruction set's lanes.
pub(super) struct RemixedPairSums<'a> {
    /// Per channel, the weights of [`WeightedSums::inputs`].
    pub(super) inputs: [[&'a [f32]; N_WEIGHTS]; 2],
    /// The real and the imaginary channel's samples, of one length.
    pub(super) rows: [&'a mut [f32]; 2],
    /// `[cos, sin]` of `2θ`.
    pub(super) turn: [f32; 2],
}

/// One sample pair of [`RemixedPairSums`]' turn.
#[inline(always)]
fn turn_sample(re: &mut f32, im: &mut f32, [cos, sin]: [f32; 2]) {
    let (x, y) = (*re, *im);
    *re = cos * x + sin * y;
    *im = -sin * x + cos * y;
}

impl WithSimd for RemixedPairSums<'_> {
    type Output = [([f32; N_WEIGHTS], f32, f32); 2];

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) -> Self::Output {
        let Self {
            inputs: [re_inputs, im_inputs],
            rows: [re, im],
            turn,
        } = self;
        let [cos, sin] = turn;
        let (c, s, minus_s) = (
            simd.splat_f32s(cos),
            simd.splat_f32s(sin),
            simd.splat_f32s(-sin),
        );
        let n = re.len().min(im.len());
        let (re_head, re_tail) = S::as_mut_simd_f32s(&mut re[..n]);
        let (im_head, im_tail) = S::as_mut_simd_f32s(&mut im[..n]);
        for (r, i) in re_head.iter_mut().zip(im_head.iter_mut()) {
            let (x, y) = (*r, *i);
            *r = simd.add_f32s(simd.mul_f32s(c, x), simd.mul_f32s(s, y));
            *i = simd.add_f32s(simd.mul_f32s(minus_s, x), simd.mul_f32s(c, y));
        }
        for (r, i) in re_tail.iter_mut().zip(im_tail.iter_mut()) {
            turn_sample(r, i, turn);
        }
        [
            WeightedSums {
                inputs: re_inputs,
                l: &re[..n],
            }
            .with_simd(simd),
            WeightedSums {
                inputs: im_inputs,
                l: &im[..n],
            }
            .with_simd(simd),
        ]
    }
}

/// Moments of a row summed in `f32` (the count, the last of the ECC's
/// moments, is not among them).
pub(super) const N_SUMS: usize = 19;

/// The 19 per-pixel terms of the reference moments, in the order of the
/// ECC's moment indices: `g·(1, x, x²)` for `g = Rx², Rx·Ry, Ry²`, then
/// `Rx·R·(1, x)`, `Ry·R·(1, x)`, `Rx·(1, x)`, `Ry·(1, x)`, `R²`, `R`.
#[inline(always)]
fn moment_terms(gx: f32, gy: f32, r: f32, x: f32) -> [f32; N_SUMS] {
    let (xx, xy, yy) = (gx * gx, gx * gy, gy * gy);
    let (xr, yr) = (gx * r, gy * r);
    let (xx_x, xy_x, yy_x) = (xx * x, xy * x, yy * x);
    [
        xx,
        xx_x,
        xx_x * x,
        xy,
        xy_x,
        xy_x * x,
        yy,
        yy_x,
        yy_x * x,
        xr,
        xr * x,
        yr,
        yr * x,
        gx,
        gx * x,
        gy,
        gy * x,
        r * r,
        r,
    ]
}

/// The fold of a quantity's partials: a fixed tree.
#[inline(always)]
fn fold(p: &[f32; PARTIALS]) -> f32 {
    ((p[0] + p[1]) + (p[2] + p[3])) + ((p[4] + p[5]) + (p[6] + p[7]))
}

/// The [`N_SUMS`] moments of the reference over one row segment: gradients
/// `gx`, `gy`, samples `r` and centred column coordinates `x`, all of the
/// same length.
pub(super) struct RowMoments<'a> {
    pub(super) gx: &'a [f32],
    pub(super) gy: &'a [f32],
    pub(super) r: &'a [f32],
    pub(super) x: &'a [f32],
}

/// [`RowMoments`] one term at a time in the lanes' order: its reference, bit
/// for bit.
pub(super) fn row_moments_reference(m: &RowMoments<'_>) -> [f32; N_SUMS] {
    let mut partials = [[0.0_f32; PARTIALS]; N_SUMS];
    for (k, (((&gx, &gy), &r), &x)) in m.gx.iter().zip(m.gy).zip(m.r).zip(m.x).enumerate() {
        for (p, t) in partials.iter_mut().zip(moment_terms(gx, gy, r, x)) {
            p[k % PARTIALS] += t;
        }
    }
    partials.map(|p| fold(&p))
}

impl WithSimd for RowMoments<'_> {
    type Output = [f32; N_SUMS];

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) -> [f32; N_SUMS] {
        let lanes = S::F32_LANES;
        // a short segment (the columns an iteration trims) has no whole vector
        if lanes == 0
            || lanes > PARTIALS
            || !PARTIALS.is_multiple_of(lanes)
            || self.gx.len() < PARTIALS
        {
            return row_moments_reference(&self);
        }
        let per = PARTIALS / lanes;
        let n = self
            .gx
            .len()
            .min(self.gy.len())
            .min(self.r.len())
            .min(self.x.len());
        let whole = n - n % PARTIALS;
        let (gxv, _) = S::as_simd_f32s(&self.gx[..whole]);
        let (gyv, _) = S::as_simd_f32s(&self.gy[..whole]);
        let (rv, _) = S::as_simd_f32s(&self.r[..whole]);
        let (xv, _) = S::as_simd_f32s(&self.x[..whole]);
        let inputs = [gxv, gyv, rv, xv];
        let mul = |a: S::f32s, b: S::f32s| simd.mul_f32s(a, b);
        let mut partials = [[0.0_f32; PARTIALS]; N_SUMS];
        // three sweeps over the row, each with few enough accumulators to
        // stay in registers (all 19 at once spill); every term is the same
        // product as in `moment_terms`, added to its partial in the same
        // order, so the bits are those of one sweep
        sweep(
            simd,
            per,
            inputs,
            [0, 1, 2, 3, 4, 5],
            &mut partials,
            |gx, gy, _, x| {
                let (xx, xy) = (mul(gx, gx), mul(gx, gy));
                let (xx_x, xy_x) = (mul(xx, x), mul(xy, x));
                [xx, xx_x, mul(xx_x, x), xy, xy_x, mul(xy_x, x)]
            },
        );
        sweep(
            simd,
            per,
            inputs,
            [6, 7, 8, 9, 10, 11, 12],
            &mut partials,
            |gx, gy, r, x| {
                let yy = mul(gy, gy);
                let yy_x = mul(yy, x);
                let (xr, yr) = (mul(gx, r), mul(gy, r));
                [yy, yy_x, mul(yy_x, x), xr, mul(xr, x), yr, mul(yr, x)]
            },
        );
        sweep(
            simd,
            per,
            inputs,
            [13, 14, 15, 16, 17, 18],
            &mut partials,
            |gx, gy, r, x| [gx, mul(gx, x), gy, mul(gy, x), mul(r, r), r],
        );
        for t in whole..n {
            let terms = moment_terms(self.gx[t], self.gy[t], self.r[t], self.x[t]);
            for (p, v) in partials.iter_mut().zip(terms) {
                p[t - whole] += v;
            }
        }
        partials.map(|p| fold(&p))
    }
}

/// One sweep of [`RowMoments`]: the `G` terms of `terms` per vector of
/// `(gx, gy, r, x)`, vector `k` added to the accumulators of partials
/// `(k % per)·lanes ..`, stored into `partials[index[t]]`.
#[inline(always)]
fn sweep<S: Simd, const G: usize>(
    simd: S,
    per: usize,
    [gx, gy, r, x]: [&[S::f32s]; 4],
    index: [usize; G],
    partials: &mut [[f32; PARTIALS]; N_SUMS],
    terms: impl Fn(S::f32s, S::f32s, S::f32s, S::f32s) -> [S::f32s; G],
) {
    let lanes = S::F32_LANES;
    let zero = simd.splat_f32s(0.0);
    let mut acc = [[zero; G]; PARTIALS];
    for (k, (((&gx, &gy), &r), &x)) in gx.iter().zip(gy).zip(r).zip(x).enumerate() {
        let a = &mut acc[k % per];
        for (s, t) in a.iter_mut().zip(terms(gx, gy, r, x)) {
            *s = simd.add_f32s(*s, t);
        }
    }
    for (v, a) in acc.iter().enumerate().take(per) {
        for (&q, &s) in index.iter().zip(a) {
            simd.partial_store_f32s(&mut partials[q][v * lanes..(v + 1) * lanes], s);
        }
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // index arithmetic over parallel test vectors
mod tests {
    use proptest::prelude::*;

    use super::*;

    fn rows(n: usize, count: usize) -> impl Strategy<Value = Vec<Vec<f32>>> {
        proptest::collection::vec(proptest::collection::vec(-4.0_f32..4.0, n), count)
    }

    fn case(count: usize) -> impl Strategy<Value = Vec<Vec<f32>>> {
        (0_usize..300).prop_flat_map(move |n| rows(n, count))
    }

    proptest! {
        #[test]
        fn weighted_sums_are_the_same_on_every_instruction_set(v in case(6)) {
            let inputs: [&[f32]; N_WEIGHTS] = std::array::from_fn(|q| v[q].as_slice());
            let kernel = || WeightedSums { inputs, l: &v[5] };
            let dispatched = pulp::Arch::new().dispatch(kernel());
            let portable = kernel().with_simd(pulp::Scalar::new());
            let reference = weighted_sums_reference(inputs, &v[5]);
            prop_assert_eq!(dispatched, reference);
            prop_assert_eq!(portable, reference);
        }

        #[test]
        fn remixed_pair_sums_are_the_turn_then_the_sums(
            v in case(12),
            angle in -4.0_f64..4.0,
        ) {
            let (sin, cos) = angle.sin_cos();
            let turn = [cos as f32, sin as f32];
            // the reference: the pass's loop before, then the sums one term
            // at a time
            let (mut re, mut im) = (v[10].clone(), v[11].clone());
            for (r, i) in re.iter_mut().zip(im.iter_mut()) {
                let (x, y) = (*r, *i);
                *r = turn[0] * x + turn[1] * y;
                *i = -turn[1] * x + turn[0] * y;
            }
            let inputs: [[&[f32]; N_WEIGHTS]; 2] =
                [std::array::from_fn(|q| v[q].as_slice()), std::array::from_fn(|q| v[5 + q].as_slice())];
            let want = [
                weighted_sums_reference(inputs[0], &re),
                weighted_sums_reference(inputs[1], &im),
            ];
            let bits = |o: &[([f32; N_WEIGHTS], f32, f32); 2]| {
                o.map(|(q, l, ll)| (q.map(f32::to_bits), l.to_bits(), ll.to_bits()))
            };
            let rows_bits = |a: &[f32], b: &[f32]| {
                (a.iter().map(|x| x.to_bits()).collect::<Vec<_>>(), b.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
            };
            for portable in [false, true] {
                let (mut r, mut i) = (v[10].clone(), v[11].clone());
                let kernel = RemixedPairSums { inputs, rows: [&mut r, &mut i], turn };
                let got = if portable {
                    kernel.with_simd(pulp::Scalar::new())
                } else {
                    pulp::Arch::new().dispatch(kernel)
                };
                prop_assert_eq!(bits(&got), bits(&want));
                prop_assert_eq!(rows_bits(&r, &i), rows_bits(&re, &im));
            }
        }

        #[test]
        fn row_moments_are_the_same_on_every_instruction_set(v in case(4)) {
            let kernel = || RowMoments { gx: &v[0], gy: &v[1], r: &v[2], x: &v[3] };
            let dispatched = pulp::Arch::new().dispatch(kernel());
            let portable = kernel().with_simd(pulp::Scalar::new());
            let reference = row_moments_reference(&kernel());
            prop_assert_eq!(dispatched.map(f32::to_bits), reference.map(f32::to_bits));
            prop_assert_eq!(portable.map(f32::to_bits), reference.map(f32::to_bits));
        }

        #[test]
        fn row_moments_are_within_the_f32_bound_of_the_f64_sum(v in case(4)) {
            let n = v[0].len();
            let got = pulp::Arch::new().dispatch(RowMoments { gx: &v[0], gy: &v[1], r: &v[2], x: &v[3] });
            let mut exact = [0.0_f64; N_SUMS];
            let mut magnitude = [0.0_f64; N_SUMS];
            for k in 0..n {
                for (q, t) in moment_terms(v[0][k], v[1][k], v[2][k], v[3][k]).into_iter().enumerate() {
                    exact[q] += f64::from(t);
                    magnitude[q] += f64::from(t.abs());
                }
            }
            let bound = |q: usize| ((n / PARTIALS) as f64 + 4.0) * 2f64.powi(-24) * magnitude[q];
            for q in 0..N_SUMS {
                prop_assert!(
                    (f64::from(got[q]) - exact[q]).abs() <= bound(q),
                    "moment {q}: {} vs {} (bound {})", got[q], exact[q], bound(q)
                );
            }
        }
    }

    #[test]
    fn moment_terms_are_the_products_they_name() {
        let t = moment_terms(2.0, 3.0, 5.0, 7.0);
        assert_eq!(
            t,
            [
                4.0, 28.0, 196.0, 6.0, 42.0, 294.0, 9.0, 63.0, 441.0, 10.0, 70.0, 15.0, 105.0, 2.0,
                14.0, 3.0, 21.0, 25.0, 5.0
            ]
        );
    }
}
