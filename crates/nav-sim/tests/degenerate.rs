//! Degenerate scenes: a large textureless area under part of the plan, a
//! plan that leaves the map, a live camera with a saturated half. The run
//! flies on prediction where it must, records each failed step with its
//! reason, ends with a clear status, and no record holds a NaN.

use std::sync::Arc;

use entropy_image::{Par, Plane};
use nav_scene::{FlatPatch, Map, MapConfig};
use nav_sim::{
    CameraSpec, EstimatorKind, ImageMeasure, MapScene, NavError, PlanSpec, Pose, PoseDelta,
    ReferenceMode, Role, RunResult, RunStatus, Scenario, Scene, StepRecord, StepStatus,
    TransformKind, navigate,
};

/// A small, fast scenario: 64² images (179 m across at 2000 m) over an
/// 840 m map, the direct estimator on IEI planes, 20 steps of (4, 4) m.
fn small() -> Scenario {
    let mut scenario = Scenario::paper();
    scenario.iterations = 20;
    scenario.planned_start = Pose::new(360.0, 360.0, 2000.0);
    scenario.start = scenario
        .planned_start
        .moved_by(&PoseDelta::new(12.0, -12.0, -40.0));
    scenario.camera = CameraSpec {
        image_size_px: 64,
        reference_images: ReferenceMode::Camera,
        ..scenario.camera
    };
    scenario.aligner.transform = TransformKind::Iei;
    scenario.aligner.estimator = EstimatorKind::Direct;
    scenario
}

fn map(flat_patches: Vec<FlatPatch>) -> Map {
    let config = MapConfig {
        metres_per_px: 1.4,
        flat_patches,
        ..MapConfig::with_size(600, 600)
    };
    Map::procedural(&config, 3, Par::Seq).unwrap_or_else(|e| panic!("{e}"))
}

fn fly<S: Scene>(scenario: &Scenario, scene: S) -> Result<RunResult, NavError> {
    let mut measure = ImageMeasure {
        scene,
        aligner: scenario.aligner.build()?,
        sampling: scenario.sampling(),
        par: Par::Seq,
    };
    navigate(&scenario.loop_config(), &scenario.plan()?, &mut measure)
}

fn pose_values(p: &Pose) -> [f64; 4] {
    [p.x_m, p.y_m, p.z_m, p.yaw_rad]
}

fn delta_values(d: &PoseDelta) -> [f64; 4] {
    d.to_array()
}

/// Every f64 of a record (the destructuring fails to compile when a field
/// is added, so a new field cannot slip past this check).
fn record_values(record: &StepRecord) -> Vec<(&'static str, f64)> {
    let StepRecord {
        step: _,
        truth,
        planned,
        true_offset,
        measurement,
        fit,
        estimate,
        covariance,
        innovation,
        innovation_covariance,
        nis,
        measurement_covariance,
        confidence,
        nees,
        correction,
        motion_error,
        status,
    } = record;
    let mut values: Vec<(&'static str, f64)> = Vec::new();
    let mut push = |name: &'static str, vs: &[f64]| values.extend(vs.iter().map(|&v| (name, v)));
    push("truth", &pose_values(truth));
    push("planned", &pose_values(planned));
    push("true_offset", &delta_values(true_offset));
    if let Some(m) = measurement {
        push("measurement", &delta_values(m));
    }
    if let Some(f) = fit {
        push("fit.affine", &f.affine);
        push("fit.rms", &[f.rms]);
    }
    push("estimate", &delta_values(estimate));
    push("covariance", covariance);
    if let Some(v) = innovation {
        push("innovation", v);
    }
    if let Some(v) = innovation_covariance {
        push("innovation_covariance", v);
    }
    if let Some(v) = nis {
        push("nis", &[*v]);
    }
    if let Some(v) = measurement_covariance {
        push("measurement_covariance", v);
    }
    if let Some(v) = confidence {
        push("confidence", &[*v]);
    }
    if let Some(v) = nees {
        push("nees", &[*v]);
    }
    push("correction", &delta_values(correction));
    push("motion_error", &delta_values(motion_error));
    match status {
        StepStatus::Ok | StepStatus::EstimateFailed { .. } | StepStatus::Unreliable { .. } => {}
        StepStatus::GatedOut { nis, bound } | StepStatus::Reset { nis, bound } => {
            // no gate is an infinite bound by design; the NIS is a number
            push("status.nis", &[*nis]);
            if !bound.is_infinite() {
                push("status.bound", &[*bound]);
            }
        }
    }
    values
}

/// The invariants every run keeps, degenerate or not.
fn assert_sound(name: &str, run: &RunResult) {
    for record in &run.records {
        for (field, value) in record_values(record) {
            assert!(
                value.is_finite(),
                "{name}: step {} {field} = {value}",
                record.step
            );
        }
        if let StepStatus::EstimateFailed { reason } = &record.status {
            assert!(
                !reason.trim().is_empty(),
                "{name}: step {} failed without a reason",
                record.step
            );
            assert!(record.measurement.is_none() || record.nis.is_none());
        }
    }
    let failed = run
        .records
        .iter()
        .filter(|r| matches!(r.status, StepStatus::EstimateFailed { .. }))
        .count();
    assert_eq!(failed, run.n_failed_steps, "{name}");
    assert_eq!(run.records.len(), run.iterations_flown, "{name}");
    for (k, r) in run.records.iter().enumerate() {
        assert_eq!(r.step, k, "{name}");
    }
    assert!(run.final_error.is_finite(), "{name}: {:?}", run.final_error);
    assert!(
        pose_values(&run.final_truth).iter().all(|v| v.is_finite()),
        "{name}"
    );
}

#[test]
fn a_textureless_area_under_the_plan_is_flown_on_prediction() {
    let scenario = small();
    // Flat "water" from 380 m to 720 m: the footprints of the middle and late
    // steps (179 m across, centred 370..440 m) see nothing but it.
    let water = FlatPatch {
        min_x_m: 300.0,
        min_y_m: 300.0,
        max_x_m: 720.0,
        max_y_m: 720.0,
        value: 0.35,
    };
    let ground = Arc::new(map(vec![water]));
    let run = fly(&scenario, scenario.scene(ground).unwrap()).unwrap();
    assert_sound("water", &run);
    assert_eq!(run.status, RunStatus::Completed);
    assert_eq!(run.iterations_flown, scenario.iterations);
    assert!(
        run.n_failed_steps > 0,
        "a flat area must make estimates fail"
    );
    for record in &run.records {
        if let StepStatus::EstimateFailed { reason } = &record.status {
            assert!(
                reason.contains("textureless")
                    || reason.contains("constant")
                    || reason.contains("singular"),
                "step {}: {reason}",
                record.step
            );
            // flown on prediction: no measurement entered the filter
            assert!(record.nis.is_none(), "step {}", record.step);
        }
    }
    // the same scene without the water measures every step
    let textured = fly(&scenario, scenario.scene(map(Vec::new())).unwrap()).unwrap();
    assert_sound("land", &textured);
    assert_eq!(textured.n_failed_steps, 0);
}

#[test]
fn a_plan_that_leaves_the_map_ends_with_left_map() {
    let mut scenario = small();
    // 30 m per step east: the 179 m footprint leaves the 840 m map after
    // about a dozen steps.
    scenario.plan = PlanSpec::Straight {
        step: PoseDelta::new(30.0, 0.0, 0.0),
    };
    let run = fly(&scenario, scenario.scene(map(Vec::new())).unwrap()).unwrap();
    assert_sound("leaving", &run);
    match run.status {
        RunStatus::LeftMap { step, truth } => {
            assert_eq!(step, run.iterations_flown);
            assert!(
                step > 3 && step < scenario.iterations,
                "left at step {step}"
            );
            assert!(pose_values(&truth).iter().all(|v| v.is_finite()));
        }
        RunStatus::Completed => panic!("the plan leaves the map, the run cannot complete"),
    }
    assert_eq!(RunStatus::Completed.name(), "completed");
    assert_eq!(run.status.name(), "left_map");
}

/// A live camera whose right half is saturated (blown out by glare).
struct SaturatedHalf(MapScene);

impl Scene for SaturatedHalf {
    fn render(&self, pose: &nav_sim::Pose, role: Role, step: usize) -> Result<Plane, NavError> {
        let mut image = self.0.render(pose, role, step)?;
        if role == Role::Live {
            let half = image.width() / 2;
            for (x, _, pixel) in image.enumerate_pixels_mut() {
                if x >= half {
                    pixel.0[0] = 1.0;
                }
            }
        }
        Ok(image)
    }

    fn contains(&self, pose: &nav_sim::Pose, role: Role) -> bool {
        self.0.contains(pose, role)
    }
}

#[test]
fn a_live_image_with_a_saturated_half_keeps_every_record_finite() {
    for transform in [
        TransformKind::Identity,
        TransformKind::Iei,
        TransformKind::Cei,
    ] {
        let mut scenario = small();
        scenario.aligner.transform = transform;
        let scene = SaturatedHalf(scenario.scene(map(Vec::new())).unwrap());
        let run = fly(&scenario, scene).unwrap();
        let name = format!("{transform:?}");
        assert_sound(&name, &run);
        assert_eq!(run.status, RunStatus::Completed, "{name}");
        assert_eq!(run.iterations_flown, scenario.iterations, "{name}");
        eprintln!(
            "saturated half, {name}: failed {}, gated {}, reset {}, final {:?}",
            run.n_failed_steps, run.n_gated_steps, run.n_reset_steps, run.final_error
        );
    }
}
