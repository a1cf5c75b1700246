//! One pass over a plane: finiteness, minimum and maximum.

use crate::{EntropyError, Plane};

/// Range of a finite, non-empty plane.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Range {
    pub(crate) min: f32,
    pub(crate) max: f32,
}

impl Range {
    /// Half the range: the largest standard deviation any block can have.
    pub(crate) fn half_width(&self) -> f64 {
        (f64::from(self.max) - f64::from(self.min)) / 2.0
    }

    /// The midpoint, subtracted before squaring to keep `mean(I²) − mean(I)²`
    /// well conditioned.
    pub(crate) fn midpoint(&self) -> f64 {
        (f64::from(self.max) + f64::from(self.min)) / 2.0
    }

    /// Largest absolute value.
    pub(crate) fn max_abs(&self) -> f64 {
        f64::from(self.max.abs().max(self.min.abs()))
    }
}

/// Lanes of the vectorised scan.
const LANES: usize = 16;
/// Exponent bits of an f32: all set for NaN and ±∞.
const EXPONENT_MASK: u32 = 0x7f80_0000;

/// Minimum and maximum of `values`, or `None` if any value is NaN or ±∞ (or
/// `values` is empty).
#[inline(always)]
pub(crate) fn finite_range(values: &[f32]) -> Option<Range> {
    let mut lo = [f32::INFINITY; LANES];
    let mut hi = [f32::NEG_INFINITY; LANES];
    let mut bad = [0u32; LANES];
    let mut chunks = values.chunks_exact(LANES);
    for chunk in &mut chunks {
        for (((l, h), b), &v) in lo
            .iter_mut()
            .zip(hi.iter_mut())
            .zip(bad.iter_mut())
            .zip(chunk)
        {
            *l = if v < *l { v } else { *l };
            *h = if v > *h { v } else { *h };
            *b |= u32::from(v.to_bits() & EXPONENT_MASK == EXPONENT_MASK);
        }
    }
    let mut min = f32::INFINITY;
    let mut max = f32::NEG_INFINITY;
    let mut non_finite = false;
    for k in 0..LANES {
        min = min.min(lo[k]);
        max = max.max(hi[k]);
        non_finite |= bad[k] != 0;
    }
    for &v in chunks.remainder() {
        min = min.min(v);
        max = max.max(v);
        non_finite |= !v.is_finite();
    }
    (!non_finite && min <= max).then_some(Range { min, max })
}

/// Check a plane for emptiness and non-finite samples; return its range.
#[inline(always)]
pub(crate) fn scan(plane: &Plane) -> Result<Range, EntropyError> {
    if plane.width() == 0 || plane.height() == 0 {
        return Err(EntropyError::EmptyImage {
            width: plane.width(),
            height: plane.height(),
        });
    }
    match finite_range(plane.as_raw()) {
        Some(range) => Ok(range),
        None => {
            crate::check_finite(plane)?;
            // Unreachable in practice: `check_finite` found the offender.
            Err(EntropyError::NonFinite { x: 0, y: 0 })
        }
    }
}

/// [`scan`] as a pulp operation, so that its loop is compiled inside the
/// dispatched instruction set (a closure passed to the dispatch is compiled
/// as a separate function for the baseline target).
pub(crate) struct ScanOp<'a>(pub(crate) &'a Plane);

impl pulp::WithSimd for ScanOp<'_> {
    type Output = Result<Range, EntropyError>;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Self::Output {
        scan(self.0)
    }
}

/// [`finite_range`] of one slice as a pulp operation (one chunk of a split
/// scan).
pub(crate) struct RangeOp<'a>(pub(crate) &'a [f32]);

impl pulp::WithSimd for RangeOp<'_> {
    type Output = Option<Range>;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Self::Output {
        finite_range(self.0)
    }
}

/// Check that a plane has no negative sample.
pub(crate) fn check_non_negative(plane: &Plane, range: Range) -> Result<(), EntropyError> {
    if range.min >= 0.0 {
        return Ok(());
    }
    let width = plane.width() as usize;
    let (index, value) = plane
        .as_raw()
        .iter()
        .copied()
        .enumerate()
        .find(|(_, v)| *v < 0.0)
        .unwrap_or((0, range.min));
    Err(EntropyError::NegativeInput {
        x: (index % width) as u32,
        y: (index / width) as u32,
        value,
    })
}
