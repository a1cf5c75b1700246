//! The loop with an oracle measurement: convergence to the noise floor,
//! failed and gated steps, leaving the map.

use nav_sim::{
    Measure, Measurement, NavError, OracleMeasure, Pose, PoseDelta, RunResult, RunStatus, Scenario,
    StepStatus, navigate,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

fn run_oracle(scenario: &Scenario) -> Result<RunResult, NavError> {
    let plan = scenario.plan()?;
    let mut oracle = OracleMeasure::exact(scenario.sampling());
    navigate(&scenario.loop_config(), &plan, &mut oracle)
}

fn all_finite(run: &RunResult) -> bool {
    run.records.iter().all(|r| {
        r.estimate.is_finite()
            && r.covariance.iter().all(|v| v.is_finite())
            && r.correction.is_finite()
            && r.nis.is_none_or(f64::is_finite)
            && r.truth.is_valid()
    }) && run.final_error.is_finite()
}

/// Naive reference of the closed loop on one axis with an exact
/// measurement: scalar Kalman (F = 1, B = −1, H = 1) written out by hand,
/// flown for many steps; returns the stationary RMS offset.
fn reference_floor(sigma_w: f64, sigma_r: f64, gain: f64, steps: usize) -> f64 {
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let (q, r) = (sigma_w * sigma_w, sigma_r * sigma_r);
    let (mut offset, mut estimate, mut p) = (0.0_f64, 0.0_f64, 1e4_f64);
    let mut sum_sq = 0.0;
    let burn_in = 1000;
    for k in 0..steps + burn_in {
        let k_gain = p / (p + r);
        estimate += k_gain * (offset - estimate);
        p *= 1.0 - k_gain;
        let correction = gain * estimate;
        let w: f64 = StandardNormal.sample(&mut rng);
        offset += -correction + sigma_w * w;
        estimate -= correction;
        p += q;
        if k >= burn_in {
            sum_sq += offset * offset;
        }
    }
    (sum_sq / steps as f64).sqrt()
}

#[test]
fn oracle_loop_converges_to_the_noise_floor() {
    let base = Scenario::paper();
    let floor = reference_floor(
        base.carrier.motion_sigma_m[0],
        base.tracker.measurement_sigma_m[0],
        base.carrier.gain[0],
        200_000,
    );
    // The reference sits a little above σ_w = 2 m.
    assert!(floor > 2.0 && floor < 3.5, "reference floor {floor}");
    let floor_z = reference_floor(
        base.carrier.motion_sigma_m[2],
        base.tracker.measurement_sigma_m[2],
        base.carrier.gain[2],
        200_000,
    );
    let (mut sum_sq, mut sum, mut count) = ([0.0; 3], [0.0; 3], 0usize);
    for seed in 0..40 {
        let scenario = Scenario {
            seed,
            ..base.clone()
        };
        let run = run_oracle(&scenario).unwrap();
        assert_eq!(run.status, RunStatus::Completed);
        assert_eq!(run.n_failed_steps, 0);
        assert!(all_finite(&run));
        // Skip the transient (56 m / 140 m initial offset).
        for record in &run.records[25..] {
            let o = record.true_offset;
            for (axis, v) in [o.dx_m, o.dy_m, o.dz_m].into_iter().enumerate() {
                sum_sq[axis] += v * v;
                sum[axis] += v;
            }
            count += 1;
        }
    }
    let n = count as f64;
    for axis in 0..3 {
        let rms = (sum_sq[axis] / n).sqrt();
        let mean = sum[axis] / n;
        let expected = if axis == 2 { floor_z } else { floor };
        eprintln!("axis {axis}: rms {rms:.3} m, reference floor {expected:.3} m, mean {mean:.3} m");
        assert!(
            (rms / expected - 1.0).abs() < 0.12,
            "axis {axis}: rms {rms} vs reference floor {expected}"
        );
        assert!(mean.abs() < 0.4, "axis {axis}: mean offset {mean}");
    }
}

#[test]
fn oracle_removes_the_initial_offset_quickly() {
    let run = run_oracle(&Scenario::paper()).unwrap();
    let first = run.records[0].true_offset;
    assert!(
        (first.dx_m - 56.0).abs() < 1e-9
            && (first.dy_m + 56.0).abs() < 1e-9
            && (first.dz_m + 140.0).abs() < 1e-9
    );
    // The first measurement is exact, so the estimate jumps to nearly the
    // truth (the prior σ of 100–200 m dwarfs R).
    let e = run.records[0].estimate;
    assert!(
        (e.dx_m - 56.0).abs() < 0.05 && (e.dz_m + 140.0).abs() < 0.2,
        "{e:?}"
    );
    // Gain 0.5: after 10 steps, 56 m · 2⁻¹⁰ plus noise.
    let later = run.records[10].true_offset;
    assert!(
        later.horizontal_m() < 15.0 && later.dz_m.abs() < 15.0,
        "{later:?}"
    );
}

#[test]
fn same_seed_same_numbers() {
    let a = run_oracle(&Scenario::paper()).unwrap();
    let b = run_oracle(&Scenario::paper()).unwrap();
    assert_eq!(a, b);
    let c = run_oracle(&Scenario {
        seed: 1,
        ..Scenario::paper()
    })
    .unwrap();
    assert_ne!(a.final_error, c.final_error);
}

/// Fails every `period`-th step, or returns NaN, around an exact oracle.
struct Flaky {
    inner: OracleMeasure,
    period: usize,
    nan: bool,
}

impl Measure for Flaky {
    fn measure(
        &mut self,
        planned: &Pose,
        truth: &Pose,
        step: usize,
    ) -> Result<Measurement, NavError> {
        let m = self.inner.measure(planned, truth, step)?;
        if step % self.period == self.period - 1 {
            if self.nan {
                return Ok(Measurement::from_offset(PoseDelta::new(f64::NAN, 0.0, 0.0)));
            }
            return Err(NavError::InvalidConfig {
                field: "test",
                value: step.to_string(),
                reason: "simulated texture-less step",
            });
        }
        Ok(m)
    }
}

#[test]
fn failed_estimates_fly_on_prediction_and_are_counted() {
    let scenario = Scenario::paper();
    let plan = scenario.plan().unwrap();
    for nan in [false, true] {
        let mut flaky = Flaky {
            inner: OracleMeasure::exact(scenario.sampling()),
            period: 3,
            nan,
        };
        let run = navigate(&scenario.loop_config(), &plan, &mut flaky).unwrap();
        assert_eq!(run.status, RunStatus::Completed);
        assert_eq!(run.n_failed_steps, 25, "nan = {nan}");
        assert!(all_finite(&run));
        for record in &run.records {
            let failed = matches!(record.status, StepStatus::EstimateFailed { .. });
            assert_eq!(failed, record.step % 3 == 2);
            if failed {
                assert!(record.nis.is_none());
                // Flown on prediction: the covariance grew instead of shrinking.
                let previous = &run.records[record.step - 1];
                assert!(record.covariance[0] > previous.covariance[0]);
            }
        }
        let e = run.final_error;
        assert!(
            e.dx_m.abs() < 10.0 && e.dy_m.abs() < 10.0 && e.dz_m.abs() < 10.0,
            "{e:?}"
        );
    }
    // Every step failing: nothing is ever measured, the estimate stays at
    // the prior, the carrier flies the plan's increments open loop.
    let mut never = Flaky {
        inner: OracleMeasure::exact(scenario.sampling()),
        period: 1,
        nan: false,
    };
    let run = navigate(&scenario.loop_config(), &plan, &mut never).unwrap();
    assert_eq!(run.n_failed_steps, 75);
    assert!(all_finite(&run));
    assert!(
        run.records
            .iter()
            .all(|r| r.estimate == PoseDelta::default())
    );
    assert!(
        run.final_error.dx_m > 30.0,
        "open loop keeps the initial offset: {:?}",
        run.final_error
    );
}

/// An oracle with one wild measurement.
struct Outlier {
    inner: OracleMeasure,
    at: usize,
}

impl Measure for Outlier {
    fn measure(
        &mut self,
        planned: &Pose,
        truth: &Pose,
        step: usize,
    ) -> Result<Measurement, NavError> {
        let mut m = self.inner.measure(planned, truth, step)?;
        if step == self.at {
            m.offset.dx_m += 300.0;
        }
        Ok(m)
    }
}

#[test]
fn an_outlier_is_gated_out() {
    let scenario = Scenario::paper();
    let plan = scenario.plan().unwrap();
    let mut outlier = Outlier {
        inner: OracleMeasure::exact(scenario.sampling()),
        at: 40,
    };
    let run = navigate(&scenario.loop_config(), &plan, &mut outlier).unwrap();
    assert_eq!(run.n_gated_steps, 1);
    assert!(matches!(run.records[40].status, StepStatus::GatedOut { nis, bound } if nis > bound));
    assert!(run.records[41].true_offset.dx_m.abs() < 12.0);
    // Without the gate the carrier swerves by about gain × K × 300 m.
    let mut ungated = scenario.clone();
    ungated.tracker.gate_probability = None;
    let mut outlier = Outlier {
        inner: OracleMeasure::exact(scenario.sampling()),
        at: 40,
    };
    let run = navigate(&ungated.loop_config(), &plan, &mut outlier).unwrap();
    assert_eq!(run.n_gated_steps, 0);
    assert!(
        run.records[41].true_offset.dx_m < -60.0,
        "{:?}",
        run.records[41].true_offset
    );
}

#[test]
fn leaving_the_map_ends_the_run_with_a_status() {
    let scenario = Scenario::paper();
    let plan = scenario.plan().unwrap();
    // The plan moves +4 m per step in X from 392 m; the carrier starts at 448 m.
    let mut oracle =
        OracleMeasure::exact(scenario.sampling()).with_bounds([0.0, 0.0, 500.0, 2000.0]);
    let run = navigate(&scenario.loop_config(), &plan, &mut oracle).unwrap();
    match &run.status {
        RunStatus::LeftMap { step, truth } => {
            assert!(*step > 5 && *step < 40, "step {step}");
            assert_eq!(run.iterations_flown, *step);
            assert!(truth.x_m > 500.0 || plan.poses()[*step].x_m > 500.0);
        }
        other => panic!("expected LeftMap, got {other:?}"),
    }
    assert_eq!(run.status.name(), "left_map");
    assert!(all_finite(&run));
}

#[test]
fn noisy_oracle_still_meets_the_paper_claim() {
    // σ 0.5 px on translation (1.4 m at 2000 m) and 0.25 % on scale (5 m in Z):
    // the tracker's measurement model.
    let mut worst = [0.0_f64; 3];
    for seed in 0..10 {
        let scenario = Scenario {
            seed,
            ..Scenario::paper()
        };
        let plan = scenario.plan().unwrap();
        let mut oracle =
            OracleMeasure::noisy(scenario.sampling(), 0.5, 0.0025, seed + 100).unwrap();
        let run = navigate(&scenario.loop_config(), &plan, &mut oracle).unwrap();
        let e = run.final_error;
        for (w, v) in worst.iter_mut().zip([e.dx_m, e.dy_m, e.dz_m]) {
            *w = w.max(v.abs());
        }
        // The NIS stays consistent with its χ²₃ model on average.
        let nis: Vec<f64> = run.records[5..].iter().filter_map(|r| r.nis).collect();
        let mean = nis.iter().sum::<f64>() / nis.len() as f64;
        assert!(mean > 1.5 && mean < 5.0, "seed {seed}: mean NIS {mean}");
    }
    assert!(
        worst.iter().all(|&w| w < 10.0),
        "worst final errors {worst:?}"
    );
}

#[test]
fn a_bad_first_measurement_is_recovered_by_a_reset() {
    let scenario = Scenario::paper();
    let plan = scenario.plan().unwrap();
    // Step 0 accepts a measurement 300 m off (the prior is wide); steps 1
    // and 2 are then gated out, step 3 resets the filter.
    let mut outlier = Outlier {
        inner: OracleMeasure::exact(scenario.sampling()),
        at: 0,
    };
    let run = navigate(&scenario.loop_config(), &plan, &mut outlier).unwrap();
    assert!(matches!(run.records[0].status, StepStatus::Ok));
    assert!(matches!(run.records[1].status, StepStatus::GatedOut { .. }));
    assert!(matches!(run.records[2].status, StepStatus::GatedOut { .. }));
    assert!(matches!(run.records[3].status, StepStatus::Reset { .. }));
    assert_eq!((run.n_gated_steps, run.n_reset_steps), (2, 1));
    let e = run.records[3].estimate.dx_m - run.records[3].true_offset.dx_m;
    assert!(e.abs() < 0.1, "estimate after reset off by {e}");
    assert!(run.final_error.dx_m.abs() < 10.0);
    // Without resets the filter stays locked on its bad belief.
    let mut locked = scenario.clone();
    locked.tracker.reset_after_gated = None;
    let mut outlier = Outlier {
        inner: OracleMeasure::exact(scenario.sampling()),
        at: 0,
    };
    let run = navigate(&locked.loop_config(), &plan, &mut outlier).unwrap();
    assert!(run.n_gated_steps > 60, "{}", run.n_gated_steps);
}

#[test]
fn yaw_is_tracked_and_steered_when_enabled() {
    let mut scenario = Scenario::paper();
    scenario.start.yaw_rad = 0.2;
    scenario.carrier.yaw_sigma_rad = 0.005;
    scenario.tracker.yaw = Some(nav_sim::YawTracking {
        initial_sigma_rad: 0.5,
        process_sigma_rad: 0.005,
        measurement_sigma_rad: 0.002,
    });
    let run = run_oracle(&scenario).unwrap();
    assert_eq!(run.records[0].covariance.len(), 16);
    assert!((run.records[0].estimate.dyaw_rad - 0.2).abs() < 1e-3);
    assert!(
        run.records[30..]
            .iter()
            .all(|r| r.true_offset.dyaw_rad.abs() < 0.03)
    );
    let e = run.final_error;
    assert!(
        e.dx_m.abs() < 10.0 && e.dy_m.abs() < 10.0 && e.dz_m.abs() < 10.0,
        "{e:?}"
    );
    // Without yaw tracking the heading error is never corrected.
    scenario.tracker.yaw = None;
    let run = run_oracle(&scenario).unwrap();
    assert_eq!(run.records[0].covariance.len(), 9);
    assert!(run.final_error.dyaw_rad.abs() > 0.1);
}
