//! A planned two-dimensional real FFT with its scratch buffers.
//!
//! Rows are transformed with `realfft` (real → half spectrum), columns with
//! `rustfft`. The spectrum is stored **transposed**: bin `(kx, ky)` at
//! `kx · ny + ky`, `kx ∈ 0..=nx/2`, `ky ∈ 0..ny`, so that the column
//! transforms run over contiguous memory in one batched call.

use std::sync::Arc;

use realfft::num_complex::Complex32;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use rustfft::{Fft, FftPlanner};

use crate::GlobalError;

/// The FFT planners, kept so plans of a repeated length are shared.
pub(crate) struct Planners {
    real: RealFftPlanner<f32>,
    complex: FftPlanner<f32>,
}

impl Planners {
    pub(crate) fn new() -> Self {
        Self {
            real: RealFftPlanner::new(),
            complex: FftPlanner::new(),
        }
    }
}

/// A 2-D real FFT of `nx × ny` samples (row-major, `nx` columns).
pub(crate) struct Fft2 {
    nx: usize,
    ny: usize,
    hx: usize,
    r2c: Arc<dyn RealToComplex<f32>>,
    c2r: Arc<dyn ComplexToReal<f32>>,
    col_forward: Arc<dyn Fft<f32>>,
    col_inverse: Arc<dyn Fft<f32>>,
    row_real: Vec<f32>,
    row_spectrum: Vec<Complex32>,
    scratch: Vec<Complex32>,
}

fn fft_error(len: usize, error: &realfft::FftError) -> GlobalError {
    GlobalError::Fft {
        len,
        detail: error.to_string(),
    }
}

impl Fft2 {
    pub(crate) fn new(planners: &mut Planners, nx: usize, ny: usize) -> Self {
        let r2c = planners.real.plan_fft_forward(nx);
        let c2r = planners.real.plan_fft_inverse(nx);
        let col_forward = planners.complex.plan_fft_forward(ny);
        let col_inverse = planners.complex.plan_fft_inverse(ny);
        let scratch_len = r2c
            .get_scratch_len()
            .max(c2r.get_scratch_len())
            .max(col_forward.get_inplace_scratch_len())
            .max(col_inverse.get_inplace_scratch_len());
        let hx = nx / 2 + 1;
        Self {
            nx,
            ny,
            hx,
            r2c,
            c2r,
            col_forward,
            col_inverse,
            row_real: vec![0.0; nx],
            row_spectrum: vec![Complex32::new(0.0, 0.0); hx],
            scratch: vec![Complex32::new(0.0, 0.0); scratch_len],
        }
    }

    /// Columns of the real input.
    pub(crate) fn nx(&self) -> usize {
        self.nx
    }

    /// Rows of the real input.
    pub(crate) fn ny(&self) -> usize {
        self.ny
    }

    /// Length of the (transposed) half spectrum, `(nx/2 + 1) · ny`.
    pub(crate) fn spectrum_len(&self) -> usize {
        self.hx * self.ny
    }

    /// Forward transform of `input` (`nx · ny`, row-major) into the transposed
    /// half spectrum `out`. Rows at or beyond `filled_rows` are taken as zero
    /// (zero padding costs nothing).
    pub(crate) fn forward(
        &mut self,
        input: &[f32],
        filled_rows: usize,
        out: &mut [Complex32],
    ) -> Result<(), GlobalError> {
        let (nx, ny, hx) = (self.nx, self.ny, self.hx);
        for y in 0..ny {
            if y < filled_rows {
                self.row_real.copy_from_slice(&input[y * nx..(y + 1) * nx]);
                self.r2c
                    .process_with_scratch(
                        &mut self.row_real,
                        &mut self.row_spectrum,
                        &mut self.scratch,
                    )
                    .map_err(|e| fft_error(nx, &e))?;
                for (kx, value) in self.row_spectrum.iter().enumerate() {
                    out[kx * ny + y] = *value;
                }
            } else {
                for kx in 0..hx {
                    out[kx * ny + y] = Complex32::new(0.0, 0.0);
                }
            }
        }
        self.col_forward
            .process_with_scratch(&mut out[..hx * ny], &mut self.scratch);
        Ok(())
    }

    /// Inverse transform of the transposed half spectrum `spectrum`
    /// (overwritten) into `out` (`nx · ny`), scaled by `1/(nx · ny)` so that
    /// `inverse(forward(f)) = f`.
    pub(crate) fn inverse(
        &mut self,
        spectrum: &mut [Complex32],
        out: &mut [f32],
    ) -> Result<(), GlobalError> {
        let (nx, ny, hx) = (self.nx, self.ny, self.hx);
        self.col_inverse
            .process_with_scratch(&mut spectrum[..hx * ny], &mut self.scratch);
        let scale = 1.0 / (nx * ny) as f32;
        for y in 0..ny {
            for (kx, value) in self.row_spectrum.iter_mut().enumerate() {
                *value = spectrum[kx * ny + y];
            }
            // The DC (and, for even nx, the Nyquist) bin of a real row is
            // real; rounding in the column pass leaves a tiny imaginary part.
            self.row_spectrum[0].im = 0.0;
            if nx.is_multiple_of(2) {
                self.row_spectrum[hx - 1].im = 0.0;
            }
            let row = &mut out[y * nx..(y + 1) * nx];
            self.c2r
                .process_with_scratch(&mut self.row_spectrum, row, &mut self.scratch)
                .map_err(|e| fft_error(nx, &e))?;
            for value in row.iter_mut() {
                *value *= scale;
            }
        }
        Ok(())
    }
}

/// The smallest `n ≥ len` whose only prime factors are 2, 3 and 5 (fast
/// FFT lengths).
pub(crate) fn fast_len(len: usize) -> usize {
    let mut n = len.max(1);
    loop {
        let mut m = n;
        for p in [2, 3, 5] {
            while m.is_multiple_of(p) {
                m /= p;
            }
        }
        if m == 1 {
            return n;
        }
        n += 1;
    }
}
