//! Resampling a magnitude spectrum onto a log-polar grid.

use realfft::num_complex::Complex32;

/// Highest radial frequency sampled, cycles per pixel (below Nyquist 0.5,
/// where downsampling aliases).
pub(crate) const RHO_MAX: f64 = 0.45;
/// Lowest radial frequency sampled, in bins of the shorter FFT side.
pub(crate) const RHO_MIN_BINS: f64 = 2.0;

/// One bilinear tap into the transposed half spectrum, with its high-pass
/// emphasis folded into the weights.
#[derive(Clone, Copy, Debug)]
struct Tap {
    index: [u32; 4],
    weight: [f32; 4],
}

/// A log-polar sampling table: `n_theta` rows of angle `θ ∈ [−π/2, π/2)`
/// (the half plane `fx ≥ 0`, all a real image's magnitude spectrum needs)
/// by `n_rho` columns of log radius from `rho_min` to [`RHO_MAX`].
pub(crate) struct LogPolar {
    pub(crate) n_rho: usize,
    pub(crate) n_theta: usize,
    /// `ln ρ` step per column.
    pub(crate) log_step: f64,
    taps: Vec<Tap>,
}

impl LogPolar {
    /// The table for an `nx × ny` FFT.
    pub(crate) fn new(nx: usize, ny: usize, n_rho: usize, n_theta: usize) -> Self {
        let rho_min = RHO_MIN_BINS / nx.min(ny) as f64;
        let log_step = (RHO_MAX / rho_min).ln() / (n_rho - 1) as f64;
        let mut taps = Vec::with_capacity(n_rho * n_theta);
        for it in 0..n_theta {
            let theta =
                -std::f64::consts::FRAC_PI_2 + std::f64::consts::PI * it as f64 / n_theta as f64;
            let (sin, cos) = theta.sin_cos();
            for ir in 0..n_rho {
                let rho = rho_min * (log_step * ir as f64).exp();
                let (fx, fy) = (rho * cos, rho * sin);
                // Reddy & Chatterji's high-pass (1 − X)(2 − X),
                // X = cos(π fx) cos(π fy): 0 at DC, 2 at the corners.
                let x = (std::f64::consts::PI * fx).cos() * (std::f64::consts::PI * fy).cos();
                let emphasis = ((1.0 - x) * (2.0 - x)) as f32;
                let kx = (fx * nx as f64).max(0.0);
                let mut ky = fy * ny as f64;
                if ky < 0.0 {
                    ky += ny as f64;
                }
                let (kx0, ky0) = (kx.floor(), ky.floor());
                let (ax, ay) = ((kx - kx0) as f32, (ky - ky0) as f32);
                let (kx0, ky0) = (kx0 as usize, (ky0 as usize) % ny);
                let kx1 = (kx0 + 1).min(nx / 2);
                let ky1 = (ky0 + 1) % ny;
                let at = |kx: usize, ky: usize| (kx * ny + ky) as u32;
                taps.push(Tap {
                    index: [at(kx0, ky0), at(kx1, ky0), at(kx0, ky1), at(kx1, ky1)],
                    weight: [
                        emphasis * (1.0 - ax) * (1.0 - ay),
                        emphasis * ax * (1.0 - ay),
                        emphasis * (1.0 - ax) * ay,
                        emphasis * ax * ay,
                    ],
                });
            }
        }
        Self {
            n_rho,
            n_theta,
            log_step,
            taps,
        }
    }

    /// Sample the magnitude of `spectrum` into `out` (`n_theta × n_rho`,
    /// row-major), using `magnitude` as scratch (same length as `spectrum`).
    pub(crate) fn sample(&self, spectrum: &[Complex32], magnitude: &mut [f32], out: &mut [f32]) {
        let mut sum = 0.0f64;
        for (m, c) in magnitude.iter_mut().zip(spectrum) {
            *m = c.norm_sqr().sqrt();
            sum += f64::from(*m);
        }
        // log₂(1 + |F|/mean|F|) compresses the dynamic range, blind to gain;
        // any monotone compression does, as both spectra get the same, so
        // Mitchell's piecewise-linear log₂ from the float's bits serves (it
        // vectorises, libm's does not).
        let inv_mean = (magnitude.len() as f64 / sum.max(f64::MIN_POSITIVE)) as f32;
        for m in magnitude.iter_mut() {
            *m = mitchell_log2(1.0 + *m * inv_mean);
        }
        for (o, tap) in out.iter_mut().zip(&self.taps) {
            *o = tap
                .index
                .iter()
                .zip(&tap.weight)
                .map(|(&i, &w)| magnitude[i as usize] * w)
                .sum();
        }
    }
}

/// Mitchell's approximation of `log₂ x` for `x ≥ 1`: exponent plus mantissa
/// fraction, continuous, monotone, within 0.09 of the true value.
#[inline(always)]
fn mitchell_log2(x: f32) -> f32 {
    /// `2²³`, the mantissa's scale.
    const MANTISSA_SCALE: f32 = 8_388_608.0;
    /// The exponent bias of f32.
    const BIAS: f32 = 127.0;
    x.to_bits() as f32 / MANTISSA_SCALE - BIAS
}
