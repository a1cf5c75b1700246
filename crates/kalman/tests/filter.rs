//! Filter behaviour: closed forms, Riccati steady state, consistency, errors.

use kalman::{
    ChiSquareGate, Col, GatedUpdate, KalmanError, KalmanFilter, Mat, chi_square_interval,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

fn scalar(v: f64) -> Mat<f64> {
    Mat::from_fn(1, 1, |_, _| v)
}

fn col(values: &[f64]) -> Col<f64> {
    Col::from_fn(values.len(), |i| values[i])
}

fn mat(rows: usize, cols: usize, row_major: &[f64]) -> Mat<f64> {
    Mat::from_fn(rows, cols, |i, j| row_major[i * cols + j])
}

#[test]
fn scalar_constant_matches_closed_form() {
    // Estimating a constant (F = 1, Q = 0, H = 1): after n updates
    // P_n = 1/(1/p0 + n/r), x_n = P_n (x0/p0 + Σz/r).
    let (x0, p0, r) = (2.0, 9.0, 0.5);
    let mut filter = KalmanFilter::new(col(&[x0]), scalar(p0)).unwrap();
    let zs = [1.3, 0.7, 1.1, 0.95, 1.4, 0.6, 1.02, 0.88];
    let mut sum_z = 0.0;
    for (n, &z) in zs.iter().enumerate() {
        filter
            .predict(scalar(1.0).as_ref(), scalar(0.0).as_ref())
            .unwrap();
        let prior_x = filter.state()[0];
        let prior_p = filter.covariance()[(0, 0)];
        let innovation = filter
            .update(scalar(1.0).as_ref(), scalar(r).as_ref(), col(&[z]).as_ref())
            .unwrap();
        sum_z += z;
        let n = (n + 1) as f64;
        let p_n = 1.0 / (1.0 / p0 + n / r);
        let x_n = p_n * (x0 / p0 + sum_z / r);
        assert!((filter.covariance()[(0, 0)] - p_n).abs() < 1e-14 * p0);
        assert!((filter.state()[0] - x_n).abs() < 1e-13);
        // Innovation and NIS of the scalar case.
        let s = prior_p + r;
        assert!((innovation.y[0] - (z - prior_x)).abs() < 1e-14);
        assert!((innovation.s[(0, 0)] - s).abs() < 1e-14);
        assert!((innovation.nis - (z - prior_x).powi(2) / s).abs() < 1e-13);
    }
}

#[test]
fn control_input_shifts_the_state() {
    let mut filter = KalmanFilter::new(col(&[1.0, 2.0]), Mat::identity(2, 2)).unwrap();
    let f = mat(2, 2, &[1.0, 1.0, 0.0, 1.0]);
    let b = mat(2, 1, &[0.5, 1.0]);
    let q = Mat::<f64>::zeros(2, 2);
    filter
        .predict_with_control(f.as_ref(), q.as_ref(), b.as_ref(), col(&[2.0]).as_ref())
        .unwrap();
    assert_eq!(filter.state()[0], 1.0 + 2.0 + 1.0);
    assert_eq!(filter.state()[1], 2.0 + 2.0);
    // P = F I Fᵀ = [[2, 1], [1, 1]].
    let p = filter.covariance();
    assert_eq!(
        (p[(0, 0)], p[(0, 1)], p[(1, 0)], p[(1, 1)]),
        (2.0, 1.0, 1.0, 1.0)
    );
}

#[test]
fn scalar_random_walk_reaches_riccati_steady_state() {
    // F = H = 1: steady prior P⁻ = (q + √(q² + 4qr))/2, posterior P⁻r/(P⁻ + r).
    let (q, r) = (0.3, 2.0);
    let mut filter = KalmanFilter::new(col(&[0.0]), scalar(50.0)).unwrap();
    for _ in 0..200 {
        filter
            .predict(scalar(1.0).as_ref(), scalar(q).as_ref())
            .unwrap();
        filter
            .update(
                scalar(1.0).as_ref(),
                scalar(r).as_ref(),
                col(&[0.0]).as_ref(),
            )
            .unwrap();
    }
    let prior = (q + (q * q + 4.0 * q * r).sqrt()) / 2.0;
    let posterior = prior * r / (prior + r);
    assert!(
        (filter.covariance()[(0, 0)] - posterior).abs() < 1e-12,
        "{} vs {posterior}",
        filter.covariance()[(0, 0)]
    );
}

type M2 = [[f64; 2]; 2];

fn mul2(a: M2, b: M2) -> M2 {
    let mut c = [[0.0; 2]; 2];
    for i in 0..2 {
        for j in 0..2 {
            c[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j];
        }
    }
    c
}

fn t2(a: M2) -> M2 {
    [[a[0][0], a[1][0]], [a[0][1], a[1][1]]]
}

#[test]
fn constant_velocity_reaches_naive_riccati_fixed_point() {
    // Reference: the textbook (non-Joseph) Riccati recursion on plain arrays,
    // P⁻ = F P Fᵀ + Q, K = P⁻Hᵀ/(H P⁻ Hᵀ + r), P = (I − K H) P⁻, iterated to
    // its fixed point.
    let dt = 0.5;
    let f: M2 = [[1.0, dt], [0.0, 1.0]];
    let qa = 0.2;
    let q: M2 = [
        [qa * dt.powi(3) / 3.0, qa * dt * dt / 2.0],
        [qa * dt * dt / 2.0, qa * dt],
    ];
    let r = 0.8;
    let mut p_ref: M2 = [[10.0, 0.0], [0.0, 10.0]];
    for _ in 0..5000 {
        let fp = mul2(mul2(f, p_ref), t2(f));
        let prior = [
            [fp[0][0] + q[0][0], fp[0][1] + q[0][1]],
            [fp[1][0] + q[1][0], fp[1][1] + q[1][1]],
        ];
        let s = prior[0][0] + r;
        let k = [prior[0][0] / s, prior[1][0] / s];
        p_ref = [
            [(1.0 - k[0]) * prior[0][0], (1.0 - k[0]) * prior[0][1]],
            [
                prior[1][0] - k[1] * prior[0][0],
                prior[1][1] - k[1] * prior[0][1],
            ],
        ];
    }
    let mut filter =
        KalmanFilter::new(col(&[0.0, 0.0]), mat(2, 2, &[10.0, 0.0, 0.0, 10.0])).unwrap();
    let (fm, qm, hm) = (
        mat(2, 2, &[f[0][0], f[0][1], f[1][0], f[1][1]]),
        mat(2, 2, &[q[0][0], q[0][1], q[1][0], q[1][1]]),
        mat(1, 2, &[1.0, 0.0]),
    );
    for _ in 0..500 {
        filter.predict(fm.as_ref(), qm.as_ref()).unwrap();
        filter
            .update(hm.as_ref(), scalar(r).as_ref(), col(&[0.0]).as_ref())
            .unwrap();
    }
    let p = filter.covariance();
    for i in 0..2 {
        for j in 0..2 {
            assert!(
                (p[(i, j)] - p_ref[i][j]).abs() < 1e-10 * p_ref[0][0],
                "P[{i},{j}] {} vs {}",
                p[(i, j)],
                p_ref[i][j]
            );
        }
    }
}

/// Simulates a 2-D constant-velocity target (state 4, position measurement
/// 2) with the filter's own noise model and returns the mean NIS over
/// `steps` updates.
fn mean_nis_of_simulation(seed: u64, steps: usize) -> Result<f64, KalmanError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let dt = 1.0;
    let f = mat(
        4,
        4,
        &[
            1.0, 0.0, dt, 0.0, 0.0, 1.0, 0.0, dt, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        ],
    );
    // Process noise Q = G Gᵀ σa² with G = [dt²/2 I; dt I] (white acceleration).
    let sigma_a = 0.3;
    let g = mat(
        4,
        2,
        &[dt * dt / 2.0, 0.0, 0.0, dt * dt / 2.0, dt, 0.0, 0.0, dt],
    );
    let q = &g * g.transpose() * faer::Scale(sigma_a * sigma_a);
    let h = mat(2, 4, &[1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
    let sigma_z = [1.5, 0.7];
    let r = mat(
        2,
        2,
        &[sigma_z[0] * sigma_z[0], 0.0, 0.0, sigma_z[1] * sigma_z[1]],
    );
    let p0 = mat(
        4,
        4,
        &[
            4.0, 0.0, 0.0, 0.0, 0.0, 4.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
        ],
    );
    let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
    // True initial state drawn from N(0, P0).
    let mut truth = col(&[2.0 * normal(), 2.0 * normal(), normal(), normal()]);
    let mut filter = KalmanFilter::new(col(&[0.0; 4]), p0)?;
    let mut sum = 0.0;
    for _ in 0..steps {
        let w = col(&[normal() * sigma_a, normal() * sigma_a]);
        truth = &f * &truth + &g * &w;
        let z = &h * &truth + col(&[sigma_z[0] * normal(), sigma_z[1] * normal()]);
        filter.predict(f.as_ref(), q.as_ref())?;
        sum += filter.update(h.as_ref(), r.as_ref(), z.as_ref())?.nis;
    }
    Ok(sum / steps as f64)
}

#[test]
fn nis_is_consistent_on_simulated_system() {
    // N·mean NIS ~ χ²(2N): the mean lies in the 95% interval divided by N.
    let steps = 400;
    let (lo, hi) = chi_square_interval(0.95, 2 * steps).unwrap();
    let (lo, hi) = (lo / steps as f64, hi / steps as f64);
    let mean = mean_nis_of_simulation(7, steps).unwrap();
    assert!(
        mean > lo && mean < hi,
        "mean NIS {mean} outside [{lo}, {hi}]"
    );
    // Over 40 seeds, about 95% should fall inside; require at least 34
    // (binomial(40, 0.95) gives fewer than 34 with probability < 0.2%).
    let inside = (100..140).filter(|&s| {
        let m = mean_nis_of_simulation(s, steps).unwrap();
        m > lo && m < hi
    });
    let inside = inside.count();
    assert!(inside >= 34, "only {inside}/40 runs consistent");
}

#[test]
fn nis_detects_a_wrong_noise_model() {
    // Measurement noise 3× larger than R claims: mean NIS far above its interval.
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut filter = KalmanFilter::new(col(&[0.0]), scalar(1.0)).unwrap();
    let mut sum = 0.0;
    let steps = 300;
    for _ in 0..steps {
        filter
            .predict(scalar(1.0).as_ref(), scalar(0.01).as_ref())
            .unwrap();
        let noise: f64 = StandardNormal.sample(&mut rng);
        sum += filter
            .update(
                scalar(1.0).as_ref(),
                scalar(1.0).as_ref(),
                col(&[3.0 * noise]).as_ref(),
            )
            .unwrap()
            .nis;
    }
    let (_, hi) = chi_square_interval(0.95, steps).unwrap();
    assert!(sum > 2.0 * hi, "sum NIS {sum} vs upper {hi}");
}

#[test]
fn gate_rejects_outlier_and_leaves_filter_unchanged() {
    let mut filter = KalmanFilter::new(col(&[0.0, 0.0]), Mat::identity(2, 2)).unwrap();
    let h = Mat::<f64>::identity(2, 2);
    let r = Mat::<f64>::identity(2, 2);
    let gate = ChiSquareGate::new(0.99, 2).unwrap();
    let before = filter.clone();
    let outcome = filter
        .update_gated(h.as_ref(), r.as_ref(), col(&[10.0, -10.0]).as_ref(), &gate)
        .unwrap();
    assert!(!outcome.is_accepted());
    assert!((outcome.innovation().nis - 100.0).abs() < 1e-12); // 200 / 2
    assert_eq!(filter, before);
    let outcome = filter
        .update_gated(h.as_ref(), r.as_ref(), col(&[1.0, -1.0]).as_ref(), &gate)
        .unwrap();
    assert!(matches!(outcome, GatedUpdate::Accepted(_)));
    assert!((filter.state()[0] - 0.5).abs() < 1e-15);
    let wrong_gate = ChiSquareGate::new(0.99, 3).unwrap();
    assert_eq!(
        filter.update_gated(
            h.as_ref(),
            r.as_ref(),
            col(&[1.0, -1.0]).as_ref(),
            &wrong_gate
        ),
        Err(KalmanError::GateDimension {
            gate_dof: 3,
            measurement_dim: 2
        })
    );
}

#[test]
fn bad_inputs_are_typed_errors() {
    let mut filter = KalmanFilter::new(col(&[0.0, 0.0]), Mat::identity(2, 2)).unwrap();
    let before = filter.clone();
    let i2 = Mat::<f64>::identity(2, 2);
    let i3 = Mat::<f64>::identity(3, 3);
    assert_eq!(
        filter.predict(i3.as_ref(), i2.as_ref()),
        Err(KalmanError::DimensionMismatch {
            matrix: "F",
            expected_rows: 2,
            expected_cols: 2,
            found_rows: 3,
            found_cols: 3
        })
    );
    assert!(matches!(
        filter.predict(i2.as_ref(), i3.as_ref()),
        Err(KalmanError::DimensionMismatch { matrix: "Q", .. })
    ));
    let mut nan_f = i2.clone();
    nan_f[(1, 0)] = f64::NAN;
    assert_eq!(
        filter.predict(nan_f.as_ref(), i2.as_ref()),
        Err(KalmanError::NonFinite {
            matrix: "F",
            row: 1,
            col: 0
        })
    );
    let asym = mat(2, 2, &[1.0, 0.5, 0.0, 1.0]);
    assert!(matches!(
        filter.predict(i2.as_ref(), asym.as_ref()),
        Err(KalmanError::NotSymmetric { matrix: "Q", .. })
    ));
    let b = Mat::<f64>::zeros(2, 3);
    assert!(matches!(
        filter.predict_with_control(i2.as_ref(), i2.as_ref(), b.as_ref(), col(&[1.0]).as_ref()),
        Err(KalmanError::DimensionMismatch {
            matrix: "u",
            expected_rows: 3,
            found_rows: 1,
            ..
        })
    ));
    let h = mat(1, 2, &[1.0, 0.0]);
    assert!(matches!(
        filter.update(h.as_ref(), i2.as_ref(), col(&[1.0]).as_ref()),
        Err(KalmanError::DimensionMismatch { matrix: "R", .. })
    ));
    assert!(matches!(
        filter.update(
            h.as_ref(),
            scalar(1.0).as_ref(),
            col(&[f64::INFINITY]).as_ref()
        ),
        Err(KalmanError::NonFinite { matrix: "z", .. })
    ));
    assert_eq!(
        filter.update(
            h.as_ref(),
            scalar(1.0).as_ref(),
            Col::<f64>::zeros(0).as_ref()
        ),
        Err(KalmanError::EmptyMeasurement)
    );
    // S = P + R = 1 − 1 = 0: not positive definite.
    assert_eq!(
        filter.update(h.as_ref(), scalar(-1.0).as_ref(), col(&[1.0]).as_ref()),
        Err(KalmanError::InnovationNotPositiveDefinite { dim: 1, pivot: 0 })
    );
    assert_eq!(filter, before);
    // Overflow is reported, not stored.
    let huge = mat(2, 2, &[1e200, 0.0, 0.0, 1e200]);
    assert!(matches!(
        filter.predict(huge.as_ref(), i2.as_ref()),
        Err(KalmanError::NonFiniteResult {
            step: "predict",
            ..
        })
    ));
    assert_eq!(filter, before);
    assert_eq!(
        KalmanFilter::new(Col::zeros(0), Mat::zeros(0, 0)),
        Err(KalmanError::EmptyState)
    );
    assert!(matches!(
        KalmanFilter::from_slices(&[0.0, 0.0], &[1.0, 0.0, 0.0]),
        Err(KalmanError::DimensionMismatch { matrix: "P0", .. })
    ));
    let message = KalmanError::DimensionMismatch {
        matrix: "H",
        expected_rows: 3,
        expected_cols: 6,
        found_rows: 2,
        found_cols: 6,
    }
    .to_string();
    assert_eq!(message, "H is 2x6, expected 3x6");
}

#[test]
fn nees_matches_the_naive_quadratic_form_and_is_chi_square_on_average() {
    // P = [[4, 1], [1, 2]]: P⁻¹ = [[2, −1], [−1, 4]] / 7.
    let filter = KalmanFilter::from_slices(&[1.0, -1.0], &[4.0, 1.0, 1.0, 2.0]).unwrap();
    let truth = col(&[2.0, 0.5]);
    let (e0, e1) = (1.0, 1.5);
    let naive = (2.0 * e0 * e0 - 2.0 * e0 * e1 + 4.0 * e1 * e1) / 7.0;
    let nees = filter.nees(truth.as_ref()).unwrap();
    assert!((nees - naive).abs() < 1e-12, "{nees} vs {naive}");
    // Truths drawn from N(x, P) give a NEES mean inside the χ² band of
    // the Monte-Carlo mean: n·mean ~ χ²_{N·dim}.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let draws = 4000;
    let mut sum = 0.0;
    for _ in 0..draws {
        let (u, v): (f64, f64) = (
            StandardNormal.sample(&mut rng),
            StandardNormal.sample(&mut rng),
        );
        // Cholesky of P: L = [[2, 0], [0.5, √1.75]].
        let t = col(&[1.0 + 2.0 * u, -1.0 + 0.5 * u + 1.75_f64.sqrt() * v]);
        sum += filter.nees(t.as_ref()).unwrap();
    }
    let (lo, hi) = chi_square_interval(0.99, 2 * draws).unwrap();
    let mean = sum / draws as f64;
    assert!(
        mean >= lo / draws as f64 && mean <= hi / draws as f64,
        "mean NEES {mean}"
    );
    assert!(matches!(
        filter.nees(col(&[1.0]).as_ref()),
        Err(KalmanError::DimensionMismatch {
            matrix: "x_true",
            ..
        })
    ));
    assert!(matches!(
        filter.nees(col(&[f64::NAN, 0.0]).as_ref()),
        Err(KalmanError::NonFinite {
            matrix: "x_true",
            ..
        })
    ));
    let singular = KalmanFilter::from_slices(&[0.0], &[0.0]).unwrap();
    assert_eq!(
        singular.nees(col(&[1.0]).as_ref()),
        Err(KalmanError::CovarianceNotPositiveDefinite { dim: 1, pivot: 0 })
    );
}
