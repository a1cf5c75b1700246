//! The paper scenario flown over real nadir photographs
//! (`../shared/data/brighton-beach`, beside the checkout; BSD-2, not part of
//! the repository). When the data are absent the test says so and passes
//! without checking anything.

// Test helpers may unwrap (clippy.toml allows it only inside #[test] fns).
#![allow(clippy::unwrap_used)]

use std::path::PathBuf;

use nav_scene::Map;
use nav_sim::{ImageMeasure, RunStatus, Scenario, TransformKind, navigate};

fn data_dir() -> Option<PathBuf> {
    let dir =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/brighton-beach/small");
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!(
            "real_imagery: {} is absent; skipping the flights over real photographs",
            dir.display()
        );
        None
    }
}

/// A 1000×562 frame declared at 2.4 m per pixel covers 2.4 × 1.35 km, enough
/// for the paper scenario's start, plan and the rig's widest footprint.
const FRAME_METRES_PER_PX: f64 = 2.4;

fn fly(frame: &str, transform: TransformKind) -> nav_sim::RunResult {
    let dir = data_dir().unwrap_or_default();
    let plane = image::open(dir.join(frame)).unwrap().to_luma32f();
    let map = Map::from_plane(plane, FRAME_METRES_PER_PX).unwrap();
    let mut scenario = Scenario::paper();
    scenario.aligner.transform = transform;
    let mut measure = ImageMeasure {
        scene: scenario.scene(map).unwrap(),
        aligner: scenario.aligner.build().unwrap(),
        sampling: scenario.sampling(),
        par: entropy_image::Par::Seq,
    };
    navigate(
        &scenario.loop_config(),
        &scenario.plan().unwrap(),
        &mut measure,
    )
    .unwrap()
}

#[test]
fn cei_ends_within_ten_metres_over_real_photographs() {
    if data_dir().is_none() {
        return;
    }
    for frame in ["DJI_0018.png", "DJI_0027.png", "DJI_0035.png"] {
        let run = fly(frame, TransformKind::Cei);
        assert_eq!(run.status, RunStatus::Completed, "{frame}");
        let e = run.final_error;
        for (axis, value) in [("X", e.dx_m), ("Y", e.dy_m), ("Z", e.dz_m)] {
            assert!(
                value.is_finite() && value.abs() < 10.0,
                "{frame}: final {axis} error {value} m"
            );
        }
    }
}
