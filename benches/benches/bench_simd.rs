//! The entropy kernels side by side in one run: the scalar reference
//! (`Kernel::Scalar`, the loops as the compiler vectorises them for the
//! baseline target) against the runtime-dispatched SIMD (`Kernel::Simd`,
//! pulp), CEI and IEI, one thread, over sizes and entropy blocks; and the
//! CEI at 2048² on one and two threads. Reported in source pixels per second.
//!
//! `cargo bench -p benches --bench bench_simd`.

// Criterion's macros generate undocumented functions; a bench may unwrap.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used)]

use benches::textured_plane;
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use entropy_image::{Block, CeiConfig, IeiConfig, Kernel, Par};
use std::hint::black_box;

const SIZES: [u32; 2] = [1024, 2048];
const ENTROPY_BLOCKS: [usize; 3] = [5, 9, 33];
const KERNELS: [(&str, Kernel); 2] = [("scalar", Kernel::Scalar), ("simd", Kernel::Simd)];

fn bench_cei(c: &mut Criterion) {
    let mut group = c.benchmark_group("cei_kernel");
    group.sample_size(10);
    for size in SIZES {
        let image = textured_plane(size, size, 1);
        group.throughput(Throughput::Elements(u64::from(size) * u64::from(size)));
        for block in ENTROPY_BLOCKS {
            let cfg = CeiConfig {
                entropy: Block::square(block),
                ..CeiConfig::paper()
            };
            let [w, h] = cfg.output_size(size as usize, size as usize).unwrap();
            let mut out = vec![0.0; w * h];
            for (name, kernel) in KERNELS {
                group.bench_with_input(
                    BenchmarkId::new(format!("{name}/entropy{block}"), size),
                    &image,
                    |b, image| {
                        b.iter(|| {
                            cfg.apply_into_with(black_box(image), Par::Seq, kernel, &mut out)
                                .unwrap()
                        })
                    },
                );
            }
        }
    }
    group.finish();
}

fn bench_iei(c: &mut Criterion) {
    let mut group = c.benchmark_group("iei_kernel");
    group.sample_size(10);
    let size = 1024u32;
    let image = textured_plane(size, size, 2);
    group.throughput(Throughput::Elements(u64::from(size) * u64::from(size)));
    let cfg = IeiConfig::paper();
    let [w, h] = cfg.output_size(size as usize, size as usize).unwrap();
    let mut out = vec![0.0; w * h];
    for (name, kernel) in KERNELS {
        group.bench_with_input(
            BenchmarkId::new(format!("{name}/block9"), size),
            &image,
            |b, image| {
                b.iter(|| {
                    cfg.apply_into_with(black_box(image), Par::Seq, kernel, &mut out)
                        .unwrap()
                })
            },
        );
    }
    group.finish();
}

fn bench_threads(c: &mut Criterion) {
    let mut group = c.benchmark_group("cei_threads");
    group.sample_size(10);
    let size = 2048u32;
    let image = textured_plane(size, size, 3);
    group.throughput(Throughput::Elements(u64::from(size) * u64::from(size)));
    let cfg = CeiConfig::paper();
    let [w, h] = cfg.output_size(size as usize, size as usize).unwrap();
    let mut out = vec![0.0; w * h];
    for (name, par) in [("seq", Par::Seq), ("rayon2", Par::Rayon(2))] {
        group.bench_with_input(
            BenchmarkId::new(format!("simd/{name}/entropy9"), size),
            &image,
            |b, image| {
                b.iter(|| {
                    cfg.apply_into_with(black_box(image), par, Kernel::Simd, &mut out)
                        .unwrap()
                })
            },
        );
    }
    group.finish();
}

criterion_group!(benches, bench_cei, bench_iei, bench_threads);
criterion_main!(benches);
