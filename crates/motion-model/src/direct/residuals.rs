//! The residual pass: `e = L(A(c)) − R(c)` along each row (a 32.32
//! fixed-point walk), `ΣJᵀe` and `Σe²` per row, and the MAD trimming mask.

use entropy_image::Par;
use entropy_image::pyramid::Level;
use entropy_image::sample::FixedPointWalk;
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

/// One pass: residuals at the current warp, `ΣJᵀe` and `Σe²` per row. Rows
/// are summed in f32 (a row is at most a few hundred terms) and the rows in
/// f64, in row order whatever `par`, so both paths give identical results.
pub(super) fn gradient_pass(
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
    let h = rl.level.height();
    match par {
        Par::Seq => (0..h).map(row).collect(),
        Par::Rayon(_) => (0..h).into_par_iter().map(row).collect(),
    }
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
    for (i, &(j0, j1)) in intervals.iter().enumerate() {
        let (ax, ay) = (warp.x0 + warp.xy * i as f64, warp.y0 + warp.yy * i as f64);
        for j in j0..j1 {
            let x = ax + warp.xx * j as f64;
            let y = ay + warp.yx * j as f64;
            let k = i * w + j;
            // inside by construction of the intervals, where clamping is a no-op
            let e = f64::from(view.bilinear_clamped(x, y) - rl.level.data()[k]);
            all[k] = e.abs();
            residuals.push(e.abs());
        }
    }
    let threshold = mad_threshold(&residuals, k);
    all.iter().map(|r| *r <= threshold).collect()
}
