//! The ECC aligner on 256² and 512² pairs (identity plane), single thread:
//! from the identity, from a prior near the truth, and the estimator alone.

// A bench aborts on a broken setup: unwrap is the clearest way to say so.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use benches::wave_texture;
use criterion::{BenchmarkId, Criterion, Throughput, criterion_main};
use entropy_image::{Identity, Par, PlaneTransform};
use motion_model::{Affine, Aligner, AlignerSpec, EccAligner, EccEstimator};

fn bench_ecc(c: &mut Criterion) {
    let mut group = c.benchmark_group("ecc");
    group.sample_size(20);
    for n in [256u32, 512] {
        let truth = Affine::from_similarity(1.02, 0.03, 3.0, -2.0);
        let (reference, live) = (
            wave_texture(n, &Affine::identity()),
            wave_texture(n, &truth),
        );
        let prior = Affine::from_similarity(1.015, 0.025, 2.5, -1.5);
        let aligner = EccAligner {
            transform: Identity,
            ..EccAligner::default()
        };
        group.throughput(Throughput::Elements(u64::from(n * n)));
        group.bench_with_input(BenchmarkId::new("align from identity", n), &n, |b, _| {
            b.iter(|| aligner.align(&reference, &live, Par::Seq).unwrap());
        });
        group.bench_with_input(BenchmarkId::new("align from prior", n), &n, |b, _| {
            b.iter(|| {
                EccAligner::align_from(&aligner, &reference, &live, &prior, Par::Seq).unwrap()
            });
        });
        let (r, l) = (
            Identity.apply(&reference, Par::Seq).unwrap(),
            Identity.apply(&live, Par::Seq).unwrap(),
        );
        group.bench_with_input(BenchmarkId::new("estimator from prior", n), &n, |b, _| {
            b.iter(|| {
                EccEstimator::default()
                    .estimate_from(&r, &l, &prior, Par::Seq)
                    .unwrap()
            });
        });
    }
    group.finish();
}

/// The library's default aligner (`AlignerSpec::default()`: gradient plane,
/// global similarity when no prior converges, ECC affine reported as its
/// nearest similarity), one thread: with
/// no prior (global stage + refinement) and with a prior near the truth
/// (refinement only).
fn bench_default(c: &mut Criterion) {
    let mut group = c.benchmark_group("default_align");
    group.sample_size(20);
    let aligner = AlignerSpec::default().build().unwrap();
    // the opt-in orientation plane (issue 10), the same cases
    let orientation: AlignerSpec = toml::from_str(r#"ecc_plane = "orientation""#).unwrap();
    let orientation = orientation.build().unwrap();
    for n in [256u32, 512] {
        let truth = Affine::from_similarity(1.02, 0.03, 3.0, -2.0);
        let (reference, live) = (
            wave_texture(n, &Affine::identity()),
            wave_texture(n, &truth),
        );
        let prior = Affine::from_similarity(1.015, 0.025, 2.5, -1.5);
        group.throughput(Throughput::Elements(u64::from(n * n)));
        group.bench_with_input(
            BenchmarkId::new("no prior (global + ecc)", n),
            &n,
            |b, _| {
                b.iter(|| aligner.align(&reference, &live, Par::Seq).unwrap());
            },
        );
        group.bench_with_input(BenchmarkId::new("with prior (ecc)", n), &n, |b, _| {
            b.iter(|| {
                aligner
                    .align_from(&reference, &live, Some(&prior), Par::Seq)
                    .unwrap()
            });
        });
        group.bench_with_input(
            BenchmarkId::new("orientation, no prior (global + ecc)", n),
            &n,
            |b, _| {
                b.iter(|| orientation.align(&reference, &live, Par::Seq).unwrap());
            },
        );
        group.bench_with_input(
            BenchmarkId::new("orientation, with prior (ecc)", n),
            &n,
            |b, _| {
                b.iter(|| {
                    orientation
                        .align_from(&reference, &live, Some(&prior), Par::Seq)
                        .unwrap()
                });
            },
        );
    }
    group.finish();
}

mod group {
    use super::{bench_default, bench_ecc};
    criterion::criterion_group!(benches, bench_ecc, bench_default);
}
criterion_main!(group::benches);
