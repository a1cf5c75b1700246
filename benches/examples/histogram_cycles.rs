//! Run the histogram-model IEI (the entropy stage of the `*-histogram`
//! variants) many times, for callgrind or `perf stat`:
//! `cargo run --release -p benches --example histogram_cycles -- SIZE BLOCK BINS ITERS`
//! (defaults 256, 9, 32, 5).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use benches::textured_plane;
use entropy_image::{Block, EntropyModel, IeiConfig, Par};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg =
        |i: usize, default: usize| args.get(i).and_then(|s| s.parse().ok()).unwrap_or(default);
    let (size, block, bins, iters) = (arg(1, 256), arg(2, 9), arg(3, 32), arg(4, 5));
    let image = textured_plane(size as u32, size as u32, 1);
    let cfg = IeiConfig {
        block: Block::square(block),
        model: EntropyModel::Histogram { bins },
        ..IeiConfig::paper()
    };
    let [w, h] = cfg.output_size(size, size).unwrap();
    let mut out = vec![0.0; w * h];
    let start = std::time::Instant::now();
    for _ in 0..iters {
        cfg.apply_into(&image, Par::Seq, &mut out).unwrap();
    }
    let elapsed = start.elapsed().as_secs_f64();
    let checksum: f64 = out.iter().map(|v| f64::from(*v)).sum();
    println!(
        "histogram IEI {size}² block {block} bins {bins}: {:.3} ms per plane, checksum {checksum}",
        elapsed / iters as f64 * 1e3
    );
}
