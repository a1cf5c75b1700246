//! The pieces the ECC estimator and the shared assessment need: a plane with
//! its map, 2×2 pyramid levels, Gaussian pre-smoothing, and the affine from
//! reference plane pixels to live plane pixels with the per-row intervals of
//! reference pixels whose warp lands inside the live plane.

use entropy_image::{Mapped, PixelMap};

use crate::Affine;

/// A plane and where its pixels sit in the source image.
pub(crate) struct Level {
    pub(crate) width: usize,
    pub(crate) height: usize,
    pub(crate) data: Vec<f32>,
    pub(crate) map: PixelMap,
}

impl Level {
    pub(crate) fn from_mapped(m: &Mapped) -> Self {
        Self {
            width: m.plane.width() as usize,
            height: m.plane.height() as usize,
            data: m.plane.as_raw().clone(),
            map: m.map,
        }
    }

    /// 2×2 average: pixel (j, i) of the result covers (2j..2j+1, 2i..2i+1),
    /// so its centre is at `(2j + 0.5, 2i + 0.5)` of this level.
    pub(crate) fn down(&self) -> Self {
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

    /// Separable Gaussian of standard deviation `sigma` plane pixels
    /// (kernel radius `⌈3σ⌉`, borders clamped), in place.
    pub(crate) fn smooth(&mut self, sigma: f64) {
        if sigma <= 0.0 || self.width == 0 || self.height == 0 {
            return;
        }
        let radius = (3.0 * sigma).ceil() as usize;
        let kernel: Vec<f32> = {
            let raw: Vec<f64> = (0..=2 * radius)
                .map(|k| {
                    let d = k as f64 - radius as f64;
                    (-0.5 * d * d / (sigma * sigma)).exp()
                })
                .collect();
            let total: f64 = raw.iter().sum();
            raw.iter().map(|v| (v / total) as f32).collect()
        };
        let (w, h) = (self.width, self.height);
        let mut tmp = vec![0.0_f32; w * h];
        let r = radius as isize;
        for i in 0..h {
            let row = &self.data[i * w..(i + 1) * w];
            for j in 0..w {
                let mut s = 0.0_f32;
                for (k, c) in kernel.iter().enumerate() {
                    let jj = (j as isize + k as isize - r).clamp(0, w as isize - 1) as usize;
                    s += c * row[jj];
                }
                tmp[i * w + j] = s;
            }
        }
        for i in 0..h {
            for j in 0..w {
                let mut s = 0.0_f32;
                for (k, c) in kernel.iter().enumerate() {
                    let ii = (i as isize + k as isize - r).clamp(0, h as isize - 1) as usize;
                    s += c * tmp[ii * w + j];
                }
                self.data[i * w + j] = s;
            }
        }
    }
}

/// Bilinear sample at plane coordinates `(x, y)` known to be inside
/// `[0, w−1] × [0, h−1]`.
#[inline]
pub(crate) fn bilinear(data: &[f32], width: usize, height: usize, x: f64, y: f64) -> f32 {
    let x0 = (x as usize).min(width.saturating_sub(2));
    let y0 = (y as usize).min(height.saturating_sub(2));
    let fx = (x - x0 as f64) as f32;
    let fy = (y - y0 as f64) as f32;
    let i = y0 * width + x0;
    let top = data[i] + fx * (data[i + 1] - data[i]);
    let bottom = data[i + width] + fx * (data[i + width + 1] - data[i + width]);
    top + fy * (bottom - top)
}

/// An affine (centred source coordinates) as a map from reference plane
/// pixels `(j, i)` to live plane pixels:
/// `x = x0 + xx·j + xy·i`, `y = y0 + yx·j + yy·i`.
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
        // c = o + k·p − centre; c' = M c + t; p' = (c' + centre − o')/k'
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
    /// whose warp lands inside a `live_w × live_h` plane; `(0, 0)` when none.
    pub(crate) fn row_interval(
        &self,
        i: usize,
        (first, last): (usize, usize),
        (live_w, live_h): (usize, usize),
    ) -> (usize, usize) {
        let mut lo = first as f64;
        let mut hi = last as f64;
        let (ax, bx) = (self.x0 + self.xy * i as f64, self.xx);
        let (ay, by) = (self.y0 + self.yy * i as f64, self.yx);
        for (a, b, max) in [(ax, bx, live_w as f64 - 1.0), (ay, by, live_h as f64 - 1.0)] {
            // 0 ≤ a + b·j ≤ max
            if b.abs() < 1e-15 {
                if !(0.0..=max).contains(&a) {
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
