//! Chi-square quantiles against table values.

use kalman::{
    ChiSquareGate, KalmanError, chi_square_cdf, chi_square_interval, chi_square_quantile, ln_gamma,
};

#[test]
fn ln_gamma_matches_factorials_and_half_integers() {
    let mut factorial = 1.0_f64;
    for n in 1..20 {
        // Γ(n) = (n − 1)!
        assert!(
            (ln_gamma(n as f64) - factorial.ln()).abs() < 1e-12 * factorial.ln().max(1.0),
            "n = {n}"
        );
        factorial *= n as f64;
    }
    let sqrt_pi = std::f64::consts::PI.sqrt();
    assert!((ln_gamma(0.5) - sqrt_pi.ln()).abs() < 1e-13);
    assert!((ln_gamma(1.5) - (0.5 * sqrt_pi).ln()).abs() < 1e-13);
}

#[test]
fn quantiles_match_tables() {
    // (probability, dof, quantile) from standard chi-square tables
    // (NIST/SEMATECH e-Handbook 1.3.6.7.4, and 2 ln 2 for the median at 2 dof).
    let table = [
        (0.95, 1, 3.841_459),
        (0.95, 2, 5.991_465),
        (0.95, 3, 7.814_728),
        (0.95, 4, 9.487_729),
        (0.99, 1, 6.634_897),
        (0.99, 6, 16.811_894),
        (0.999, 1, 10.827_566),
        (0.9, 4, 7.779_440),
        (0.05, 10, 3.940_299),
        (0.025, 100, 74.221_927),
        (0.975, 100, 129.561_197),
        (0.5, 2, 2.0 * std::f64::consts::LN_2),
        (0.01, 3, 0.114_832),
    ];
    for (p, dof, expected) in table {
        let q = chi_square_quantile(p, dof).unwrap();
        assert!(
            (q - expected).abs() < 2e-6 * expected.max(1.0),
            "p {p} dof {dof}: {q} vs {expected}"
        );
        let back = chi_square_cdf(q, dof).unwrap();
        assert!((back - p).abs() < 1e-12, "cdf(quantile) {back} vs {p}");
    }
}

#[test]
fn one_dof_cdf_is_erf_of_root_half() {
    // χ²₁ CDF(x) = 2Φ(√x) − 1; at x = 1 that is 0.682 689 492 137 086.
    assert!((chi_square_cdf(1.0, 1).unwrap() - 0.682_689_492_137_086).abs() < 1e-13);
    // χ²₂ CDF(x) = 1 − exp(−x/2).
    for x in [0.1, 1.0, 5.0, 20.0, 60.0] {
        assert!((chi_square_cdf(x, 2).unwrap() - (1.0 - (-x / 2.0_f64).exp())).abs() < 1e-14);
    }
}

#[test]
fn extreme_probabilities_stay_accurate() {
    // 1 − 1e-9 at 2 dof: x = −2 ln(1e-9).
    let q = chi_square_quantile(1.0 - 1e-9, 2).unwrap();
    assert!((q - (-2.0 * 1e-9_f64.ln())).abs() < 1e-5, "{q}");
    let q = chi_square_quantile(1e-9, 2).unwrap();
    assert!((q - (-2.0 * (1.0 - 1e-9_f64).ln())).abs() < 1e-15, "{q}");
}

#[test]
fn interval_and_gate() {
    let (lo, hi) = chi_square_interval(0.95, 100).unwrap();
    assert!((lo - 74.221_927).abs() < 1e-4 && (hi - 129.561_197).abs() < 1e-4);
    let gate = ChiSquareGate::new(0.95, 3).unwrap();
    assert!(gate.accepts(7.8) && !gate.accepts(7.9) && !gate.accepts(f64::NAN));
}

#[test]
fn bad_arguments_are_errors() {
    for p in [0.0, 1.0, -0.1, 1.5, f64::NAN] {
        assert!(
            matches!(
                chi_square_quantile(p, 2),
                Err(KalmanError::InvalidProbability { .. })
            ),
            "{p}"
        );
    }
    assert_eq!(
        chi_square_quantile(0.5, 0),
        Err(KalmanError::InvalidDegreesOfFreedom { dof: 0 })
    );
    assert_eq!(
        ChiSquareGate::new(0.5, 0),
        Err(KalmanError::InvalidDegreesOfFreedom { dof: 0 })
    );
}
