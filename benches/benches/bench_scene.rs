//! Scene generation and rendering: `cargo bench -p benches --bench bench_scene`.
//!
//! Single thread throughout (the navigation step budget is per thread).

// A bench aborts on a broken setup: unwrap is the clearest way to say so.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use criterion::{BenchmarkId, Criterion, Throughput, criterion_main};
use entropy_image::Par;
use nav_scene::{Appearance, Camera, Map, MapConfig, Pose, ReferenceRig};

fn map_generation(c: &mut Criterion) {
    let mut group = c.benchmark_group("scene_map");
    group.sample_size(10);
    for side in [1200_u32, 2400] {
        group.throughput(Throughput::Elements(u64::from(side) * u64::from(side)));
        group.bench_with_input(
            BenchmarkId::new("procedural_seq", side),
            &side,
            |b, &side| {
                let config = MapConfig::with_size(side, side);
                b.iter(|| Map::procedural(&config, 1, Par::Seq));
            },
        );
    }
    group.finish();
}

fn render(c: &mut Criterion) {
    let Ok(map) = Map::procedural(&MapConfig::paper(), 1, Par::Seq) else {
        return;
    };
    let camera = Camera::paper();
    let rig = ReferenceRig::paper(camera);
    let centre = 1200.0 * map.metres_per_px();
    let pose = Pose::new(centre + 0.37, centre - 0.81, 1930.0);
    let mut group = c.benchmark_group("scene_render_256");
    group.throughput(Throughput::Elements(256 * 256));
    let mut buffer = entropy_image::Plane::new(256, 256);
    group.bench_function("camera_yaw0", |b| {
        b.iter(|| camera.render_into(&map, pose, &mut buffer));
    });
    group.bench_function("camera_yaw0.3", |b| {
        b.iter(|| camera.render_into(&map, pose.with_yaw(0.3), &mut buffer));
    });
    group.bench_function("rig_yaw0", |b| b.iter(|| rig.render(&map, pose)));
    let Ok(image) = camera.render(&map, pose) else {
        return;
    };
    let appearance = Appearance {
        gain: 0.9,
        offset: 0.02,
        gamma: 1.1,
        noise_sigma: 0.01,
        blur_sigma_px: 0.7,
    };
    group.bench_function("appearance_all", |b| b.iter(|| appearance.apply(&image, 3)));
    let linear = Appearance {
        gamma: 1.0,
        ..appearance
    };
    group.bench_function("appearance_linear", |b| b.iter(|| linear.apply(&image, 3)));
    let noise_only = Appearance {
        noise_sigma: 0.01,
        ..Appearance::neutral()
    };
    group.bench_function("appearance_noise", |b| {
        b.iter(|| noise_only.apply(&image, 3))
    });
    group.finish();
}

/// The group lives in a private module, so its generated `pub fn` needs no docs.
mod group {
    use super::{map_generation, render};
    criterion::criterion_group!(benches, map_generation, render);
}
criterion_main!(group::benches);
