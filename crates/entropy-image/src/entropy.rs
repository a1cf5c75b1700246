//! Block entropy: the proportional model (equations 1–2) and the histogram
//! model.

use crate::fastmath::{ln_and_ratio, ln_minus_ratio_f32, x_ln_x, x_ln_x_f32};
use crate::fixed::{FastLanes, fast_lanes};
use crate::scan::{Range, check_non_negative};
use crate::simd::{Kernel, x_ln_x_row};
use crate::sliding::{SlidingBox, run_strips, strip_rows};
use crate::{Block, EntropyError, Mapped, Par, Plane};
use pulp::{Simd, WithSimd};

/// Fewest histogram bins.
pub const MIN_BINS: usize = 2;
/// Most histogram bins (each task holds `width × bins` column counts).
pub const MAX_BINS: usize = 1024;
/// Bins of the histogram model when none are given (the navigation
/// scenarios' and `cargo xtask reproduce`'s value since the model was added).
pub const DEFAULT_HISTOGRAM_BINS: usize = 32;
/// A block whose mass `S` is at most `EMPTY_BLOCK_REL · n · max(1, max f)`
/// is empty and has entropy 0 (the design's `S ≤ 1e-12·n`, scaled by the
/// plane's largest value when that exceeds 1 so the rule is gain-invariant).
pub const EMPTY_BLOCK_REL: f64 = 1e-12;

/// How a block's values become a probability distribution.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "snake_case", deny_unknown_fields)
)]
pub enum EntropyModel {
    /// `p = f / Σ_B f` (equations 1–2): the values are masses; they must be
    /// non-negative.
    #[default]
    Proportional,
    /// `p` = frequencies of the block's values quantised into `bins` equal
    /// bins over the whole plane's `[min, max]`; normalised by
    /// `ln min(n, bins)`.
    Histogram {
        /// Number of bins, in `MIN_BINS..=MAX_BINS`.
        bins: usize,
    },
}

impl EntropyModel {
    /// Check the model's parameters.
    ///
    /// # Errors
    /// [`EntropyError::BinsOutOfRange`].
    pub fn validate(&self) -> Result<(), EntropyError> {
        match *self {
            EntropyModel::Proportional => Ok(()),
            EntropyModel::Histogram { bins } if (MIN_BINS..=MAX_BINS).contains(&bins) => Ok(()),
            EntropyModel::Histogram { bins } => Err(EntropyError::BinsOutOfRange {
                bins,
                min: MIN_BINS,
                max: MAX_BINS,
            }),
        }
    }
}

/// Check an entropy block against a `width × height` plane: valid, fits, and
/// holds at least two pixels. Returns the output size.
pub(crate) fn entropy_output_size(
    block: Block,
    width: usize,
    height: usize,
) -> Result<[usize; 2], EntropyError> {
    const WHAT: &str = "entropy block";
    let size = block.output_size(WHAT, width, height)?;
    if block.pixels() < 2 {
        return Err(EntropyError::SinglePixelBlock {
            what: WHAT,
            block_w: block.size[0],
            block_h: block.size[1],
        });
    }
    Ok(size)
}

pub(crate) fn check_out_len(out: &[f32], size: [usize; 2]) -> Result<(), EntropyError> {
    let expected = size[0] * size[1];
    if out.len() == expected {
        Ok(())
    } else {
        Err(EntropyError::SizeMismatch {
            expected,
            actual: out.len(),
        })
    }
}

/// Block entropy of `src` into a buffer the caller owns.
///
/// `H = −(1/ln n)·Σ_B p ln p ∈ [0, 1]` over each block `B` of `n` pixels
/// placed "valid" at the block's stride; `out` holds the row-major result of
/// the size [`Block::output_size`] gives, which is also returned
/// (`[columns, rows]`). See the crate docs for both models.
///
/// # Errors
/// Invalid block or model, a block larger than `src` or of one pixel, an
/// `out` of the wrong length, non-finite samples, and (proportional model)
/// negative samples.
pub fn block_entropy(
    src: &Plane,
    block: Block,
    model: EntropyModel,
    par: Par,
    out: &mut [f32],
) -> Result<[usize; 2], EntropyError> {
    block_entropy_with(src, block, model, par, Kernel::default(), out)
}

/// [`block_entropy`] by the given kernel.
pub(crate) fn block_entropy_with(
    src: &Plane,
    block: Block,
    model: EntropyModel,
    par: Par,
    kernel: Kernel,
    out: &mut [f32],
) -> Result<[usize; 2], EntropyError> {
    model.validate()?;
    let size = entropy_output_size(block, src.width() as usize, src.height() as usize)?;
    check_out_len(out, size)?;
    let range = kernel.dispatch(crate::scan::ScanOp(src))?;
    match model {
        EntropyModel::Proportional => {
            check_non_negative(src, range)?;
            proportional(src, block, range.max_abs(), par, kernel, out);
        }
        EntropyModel::Histogram { bins } => histogram(src, block, bins, range, par, kernel, out),
    }
    Ok(size)
}

/// [`block_entropy`] into a new plane, with the map back to `src`.
///
/// # Errors
/// Those of [`block_entropy`].
pub fn block_entropy_plane(
    src: &Plane,
    block: Block,
    model: EntropyModel,
    par: Par,
) -> Result<Mapped, EntropyError> {
    model.validate()?;
    let [w, h] = entropy_output_size(block, src.width() as usize, src.height() as usize)?;
    let mut out = vec![0.0; w * h];
    block_entropy(src, block, model, par, &mut out)?;
    Ok(Mapped {
        plane: crate::plane_from_vec(w as u32, h as u32, out)?,
        map: block.map(src.width(), src.height()),
    })
}

/// Threshold on the block mass below which a block is empty.
pub(crate) fn empty_threshold(block: Block, max_value: f64) -> f64 {
    EMPTY_BLOCK_REL * block.pixels() as f64 * max_value.max(1.0)
}

/// The second quantity of the proportional model, `f ln f` (the first is
/// `f`).
#[inline(always)]
pub(crate) fn proportional_quantity(v: f32) -> f32 {
    x_ln_x_f32(v)
}

/// `H = (ln S − T/S) / ln n` from the block sums `S = Σf`, `T = Σ f ln f`;
/// 0 for an empty block (`S ≤ empty`); clamped to [0, 1]. Branch-free so that
/// it vectorises: an empty block computes a finite junk value from a clamped
/// mass and is multiplied by 0.
#[inline(always)]
pub(crate) fn proportional_finish(s: f64, t: f64, empty: f64, inv_ln_n: f64) -> f32 {
    let keep = if s > empty { 1.0 } else { 0.0 };
    let (ln_s, ratio) = ln_and_ratio(s.max(f64::MIN_POSITIVE), t);
    // max/min rather than clamp: they lower to SIMD min/max.
    #[allow(clippy::manual_clamp)]
    let h = ((ln_s - ratio) * inv_ln_n).max(0.0).min(1.0);
    (h * keep) as f32
}

/// [`proportional_finish`] in f32 lanes (four per SSE register) from f32
/// block sums, for masses in units where `S ≤ n` and the logarithms are
/// small (the CEI's contrast in half-range units): `ln S` by the f32
/// logarithm, `T/S` by an f32 division. Absolute error of `H` about `1e-6`
/// at worst, `1e-7` typically.
#[inline(always)]
pub(crate) fn proportional_finish_f32(s: f32, t: f32, empty: f32, inv_ln_n: f32) -> f32 {
    let s_c = if s > f32::MIN_POSITIVE {
        s
    } else {
        f32::MIN_POSITIVE
    };
    let h = ln_minus_ratio_f32(s_c, t) * inv_ln_n;
    let h = if h > 0.0 { h } else { 0.0 };
    let h = if h < 1.0 { h } else { 1.0 };
    if s > empty { h } else { 0.0 }
}

/// Proportional block entropy of a checked, non-negative plane.
fn proportional(
    src: &Plane,
    block: Block,
    max_value: f64,
    par: Par,
    kernel: Kernel,
    out: &mut [f32],
) {
    let width = src.width() as usize;
    let data = src.as_raw();
    let out_width = (width - block.size[0]) / block.stride[0] + 1;
    let empty = empty_threshold(block, max_value);
    let inv_ln_n = 1.0 / (block.pixels() as f64).ln();
    run_strips(
        out,
        out_width,
        strip_rows(block.size[1]),
        par,
        |first, rows| match kernel {
            Kernel::Scalar => {
                let mut sliding = SlidingBox::new(width, block, true);
                let mut next_row = first * block.stride[1];
                for out_row in rows.chunks_exact_mut(out_width) {
                    loop {
                        let row = &data[next_row * width..(next_row + 1) * width];
                        next_row += 1;
                        if sliding.push_ring(row, proportional_quantity) {
                            break;
                        }
                    }
                    sliding.finish(out_row, |s, t| proportional_finish(s, t, empty, inv_ln_n));
                }
            }
            // f ln f in explicit lanes, the f64 sums and finish compiled for
            // the dispatched instruction set: the same operations, the same
            // bits.
            _ => kernel.dispatch(IeiStripOp {
                data,
                width,
                block,
                out_width,
                empty,
                inv_ln_n,
                first,
                rows,
            }),
        },
    );
}

/// One strip of the proportional block entropy with `f ln f` in explicit
/// lanes and the f64 sums and finish compiled for the dispatched instruction
/// set: the same operations as the reference loop, the same bits.
struct IeiStripOp<'a> {
    data: &'a [f32],
    width: usize,
    block: Block,
    out_width: usize,
    empty: f64,
    inv_ln_n: f64,
    first: usize,
    rows: &'a mut [f32],
}

impl WithSimd for IeiStripOp<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) {
        let IeiStripOp {
            data,
            width,
            block,
            out_width,
            empty,
            inv_ln_n,
            first,
            rows,
        } = self;
        let mut sliding = SlidingBox::new(width, block, true);
        let mut next_row = first * block.stride[1];
        for out_row in rows.chunks_exact_mut(out_width) {
            loop {
                let row = &data[next_row * width..(next_row + 1) * width];
                next_row += 1;
                if sliding.push_ring_rows(row, |row, scratch| x_ln_x_row(simd, row, scratch)) {
                    break;
                }
            }
            sliding.finish(out_row, |s, t| proportional_finish(s, t, empty, inv_ln_n));
        }
    }
}

/// Bin of `v`: `min(⌊(v − min)/(max − min)·bins⌋, bins − 1)`; one bin for a
/// constant plane. (The reference of [`Binning::row`].)
#[cfg(test)]
fn bin_of(v: f32, min: f64, scale: f64, last: usize) -> usize {
    // `as usize` saturates: negative rounding noise goes to bin 0.
    (((f64::from(v) - min) * scale) as usize).min(last)
}

/// Histogram block entropy: exact integer counts per bin, so every strip
/// decomposition gives the same result. The counts are bytes when a block
/// has at most 255 pixels (the paper's 9 × 9: a group of 8 bins is one
/// word, and the windows slide 4× as many bins per vector), else `u32`:
/// the same integers, so the same bits either way. With byte counts and
/// AVX2 the windows slide and their `Σ g[c]` is taken in vector lanes
/// (`mod lanes`): the same integer sums, so the same bits again (tolerance 0;
/// the property tests compare every path with a plain per-block loop).
fn histogram(
    src: &Plane,
    block: Block,
    bins: usize,
    range: Range,
    par: Par,
    kernel: Kernel,
    out: &mut [f32],
) {
    if block.pixels() <= usize::from(u8::MAX) {
        histogram_counting::<u8>(src, block, bins, range, par, kernel, out);
    } else {
        histogram_counting::<u32>(src, block, bins, range, par, kernel, out);
    }
}

/// A bin count of [`histogram`]: exact while every count (at most the
/// block's pixels) fits.
trait Count: Copy + Default + Send + Sync {
    /// The terms `g[c] = c ln c` by count, indexed by a count, as
    /// fixed-point integers ([`fixed_terms`]).
    type Terms: Sync;
    /// The table of `g` (`g[c]` for every count `c` of the block).
    fn terms(g: &[i64]) -> Self::Terms;
    /// `g[self]`.
    fn term(self, terms: &Self::Terms) -> i64;
    fn one() -> Self;
    fn add(self, other: Self) -> Self;
    fn sub(self, other: Self) -> Self;
    /// Whether one of the counts (a group of 8 bins) is 2 or more.
    fn any_above_one(group: &[Self]) -> bool;
    /// Bins per column histogram are padded to a multiple of this.
    const PAD: usize;
    /// The counts as bytes, if they are bytes.
    fn bytes(counts: &[Self]) -> Option<&[u8]>;
    /// The table of terms by byte count, if the counts are bytes.
    fn byte_terms(terms: &Self::Terms) -> Option<&[i64; 256]>;
}

impl Count for u8 {
    /// Every byte has an entry (those above the block's pixels never
    /// occur), so a lookup needs no bounds check.
    type Terms = Box<[i64; 256]>;
    fn terms(g: &[i64]) -> Self::Terms {
        let mut terms = Box::new([0; 256]);
        for (t, &v) in terms.iter_mut().zip(g) {
            *t = v;
        }
        terms
    }
    #[inline(always)]
    fn term(self, terms: &Self::Terms) -> i64 {
        terms[usize::from(self)]
    }
    #[inline(always)]
    fn one() -> Self {
        1
    }
    // wrapping: an intermediate `w + e` of `w + e − l` may pass 255, the
    // result (a count of the block) does not
    #[inline(always)]
    fn add(self, other: Self) -> Self {
        self.wrapping_add(other)
    }
    #[inline(always)]
    fn sub(self, other: Self) -> Self {
        self.wrapping_sub(other)
    }
    #[inline(always)]
    fn any_above_one(group: &[Self]) -> bool {
        let mut word = [0u8; 8];
        word.copy_from_slice(group);
        u64::from_le_bytes(word) & 0xFEFE_FEFE_FEFE_FEFE != 0
    }
    const PAD: usize = LANE_BINS;
    #[inline(always)]
    fn bytes(counts: &[Self]) -> Option<&[u8]> {
        Some(counts)
    }
    #[inline(always)]
    fn byte_terms(terms: &Self::Terms) -> Option<&[i64; 256]> {
        Some(terms)
    }
}

impl Count for u32 {
    type Terms = Vec<i64>;
    fn terms(g: &[i64]) -> Self::Terms {
        g.to_vec()
    }
    #[inline(always)]
    fn term(self, terms: &Self::Terms) -> i64 {
        terms[self as usize]
    }
    #[inline(always)]
    fn one() -> Self {
        1
    }
    #[inline(always)]
    fn add(self, other: Self) -> Self {
        self.wrapping_add(other)
    }
    #[inline(always)]
    fn sub(self, other: Self) -> Self {
        self.wrapping_sub(other)
    }
    #[inline(always)]
    fn any_above_one(group: &[Self]) -> bool {
        group.iter().fold(0u32, |any, &c| any | (c >> 1)) != 0
    }
    const PAD: usize = 1;
    #[inline(always)]
    fn bytes(_: &[Self]) -> Option<&[u8]> {
        None
    }
    #[inline(always)]
    fn byte_terms(_: &Self::Terms) -> Option<&[i64; 256]> {
        None
    }
}

/// [`histogram`] with counts of type `C`.
fn histogram_counting<C: Count>(
    src: &Plane,
    block: Block,
    bins: usize,
    range: Range,
    par: Par,
    kernel: Kernel,
    out: &mut [f32],
) {
    let width = src.width() as usize;
    let out_width = (width - block.size[0]) / block.stride[0] + 1;
    let n = block.pixels();
    let min = f64::from(range.min);
    let span = f64::from(range.max) - min;
    let scale = if span > 0.0 { bins as f64 / span } else { 0.0 };
    // g[c] = c ln c, in fixed point
    let (table, inv_scale) = fixed_terms(n);
    let g = C::terms(&table);
    let finish = HistogramFinish {
        inv_scale,
        ln_n: (n as f64).ln(),
        n: n as f64,
        inv_norm: 1.0 / (n.min(bins) as f64).ln(),
    };
    let fast = match kernel {
        Kernel::Scalar => None,
        _ => fast_lanes(),
    };
    run_strips(
        out,
        out_width,
        strip_rows(block.size[1]),
        par,
        |first, rows| {
            kernel.dispatch(HistogramStripOp::<C> {
                data: src.as_raw(),
                width,
                block,
                binning: Binning {
                    min,
                    scale,
                    last: bins - 1,
                },
                g: &g,
                finish,
                fast,
                out_width,
                first,
                rows,
            });
        },
    );
}

/// `2^52`: an integer `k < 2^52` added to it is its low mantissa bits.
const TWO_52: f64 = 4_503_599_627_370_496.0;

/// The quantisation of [`bin_of`].
#[derive(Clone, Copy)]
struct Binning {
    min: f64,
    scale: f64,
    last: usize,
}

impl Binning {
    /// `bins[x] = bin_of(row[x])` for slices of equal lengths, in a form
    /// that vectorises: the product clamped to `[0, bins]` before the
    /// truncation gives what the saturating `as usize` and the `min` give
    /// (`NaN` → 0 both ways).
    #[inline(always)]
    fn row(self, row: &[f32], bins: &mut [u32]) {
        let cap = self.last as f64 + 1.0;
        for (b, &v) in bins.iter_mut().zip(row) {
            let t = (f64::from(v) - self.min) * self.scale;
            let t = if t > 0.0 { t } else { 0.0 };
            let t = if t < cap { t } else { cap };
            // t ∈ [0, bins] with bins ≤ MAX_BINS: ⌊t⌋ is the truncation,
            // and ⌊t⌋ + 2^52 holds it as the low mantissa bits, exactly (a
            // saturating `as` would not vectorise)
            let bin = ((t.floor() + TWO_52).to_bits() - TWO_52.to_bits()) as u32;
            *b = if bin < self.last as u32 {
                bin
            } else {
                self.last as u32
            };
        }
    }
}

/// The per-pixel finish of the histogram model:
/// `H = clamp((ln n − Σ g·2^-s / n) / ln min(n, bins), 0, 1)`.
#[derive(Clone, Copy)]
struct HistogramFinish {
    inv_scale: f64,
    ln_n: f64,
    n: f64,
    inv_norm: f64,
}

impl HistogramFinish {
    /// `out[j] = H(sums[j])`, in a form that vectorises: `sum as f64` as the
    /// sum of its exactly converted 32-bit halves (one rounding of the
    /// exact value: the same bits), the rest the scalar operations.
    #[inline(always)]
    fn row(self, sums: &[i64], out: &mut [f32]) {
        for (o, &sum) in out.iter_mut().zip(sums) {
            let sum_c_ln_c = exact_u64_to_f64(sum as u64) * self.inv_scale;
            let h = (self.ln_n - sum_c_ln_c / self.n) * self.inv_norm;
            // max/min rather than clamp: they lower to SIMD min/max (h is
            // never NaN)
            #[allow(clippy::manual_clamp)]
            let h = h.max(0.0).min(1.0);
            *o = h as f32;
        }
    }
}

/// `x as f64` (the sums are non-negative: every term is), correctly
/// rounded, by operations that vectorise (x86 has no
/// packed 64-bit integer conversion before AVX-512): each 32-bit half
/// converts exactly (`2^52 + half` has it as its mantissa), the high one is
/// scaled exactly, and their sum is the exact `x` rounded once.
#[inline(always)]
fn exact_u64_to_f64(x: u64) -> f64 {
    const TWO_32: f64 = 4_294_967_296.0;
    let high = f64::from_bits(TWO_52.to_bits() | (x >> 32)) - TWO_52;
    let low = f64::from_bits(TWO_52.to_bits() | (x & 0xFFFF_FFFF)) - TWO_52;
    high * TWO_32 + low
}

/// One strip of [`histogram_counting`], compiled for the dispatched
/// instruction set (the binning and the finish vectorise there; with
/// [`FastLanes`] and byte counts, the windows slide and sum in AVX2 lanes).
struct HistogramStripOp<'a, C: Count> {
    data: &'a [f32],
    width: usize,
    block: Block,
    binning: Binning,
    g: &'a C::Terms,
    finish: HistogramFinish,
    fast: Option<FastLanes>,
    out_width: usize,
    first: usize,
    rows: &'a mut [f32],
}

impl<C: Count> WithSimd for HistogramStripOp<'_, C> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: Simd>(self, _simd: S) {
        let HistogramStripOp {
            data,
            width,
            block,
            binning,
            g,
            finish,
            fast,
            out_width,
            first,
            rows,
        } = self;
        let bins = binning.last + 1;
        // Bins per column histogram: padded with bins that stay empty
        // (their terms are `g[0] = 0`) to whole vectors for byte counts.
        let stride = bins.next_multiple_of(C::PAD);
        let [block_w, block_h] = block.size;
        let [stride_x, stride_y] = block.stride;
        // Column histograms over the window rows, and the bins of those rows.
        let mut column_hist = vec![C::default(); width * stride];
        let mut ring = vec![0u32; width * block_h];
        let mut row_bins = vec![0u32; width];
        let mut window = vec![C::default(); stride];
        let mut sums = vec![0i64; out_width];
        let lanes = fast.and_then(|v3| RowLanes::new(v3, C::byte_terms(g)?));
        let mut pushed = 0usize;
        let mut next_row = first * stride_y;
        for out_row in rows.chunks_exact_mut(out_width) {
            loop {
                let row = &data[next_row * width..(next_row + 1) * width];
                next_row += 1;
                binning.row(row, &mut row_bins);
                let slot = pushed % block_h;
                let ring_row = &mut ring[slot * width..(slot + 1) * width];
                push_row::<C>(
                    &mut column_hist,
                    stride,
                    ring_row,
                    &row_bins,
                    pushed >= block_h,
                );
                ring_row.copy_from_slice(&row_bins);
                pushed += 1;
                if pushed >= block_h && (pushed - block_h).is_multiple_of(stride_y) {
                    break;
                }
            }
            window.fill(C::default());
            for x in 0..block_w {
                add_counts(&mut window, &column_hist[x * stride..(x + 1) * stride]);
            }
            let done = match (&lanes, C::bytes(&column_hist)) {
                (Some(lanes), Some(hist)) if stride_x == 1 => {
                    lanes.row_sums(hist, C::bytes(&window).unwrap_or(&[]), block_w, &mut sums)
                }
                _ => false,
            };
            if !done {
                window_sums(
                    &mut window,
                    &column_hist,
                    stride,
                    block,
                    g,
                    lanes.as_ref(),
                    &mut sums,
                );
            }
            finish.row(&sums, out_row);
        }
    }
}

/// `sums[j] = Σ g` over the window of output `j`, by sliding `window`
/// (the window of output 0 on entry) over the column histograms; the sums
/// in lanes when `lanes` is given (byte counts).
#[inline(always)]
fn window_sums<C: Count>(
    window: &mut [C],
    column_hist: &[C],
    stride: usize,
    block: Block,
    g: &C::Terms,
    lanes: Option<&RowLanes>,
    sums: &mut [i64],
) {
    let block_w = block.size[0];
    let stride_x = block.stride[0];
    for (j, sum) in sums.iter_mut().enumerate() {
        if j > 0 && stride_x == 1 {
            // one pass: the column leaving and the one entering
            let (gone, new) = (j - 1, j - 1 + block_w);
            slide_counts(
                window,
                &column_hist[gone * stride..(gone + 1) * stride],
                &column_hist[new * stride..(new + 1) * stride],
            );
        } else if j > 0 {
            let x0 = j * stride_x;
            for x in x0 - stride_x..x0 {
                sub_counts(window, &column_hist[x * stride..(x + 1) * stride]);
            }
            for x in x0 - stride_x + block_w..x0 + block_w {
                add_counts(window, &column_hist[x * stride..(x + 1) * stride]);
            }
        }
        *sum = match (lanes, C::bytes(window)) {
            (Some(lanes), Some(bytes)) => lanes.sum(bytes),
            _ => sum_of_terms(window, g),
        };
    }
}

/// Count a row's bins into the column histograms, after removing those of
/// the row it replaces (`drop_old`).
#[inline(always)]
fn push_row<C: Count>(
    column_hist: &mut [C],
    bins: usize,
    old_bins: &[u32],
    new_bins: &[u32],
    drop_old: bool,
) {
    for ((hist, &old), &new) in column_hist
        .chunks_exact_mut(bins)
        .zip(old_bins)
        .zip(new_bins)
    {
        if drop_old {
            hist[old as usize] = hist[old as usize].sub(C::one());
        }
        hist[new as usize] = hist[new as usize].add(C::one());
    }
}

#[inline]
fn add_counts<C: Count>(window: &mut [C], column: &[C]) {
    for (w, &c) in window.iter_mut().zip(column) {
        *w = w.add(c);
    }
}

/// The histogram model's terms `c ln c` for the counts `c = 0 ..= n` of a
/// block of `n` pixels, rounded to integer multiples of `2^-s`, and `2^-s`:
/// a block's `Σ c ln c` is then an exact integer sum, so it takes one
/// integer add per bin (a one-cycle carried dependency, where the f64 sum
/// in bin order carried a four-cycle one) and equals the f64 sum of the
/// rounded terms exactly (it stays below 2^53). `s` is the largest at most
/// [`HISTOGRAM_TERM_BITS`] with `n ln n·2^s < 2^52`.
///
/// **Tolerance:** each term is within `2^-(s+1)` of `c ln c`, so with at
/// most `n` non-zero terms (and the terms of counts 0 and 1 exactly 0) the
/// sum is within `n·2^-(s+1)` of the exact one (`≈ 3.7·10⁻¹¹` for the 9 × 9
/// block), and the entropy `(ln n − Σ/n)/ln min(n, bins)` within
/// `2^-(s+1)/ln min(n, bins)` (`≈ 1.3·10⁻¹³` at 32 bins): below the `f32`
/// output's rounding, which it moves by one ulp in a pixel only when the
/// exact value lies that close to a rounding boundary. The former f64 sum
/// in bin order erred by up to `bins·2^-53·Σ` from its own roundings.
fn fixed_terms(n: usize) -> (Vec<i64>, f64) {
    let n_ln_n = x_ln_x(n as f64).max(1.0);
    let bits = ((52.0 - n_ln_n.log2()).floor() as i32).clamp(0, HISTOGRAM_TERM_BITS);
    let scale = f64::from(bits).exp2();
    let table = (0..=n)
        .map(|c| (x_ln_x(c as f64) * scale).round() as i64)
        .collect();
    (table, 1.0 / scale)
}

/// The most fraction bits of [`fixed_terms`].
const HISTOGRAM_TERM_BITS: i32 = 40;

/// `Σ g[c]` over the window's counts, a group of 8 bins whose counts are
/// all 0 or 1 skipped (their terms are 0). Integer terms: exact in any
/// order.
#[inline]
fn sum_of_terms<C: Count>(window: &[C], g: &C::Terms) -> i64 {
    let mut sum = 0_i64;
    let mut groups = window.chunks_exact(8);
    for group in &mut groups {
        if C::any_above_one(group) {
            for &c in group {
                sum += c.term(g);
            }
        }
    }
    for &c in groups.remainder() {
        sum += c.term(g);
    }
    sum
}

/// `window += entering − leaving` (exact: the counts stay within the block).
#[inline]
fn slide_counts<C: Count>(window: &mut [C], leaving: &[C], entering: &[C]) {
    for ((w, &l), &e) in window.iter_mut().zip(leaving).zip(entering) {
        *w = w.add(e).sub(l);
    }
}

#[inline]
fn sub_counts<C: Count>(window: &mut [C], column: &[C]) {
    for (w, &c) in window.iter_mut().zip(column) {
        *w = w.sub(c);
    }
}

/// Byte counts per AVX2 vector.
const LANE_BINS: usize = 32;

/// The sums of terms of byte counts in AVX2 lanes (x86-64).
#[cfg(target_arch = "x86_64")]
use lanes::RowLanes;

/// Stand-in on other targets: never constructed.
#[cfg(not(target_arch = "x86_64"))]
enum RowLanes {}

#[cfg(not(target_arch = "x86_64"))]
impl RowLanes {
    fn new(v3: FastLanes, _: &[i64; 256]) -> Option<Self> {
        match v3 {}
    }
    fn sum(&self, _: &[u8]) -> i64 {
        match *self {}
    }
    fn row_sums(&self, _: &[u8], _: &[u8], _: usize, _: &mut [i64]) -> bool {
        match *self {}
    }
}

/// `Σ g[c]` of 32 byte counts at a time: the terms of the counts below
/// [`lanes::SMALL`] by byte-wise table lookups (`vpshufb`, one per byte of
/// the terms) summed byte plane by byte plane (`vpsadbw`) and recombined
/// exactly; the few larger counts by scalar lookups. Integers: the sum is
/// the scalar one exactly.
#[cfg(target_arch = "x86_64")]
mod lanes {
    use super::LANE_BINS;
    use pulp::bytemuck::cast;
    use pulp::x86::V3;
    use std::arch::x86_64::__m256i;

    /// Counts below this are looked up in the registers.
    pub(super) const SMALL: usize = 16;
    /// Bytes of the terms `g[c]`, `c < SMALL` (`15 ln 15 < 2^6`, and the
    /// terms have at most 40 fraction bits).
    const PLANES: usize = 6;

    /// The tables in registers: byte `p` of `g[c]` at lane `c` of
    /// `planes[p]` (both 128-bit halves), and `g` itself.
    pub(super) struct RowLanes<'a> {
        v3: V3,
        planes: [__m256i; PLANES],
        g: &'a [i64; 256],
    }

    /// The 32 counts of `bytes` (32 long; zeros otherwise, never the case:
    /// no panic path in the loops).
    #[inline(always)]
    fn load(bytes: &[u8]) -> __m256i {
        let a: [u8; LANE_BINS] = bytes.try_into().unwrap_or([0; LANE_BINS]);
        cast(a)
    }

    impl<'a> RowLanes<'a> {
        /// `None` if a term of a small count does not fit in [`PLANES`]
        /// bytes (never, by [`super::fixed_terms`]).
        #[inline(always)]
        pub(super) fn new(v3: V3, g: &'a [i64; 256]) -> Option<Self> {
            let mut planes = [[0u8; LANE_BINS]; PLANES];
            for (c, &t) in g[..SMALL].iter().enumerate() {
                if !(0..1_i64 << (8 * PLANES)).contains(&t) {
                    return None;
                }
                for (p, plane) in planes.iter_mut().enumerate() {
                    let byte = (t >> (8 * p)) as u8;
                    plane[c] = byte;
                    plane[c + SMALL] = byte;
                }
            }
            Some(Self {
                v3,
                planes: planes.map(cast),
                g,
            })
        }

        /// Byte `p` of the terms of the counts `index` (0 where its high
        /// bit is set), summed in groups of 8 lanes (`vpsadbw`: four u64).
        /// A function, not a closure: a closure is compiled outside the
        /// dispatched target.
        #[inline(always)]
        fn plane_sum(&self, p: usize, index: __m256i) -> __m256i {
            let (avx, avx2) = (self.v3.avx, self.v3.avx2);
            avx2._mm256_sad_epu8(
                avx2._mm256_shuffle_epi8(self.planes[p], index),
                avx._mm256_setzero_si256(),
            )
        }

        /// `Σ g[c]` over the 32 counts of `counts`.
        #[inline(always)]
        fn sum_vector(&self, counts: __m256i) -> i64 {
            let (avx, avx2) = (self.v3.avx, self.v3.avx2);
            // 0xFF where the count is SMALL or more: the shuffle gives 0
            // there (high bit of the index), the scalar loop adds those
            let big = avx2._mm256_cmpeq_epi8(
                avx2._mm256_max_epu8(counts, avx._mm256_set1_epi8(SMALL as i8)),
                counts,
            );
            let index = avx2._mm256_or_si256(counts, big);
            // Σ_p 2^(8p)·(Σ_c byte p of g[c]) by Horner, in four u64 lanes
            let mut acc = self.plane_sum(PLANES - 1, index);
            for p in (0..PLANES - 1).rev() {
                acc = avx2
                    ._mm256_add_epi64(avx2._mm256_slli_epi64::<8>(acc), self.plane_sum(p, index));
            }
            // the four lanes' total in the register (integers: any order)
            let sse2 = self.v3.sse2;
            let half = sse2._mm_add_epi64(
                avx._mm256_castsi256_si128(acc),
                avx2._mm256_extracti128_si256::<1>(acc),
            );
            let both = sse2._mm_add_epi64(half, sse2._mm_unpackhi_epi64(half, half));
            let [mut sum, _]: [i64; 2] = cast(both);
            let mut mask = avx2._mm256_movemask_epi8(big) as u32;
            if mask != 0 {
                let bytes: [u8; LANE_BINS] = cast(counts);
                while mask != 0 {
                    let bin = mask.trailing_zeros() as usize;
                    mask &= mask - 1;
                    sum += self.g[usize::from(bytes[bin])];
                }
            }
            sum
        }

        /// `Σ g[c]` over `counts` (a multiple of 32 long).
        #[inline(always)]
        pub(super) fn sum(&self, counts: &[u8]) -> i64 {
            counts
                .chunks_exact(LANE_BINS)
                .map(|chunk| self.sum_vector(load(chunk)))
                .sum()
        }

        /// Stride 1 with 32 bins per column: `sums[j]` of the window
        /// starting at column `j` (`window` is the one at 0), the window in
        /// a register; `false` (nothing done) for other histogram sizes.
        #[inline(always)]
        pub(super) fn row_sums(
            &self,
            column_hist: &[u8],
            window: &[u8],
            block_w: usize,
            sums: &mut [i64],
        ) -> bool {
            if window.len() != LANE_BINS {
                return false;
            }
            // every window's columns must exist (the slides below stop at
            // the shorter side, so a short row would leave sums unwritten)
            if column_hist.len() / LANE_BINS + 1 < sums.len() + block_w {
                return false;
            }
            let avx2 = self.v3.avx2;
            let Some((first, rest)) = sums.split_first_mut() else {
                return true;
            };
            let mut counts = load(window);
            *first = self.sum_vector(counts);
            // window j + 1 = window j + column j + block_w − column j
            let columns = column_hist.chunks_exact(LANE_BINS);
            let slides = columns.clone().skip(block_w).zip(columns);
            for (sum, (new, gone)) in rest.iter_mut().zip(slides) {
                counts = avx2._mm256_sub_epi8(avx2._mm256_add_epi8(counts, load(new)), load(gone));
                *sum = self.sum_vector(counts);
            }
            true
        }
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::*;

    use super::{Count, fixed_terms, sum_of_terms, x_ln_x};

    proptest! {
        /// The sum with the all-0-or-1 groups skipped is the plain sum over
        /// every bin in bin order (`==` compares any non-zero value bit for
        /// bit; only the sign of a zero sum may differ, which the entropy
        /// `ln n − Σ/n` cannot see).
        #[test]
        fn the_grouped_sum_is_the_plain_sum(
            counts in proptest::collection::vec(
                prop_oneof![4 => 0u32..2, 1 => 0u32..100],
                2..80,
            ),
        ) {
            let n = counts.iter().sum::<u32>() as usize;
            let (g, inv_scale) = fixed_terms(n);
            let plain: i64 = counts.iter().map(|&c| g[c as usize]).sum();
            let words = sum_of_terms(&counts, &<u32 as Count>::terms(&g));
            prop_assert_eq!(words, plain);
            // in bytes (where they fit), the same sum
            if let Ok(bytes) = counts.iter().map(|&c| u8::try_from(c)).collect::<Result<Vec<u8>, _>>() {
                let byte_sum = sum_of_terms(&bytes, &<u8 as Count>::terms(&g));
                prop_assert_eq!(byte_sum, words);
            }
            // within the rounding bound of the f64 sum of the exact terms
            let exact: f64 = counts.iter().map(|&c| x_ln_x(f64::from(c))).sum();
            let bound = counts.len() as f64 * 0.5 * inv_scale + 1e-12 * exact;
            prop_assert!((words as f64 * inv_scale - exact).abs() <= bound);
        }
    }

    /// The histogram entropy, block by block from the counts of each block
    /// on its own: the same formula and fixed-point terms as the sliding
    /// pass, or (`exact`) the f64 sum of the terms `c ln c` themselves.
    fn per_block_histogram(
        src: &crate::Plane,
        block: crate::Block,
        bins: usize,
        range: crate::scan::Range,
        exact: bool,
    ) -> Vec<f32> {
        let width = src.width() as usize;
        let height = src.height() as usize;
        let data = src.as_raw();
        let [bw, bh] = block.size;
        let [sx, sy] = block.stride;
        let n = block.pixels();
        let min = f64::from(range.min);
        let span = f64::from(range.max) - min;
        let scale = if span > 0.0 { bins as f64 / span } else { 0.0 };
        let (g, inv_scale) = fixed_terms(n);
        let ln_n = (n as f64).ln();
        let inv_norm = 1.0 / (n.min(bins) as f64).ln();
        let mut out = Vec::new();
        for i in (0..=height - bh).step_by(sy) {
            for j in (0..=width - bw).step_by(sx) {
                let mut counts = vec![0u32; bins];
                for y in i..i + bh {
                    for x in j..j + bw {
                        counts[super::bin_of(data[y * width + x], min, scale, bins - 1)] += 1;
                    }
                }
                let s = if exact {
                    counts.iter().map(|&c| x_ln_x(f64::from(c))).sum::<f64>()
                } else {
                    sum_of_terms::<u32>(&counts, &g) as f64 * inv_scale
                };
                out.push(((ln_n - s / n as f64) * inv_norm).clamp(0.0, 1.0) as f32);
            }
        }
        out
    }

    proptest! {
        /// The sliding pass (column histograms, sliding windows) is the
        /// block-by-block entropy bit for bit, at any stride.
        #[test]
        fn the_sliding_histogram_is_the_per_block_one_bit_for_bit(
            w in 3u32..40,
            h in 3u32..30,
            bw in 2usize..20,
            bh in 1usize..20,
            sx in 1usize..3,
            sy in 1usize..3,
            bins in 2usize..40,
            values in proptest::collection::vec(0.0f32..1.0, 40 * 30),
        ) {
            prop_assume!(bw <= w as usize && bh <= h as usize && sx <= bw && sy <= bh);
            let src = crate::Plane::from_fn(w, h, |x, y| [values[(y * w + x) as usize]].into());
            let block = crate::Block { size: [bw, bh], stride: [sx, sy] };
            let range = crate::scan::scan(&src).unwrap();
            let expected = per_block_histogram(&src, block, bins, range, false);
            let mut out = vec![0.0f32; expected.len()];
            super::histogram(&src, block, bins, range, crate::Par::Seq, crate::simd::Kernel::default(), &mut out);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            prop_assert_eq!(bits(&out), bits(&expected));
            // and within an f32 rounding of the entropy from exact terms
            for (o, e) in out.iter().zip(per_block_histogram(&src, block, bins, range, true)) {
                prop_assert!((o - e).abs() <= f32::EPSILON, "{} vs {}", o, e);
            }
        }
    }

    /// How a test plane's values are drawn: spread over a range, one value
    /// (flat), two values, or a few levels (large counts per bin).
    #[derive(Clone, Debug)]
    enum Values {
        Spread,
        Flat,
        Two,
        Levels(u32),
    }

    /// The histogram entropy written out plainly, block by block: each
    /// block's counts by the design's bin formula, `Σ g[c]` over every bin
    /// in bin order with the model's fixed-point terms, the model's
    /// formula. No sliding, no skipping, no lanes.
    fn plain_histogram(
        data: &[f32],
        width: usize,
        height: usize,
        block: crate::Block,
        bins: usize,
    ) -> Vec<f32> {
        let min = data.iter().copied().fold(f32::INFINITY, f32::min);
        let max = data.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let (min, span) = (f64::from(min), f64::from(max) - f64::from(min));
        let scale = if span > 0.0 { bins as f64 / span } else { 0.0 };
        let [bw, bh] = block.size;
        let n = bw * bh;
        let (g, inv_scale) = fixed_terms(n);
        let mut out = Vec::new();
        for top in (0..=height - bh).step_by(block.stride[1]) {
            for left in (0..=width - bw).step_by(block.stride[0]) {
                let mut counts = vec![0usize; bins];
                for y in top..top + bh {
                    for x in left..left + bw {
                        let t = (f64::from(data[y * width + x]) - min) * scale;
                        counts[(t as usize).min(bins - 1)] += 1;
                    }
                }
                let mut sum = 0_i64;
                for &c in &counts {
                    sum += g[c];
                }
                let h = ((n as f64).ln() - sum as f64 * inv_scale / n as f64)
                    / (n.min(bins) as f64).ln();
                out.push(h.clamp(0.0, 1.0) as f32);
            }
        }
        out
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]
        /// Every path of the histogram model (the dispatched lanes and the
        /// scalar kernel, byte and u32 counts, any stride, sequential and
        /// rayon) is the plain per-block entropy bit for bit, on spread,
        /// flat, two-valued and few-level planes over any range.
        #[test]
        fn every_histogram_path_is_the_plain_per_block_entropy(
            w in 2usize..80,
            h in 2usize..24,
            bw in 1usize..24,
            bh in 1usize..24,
            sx in 1usize..4,
            sy in 1usize..4,
            bins in prop_oneof![2usize..40, 40usize..200, Just(32usize), Just(64usize)],
            kind in prop_oneof![
                Just(Values::Spread),
                Just(Values::Flat),
                Just(Values::Two),
                (2u32..6).prop_map(Values::Levels),
            ],
            low in -1000.0f32..1000.0,
            span in prop_oneof![Just(1.0f32), 1e-3f32..1e4],
            seed in any::<u64>(),
        ) {
            let (bw, bh) = (bw.min(w), bh.min(h));
            prop_assume!(bw * bh >= 2);
            let block = crate::Block { size: [bw, bh], stride: [sx.min(bw), sy.min(bh)] };
            let mut state = seed | 1;
            let mut unit = || {
                // xorshift: a uniform value in [0, 1)
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                (state >> 40) as f32 / (1u64 << 24) as f32
            };
            let data: Vec<f32> = (0..w * h)
                .map(|_| match kind {
                    Values::Spread => low + span * unit(),
                    Values::Flat => low,
                    Values::Two => if unit() < 0.5 { low } else { low + span },
                    Values::Levels(k) => low + span * (unit() * k as f32).floor() / k as f32,
                })
                .collect();
            let expected = plain_histogram(&data, w, h, block, bins);
            let src = crate::plane_from_vec(w as u32, h as u32, data).unwrap();
            let range = crate::scan::scan(&src).unwrap();
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            for kernel in [crate::simd::Kernel::Simd, crate::simd::Kernel::Scalar] {
                for par in [crate::Par::Seq, crate::Par::Rayon(3)] {
                    let mut out = vec![f32::NAN; expected.len()];
                    super::histogram(&src, block, bins, range, par, kernel, &mut out);
                    prop_assert_eq!(bits(&out), bits(&expected), "{:?} {:?}", kernel, par);
                }
            }
        }
    }

    /// The skipped terms are zeros: `0 ln 0` and `1 ln 1`.
    #[test]
    fn counts_zero_and_one_have_zero_terms() {
        assert_eq!(x_ln_x(0.0), 0.0);
        assert_eq!(x_ln_x(1.0), 0.0);
        assert!(x_ln_x(2.0) > 0.0);
    }
}
