//! The global stage (log-polar similarity, plain phase correlation, the
//! overlap-normalised correlation, the feature-based similarity) of a pair
//! at 256² and 512², single thread.

// A bench aborts on a broken setup: unwrap is the clearest way to say so.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use criterion::{BenchmarkId, Criterion, Throughput, criterion_main};
use global_align::{
    DEFAULT_MIN_OVERLAP, FeatureConfig, FeatureMatcher, GlobalAligner, GlobalConfig, Plane,
};

/// A rich deterministic texture (hashed value noise at three octaves),
/// shifted by `(dx, dy)` and rotated by `angle` about the centre.
fn texture(n: u32, angle: f64, dx: f64, dy: f64) -> Plane {
    let hash = |x: i64, y: i64| {
        let mut z = (x as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ (y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
        z = (z ^ (z >> 29)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        (z >> 40) as f64 / (1u64 << 24) as f64
    };
    let noise = |x: f64, y: f64| {
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (i, j) = (x0 as i64, y0 as i64);
        let top = hash(i, j) * (1.0 - fx) + hash(i + 1, j) * fx;
        let bottom = hash(i, j + 1) * (1.0 - fx) + hash(i + 1, j + 1) * fx;
        top * (1.0 - fy) + bottom * fy
    };
    let c = (f64::from(n) - 1.0) / 2.0;
    let (sin, cos) = angle.sin_cos();
    Plane::from_fn(n, n, |x, y| {
        let (px, py) = (f64::from(x) - c - dx, f64::from(y) - c - dy);
        let (u, v) = (cos * px + sin * py, -sin * px + cos * py);
        let value = noise(u / 16.0, v / 16.0)
            + 0.5 * noise(u / 6.0, v / 6.0)
            + 0.25 * noise(u / 2.5, v / 2.5);
        [value as f32].into()
    })
}

fn bench_global(c: &mut Criterion) {
    let mut group = c.benchmark_group("global");
    for n in [256u32, 512] {
        let reference = texture(n, 0.0, 0.0, 0.0);
        let live = texture(n, 1.1, f64::from(n) * 0.2, -f64::from(n) * 0.1);
        let mut aligner = GlobalAligner::new(GlobalConfig::default()).unwrap();
        group.throughput(Throughput::Elements(u64::from(n) * u64::from(n)));
        group.bench_with_input(BenchmarkId::new("similarity", n), &n, |b, _| {
            b.iter(|| aligner.similarity(&reference, &live).unwrap());
        });
        group.bench_with_input(BenchmarkId::new("translation", n), &n, |b, _| {
            b.iter(|| aligner.translation(&reference, &live).unwrap());
        });
        // the overlap-normalised correlation, three peaks
        group.bench_with_input(BenchmarkId::new("overlap_candidates", n), &n, |b, _| {
            b.iter(|| {
                aligner
                    .overlap_candidates(&reference, &live, 3, DEFAULT_MIN_OVERLAP)
                    .unwrap()
            });
        });
        // matched oriented corners + RANSAC (the default aligner's last start)
        let matcher = FeatureMatcher::new(FeatureConfig::default()).unwrap();
        assert!(
            matcher
                .similarity(&reference, &live)
                .unwrap()
                .is_some_and(|f| f.is_reliable()),
            "the bench pair must be one the matcher registers"
        );
        group.bench_with_input(BenchmarkId::new("features", n), &n, |b, _| {
            b.iter(|| matcher.similarity(&reference, &live).unwrap());
        });
    }
    // above `FeatureConfig::max_side` (512) the matcher works on a box
    // average: 1024² costs about what 512² does
    let n = 1024u32;
    let reference = texture(n, 0.0, 0.0, 0.0);
    let live = texture(n, 1.1, f64::from(n) * 0.2, -f64::from(n) * 0.1);
    let matcher = FeatureMatcher::new(FeatureConfig::default()).unwrap();
    group.throughput(Throughput::Elements(u64::from(n) * u64::from(n)));
    group.bench_with_input(BenchmarkId::new("features", n), &n, |b, _| {
        b.iter(|| matcher.similarity(&reference, &live).unwrap());
    });
    group.finish();
}

/// The group lives in a private module, so its generated `pub fn` needs no docs.
mod group {
    use super::{Criterion, bench_global};
    criterion::criterion_group! {
        name = benches;
        config = Criterion::default().sample_size(30);
        targets = bench_global
    }
}
criterion_main!(group::benches);
