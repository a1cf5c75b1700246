//! Map and world from GeoTIFF files: the world on the map's grid, CRS and
//! overlap errors, and the early too-small-ground error.

// Test helpers may unwrap (clippy.toml allows it only inside #[test] fns).
#![allow(clippy::unwrap_used)]

use std::path::PathBuf;

use entropy_image::Par;
use geo_raster::{Crs, GeoRaster, GeoReference, GeoTransform, SampleFormat};
use nav_sim::{
    CameraSpec, MapSpec, NavError, OracleMeasure, Pose, ReferenceMode, Role, RunStatus, Scenario,
    Scene, navigate,
};

fn fixture(relative: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/landsat")
        .join(relative)
        .display()
        .to_string()
}

const L5_2000_B3: &str = "l5-2000-2010/LT05_L1TP_167055_20000309_20161214_01_T1_B3.TIF";
const L5_2010_B3: &str = "l5-2000-2010/LT51670552010352MLK00_B3.tif";

fn geotiff(path: String) -> MapSpec {
    MapSpec::GeoTiff {
        path,
        band: 1,
        metres_per_px: None,
    }
}

/// A camera that fits a 101 × 101 tile of 30 m (3.03 km): 48 px of 30 m at
/// 2000 m, poses near the middle.
fn on_tile() -> Scenario {
    Scenario {
        iterations: 10,
        start: Pose::new(1560.0, 1440.0, 1900.0),
        planned_start: Pose::new(1500.0, 1500.0, 2000.0),
        plan: nav_sim::PlanSpec::Straight {
            step: nav_sim::PoseDelta::new(10.0, 0.0, 0.0),
        },
        camera: CameraSpec {
            image_size_px: 48,
            metres_per_px_at: 30.0,
            reference_altitude_m: 2000.0,
            reference_images: ReferenceMode::Camera,
        },
        map: geotiff(fixture(L5_2000_B3)),
        world: Some(geotiff(fixture(L5_2010_B3))),
        ..Scenario::paper()
    }
}

fn write_tmp(name: &str, raster: &GeoRaster) -> String {
    let dir = std::env::temp_dir().join(format!("nav-sim-ground-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    geo_raster::write(&path, raster).unwrap();
    path.display().to_string()
}

#[test]
fn a_world_on_the_same_grid_is_the_other_image() {
    let scenario = on_tile();
    scenario.validate().unwrap();
    let ground = scenario.ground(Par::Seq).unwrap();
    let world = ground.world.as_ref().unwrap();
    assert_eq!(ground.map.metres_per_px(), 30.0);
    assert_eq!(world.ground.width(), 101);
    assert_eq!(world.coverage_m, ground.map.bounds_m());
    assert_ne!(world.ground.plane().as_raw(), ground.map.plane().as_raw());
    // positions in the map's CRS: pixel (0, 0)'s centre
    assert_eq!(
        ground.map.to_map_coordinates(0.0, 0.0),
        Some((589_050.0, 756_150.0))
    );
    let scene = scenario.scene_over(ground.clone()).unwrap();
    let pose = scenario.start;
    let live = scene.render(&pose, Role::Live, 0).unwrap();
    let live_from_map = scenario
        .scene(ground.map.clone())
        .unwrap()
        .render(&pose, Role::Live, 0)
        .unwrap();
    assert_ne!(
        live.as_raw(),
        live_from_map.as_raw(),
        "the live camera must see the world"
    );
    let plan = scenario.plan().unwrap();
    let run = navigate(
        &scenario.loop_config(),
        &plan,
        &mut OracleMeasure::exact(scenario.sampling()),
    )
    .unwrap();
    assert_eq!(run.status, RunStatus::Completed);
}

#[test]
fn a_world_on_another_grid_is_resampled_and_clipped() {
    let map = geo_raster::read(fixture(L5_2000_B3), 1).unwrap();
    let t = map.georef.unwrap().transform;
    // the world: 60 m pixels, starting 600 m east of the map
    let world_t = GeoTransform {
        origin_easting: t.origin_easting + 600.0,
        pixel_width: 60.0,
        pixel_height: 60.0,
        ..t
    };
    let coarse = map.resample_onto(&world_t, 40, 50).unwrap();
    let coarse = GeoRaster {
        data: coarse
            .data
            .iter()
            .map(|v| if v.is_nan() { 0.0 } else { *v })
            .collect(),
        ..coarse
    };
    let mut scenario = on_tile();
    scenario.world = Some(geotiff(write_tmp("coarse.tif", &coarse)));
    let ground = scenario.ground(Par::Seq).unwrap();
    let world = ground.world.as_ref().unwrap();
    assert_eq!((world.ground.width(), world.ground.height()), (101, 101));
    // covered from 600 m east of the map's west edge
    assert!(
        (world.coverage_m[0] - (600.0 - 15.0)).abs() < 1e-6,
        "{:?}",
        world.coverage_m
    );
    let scene = scenario.scene_over(ground).unwrap();
    assert!(scene.contains(&scenario.start, Role::Live));
    assert!(!scene.contains(&Pose::new(800.0, 1500.0, 2000.0), Role::Live));
    assert!(scene.contains(&Pose::new(800.0, 1500.0, 2000.0), Role::Reference));
}

#[test]
fn map_and_world_must_share_the_crs_and_overlap() {
    let map = geo_raster::read(fixture(L5_2000_B3), 1).unwrap();
    let mut other_crs = map.clone();
    other_crs.georef = Some(GeoReference {
        crs: Some(Crs::Projected(32636)),
        ..map.georef.unwrap()
    });
    let mut scenario = on_tile();
    scenario.world = Some(geotiff(write_tmp("utm36.tif", &other_crs)));
    let error = scenario.ground(Par::Seq).unwrap_err();
    assert!(matches!(error, NavError::CrsMismatch { .. }), "{error}");
    let text = error.to_string();
    assert!(
        text.contains("EPSG:32637") && text.contains("EPSG:32636"),
        "{text}"
    );

    let mut far = map.clone();
    let g = map.georef.unwrap();
    far.georef = Some(GeoReference {
        transform: GeoTransform {
            origin_easting: g.transform.origin_easting + 10_000.0,
            ..g.transform
        },
        ..g
    });
    scenario.world = Some(geotiff(write_tmp("far.tif", &far)));
    let error = scenario.ground(Par::Seq).unwrap_err();
    assert!(matches!(error, NavError::NoOverlap { .. }), "{error}");

    let plain = GeoRaster {
        georef: None,
        ..map
    };
    scenario.world = Some(geotiff(write_tmp("plain.tif", &plain)));
    let error = scenario.ground(Par::Seq).unwrap_err();
    assert!(matches!(error, NavError::GroundMismatch { .. }), "{error}");
}

#[test]
fn a_ground_too_small_for_the_camera_is_an_error_before_the_first_step() {
    // the paper camera (256 px, 717 m at 2000 m) on a 3 × 3 map of 1 m
    let tiny = GeoRaster::new(
        3,
        3,
        (0..9).map(|v| v as f32).collect(),
        SampleFormat::U8,
        None,
    )
    .unwrap();
    let scenario = Scenario {
        map: MapSpec::GeoTiff {
            path: write_tmp("tiny.tif", &tiny),
            band: 1,
            metres_per_px: Some(1.0),
        },
        ..Scenario::paper()
    };
    scenario.validate().unwrap();
    let ground = scenario.ground(Par::Seq).unwrap();
    let error = scenario.scene_over(ground).unwrap_err();
    match &error {
        NavError::FootprintOffGround { ground, what, .. } => {
            assert_eq!((*ground, *what), ("map", "planned_start"));
        }
        other => panic!("{other}"),
    }
    assert!(error.to_string().contains("too small"), "{error}");
    // a procedural map's size is known: Scenario::validate says it already
    let small = Scenario {
        map: MapSpec::Procedural {
            seed: 1,
            width_px: 300,
            height_px: 300,
            metres_per_px: 1.4,
        },
        ..Scenario::paper()
    };
    assert!(matches!(
        small.validate(),
        Err(NavError::FootprintOffGround { ground: "map", .. })
    ));
    // and the world is checked at the start
    let mut scenario = on_tile();
    scenario.start = Pose::new(100.0, 1500.0, 1900.0);
    let ground = scenario.ground(Par::Seq).unwrap();
    assert!(matches!(
        scenario.scene_over(ground),
        Err(NavError::FootprintOffGround {
            ground: "world",
            what: "start",
            ..
        })
    ));
}

#[test]
fn the_scenario_toml_has_the_geotiff_form() {
    let scenario = on_tile();
    let text = scenario.to_toml_string().unwrap();
    assert!(text.contains("kind = \"geotiff\""), "{text}");
    assert!(text.contains("[world]"), "{text}");
    assert_eq!(Scenario::from_toml_str(&text).unwrap(), scenario);
    // the paper preset's TOML has no [world]
    assert!(
        !Scenario::paper()
            .to_toml_string()
            .unwrap()
            .contains("world")
    );
    let bad = text.replace("band = 1", "band = 0");
    assert!(matches!(
        Scenario::from_toml_str(&bad),
        Err(NavError::InvalidConfig {
            field: "map.band",
            ..
        })
    ));
}
