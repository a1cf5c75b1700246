//! Plans, pose conversions and the scenario file.

use motion_model::GroundSampling;
use nav_sim::{
    NavError, Plan, PlanSpec, Pose, PoseDelta, Scenario, TransformKind, affine_between,
    offset_from_affine, wrap_angle,
};
use proptest::prelude::*;

#[test]
fn straight_plan_has_constant_increments() {
    let start = Pose::new(10.0, 20.0, 2000.0);
    let plan = Plan::straight(start, PoseDelta::new(4.0, -3.0, 1.0), 75).unwrap();
    assert_eq!(plan.len(), 76);
    assert_eq!(plan.poses()[0], start);
    for k in 0..75 {
        let d = plan.increment(k);
        assert!(
            (d.dx_m - 4.0).abs() < 1e-9
                && (d.dy_m + 3.0).abs() < 1e-9
                && (d.dz_m - 1.0).abs() < 1e-9
        );
    }
    assert_eq!(plan.increment(75), PoseDelta::default());
}

#[test]
fn arc_plan_keeps_its_radius_and_step() {
    let start = Pose::new(1100.0, 1000.0, 2000.0);
    let plan = Plan::arc(start, 1000.0, 1000.0, 0.05, 40).unwrap();
    let chord = 2.0 * 100.0 * (0.025_f64).sin();
    for (k, p) in plan.poses().iter().enumerate() {
        assert!(((p.x_m - 1000.0).hypot(p.y_m - 1000.0) - 100.0).abs() < 1e-9);
        assert_eq!(p.z_m, 2000.0);
        if k < 40 {
            assert!((plan.increment(k).horizontal_m() - chord).abs() < 1e-9);
        }
    }
    assert!(matches!(
        Plan::arc(start, 1100.0, 1000.0, 0.05, 3),
        Err(NavError::InvalidConfig {
            field: "plan.centre",
            ..
        })
    ));
}

#[test]
fn waypoint_plan_walks_the_polyline_at_constant_spacing() {
    let start = Pose::new(0.0, 0.0, 2000.0);
    let points = [Pose::new(30.0, 0.0, 2000.0), Pose::new(30.0, 40.0, 2000.0)];
    let plan = Plan::waypoints(start, &points, 5.0, 20).unwrap();
    assert_eq!(plan.len(), 21);
    assert_eq!(plan.poses()[6], Pose::new(30.0, 0.0, 2000.0));
    let p8 = plan.poses()[8];
    assert!((p8.x_m - 30.0).abs() < 1e-9 && (p8.y_m - 10.0).abs() < 1e-9);
    // Total length 70 m: holds at the end from step 14.
    for k in 14..=20 {
        let p = plan.poses()[k];
        assert!(
            (p.x_m - 30.0).abs() < 1e-9 && (p.y_m - 40.0).abs() < 1e-9,
            "step {k}: {p:?}"
        );
    }
    assert!(matches!(
        Plan::waypoints(start, &points, 0.0, 5),
        Err(NavError::InvalidConfig { .. })
    ));
}

#[test]
fn invalid_plans_are_errors() {
    assert!(matches!(
        Plan::from_poses(vec![]),
        Err(NavError::PlanTooShort { .. })
    ));
    assert!(matches!(
        Plan::from_poses(vec![Pose::new(0.0, 0.0, -1.0)]),
        Err(NavError::InvalidPose { what: "plan", .. })
    ));
    assert!(matches!(
        Plan::from_poses(vec![Pose::new(f64::NAN, 0.0, 1.0)]),
        Err(NavError::InvalidPose { .. })
    ));
    let spec = PlanSpec::Poses {
        poses: vec![Pose::new(0.0, 0.0, 100.0); 3],
    };
    assert!(matches!(
        spec.build(Pose::new(0.0, 0.0, 100.0), 5),
        Err(NavError::PlanTooShort {
            needed: 6,
            found: 3
        })
    ));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]
    #[test]
    fn affine_and_offset_are_inverse(
        x in 0.0f64..3000.0, y in 0.0f64..3000.0, z in 1500.0f64..2500.0, yaw_ref in -3.1f64..3.1,
        dx in -100.0f64..100.0, dy in -100.0f64..100.0, dz in -300.0f64..300.0, dyaw in -0.5f64..0.5,
    ) {
        let sampling = GroundSampling::paper();
        let reference = Pose::new(x, y, z).with_yaw(yaw_ref);
        let truth = reference.moved_by(&PoseDelta { dx_m: dx, dy_m: dy, dz_m: dz, dyaw_rad: dyaw });
        let affine = affine_between(&reference, &truth, &sampling).unwrap();
        let back = offset_from_affine(&affine, &reference, &sampling).unwrap();
        prop_assert!((back.dx_m - dx).abs() < 1e-7 && (back.dy_m - dy).abs() < 1e-7);
        prop_assert!((back.dz_m - dz).abs() < 1e-7 && (back.dyaw_rad - dyaw).abs() < 1e-10);
    }
}

#[test]
fn design_formula_without_rotation() {
    // s = 1 + (a1 + a5)/2, z_live = z_ref/s, ΔXY = −gsd(z_live)·(a3, a6).
    let sampling = GroundSampling::paper();
    let reference = Pose::new(500.0, 500.0, 2000.0);
    let mut affine = motion_model::Affine::identity();
    affine.a = [0.05, 0.0, 3.0, 0.0, 0.05, -2.0];
    let offset = offset_from_affine(&affine, &reference, &sampling).unwrap();
    let z_live = 2000.0 / 1.05;
    let gsd = 2.8 * z_live / 2000.0;
    assert!((offset.dz_m - (z_live - 2000.0)).abs() < 1e-9);
    assert!((offset.dx_m + gsd * 3.0).abs() < 1e-9 && (offset.dy_m - gsd * 2.0).abs() < 1e-9);
}

#[test]
fn angles_wrap() {
    assert!((wrap_angle(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
    assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-15);
    assert!((wrap_angle(7.0) - (7.0 - std::f64::consts::TAU)).abs() < 1e-12);
}

#[test]
fn paper_preset_has_the_papers_numbers() {
    let s = Scenario::paper();
    assert_eq!(s.iterations, 75);
    assert_eq!(
        (s.start.x_m, s.start.y_m, s.start.z_m),
        (448.0, 448.0, 1860.0)
    );
    assert!(
        (s.planned_start.x_m - 392.0).abs() < 1e-9 && (s.planned_start.y_m - 504.0).abs() < 1e-9
    );
    assert_eq!(s.planned_start.z_m, 2000.0);
    let paper_px = Pose::from_map_px(140.0, 180.0, 2.0, nav_sim::PAPER_METRES_PER_MAP_PX);
    assert!(
        (paper_px.y_m - s.planned_start.y_m).abs() < 1e-9 && (paper_px.z_m - 2000.0).abs() < 1e-9
    );
    assert_eq!(s.camera.image_size_px, 256);
    assert_eq!(s.aligner.transform, TransformKind::Cei);
    s.validate().unwrap();
    assert_eq!(s.plan().unwrap().len(), 76);
    assert!(Scenario::preset("paper").is_ok());
    assert!(matches!(
        Scenario::preset("moon"),
        Err(NavError::InvalidConfig {
            field: "preset",
            ..
        })
    ));
}

#[test]
fn scenario_round_trips_through_toml() {
    let s = Scenario::paper();
    let text = s.to_toml_string().unwrap();
    let back = Scenario::from_toml_str(&text).unwrap();
    assert_eq!(back, s);
    // Every plan kind round-trips too.
    for plan in [
        PlanSpec::Arc {
            centre_x_m: 1000.0,
            centre_y_m: 1000.0,
            angle_per_step_rad: 0.01,
        },
        PlanSpec::Waypoints {
            points: vec![Pose::new(900.0, 900.0, 2000.0)],
            spacing_m: 6.0,
        },
    ] {
        let s = Scenario {
            plan,
            ..Scenario::paper()
        };
        assert_eq!(
            Scenario::from_toml_str(&s.to_toml_string().unwrap()).unwrap(),
            s
        );
    }
}

#[test]
fn bad_scenario_files_are_errors() {
    let text = Scenario::paper().to_toml_string().unwrap();
    let unknown = text.replacen("iterations = 75", "iterations = 75\nspeed = 3", 1);
    let err = Scenario::from_toml_str(&unknown).unwrap_err();
    assert!(
        matches!(err, NavError::Toml(_)) && err.to_string().contains("speed"),
        "{err}"
    );
    let missing = text.replacen("iterations = 75\n", "", 1);
    assert!(matches!(
        Scenario::from_toml_str(&missing),
        Err(NavError::Toml(_))
    ));
    let zero = text.replacen("iterations = 75", "iterations = 0", 1);
    assert!(matches!(
        Scenario::from_toml_str(&zero),
        Err(NavError::InvalidConfig {
            field: "iterations",
            ..
        })
    ));
    let mut s = Scenario::paper();
    s.carrier.gain[1] = -1.0;
    assert!(matches!(
        s.validate(),
        Err(NavError::InvalidConfig {
            field: "carrier.gain",
            ..
        })
    ));
    let mut s = Scenario::paper();
    s.tracker.gate_probability = Some(1.0);
    assert!(matches!(
        s.validate(),
        Err(NavError::InvalidConfig {
            field: "tracker.gate_probability",
            ..
        })
    ));
    let mut s = Scenario::paper();
    s.start.z_m = 0.0;
    assert!(matches!(
        s.validate(),
        Err(NavError::InvalidPose { what: "start", .. })
    ));
}

#[test]
fn committed_paper_scenario_file_matches_the_preset() {
    // `REGENERATE=1 cargo test -p nav-sim` rewrites it on purpose.
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/paper.toml");
    let text = Scenario::paper().to_toml_string().unwrap();
    if std::env::var_os("REGENERATE").is_some() {
        std::fs::write(path, &text).unwrap();
    }
    let committed = std::fs::read_to_string(path).unwrap();
    assert_eq!(
        Scenario::from_toml_str(&committed).unwrap(),
        Scenario::paper()
    );
}

#[test]
fn the_aligner_table_takes_old_keys_and_partial_parameter_tables() {
    let text = Scenario::paper().to_toml_string().unwrap();
    let start = text.find("[aligner]").unwrap();
    let end = start + text[start..].find("\n[appearance]").unwrap();
    let with = |aligner: &str| format!("{}{aligner}{}", &text[..start], &text[end..]);
    // the keys of the first scenario files
    let old = with(
        "[aligner]\ntransform = \"iei\"\nmodel = \"histogram\"\nhistogram_bins = 32\n\
         contrast_floor = 0.15\nestimator = \"paper_lk\"\n",
    );
    let s = Scenario::from_toml_str(&old).unwrap();
    assert_eq!(s.aligner.transform, TransformKind::Iei);
    assert_eq!(
        s.aligner.entropy_model,
        nav_sim::EntropyModelKind::Histogram
    );
    // one parameter of one estimator, the rest the library defaults
    let partial = with("[aligner]\n[aligner.direct]\nmax_iterations = 7\n");
    let s = Scenario::from_toml_str(&partial).unwrap();
    assert_eq!(s.aligner.direct.max_iterations, 7);
    assert_eq!(
        s.aligner,
        nav_sim::AlignerSpec {
            direct: motion_model::DirectConfig {
                max_iterations: 7,
                ..motion_model::DirectConfig::defaults()
            },
            ..nav_sim::AlignerSpec::default()
        }
    );
    // a bad value is named by its path
    let bad = with("[aligner]\n[aligner.direct]\nmax_iterations = 0\n");
    let err = Scenario::from_toml_str(&bad).unwrap_err();
    assert!(err.to_string().contains("direct.max_iterations"), "{err}");
    let unknown = with("[aligner]\nestimatorr = \"direct\"\n");
    assert!(matches!(
        Scenario::from_toml_str(&unknown),
        Err(NavError::Toml(_))
    ));
}
