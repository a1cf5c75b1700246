//! IEI and CEI throughput over image sizes and entropy blocks, single-threaded
//! (`Par::Seq`), plus the CEI at 2048² on all threads and on two. Reported in pixels per second of the
//! source image.

// Criterion's macros generate undocumented functions; a bench may unwrap.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use benches::textured_plane;
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use entropy_image::{Block, CeiConfig, IeiConfig, Par};
use std::hint::black_box;

const SIZES: [u32; 3] = [256, 1024, 2048];
const ENTROPY_BLOCKS: [usize; 4] = [5, 9, 17, 33];

fn bench_cei(c: &mut Criterion) {
    let mut group = c.benchmark_group("cei");
    for size in SIZES {
        let image = textured_plane(size, size, 1);
        group.throughput(Throughput::Elements(u64::from(size) * u64::from(size)));
        if size >= 2048 {
            group.sample_size(20);
        }
        for block in ENTROPY_BLOCKS {
            let cfg = CeiConfig {
                entropy: Block::square(block),
                ..CeiConfig::paper()
            };
            let [w, h] = cfg.output_size(size as usize, size as usize).unwrap();
            let mut out = vec![0.0; w * h];
            group.bench_with_input(
                BenchmarkId::new(format!("seq/entropy{block}"), size),
                &image,
                |b, image| {
                    b.iter(|| {
                        cfg.apply_into(black_box(image), Par::Seq, &mut out)
                            .unwrap()
                    })
                },
            );
        }
    }
    group.finish();
}

fn bench_iei(c: &mut Criterion) {
    let mut group = c.benchmark_group("iei");
    for size in SIZES {
        let image = textured_plane(size, size, 2);
        group.throughput(Throughput::Elements(u64::from(size) * u64::from(size)));
        if size >= 2048 {
            group.sample_size(20);
        }
        for block in ENTROPY_BLOCKS {
            let cfg = IeiConfig {
                block: Block::square(block),
                ..IeiConfig::paper()
            };
            let [w, h] = cfg.output_size(size as usize, size as usize).unwrap();
            let mut out = vec![0.0; w * h];
            group.bench_with_input(
                BenchmarkId::new(format!("seq/block{block}"), size),
                &image,
                |b, image| {
                    b.iter(|| {
                        cfg.apply_into(black_box(image), Par::Seq, &mut out)
                            .unwrap()
                    })
                },
            );
        }
    }
    group.finish();
}

fn bench_parallel(c: &mut Criterion) {
    let mut group = c.benchmark_group("cei_parallel");
    let size = 2048u32;
    let image = textured_plane(size, size, 3);
    group.throughput(Throughput::Elements(u64::from(size) * u64::from(size)));
    group.sample_size(20);
    let cfg = CeiConfig::paper();
    let [w, h] = cfg.output_size(size as usize, size as usize).unwrap();
    let mut out = vec![0.0; w * h];
    // All threads, and exactly two (the scaling goal: 2048² on 2 threads
    // against `cei/seq/entropy9/2048`).
    for (name, par) in [("rayon", Par::Rayon(0)), ("rayon2", Par::Rayon(2))] {
        group.bench_with_input(
            BenchmarkId::new(format!("{name}/entropy9"), size),
            &image,
            |b, image| b.iter(|| cfg.apply_into(black_box(image), par, &mut out).unwrap()),
        );
    }
    group.finish();
}

criterion_group!(benches, bench_cei, bench_iei, bench_parallel);
criterion_main!(benches);
