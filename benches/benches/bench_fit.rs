//! The motion model: the affine fit of ~2000 flow points, and each aligner on
//! a 256² pair (identity and CEI), single thread.

// A bench aborts on a broken setup: unwrap is the clearest way to say so.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use benches::wave_texture;
use criterion::{BenchmarkId, Criterion, Throughput, criterion_main};
use entropy_flow::{FlowField, FlowPoint, LucasKanade, PointStatus};
use entropy_image::{CeiConfig, Identity, Par, PlaneTransform};
use motion_model::{
    Affine, AffineFit, Aligner, DirectAligner, DirectConfig, DirectEstimator, FlowFitAligner,
    MotionFit, RetransformAligner, RetransformConfig,
};

fn bench_affine_fit(c: &mut Criterion) {
    let truth = Affine::from_similarity(1.04, 0.01, 7.0, -5.0);
    let mut points = Vec::new();
    let mut k = 0u32;
    for y in 0..45 {
        for x in 0..45 {
            let (px, py) = (3.0 + 5.6 * f64::from(x), 3.0 + 5.6 * f64::from(y));
            let (mut u, mut v) = truth.flow_at(px - 127.5, py - 127.5);
            k = k.wrapping_mul(1_103_515_245).wrapping_add(12345);
            if k % 10 < 2 {
                u += 9.0;
                v -= 7.0;
            }
            points.push(FlowPoint {
                x: px as f32,
                y: py as f32,
                u: u as f32,
                v: v as f32,
                status: PointStatus::Valid,
            });
        }
    }
    let flow = FlowField {
        source_size: [256, 256],
        points,
    };
    let mut group = c.benchmark_group("affine_fit");
    group.throughput(Throughput::Elements(flow.points.len() as u64));
    group.bench_function(BenchmarkId::new("mad_threshold", flow.points.len()), |b| {
        b.iter(|| AffineFit::paper_defaults().fit(&flow))
    });
    group.finish();
}

fn retransform<T: PlaneTransform>(t: T) -> RetransformAligner<T, DirectEstimator> {
    RetransformAligner {
        transform: t,
        initial: DirectEstimator::default(),
        residual: DirectEstimator::new(DirectConfig {
            levels: 2,
            ..DirectConfig::defaults()
        }),
        config: RetransformConfig::defaults(),
    }
}

fn bench_aligners(c: &mut Criterion) {
    let n = 256;
    let truth = Affine::from_similarity(1.05, 0.0, 13.0, -11.0);
    let (reference, live) = (
        wave_texture(n, &Affine::identity()),
        wave_texture(n, &truth),
    );
    let mut group = c.benchmark_group("align_256");
    group.throughput(Throughput::Elements(u64::from(n * n)));
    group.sample_size(20);
    let aligners: Vec<(&str, Box<dyn Aligner>)> = vec![
        (
            "direct/identity",
            Box::new(DirectAligner {
                transform: Identity,
                estimator: DirectEstimator::default(),
            }),
        ),
        (
            "direct/cei",
            Box::new(DirectAligner {
                transform: CeiConfig::paper(),
                estimator: DirectEstimator::default(),
            }),
        ),
        (
            "flow_fit/identity",
            Box::new(FlowFitAligner {
                transform: Identity,
                flow: LucasKanade::default(),
                fit: AffineFit::paper_defaults(),
            }),
        ),
        (
            "flow_fit/cei",
            Box::new(FlowFitAligner {
                transform: CeiConfig::paper(),
                flow: LucasKanade::default(),
                fit: AffineFit::paper_defaults(),
            }),
        ),
        (
            "retransform_direct/identity",
            Box::new(retransform(Identity)),
        ),
        (
            "retransform_direct/cei",
            Box::new(retransform(CeiConfig::paper())),
        ),
    ];
    for (name, aligner) in &aligners {
        group.bench_function(*name, |b| {
            b.iter(|| aligner.align(&reference, &live, Par::Seq))
        });
    }
    group.finish();
}

/// The group lives in a private module, so its generated `pub fn` needs no docs.
mod group {
    use super::{bench_affine_fit, bench_aligners};
    criterion::criterion_group!(benches, bench_affine_fit, bench_aligners);
}
criterion_main!(group::benches);
