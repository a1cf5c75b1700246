//! The current estimate as a warp between plane pixels, and the columns of
//! each reference row whose warp lands inside the live plane: shared by the
//! direct and the ECC estimators and the assessment.
//!
//! With the reference plane's map `c = o + k·p − centre` (centred source
//! coordinates), the affine `c' = M·c + t` and the live map
//! `p' = (c' + centre − o')/k'`, the warp is affine in plane pixels:
//! `x = x0 + xx·j + xy·i`, `y = y0 + yx·j + yy·i`.

use entropy_image::PixelMap;

use entropy_image::pyramid::Level;

use super::pyramid::RefLevel;
use crate::Affine;

/// The interval of columns `[j0, j1)` of reference row `i` whose warp lands
/// inside the live plane (and which are not on the border).
pub(super) fn row_interval(
    rl: &RefLevel<'_>,
    live: &Level,
    warp: &PlaneWarp,
    i: usize,
) -> (usize, usize) {
    let w = rl.level.width();
    if w < 3 {
        return (0, 0);
    }
    warp.row_interval(i, (1, w - 2), (live.width(), live.height()))
}

/// The current estimate as an affine from reference plane pixels `(j, i)` to
/// live plane pixels: `x = x0 + xx·j + xy·i`, `y = y0 + yx·j + yy·i`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PlaneWarp {
    pub(crate) x0: f64,
    pub(crate) xx: f64,
    pub(crate) xy: f64,
    pub(crate) y0: f64,
    pub(crate) yx: f64,
    pub(crate) yy: f64,
}

impl PlaneWarp {
    pub(crate) fn new(
        affine: &Affine,
        reference: &PixelMap,
        live: &PixelMap,
        centre: (f64, f64),
    ) -> Self {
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

    /// The columns `[j0, j1)` of reference row `i` within `[first, last]`
    /// whose warp lands inside a `live_w × live_h` plane (`0 ≤ x ≤ w − 1`,
    /// `0 ≤ y ≤ h − 1`, solved for `j` along the row); `(0, 0)` when none.
    pub(crate) fn row_interval(
        &self,
        i: usize,
        (first, last): (usize, usize),
        (live_w, live_h): (usize, usize),
    ) -> (usize, usize) {
        let mut lo = first as f64;
        let mut hi = last as f64;
        // live plane x = ax + bx·j, y = ay + by·j
        let (ax, bx) = (self.x0 + self.xy * i as f64, self.xx);
        let (ay, by) = (self.y0 + self.yy * i as f64, self.yx);
        for (a, b, max) in [(ax, bx, live_w as f64 - 1.0), (ay, by, live_h as f64 - 1.0)] {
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
        let j0 = (lo + 1e-9).ceil().max(first as f64);
        let j1 = (hi - 1e-9).floor();
        if !(j0.is_finite() && j1.is_finite()) || j1 < j0 {
            return (0, 0);
        }
        (j0 as usize, j1 as usize + 1)
    }
}
