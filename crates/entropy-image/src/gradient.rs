//! The normalised gradient-magnitude plane: a plane for registering images
//! of **different sensors or bands**, where intensities are related by an
//! unknown, locally varying and even locally inverted mapping.
//!
//! `G(p) = |∇I(p)| / sqrt(mean_B(p)(|∇I|²) + ε)`, with `∇I` by central
//! differences (one-sided on the border), `B(p)` the `(2r + 1)²` box around
//! `p` clipped to the image, and `ε = GRADIENT_FLOOR_REL · mean(|∇I|²)` over
//! the whole image (so flat areas stay near 0 instead of amplifying noise).
//!
//! Why it works across sensors: an edge in one band is usually an edge in
//! the other, whatever its sign (near-infrared vs red over vegetation), so
//! `|∇I|` keeps the geometry and drops the sign; the division by the local
//! RMS removes a locally varying gain. It is a single plane with the source's
//! pixel grid ([`PixelMap::identity`]), so every direct estimator takes it.
//!
//! # Examples
//!
//! ```
//! use entropy_image::{GradientMagnitude, Par, PlaneTransform, plane_from_vec};
//! let (w, h) = (32u32, 24u32);
//! let ramp = plane_from_vec(w, h, (0..w * h).map(|k| ((k % w) as f32 * 0.3).sin()).collect())?;
//! let inverted = plane_from_vec(w, h, ramp.as_raw().iter().map(|v| 2.0 - 3.0 * v).collect())?;
//! let plane = GradientMagnitude::defaults();
//! let (a, b) = (plane.apply(&ramp, Par::Seq)?, plane.apply(&inverted, Par::Seq)?);
//! // a gain of −3 and an offset change nothing
//! for (x, y) in a.plane.as_raw().iter().zip(b.plane.as_raw()) {
//!     assert!((x - y).abs() < 1e-3);
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::{EntropyError, Mapped, Par, PixelMap, Plane, PlaneTransform, check_finite};

/// Default [`GradientMagnitude::radius`]: measured best of 3, 7, 15 and
/// global on the real cross-band and cross-sensor cases of `cargo xtask
/// align-real` (7 and 15 tie on cross-band; 15 has no false alarms across
/// sensors).
pub const DEFAULT_GRADIENT_RADIUS: usize = 15;

/// `ε` of the normalisation relative to the image's mean `|∇I|²`.
pub const GRADIENT_FLOOR_REL: f64 = 1e-3;

/// The normalised gradient-magnitude plane (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GradientMagnitude {
    /// Half-side of the normalisation box, pixels.
    pub radius: usize,
}

impl GradientMagnitude {
    /// Radius [`DEFAULT_GRADIENT_RADIUS`].
    #[must_use]
    pub fn defaults() -> Self {
        Self {
            radius: DEFAULT_GRADIENT_RADIUS,
        }
    }
}

impl Default for GradientMagnitude {
    fn default() -> Self {
        Self::defaults()
    }
}

impl PlaneTransform for GradientMagnitude {
    fn apply(&self, src: &Plane, _par: Par) -> Result<Mapped, EntropyError> {
        let (w, h) = checked_gradient_input(src, self.radius)?;
        let r = self.radius;
        let out = normalised_gradient(src.as_raw(), w, h, r);
        let plane =
            Plane::from_raw(src.width(), src.height(), out).ok_or(EntropyError::SizeMismatch {
                expected: w * h,
                actual: 0,
            })?;
        Ok(Mapped {
            plane,
            map: PixelMap::identity(src.width(), src.height()),
        })
    }

    fn name(&self) -> &'static str {
        "grad-mag"
    }
}

/// The checks of a gradient plane's input (this one's and
/// [`crate::GradientOrientation`]'s): a non-empty, finite image and a
/// non-zero radius; its width and height.
pub(crate) fn checked_gradient_input(
    src: &Plane,
    radius: usize,
) -> Result<(usize, usize), EntropyError> {
    let (w, h) = (src.width() as usize, src.height() as usize);
    if w == 0 || h == 0 {
        return Err(EntropyError::EmptyImage {
            width: src.width(),
            height: src.height(),
        });
    }
    if radius == 0 {
        return Err(EntropyError::ZeroRadius { radius });
    }
    check_finite(src)?;
    Ok((w, h))
}

/// `|∇I|²` of row `i` into `out` (`w` samples): central differences inside,
/// one-sided on the border, in `f32` (`gx·gx + gy·gy`, the naive order).
#[inline(always)]
fn squared_gradient_row(d: &[f32], w: usize, h: usize, i: usize, out: &mut [f32]) {
    let (iu, id) = (i.saturating_sub(1), (i + 1).min(h - 1));
    let sy = if id > iu { 1.0 / (id - iu) as f32 } else { 0.0 };
    let (row, up, down) = (
        &d[i * w..(i + 1) * w],
        &d[iu * w..(iu + 1) * w],
        &d[id * w..(id + 1) * w],
    );
    let at = |j: usize, gx: f32| {
        let gy = sy * (down[j] - up[j]);
        gx * gx + gy * gy
    };
    if w == 1 {
        out[0] = at(0, 0.0);
        return;
    }
    out[0] = at(0, row[1] - row[0]);
    out[w - 1] = at(w - 1, row[w - 1] - row[w - 2]);
    // interior: contiguous slices, which the compiler vectorises
    for ((((o, &l), &rr), &u), &dn) in out[1..w - 1]
        .iter_mut()
        .zip(&row[..w - 2])
        .zip(&row[2..])
        .zip(&up[1..w - 1])
        .zip(&down[1..w - 1])
    {
        let gx = 0.5 * (rr - l);
        let gy = sy * (dn - u);
        *o = gx * gx + gy * gy;
    }
}

/// Independent running sums of [`prefix_sums`] (so that the additions of a
/// row overlap instead of waiting for each other).
pub(crate) const PREFIX_CHAINS: usize = 4;

/// `prefix[j + 1] = Σ column[..=j]`, `prefix[0] = 0`: the row cut into
/// [`PREFIX_CHAINS`] segments summed side by side, then each segment offset by
/// the total before it (`f64`; the same value as a serial sum to a few ulps).
#[inline(always)]
pub(crate) fn prefix_sums(column: &[f64], prefix: &mut [f64]) {
    let w = column.len();
    prefix[0] = 0.0;
    let q = w / PREFIX_CHAINS;
    if q < 8 {
        let mut running = 0.0;
        for (p, c) in prefix[1..].iter_mut().zip(column) {
            running += c;
            *p = running;
        }
        return;
    }
    let body = &mut prefix[1..=w];
    let (s0, rest) = body.split_at_mut(q);
    let (s1, rest) = rest.split_at_mut(q);
    let (s2, s3) = rest.split_at_mut(q);
    let (c0, rest) = column.split_at(q);
    let (c1, rest) = rest.split_at(q);
    let (c2, c3) = rest.split_at(q);
    let mut r = [0.0_f64; PREFIX_CHAINS];
    for k in 0..q {
        r[0] += c0[k];
        s0[k] = r[0];
        r[1] += c1[k];
        s1[k] = r[1];
        r[2] += c2[k];
        s2[k] = r[2];
        r[3] += c3[k];
        s3[k] = r[3];
    }
    for (p, c) in s3[q..].iter_mut().zip(&c3[q..]) {
        r[3] += c;
        *p = r[3];
    }
    let mut offset = s0[q - 1];
    for segment in [s1, s2, s3] {
        for p in segment.iter_mut() {
            *p += offset;
        }
        offset = segment[segment.len() - 1];
    }
}

/// The plane of [`GradientMagnitude`] in `O(1)` per pixel: the squared
/// gradient once (`f32`, exactly the naive values), box sums of the clipped
/// `(2r + 1)²` windows by column sums over a sliding window of rows and a
/// row prefix (both `f64`, so a sum of up to millions of `f32` squares keeps
/// ~1e-12 relative precision), the box mean times its area's reciprocal plus
/// the floor in `f64`, rounded once to `f32`, and the ratio's square root in
/// `f32` (within 2 ulps of the `f64` ratio's, property test
/// `sweep_is_within_a_few_ulps_of_the_f64_ratio`). Agrees with the naive
/// integral-image form (kept in the tests) within a relative `1e-5` (the
/// property test's documented tolerance).
///
/// Compiled for the instruction set dispatched at run time (`pulp`; AVX2
/// on x86-64 where present) rather than the baseline target: the same
/// operations in the same order (the compiler never fuses nor reorders
/// them, and `f32` division and square root are correctly rounded on
/// every set), so the same bits at twice the width (property test
/// `dispatched_sweep_equals_the_baseline_one_bit_for_bit`).
fn normalised_gradient(d: &[f32], w: usize, h: usize, r: usize) -> Vec<f32> {
    pulp::Arch::new().dispatch(Sweep { d, w, h, r })
}

/// [`normalised_gradient`]'s arguments, as the `pulp` operation whose body
/// ([`sweep`], inlined) is compiled for the dispatched instruction set.
struct Sweep<'a> {
    d: &'a [f32],
    w: usize,
    h: usize,
    r: usize,
}

impl pulp::WithSimd for Sweep<'_> {
    type Output = Vec<f32>;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Vec<f32> {
        sweep(self.d, self.w, self.h, self.r)
    }
}

/// The body of [`normalised_gradient`] (on the baseline target when called
/// directly, as the tests' reference does).
#[inline(always)]
fn sweep(d: &[f32], w: usize, h: usize, r: usize) -> Vec<f32> {
    let mut squared = vec![0.0_f32; w * h];
    // the total in PREFIX_CHAINS running sums (the floor's mean)
    let mut chains = [0.0_f64; PREFIX_CHAINS];
    for (i, row) in squared.chunks_exact_mut(w).enumerate() {
        squared_gradient_row(d, w, h, i, row);
        let (blocks, tail) = row.as_chunks::<PREFIX_CHAINS>();
        for block in blocks {
            for (c, v) in chains.iter_mut().zip(block) {
                *c += f64::from(*v);
            }
        }
        for (c, v) in chains.iter_mut().zip(tail) {
            *c += f64::from(*v);
        }
    }
    let total = (chains[0] + chains[1]) + (chains[2] + chains[3]);
    let floor = GRADIENT_FLOOR_REL * total / (w * h) as f64;
    let mut column = vec![0.0_f64; w];
    let mut prefix = vec![0.0_f64; w + 1];
    let mut sums = vec![0.0_f64; w];
    // filled row by row below (not zeroed first)
    let mut out = Vec::with_capacity(w * h);
    let add_row = |column: &mut [f64], k: usize, sign: f64| {
        for (c, v) in column.iter_mut().zip(&squared[k * w..(k + 1) * w]) {
            *c += sign * f64::from(*v);
        }
    };
    for k in 0..r.min(h) {
        add_row(&mut column, k, 1.0);
    }
    // the clipped box's column counts: the same for every row
    let counts: Vec<f64> = (0..w)
        .map(|j| ((j + r + 1).min(w) - j.saturating_sub(r)) as f64)
        .collect();
    // the reciprocal of each box's area, recomputed when the row count changes
    let mut inverse_area = vec![0.0_f64; w];
    let mut area_rows = 0.0;
    for i in 0..h {
        if i + r < h {
            add_row(&mut column, i + r, 1.0);
        }
        if i > r {
            add_row(&mut column, i - r - 1, -1.0);
        }
        let rows = ((i + r + 1).min(h) - i.saturating_sub(r)) as f64;
        if rows != area_rows {
            for (a, &count) in inverse_area.iter_mut().zip(&counts) {
                *a = 1.0 / (rows * count);
            }
            area_rows = rows;
        }
        prefix_sums(&column, &mut prefix);
        // box sums: the clipped columns near the sides, the rest by slices
        let inner = if w > 2 * r { r..w - r } else { w..w };
        for j in (0..inner.start).chain(inner.end..w) {
            let (j0, j1) = (j.saturating_sub(r), (j + r + 1).min(w));
            sums[j] = prefix[j1] - prefix[j0];
        }
        if !inner.is_empty() {
            for ((q, hi), lo) in sums[inner.clone()]
                .iter_mut()
                .zip(&prefix[inner.start + r + 1..])
                .zip(&prefix[inner.start - r..])
            {
                *q = hi - lo;
            }
        }
        let row = &squared[i * w..(i + 1) * w];
        out.extend(
            row.iter()
                .zip(&sums)
                .zip(&inverse_area)
                .map(|((&s, &sum), &inverse)| {
                    let denominator = ((sum * inverse).max(0.0) + floor) as f32;
                    let value = (s / denominator).sqrt();
                    if value.is_finite() { value } else { 0.0 }
                }),
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::*;

    /// The naive form: per-pixel gradient, an `f64` integral image, one box
    /// query per pixel (the implementation before the `O(1)` sweep).
    fn naive(d: &[f32], w: usize, h: usize, r: usize) -> Vec<f32> {
        let mut squared = vec![0.0_f64; w * h];
        for i in 0..h {
            let (iu, id) = (i.saturating_sub(1), (i + 1).min(h - 1));
            let sy = if id > iu { 1.0 / (id - iu) as f32 } else { 0.0 };
            for j in 0..w {
                let (jl, jr) = (j.saturating_sub(1), (j + 1).min(w - 1));
                let sx = if jr > jl { 1.0 / (jr - jl) as f32 } else { 0.0 };
                let gx = sx * (d[i * w + jr] - d[i * w + jl]);
                let gy = sy * (d[id * w + j] - d[iu * w + j]);
                squared[i * w + j] = f64::from(gx * gx + gy * gy);
            }
        }
        let floor = GRADIENT_FLOOR_REL * squared.iter().sum::<f64>() / (w * h) as f64;
        let mut integral = vec![0.0_f64; (w + 1) * (h + 1)];
        for i in 0..h {
            let mut row = 0.0;
            for j in 0..w {
                row += squared[i * w + j];
                integral[(i + 1) * (w + 1) + j + 1] = integral[i * (w + 1) + j + 1] + row;
            }
        }
        let mut out = Vec::with_capacity(w * h);
        for i in 0..h {
            let (i0, i1) = (i.saturating_sub(r), (i + r + 1).min(h));
            for j in 0..w {
                let (j0, j1) = (j.saturating_sub(r), (j + r + 1).min(w));
                let sum = integral[i1 * (w + 1) + j1]
                    - integral[i0 * (w + 1) + j1]
                    - integral[i1 * (w + 1) + j0]
                    + integral[i0 * (w + 1) + j0];
                let mean = sum / ((i1 - i0) * (j1 - j0)) as f64;
                let value = squared[i * w + j].sqrt() / (mean.max(0.0) + floor).sqrt();
                out.push(if value.is_finite() { value as f32 } else { 0.0 });
            }
        }
        out
    }

    /// Relative tolerance of the sweep against [`naive`] (both are `f64`
    /// sums of the same `f32` squares, added in different orders).
    const TOLERANCE: f32 = 1e-5;

    proptest! {
        #[test]
        fn sweep_matches_the_naive_box_means(
            (w, h, data) in (1_usize..40, 1_usize..40).prop_flat_map(|(w, h)| {
                (Just(w), Just(h), proptest::collection::vec(-3.0_f32..3.0, w * h))
            }),
            r in 1_usize..20,
            flat_rows in 0_usize..10,
        ) {
            // some flat rows at the top, where the box means come from
            // running sums that went up and back down
            let mut data = data;
            for v in data.iter_mut().take(flat_rows.min(h) * w) {
                *v = 1.0;
            }
            let got = normalised_gradient(&data, w, h, r);
            let want = naive(&data, w, h, r);
            for (k, (g, n)) in got.iter().zip(&want).enumerate() {
                prop_assert!(
                    (g - n).abs() <= TOLERANCE * (1.0 + n.abs()),
                    "pixel {k}: {g} vs {n} ({w}×{h}, r {r})"
                );
            }
        }
    }

    /// Ulps (`2⁻²³` relative) by which [`normalised_gradient`] may differ
    /// from the square root of the `f64` ratio rounded once: the
    /// denominator's rounding to `f32`, the `f32` division's and the square
    /// root's (half an ulp each, the square root halving what it is given),
    /// the box sums' order.
    const F32_RATIO_ULPS: f32 = 2.0;

    proptest! {
        #[test]
        fn sweep_is_within_a_few_ulps_of_the_f64_ratio(
            (w, h, data) in (1_usize..70, 1_usize..40).prop_flat_map(|(w, h)| {
                (Just(w), Just(h), proptest::collection::vec(-3.0_f32..3.0, w * h))
            }),
            r in 1_usize..20,
        ) {
            let got = normalised_gradient(&data, w, h, r);
            let want = naive(&data, w, h, r);
            for (k, (g, n)) in got.iter().zip(&want).enumerate() {
                // ulps of the f64 ratio's f32 (the naive form's result)
                let ulp = f32::EPSILON * n.abs().max(f32::MIN_POSITIVE);
                prop_assert!(
                    (g - n).abs() <= F32_RATIO_ULPS * ulp,
                    "pixel {k}: {g} vs {n} ({w}×{h}, r {r})"
                );
            }
        }
    }

    proptest! {
        /// The sweep compiled for the dispatched instruction set against
        /// the same code on the baseline target: the same plane, bit for bit.
        #[test]
        fn dispatched_sweep_equals_the_baseline_one_bit_for_bit(
            (w, h, data) in (1_usize..90, 1_usize..40).prop_flat_map(|(w, h)| {
                (Just(w), Just(h), proptest::collection::vec(-3.0_f32..3.0, w * h))
            }),
            r in 1_usize..20,
        ) {
            let got = normalised_gradient(&data, w, h, r);
            let want = sweep(&data, w, h, r);
            prop_assert_eq!(got.len(), want.len());
            for (k, (g, n)) in got.iter().zip(&want).enumerate() {
                prop_assert_eq!(g.to_bits(), n.to_bits(), "pixel {} ({}×{}, r {})", k, w, h, r);
            }
        }
    }

    #[test]
    fn prefix_sums_are_the_serial_sums_to_a_few_ulps() {
        for w in [0_usize, 1, 7, 31, 32, 33, 100, 257] {
            let column: Vec<f64> = (0..w)
                .map(|j| ((j * 37 % 11) as f64).mul_add(0.3, 1.0))
                .collect();
            let mut prefix = vec![f64::NAN; w + 1];
            prefix_sums(&column, &mut prefix);
            let mut running = 0.0;
            assert_eq!(prefix[0], 0.0);
            for (j, c) in column.iter().enumerate() {
                running += c;
                assert!(
                    (prefix[j + 1] - running).abs() <= 1e-13 * running,
                    "{w}: {j}"
                );
            }
        }
    }

    #[test]
    fn zero_radius_and_empty_image_are_errors() {
        let plane = Plane::new(4, 4);
        assert!(matches!(
            GradientMagnitude { radius: 0 }.apply(&plane, Par::Seq),
            Err(EntropyError::ZeroRadius { radius: 0 })
        ));
        assert!(matches!(
            GradientMagnitude::defaults().apply(&Plane::new(0, 3), Par::Seq),
            Err(EntropyError::EmptyImage { .. })
        ));
    }

    #[test]
    fn flat_image_gives_zeros_and_a_step_a_ridge() -> Result<(), EntropyError> {
        let flat = GradientMagnitude::defaults().apply(&Plane::new(8, 8), Par::Seq)?;
        assert!(flat.plane.as_raw().iter().all(|v| *v == 0.0));
        let step = Plane::from_fn(16, 8, |x, _| [if x < 8 { 0.0 } else { 1.0 }].into());
        let g = GradientMagnitude { radius: 2 }.apply(&step, Par::Seq)?;
        let row: Vec<f32> = (0..16).map(|x| g.plane.get_pixel(x, 4).0[0]).collect();
        assert!(
            row[7] > 1.0 && row[8] > 1.0 && row[2] == 0.0 && row[13] == 0.0,
            "{row:?}"
        );
        Ok(())
    }
}
