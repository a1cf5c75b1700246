//! Filter consistency: NEES and NIS against their chi-square expectation,
//! per run and over a Monte-Carlo of runs.
//!
//! With the true offset known (a simulation), a consistent filter of state
//! dimension `n` with `H = I` has, at every step,
//!
//! ```text
//! NEES_k = (x_k − x̂_k)ᵀ P_k⁻¹ (x_k − x̂_k)   ~ χ²_n    (after the update)
//! NIS_k  = y_kᵀ S_k⁻¹ y_k                    ~ χ²_n    (innovation, H = I)
//! ```
//!
//! so both means are `n` (Bar-Shalom, Li & Kirubarajan 2001, §5.4). Above
//! `n` the filter is overconfident (its `P` or `R` too small), below it too
//! cautious.
//!
//! **The 95 % band of a Monte-Carlo mean.** The sum of `N` independent
//! χ²_n is χ²_{N·n}, so the mean of `N` independent samples lies in
//! `[χ²_{N·n}(0.025), χ²_{N·n}(0.975)] / N` with probability 0.95.
//! Innovations of a consistent filter are white, so the NIS band takes `N` =
//! every NIS sample. Successive NEES of one run are correlated (the error
//! carries over), so the NEES band takes `N` = the number of runs: the
//! time-average of identically distributed correlated samples varies no more
//! than one sample does, which makes that band conservative (wide).
//!
//! Which samples: NEES at every step flown (a step flown on prediction too);
//! NIS only at steps whose measurement was used normally
//! ([`crate::StepStatus::Ok`]): gated-out, reset and unreliable steps are
//! excluded, so the NIS mean is that of the measurements the filter took (a
//! gate at probability `p` truncates a consistent χ² only slightly).

use serde::{Deserialize, Serialize};

use crate::NavError;

/// Probability of the band [`ChiSquareMean::band`] reports.
pub const CONSISTENCY_BAND_PROBABILITY: f64 = 0.95;

/// The NEES and NIS of one run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Consistency {
    /// Degrees of freedom of both: the state dimension (3, or 4 with yaw).
    pub dof: usize,
    /// Steps with a NEES.
    pub n_nees: usize,
    /// Mean NEES over them (`None` when there is none).
    pub mean_nees: Option<f64>,
    /// Steps with a NIS of a measurement used normally.
    pub n_nis: usize,
    /// Mean NIS over them (`None` when there is none).
    pub mean_nis: Option<f64>,
}

/// An accumulating [`Consistency`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct ConsistencyAccumulator {
    dof: usize,
    n_nees: usize,
    sum_nees: f64,
    n_nis: usize,
    sum_nis: f64,
}

impl ConsistencyAccumulator {
    /// Starts accumulating a run of state dimension `dof`.
    pub(crate) fn new(dof: usize) -> Self {
        Self {
            dof,
            n_nees: 0,
            sum_nees: 0.0,
            n_nis: 0,
            sum_nis: 0.0,
        }
    }

    /// Adds a step's NEES and NIS (each when there is one and it is finite).
    pub(crate) fn add(&mut self, nees: Option<f64>, nis: Option<f64>) {
        if let Some(v) = nees.filter(|v| v.is_finite()) {
            self.n_nees += 1;
            self.sum_nees += v;
        }
        if let Some(v) = nis.filter(|v| v.is_finite()) {
            self.n_nis += 1;
            self.sum_nis += v;
        }
    }

    pub(crate) fn finish(self) -> Consistency {
        let mean = |sum: f64, n: usize| (n > 0).then(|| sum / n as f64);
        Consistency {
            dof: self.dof,
            n_nees: self.n_nees,
            mean_nees: mean(self.sum_nees, self.n_nees),
            n_nis: self.n_nis,
            mean_nis: mean(self.sum_nis, self.n_nis),
        }
    }
}

/// A Monte-Carlo mean of NEES or NIS beside its chi-square expectation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChiSquareMean {
    /// The mean over every sample of every run.
    pub mean: f64,
    /// Its expectation when consistent: the degrees of freedom.
    pub dof: usize,
    /// Samples averaged.
    pub n_samples: usize,
    /// Independent samples the band assumes (runs for NEES, samples for
    /// NIS; see the module docs).
    pub n_independent: usize,
    /// The 95 % band of the mean when consistent,
    /// `χ²_{N·dof}((1 ∓ 0.95)/2) / N` with `N = n_independent`.
    pub band: [f64; 2],
}

impl ChiSquareMean {
    /// The mean `sum / n_samples` with the band for `n_independent`
    /// independent χ²_dof samples.
    ///
    /// # Errors
    /// No sample, `dof = 0` or `n_independent = 0`.
    pub fn new(
        sum: f64,
        n_samples: usize,
        n_independent: usize,
        dof: usize,
    ) -> Result<Self, NavError> {
        if n_samples == 0 || n_independent == 0 {
            return Err(NavError::InvalidConfig {
                field: "consistency.n_samples",
                value: format!("{n_samples} samples, {n_independent} independent"),
                reason: "a mean needs at least one sample",
            });
        }
        let (lo, hi) =
            kalman::chi_square_interval(CONSISTENCY_BAND_PROBABILITY, n_independent * dof)?;
        let n = n_independent as f64;
        Ok(Self {
            mean: sum / n_samples as f64,
            dof,
            n_samples,
            n_independent,
            band: [lo / n, hi / n],
        })
    }

    /// Whether the mean lies inside the band.
    #[must_use]
    pub fn is_consistent(&self) -> bool {
        self.mean >= self.band[0] && self.mean <= self.band[1]
    }

    /// `mean / dof`: 1 when consistent, above 1 overconfident.
    #[must_use]
    pub fn ratio(&self) -> f64 {
        self.mean / self.dof as f64
    }
}

/// NEES and NIS over a Monte-Carlo of runs.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MonteCarloConsistency {
    /// Runs pooled.
    pub runs: usize,
    /// Mean NEES, band over runs (`None` without samples).
    pub nees: Option<ChiSquareMean>,
    /// Mean NIS, band over samples (`None` without samples).
    pub nis: Option<ChiSquareMean>,
}

/// Pools the [`Consistency`] of several runs (of one state dimension) into
/// Monte-Carlo means with their 95 % bands (see the module docs).
///
/// # Errors
/// Runs of different state dimensions.
pub fn monte_carlo_consistency<'a>(
    runs: impl IntoIterator<Item = &'a Consistency>,
) -> Result<MonteCarloConsistency, NavError> {
    let (mut n_runs, mut dof) = (0usize, None);
    let (mut nees_runs, mut n_nees, mut sum_nees) = (0usize, 0usize, 0.0);
    let (mut n_nis, mut sum_nis) = (0usize, 0.0);
    for c in runs {
        if *dof.get_or_insert(c.dof) != c.dof {
            return Err(NavError::InvalidConfig {
                field: "consistency.dof",
                value: c.dof.to_string(),
                reason: "runs of different state dimensions cannot be pooled",
            });
        }
        n_runs += 1;
        if let Some(mean) = c.mean_nees {
            nees_runs += 1;
            n_nees += c.n_nees;
            sum_nees += mean * c.n_nees as f64;
        }
        if let Some(mean) = c.mean_nis {
            n_nis += c.n_nis;
            sum_nis += mean * c.n_nis as f64;
        }
    }
    let dof = dof.unwrap_or(0);
    Ok(MonteCarloConsistency {
        runs: n_runs,
        nees: (n_nees > 0)
            .then(|| ChiSquareMean::new(sum_nees, n_nees, nees_runs, dof))
            .transpose()?,
        nis: (n_nis > 0)
            .then(|| ChiSquareMean::new(sum_nis, n_nis, n_nis, dof))
            .transpose()?,
    })
}
