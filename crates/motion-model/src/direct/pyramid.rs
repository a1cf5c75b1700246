//! The reference pyramid: levels halved by 2×2 averaging, and the
//! reference side of a level (gradients per source pixel, centred
//! coordinates) that stays fixed while the estimate moves.

use entropy_image::{Mapped, PixelMap};

/// A pyramid level: samples and where they sit in the source image.
pub(super) struct Level {
    pub(super) width: usize,
    pub(super) height: usize,
    pub(super) data: Vec<f32>,
    pub(super) map: PixelMap,
}

impl Level {
    pub(super) fn from_mapped(m: &Mapped) -> Self {
        Self {
            width: m.plane.width() as usize,
            height: m.plane.height() as usize,
            data: m.plane.as_raw().clone(),
            map: m.map,
        }
    }

    /// 2×2 average: pixel (j, i) of the result covers (2j..2j+1, 2i..2i+1),
    /// so its centre is at `(2j + 0.5, 2i + 0.5)` of this level.
    pub(super) fn down(&self) -> Self {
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
}

/// Bilinear sample at plane coordinates `(x, y)` known to be inside
/// `[0, w−1] × [0, h−1]`.
#[inline]
pub(super) fn bilinear(data: &[f32], width: usize, height: usize, x: f64, y: f64) -> f32 {
    let x0 = (x.floor() as usize).min(width.saturating_sub(2));
    let y0 = (y.floor() as usize).min(height.saturating_sub(2));
    let fx = (x - x0 as f64) as f32;
    let fy = (y - y0 as f64) as f32;
    let i = y0 * width + x0;
    let top = data[i] + fx * (data[i + 1] - data[i]);
    let bottom = data[i + width] + fx * (data[i + width + 1] - data[i + width]);
    top + fy * (bottom - top)
}

/// The reference side of one level, fixed while the estimate moves.
pub(super) struct RefLevel<'a> {
    pub(super) level: &'a Level,
    /// Gradient per **source** pixel (central differences / step); zero on
    /// the border rows and columns, which are never used.
    pub(super) gx: Vec<f32>,
    pub(super) gy: Vec<f32>,
    /// Centred source coordinate of each column and row.
    pub(super) cx: Vec<f64>,
    pub(super) cy: Vec<f64>,
    /// `cx` in f32, for the per-pixel sums.
    pub(super) cx32: Vec<f32>,
    /// Source centre.
    pub(super) centre: (f64, f64),
    /// Pyramid level (0 = finest).
    pub(super) index: usize,
}

impl<'a> RefLevel<'a> {
    pub(super) fn new(level: &'a Level, centre: (f64, f64), index: usize) -> Self {
        let (w, h) = (level.width, level.height);
        let mut gx = vec![0.0; w * h];
        let mut gy = vec![0.0; w * h];
        let sx = (0.5 / level.map.step[0]) as f32;
        let sy = (0.5 / level.map.step[1]) as f32;
        let d = &level.data;
        for i in 1..h.saturating_sub(1) {
            for j in 1..w.saturating_sub(1) {
                let k = i * w + j;
                gx[k] = sx * (d[k + 1] - d[k - 1]);
                gy[k] = sy * (d[k + w] - d[k - w]);
            }
        }
        let cx: Vec<f64> = (0..w)
            .map(|j| level.map.to_source(j as f64, 0.0).0 - centre.0)
            .collect();
        let cx32 = cx.iter().map(|&v| v as f32).collect();
        let cy = (0..h)
            .map(|i| level.map.to_source(0.0, i as f64).1 - centre.1)
            .collect();
        Self {
            level,
            gx,
            gy,
            cx,
            cy,
            cx32,
            centre,
            index,
        }
    }
}
