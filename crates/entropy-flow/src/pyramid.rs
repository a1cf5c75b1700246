//! Padded image levels, the binomial pyramid and the spatial gradients.
//!
//! Every level is stored with `pad` replicated pixels on each side, so that
//! windows near (or, at coarse levels, slightly beyond) the border are read
//! with plain indexing and no per-sample bounds logic.

use crate::Gradient;

/// One pyramid level: `width × height` samples inside a replicated border of
/// `pad` pixels; sample `(x, y)` (x, y may be in `-pad..width+pad`) is at
/// `(y + pad) * stride + (x + pad)`.
#[derive(Clone, Debug)]
pub(crate) struct Level {
    pub width: usize,
    pub height: usize,
    pub pad: usize,
    pub stride: usize,
    pub data: Vec<f32>,
}

impl Level {
    /// Index of sample `(x, y)`; the caller keeps `x, y` inside the padding.
    #[inline]
    pub fn index(&self, x: isize, y: isize) -> usize {
        (y + self.pad as isize) as usize * self.stride + (x + self.pad as isize) as usize
    }

    /// A padded copy of row-major `samples` (`width × height`).
    pub fn from_samples(samples: &[f32], width: usize, height: usize, pad: usize) -> Self {
        let stride = width + 2 * pad;
        let mut data = vec![0.0; stride * (height + 2 * pad)];
        for (y, row) in samples.chunks_exact(width).enumerate() {
            let start = (y + pad) * stride + pad;
            data[start..start + width].copy_from_slice(row);
        }
        let mut level = Self {
            width,
            height,
            pad,
            stride,
            data,
        };
        level.replicate_border();
        level
    }

    /// Fill the padding by replicating the outermost samples.
    fn replicate_border(&mut self) {
        let (w, h, pad, stride) = (self.width, self.height, self.pad, self.stride);
        for y in pad..pad + h {
            let row = &mut self.data[y * stride..(y + 1) * stride];
            let (left, right) = (row[pad], row[pad + w - 1]);
            row[..pad].fill(left);
            row[pad + w..].fill(right);
        }
        for y in 0..pad {
            let (top, rest) = self.data.split_at_mut(pad * stride);
            top[y * stride..(y + 1) * stride].copy_from_slice(&rest[..stride]);
        }
        let last = (pad + h - 1) * stride;
        for y in pad + h..h + 2 * pad {
            let (head, tail) = self.data.split_at_mut(y * stride);
            tail[..stride].copy_from_slice(&head[last..last + stride]);
        }
    }

    /// The next coarser level: binomial blur `[1 4 6 4 1]/16` (separable)
    /// sampled at even pixels, size `⌈w/2⌉ × ⌈h/2⌉`; coarse pixel `(x, y)` sits
    /// at fine pixel `(2x, 2y)`.
    pub fn downsample(&self) -> Self {
        const K: [f32; 5] = [1.0 / 16.0, 4.0 / 16.0, 6.0 / 16.0, 4.0 / 16.0, 1.0 / 16.0];
        let (w, h, pad, stride) = (self.width, self.height, self.pad, self.stride);
        let (cw, ch) = (w.div_ceil(2), h.div_ceil(2));
        // Horizontal pass at even columns, for every fine row -2..h+2.
        let rows = h + 4;
        let mut tmp = vec![0.0_f32; rows * cw];
        for r in 0..rows {
            let src = &self.data[(r + pad - 2) * stride..(r + pad - 1) * stride];
            let out = &mut tmp[r * cw..(r + 1) * cw];
            for (x, o) in out.iter_mut().enumerate() {
                let c = pad + 2 * x;
                let s = &src[c - 2..c + 3];
                *o = K[0] * (s[0] + s[4]) + K[1] * (s[1] + s[3]) + K[2] * s[2];
            }
        }
        let mut coarse = vec![0.0_f32; cw * ch];
        for (y, out) in coarse.chunks_exact_mut(cw).enumerate() {
            let r = 2 * y + 2; // tmp row of fine row 2y
            let t0 = &tmp[(r - 2) * cw..(r - 1) * cw];
            let t1 = &tmp[(r - 1) * cw..r * cw];
            let t2 = &tmp[r * cw..(r + 1) * cw];
            let t3 = &tmp[(r + 1) * cw..(r + 2) * cw];
            let t4 = &tmp[(r + 2) * cw..(r + 3) * cw];
            for x in 0..cw {
                out[x] = K[0] * (t0[x] + t4[x]) + K[1] * (t1[x] + t3[x]) + K[2] * t2[x];
            }
        }
        Self::from_samples(&coarse, cw, ch, pad)
    }

    /// Spatial gradients `(∂x, ∂y)` of this level, on the same padded layout
    /// (zero on the outermost ring of the padding).
    pub fn gradients(&self, kind: Gradient) -> (Level, Level) {
        let (stride, rows) = (self.stride, self.data.len() / self.stride);
        let mut gx = vec![0.0_f32; self.data.len()];
        let mut gy = vec![0.0_f32; self.data.len()];
        let d = &self.data;
        for y in 1..rows - 1 {
            let up = &d[(y - 1) * stride..y * stride];
            let mid = &d[y * stride..(y + 1) * stride];
            let down = &d[(y + 1) * stride..(y + 2) * stride];
            let ox = &mut gx[y * stride..(y + 1) * stride];
            let oy = &mut gy[y * stride..(y + 1) * stride];
            match kind {
                Gradient::Central => {
                    for x in 1..stride - 1 {
                        ox[x] = 0.5 * (mid[x + 1] - mid[x - 1]);
                        oy[x] = 0.5 * (down[x] - up[x]);
                    }
                }
                Gradient::Scharr => {
                    const A: f32 = 3.0 / 32.0;
                    const B: f32 = 10.0 / 32.0;
                    for x in 1..stride - 1 {
                        ox[x] = A * (up[x + 1] - up[x - 1] + down[x + 1] - down[x - 1])
                            + B * (mid[x + 1] - mid[x - 1]);
                        oy[x] = A * (down[x - 1] - up[x - 1] + down[x + 1] - up[x + 1])
                            + B * (down[x] - up[x]);
                    }
                }
            }
        }
        let like = |data| Level {
            width: self.width,
            height: self.height,
            pad: self.pad,
            stride,
            data,
        };
        (like(gx), like(gy))
    }
}

/// A pyramid, finest level first.
pub(crate) fn pyramid(base: Level, levels: usize) -> Vec<Level> {
    let mut out = Vec::with_capacity(levels);
    out.push(base);
    while out.len() < levels {
        let next = out[out.len() - 1].downsample();
        out.push(next);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn padding_replicates_the_border() {
        let samples: Vec<f32> = (0..12).map(|v| v as f32).collect();
        let level = Level::from_samples(&samples, 4, 3, 2);
        assert_eq!(level.data[level.index(-2, -2)], 0.0);
        assert_eq!(level.data[level.index(5, -1)], 3.0);
        assert_eq!(level.data[level.index(-1, 4)], 8.0);
        assert_eq!(level.data[level.index(5, 4)], 11.0);
        assert_eq!(level.data[level.index(2, 1)], 6.0);
    }

    #[test]
    fn downsampling_matches_a_naive_clamped_blur() {
        let (w, h) = (9, 7);
        let samples: Vec<f32> = (0..w * h).map(|v| ((v * 37) % 11) as f32).collect();
        let coarse = Level::from_samples(&samples, w, h, 3).downsample();
        assert_eq!((coarse.width, coarse.height), (5, 4));
        let k = [1.0, 4.0, 6.0, 4.0, 1.0];
        let at = |x: isize, y: isize| {
            let x = x.clamp(0, w as isize - 1) as usize;
            let y = y.clamp(0, h as isize - 1) as usize;
            f64::from(samples[y * w + x])
        };
        for cy in 0..4 {
            for cx in 0..5 {
                let mut sum = 0.0;
                for (j, kj) in k.iter().enumerate() {
                    for (i, ki) in k.iter().enumerate() {
                        sum += ki * kj * at(2 * cx + i as isize - 2, 2 * cy + j as isize - 2);
                    }
                }
                let got = f64::from(coarse.data[coarse.index(cx, cy)]);
                assert!(
                    (got - sum / 256.0).abs() < 1e-5,
                    "({cx}, {cy}): {got} vs {}",
                    sum / 256.0
                );
            }
        }
    }

    #[test]
    fn gradients_of_a_ramp_are_its_slope() {
        let (w, h) = (8, 6);
        let samples: Vec<f32> = (0..w * h)
            .map(|i| 0.5 * (i % w) as f32 - 0.25 * (i / w) as f32)
            .collect();
        let level = Level::from_samples(&samples, w, h, 2);
        for kind in [Gradient::Central, Gradient::Scharr] {
            let (gx, gy) = level.gradients(kind);
            for y in 1..h as isize - 1 {
                for x in 1..w as isize - 1 {
                    assert!((gx.data[level.index(x, y)] - 0.5).abs() < 1e-6);
                    assert!((gy.data[level.index(x, y)] + 0.25).abs() < 1e-6);
                }
            }
        }
    }
}
