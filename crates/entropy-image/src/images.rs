//! The entropy images: IEI and CEI, normalised to [0, 1] and thresholded.

use crate::contrast::{ContrastStage, contrast_checked};
use crate::entropy::{
    EntropyModel, check_out_len, empty_threshold, entropy_output_size, proportional_finish_f32,
    proportional_quantity,
};
use crate::fixed::{FastLanes, FixedBox, FixedScale, fast_lanes, fixed_scale};
use crate::scan::{Range, RangeOp, ScanOp, check_non_negative, finite_range, scan};
use crate::simd::{Kernel, proportional_finish_row, x_ln_x_row};
use crate::sliding::{SlidingBox, run_strips_fold, strip_rows, take_zeroed};
use crate::{Block, EntropyError, Mapped, Par, PixelMap, Plane, PlaneTransform};
use pulp::{Simd, WithSimd};

/// Default threshold of [`IeiConfig`] and [`CeiConfig`]: normalised values
/// below 0.1 become 0. The paper sets "values below the threshold to zero"
/// and calls the CEI a sparse matrix without giving the value; 0.1 zeroes the
/// flat background and the lowest tail (which carries rounding-level
/// differences only) while keeping every textured region.
pub const DEFAULT_THRESHOLD: f32 = 0.1;

/// A block-entropy result whose range (max − min) is at most this counts as
/// constant and normalises to all zeros: below it the differences are
/// rounding, not information.
pub const CONSTANT_RANGE: f32 = 1e-6;

/// Default entropy block side of both images (9 × 9, stride 1).
pub const DEFAULT_ENTROPY_BLOCK: usize = 9;
/// Default contrast block side of the CEI (5 × 5, stride 1).
pub const DEFAULT_CONTRAST_BLOCK: usize = 5;

/// Check a threshold: inside [0, 1] and not NaN.
fn check_threshold(threshold: f32) -> Result<(), EntropyError> {
    if (0.0..=1.0).contains(&threshold) {
        Ok(())
    } else {
        Err(EntropyError::ThresholdOutOfRange { threshold })
    }
}

/// Min–max normalise `values` to [0, 1] in place (a constant result, range ≤
/// [`CONSTANT_RANGE`], becomes all zeros), then set values below `threshold`
/// to 0.
///
/// # Errors
/// [`EntropyError::ThresholdOutOfRange`]; [`EntropyError::NonFinite`] if
/// `values` holds NaN or ±∞ (the crate's own outputs never do).
#[inline(always)]
pub fn normalize_threshold(values: &mut [f32], threshold: f32) -> Result<(), EntropyError> {
    check_threshold(threshold)?;
    if values.is_empty() {
        return Ok(());
    }
    let Some(range) = finite_range(values) else {
        let index = values.iter().position(|v| !v.is_finite()).unwrap_or(0);
        return Err(EntropyError::NonFinite {
            x: index as u32,
            y: 0,
        });
    };
    normalize_in_range(values, threshold, range);
    Ok(())
}

/// [`normalize_threshold`] of finite `values` whose range is known.
#[inline(always)]
fn normalize_in_range(values: &mut [f32], threshold: f32, range: Range) {
    let span = range.max - range.min;
    if span <= CONSTANT_RANGE {
        values.fill(0.0);
        return;
    }
    let min = range.min;
    let scale = 1.0 / span;
    for v in values.iter_mut() {
        let n = ((*v - min) * scale).clamp(0.0, 1.0);
        *v = if n < threshold { 0.0 } else { n };
    }
}

/// [`normalize_threshold`] (or [`normalize_in_range`] when the range is
/// known) as a pulp operation, so that its loop is compiled inside the
/// dispatched instruction set.
struct NormalizeOp<'a> {
    values: &'a mut [f32],
    threshold: f32,
    range: Option<Range>,
}

impl WithSimd for NormalizeOp<'_> {
    type Output = Result<(), EntropyError>;

    #[inline(always)]
    fn with_simd<S: Simd>(self, _simd: S) -> Self::Output {
        match self.range {
            Some(range) => {
                normalize_in_range(self.values, self.threshold, range);
                Ok(())
            }
            None => normalize_threshold(self.values, self.threshold),
        }
    }
}

/// Values per task below which a whole-plane pass (the input's range scan,
/// the output's normalisation) stays on the calling thread: splitting a
/// small plane costs more than it saves.
const PASS_CHUNK_MIN: usize = 1 << 16;

/// Tasks for a whole-plane pass over `len` values.
fn pass_tasks(len: usize, par: Par) -> usize {
    par.tasks().min(len / PASS_CHUNK_MIN).max(1)
}

/// The range of `values` (non-empty) in `tasks` contiguous chunks on rayon,
/// `None` if a value is not finite. Minimum and maximum are exact, so any
/// split gives the bits of one pass.
fn range_in_chunks(values: &[f32], tasks: usize, kernel: Kernel) -> Option<Range> {
    use rayon::prelude::*;
    values
        .par_chunks(values.len().div_ceil(tasks))
        .map(|chunk| kernel.dispatch(RangeOp(chunk)))
        .reduce(|| Some(EMPTY_RANGE), merge)
}

/// [`ScanOp`] of `src`, split on rayon when `par` asks for tasks and the
/// plane is large (same result: see [`range_in_chunks`]); a non-finite
/// sample is reported by the one-pass scan, which names it.
fn scan_with(src: &Plane, par: Par, kernel: Kernel) -> Result<Range, EntropyError> {
    let tasks = pass_tasks(src.as_raw().len(), par);
    if tasks > 1
        && let Some(range) = range_in_chunks(src.as_raw(), tasks, kernel)
    {
        return Ok(range);
    }
    kernel.dispatch(ScanOp(src))
}

/// [`NormalizeOp`] of `values`, split on rayon like [`scan_with`]: the
/// normalisation is element-wise once the range is known, so every split
/// gives the same bits (and the same errors: a non-finite value or a bad
/// threshold is reported by the one-pass operation).
fn normalize_with(
    values: &mut [f32],
    threshold: f32,
    range: Option<Range>,
    par: Par,
    kernel: Kernel,
) -> Result<(), EntropyError> {
    use rayon::prelude::*;
    let tasks = pass_tasks(values.len(), par);
    if tasks == 1 {
        return kernel.dispatch(NormalizeOp {
            values,
            threshold,
            range,
        });
    }
    let range = match range {
        Some(range) => range,
        None => {
            // As `normalize_threshold`: the threshold first, then the values.
            check_threshold(threshold)?;
            match range_in_chunks(values, tasks, kernel) {
                Some(range) => range,
                // Not finite: the one pass names the offender.
                None => return normalize_threshold(values, threshold),
            }
        }
    };
    values
        .par_chunks_mut(values.len().div_ceil(tasks))
        .try_for_each(|chunk| {
            kernel.dispatch(NormalizeOp {
                values: chunk,
                threshold,
                range: Some(range),
            })
        })
}

/// A block of a single pixel has no entropy (0/0) and no contrast (always
/// 0): both images need at least two pixels per block.
fn check_two_pixels(block: Block, what: &'static str) -> Result<(), EntropyError> {
    if block.pixels() < 2 {
        return Err(EntropyError::SinglePixelBlock {
            what,
            block_w: block.size[0],
            block_h: block.size[1],
        });
    }
    Ok(())
}

/// The intensity entropy image: block entropy of the intensity plane,
/// normalised to [0, 1] and thresholded. The config is the transform.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(default, deny_unknown_fields)
)]
pub struct IeiConfig {
    /// Entropy block and stride.
    pub block: Block,
    /// Probability model.
    pub model: EntropyModel,
    /// Normalised values below this become 0; in [0, 1].
    pub threshold: f32,
}

impl IeiConfig {
    /// Documented defaults: 9 × 9 entropy block at stride 1, proportional
    /// model (the paper's equations 1–2), threshold [`DEFAULT_THRESHOLD`].
    #[must_use]
    pub fn paper() -> Self {
        Self {
            block: Block::square(DEFAULT_ENTROPY_BLOCK),
            model: EntropyModel::Proportional,
            threshold: DEFAULT_THRESHOLD,
        }
    }

    /// Check the parameters on their own (not against an image).
    ///
    /// # Errors
    /// Invalid block, model or threshold.
    pub fn validate(&self) -> Result<(), EntropyError> {
        self.block.validate("entropy block")?;
        check_two_pixels(self.block, "entropy block")?;
        self.model.validate()?;
        check_threshold(self.threshold)
    }

    /// Output size `[columns, rows]` for a `width × height` source.
    ///
    /// # Errors
    /// Invalid parameters, or a block that does not fit.
    pub fn output_size(&self, width: usize, height: usize) -> Result<[usize; 2], EntropyError> {
        self.validate()?;
        entropy_output_size(self.block, width, height)
    }

    /// The IEI of `src` into a buffer the caller owns (row-major, of
    /// [`IeiConfig::output_size`]); returns the map back to `src`.
    ///
    /// # Errors
    /// Invalid parameters, a block larger than `src`, an `out` of the wrong
    /// length, non-finite samples, negative samples (proportional model).
    pub fn apply_into(
        &self,
        src: &Plane,
        par: Par,
        out: &mut [f32],
    ) -> Result<PixelMap, EntropyError> {
        self.apply_into_with(src, par, Kernel::default(), out)
    }

    /// [`IeiConfig::apply_into`] by the given [`Kernel`] (both give the same
    /// bits; [`Kernel::Scalar`] is the reference, for benchmarks and tests).
    ///
    /// # Errors
    /// As [`IeiConfig::apply_into`].
    pub fn apply_into_with(
        &self,
        src: &Plane,
        par: Par,
        kernel: Kernel,
        out: &mut [f32],
    ) -> Result<PixelMap, EntropyError> {
        self.validate()?;
        crate::entropy::block_entropy_with(src, self.block, self.model, par, kernel, out)?;
        normalize_with(out, self.threshold, None, par, kernel)?;
        Ok(self.block.map(src.width(), src.height()))
    }
}

impl Default for IeiConfig {
    /// [`IeiConfig::paper`].
    fn default() -> Self {
        Self::paper()
    }
}

impl PlaneTransform for IeiConfig {
    fn apply(&self, src: &Plane, par: Par) -> Result<Mapped, EntropyError> {
        let [w, h] = self.output_size(src.width() as usize, src.height() as usize)?;
        let mut out = vec![0.0; w * h];
        let map = self.apply_into(src, par, &mut out)?;
        Ok(Mapped {
            plane: crate::plane_from_vec(w as u32, h as u32, out)?,
            map,
        })
    }

    /// Into `out`'s buffer when it has the output's size.
    fn apply_shared_into<'a>(
        &'a self,
        src: &Plane,
        par: Par,
        out: &'a mut Mapped,
    ) -> Result<&'a Mapped, EntropyError> {
        let size = self.output_size(src.width() as usize, src.height() as usize)?;
        crate::transform::fill_mapped(out, size, |values| self.apply_into(src, par, values))
    }

    fn name(&self) -> &'static str {
        "iei"
    }
}

/// The contrast entropy image: block entropy of the contrast image
/// (equation 3), normalised to [0, 1] and thresholded. The config is the
/// transform.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(default, deny_unknown_fields)
)]
pub struct CeiConfig {
    /// Contrast block and stride.
    pub contrast: Block,
    /// Entropy block and stride, over the contrast image.
    pub entropy: Block,
    /// Probability model of the entropy stage.
    pub model: EntropyModel,
    /// Normalised values below this become 0; in [0, 1].
    pub threshold: f32,
    /// Proportional model only: a constant added to every contrast value
    /// before the entropy stage, as a fraction of the source's half-range
    /// `(max − min)/2`; in [0, 1]. The proportional entropy ignores the
    /// magnitude of the contrast, so on nearly flat ground it measures the
    /// *shape* of whatever small contrast there is — sensor noise in one image,
    /// smooth shading in another — and two images of the same ground disagree
    /// there. A floor well above the noise makes such blocks uniform (entropy
    /// ≈ 1) in both, and leaves blocks whose contrast is well above it
    /// unchanged. Being relative to the range, it keeps the CEI invariant to
    /// `a·I + b`. 0 is the paper's CEI; the default is
    /// [`DEFAULT_CONTRAST_FLOOR`].
    ///
    /// A floor above 0 also lets the entropy stage sum in exact fixed point
    /// when the error bound of the crate docs ("Fixed-point entropy stage")
    /// is at most `5e-6` of the raw entropy (the paper's blocks at the
    /// default floor: `1.8e-7`); the result stays within that bound (plus
    /// the f32 finish's `1e-6`) of the f64 sums.
    pub contrast_floor: f32,
}

/// Default [`CeiConfig::contrast_floor`]: 15 % of the half-range, chosen on the
/// paper scenario (`beenav navigate --contrast-floor F --csv …`): with sensor
/// noise on the live image only, the median |error| of the Z measurement is
/// 0.66 m at 0 (with gross failures), 0.14 m at 0.05 and 0.15, 0.21 m at 0.3;
/// X/Y is best at 0.15.
pub const DEFAULT_CONTRAST_FLOOR: f32 = 0.15;

impl CeiConfig {
    /// Documented defaults: 5 × 5 contrast block at stride 1, 9 × 9 entropy
    /// block at stride 1, proportional model, threshold
    /// [`DEFAULT_THRESHOLD`].
    #[must_use]
    pub fn paper() -> Self {
        Self {
            contrast: Block::square(DEFAULT_CONTRAST_BLOCK),
            entropy: Block::square(DEFAULT_ENTROPY_BLOCK),
            model: EntropyModel::Proportional,
            threshold: DEFAULT_THRESHOLD,
            contrast_floor: DEFAULT_CONTRAST_FLOOR,
        }
    }

    /// Check the parameters on their own (not against an image).
    ///
    /// # Errors
    /// Invalid blocks, model, threshold or contrast floor.
    pub fn validate(&self) -> Result<(), EntropyError> {
        self.contrast.validate(crate::contrast::WHAT)?;
        check_two_pixels(self.contrast, crate::contrast::WHAT)?;
        self.entropy.validate("entropy block")?;
        check_two_pixels(self.entropy, "entropy block")?;
        self.model.validate()?;
        if !(0.0..=1.0).contains(&self.contrast_floor) {
            return Err(EntropyError::ContrastFloorOutOfRange {
                floor: self.contrast_floor,
            });
        }
        check_threshold(self.threshold)
    }

    /// Contrast image size and output size for a `width × height` source.
    fn sizes(&self, width: usize, height: usize) -> Result<([usize; 2], [usize; 2]), EntropyError> {
        self.validate()?;
        let contrast = self
            .contrast
            .output_size(crate::contrast::WHAT, width, height)?;
        let out = entropy_output_size(self.entropy, contrast[0], contrast[1])?;
        Ok((contrast, out))
    }

    /// Output size `[columns, rows]` for a `width × height` source.
    ///
    /// # Errors
    /// Invalid parameters, or a block that does not fit.
    pub fn output_size(&self, width: usize, height: usize) -> Result<[usize; 2], EntropyError> {
        Ok(self.sizes(width, height)?.1)
    }

    /// The map from output pixels to `src` pixels: the contrast block's map
    /// followed by the entropy block's.
    #[must_use]
    pub fn map(&self, width: u32, height: u32) -> PixelMap {
        let contrast_w = (width as usize).saturating_sub(self.contrast.size[0])
            / self.contrast.stride[0].max(1)
            + 1;
        let contrast_h = (height as usize).saturating_sub(self.contrast.size[1])
            / self.contrast.stride[1].max(1)
            + 1;
        self.contrast
            .map(width, height)
            .then(&self.entropy.map(contrast_w as u32, contrast_h as u32))
    }

    /// The CEI of `src` into a buffer the caller owns (row-major, of
    /// [`CeiConfig::output_size`]); returns the map back to `src`.
    ///
    /// The proportional model streams: contrast rows feed the entropy stage
    /// as they are made, so no contrast plane is held.
    ///
    /// # Errors
    /// Invalid parameters, blocks larger than the planes they apply to, an
    /// `out` of the wrong length, non-finite samples.
    pub fn apply_into(
        &self,
        src: &Plane,
        par: Par,
        out: &mut [f32],
    ) -> Result<PixelMap, EntropyError> {
        self.apply_into_with(src, par, Kernel::default(), out)
    }

    /// [`CeiConfig::apply_into`] by the given [`Kernel`] (both give the same
    /// bits; [`Kernel::Scalar`] is the reference, for benchmarks and tests).
    ///
    /// # Errors
    /// As [`CeiConfig::apply_into`].
    pub fn apply_into_with(
        &self,
        src: &Plane,
        par: Par,
        kernel: Kernel,
        out: &mut [f32],
    ) -> Result<PixelMap, EntropyError> {
        let (contrast_size, size) = self.sizes(src.width() as usize, src.height() as usize)?;
        check_out_len(out, size)?;
        let range = scan_with(src, par, kernel)?;
        let stage = ContrastStage::new(self.contrast, range);
        match self.model {
            EntropyModel::Proportional => {
                // The contrast never exceeds half the range.
                let out_range = cei_proportional(
                    src,
                    stage,
                    self.entropy,
                    range.half_width(),
                    self.contrast_floor,
                    contrast_size,
                    par,
                    kernel,
                    true,
                    out,
                );
                match out_range {
                    Some(range) => normalize_with(out, self.threshold, Some(range), par, kernel)?,
                    None => normalize_threshold(out, self.threshold)?,
                }
            }
            EntropyModel::Histogram { .. } => {
                let [cw, ch] = contrast_size;
                let mut contrast = vec![0.0; cw * ch];
                contrast_checked(src, stage, par, &mut contrast);
                let contrast = crate::plane_from_vec(cw as u32, ch as u32, contrast)?;
                let range = scan(&contrast)?;
                check_non_negative(&contrast, range)?;
                crate::block_entropy(&contrast, self.entropy, self.model, par, out)?;
                normalize_threshold(out, self.threshold)?;
            }
        }
        Ok(self.map(src.width(), src.height()))
    }
}

impl Default for CeiConfig {
    /// [`CeiConfig::paper`].
    fn default() -> Self {
        Self::paper()
    }
}

impl PlaneTransform for CeiConfig {
    fn apply(&self, src: &Plane, par: Par) -> Result<Mapped, EntropyError> {
        let [w, h] = self.output_size(src.width() as usize, src.height() as usize)?;
        let mut out = vec![0.0; w * h];
        let map = self.apply_into(src, par, &mut out)?;
        Ok(Mapped {
            plane: crate::plane_from_vec(w as u32, h as u32, out)?,
            map,
        })
    }

    /// Into `out`'s buffer when it has the output's size.
    fn apply_shared_into<'a>(
        &'a self,
        src: &Plane,
        par: Par,
        out: &'a mut Mapped,
    ) -> Result<&'a Mapped, EntropyError> {
        let size = self.output_size(src.width() as usize, src.height() as usize)?;
        crate::transform::fill_mapped(out, size, |values| self.apply_into(src, par, values))
    }

    fn name(&self) -> &'static str {
        "cei"
    }
}

/// Proportional CEI, fused: per strip of output rows, input rows stream
/// through the contrast stage and each contrast row straight into the
/// entropy stage. Memory per task: the two stages' windows.
///
/// The contrast rows are in units of the half-range `max_contrast` (the
/// proportional entropy does not depend on the unit), so that the entropy
/// stage's masses lie in [0, 1] and its finish runs in f32 lanes; the empty
/// threshold is converted to the same units, and `floor_unit` (the contrast
/// floor, a fraction of the half-range) is added to every contrast value.
/// With `allow_fixed` and a floor large enough for the block
/// ([`crate::fixed::fixed_scale`]), the entropy stage sums in fixed point
/// (`crate::fixed`; tolerance in its docs), else in f64.
/// Returns the range of `out`,
/// taken row by row while each row is in cache so that normalising needs no
/// second scan (`None` if a value were not finite, which the clamped finish
/// rules out).
#[allow(clippy::too_many_arguments)] // crate-internal: the CEI passes its parts, the tests their own
pub(crate) fn cei_proportional(
    src: &Plane,
    stage: ContrastStage,
    entropy: Block,
    max_contrast: f64,
    floor_unit: f32,
    contrast_size: [usize; 2],
    par: Par,
    kernel: Kernel,
    allow_fixed: bool,
    out: &mut [f32],
) -> Option<Range> {
    let width = src.width() as usize;
    let data = src.as_raw();
    let contrast_w = contrast_size[0];
    let out_width = (contrast_w - entropy.size[0]) / entropy.stride[0] + 1;
    let empty = empty_threshold(entropy, max_contrast);
    // Every unit mass is at most n, so an infinite threshold (constant
    // plane) empties every block.
    let empty_unit = if max_contrast > 0.0 {
        (empty / max_contrast) as f32
    } else {
        f32::INFINITY
    };
    let inv_ln_n = (1.0 / (entropy.pixels() as f64).ln()) as f32;
    let strip = CeiStrip {
        data,
        width,
        stage,
        entropy,
        contrast_w,
        out_width,
        floor_unit,
        empty_unit,
        inv_ln_n,
        fixed: if allow_fixed {
            fixed_scale(entropy, floor_unit)
        } else {
            None
        },
    };
    // Min and max are exact, so the strips merge in any order.
    run_strips_fold(
        out,
        out_width,
        strip_rows(entropy.size[1]),
        par,
        Some(EMPTY_RANGE),
        merge,
        |first, rows| {
            with_strip_scratch(contrast_w, |scratch| match kernel {
                Kernel::Scalar => strip.reference(scratch, first, rows),
                _ => kernel.dispatch(CeiStripOp {
                    strip: &strip,
                    scratch,
                    first,
                    rows,
                }),
            })
        },
    )
}

/// The buffers of one CEI strip: its two stages' windows and its rows,
/// kept in the thread's [`STRIP_SCRATCH`] from strip to strip (no
/// allocation per strip; each strip starts from zeroed buffers, as from new
/// ones, so the results do not depend on them).
#[derive(Default)]
struct StripScratch {
    contrast: Option<SlidingBox>,
    entropy_sliding: Option<SlidingBox>,
    entropy_fixed: Option<FixedBox>,
    contrast_row: Vec<f32>,
    t_row: Vec<f32>,
    sum_f: Vec<f32>,
    sum_t: Vec<f32>,
}

/// Strips whose contrast rows are wider than this get their own buffers
/// (a very wide image's windows are not kept per thread).
const MAX_KEPT_STRIP_WIDTH: usize = 8192;

thread_local! {
    /// The thread's [`StripScratch`].
    static STRIP_SCRATCH: std::cell::RefCell<StripScratch> =
        std::cell::RefCell::new(StripScratch::default());
}

/// `work` with the thread's [`StripScratch`] (fresh buffers when it is in
/// use or the strip is wider than [`MAX_KEPT_STRIP_WIDTH`]). Taken outside
/// the kernel's dispatch, so the strip's loops stay compiled for the
/// dispatched instruction set.
fn with_strip_scratch<R>(contrast_w: usize, work: impl FnOnce(&mut StripScratch) -> R) -> R {
    if contrast_w > MAX_KEPT_STRIP_WIDTH {
        return work(&mut StripScratch::default());
    }
    STRIP_SCRATCH.with(|cell| match cell.try_borrow_mut() {
        Ok(mut scratch) => work(&mut scratch),
        Err(_) => work(&mut StripScratch::default()),
    })
}

/// The range that [`merge`] starts from.
const EMPTY_RANGE: Range = Range {
    min: f32::INFINITY,
    max: f32::NEG_INFINITY,
};

/// The range of two parts; `None` (a non-finite part) wins.
fn merge(a: Option<Range>, b: Option<Range>) -> Option<Range> {
    let (a, b) = (a?, b?);
    Some(Range {
        min: a.min.min(b.min),
        max: a.max.max(b.max),
    })
}

/// The constants of one proportional CEI, shared by its strips.
struct CeiStrip<'a> {
    data: &'a [f32],
    width: usize,
    stage: ContrastStage,
    entropy: Block,
    contrast_w: usize,
    out_width: usize,
    floor_unit: f32,
    empty_unit: f32,
    inv_ln_n: f32,
    /// The fixed-point entropy stage's scale, if it is used.
    fixed: Option<FixedScale>,
}

impl CeiStrip<'_> {
    /// One strip by the portable loops ([`Kernel::Scalar`], the reference).
    fn reference(
        &self,
        scratch: &mut StripScratch,
        first: usize,
        rows: &mut [f32],
    ) -> Option<Range> {
        if let Some(fixed) = self.fixed {
            return self.fixed_point(pulp::Scalar::new(), None, fixed, scratch, first, rows);
        }
        let CeiStrip {
            data,
            width,
            stage,
            entropy,
            contrast_w,
            out_width,
            floor_unit,
            empty_unit,
            inv_ln_n,
            fixed: _,
        } = *self;
        let contrast_rows = stage.block.size[1];
        // (owned for the loops, as new ones would be: a buffer reached
        // through the scratch costs reloads in the inner loops)
        let mut contrast = SlidingBox::reuse(&mut scratch.contrast, width, stage.block, false);
        let mut entropy_sums =
            SlidingBox::reuse(&mut scratch.entropy_sliding, contrast_w, entropy, true);
        let mut contrast_row = take_zeroed(&mut scratch.contrast_row, contrast_w);
        let mut sum_f = take_zeroed(&mut scratch.sum_f, out_width);
        let mut sum_t = take_zeroed(&mut scratch.sum_t, out_width);
        let mut next_row = first * entropy.stride[1] * stage.block.stride[1];
        let mut range = Some(EMPTY_RANGE);
        for out_row in rows.chunks_exact_mut(out_width) {
            loop {
                loop {
                    let new = &data[next_row * width..(next_row + 1) * width];
                    let old = contrast.full().then(|| {
                        let r = next_row - contrast_rows;
                        &data[r * width..(r + 1) * width]
                    });
                    next_row += 1;
                    if contrast.push(new, old, |v| stage.quantities(v)) {
                        break;
                    }
                }
                contrast.finish(&mut contrast_row, |s, q| stage.finish_unit(s, q));
                if floor_unit > 0.0 {
                    contrast_row.iter_mut().for_each(|c| *c += floor_unit);
                }
                if entropy_sums.push_ring(&contrast_row, proportional_quantity) {
                    break;
                }
            }
            entropy_sums.sums_f32(&mut sum_f, &mut sum_t);
            for ((o, &s), &t) in out_row.iter_mut().zip(&sum_f).zip(&sum_t) {
                *o = proportional_finish_f32(s, t, empty_unit, inv_ln_n);
            }
            // The row is still in L1: its range costs a fraction of a
            // second pass over the output.
            range = merge(range, finite_range(out_row));
        }
        scratch.contrast = Some(contrast);
        scratch.entropy_sliding = Some(entropy_sums);
        scratch.contrast_row = contrast_row;
        scratch.sum_f = sum_f;
        scratch.sum_t = sum_t;
        range
    }

    /// One strip in explicit SIMD lanes: the same operations as
    /// [`CeiStrip::reference`], so the same bits.
    ///
    /// Its loops are deliberately a copy of [`CeiStrip::reference`]'s: one
    /// body shared through closures (tried 2026-12-15) made this kernel 6×
    /// slower (`cargo bench -p benches --bench bench_simd --
    /// cei_kernel/simd/entropy9/1024`: 6.4 → 41 ms), because the closures
    /// were no longer compiled inside the dispatched instruction set.
    #[inline(always)]
    fn simd<S: Simd>(
        &self,
        simd: S,
        scratch: &mut StripScratch,
        first: usize,
        rows: &mut [f32],
    ) -> Option<Range> {
        if let Some(fixed) = self.fixed {
            return self.fixed_point(simd, fast_lanes(), fixed, scratch, first, rows);
        }
        let CeiStrip {
            data,
            width,
            stage,
            entropy,
            contrast_w,
            out_width,
            floor_unit,
            empty_unit,
            inv_ln_n,
            fixed: _,
        } = *self;
        let contrast_rows = stage.block.size[1];
        // (owned for the loops, as new ones would be: a buffer reached
        // through the scratch costs reloads in the inner loops)
        let mut contrast = SlidingBox::reuse(&mut scratch.contrast, width, stage.block, false);
        let mut entropy_sums =
            SlidingBox::reuse(&mut scratch.entropy_sliding, contrast_w, entropy, true);
        let mut contrast_row = take_zeroed(&mut scratch.contrast_row, contrast_w);
        let mut sum_f = take_zeroed(&mut scratch.sum_f, out_width);
        let mut sum_t = take_zeroed(&mut scratch.sum_t, out_width);
        let mut next_row = first * entropy.stride[1] * stage.block.stride[1];
        let mut range = Some(EMPTY_RANGE);
        for out_row in rows.chunks_exact_mut(out_width) {
            loop {
                loop {
                    let new = &data[next_row * width..(next_row + 1) * width];
                    let old = contrast.full().then(|| {
                        let r = next_row - contrast_rows;
                        &data[r * width..(r + 1) * width]
                    });
                    next_row += 1;
                    if contrast.push(new, old, |v| stage.quantities(v)) {
                        break;
                    }
                }
                // The floor inside the finish: one pass fewer, and adding
                // +0.0 to a non-negative contrast leaves its bits unchanged.
                contrast.finish(&mut contrast_row, |s, q| {
                    stage.finish_unit(s, q) + floor_unit
                });
                if entropy_sums.push_ring_rows(&contrast_row, |row, scratch| {
                    x_ln_x_row(simd, row, scratch);
                }) {
                    break;
                }
            }
            entropy_sums.sums_f32(&mut sum_f, &mut sum_t);
            proportional_finish_row(simd, &sum_f, &sum_t, out_row, empty_unit, inv_ln_n);
            // The row is still in L1: its range costs a fraction of a
            // second pass over the output.
            range = merge(range, finite_range(out_row));
        }
        scratch.contrast = Some(contrast);
        scratch.entropy_sliding = Some(entropy_sums);
        scratch.contrast_row = contrast_row;
        scratch.sum_f = sum_f;
        scratch.sum_t = sum_t;
        range
    }
}

impl CeiStrip<'_> {
    /// One strip with the fixed-point entropy stage (`crate::fixed`): the
    /// contrast stage's column sums as in [`CeiStrip::simd`], its
    /// horizontal sums directly ([`ContrastStage::finish_unit_direct`],
    /// blocks up to 8 wide; wider by the prefix), then per contrast row
    /// `f ln f` by the table logarithm (`crate::tablelog`) and the exact
    /// integer box sums, and the f32 finish with the same logarithm: each
    /// in AVX2 lanes when `fast` is given, else by scalar loops doing the
    /// same operations. With `pulp::Scalar` and no `fast` it is the
    /// reference; every combination gives the same bits.
    #[inline(always)]
    fn fixed_point<S: Simd>(
        &self,
        _simd: S,
        fast: Option<FastLanes>,
        fixed: FixedScale,
        scratch: &mut StripScratch,
        first: usize,
        rows: &mut [f32],
    ) -> Option<Range> {
        let CeiStrip {
            data,
            width,
            stage,
            entropy,
            contrast_w,
            out_width,
            floor_unit,
            empty_unit,
            inv_ln_n,
            fixed: _,
        } = *self;
        let contrast_rows = stage.block.size[1];
        // (owned for the loops, as in `simd`)
        let mut contrast = SlidingBox::reuse(&mut scratch.contrast, width, stage.block, false);
        let mut entropy_sums = FixedBox::reuse(&mut scratch.entropy_fixed, contrast_w, entropy);
        let direct = stage.direct();
        let mut contrast_row = take_zeroed(&mut scratch.contrast_row, contrast_w);
        let mut t_row = take_zeroed(&mut scratch.t_row, contrast_w);
        let mut sum_f = take_zeroed(&mut scratch.sum_f, out_width);
        let mut sum_t = take_zeroed(&mut scratch.sum_t, out_width);
        let mut next_row = first * entropy.stride[1] * stage.block.stride[1];
        let mut range = Some(EMPTY_RANGE);
        for out_row in rows.chunks_exact_mut(out_width) {
            loop {
                loop {
                    let new = &data[next_row * width..(next_row + 1) * width];
                    let old = contrast.full().then(|| {
                        let r = next_row - contrast_rows;
                        &data[r * width..(r + 1) * width]
                    });
                    next_row += 1;
                    if contrast.push(new, old, |v| stage.quantities(v)) {
                        break;
                    }
                }
                if direct {
                    let (col_a, col_b) = contrast.columns();
                    stage.finish_unit_direct(fast, col_a, col_b, &mut contrast_row, floor_unit);
                } else {
                    contrast.finish(&mut contrast_row, |s, q| {
                        stage.finish_unit(s, q) + floor_unit
                    });
                }
                crate::tablelog::x_ln_x_row(fast, &contrast_row, &mut t_row);
                if entropy_sums.push(fast, &contrast_row, &t_row, fixed.scale) {
                    break;
                }
            }
            entropy_sums.sums(fast, &mut sum_f, &mut sum_t, fixed.inv_scale);
            crate::tablelog::finish_row(fast, &sum_f, &sum_t, out_row, empty_unit, inv_ln_n);
            range = merge(range, finite_range(out_row));
        }
        scratch.contrast = Some(contrast);
        scratch.entropy_fixed = Some(entropy_sums);
        scratch.contrast_row = contrast_row;
        scratch.t_row = t_row;
        scratch.sum_f = sum_f;
        scratch.sum_t = sum_t;
        range
    }
}

/// [`CeiStrip::simd`] as a pulp operation.
struct CeiStripOp<'a, 'b> {
    strip: &'a CeiStrip<'a>,
    scratch: &'b mut StripScratch,
    first: usize,
    rows: &'b mut [f32],
}

impl WithSimd for CeiStripOp<'_, '_> {
    type Output = Option<Range>;

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) -> Self::Output {
        self.strip.simd(simd, self.scratch, self.first, self.rows)
    }
}
