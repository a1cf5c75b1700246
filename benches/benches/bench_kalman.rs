//! Kalman predict + update for the navigation filter's sizes; throughput in
//! filter steps.

// A bench aborts on a broken setup: unwrap is the clearest way to say so.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use criterion::{BenchmarkId, Criterion, Throughput, criterion_main};
use kalman::{Col, KalmanFilter, Mat};
use std::hint::black_box;

fn predict_update(c: &mut Criterion) {
    let mut group = c.benchmark_group("kalman_predict_update");
    // one iteration = one filter step (predict + update), as in a navigation step
    group.throughput(Throughput::Elements(1));
    for (n, m) in [(3usize, 3usize), (4, 4), (6, 3), (6, 6)] {
        let f = Mat::<f64>::from_fn(n, n, |i, j| {
            if i == j {
                1.0
            } else if j == i + 1 {
                0.1
            } else {
                0.0
            }
        });
        let q = Mat::<f64>::from_fn(n, n, |i, j| if i == j { 0.01 } else { 0.0 });
        let b = Mat::<f64>::identity(n, n);
        let u = Col::<f64>::from_fn(n, |i| -0.1 * i as f64);
        let h = Mat::<f64>::from_fn(m, n, |i, j| if i == j { 1.0 } else { 0.0 });
        let r = Mat::<f64>::from_fn(m, m, |i, j| if i == j { 0.5 } else { 0.0 });
        let z = Col::<f64>::from_fn(m, |i| i as f64);
        group.bench_with_input(
            BenchmarkId::new("state_meas", format!("{n}x{m}")),
            &(n, m),
            |bench, _| {
                let mut filter = KalmanFilter::new(Col::zeros(n), Mat::identity(n, n))
                    .unwrap_or_else(|e| panic!("{e}"));
                bench.iter(|| {
                    filter
                        .predict_with_control(f.as_ref(), q.as_ref(), b.as_ref(), u.as_ref())
                        .unwrap_or_else(|e| panic!("{e}"));
                    black_box(
                        filter
                            .update(h.as_ref(), r.as_ref(), z.as_ref())
                            .unwrap_or_else(|e| panic!("{e}")),
                    )
                });
            },
        );
    }
    group.finish();
}

/// The group lives in a private module, so its generated `pub fn` needs no docs.
mod group {
    use super::predict_update;
    criterion::criterion_group!(benches, predict_update);
}
criterion_main!(group::benches);
