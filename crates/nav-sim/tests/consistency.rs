//! The filter fed by the measured covariance: R from the estimate, its
//! consistency (NEES, NIS) on the oracle, unreliable steps flown on
//! prediction, and the fixed-R path unchanged.

// Helpers outside `#[test]` functions unwrap too (the clippy.toml allowance
// covers only the tests themselves).
#![allow(clippy::unwrap_used)]

use motion_model::{Affine, GroundSampling};
use nav_sim::{
    EstimateStatus, Measure, Measurement, MeasurementNoise, MonteCarloConsistency, NavError,
    OffsetTracker, OracleMeasure, Pose, PoseDelta, RunResult, Scenario, StepStatus, TrackerConfig,
    Unreliable, UnreliablePolicy, monte_carlo_consistency, offset_covariance_from_affine,
    offset_from_affine,
};
use proptest::prelude::*;

/// σ of the oracle's affine noise: half a pixel of translation (1.4 m at
/// 2000 m) and 0.2 % of scale (4 m of altitude).
const TRANSLATION_SIGMA_PX: f64 = 0.5;
const SCALE_SIGMA: f64 = 0.002;
/// Seeds of the Monte-Carlo.
const RUNS: u64 = 40;

fn from_estimate(inflation: f64, floor: f64) -> MeasurementNoise {
    MeasurementNoise::FromEstimate {
        inflation,
        floor_sigma_m: [floor; 3],
        floor_sigma_rad: floor,
    }
}

fn scenario_with(noise: MeasurementNoise, seed: u64) -> Scenario {
    let mut s = Scenario::paper();
    s.seed = seed;
    s.tracker.measurement_noise = noise;
    s
}

/// Flies `RUNS` seeds with a noisy oracle reporting `scale ×` its true
/// covariance, R from that covariance, and pools their consistency.
fn oracle_monte_carlo(scale: f64) -> (MonteCarloConsistency, Vec<RunResult>) {
    let runs: Vec<RunResult> = (0..RUNS)
        .map(|seed| {
            let s = scenario_with(from_estimate(1.0, 1e-3), 2015 + seed);
            let mut oracle =
                OracleMeasure::noisy(s.sampling(), TRANSLATION_SIGMA_PX, SCALE_SIGMA, 77 + seed)
                    .unwrap()
                    .reporting_covariance(scale)
                    .unwrap();
            nav_sim::navigate(&s.loop_config(), &s.plan().unwrap(), &mut oracle).unwrap()
        })
        .collect();
    let pooled = monte_carlo_consistency(runs.iter().map(|r| &r.consistency)).unwrap();
    (pooled, runs)
}

#[test]
fn an_honest_oracle_gives_a_consistent_filter() {
    let (pooled, runs) = oracle_monte_carlo(1.0);
    let nees = pooled.nees.unwrap();
    let nis = pooled.nis.unwrap();
    eprintln!("honest: {nees:?}\n        {nis:?}");
    assert_eq!((nees.dof, nis.dof), (3, 3));
    assert_eq!(nees.n_independent, RUNS as usize);
    assert_eq!(nees.n_samples, 75 * RUNS as usize);
    assert!(nees.is_consistent(), "NEES {nees:?}");
    assert!(nis.is_consistent(), "NIS {nis:?}");
    // The 0.999 gate rejects about one consistent measurement in a thousand.
    let gated: usize = runs.iter().map(|r| r.n_gated_steps + r.n_reset_steps).sum();
    assert!(gated <= 10, "{gated} gated of {}", 75 * RUNS);
    assert!(runs.iter().all(|r| r.n_unreliable_steps == 0));
    // Each record carries the reported covariance and its NEES.
    let record = &runs[0].records[10];
    assert_eq!(
        record.measurement_covariance.as_ref().map(Vec::len),
        Some(9)
    );
    assert!(record.nees.is_some_and(f64::is_finite));
}

#[test]
fn an_oracle_that_under_reports_is_detected() {
    // Reports a quarter of its variance (half its σ).
    let (pooled, _) = oracle_monte_carlo(0.25);
    let nees = pooled.nees.unwrap();
    let nis = pooled.nis.unwrap();
    eprintln!("optimistic: {nees:?}\n            {nis:?}");
    assert!(
        !nees.is_consistent() && nees.mean > nees.band[1],
        "{nees:?}"
    );
    assert!(!nis.is_consistent() && nis.mean > nis.band[1], "{nis:?}");
}

#[test]
fn a_fixed_r_that_is_too_small_is_detected_and_the_right_one_is_not() {
    // The paper's fixed R against an oracle whose true σ is (1.4, 1.4, 4) m.
    let pooled = |sigma: [f64; 3]| {
        let runs: Vec<RunResult> = (0..RUNS)
            .map(|seed| {
                let mut s = scenario_with(MeasurementNoise::Fixed, 2015 + seed);
                s.tracker.measurement_sigma_m = sigma;
                let mut oracle = OracleMeasure::noisy(
                    s.sampling(),
                    TRANSLATION_SIGMA_PX,
                    SCALE_SIGMA,
                    77 + seed,
                )
                .unwrap();
                nav_sim::navigate(&s.loop_config(), &s.plan().unwrap(), &mut oracle).unwrap()
            })
            .collect();
        monte_carlo_consistency(runs.iter().map(|r| &r.consistency)).unwrap()
    };
    let gsd = GroundSampling::paper().gsd(2000.0);
    let honest = pooled([
        gsd * TRANSLATION_SIGMA_PX,
        gsd * TRANSLATION_SIGMA_PX,
        2000.0 * SCALE_SIGMA,
    ]);
    assert!(honest.nees.unwrap().is_consistent(), "{honest:?}");
    assert!(honest.nis.unwrap().is_consistent(), "{honest:?}");
    let small = pooled([0.5, 0.5, 1.0]);
    assert!(
        small.nis.unwrap().mean > small.nis.unwrap().band[1],
        "{small:?}"
    );
}

/// Flags every `period`-th step unreliable (and, when `garbage`, moves its
/// offset 500 m away) around an exact oracle.
struct Flagging {
    inner: OracleMeasure,
    period: usize,
    garbage: bool,
}

impl Measure for Flagging {
    fn measure(
        &mut self,
        planned: &Pose,
        truth: &Pose,
        step: usize,
    ) -> Result<Measurement, NavError> {
        let mut m = self.inner.measure(planned, truth, step)?;
        if step % self.period == self.period - 1 {
            m.status = EstimateStatus::Unreliable(Unreliable::LowCorrelation {
                zncc: 0.1,
                min: 0.3,
            });
            if self.garbage {
                m.offset.dx_m += 500.0;
            }
        }
        Ok(m)
    }
}

fn fly_flagging(policy: UnreliablePolicy, garbage: bool) -> RunResult {
    let mut s = Scenario::paper();
    s.tracker.unreliable = policy;
    let mut measure = Flagging {
        inner: OracleMeasure::exact(s.sampling()),
        period: 5,
        garbage,
    };
    nav_sim::navigate(&s.loop_config(), &s.plan().unwrap(), &mut measure).unwrap()
}

#[test]
fn unreliable_steps_fly_on_prediction_and_are_counted() {
    let run = fly_flagging(UnreliablePolicy::Predict, true);
    assert_eq!(run.n_unreliable_steps, 15);
    assert_eq!(
        (run.n_failed_steps, run.n_gated_steps, run.n_reset_steps),
        (0, 0, 0)
    );
    for (k, record) in run.records.iter().enumerate() {
        if k % 5 == 4 {
            assert!(
                matches!(&record.status, StepStatus::Unreliable { reason } if reason.contains("low correlation")),
                "{:?}",
                record.status
            );
            assert_eq!(record.status.name(), "unreliable");
            // Recorded, not used: no innovation, and the estimate is the
            // prediction from the step before.
            assert!(record.measurement.is_some() && record.nis.is_none());
            let before = &run.records[k - 1];
            let predicted = PoseDelta::from_array(
                [0, 1, 2, 3]
                    .map(|i| before.estimate.to_array()[i] - before.correction.to_array()[i]),
            );
            assert_eq!(record.estimate, predicted);
            assert!(record.nees.is_some());
        } else {
            assert_eq!(record.status, StepStatus::Ok);
        }
    }
    // The 500 m garbage never reached the filter.
    let e = run.final_error;
    assert!(e.dx_m.abs() < 10.0 && e.dy_m.abs() < 10.0, "{e:?}");
    assert!(run.records_csv().contains(",unreliable,\"low correlation"));
    assert_eq!(run.consistency.n_nis, 75 - 15);
}

#[test]
fn the_use_policy_feeds_unreliable_estimates_as_before() {
    let flagged = fly_flagging(UnreliablePolicy::Use, false);
    let s = Scenario::paper();
    let mut plain = OracleMeasure::exact(s.sampling());
    let reference = nav_sim::navigate(&s.loop_config(), &s.plan().unwrap(), &mut plain).unwrap();
    assert_eq!(flagged.n_unreliable_steps, 15);
    assert_eq!(flagged.records, reference.records);
    assert_eq!(flagged.final_error, reference.final_error);
    // The paper preset keeps the old behaviour; an old file that does not
    // name the policy too.
    assert_eq!(Scenario::paper().tracker.unreliable, UnreliablePolicy::Use);
    assert_eq!(TrackerConfig::real().unreliable, UnreliablePolicy::Predict);
}

#[test]
fn from_estimate_without_a_covariance_is_the_fixed_path() {
    // The exact oracle reports no covariance: R falls back to the fixed σ
    // and the run is the paper run exactly.
    let fly = |noise| {
        let s = scenario_with(noise, 2015);
        let mut oracle = OracleMeasure::noisy(s.sampling(), 0.3, 0.001, 3).unwrap();
        nav_sim::navigate(&s.loop_config(), &s.plan().unwrap(), &mut oracle).unwrap()
    };
    assert_eq!(fly(from_estimate(3.0, 0.2)), fly(MeasurementNoise::Fixed));
}

#[test]
fn old_scenario_files_parse_and_the_new_fields_round_trip() {
    // The committed paper scenario has neither field.
    let committed = include_str!("../scenarios/paper.toml");
    assert!(!committed.contains("measurement_noise") && !committed.contains("unreliable"));
    let paper = Scenario::from_toml_str(committed).unwrap();
    assert_eq!(paper.tracker.measurement_noise, MeasurementNoise::Fixed);
    assert_eq!(paper, Scenario::paper());
    let real = Scenario::real();
    let text = real.to_toml_string().unwrap();
    assert!(
        text.contains("[tracker.measurement_noise]") && text.contains("unreliable = \"predict\"")
    );
    assert_eq!(Scenario::from_toml_str(&text).unwrap(), real);
    // Unknown keys inside the table are errors; so are bad values.
    let unknown = text.replacen(
        "kind = \"from_estimate\"",
        "kind = \"from_estimate\"\nscale = 2",
        1,
    );
    assert!(matches!(
        Scenario::from_toml_str(&unknown),
        Err(NavError::Toml(_))
    ));
    for (from, to, field) in [
        (
            "inflation = 25.0",
            "inflation = 0.5",
            "tracker.measurement_noise.inflation",
        ),
        (
            "floor_sigma_m = [0.03",
            "floor_sigma_m = [0.0",
            "tracker.measurement_noise.floor_sigma",
        ),
    ] {
        assert!(text.contains(from), "{from} not in\n{text}");
        let bad = text.replacen(from, to, 1);
        match Scenario::from_toml_str(&bad) {
            Err(NavError::InvalidConfig { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{other:?}"),
        }
    }
}

/// `∂(world offset)/∂a` by central differences of [`offset_from_affine`].
fn numeric_jacobian(a: &[f64; 6], reference: &Pose, sampling: &GroundSampling) -> [[f64; 6]; 4] {
    let h = 1e-6;
    let mut j = [[0.0; 6]; 4];
    for p in 0..6 {
        let (mut plus, mut minus) = (*a, *a);
        plus[p] += h;
        minus[p] -= h;
        let f = |v: [f64; 6]| {
            offset_from_affine(&Affine { a: v }, reference, sampling)
                .unwrap()
                .to_array()
        };
        let (fp, fm) = (f(plus), f(minus));
        for r in 0..4 {
            j[r][p] = (fp[r] - fm[r]) / (2.0 * h);
        }
    }
    j
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The world-frame covariance equals `J C Jᵀ` with `J` the numeric
    /// Jacobian of the world offset: frames and pixel→metre scale right.
    #[test]
    fn offset_covariance_matches_the_numeric_jacobian(
        zoom in -0.05..0.05f64,
        rot in -0.2..0.2f64,
        tx in -15.0..15.0f64,
        ty in -15.0..15.0f64,
        yaw in -3.0..3.0f64,
        z in 1500.0..2500.0f64,
        diag in proptest::collection::vec(1e-4..1e-1f64, 6),
        corr in -0.5..0.5f64,
    ) {
        let a = [zoom, -rot, tx, rot, zoom, ty];
        let reference = Pose { x_m: 10.0, y_m: -20.0, z_m: z, yaw_rad: yaw };
        let sampling = GroundSampling::paper();
        let mut c = [[0.0; 6]; 6];
        for i in 0..6 {
            c[i][i] = diag[i] * diag[i];
        }
        c[2][5] = corr * diag[2] * diag[5];
        c[5][2] = c[2][5];
        c[0][4] = corr * diag[0] * diag[4];
        c[4][0] = c[0][4];
        let got = offset_covariance_from_affine(&Affine { a }, &c, &reference, &sampling).unwrap();
        let j = numeric_jacobian(&a, &reference, &sampling);
        for r in 0..4 {
            for s in 0..4 {
                let mut naive = 0.0;
                for p in 0..6 {
                    for q in 0..6 {
                        naive += j[r][p] * c[p][q] * j[s][q];
                    }
                }
                let scale = (got[r][r] * got[s][s]).sqrt().max(1e-12);
                prop_assert!((got[r][s] - naive).abs() <= 1e-4 * scale, "({r},{s}) {} vs {naive}", got[r][s]);
            }
        }
    }

    /// `R` from the estimate is `inflation · C + diag(floor²)` (naive
    /// reference), and under `fixed` an update with a covariance is exactly
    /// the fixed-R update.
    #[test]
    fn measurement_noise_matches_the_naive_formula_and_fixed_ignores_it(
        sigmas in proptest::collection::vec(0.1..20.0f64, 4),
        corr in -0.9..0.9f64,
        inflation in 1.0..10.0f64,
        floor in 0.01..3.0f64,
        z in proptest::collection::vec(-50.0..50.0f64, 3),
    ) {
        let mut c = [[0.0; 4]; 4];
        for i in 0..4 {
            c[i][i] = sigmas[i] * sigmas[i];
        }
        c[0][1] = corr * sigmas[0] * sigmas[1];
        c[1][0] = c[0][1];
        let mut config = TrackerConfig::paper();
        config.measurement_noise = from_estimate(inflation, floor);
        let tracker = OffsetTracker::new(&config).unwrap();
        let r = tracker.measurement_noise(Some(&c)).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                let naive = inflation * c[i][j] + if i == j { floor * floor } else { 0.0 };
                prop_assert!((r[i * 3 + j] - naive).abs() <= 1e-12 * naive.abs().max(1.0));
            }
        }
        let fixed_r = OffsetTracker::new(&TrackerConfig::paper()).unwrap().measurement_noise(None).unwrap();
        prop_assert_eq!(tracker.measurement_noise(None).unwrap(), fixed_r);

        let measured = PoseDelta::new(z[0], z[1], z[2]);
        let mut a = OffsetTracker::new(&TrackerConfig::paper()).unwrap();
        let mut b = a.clone();
        let ua = a.update(&measured).unwrap();
        let ub = b.update_measured(&measured, Some(&c)).unwrap();
        prop_assert_eq!(ua, ub);
        prop_assert_eq!(a.estimate(), b.estimate());
        prop_assert_eq!(a.covariance(), b.covariance());
    }
}

#[test]
fn chi_square_bands_and_pooling() {
    let m = nav_sim::ChiSquareMean::new(300.0, 100, 100, 3).unwrap();
    assert!((m.mean - 3.0).abs() < 1e-12 && m.is_consistent() && (m.ratio() - 1.0).abs() < 1e-12);
    // χ²_300 95 % interval is about [253.9, 349.9].
    assert!(
        (m.band[0] - 2.539).abs() < 0.01 && (m.band[1] - 3.499).abs() < 0.01,
        "{m:?}"
    );
    assert!(nav_sim::ChiSquareMean::new(0.0, 0, 1, 3).is_err());
    let a = nav_sim::Consistency {
        dof: 3,
        n_nees: 10,
        mean_nees: Some(2.0),
        n_nis: 5,
        mean_nis: Some(4.0),
    };
    let b = nav_sim::Consistency {
        dof: 3,
        n_nees: 30,
        mean_nees: Some(4.0),
        n_nis: 0,
        mean_nis: None,
    };
    let pooled = monte_carlo_consistency([&a, &b]).unwrap();
    assert_eq!(pooled.runs, 2);
    let nees = pooled.nees.unwrap();
    assert!((nees.mean - 3.5).abs() < 1e-12 && nees.n_samples == 40 && nees.n_independent == 2);
    let nis = pooled.nis.unwrap();
    assert!((nis.mean - 4.0).abs() < 1e-12 && nis.n_independent == 5);
    let four = nav_sim::Consistency { dof: 4, ..a };
    assert!(monte_carlo_consistency([&a, &four]).is_err());
    assert_eq!(monte_carlo_consistency([]).unwrap().nees, None);
}
