//! The doubled-angle gradient-orientation planes: two channels for
//! registering images of **different bands, resolutions or sensors**, where
//! an edge keeps its direction but not its contrast, nor even its sign.
//!
//! With Scharr gradients `(gx, gy)` (kernel `[3 10 3]ᵀ·[−1 0 1] / 32`, no
//! pre-blur, the border reflected without repeating the edge sample),
//!
//! ```text
//! C1(p) = (gx² − gy²) / E(p),   C2(p) = 2·gx·gy / E(p),
//! E(p)  = mean_B(p)(|∇I|²) + ε,  ε = ORIENTATION_FLOOR_REL · mean(|∇I|²)
//! ```
//!
//! (`B(p)` the `(2r + 1)²` box around `p` clipped to the image): the complex
//! number `C1 + i·C2 = (gx + i·gy)² / E` has the gradient's **doubled**
//! angle, so an edge and its inversion (`∇I → −∇I`) give the same value, and
//! its length is the local gradient energy relative to its neighbourhood
//! (`|C| = |∇I|² / E`). A rotation of the image by `θ` turns the pair by
//! `2θ`: an estimator that warps the live channels by a rotation `θ` must
//! turn them back by `−2θ` (motion-model's multi-channel ECC does).
//!
//! Computed in `f32` (the box means' sums in `f64`) in two sweeps over the
//! rows, compiled for the instruction set found at run time: within
//! `64·2⁻²⁴·(1 + M/√E)·(1 + |C|)` of the `f64` definition (`M` the image's
//! largest `|I|`; about `4e-6·(1 + |C|)` for an image in `[0, 1]` with its
//! local gradients near `M`), about 1.8 M instructions per 256² image.
//!
//! Measured by the numpy prototype `xtask/scripts/orientation_ecc.py`
//! (radius 7 best of 3, 5, 7, 10, 15) on the real pairs of `cargo xtask
//! align-real`: ECC on these two channels from the identity fails on 0
//! cross-band and 0 cross-resolution cases where the gradient magnitude
//! fails on 5 and 8.
//!
//! # Examples
//!
//! ```
//! use entropy_image::{GradientOrientation, plane_from_vec};
//! let (w, h) = (32u32, 24u32);
//! let ramp = plane_from_vec(w, h, (0..w * h).map(|k| ((k % w) as f32 * 0.3).sin()).collect())?;
//! let inverted = plane_from_vec(w, h, ramp.as_raw().iter().map(|v| 2.0 - 3.0 * v).collect())?;
//! let planes = GradientOrientation::defaults();
//! let (a, b) = (planes.channels(&ramp)?, planes.channels(&inverted)?);
//! // a gain of −3 and an offset change nothing
//! for k in 0..2 {
//!     for (x, y) in a[k].plane.as_raw().iter().zip(b[k].plane.as_raw()) {
//!         assert!((x - y).abs() < 1e-3);
//!     }
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::gradient::{PREFIX_CHAINS, checked_gradient_input, prefix_sums};
use crate::{EntropyError, Mapped, PixelMap, Plane};

/// Default [`GradientOrientation::radius`] (the prototype's best; see the
/// module docs).
pub const DEFAULT_ORIENTATION_RADIUS: usize = 7;

/// `ε` of the normalisation relative to the image's mean `|∇I|²`.
pub const ORIENTATION_FLOOR_REL: f64 = 1e-3;

/// The doubled-angle orientation planes (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct GradientOrientation {
    /// Half-side of the normalisation box, pixels.
    pub radius: usize,
}

impl GradientOrientation {
    /// Radius [`DEFAULT_ORIENTATION_RADIUS`].
    #[must_use]
    pub fn defaults() -> Self {
        Self {
            radius: DEFAULT_ORIENTATION_RADIUS,
        }
    }

    /// The two channels `[C1, C2]` of `src`, each on the source's pixel grid.
    ///
    /// # Errors
    /// An empty or non-finite image, a zero radius.
    pub fn channels(&self, src: &Plane) -> Result<[Mapped; 2], EntropyError> {
        let (w, h) = checked_gradient_input(src, self.radius)?;
        let (c1, c2) = orientation_channels(src.as_raw(), w, h, self.radius);
        let map = PixelMap::identity(src.width(), src.height());
        let plane = |data: Vec<f32>| {
            Plane::from_raw(src.width(), src.height(), data).ok_or(EntropyError::SizeMismatch {
                expected: w * h,
                actual: 0,
            })
        };
        Ok([
            Mapped {
                plane: plane(c1)?,
                map,
            },
            Mapped {
                plane: plane(c2)?,
                map,
            },
        ])
    }
}

impl Default for GradientOrientation {
    fn default() -> Self {
        Self::defaults()
    }
}

/// `(3·a + 10·b + 3·c)`, the Scharr smoothing taps, in `f32` (the order
/// of the naive sum).
#[inline(always)]
fn smooth3(a: f32, b: f32, c: f32) -> f32 {
    3.0 * a + 10.0 * b + 3.0 * c
}

/// The horizontal pass of row `row` (`w ≥ 1` samples): `diff[j] = I[j+1] −
/// I[j−1]` and `smooth[j] = 3·I[j−1] + 10·I[j] + 3·I[j+1]`, the ends
/// reflected without repeating the edge sample (`I[−1] = I[1]`, `I[w] =
/// I[w−2]`; a single sample reflects onto itself). The interior columns by
/// slices, without a branch.
#[inline(always)]
fn horizontal_row(row: &[f32], diff: &mut [f32], smooth: &mut [f32]) {
    let w = row.len();
    if w == 1 {
        diff[0] = 0.0;
        smooth[0] = smooth3(row[0], row[0], row[0]);
        return;
    }
    diff[0] = 0.0;
    smooth[0] = smooth3(row[1], row[0], row[1]);
    diff[w - 1] = 0.0;
    smooth[w - 1] = smooth3(row[w - 2], row[w - 1], row[w - 2]);
    for (((d, s), (&l, &c)), &r) in diff[1..w - 1]
        .iter_mut()
        .zip(&mut smooth[1..w - 1])
        .zip(row[..w - 2].iter().zip(&row[1..w - 1]))
        .zip(&row[2..])
    {
        *d = r - l;
        *s = smooth3(l, c, r);
    }
}

/// `1/32`, the Scharr kernel's normalisation (a power of two: multiplying
/// by it is the division, exactly).
const SCHARR_SCALE: f32 = 1.0 / 32.0;

/// The vertical pass of one row: `gx = (3·d_up + 10·d + 3·d_down)/32`,
/// `gy = (s_down − s_up)/32` appended to `gx`, `gy`, and `|∇I|² = gx² +
/// gy²` to `energy` (all `f32`; each a loop over slices, the planes never
/// zeroed first); the total of the row's energies in `f64`.
#[inline(always)]
fn vertical_row(
    [d_up, d, d_down]: [&[f32]; 3],
    [s_up, s_down]: [&[f32]; 2],
    gx: &mut Vec<f32>,
    gy: &mut Vec<f32>,
    energy: &mut Vec<f32>,
) -> f64 {
    let start = gx.len();
    gx.extend(
        d_up.iter()
            .zip(d)
            .zip(d_down)
            .map(|((&du, &dc), &dd)| smooth3(du, dc, dd) * SCHARR_SCALE),
    );
    gy.extend(
        s_up.iter()
            .zip(s_down)
            .map(|(&su, &sd)| (sd - su) * SCHARR_SCALE),
    );
    energy.extend(
        gx[start..]
            .iter()
            .zip(&gy[start..])
            .map(|(&x, &y)| x * x + y * y),
    );
    // the row's total in PREFIX_CHAINS running sums (the floor's mean)
    let mut chains = [0.0_f64; PREFIX_CHAINS];
    let (blocks, tail) = energy[start..].as_chunks::<PREFIX_CHAINS>();
    for block in blocks {
        for (c, v) in chains.iter_mut().zip(block) {
            *c += f64::from(*v);
        }
    }
    for (c, v) in chains.iter_mut().zip(tail) {
        *c += f64::from(*v);
    }
    (chains[0] + chains[1]) + (chains[2] + chains[3])
}

/// Row `k` reflected into `0..n` without repeating the edge (`−1 → 1`,
/// `n → n − 2`; one row reflects onto itself), for `k` in `−1..=n`.
fn reflect_row(k: isize, n: usize) -> usize {
    if n == 1 {
        0
    } else if k < 0 {
        1
    } else if k as usize >= n {
        n - 2
    } else {
        k as usize
    }
}

/// `C1`, `C2` of the module docs (see [`orientation_sweep`]), compiled for
/// the instruction set dispatched at run time (`pulp`; AVX2 on x86-64 where
/// present): the same `f32` and `f64` operations in the same order as on
/// the baseline target (never fused nor reordered; `f32` division is
/// correctly rounded on every set), so the same bits (property test
/// `dispatched_sweep_equals_the_baseline_one_bit_for_bit`).
fn orientation_channels(d: &[f32], w: usize, h: usize, r: usize) -> (Vec<f32>, Vec<f32>) {
    pulp::Arch::new().dispatch(Sweep { d, w, h, r })
}

/// [`orientation_channels`]' arguments, as the `pulp` operation whose body
/// ([`orientation_sweep`], inlined) is compiled for the dispatched set.
struct Sweep<'a> {
    d: &'a [f32],
    w: usize,
    h: usize,
    r: usize,
}

impl pulp::WithSimd for Sweep<'_> {
    type Output = (Vec<f32>, Vec<f32>);

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Self::Output {
        orientation_sweep(self.d, self.w, self.h, self.r)
    }
}

/// The body of [`orientation_channels`] in two sweeps over the rows, every
/// buffer written before it is read (none zeroed first):
///
/// 1. the separable Scharr gradients in `f32`: per source row its
///    horizontal pass once (a ring of three rows), per output row the
///    vertical pass, `gx` and `gy` appended to the two output planes and
///    `|∇I|²` to an energy plane, the total in `f64` (the floor);
/// 2. the clipped box sums of `|∇I|²` by column sums over a sliding window
///    of rows and a row prefix (both `f64`: every term an `f32`, so the
///    running sums lose at most `~h·2⁻⁵³` of the largest column sum, far
///    below `f32`; see the tests' bound), the box mean plus the floor in
///    `f64` rounded once to `f32`, its reciprocal once per pixel, then `C1 =
///    (gx² − gy²)·(1/E)` and `C2 = (2·gx·gy)·(1/E)` in `f32` over the
///    gradients in place. A zero or non-finite `1/E` gives zeros.
///
/// Against the `f64` definition every value is within `64·2⁻²⁴·(1 +
/// M/√E)·(1 + |C|)` (`M` the image's largest `|I|`, `E` the pixel's
/// normalisation, `|C|` its length; the bound derived beside the tests'
/// `F32_TOLERANCE`, property test `channels_match_the_naive_definition`).
#[inline(always)]
fn orientation_sweep(d: &[f32], w: usize, h: usize, r: usize) -> (Vec<f32>, Vec<f32>) {
    // appended row by row below (not zeroed first)
    let mut c1 = Vec::with_capacity(w * h);
    let mut c2 = Vec::with_capacity(w * h);
    let mut energy = Vec::with_capacity(w * h);
    // the horizontal pass of source rows k, k + 1, k + 2 in slots k % 3
    let mut diff = vec![0.0_f32; 3 * w];
    let mut smooth = vec![0.0_f32; 3 * w];
    let mut done = 0;
    let mut total = 0.0_f64;
    for i in 0..h {
        let (up, down) = (
            reflect_row(i as isize - 1, h),
            reflect_row(i as isize + 1, h),
        );
        while done <= down {
            let slot = (done % 3) * w;
            horizontal_row(
                &d[done * w..(done + 1) * w],
                &mut diff[slot..slot + w],
                &mut smooth[slot..slot + w],
            );
            done += 1;
        }
        let row = |k: usize| (k % 3) * w..(k % 3 + 1) * w;
        total += vertical_row(
            [&diff[row(up)], &diff[row(i)], &diff[row(down)]],
            [&smooth[row(up)], &smooth[row(down)]],
            &mut c1,
            &mut c2,
            &mut energy,
        );
    }
    let floor = ORIENTATION_FLOOR_REL * total / (w * h) as f64;
    box_normalise(&energy, w, h, r, floor, &mut c1, &mut c2);
    (c1, c2)
}

/// Sweep 2 of [`orientation_sweep`]: `gx`, `gy` (in `c1`, `c2`) turned into
/// `C1`, `C2` by the clipped box means of `energy`.
#[inline(always)]
fn box_normalise(
    energy: &[f32],
    w: usize,
    h: usize,
    r: usize,
    floor: f64,
    c1: &mut [f32],
    c2: &mut [f32],
) {
    let mut column = vec![0.0_f64; w];
    let mut prefix = vec![0.0_f64; w + 1];
    let mut reciprocal = vec![0.0_f32; w];
    let add_row = |column: &mut [f64], k: usize| {
        for (c, v) in column.iter_mut().zip(&energy[k * w..(k + 1) * w]) {
            *c += f64::from(*v);
        }
    };
    let remove_row = |column: &mut [f64], k: usize| {
        for (c, v) in column.iter_mut().zip(&energy[k * w..(k + 1) * w]) {
            *c -= f64::from(*v);
        }
    };
    for k in 0..r.min(h) {
        add_row(&mut column, k);
    }
    // the clipped box's column counts: the same for every row
    let counts: Vec<f64> = (0..w)
        .map(|j| ((j + r + 1).min(w) - j.saturating_sub(r)) as f64)
        .collect();
    // the reciprocal of each box's area, recomputed when the row count changes
    let mut inverse_area = vec![0.0_f64; w];
    let mut area_rows = 0.0;
    let inner = if w > 2 * r { r..w - r } else { w..w };
    for i in 0..h {
        if i + r < h {
            add_row(&mut column, i + r);
        }
        if i > r {
            remove_row(&mut column, i - r - 1);
        }
        let rows = ((i + r + 1).min(h) - i.saturating_sub(r)) as f64;
        if rows != area_rows {
            for (a, &count) in inverse_area.iter_mut().zip(&counts) {
                *a = 1.0 / (rows * count);
            }
            area_rows = rows;
        }
        prefix_sums(&column, &mut prefix);
        let to_reciprocal = |sum: f64, inverse: f64| {
            let e = ((sum * inverse).max(0.0) + floor) as f32;
            let q = 1.0 / e;
            if q.is_finite() { q } else { 0.0 }
        };
        // the clipped boxes near the sides, the rest by slices
        for j in (0..inner.start).chain(inner.end..w) {
            let (j0, j1) = (j.saturating_sub(r), (j + r + 1).min(w));
            reciprocal[j] = to_reciprocal(prefix[j1] - prefix[j0], inverse_area[j]);
        }
        if !inner.is_empty() {
            for (((q, hi), lo), &inverse) in reciprocal[inner.clone()]
                .iter_mut()
                .zip(&prefix[inner.start + r + 1..])
                .zip(&prefix[inner.start - r..])
                .zip(&inverse_area[inner.clone()])
            {
                *q = to_reciprocal(hi - lo, inverse);
            }
        }
        for ((x, y), &q) in c1[i * w..(i + 1) * w]
            .iter_mut()
            .zip(&mut c2[i * w..(i + 1) * w])
            .zip(&reciprocal)
        {
            let (gx, gy) = (*x, *y);
            *x = (gx * gx - gy * gy) * q;
            *y = (2.0 * gx * gy) * q;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Index `k` reflected into `0..n` without repeating the edge (`−1 →
    /// 1`, `n → n − 2`); a single sample reflects onto itself.
    fn reflect(k: isize, n: usize) -> usize {
        if n == 1 {
            return 0;
        }
        let n = n as isize;
        let mut k = k;
        if k < 0 {
            k = -k;
        }
        if k >= n {
            k = 2 * (n - 1) - k;
        }
        k.clamp(0, n - 1) as usize
    }

    /// The channels by the definition, in `f64`: per pixel the Scharr sums
    /// and the box mean by a loop over the clipped box; with each pixel's
    /// `E`.
    fn naive(d: &[f32], w: usize, h: usize, r: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let px = |i: isize, j: isize| f64::from(d[reflect(i, h) * w + reflect(j, w)]);
        let grad = |i: isize, j: isize| {
            let mut gx = 0.0;
            let mut gy = 0.0;
            for (t, wt) in [(-1_isize, 3.0), (0, 10.0), (1, 3.0)] {
                gx += wt * (px(i + t, j + 1) - px(i + t, j - 1));
                gy += wt * (px(i + 1, j + t) - px(i - 1, j + t));
            }
            (gx / 32.0, gy / 32.0)
        };
        let energy = |i: usize, j: usize| {
            let (x, y) = grad(i as isize, j as isize);
            x * x + y * y
        };
        let mut total = 0.0;
        for i in 0..h {
            for j in 0..w {
                total += energy(i, j);
            }
        }
        let floor = ORIENTATION_FLOOR_REL * total / (w * h) as f64;
        let mut c1 = vec![0.0; w * h];
        let mut c2 = vec![0.0; w * h];
        let mut es = vec![0.0; w * h];
        for i in 0..h {
            for j in 0..w {
                let mut s = 0.0;
                let mut n = 0.0;
                for a in i.saturating_sub(r)..(i + r + 1).min(h) {
                    for b in j.saturating_sub(r)..(j + r + 1).min(w) {
                        s += energy(a, b);
                        n += 1.0;
                    }
                }
                let e = s / n + floor;
                let (x, y) = grad(i as isize, j as isize);
                es[i * w + j] = e;
                if e > 0.0 {
                    c1[i * w + j] = (x * x - y * y) / e;
                    c2[i * w + j] = 2.0 * x * y / e;
                }
            }
        }
        (c1, c2, es)
    }

    /// `K·u` (`u = 2⁻²⁴`, the `f32` unit roundoff) of the `f32` channels'
    /// error bound against the `f64` definition,
    /// `|ΔC| ≤ F32_TOLERANCE·(1 + M/√E)·(1 + |C|)`, `M` the image's largest
    /// `|I|`, `E` the pixel's normalisation, `|C| = |∇I|²/E` its length.
    /// From the roundings: each Scharr gradient is within `~5·u·M` of its
    /// `f64` value, so `|∇I|²` within `~20·u·M·|∇I|`, the box mean
    /// (`f64` sums of those `f32` terms; the sliding sums' own drift is
    /// `~h·2⁻⁵³` of a column sum, negligible) within `20·u·M·√E + 3·u·E`,
    /// the reciprocal and the products `u` each: `|ΔC| ≤ u·(7·|C| +
    /// 20·(M/√E)·(|C| + √|C|))`, inside `40·u·(1 + M/√E)·(1 + |C|)`; `K = 64`
    /// leaves room for the terms rounded off.
    const F32_TOLERANCE: f64 = 64.0 / (1u64 << 24) as f64;

    /// `w × h` pseudo-random samples in `offset + gain·[0, 1)`, the first
    /// `steep_rows` rows with a steep texture (×1000) and the `flat_rows`
    /// after them flat: the sliding box sums there come from running sums
    /// that went far up and back down.
    fn samples(
        w: usize,
        h: usize,
        seed: u64,
        (offset, gain): (f32, f32),
        (steep_rows, flat_rows): (usize, usize),
    ) -> Vec<f32> {
        let mut state = seed | 1;
        (0..w * h)
            .map(|k| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let v = (state >> 40) as f32 / (1u64 << 24) as f32;
                let i = k / w;
                if i < steep_rows {
                    offset + 1000.0 * gain * v
                } else if i < steep_rows + flat_rows {
                    offset
                } else {
                    offset + gain * v
                }
            })
            .collect()
    }

    fn check_against_naive(d: &[f32], w: usize, h: usize, r: usize) -> Result<(), TestCaseError> {
        let (c1, c2) = orientation_channels(d, w, h, r);
        let (n1, n2, e) = naive(d, w, h, r);
        let m = d.iter().fold(0.0_f64, |m, v| m.max(f64::from(v.abs())));
        for k in 0..w * h {
            let length = n1[k].hypot(n2[k]);
            let scale = if e[k] > 0.0 {
                1.0 + m / e[k].sqrt()
            } else {
                1.0
            };
            let tol = F32_TOLERANCE * scale * (1.0 + length);
            prop_assert!(
                (f64::from(c1[k]) - n1[k]).abs() <= tol,
                "c1 {} {} at {} ({}×{}, r {}, tol {})",
                c1[k],
                n1[k],
                k,
                w,
                h,
                r,
                tol
            );
            prop_assert!(
                (f64::from(c2[k]) - n2[k]).abs() <= tol,
                "c2 {} {} at {} ({}×{}, r {}, tol {})",
                c2[k],
                n2[k],
                k,
                w,
                h,
                r,
                tol
            );
        }
        Ok(())
    }

    proptest! {
        #[test]
        fn channels_match_the_naive_definition(
            w in 1usize..40, h in 1usize..40, r in 1usize..20,
            seed in any::<u64>(),
            offset in prop_oneof![Just(0.0_f32), -100.0_f32..100.0],
            gain in prop_oneof![Just(1.0_f32), 1e-3_f32..10.0],
            steep_rows in 0usize..8, flat_rows in 0usize..12,
        ) {
            let d = samples(w, h, seed, (offset, gain), (steep_rows, flat_rows));
            check_against_naive(&d, w, h, r)?;
        }

        /// The tiny images: one pixel, one or two rows or columns, boxes
        /// larger than the image.
        #[test]
        fn tiny_images_match_the_naive_definition(
            w in 1usize..4, h in 1usize..12, r in 1usize..12,
            transpose in any::<bool>(), seed in any::<u64>(),
        ) {
            let (w, h) = if transpose { (h, w) } else { (w, h) };
            let d = samples(w, h, seed, (0.0, 1.0), (0, 0));
            check_against_naive(&d, w, h, r)?;
        }

        /// The sweep compiled for the dispatched instruction set against
        /// the same code on the baseline target: the same planes, bit for
        /// bit.
        #[test]
        fn dispatched_sweep_equals_the_baseline_one_bit_for_bit(
            w in 1usize..90, h in 1usize..40, r in 1usize..20,
            seed in any::<u64>(),
        ) {
            let d = samples(w, h, seed, (0.5, 2.0), (0, 0));
            let got = orientation_channels(&d, w, h, r);
            let want = orientation_sweep(&d, w, h, r);
            for (g, n) in [(&got.0, &want.0), (&got.1, &want.1)] {
                prop_assert_eq!(g.len(), w * h);
                for (k, (a, b)) in g.iter().zip(n.iter()).enumerate() {
                    prop_assert_eq!(a.to_bits(), b.to_bits(), "pixel {} ({}×{}, r {})", k, w, h, r);
                }
            }
        }
    }

    #[test]
    fn flat_image_gives_zeros() {
        for (w, h) in [(1, 1), (1, 5), (5, 1), (9, 7)] {
            let d = vec![0.25_f32; w * h];
            let (c1, c2) = orientation_channels(&d, w, h, 3);
            assert!(c1.iter().chain(&c2).all(|v| *v == 0.0), "{w}×{h}");
        }
    }

    #[test]
    fn inversion_invariant_and_a_quarter_turn_negates() -> Result<(), EntropyError> {
        let (w, h) = (24usize, 24usize);
        let d: Vec<f32> = (0..w * h)
            .map(|k| ((k % w) as f32 * 0.5).sin() * ((k / w) as f32 * 0.3).cos())
            .collect();
        let img =
            Plane::from_raw(w as u32, h as u32, d.clone()).ok_or(EntropyError::EmptyImage {
                width: 0,
                height: 0,
            })?;
        let inv = Plane::from_raw(
            w as u32,
            h as u32,
            d.iter().map(|v| 1.0 - 2.0 * v).collect(),
        )
        .ok_or(EntropyError::EmptyImage {
            width: 0,
            height: 0,
        })?;
        // transpose: swaps gx and gy, so C1 → −C1 and C2 stays
        let tr = Plane::from_raw(
            w as u32,
            h as u32,
            (0..w * h).map(|k| d[(k % w) * w + k / w]).collect(),
        )
        .ok_or(EntropyError::EmptyImage {
            width: 0,
            height: 0,
        })?;
        let o = GradientOrientation::defaults();
        let (a, b, t) = (o.channels(&img)?, o.channels(&inv)?, o.channels(&tr)?);
        for k in 0..w * h {
            for c in 0..2 {
                assert!((a[c].plane.as_raw()[k] - b[c].plane.as_raw()[k]).abs() < 1e-4);
            }
            let kt = (k % w) * w + k / w;
            assert!((a[0].plane.as_raw()[k] + t[0].plane.as_raw()[kt]).abs() < 1e-4);
            assert!((a[1].plane.as_raw()[k] - t[1].plane.as_raw()[kt]).abs() < 1e-4);
        }
        Ok(())
    }

    #[test]
    fn zero_radius_and_empty_image_are_errors() {
        let img = Plane::new(8, 8);
        assert!(matches!(
            GradientOrientation { radius: 0 }.channels(&img),
            Err(EntropyError::ZeroRadius { .. })
        ));
        assert!(matches!(
            GradientOrientation::defaults().channels(&Plane::new(0, 3)),
            Err(EntropyError::EmptyImage { .. })
        ));
    }
}
