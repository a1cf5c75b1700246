//! One call of the default aligner (`AlignerSpec::default()`, one thread) on
//! bench_ecc's texture pair, for instruction counts under callgrind:
//! `valgrind --tool=callgrind --toggle-collect='*align_detailed*' \
//!  target/release/examples/count_default_align 256 [prior]`.
//! The machine the benches run on is shared; counts do not depend on load.

// A measuring tool aborts on a broken setup.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use entropy_image::{Par, Plane};
use motion_model::{Affine, AlignerSpec};

/// bench_ecc's smooth analytic texture seen through `affine`.
fn texture(n: u32, affine: &Affine) -> Plane {
    let inverse = affine.inverse().unwrap_or_default();
    let c = (f64::from(n) - 1.0) / 2.0;
    let waves = [
        (0.31, 0.17, 0.0, 0.12),
        (-0.41, 0.23, 1.0, 0.10),
        (0.53, 0.37, 2.0, 0.08),
        (0.05, -0.09, 0.5, 0.15),
        (0.9, -0.6, 1.7, 0.05),
        (-1.1, -0.8, 0.3, 0.04),
        (0.12, 0.02, 2.5, 0.1),
    ];
    Plane::from_fn(n, n, |x, y| {
        let (u, v) = inverse.map_point(f64::from(x) - c, f64::from(y) - c);
        let (u, v) = (u + c, v + c);
        let value: f64 = 0.5
            + waves
                .iter()
                .map(|(wx, wy, p, a)| a * (wx * u + wy * v + p).sin())
                .sum::<f64>();
        [value as f32].into()
    })
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: u32 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(256);
    let with_prior = args.get(2).is_some_and(|s| s == "prior");
    let truth = Affine::from_similarity(1.02, 0.03, 3.0, -2.0);
    let (reference, live) = (texture(n, &Affine::identity()), texture(n, &truth));
    let prior = Affine::from_similarity(1.015, 0.025, 2.5, -1.5);
    let aligner = AlignerSpec::default().build().unwrap();
    let estimate = aligner
        .align_from(&reference, &live, with_prior.then_some(&prior), Par::Seq)
        .unwrap();
    println!(
        "{n}² prior={with_prior}: {:?} {:?}",
        estimate.affine.a, estimate.status
    );
}
