//! Accuracy table of the aligners on analytic-texture pairs: 256×256,
//! offsets up to ±20 px, scale 0.93–1.08, sensor noise σ = 0.01, and a second
//! set with the live image's gain, offset and gamma changed.
//!
//! `cargo run --release -p motion-model --example evaluate [-- PAIRS]`

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::Instant;

use common::{Rng, Texture, errors, photometric};
use entropy_flow::LucasKanade;
use entropy_image::{CeiConfig, Identity, IeiConfig, Par, PlaneTransform};
use motion_model::{
    Affine, AffineFit, Aligner, DirectAligner, DirectConfig, DirectEstimator, FlowFitAligner,
    FlowThenFit, RetransformAligner, RetransformConfig, SimilarityFit,
};

const N: u32 = 256;

struct Pair {
    reference: entropy_image::Plane,
    live: entropy_image::Plane,
    truth: Affine,
}

fn pairs(count: usize, photometric_change: bool, seed: u64) -> Vec<Pair> {
    let mut rng = Rng(seed);
    (0..count)
        .map(|k| {
            let tex = Texture::standard(seed.wrapping_mul(1000) + k as u64);
            let truth = Affine::from_similarity(
                rng.range(0.93, 1.08),
                0.0,
                rng.range(-20.0, 20.0),
                rng.range(-20.0, 20.0),
            );
            let reference = tex.render(N, &Affine::identity(), 0.01, 2 * k as u64);
            let mut live = tex.render(N, &truth, 0.01, 2 * k as u64 + 1);
            if photometric_change {
                let gain = rng.range(0.6, 1.4) as f32;
                let offset = rng.range(-0.15, 0.15) as f32;
                let gamma = rng.range(0.6, 1.6) as f32;
                live = photometric(&live, gain, offset, gamma);
            }
            Pair {
                reference,
                live,
                truth,
            }
        })
        .collect()
}

fn quantile(values: &mut [f64], q: f64) -> f64 {
    values.sort_by(f64::total_cmp);
    if values.is_empty() {
        return f64::NAN;
    }
    values[((values.len() - 1) as f64 * q).round() as usize]
}

fn row(name: &str, aligner: &dyn Aligner, set: &[Pair]) {
    let mut dt = Vec::new();
    let mut ds = Vec::new();
    let mut failures = 0;
    let start = Instant::now();
    for p in set {
        match aligner.align(&p.reference, &p.live, Par::Seq) {
            Ok(e) => {
                let (t, s) = errors(&e.affine, &p.truth);
                dt.push(t);
                ds.push(s * 100.0);
            }
            Err(_) => failures += 1,
        }
    }
    let ms = start.elapsed().as_secs_f64() * 1000.0 / set.len() as f64;
    println!(
        "| {name:<34} | {:>8.4} | {:>8.4} | {:>9.4} | {:>9.4} | {:>7.2} | {failures:>4} |",
        quantile(&mut dt, 0.5),
        quantile(&mut dt, 0.95),
        quantile(&mut ds, 0.5),
        quantile(&mut ds, 0.95),
        ms
    );
}

fn direct() -> DirectEstimator {
    DirectEstimator::default()
}

fn retransform<T: PlaneTransform>(t: T) -> RetransformAligner<T, DirectEstimator> {
    RetransformAligner {
        transform: t,
        initial: direct(),
        residual: DirectEstimator::new(DirectConfig {
            levels: 2,
            ..DirectConfig::defaults()
        }),
        config: RetransformConfig::defaults(),
    }
}

fn flowfit<T: PlaneTransform>(t: T) -> FlowFitAligner<T, LucasKanade, AffineFit> {
    FlowFitAligner {
        transform: t,
        flow: LucasKanade::default(),
        fit: AffineFit::paper_defaults(),
    }
}

fn retransform_flow<T: PlaneTransform>(
    t: T,
) -> RetransformAligner<T, FlowThenFit<LucasKanade, AffineFit>> {
    let inner = FlowThenFit {
        flow: LucasKanade::default(),
        fit: AffineFit::paper_defaults(),
    };
    RetransformAligner {
        transform: t,
        initial: inner.clone(),
        residual: inner,
        config: RetransformConfig::defaults(),
    }
}

fn main() {
    let count = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(30);
    for (label, photo) in [
        ("clean (noise 0.01)", false),
        ("gain/offset/gamma changed", true),
    ] {
        let set = pairs(count, photo, if photo { 2 } else { 1 });
        println!("\n{label}, {count} pairs of {N}x{N}\n");
        println!(
            "| estimator × transform              | t med px | t p95 px | s med %   | s p95 %   | ms/pair | fail |"
        );
        println!("|---|---|---|---|---|---|---|");
        row(
            "direct × identity",
            &DirectAligner {
                transform: Identity,
                estimator: direct(),
            },
            &set,
        );
        row(
            "direct × cei",
            &DirectAligner {
                transform: CeiConfig::paper(),
                estimator: direct(),
            },
            &set,
        );
        row(
            "direct × iei",
            &DirectAligner {
                transform: IeiConfig::paper(),
                estimator: direct(),
            },
            &set,
        );
        row("flow-fit(LK, affine) × identity", &flowfit(Identity), &set);
        row(
            "flow-fit(LK, affine) × cei",
            &flowfit(CeiConfig::paper()),
            &set,
        );
        row(
            "flow-fit(LK, affine) × iei",
            &flowfit(IeiConfig::paper()),
            &set,
        );
        row(
            "flow-fit(LK, similarity) × cei",
            &FlowFitAligner {
                transform: CeiConfig::paper(),
                flow: LucasKanade::default(),
                fit: SimilarityFit::paper_defaults(),
            },
            &set,
        );
        row(
            "retransform(flow-fit) × cei",
            &retransform_flow(CeiConfig::paper()),
            &set,
        );
        row(
            "retransform(direct) × identity",
            &retransform(Identity),
            &set,
        );
        row(
            "retransform(direct) × cei",
            &retransform(CeiConfig::paper()),
            &set,
        );
        row(
            "retransform(direct) × iei",
            &retransform(IeiConfig::paper()),
            &set,
        );
    }
}
