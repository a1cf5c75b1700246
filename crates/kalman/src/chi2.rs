//! The chi-square distribution: CDF through the regularised incomplete gamma
//! function, quantile by bracketing and bisection, and the NIS gate.

use crate::KalmanError;

/// Relative accuracy of the series and continued fraction.
const SERIES_EPS: f64 = 1e-16;
/// Floor that keeps Lentz's continued fraction away from division by zero.
const LENTZ_TINY: f64 = 1e-300;
/// Cap on series / continued-fraction terms (convergence takes far fewer).
const MAX_TERMS: usize = 10_000;
/// Bisection steps for the quantile (each halves the bracket).
const BISECTION_STEPS: usize = 200;

/// `ln Γ(x)` for `x > 0`, Lanczos approximation (g = 7, 9 terms), relative
/// error about 1e-15.
#[must_use]
pub fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const COEF: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Γ(x) Γ(1 − x) = π / sin(πx).
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).abs().ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut sum = COEF[0];
    for (i, c) in COEF.iter().enumerate().skip(1) {
        sum += c / (x + i as f64);
    }
    let t = x + G + 0.5;
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + sum.ln()
}

/// `exp(−x + a ln x − ln Γ(a))`, the common prefactor.
fn gamma_prefactor(a: f64, x: f64) -> f64 {
    (-x + a * x.ln() - ln_gamma(a)).exp()
}

/// Series for `P(a, x)`, good for `x < a + 1`.
fn lower_series(a: f64, x: f64) -> f64 {
    let mut term = 1.0 / a;
    let mut sum = term;
    for n in 1..MAX_TERMS {
        term *= x / (a + n as f64);
        sum += term;
        if term.abs() < sum.abs() * SERIES_EPS {
            break;
        }
    }
    sum * gamma_prefactor(a, x)
}

/// Continued fraction (modified Lentz) for `Q(a, x)`, good for `x ≥ a + 1`.
fn upper_fraction(a: f64, x: f64) -> f64 {
    let mut b = x + 1.0 - a;
    let mut c = 1.0 / LENTZ_TINY;
    let mut d = 1.0 / b;
    let mut h = d;
    for i in 1..MAX_TERMS {
        let an = -(i as f64) * (i as f64 - a);
        b += 2.0;
        d = an * d + b;
        if d.abs() < LENTZ_TINY {
            d = LENTZ_TINY;
        }
        c = b + an / c;
        if c.abs() < LENTZ_TINY {
            c = LENTZ_TINY;
        }
        d = 1.0 / d;
        let delta = d * c;
        h *= delta;
        if (delta - 1.0).abs() < SERIES_EPS {
            break;
        }
    }
    gamma_prefactor(a, x) * h
}

/// Regularised lower incomplete gamma `P(a, x) = γ(a, x) / Γ(a)` for `a > 0`,
/// `x ≥ 0` (0 for `x ≤ 0`).
#[must_use]
pub fn regularized_lower_gamma(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        0.0
    } else if x < a + 1.0 {
        lower_series(a, x)
    } else {
        1.0 - upper_fraction(a, x)
    }
}

/// Regularised upper incomplete gamma `Q(a, x) = 1 − P(a, x)`, computed
/// directly in the tail so that small values keep their precision.
#[must_use]
pub fn regularized_upper_gamma(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        1.0
    } else if x < a + 1.0 {
        1.0 - lower_series(a, x)
    } else {
        upper_fraction(a, x)
    }
}

/// Chi-square CDF with `dof` degrees of freedom: `F(x) = P(dof/2, x/2)`.
///
/// # Errors
/// [`KalmanError::InvalidDegreesOfFreedom`] for `dof = 0`.
pub fn chi_square_cdf(x: f64, dof: usize) -> Result<f64, KalmanError> {
    if dof == 0 {
        return Err(KalmanError::InvalidDegreesOfFreedom { dof });
    }
    Ok(regularized_lower_gamma(dof as f64 / 2.0, x / 2.0))
}

/// The chi-square quantile: the `x` with `F(x) = probability` for `dof`
/// degrees of freedom.
///
/// Solved by doubling an upper bracket and bisecting to full `f64`
/// precision; above the median the upper tail `Q` is matched instead of
/// `1 − P` so that probabilities close to 1 stay accurate.
///
/// # Errors
/// `probability` outside (0, 1) or `dof = 0`.
pub fn chi_square_quantile(probability: f64, dof: usize) -> Result<f64, KalmanError> {
    if !(probability > 0.0 && probability < 1.0) {
        return Err(KalmanError::InvalidProbability { probability });
    }
    if dof == 0 {
        return Err(KalmanError::InvalidDegreesOfFreedom { dof });
    }
    let a = dof as f64 / 2.0;
    let tail = 1.0 - probability;
    let use_upper = probability > 0.5;
    // `below(x)` is true while x is under the quantile.
    let below = |x: f64| {
        if use_upper {
            regularized_upper_gamma(a, x / 2.0) > tail
        } else {
            regularized_lower_gamma(a, x / 2.0) < probability
        }
    };
    let mut lo = 0.0_f64;
    let mut hi = (dof as f64).max(1.0);
    while below(hi) {
        lo = hi;
        hi *= 2.0;
    }
    for _ in 0..BISECTION_STEPS {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if below(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(0.5 * (lo + hi))
}

/// The central interval holding `probability` of the chi-square mass:
/// `(quantile((1 − p)/2), quantile((1 + p)/2))`.
///
/// # Errors
/// `probability` outside (0, 1) or `dof = 0`.
pub fn chi_square_interval(probability: f64, dof: usize) -> Result<(f64, f64), KalmanError> {
    if !(probability > 0.0 && probability < 1.0) {
        return Err(KalmanError::InvalidProbability { probability });
    }
    Ok((
        chi_square_quantile((1.0 - probability) / 2.0, dof)?,
        chi_square_quantile((1.0 + probability) / 2.0, dof)?,
    ))
}

/// A validation gate on the NIS: a measurement of dimension `dof` is
/// accepted when `NIS ≤ χ²_dof(probability)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChiSquareGate {
    /// Probability that a consistent measurement passes.
    pub probability: f64,
    /// Measurement dimension (degrees of freedom).
    pub dof: usize,
    /// The bound `χ²_dof(probability)`.
    pub bound: f64,
}

impl ChiSquareGate {
    /// The gate that passes `probability` of consistent measurements of
    /// dimension `dof`.
    ///
    /// # Errors
    /// `probability` outside (0, 1) or `dof = 0`.
    pub fn new(probability: f64, dof: usize) -> Result<Self, KalmanError> {
        Ok(Self {
            probability,
            dof,
            bound: chi_square_quantile(probability, dof)?,
        })
    }

    /// Whether a NIS passes (NaN never passes).
    #[must_use]
    pub fn accepts(&self, nis: f64) -> bool {
        nis <= self.bound
    }
}
