//! The covariance stays symmetric positive semi-definite for random models.

use faer::Side;
use kalman::{Col, KalmanFilter, Mat};
use proptest::prelude::*;

/// `A Aᵀ + floor·I` from row-major entries of a k×k matrix A.
fn spd(k: usize, entries: &[f64], floor: f64) -> Mat<f64> {
    let a = Mat::from_fn(k, k, |i, j| entries[i * k + j]);
    &a * a.transpose() + Mat::<f64>::identity(k, k) * faer::Scale(floor)
}

fn model() -> impl Strategy<Value = (usize, usize, Vec<f64>, u64)> {
    (1usize..=6, 1usize..=4).prop_flat_map(|(n, m)| {
        // F (n²), Q factor (n²), H (m n), R factor (m²), P0 factor (n²), 8 measurements (8 m), x0 (n).
        let len = 3 * n * n + m * n + m * m + 8 * m + n;
        (
            Just(n),
            Just(m),
            proptest::collection::vec(-1.5f64..1.5, len),
            any::<u64>(),
        )
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]
    #[test]
    fn covariance_stays_symmetric_psd((n, m, values, _seed) in model()) {
        let mut it = values.iter().copied();
        let mut take = |count: usize| -> Vec<f64> { (0..count).map(|_| it.next().unwrap_or(0.0)).collect() };
        let f = { let v = take(n * n); Mat::from_fn(n, n, |i, j| v[i * n + j]) };
        let q = spd(n, &take(n * n), 0.0);
        let h = { let v = take(m * n); Mat::from_fn(m, n, |i, j| v[i * n + j]) };
        // Very small measurement noise on some cases stresses the update.
        let r = spd(m, &take(m * m), 1e-6);
        let p0 = spd(n, &take(n * n), 0.0);
        let zs = take(8 * m);
        let x0 = take(n);
        let mut filter = KalmanFilter::new(Col::from_fn(n, |i| x0[i]), p0).unwrap();
        for step in 0..8 {
            filter.predict(f.as_ref(), q.as_ref()).unwrap();
            let z = Col::from_fn(m, |i| zs[step * m + i] * 10.0);
            filter.update(h.as_ref(), r.as_ref(), z.as_ref()).unwrap();
            let p = filter.covariance();
            for i in 0..n {
                for j in 0..n {
                    prop_assert_eq!(p[(i, j)], p[(j, i)]);
                }
            }
            let scale = (0..n).map(|i| p[(i, i)].abs()).fold(1e-300, f64::max);
            let eigenvalues = p.self_adjoint_eigenvalues(Side::Lower).unwrap();
            let min = eigenvalues.iter().copied().fold(f64::INFINITY, f64::min);
            prop_assert!(min >= -1e-10 * scale * n as f64, "step {} min eigenvalue {} scale {}", step, min, scale);
        }
    }
}
