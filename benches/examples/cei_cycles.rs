//! Run one CEI configuration many times, for `perf stat -e cycles:u` or
//! callgrind when the machine is too loaded for stable wall time:
//! `cargo run --release -p benches --example cei_cycles -- scalar|simd SIZE BLOCK ITERS [THREADS]`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use benches::textured_plane;
use entropy_image::{Block, CeiConfig, Kernel, Par};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let kernel = match args.get(1).map(String::as_str) {
        Some("scalar") => Kernel::Scalar,
        _ => Kernel::Simd,
    };
    let arg =
        |i: usize, default: usize| args.get(i).and_then(|s| s.parse().ok()).unwrap_or(default);
    let (size, block, iters, threads) = (arg(2, 1024), arg(3, 9), arg(4, 10), arg(5, 1));
    let image = textured_plane(size as u32, size as u32, 1);
    let cfg = CeiConfig {
        entropy: Block::square(block),
        ..CeiConfig::paper()
    };
    let [w, h] = cfg.output_size(size, size).unwrap();
    let mut out = vec![0.0; w * h];
    let par = if threads > 1 {
        Par::Rayon(threads)
    } else {
        Par::Seq
    };
    let start = std::time::Instant::now();
    for _ in 0..iters {
        cfg.apply_into_with(&image, par, kernel, &mut out).unwrap();
    }
    let elapsed = start.elapsed().as_secs_f64();
    let checksum: f64 = out.iter().map(|v| f64::from(*v)).sum();
    println!(
        "{:?} {size}² block {block} threads {threads}: {:.2} ns/px wall, checksum {checksum}",
        kernel,
        elapsed / iters as f64 / (size * size) as f64 * 1e9
    );
}
