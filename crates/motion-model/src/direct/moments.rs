//! `ΣJᵀJ` per row: moments that move with the row intervals.

use super::pyramid::RefLevel;

/// `ΣJᵀJ` kept per row as the moments `Σ g_ab·x^p` (ab ∈ {xx, xy, yy},
/// p = 0..2) over the row's current interval, so that when the intervals
/// move with the estimate only the columns that entered or left are summed
/// (the Hessian of the inverse-compositional step depends on the reference
/// and the pixel set only).
pub(super) struct RowMoments {
    /// Current interval of each row.
    intervals: Vec<(usize, usize)>,
    /// `[g_xx·(1, x, x²), g_xy·(…), g_yy·(…)]` per row.
    moments: Vec<[f64; 9]>,
    /// Used pixels per row.
    counts: Vec<usize>,
}

impl RowMoments {
    pub(super) fn new(height: usize) -> Self {
        Self {
            intervals: vec![(0, 0); height],
            moments: vec![[0.0; 9]; height],
            counts: vec![0; height],
        }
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
        let mut s = [0.0_f64; 9];
        let mut n = 0usize;
        // the row's columns as slices (no per-pixel bounds checks); the
        // same sums in the same order
        let (k0, k1) = (i * w + a, i * w + b);
        let (gxs, gys, cxs) = (&rl.gx.data()[k0..k1], &rl.gy.data()[k0..k1], &rl.cx[a..b]);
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
                for (((&gx, &gy), &x), &used) in gxs.iter().zip(gys).zip(cxs).zip(&m[k0..k1]) {
                    if used {
                        add(gx, gy, x);
                    }
                }
            }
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
