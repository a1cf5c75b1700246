//! The loop on rendered images: a real scene and a real aligner.

use entropy_flow::LucasKanade;
use entropy_image::{Identity, IeiConfig, Par, PlaneTransform};
use motion_model::{AffineFit, FlowFitAligner};
use nav_scene::{FlatPatch, Map, MapConfig};
use nav_sim::{
    ImageMeasure, MapSpec, Measure, NavError, Pose, PoseDelta, ReferenceMode, RunStatus, Scenario,
    StepStatus, navigate,
};

fn aligner<T: PlaneTransform>(transform: T) -> FlowFitAligner<T, LucasKanade, AffineFit> {
    FlowFitAligner {
        transform,
        flow: LucasKanade::default(),
        fit: AffineFit::paper_defaults(),
    }
}

/// The paper scenario on a 1200² map of 1.4 m (1.68 km: enough for the
/// paper's plan, which ends near (692, 804) m).
fn small_paper() -> Scenario {
    Scenario {
        map: MapSpec::Procedural {
            seed: 1,
            width_px: 1200,
            height_px: 1200,
            metres_per_px: 1.4,
        },
        ..Scenario::paper()
    }
}

fn map_of(scenario: &Scenario) -> Result<Map, NavError> {
    scenario
        .procedural_map(Par::Seq)?
        .ok_or(NavError::InvalidConfig {
            field: "map",
            value: "image".into(),
            reason: "test needs a procedural map",
        })
}

#[test]
fn image_measure_recovers_a_known_offset() {
    let mut scenario = small_paper();
    scenario.camera.reference_images = ReferenceMode::Camera;
    let map = map_of(&scenario).unwrap();
    let mut measure = ImageMeasure {
        scene: scenario.scene(map).unwrap(),
        aligner: aligner(Identity),
        sampling: scenario.sampling(),
        par: Par::Seq,
    };
    let planned = Pose::new(700.0, 700.0, 2000.0);
    for offset in [
        PoseDelta::new(14.0, -8.4, -60.0),
        PoseDelta::new(-30.0, 20.0, 80.0),
        PoseDelta::new(0.0, 0.0, 0.0),
    ] {
        let truth = planned.moved_by(&offset);
        assert!(measure.contains(&planned, &truth));
        let m = measure.measure(&planned, &truth, 0).unwrap();
        let e = m.offset;
        assert!(
            (e.dx_m - offset.dx_m).abs() < 1.5
                && (e.dy_m - offset.dy_m).abs() < 1.5
                && (e.dz_m - offset.dz_m).abs() < 8.0,
            "measured {e:?} for {offset:?}"
        );
        assert!(m.fit.is_some_and(|f| f.n_inliers > 100));
    }
    // Off the map: the measure says so before rendering.
    assert!(!measure.contains(&planned, &Pose::new(50.0, 700.0, 2000.0)));
}

fn fly_paper<A: motion_model::Aligner>(aligner: A) -> Result<nav_sim::RunResult, NavError> {
    let scenario = small_paper();
    let map = map_of(&scenario)?;
    let mut measure = ImageMeasure {
        scene: scenario.scene(map)?,
        aligner,
        sampling: scenario.sampling(),
        par: Par::Seq,
    };
    navigate(&scenario.loop_config(), &scenario.plan()?, &mut measure)
}

/// The scenario's own measurement (CEI, direct estimator) and pyramidal
/// Lucas–Kanade + affine fit on raw intensities and on the IEI.
#[test]
fn paper_scenario_with_cei_identity_and_iei_on_a_procedural_map() {
    for (name, run) in [
        (
            "cei, direct (the paper preset)",
            fly_paper(small_paper().aligner.build().unwrap()).unwrap(),
        ),
        (
            "identity, pyramid LK",
            fly_paper(aligner(Identity)).unwrap(),
        ),
        (
            "iei, pyramid LK",
            fly_paper(aligner(IeiConfig::paper())).unwrap(),
        ),
    ] {
        assert_eq!(run.status, RunStatus::Completed);
        let e = run.final_error;
        eprintln!(
            "{name}: final error {e:?}, failed {}, gated {}, reset {}",
            run.n_failed_steps, run.n_gated_steps, run.n_reset_steps
        );
        assert!(
            e.dx_m.abs() < 10.0 && e.dy_m.abs() < 10.0 && e.dz_m.abs() < 10.0,
            "{name}: {e:?}"
        );
        assert!(
            run.n_failed_steps + run.n_gated_steps + run.n_reset_steps < 10,
            "{name}"
        );
        // After the transient the carrier stays near the plan.
        assert!(
            run.records[20..]
                .iter()
                .all(|r| r.true_offset.horizontal_m() < 15.0 && r.true_offset.dz_m.abs() < 20.0),
            "{name}"
        );
    }
}

#[test]
fn the_loop_survives_a_textureless_region() {
    let scenario = small_paper();
    // A flat 900 m square over the middle of the plan: images there have no
    // texture at all for many steps.
    let config = MapConfig {
        metres_per_px: 1.4,
        flat_patches: vec![FlatPatch {
            min_x_m: 150.0,
            min_y_m: 250.0,
            max_x_m: 1050.0,
            max_y_m: 1150.0,
            value: 0.5,
        }],
        ..MapConfig::with_size(1200, 1200)
    };
    let map = Map::procedural(&config, 1, Par::Seq).unwrap();
    let mut measure = ImageMeasure {
        scene: scenario.scene(map).unwrap(),
        aligner: aligner(IeiConfig::paper()),
        sampling: scenario.sampling(),
        par: Par::Seq,
    };
    let run = navigate(
        &scenario.loop_config(),
        &scenario.plan().unwrap(),
        &mut measure,
    )
    .unwrap();
    let bad = run
        .records
        .iter()
        .filter(|r| !matches!(r.status, StepStatus::Ok))
        .count();
    eprintln!(
        "textureless: status {:?}, failed {}, gated {}, final {:?}",
        run.status, run.n_failed_steps, run.n_gated_steps, run.final_error
    );
    assert_eq!(
        bad,
        run.n_failed_steps + run.n_gated_steps + run.n_reset_steps
    );
    assert!(
        run.n_failed_steps > 0,
        "a flat region must make some estimates fail"
    );
    assert!(
        run.records
            .iter()
            .all(|r| r.estimate.is_finite() && r.covariance.iter().all(|v| v.is_finite()))
    );
    assert!(run.final_error.is_finite());
}
