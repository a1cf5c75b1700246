//! Overlap-normalised cross-correlation (masked NCC, Padfield 2012): the
//! zero-mean normalised correlation of the two images **over their common
//! part only**, at every integer shift, by one FFT correlation and
//! summed-area tables.
//!
//! Phase correlation weighs every frequency alike and needs an apodisation
//! window; a shift of a third of the side then moves the common content into
//! the window's taper, and the peak drowns (measured on the Brighton Beach
//! consecutive frames: 105 px of 281, peak-to-sidelobe ratios 4–5, the noise
//! level). The overlap NCC has no window: at shift `d` it correlates exactly
//! the pixels the two images share, mean and variance of each taken over that
//! rectangle,
//!
//! `r(d) = (Σ f·g − Σf·Σg/n) / √((Σf² − (Σf)²/n)·(Σg² − (Σg)²/n))`,
//!
//! `n` the overlap's pixel count, `f` the reference and `g` the live image
//! shifted by `d`. `Σ f·g` for all shifts is one zero-padded FFT correlation;
//! the other sums are summed-area-table lookups (the images are whole
//! rectangles, so the masks of Padfield's general method are not needed).
//! Shifts whose overlap is below a fraction of the image are not searched:
//! small overlaps correlate highly by chance.
//!
//! Not (yet) a stage of `motion_model::GlobalEccAligner`. Tried there as a
//! last start, after every other start's refinement was not `Ok` (a
//! temporary change, measured with `cargo xtask align-real --only default:`
//! on 2026-12-15): no refinement from it became `Ok`, so the table did not
//! move. The forest pairs whose shift it finds (frames 19→20 to 22→23)
//! correlate at only |ρ| 0.13–0.24 on the gradient plane even at the SIFT
//! warp, below the 0.3 gate: canopy and ground move differently (parallax),
//! and one affine fits neither. Kept as the only `Ok` candidate it changes
//! nothing; kept whenever its `|ρ|` is higher, it brought the flagged forest
//! estimates from 110–142 px to 2–15 px off but made four flagged cross-band
//! and cross-resolution estimates worse. Either way it costs one more
//! correlation and up to three refinements on every failing call (every
//! step of a navigation flight that stays unreliable).

use crate::GlobalError;
use crate::fft2::{Fft2, Planners, fast_len};
use crate::prepare::mean;
use realfft::num_complex::Complex32;

/// Default [`crate::GlobalAligner::overlap_candidates`] minimum overlap:
/// a quarter of the image (a shift of half the side on both axes).
pub const DEFAULT_MIN_OVERLAP: f64 = 0.25;

/// A translation found by the overlap-normalised correlation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OverlapEstimate {
    /// `(tx, ty)`, source pixels: the reference point `x` lies at `x + t` in
    /// the live image.
    pub translation: [f64; 2],
    /// The zero-mean normalised correlation over the overlap at the (integer)
    /// peak, in `[−1, 1]`; negative for inverted contrast.
    pub ncc: f64,
    /// The overlap's share of the image area at the peak, in `(0, 1]`.
    pub overlap: f64,
}

/// Buffers of one working size.
pub(crate) struct OverlapWork {
    ww: usize,
    wh: usize,
    fft: Fft2,
    padded: Vec<f32>,
    spec_reference: Vec<Complex32>,
    spec_live: Vec<Complex32>,
    product: Vec<f32>,
    /// Summed-area tables, `(ww + 1) × (wh + 1)`, of the reference's
    /// `f` and `f²`.
    sat_reference: [Vec<f64>; 2],
    /// The same of the live image's `g` and `g²`.
    sat_live: [Vec<f64>; 2],
    /// `r(d)` on the `(2ww − 1) × (2wh − 1)` grid of shifts, `NaN` where not
    /// searched.
    surface: Vec<f64>,
}

impl OverlapWork {
    pub(crate) fn new(planners: &mut Planners, ww: usize, wh: usize) -> Self {
        let (nx, ny) = (fast_len(2 * ww - 1), fast_len(2 * wh - 1));
        let fft = Fft2::new(planners, nx, ny);
        let zero = Complex32::new(0.0, 0.0);
        let sat_len = (ww + 1) * (wh + 1);
        Self {
            ww,
            wh,
            padded: vec![0.0; nx * ny],
            spec_reference: vec![zero; fft.spectrum_len()],
            spec_live: vec![zero; fft.spectrum_len()],
            product: vec![0.0; nx * ny],
            sat_reference: std::array::from_fn(|_| vec![0.0; sat_len]),
            sat_live: std::array::from_fn(|_| vec![0.0; sat_len]),
            surface: vec![f64::NAN; (2 * ww - 1) * (2 * wh - 1)],
            fft,
        }
    }

    /// `r(d)` on the `(2ww − 1) × (2wh − 1)` grid of shifts `d = (i − ww +
    /// 1, j − wh + 1)`, `NaN` where not searched.
    #[cfg(test)]
    pub(crate) fn surface_for_tests(&self) -> &[f64] {
        &self.surface
    }

    pub(crate) fn fits(&self, ww: usize, wh: usize) -> bool {
        self.ww == ww && self.wh == wh
    }

    /// Fill `surface` with `r(d)` for the `ww × wh` working images `f`
    /// (reference) and `g` (live), at every shift whose overlap is at least
    /// `min_overlap` of the area.
    pub(crate) fn correlate(
        &mut self,
        f: &[f32],
        g: &[f32],
        min_overlap: f64,
    ) -> Result<(), GlobalError> {
        let (ww, wh) = (self.ww, self.wh);
        let (nx, ny) = (self.fft.nx(), self.fft.ny());
        // Means removed first: the correlation then carries no large
        // constant that the per-overlap means would have to cancel.
        let (mf, mg) = (mean(f), mean(g));
        for (image, m, spectrum, tables) in [
            (f, mf, &mut self.spec_reference, &mut self.sat_reference),
            (g, mg, &mut self.spec_live, &mut self.sat_live),
        ] {
            self.padded.fill(0.0);
            for (y, row) in image.chunks_exact(ww).take(wh).enumerate() {
                for (o, v) in self.padded[y * nx..y * nx + ww].iter_mut().zip(row) {
                    *o = v - m;
                }
            }
            summed_area(&self.padded, nx, ww, wh, tables);
            self.fft.forward(&self.padded, wh, spectrum)?;
        }
        // conj(F)·G → c(d) = Σ_x f(x)·g(x + d), d circular
        for (a, b) in self.spec_reference.iter_mut().zip(&self.spec_live) {
            *a = a.conj() * b;
        }
        self.fft
            .inverse(&mut self.spec_reference, &mut self.product)?;

        let area = (ww * wh) as f64;
        let ([sat_f, sat_ff], [sat_g, sat_gg]) = (&self.sat_reference, &self.sat_live);
        let side = ww + 1;
        let rect = |t: &[f64], x0: usize, y0: usize, x1: usize, y1: usize| {
            t[y1 * side + x1] - t[y0 * side + x1] - t[y1 * side + x0] + t[y0 * side + x0]
        };
        let (sw, sh) = (2 * ww - 1, 2 * wh - 1);
        for j in 0..sh {
            let dy = j as i64 - (wh as i64 - 1);
            let oy = wh - dy.unsigned_abs() as usize;
            // reference rows [ry0, ry0 + oy), live rows [ly0, ly0 + oy)
            let (ry0, ly0) = if dy >= 0 {
                (0, dy as usize)
            } else {
                ((-dy) as usize, 0)
            };
            for i in 0..sw {
                let dx = i as i64 - (ww as i64 - 1);
                let ox = ww - dx.unsigned_abs() as usize;
                let n = (ox * oy) as f64;
                let cell = &mut self.surface[j * sw + i];
                if n < min_overlap * area || ox < 2 || oy < 2 {
                    *cell = f64::NAN;
                    continue;
                }
                let (rx0, lx0) = if dx >= 0 {
                    (0, dx as usize)
                } else {
                    ((-dx) as usize, 0)
                };
                let sf = rect(sat_f, rx0, ry0, rx0 + ox, ry0 + oy);
                let sff = rect(sat_ff, rx0, ry0, rx0 + ox, ry0 + oy);
                let sg = rect(sat_g, lx0, ly0, lx0 + ox, ly0 + oy);
                let sgg = rect(sat_gg, lx0, ly0, lx0 + ox, ly0 + oy);
                let (px, py) = (
                    dx.rem_euclid(nx as i64) as usize,
                    dy.rem_euclid(ny as i64) as usize,
                );
                let c = f64::from(self.product[py * nx + px]);
                let var_f = sff - sf * sf / n;
                let var_g = sgg - sg * sg / n;
                let denominator = (var_f * var_g).sqrt();
                // a flat overlap (or one at the f32 noise of the FFT) has no
                // correlation to speak of
                *cell = if denominator.is_finite()
                    && denominator > 1e-9 * (sff * sgg).sqrt().max(1e-30)
                {
                    ((c - sf * sg / n) / denominator).clamp(-1.0, 1.0)
                } else {
                    0.0
                };
            }
        }
        Ok(())
    }

    /// Up to `count` distinct extremes of `|r|` (each at least
    /// `exclusion` shifts from a stronger one, per axis), strongest first:
    /// `(dx, dy)` in working pixels with a parabolic sub-pixel step, the
    /// signed `r` and the overlap share.
    pub(crate) fn peaks(&self, count: usize, exclusion: usize) -> Vec<([f64; 2], f64, f64)> {
        let (ww, wh) = (self.ww, self.wh);
        let (sw, sh) = (2 * ww - 1, 2 * wh - 1);
        let mut taken: Vec<(usize, usize)> = Vec::with_capacity(count);
        let mut out = Vec::with_capacity(count);
        for _ in 0..count {
            let mut best: Option<(usize, usize, f64)> = None;
            for j in 0..sh {
                for i in 0..sw {
                    let value = self.surface[j * sw + i];
                    if !value.is_finite()
                        || taken.iter().any(|&(ti, tj)| {
                            ti.abs_diff(i) <= exclusion && tj.abs_diff(j) <= exclusion
                        })
                    {
                        continue;
                    }
                    if best.is_none_or(|(_, _, b)| value.abs() > b.abs()) {
                        best = Some((i, j, value));
                    }
                }
            }
            let Some((i, j, value)) = best else { break };
            if value == 0.0 {
                break;
            }
            taken.push((i, j));
            let sign = value.signum();
            let at = |i: Option<usize>, j: Option<usize>| -> Option<f64> {
                let (i, j) = (i?, j?);
                (i < sw && j < sh)
                    .then(|| self.surface[j * sw + i])
                    .filter(|v| v.is_finite())
                    .map(|v| sign * v)
            };
            let centre = sign * value;
            let step = |left: Option<f64>, right: Option<f64>| match (left, right) {
                (Some(l), Some(r)) => crate::correlate::parabola(l, centre, r),
                _ => 0.0,
            };
            let fx = step(at(i.checked_sub(1), Some(j)), at(Some(i + 1), Some(j)));
            let fy = step(at(Some(i), j.checked_sub(1)), at(Some(i), Some(j + 1)));
            let dx = i as f64 - (ww as f64 - 1.0) + fx;
            let dy = j as f64 - (wh as f64 - 1.0) + fy;
            let overlap = ((ww - (i as i64 - (ww as i64 - 1)).unsigned_abs() as usize)
                * (wh - (j as i64 - (wh as i64 - 1)).unsigned_abs() as usize))
                as f64
                / (ww * wh) as f64;
            out.push(([dx, dy], value, overlap));
        }
        out
    }
}

/// Summed-area tables of `v` and `v²` over the top-left `w × h` of the
/// `stride`-wide `image` (`(w + 1) × (h + 1)`, a zero first row and column).
fn summed_area(image: &[f32], stride: usize, w: usize, h: usize, tables: &mut [Vec<f64>; 2]) {
    let side = w + 1;
    let [s, q] = tables;
    s[..side].fill(0.0);
    q[..side].fill(0.0);
    for y in 0..h {
        let (mut row_s, mut row_q) = (0.0f64, 0.0f64);
        s[(y + 1) * side] = 0.0;
        q[(y + 1) * side] = 0.0;
        for x in 0..w {
            let v = f64::from(image[y * stride + x]);
            row_s += v;
            row_q += v * v;
            s[(y + 1) * side + x + 1] = s[y * side + x + 1] + row_s;
            q[(y + 1) * side + x + 1] = q[y * side + x + 1] + row_q;
        }
    }
}
