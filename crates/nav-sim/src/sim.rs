//! The navigation loop (paper section 3.3) and its records.

use serde::{Deserialize, Serialize};

use motion_model::Status;

use crate::consistency::ConsistencyAccumulator;
use crate::{
    Carrier, CarrierConfig, Consistency, FitSummary, Measure, NavError, OffsetTracker, Plan, Pose,
    PoseDelta, TrackerConfig, UnreliablePolicy,
};

/// Everything the loop needs besides the plan and the measurement source.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoopConfig {
    /// The carrier's true start pose.
    pub start: Pose,
    /// Steps to fly.
    pub iterations: usize,
    /// Steering and motion error.
    pub carrier: CarrierConfig,
    /// The offset filter.
    pub tracker: TrackerConfig,
    /// Seed of the carrier's motion error.
    pub seed: u64,
}

/// What happened to a step's measurement.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum StepStatus {
    /// Measured and used.
    Ok,
    /// No usable measurement; the step was flown on prediction.
    EstimateFailed {
        /// Why (the error message).
        reason: String,
    },
    /// Rejected by the gate once too often in a row: the filter was
    /// re-initialised on this measurement (see `TrackerConfig::reset_after_gated`).
    Reset {
        /// The rejected NIS.
        nis: f64,
        /// The gate bound.
        bound: f64,
    },
    /// Measured but rejected by the NIS gate; flown on prediction.
    GatedOut {
        /// The rejected NIS.
        nis: f64,
        /// The gate bound.
        bound: f64,
    },
    /// Measured, but the source flagged the estimate unreliable and the
    /// tracker's policy is `predict` (`TrackerConfig::unreliable`): not fed
    /// to the filter, flown on prediction.
    Unreliable {
        /// Why (the estimate's `motion_model::Unreliable`, as text).
        reason: String,
    },
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "status", rename_all = "snake_case")]
pub enum RunStatus {
    /// All iterations flown.
    Completed,
    /// The images of step `step` would leave the map; the run stopped there.
    LeftMap {
        /// The step that could not be imaged.
        step: usize,
        /// The true pose then.
        truth: Pose,
    },
}

impl RunStatus {
    /// A short name: `completed` or `left_map`.
    #[must_use]
    pub fn name(&self) -> &'static str {
        match self {
            RunStatus::Completed => "completed",
            RunStatus::LeftMap { .. } => "left_map",
        }
    }
}

/// One step of a run, for plots and tables.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    /// Step index `k`.
    pub step: usize,
    /// True pose `T_k`.
    pub truth: Pose,
    /// Planned pose `P_k`.
    pub planned: Pose,
    /// `T_k − P_k`.
    pub true_offset: PoseDelta,
    /// The measured offset, if any.
    pub measurement: Option<PoseDelta>,
    /// The fit behind it, if any.
    pub fit: Option<FitSummary>,
    /// Filtered offset after the update.
    pub estimate: PoseDelta,
    /// Filter covariance after the update, row-major n×n (n = 3, or 4 with yaw).
    pub covariance: Vec<f64>,
    /// Innovation `z − x̂⁻`, if measured.
    pub innovation: Option<Vec<f64>>,
    /// Innovation covariance, row-major, if measured.
    pub innovation_covariance: Option<Vec<f64>>,
    /// `yᵀ S⁻¹ y`, if measured.
    pub nis: Option<f64>,
    /// The covariance the measurement reported (world frame, row-major
    /// n×n, before any inflation or floor), if any.
    pub measurement_covariance: Option<Vec<f64>>,
    /// The source's confidence in the measurement, if measured.
    pub confidence: Option<f64>,
    /// `(x_true − x̂)ᵀ P⁻¹ (x_true − x̂)` of the estimate after the update
    /// against `true_offset` (χ²_n when consistent); `None` if `P` could
    /// not be factored.
    pub nees: Option<f64>,
    /// The correction commanded for the next step.
    pub correction: PoseDelta,
    /// The carrier's random motion error on the way to the next step.
    pub motion_error: PoseDelta,
    /// What happened to the measurement.
    pub status: StepStatus,
}

/// A finished run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    /// How it ended.
    pub status: RunStatus,
    /// One record per step flown.
    pub records: Vec<StepRecord>,
    /// Steps flown.
    pub iterations_flown: usize,
    /// The true pose at the end.
    pub final_truth: Pose,
    /// The planned pose at the end.
    pub final_planned: Pose,
    /// `final_truth − final_planned` (the paper's Table 1 quantity, signed).
    pub final_error: PoseDelta,
    /// Steps whose estimate failed.
    pub n_failed_steps: usize,
    /// Steps whose measurement was gated out.
    pub n_gated_steps: usize,
    /// Steps that re-initialised the filter.
    pub n_reset_steps: usize,
    /// Steps whose estimate the source flagged unreliable; under the
    /// `predict` policy these flew on prediction ([`StepStatus::Unreliable`]),
    /// under `use` they were fed to the filter as usual.
    pub n_unreliable_steps: usize,
    /// NEES and NIS means of the run against their degrees of freedom.
    pub consistency: Consistency,
}

/// Flies the loop:
///
/// 1. stop with [`RunStatus::LeftMap`] if step `k` cannot be imaged;
/// 2. measure the offset `z_k ≈ T_k − P_k` (reference image at `P_k`, live
///    image at `T_k`, align, convert), handing the filter's prediction `x̂_k`
///    to the measurement as its prior ([`Measure::measure_from`]);
/// 3. Kalman update with `z_k` (gated), `R` fixed or from the measured
///    covariance (`TrackerConfig::measurement_noise`); a failed, gated-out or
///    (under the `predict` policy) unreliable measurement leaves the
///    prediction as the estimate and is counted; after
///    `reset_after_gated` rejections in a row the filter restarts from its
///    prior and the measurement; the NEES of the estimate against the true
///    offset is recorded;
/// 4. command `c_k = g ⊙ x̂_k`;
/// 5. fly `T_{k+1} = T_k + (P_{k+1} − P_k) − c_k + w_k`;
/// 6. predict `x̂_{k+1} = x̂_k − c_k`, `P += Q`.
///
/// # Errors
/// An invalid configuration, a plan shorter than `iterations + 1` poses, a
/// filter prediction that overflows. Measurement failures are not errors.
pub fn navigate<M: Measure + ?Sized>(
    config: &LoopConfig,
    plan: &Plan,
    measure: &mut M,
) -> Result<RunResult, NavError> {
    if plan.len() < config.iterations + 1 {
        return Err(NavError::PlanTooShort {
            needed: config.iterations + 1,
            found: plan.len(),
        });
    }
    let mut carrier = Carrier::new(config.start, config.carrier, config.seed)?;
    let mut tracker = OffsetTracker::new(&config.tracker)?;
    let mut records = Vec::with_capacity(config.iterations);
    let mut status = RunStatus::Completed;
    let (mut n_failed_steps, mut n_gated_steps, mut n_reset_steps) = (0, 0, 0);
    let mut n_unreliable_steps = 0;
    let mut consistency = ConsistencyAccumulator::new(tracker.dim());
    let poses = plan.poses();
    for (k, planned) in poses.iter().enumerate().take(config.iterations) {
        let truth = carrier.pose();
        if !measure.contains(planned, &truth) {
            status = RunStatus::LeftMap { step: k, truth };
            break;
        }
        let mut record_measurement = None;
        let mut fit = None;
        let mut measurement_covariance = None;
        let mut confidence = None;
        let mut innovation = None;
        let mut step_status = StepStatus::Ok;
        let prior = tracker.estimate();
        let outcome = measure
            .measure_from(planned, &truth, k, Some(&prior))
            .and_then(|m| {
                if m.offset.is_finite() {
                    Ok(m)
                } else {
                    Err(NavError::NonFiniteMeasurement { step: k })
                }
            });
        match outcome {
            Ok(m) => {
                record_measurement = Some(m.offset);
                fit = m.fit;
                confidence = Some(m.confidence);
                let n = tracker.dim();
                measurement_covariance = m
                    .covariance
                    .map(|c| (0..n * n).map(|k| c[k / n][k % n]).collect::<Vec<f64>>());
                let unreliable = match m.status {
                    Status::Ok => None,
                    Status::Unreliable(why) => Some(why.to_string()),
                    // A status this version does not know: not trusted.
                    _ => Some("unreliable".to_string()),
                };
                if unreliable.is_some() {
                    n_unreliable_steps += 1;
                }
                let update = match (unreliable, config.tracker.unreliable) {
                    (Some(reason), UnreliablePolicy::Predict) => {
                        step_status = StepStatus::Unreliable { reason };
                        None
                    }
                    _ => Some(tracker.update_measured(&m.offset, m.covariance.as_ref())),
                };
                match update {
                    None => {}
                    Some(Ok(update)) => {
                        let bound = update.gate_bound.unwrap_or(f64::INFINITY);
                        if update.reset {
                            n_reset_steps += 1;
                            step_status = StepStatus::Reset {
                                nis: update.nis,
                                bound,
                            };
                        } else if !update.accepted {
                            n_gated_steps += 1;
                            step_status = StepStatus::GatedOut {
                                nis: update.nis,
                                bound,
                            };
                        }
                        innovation = Some(update);
                    }
                    Some(Err(e)) => {
                        n_failed_steps += 1;
                        step_status = StepStatus::EstimateFailed {
                            reason: e.to_string(),
                        };
                    }
                }
            }
            Err(e) => {
                n_failed_steps += 1;
                step_status = StepStatus::EstimateFailed {
                    reason: e.to_string(),
                };
            }
        }
        let estimate = tracker.estimate();
        let covariance = tracker.covariance();
        let true_offset = truth.offset_from(planned);
        let nees = tracker.nees(&true_offset).ok();
        let nis = innovation.as_ref().map(|u| u.nis);
        consistency.add(nees, nis.filter(|_| step_status == StepStatus::Ok));
        let correction = carrier.config().correction(&estimate);
        let motion_error = carrier.fly(&plan.increment(k), &correction);
        tracker.predict(&correction)?;
        records.push(StepRecord {
            step: k,
            truth,
            planned: *planned,
            true_offset,
            measurement: record_measurement,
            fit,
            estimate,
            covariance,
            nis,
            measurement_covariance,
            confidence,
            nees,
            innovation_covariance: innovation.as_ref().map(|u| u.innovation_covariance.clone()),
            innovation: innovation.map(|u| u.innovation),
            correction,
            motion_error,
            status: step_status,
        });
    }
    let iterations_flown = records.len();
    let final_truth = carrier.pose();
    let final_planned = poses
        .get(iterations_flown)
        .copied()
        .unwrap_or(*planned_last(poses));
    Ok(RunResult {
        status,
        records,
        iterations_flown,
        final_truth,
        final_planned,
        final_error: final_truth.offset_from(&final_planned),
        n_failed_steps,
        n_gated_steps,
        n_reset_steps,
        n_unreliable_steps,
        consistency: consistency.finish(),
    })
}

fn planned_last(poses: &[Pose]) -> &Pose {
    // `Plan` is never empty.
    static ORIGIN: Pose = Pose {
        x_m: 0.0,
        y_m: 0.0,
        z_m: 1.0,
        yaw_rad: 0.0,
    };
    poses.last().unwrap_or(&ORIGIN)
}

impl StepStatus {
    /// A short name: `ok`, `estimate_failed`, `gated_out`, `reset` or
    /// `unreliable`.
    #[must_use]
    pub fn name(&self) -> &'static str {
        match self {
            StepStatus::Ok => "ok",
            StepStatus::EstimateFailed { .. } => "estimate_failed",
            StepStatus::GatedOut { .. } => "gated_out",
            StepStatus::Reset { .. } => "reset",
            StepStatus::Unreliable { .. } => "unreliable",
        }
    }
}

/// Header of [`RunResult::records_csv`].
pub const RECORDS_CSV_HEADER: &str = "step,true_x_m,true_y_m,true_z_m,planned_x_m,planned_y_m,planned_z_m,error_x_m,error_y_m,error_z_m,measured_x_m,measured_y_m,measured_z_m,estimate_x_m,estimate_y_m,estimate_z_m,sigma_x_m,sigma_y_m,sigma_z_m,nis,status,reason,nees";

impl RunResult {
    /// One CSV row per step under [`RECORDS_CSV_HEADER`]: true and planned
    /// pose, true offset, measurement (empty when none), filtered estimate,
    /// its standard deviations, NIS (empty when none), status, the reason
    /// of a failed or unreliable estimate (quoted) and the NEES (empty when
    /// none). Metres, six decimals.
    #[must_use]
    pub fn records_csv(&self) -> String {
        let mut out = String::from(RECORDS_CSV_HEADER);
        out.push('\n');
        let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.6}"));
        for r in &self.records {
            let m = r.measurement;
            let n = (r.covariance.len() as f64).sqrt().round() as usize;
            let sigma = |k: usize| {
                r.covariance
                    .get(k * n + k)
                    .map_or(String::new(), |v| format!("{:.6}", v.max(0.0).sqrt()))
            };
            let reason = match &r.status {
                StepStatus::EstimateFailed { reason } | StepStatus::Unreliable { reason } => {
                    reason.replace(['"', '\n'], "'")
                }
                _ => String::new(),
            };
            out.push_str(&format!(
                "{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{},{},{},{:.6},{:.6},{:.6},{},{},{},{},{},\"{}\",{}\n",
                r.step,
                r.truth.x_m,
                r.truth.y_m,
                r.truth.z_m,
                r.planned.x_m,
                r.planned.y_m,
                r.planned.z_m,
                r.true_offset.dx_m,
                r.true_offset.dy_m,
                r.true_offset.dz_m,
                opt(m.map(|m| m.dx_m)),
                opt(m.map(|m| m.dy_m)),
                opt(m.map(|m| m.dz_m)),
                r.estimate.dx_m,
                r.estimate.dy_m,
                r.estimate.dz_m,
                sigma(0),
                sigma(1),
                sigma(2),
                opt(r.nis),
                r.status.name(),
                reason,
                opt(r.nees),
            ));
        }
        out
    }
}
