//! `ΣJᵀJ` per row: moments that move with the row intervals.

use super::pyramid::RefLevel;

/// `ΣJᵀJ` kept per row as the moments `Σ g_ab·x^p` (ab ∈ {xx, xy, yy},
/// p = 0..2) over the row's current interval, so that when the intervals
/// move with the estimate only the columns that entered or left are summed
/// (the Hessian of the inverse-compositional step depends on the reference
/// and the pixel set only).
#[derive(Default)]
pub(super) struct RowMoments {
    /// Current interval of each row.
    intervals: Vec<(usize, usize)>,
    /// `[g_xx·(1, x, x²), g_xy·(…), g_yy·(…)]` per row.
    moments: Vec<[f64; 9]>,
    /// Used pixels per row.
    counts: Vec<usize>,
}

impl RowMoments {
    /// Empty rows (no columns yet) for a level of `height` rows, keeping
    /// the allocations of the last level.
    pub(super) fn reset(&mut self, height: usize) {
        self.intervals.clear();
        self.intervals.resize(height, (0, 0));
        self.moments.clear();
        self.moments.resize(height, [0.0; 9]);
        self.counts.clear();
        self.counts.resize(height, 0);
    }

    /// Signed moments of columns `a..b` of row `i`.
    pub(super) fn add_columns(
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
        let w = rl.level.width();
        // the row's columns as slices (no per-pixel bounds checks); the
        // same sums in the same order
        let (k0, k1) = (i * w + a, i * w + b);
        let (gxs, gys, cxs) = (&rl.gx.data()[k0..k1], &rl.gy.data()[k0..k1], &rl.cx[a..b]);
        let mask = mask.map(|m| &m[k0..k1]);
        let (s, n) = column_moments(gxs, gys, cxs, mask);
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
    pub(super) fn update(
        &mut self,
        rl: &RefLevel<'_>,
        intervals: &[(usize, usize)],
        mask: Option<&[bool]>,
    ) {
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
    pub(super) fn count(&self) -> usize {
        self.counts.iter().sum()
    }

    /// `ΣJᵀJ` (6×6, row-major) from the row moments.
    pub(super) fn hessian(&self, rl: &RefLevel<'_>) -> [f64; 36] {
        // blocks G_ab[φi φj], φ = (x, y, 1), for ab ∈ {xx, xy, yy}
        let mut g = [[0.0_f64; 9]; 3];
        for (sp, &y) in self.moments.iter().zip(rl.cy) {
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

/// The moments `[g_xx·(1, x, x²), g_xy·(…), g_yy·(…)]` of the columns
/// `(gx, gy, x)` (those `mask` marks, when given) and their count: in AVX2
/// lanes when the CPU has them ([`lanes`]), else by [`moments_scalar`] —
/// the same sums in the same order, so the same bits (property test
/// `the_lanes_are_the_scalar_moments`).
fn column_moments(
    gxs: &[f32],
    gys: &[f32],
    cxs: &[f64],
    mask: Option<&[bool]>,
) -> ([f64; 9], usize) {
    #[cfg(target_arch = "x86_64")]
    if let Some(v3) = pulp::x86::V3::try_new() {
        return pulp::Simd::vectorize(
            v3,
            lanes::Moments {
                v3,
                gxs,
                gys,
                cxs,
                mask,
            },
        );
    }
    moments_scalar(gxs, gys, cxs, mask)
}

/// [`column_moments`] by scalar loops (the reference).
fn moments_scalar(
    gxs: &[f32],
    gys: &[f32],
    cxs: &[f64],
    mask: Option<&[bool]>,
) -> ([f64; 9], usize) {
    let mut s = [0.0_f64; 9];
    let mut n = 0usize;
    let mut add = |gx: f32, gy: f32, x: f64| {
        let (gx, gy) = (f64::from(gx), f64::from(gy));
        let x2 = x * x;
        for (q, p) in [gx * gx, gx * gy, gy * gy].into_iter().enumerate() {
            s[3 * q] += p;
            s[3 * q + 1] += p * x;
            s[3 * q + 2] += p * x2;
        }
        n += 1;
    };
    match mask {
        None => {
            for ((&gx, &gy), &x) in gxs.iter().zip(gys).zip(cxs) {
                add(gx, gy, x);
            }
        }
        Some(m) => {
            for (((&gx, &gy), &x), &used) in gxs.iter().zip(gys).zip(cxs).zip(m) {
                if used {
                    add(gx, gy, x);
                }
            }
        }
    }
    (s, n)
}

/// The AVX2 moments: per pixel one vector `p = (g_xx, g_xy, g_yy, 0)` and
/// three accumulators `Σp`, `Σp·x`, `Σp·x²` (lane `q` holds `s[3q + k]`),
/// each lane the scalar loop's products and additions in its order (no
/// fused multiply-add), so the same bits.
#[cfg(target_arch = "x86_64")]
mod lanes {
    use pulp::bytemuck::cast;
    use pulp::x86::V3;
    use std::arch::x86_64::__m256d;

    pub(super) struct Moments<'a> {
        pub(super) v3: V3,
        pub(super) gxs: &'a [f32],
        pub(super) gys: &'a [f32],
        pub(super) cxs: &'a [f64],
        pub(super) mask: Option<&'a [bool]>,
    }

    impl pulp::WithSimd for Moments<'_> {
        type Output = ([f64; 9], usize);

        #[inline(always)]
        fn with_simd<S: pulp::Simd>(self, _simd: S) -> Self::Output {
            let Moments {
                v3,
                gxs,
                gys,
                cxs,
                mask,
            } = self;
            let avx = v3.avx;
            let zero = avx._mm256_setzero_pd();
            let (mut s0, mut s1, mut s2) = (zero, zero, zero);
            let mut n = 0usize;
            let mut add = |gx: f32, gy: f32, x: f64| {
                let (gx, gy) = (f64::from(gx), f64::from(gy));
                let left: __m256d = cast([gx, gx, gy, 0.0]);
                let right: __m256d = cast([gx, gy, gy, 0.0]);
                let p = avx._mm256_mul_pd(left, right);
                let xv = avx._mm256_set1_pd(x);
                let x2 = avx._mm256_set1_pd(x * x);
                s0 = avx._mm256_add_pd(s0, p);
                s1 = avx._mm256_add_pd(s1, avx._mm256_mul_pd(p, xv));
                s2 = avx._mm256_add_pd(s2, avx._mm256_mul_pd(p, x2));
                n += 1;
            };
            match mask {
                None => {
                    for ((&gx, &gy), &x) in gxs.iter().zip(gys).zip(cxs) {
                        add(gx, gy, x);
                    }
                }
                Some(m) => {
                    for (((&gx, &gy), &x), &used) in gxs.iter().zip(gys).zip(cxs).zip(m) {
                        if used {
                            add(gx, gy, x);
                        }
                    }
                }
            }
            let (a, b, c): ([f64; 4], [f64; 4], [f64; 4]) = (cast(s0), cast(s1), cast(s2));
            ([a[0], b[0], c[0], a[1], b[1], c[1], a[2], b[2], c[2]], n)
        }
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::{column_moments, moments_scalar};

    proptest! {
        /// The dispatched moments (AVX2 lanes where the CPU has them) are
        /// the scalar loop's bit for bit, with and without a mask.
        #[test]
        fn the_lanes_are_the_scalar_moments(
            columns in proptest::collection::vec(
                (-1e3f32..1e3, -1e3f32..1e3, -300.0f64..300.0, any::<bool>()),
                0..80,
            ),
            masked in any::<bool>(),
        ) {
            let gxs: Vec<f32> = columns.iter().map(|c| c.0).collect();
            let gys: Vec<f32> = columns.iter().map(|c| c.1).collect();
            let cxs: Vec<f64> = columns.iter().map(|c| c.2).collect();
            let used: Vec<bool> = columns.iter().map(|c| c.3).collect();
            let mask = masked.then_some(used.as_slice());
            let (want, want_n) = moments_scalar(&gxs, &gys, &cxs, mask);
            let (got, got_n) = column_moments(&gxs, &gys, &cxs, mask);
            prop_assert_eq!(got_n, want_n);
            prop_assert_eq!(got.map(f64::to_bits), want.map(f64::to_bits));
        }
    }
}
