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

/// [`row_sums`] without a mask in two tight passes: the samples of the row
/// into `samples` ([`FixedPointWalk::sample_row`]), then the sums in the
/// same order and with the same f32 operations, so the result is the same
/// bit for bit (property test `fast_row_sums_equal_the_reference`). A row
/// with a cell outside the live view (never for the rows' intervals) is
/// handed to [`row_sums`].
pub(super) fn row_sums_fast(
    rl: &RefLevel<'_>,
    live: &Level,
    warp: &PlaneWarp,
    i: usize,
    (j0, j1): (usize, usize),
    samples: &mut Vec<f32>,
) -> RowSums {
    let mut out = RowSums::default();
    if j1 <= j0 {
        return out;
    }
    let w = rl.level.width();
    let n = j1 - j0;
    let (ax, ay) = (warp.x0 + warp.xy * i as f64, warp.y0 + warp.yy * i as f64);
    let (sx, sy) = (ax + warp.xx * j0 as f64, ay + warp.yx * j0 as f64);
    samples.resize(n, 0.0);
    let samples = &mut samples[..n];
    let walk = FixedPointWalk::new((sx, sy), (warp.xx, warp.yx));
    if !walk.sample_row(&live.view(), samples) {
        return row_sums::<false>(rl, live, warp, i, (j0, j1), &[]);
    }
    let base = i * w;
    let reference = &rl.level.data()[base + j0..base + j1];
    let gxs = &rl.gx.data()[base + j0..base + j1];
    let gys = &rl.gy.data()[base + j0..base + j1];
    let cxs = &rl.cx32[j0..j1];
    let (mut s_gx, mut s_gxx, mut s_gy, mut s_gyx) = (0.0_f32, 0.0_f32, 0.0_f32, 0.0_f32);
    let mut sse = 0.0_f32;
    for k in 0..n {
        let e = samples[k] - reference[k];
        let (ex, ey) = (gxs[k] * e, gys[k] * e);
        let cx = cxs[k];
        s_gx += ex;
        s_gxx += ex * cx;
        s_gy += ey;
        s_gyx += ey * cx;
        sse += e * e;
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
/// are summed in f32 (a row is at most a few hundred terms) and the rows in
/// f64, in row order whatever `par`, so both paths give identical results.
/// `samples` is the sequential path's row buffer (kept by the caller so
/// that the iterations do not allocate).
pub(super) fn gradient_pass(
    rl: &RefLevel<'_>,
    live: &Level,
    warp: &PlaneWarp,
    intervals: &[(usize, usize)],
    mask: Option<&[bool]>,
    par: Par,
    samples: &mut Vec<f32>,
) -> PassSums {
    let row = |i: usize, samples: &mut Vec<f32>| -> RowSums {
        match mask {
            None => row_sums_fast(rl, live, warp, i, intervals[i], samples),
            Some(m) => row_sums::<true>(rl, live, warp, i, intervals[i], m),
        }
    };
    let h = rl.level.height();
    let mut sums = PassSums::default();
    match par {
        Par::Seq => {
            for i in 0..h {
                sums.add(&row(i, samples));
            }
        }
        Par::Rayon(_) => {
            let rows: Vec<RowSums> = (0..h)
                .into_par_iter()
                .map_init(Vec::new, |buffer, i| row(i, buffer))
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

#[cfg(test)]
mod tests {
    use entropy_image::{Mapped, PixelMap, plane_from_vec};
    use proptest::prelude::*;

    use super::*;
    use crate::Affine;
    use crate::direct::warp::row_interval;

    fn mapped(w: usize, h: usize, data: Vec<f32>) -> Mapped {
        Mapped {
            plane: plane_from_vec(w as u32, h as u32, data).unwrap(),
            map: PixelMap::identity(w as u32, h as u32),
        }
    }

    proptest! {
        #[test]
        fn fast_row_sums_equal_the_reference(
            (w, h) in (4_usize..24, 4_usize..24),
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
            let rl = RefLevel::new(&rl0, centre, 0);
            let affine = Affine {
                a: [a[0], a[1], a[2] + shift.0, a[3], a[4], a[5] + shift.1],
            };
            let warp = PlaneWarp::new(&affine, rl0.map(), ll0.map(), centre);
            let mut samples = Vec::new();
            for i in 0..h {
                let interval = row_interval(&rl, &ll0, &warp, i);
                let want = row_sums::<false>(&rl, &ll0, &warp, i, interval, &[]);
                let got = row_sums_fast(&rl, &ll0, &warp, i, interval, &mut samples);
                prop_assert_eq!(got.b.map(f64::to_bits), want.b.map(f64::to_bits));
                prop_assert_eq!(got.sse.to_bits(), want.sse.to_bits());
                prop_assert_eq!(got.count, want.count);
            }
        }
    }
}
