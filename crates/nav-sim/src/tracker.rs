//! The Kalman offset tracker: state = offset of the carrier from its plan,
//! control = the commanded correction.

use kalman::{ChiSquareGate, Col, GatedUpdate, KalmanFilter, Mat};
use serde::{Deserialize, Serialize};

use crate::{MeasurementCovariance, NavError, PoseDelta};

/// Yaw tracking: adds the heading offset as a fourth state.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct YawTracking {
    /// Prior σ of the heading offset, radians.
    pub initial_sigma_rad: f64,
    /// Process σ per step, radians.
    pub process_sigma_rad: f64,
    /// Measurement σ, radians.
    pub measurement_sigma_rad: f64,
}

/// Where the measurement noise `R` of each update comes from.
///
/// TOML: a `[tracker.measurement_noise]` table with `kind = "fixed"` or
/// `kind = "from_estimate"` and the latter's fields; a scenario without it
/// is `fixed` (the behaviour before the estimates carried a covariance).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
#[non_exhaustive]
pub enum MeasurementNoise {
    /// `R = diag(measurement_sigma²)` every step (the paper preset).
    #[default]
    Fixed,
    /// `R = inflation · C + diag(floor²)`, with `C` the covariance the
    /// measurement reports ([`crate::Measurement::covariance`], world
    /// frame); a measurement without one gets the fixed `R`. The inflation
    /// and the additive floor keep a too-optimistic covariance (the fit's
    /// `σ²·N⁻¹` ignores the spatial correlation of its residuals) from making
    /// the filter overconfident. [`MeasurementNoise::real`] gives the values
    /// measured for the default aligner.
    FromEstimate {
        /// Factor on the reported covariance (≥ 1).
        inflation: f64,
        /// Standard deviation added in quadrature in X, Y, Z, metres (> 0).
        floor_sigma_m: [f64; 3],
        /// The same for the heading, radians (> 0 when yaw is tracked).
        #[serde(default)]
        floor_sigma_rad: f64,
    },
}

/// The inflation of [`MeasurementNoise::real`]: the default aligner's raw
/// covariance is optimistic by a variance factor of about 30 (median of
/// `(z − x)ᵀ C⁻¹ (z − x)` over 600 measurements of the `real` preset, 8
/// seeds, against the median of χ²_3; per axis the RMS error is 0.056 m for
/// a reported 0.009 m in X/Y and 0.24 m for 0.062 m in Z). Measured with
/// `cargo run --release -p nav-sim --example covariance_honesty -- real 8 25 0.03`:
/// mean NEES 2.85 (band 1.55–4.92), mean NIS 3.07 (band 2.81–3.20), dof 3;
/// with the raw covariance (inflation 1, floor 1 mm) the NEES mean is 100.
pub const REAL_COVARIANCE_INFLATION: f64 = 25.0;
/// The X/Y floor of [`MeasurementNoise::real`], metres (about half the
/// measured X/Y error, so it matters only when the covariance collapses).
pub const REAL_FLOOR_SIGMA_XY_M: f64 = 0.03;
/// The Z floor of [`MeasurementNoise::real`], metres.
pub const REAL_FLOOR_SIGMA_Z_M: f64 = 0.06;
/// The heading floor of [`MeasurementNoise::real`], radians.
pub const REAL_FLOOR_SIGMA_RAD: f64 = 1e-3;

impl MeasurementNoise {
    /// `from_estimate` with the inflation and floor measured on the `real`
    /// preset ([`crate::Scenario::real`]).
    #[must_use]
    pub fn real() -> Self {
        Self::FromEstimate {
            inflation: REAL_COVARIANCE_INFLATION,
            floor_sigma_m: [
                REAL_FLOOR_SIGMA_XY_M,
                REAL_FLOOR_SIGMA_XY_M,
                REAL_FLOOR_SIGMA_Z_M,
            ],
            floor_sigma_rad: REAL_FLOOR_SIGMA_RAD,
        }
    }

    /// `true` for [`MeasurementNoise::Fixed`].
    #[must_use]
    pub fn is_fixed(&self) -> bool {
        matches!(self, Self::Fixed)
    }
}

/// What the loop does with an estimate its aligner flags unreliable
/// (`motion_model::Status::Unreliable`: not converged, low correlation,
/// ill-conditioned, too little overlap, implausible warp).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum UnreliablePolicy {
    /// Feed it to the filter like any other (the gate may still reject it):
    /// the behaviour before the estimates carried a status, and the default
    /// of a scenario that does not say, so an old file flies as it did.
    #[default]
    Use,
    /// Do not feed it: fly the step on prediction and record it as
    /// `StepStatus::Unreliable` (the `real` preset).
    Predict,
}

impl UnreliablePolicy {
    /// `true` for [`UnreliablePolicy::Use`].
    #[must_use]
    pub fn is_use(&self) -> bool {
        matches!(self, Self::Use)
    }
}

/// The offset tracker's noise model and gate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackerConfig {
    /// Prior σ of the offset in X, Y, Z, metres (the prior mean is zero:
    /// the carrier believes it is on the plan).
    pub initial_sigma_m: [f64; 3],
    /// Process σ per step in X, Y, Z, metres (the carrier's motion error).
    pub process_sigma_m: [f64; 3],
    /// Measurement σ of the image offset in X, Y, Z, metres.
    pub measurement_sigma_m: [f64; 3],
    /// Chi-square gate probability on the NIS; `None` accepts every
    /// measurement.
    pub gate_probability: Option<f64>,
    /// Re-initialise the filter on the measurement when the gate has
    /// rejected this many measurements in a row (a filter that accepted one
    /// bad early measurement would otherwise reject every good one after
    /// it); `None` never resets.
    #[serde(default)]
    pub reset_after_gated: Option<usize>,
    /// What an estimate flagged unreliable does (default `use`).
    #[serde(default, skip_serializing_if = "UnreliablePolicy::is_use")]
    pub unreliable: UnreliablePolicy,
    /// Track the heading too.
    #[serde(default)]
    pub yaw: Option<YawTracking>,
    /// Where `R` comes from (default `fixed`: `measurement_sigma_m`).
    #[serde(default, skip_serializing_if = "MeasurementNoise::is_fixed")]
    pub measurement_noise: MeasurementNoise,
}

impl TrackerConfig {
    /// The paper preset; see [`crate::Scenario::paper`].
    #[must_use]
    pub fn paper() -> Self {
        Self {
            initial_sigma_m: [100.0, 100.0, 200.0],
            process_sigma_m: [2.0; 3],
            measurement_sigma_m: [1.5, 1.5, 5.0],
            gate_probability: Some(0.999),
            reset_after_gated: Some(3),
            unreliable: UnreliablePolicy::Use,
            yaw: None,
            measurement_noise: MeasurementNoise::Fixed,
        }
    }

    /// The paper preset with `R` from each estimate's covariance
    /// ([`MeasurementNoise::real`]) and unreliable estimates flown on
    /// prediction; see [`crate::Scenario::real`].
    #[must_use]
    pub fn real() -> Self {
        Self {
            unreliable: UnreliablePolicy::Predict,
            measurement_noise: MeasurementNoise::real(),
            ..Self::paper()
        }
    }

    /// State dimension: 3, or 4 with yaw.
    #[must_use]
    pub fn dim(&self) -> usize {
        if self.yaw.is_some() { 4 } else { 3 }
    }

    fn sigmas(&self) -> ([f64; 4], [f64; 4], [f64; 4]) {
        let yaw = self.yaw.unwrap_or(YawTracking {
            initial_sigma_rad: 0.0,
            process_sigma_rad: 0.0,
            measurement_sigma_rad: 0.0,
        });
        let [a, b, c] = self.initial_sigma_m;
        let [d, e, f] = self.process_sigma_m;
        let [g, h, i] = self.measurement_sigma_m;
        (
            [a, b, c, yaw.initial_sigma_rad],
            [d, e, f, yaw.process_sigma_rad],
            [g, h, i, yaw.measurement_sigma_rad],
        )
    }

    /// # Errors
    /// Non-finite or negative sigmas, a zero initial or measurement sigma,
    /// a gate probability outside (0, 1).
    pub fn validate(&self) -> Result<(), NavError> {
        let n = self.dim();
        let (initial, process, measurement) = self.sigmas();
        for (field, values, positive) in [
            ("tracker.initial_sigma", initial, true),
            ("tracker.process_sigma", process, false),
            ("tracker.measurement_sigma", measurement, true),
        ] {
            for &value in &values[..n] {
                let ok = value.is_finite() && if positive { value > 0.0 } else { value >= 0.0 };
                if !ok {
                    return Err(NavError::InvalidConfig {
                        field,
                        value: value.to_string(),
                        reason: if positive {
                            "must be finite and positive"
                        } else {
                            "must be finite and non-negative"
                        },
                    });
                }
            }
        }
        if let MeasurementNoise::FromEstimate {
            inflation,
            floor_sigma_m,
            floor_sigma_rad,
        } = self.measurement_noise
        {
            if !(inflation.is_finite() && inflation >= 1.0) {
                return Err(NavError::InvalidConfig {
                    field: "tracker.measurement_noise.inflation",
                    value: inflation.to_string(),
                    reason: "must be finite and at least 1 (an inflation below 1 would trust the estimate more than it says)",
                });
            }
            let floors = [
                floor_sigma_m[0],
                floor_sigma_m[1],
                floor_sigma_m[2],
                floor_sigma_rad,
            ];
            if let Some(bad) = floors[..n].iter().find(|v| !(v.is_finite() && **v > 0.0)) {
                return Err(NavError::InvalidConfig {
                    field: "tracker.measurement_noise.floor_sigma",
                    value: bad.to_string(),
                    reason: "must be finite and positive (it keeps R positive definite)",
                });
            }
        }
        if self.reset_after_gated == Some(0) {
            return Err(NavError::InvalidConfig {
                field: "tracker.reset_after_gated",
                value: "0".into(),
                reason: "must be at least 1",
            });
        }
        if let Some(p) = self.gate_probability
            && !(p > 0.0 && p < 1.0)
        {
            return Err(NavError::InvalidConfig {
                field: "tracker.gate_probability",
                value: p.to_string(),
                reason: "must be in (0, 1)",
            });
        }
        Ok(())
    }
}

/// The filter of the navigation loop:
///
/// ```text
/// state        x_k = T_k − P_k              (offset of true from planned pose)
/// predict      x_{k+1} = x_k − c_k + w_k     F = I, B = −I, Q = diag(σ_process²)
/// measurement  z_k = x_k + v_k               H = I, R = diag(σ_measurement²)
///                                            or R_k = k·C_k + diag(floor²)
/// ```
///
/// with `C_k` the covariance the measurement reports, when the
/// configuration asks for it ([`MeasurementNoise`]).
///
/// since the carrier flies `T_{k+1} = T_k + (P_{k+1} − P_k) − c_k + w_k`.
#[derive(Clone, Debug)]
pub struct OffsetTracker {
    filter: KalmanFilter,
    f: Mat<f64>,
    b: Mat<f64>,
    q: Mat<f64>,
    h: Mat<f64>,
    r: Mat<f64>,
    gate: Option<ChiSquareGate>,
    initial: KalmanFilter,
    reset_after_gated: Option<usize>,
    consecutive_gated: usize,
    noise: MeasurementNoise,
}

/// What the tracker did with a measurement.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackerUpdate {
    /// Whether the measurement was used (passed the gate, or reset the filter).
    pub accepted: bool,
    /// The gate rejected it, but it was the `reset_after_gated`-th rejection
    /// in a row, so the filter was re-initialised from its prior and this
    /// measurement. `innovation` and `nis` are those of the rejection.
    pub reset: bool,
    /// The innovation `z − x̂⁻`.
    pub innovation: Vec<f64>,
    /// The innovation covariance, row-major.
    pub innovation_covariance: Vec<f64>,
    /// `yᵀ S⁻¹ y`.
    pub nis: f64,
    /// The gate bound, if gated.
    pub gate_bound: Option<f64>,
}

fn diagonal(values: &[f64]) -> Mat<f64> {
    Mat::from_fn(values.len(), values.len(), |i, j| {
        if i == j { values[i] } else { 0.0 }
    })
}

fn to_state(delta: &PoseDelta, n: usize) -> Col<f64> {
    let values = delta.to_array();
    Col::from_fn(n, |i| values[i])
}

impl OffsetTracker {
    /// A tracker with prior mean zero offset.
    ///
    /// # Errors
    /// An invalid configuration.
    pub fn new(config: &TrackerConfig) -> Result<Self, NavError> {
        config.validate()?;
        let n = config.dim();
        let (initial, process, measurement) = config.sigmas();
        let square = |s: [f64; 4]| s.map(|v| v * v);
        let filter = KalmanFilter::new(Col::zeros(n), diagonal(&square(initial)[..n]))?;
        let gate = config
            .gate_probability
            .map(|p| ChiSquareGate::new(p, n))
            .transpose()?;
        Ok(Self {
            initial: filter.clone(),
            reset_after_gated: config.reset_after_gated,
            consecutive_gated: 0,
            filter,
            f: Mat::identity(n, n),
            b: -Mat::<f64>::identity(n, n),
            q: diagonal(&square(process)[..n]),
            h: Mat::identity(n, n),
            r: diagonal(&square(measurement)[..n]),
            gate,
            noise: config.measurement_noise,
        })
    }

    /// The measurement noise `R` (row-major `n × n`) an update with a
    /// measurement reporting `covariance` would use: the fixed
    /// `diag(measurement_sigma²)`, or under
    /// [`MeasurementNoise::FromEstimate`] `inflation · C + diag(floor²)`
    /// (`C` symmetrised; the fixed `R` when there is no covariance).
    ///
    /// # Errors
    /// A non-finite covariance under `from_estimate`.
    pub fn measurement_noise(
        &self,
        covariance: Option<&MeasurementCovariance>,
    ) -> Result<Vec<f64>, NavError> {
        let r = self.noise_matrix(covariance)?;
        let n = self.dim();
        Ok((0..n * n).map(|k| r[(k / n, k % n)]).collect())
    }

    fn noise_matrix(
        &self,
        covariance: Option<&MeasurementCovariance>,
    ) -> Result<Mat<f64>, NavError> {
        let n = self.dim();
        match (self.noise, covariance) {
            (
                MeasurementNoise::FromEstimate {
                    inflation,
                    floor_sigma_m,
                    floor_sigma_rad,
                },
                Some(c),
            ) => {
                if c.iter().flatten().any(|v| !v.is_finite()) {
                    return Err(NavError::NonFiniteCovariance);
                }
                let floor = [
                    floor_sigma_m[0],
                    floor_sigma_m[1],
                    floor_sigma_m[2],
                    floor_sigma_rad,
                ];
                Ok(Mat::from_fn(n, n, |i, j| {
                    let symmetric = 0.5 * (c[i][j] + c[j][i]);
                    inflation * symmetric + if i == j { floor[i] * floor[i] } else { 0.0 }
                }))
            }
            _ => Ok(self.r.clone()),
        }
    }

    /// The normalised estimation error squared of the current estimate
    /// against the true offset (known in simulation):
    /// `(x_true − x̂)ᵀ P⁻¹ (x_true − x̂)`, χ² with [`OffsetTracker::dim`]
    /// degrees of freedom when the filter is consistent.
    ///
    /// # Errors
    /// A non-finite truth or a covariance that is not positive definite.
    pub fn nees(&self, true_offset: &PoseDelta) -> Result<f64, NavError> {
        let truth = to_state(true_offset, self.dim());
        Ok(self.filter.nees(truth.as_ref())?)
    }

    /// State dimension (3 or 4).
    #[must_use]
    pub fn dim(&self) -> usize {
        self.filter.dim()
    }

    /// The filtered offset (yaw 0 when not tracked).
    #[must_use]
    pub fn estimate(&self) -> PoseDelta {
        let mut values = [0.0; 4];
        for (i, v) in values.iter_mut().enumerate().take(self.dim()) {
            *v = self.filter.state()[i];
        }
        PoseDelta::from_array(values)
    }

    /// The state covariance, row-major `n × n`.
    #[must_use]
    pub fn covariance(&self) -> Vec<f64> {
        let p = self.filter.covariance();
        let n = self.dim();
        (0..n * n).map(|k| p[(k / n, k % n)]).collect()
    }

    /// Measurement update with a measured offset (gated if configured) and
    /// the fixed `R`, whatever the configured [`MeasurementNoise`].
    ///
    /// # Errors
    /// Non-finite measurement or a failed update (the filter is unchanged).
    pub fn update(&mut self, measured: &PoseDelta) -> Result<TrackerUpdate, NavError> {
        let r = self.r.clone();
        self.update_with_noise(measured, &r)
    }

    /// Measurement update with a measured offset and the covariance it
    /// reports, `R` as configured ([`OffsetTracker::measurement_noise`]);
    /// gated and reset as [`OffsetTracker::update`]. Under
    /// [`MeasurementNoise::Fixed`] this is exactly [`OffsetTracker::update`].
    ///
    /// # Errors
    /// As [`OffsetTracker::update`], and a non-finite covariance under
    /// `from_estimate`.
    pub fn update_measured(
        &mut self,
        measured: &PoseDelta,
        covariance: Option<&MeasurementCovariance>,
    ) -> Result<TrackerUpdate, NavError> {
        let r = self.noise_matrix(covariance)?;
        self.update_with_noise(measured, &r)
    }

    fn update_with_noise(
        &mut self,
        measured: &PoseDelta,
        r: &Mat<f64>,
    ) -> Result<TrackerUpdate, NavError> {
        let n = self.dim();
        let z = to_state(measured, n);
        let (mut accepted, innovation) = match &self.gate {
            Some(gate) => {
                match self
                    .filter
                    .update_gated(self.h.as_ref(), r.as_ref(), z.as_ref(), gate)?
                {
                    GatedUpdate::Accepted(i) => (true, i),
                    GatedUpdate::Rejected(i) => (false, i),
                }
            }
            None => (
                true,
                self.filter
                    .update(self.h.as_ref(), r.as_ref(), z.as_ref())?,
            ),
        };
        let mut reset = false;
        if accepted {
            self.consecutive_gated = 0;
        } else {
            self.consecutive_gated += 1;
            if self
                .reset_after_gated
                .is_some_and(|n| self.consecutive_gated >= n)
            {
                let mut fresh = self.initial.clone();
                fresh.update(self.h.as_ref(), r.as_ref(), z.as_ref())?;
                self.filter = fresh;
                self.consecutive_gated = 0;
                accepted = true;
                reset = true;
            }
        }
        Ok(TrackerUpdate {
            accepted,
            reset,
            innovation: (0..n).map(|i| innovation.y[i]).collect(),
            innovation_covariance: (0..n * n).map(|k| innovation.s[(k / n, k % n)]).collect(),
            nis: innovation.nis,
            gate_bound: self.gate.map(|g| g.bound),
        })
    }

    /// Time update with the correction the carrier was commanded.
    ///
    /// # Errors
    /// A non-finite correction.
    pub fn predict(&mut self, correction: &PoseDelta) -> Result<(), NavError> {
        let u = to_state(correction, self.dim());
        self.filter.predict_with_control(
            self.f.as_ref(),
            self.q.as_ref(),
            self.b.as_ref(),
            u.as_ref(),
        )?;
        Ok(())
    }
}
