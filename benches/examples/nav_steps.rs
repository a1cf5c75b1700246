//! Run the navigation step of `bench_nav` (`nav_step_256/{cei,identity}_measure`)
//! many times, for callgrind instruction counts when the machine is too
//! loaded for stable wall time:
//! `valgrind --tool=callgrind --collect-atstart=no --toggle-collect='*nav_steps::steps*'
//! target/release/examples/nav_steps cei|identity ITERS`
//! (the toggle leaves the map's generation out of the count).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use entropy_image::Par;
use nav_sim::{
    AlignerSpec, ImageMeasure, MapSpec, Measure, Measurement, NavError, Scenario, TransformKind,
};

fn scenario(transform: TransformKind) -> Scenario {
    let paper = Scenario::paper();
    Scenario {
        map: MapSpec::Procedural {
            seed: 1,
            width_px: 1200,
            height_px: 1200,
            metres_per_px: 1.4,
        },
        aligner: AlignerSpec {
            transform,
            ..paper.aligner
        },
        ..paper
    }
}

/// The measured steps (the callgrind toggle's target).
#[inline(never)]
fn steps(
    measure: &mut impl Measure,
    scenario: &Scenario,
    iters: usize,
) -> Vec<Result<Measurement, NavError>> {
    (0..iters)
        .map(|step| measure.measure(&scenario.planned_start, &scenario.start, step))
        .collect()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let transform = match args.get(1).map(String::as_str) {
        Some("identity") => TransformKind::Identity,
        _ => TransformKind::Cei,
    };
    let iters = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(10);
    let scenario = scenario(transform);
    let map = scenario.procedural_map(Par::Seq).unwrap().unwrap();
    let mut measure = ImageMeasure {
        scene: scenario.scene(map).unwrap(),
        aligner: scenario.aligner.build().unwrap(),
        sampling: scenario.sampling(),
        par: Par::Seq,
    };
    let start = std::time::Instant::now();
    let results = steps(&mut measure, &scenario, iters);
    let elapsed = start.elapsed().as_secs_f64();
    let last = results
        .last()
        .map(|r| r.as_ref().map(|m| m.fit.map(|f| f.affine)));
    println!(
        "{transform:?}: {iters} steps, {:.3} ms/step wall, last {last:?}",
        elapsed / iters as f64 * 1e3
    );
}
