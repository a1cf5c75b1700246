//! Lucas–Kanade flow on 256² planes, single-threaded (`Par::Seq`): identity
//! planes and CEI planes of a textured pair moved by (1.3, −0.7) px. Reported
//! per call (and as source pixels per second).

// A bench aborts on a broken setup: unwrap is the clearest way to say so.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use criterion::{BenchmarkId, Criterion, Throughput, criterion_main};
use entropy_flow::{FlowEstimator, LkConfig, LucasKanade, PointSelection};
use entropy_image::{CeiConfig, Identity, Par, Plane, PlaneTransform, plane_from_vec};
use std::hint::black_box;

const SIZE: u32 = 256;

/// A smooth sum of sinusoids (wavelengths 8–128 px) sampled at `(x − dx, y − dy)`.
fn texture(dx: f64, dy: f64) -> Plane {
    let waves: Vec<(f64, f64, f64, f64)> = (0..16)
        .map(|k| {
            let k = f64::from(k);
            let wavelength = 8.0 * 16.0_f64.powf(((k * 0.618_034) % 1.0).abs());
            let angle = k * 2.399_963;
            let omega = std::f64::consts::TAU / wavelength;
            (
                omega * angle.cos(),
                omega * angle.sin(),
                k * 1.7,
                0.025 * wavelength.sqrt() / 2.0,
            )
        })
        .collect();
    let data = (0..SIZE * SIZE)
        .map(|i| {
            let (x, y) = (f64::from(i % SIZE) - dx, f64::from(i / SIZE) - dy);
            let v: f64 = waves
                .iter()
                .map(|&(kx, ky, p, a)| a * (kx * x + ky * y + p).sin())
                .sum();
            (0.5 + v) as f32
        })
        .collect();
    plane_from_vec(SIZE, SIZE, data).unwrap()
}

fn bench_flow(c: &mut Criterion) {
    let (reference, live) = (texture(0.0, 0.0), texture(1.3, -0.7));
    let mut group = c.benchmark_group("flow");
    group.throughput(Throughput::Elements(u64::from(SIZE) * u64::from(SIZE)));
    let transforms: [(&str, &dyn PlaneTransform, PointSelection); 2] = [
        ("identity", &Identity, PointSelection::Grid),
        ("cei", &CeiConfig::paper(), PointSelection::NonZeroReference),
    ];
    for (name, transform, points) in transforms {
        let a = transform.apply(&reference, Par::Seq).unwrap();
        let b = transform.apply(&live, Par::Seq).unwrap();
        for (label, base) in [
            ("pyramidal", LkConfig::default()),
            ("paper", LkConfig::paper()),
        ] {
            let lk = LucasKanade::new(LkConfig { points, ..base }).unwrap();
            group.bench_with_input(
                BenchmarkId::new(format!("{name}/{label}"), SIZE),
                &(),
                |bench, ()| {
                    bench.iter(|| lk.estimate(black_box(&a), black_box(&b), Par::Seq).unwrap())
                },
            );
        }
    }
    group.finish();
}

/// The group lives in a private module, so its generated `pub fn` needs no docs.
mod group {
    use super::bench_flow;
    criterion::criterion_group!(benches, bench_flow);
}
criterion_main!(group::benches);
