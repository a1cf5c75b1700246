//! One call of the default aligner (`AlignerSpec::default()`, one thread) on
//! bench_ecc's texture pair, for instruction counts under callgrind:
//! `valgrind --tool=callgrind --toggle-collect='*GlobalEccAligner*align_from*' \
//!  target/release/examples/count_default_align 256 [prior|none] [calls] [spec]`,
//! `spec` an optional TOML text of an `AlignerSpec` (what differs from the
//! default, e.g. `'intensity_refine = { enabled = false }'`, or the
//! orientation plane of issue 10: `'ecc_plane = "orientation"'`).
//! With `calls` > 1 the aligner is called that many times (the criterion
//! bench's warm state: the global stage's plans and tables kept); the count
//! of one warm call is the difference of the counts for `calls` and
//! `calls − 1`. The machine the benches run on is shared; counts do not
//! depend on load.

// A measuring tool aborts on a broken setup.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use benches::wave_texture;
use entropy_image::Par;
use motion_model::{Affine, AlignerSpec};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: u32 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(256);
    let with_prior = args.get(2).is_some_and(|s| s == "prior");
    let calls: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1);
    let truth = Affine::from_similarity(1.02, 0.03, 3.0, -2.0);
    let (reference, live) = (
        wave_texture(n, &Affine::identity()),
        wave_texture(n, &truth),
    );
    let prior = Affine::from_similarity(1.015, 0.025, 2.5, -1.5);
    let spec: AlignerSpec = args
        .get(4)
        .map_or_else(AlignerSpec::default, |text| toml::from_str(text).unwrap());
    let aligner = spec.build().unwrap();
    let mut estimate = None;
    for _ in 0..calls.max(1) {
        estimate = Some(
            aligner
                .align_from(&reference, &live, with_prior.then_some(&prior), Par::Seq)
                .unwrap(),
        );
    }
    let estimate = estimate.unwrap();
    println!(
        "{n}² prior={with_prior}: {:?} {:?}",
        estimate.affine.a, estimate.status
    );
}
