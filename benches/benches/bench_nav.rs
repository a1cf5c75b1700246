//! The navigation loop: one step of the paper scenario as `nav-sim` runs it
//! (render the reference through the paper rig and the live image, transform
//! both, estimate, convert to a pose offset, Kalman update and predict), for
//! CEI and the identity transform, and the whole 75-step `navigate`.
//!
//! `cargo bench -p benches --bench bench_nav`; throughput in navigation
//! steps (`cargo xtask bench-report` reads it as ms/step). Single thread throughout (the
//! step budget is per thread). The map is a 1200² procedural map at 1.4 m
//! (1.68 km, enough for the paper trajectory) instead of the preset's 2400²,
//! so that the setup is quick; a step's cost does not depend on the map size.

// A bench aborts on a broken setup: unwrap is the clearest way to say so.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use criterion::{Criterion, Throughput, criterion_main};
use entropy_image::Par;
use motion_model::Aligner;
use nav_sim::{
    AlignerSpec, ImageMeasure, MapSpec, Measure, OffsetTracker, Scenario, TransformKind, navigate,
    offset_from_affine,
};
use nav_sim::{Role, Scene};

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

fn step(c: &mut Criterion) {
    let mut group = c.benchmark_group("nav_step_256");
    group.sample_size(30);
    // one iteration = one navigation step: criterion reports steps per second
    group.throughput(Throughput::Elements(1));
    for (name, transform) in [
        ("cei", TransformKind::Cei),
        ("identity", TransformKind::Identity),
    ] {
        let scenario = scenario(transform);
        let Ok(Some(map)) = scenario.procedural_map(Par::Seq) else {
            return;
        };
        let (Ok(scene), Ok(aligner), Ok(mut tracker)) = (
            scenario.scene(map),
            scenario.aligner.build(),
            OffsetTracker::new(&scenario.tracker),
        ) else {
            return;
        };
        let sampling = scenario.sampling();
        // the first step of the paper scenario: planned and true start poses
        let (planned, truth) = (scenario.planned_start, scenario.start);
        group.bench_function(name, |b| {
            b.iter(|| -> Result<(), nav_sim::NavError> {
                let reference = scene.render(&planned, Role::Reference, 0)?;
                let live = scene.render(&truth, Role::Live, 0)?;
                let estimate = aligner.align(&reference, &live, Par::Seq)?;
                let offset = offset_from_affine(&estimate.affine, &planned, &sampling)?;
                tracker.update(&offset)?;
                tracker.predict(&offset.neg())?;
                Ok(())
            });
        });
        // the same through `ImageMeasure`, as the loop calls it
        let mut measure = ImageMeasure {
            scene,
            aligner,
            sampling,
            par: Par::Seq,
        };
        group.bench_function(format!("{name}_measure"), |b| {
            b.iter(|| measure.measure(&planned, &truth, 0));
        });
    }
    group.finish();
}

fn run(c: &mut Criterion) {
    let mut group = c.benchmark_group("nav_run");
    group.sample_size(10);
    let scenario = scenario(TransformKind::Cei);
    let Ok(Some(map)) = scenario.procedural_map(Par::Seq) else {
        return;
    };
    let (Ok(scene), Ok(aligner), Ok(plan)) = (
        scenario.scene(map),
        scenario.aligner.build(),
        scenario.plan(),
    ) else {
        return;
    };
    let mut measure = ImageMeasure {
        scene,
        aligner,
        sampling: scenario.sampling(),
        par: Par::Seq,
    };
    let config = scenario.loop_config();
    // one iteration = a whole run: throughput in navigation steps
    group.throughput(Throughput::Elements(config.iterations as u64));
    group.bench_function("paper_cei_75_steps", |b| {
        b.iter(|| navigate(&config, &plan, &mut measure));
    });
    group.finish();
}

/// The group lives in a private module, so its generated `pub fn` needs no docs.
mod group {
    use super::{run, step};
    criterion::criterion_group!(benches, step, run);
}
criterion_main!(group::benches);
