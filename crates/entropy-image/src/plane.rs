//! The common currency of the workspace: a single-channel `f32` plane, and how
//! the pixels of a transformed plane map back to the pixels of its source.

use crate::EntropyError;

/// A single-channel `f32` image: the image crate's own buffer type, so users
/// pass images straight in (`image::DynamicImage::to_luma32f()` gives one).
///
/// Pixel (x, y) is column x, row y; pixel centres are at integer coordinates.
pub type Plane = image::ImageBuffer<image::Luma<f32>, Vec<f32>>;

/// Build a [`Plane`] from row-major samples.
///
/// # Errors
/// [`EntropyError::EmptyImage`] for a zero dimension and
/// [`EntropyError::SizeMismatch`] when `data.len() != width * height`.
pub fn plane_from_vec(width: u32, height: u32, data: Vec<f32>) -> Result<Plane, EntropyError> {
    if width == 0 || height == 0 {
        return Err(EntropyError::EmptyImage { width, height });
    }
    let expected = width as usize * height as usize;
    if data.len() != expected {
        return Err(EntropyError::SizeMismatch {
            expected,
            actual: data.len(),
        });
    }
    Plane::from_raw(width, height, data).ok_or(EntropyError::SizeMismatch {
        expected,
        actual: expected,
    })
}

/// Check that every sample of `plane` is finite, returning the first offender.
///
/// # Errors
/// [`EntropyError::NonFinite`] with the offending pixel's position.
pub fn check_finite(plane: &Plane) -> Result<(), EntropyError> {
    let width = plane.width() as usize;
    let samples = plane.as_raw();
    // the common all-finite case by a branch-free test per block (which the
    // compiler vectorises, for the dispatched instruction set), the first
    // bad sample only when there is one
    if pulp::Arch::new().dispatch(AllFinite(samples)) {
        return Ok(());
    }
    match samples.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(index) => Err(EntropyError::NonFinite {
            x: (index % width) as u32,
            y: (index / width) as u32,
        }),
    }
}

/// [`check_finite`]'s fast path: whether every sample is finite.
struct AllFinite<'a>(&'a [f32]);

impl pulp::WithSimd for AllFinite<'_> {
    type Output = bool;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> bool {
        self.0.chunks(FINITE_BLOCK).all(|block| {
            block
                .iter()
                .fold(true, |finite, v| finite & (v.abs() < f32::INFINITY))
        })
    }
}

/// Samples tested per block by [`check_finite`]'s fast path.
const FINITE_BLOCK: usize = 64;

/// An affine, axis-aligned map from the pixels of a transformed plane back to
/// the pixels of the source image it was computed from:
/// `source = origin + step · output`, per axis.
///
/// A block operator with "valid" placement shrinks and shifts the image: a
/// block of `n` columns at stride `s` maps output column `j` to source column
/// `(n − 1)/2 + s·j`. Chained operators compose with [`PixelMap::then`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PixelMap {
    /// Source coordinates `(x, y)` of output pixel (0, 0).
    pub origin: [f64; 2],
    /// Source pixels per output pixel, `(x, y)`.
    pub step: [f64; 2],
    /// Width and height of the source image, in source pixels.
    pub source_size: [u32; 2],
}

impl PixelMap {
    /// The map of a plane onto itself.
    #[must_use]
    pub fn identity(width: u32, height: u32) -> Self {
        Self {
            origin: [0.0, 0.0],
            step: [1.0, 1.0],
            source_size: [width, height],
        }
    }

    /// The map of a "valid" block operator of `block = [columns, rows]` at
    /// `stride = [sx, sy]` applied to a `width × height` source.
    #[must_use]
    pub fn block(width: u32, height: u32, block: [usize; 2], stride: [usize; 2]) -> Self {
        Self {
            origin: [(block[0] as f64 - 1.0) / 2.0, (block[1] as f64 - 1.0) / 2.0],
            step: [stride[0] as f64, stride[1] as f64],
            source_size: [width, height],
        }
    }

    /// Compose: `self` maps this stage's output to its input, `next` maps the
    /// next stage's output to this stage's output; the result maps the next
    /// stage's output straight to the original source.
    #[must_use]
    pub fn then(&self, next: &PixelMap) -> Self {
        Self {
            origin: [
                self.origin[0] + self.step[0] * next.origin[0],
                self.origin[1] + self.step[1] * next.origin[1],
            ],
            step: [self.step[0] * next.step[0], self.step[1] * next.step[1]],
            source_size: self.source_size,
        }
    }

    /// Source coordinates of output pixel `(x, y)` (fractional allowed).
    #[must_use]
    pub fn to_source(&self, x: f64, y: f64) -> (f64, f64) {
        (
            self.origin[0] + self.step[0] * x,
            self.origin[1] + self.step[1] * y,
        )
    }

    /// Output coordinates of source pixel `(x, y)`; the inverse of
    /// [`PixelMap::to_source`].
    #[must_use]
    pub fn from_source(&self, x: f64, y: f64) -> (f64, f64) {
        (
            (x - self.origin[0]) / self.step[0],
            (y - self.origin[1]) / self.step[1],
        )
    }

    /// Centre of the source image, `((w − 1)/2, (h − 1)/2)`: the origin of the
    /// centred coordinates that motion models use.
    #[must_use]
    pub fn source_centre(&self) -> (f64, f64) {
        (
            (f64::from(self.source_size[0]) - 1.0) / 2.0,
            (f64::from(self.source_size[1]) - 1.0) / 2.0,
        )
    }
}

/// A transformed plane together with the map of its pixels back to the source.
#[derive(Clone, Debug, PartialEq)]
pub struct Mapped {
    /// The transformed plane (an entropy image, or the source itself).
    pub plane: Plane,
    /// Where each pixel of `plane` sits in the source image.
    pub map: PixelMap,
}

/// Explicit parallelism, after faer's `Par`: a reproducible sequential path
/// and a rayon path that gives bit-identical results.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Par {
    /// Run on the calling thread.
    #[default]
    Seq,
    /// Split the work into up to this many tasks on the current rayon pool
    /// (0 means the pool's thread count).
    Rayon(usize),
}

impl Par {
    /// Number of tasks to split into (at least 1).
    #[must_use]
    pub fn tasks(self) -> usize {
        match self {
            Par::Seq => 1,
            Par::Rayon(0) => rayon::current_num_threads().max(1),
            Par::Rayon(n) => n,
        }
    }
}

#[cfg(test)]
mod finite_tests {
    use super::*;

    #[test]
    fn check_finite_finds_the_first_bad_sample_in_any_block() {
        let (w, h) = (13_u32, 11_u32);
        assert!(check_finite(&Plane::new(w, h)).is_ok());
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            for at in [0_usize, 63, 64, 100, 142] {
                let mut data = vec![0.5_f32; (w * h) as usize];
                data[at] = bad;
                let plane = plane_from_vec(w, h, data).unwrap_or_else(|_| Plane::new(1, 1));
                let want = ((at % 13) as u32, (at / 13) as u32);
                assert!(
                    matches!(check_finite(&plane), Err(EntropyError::NonFinite { x, y }) if (x, y) == want),
                    "{bad} at {at}"
                );
            }
        }
    }
}
