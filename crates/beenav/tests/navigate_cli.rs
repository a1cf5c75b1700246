//! Run the real `beenav navigate`.

#![allow(clippy::unwrap_used)]

mod common;
use common::{beenav, temp_dir};

use std::process::Output;

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// A failure: exit 1, one stderr line that contains every `needle`, no panic.
fn assert_fails(output: &Output, needles: &[&str]) {
    let err = stderr(output);
    assert_eq!(output.status.code(), Some(1), "stderr: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "stderr: {err}");
    assert!(!err.contains("panicked"), "stderr: {err}");
    for needle in needles {
        assert!(err.contains(needle), "stderr {err:?} lacks {needle:?}");
    }
}

#[test]
fn a_short_paper_run_prints_the_json_keys_and_writes_the_csv() {
    let dir = temp_dir("json");
    let csv = dir.join("steps.csv");
    let output = beenav(&[
        "navigate",
        "--iterations",
        "6",
        "--json",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "stderr: {}", stderr(&output));
    let json: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let error = json["final_error_m"].as_array().unwrap();
    assert_eq!(error.len(), 3);
    assert!(error.iter().all(|v| v.as_f64().unwrap().is_finite()));
    assert_eq!(json["status"], "completed");
    assert_eq!(json["iterations"], 6);
    assert!(json["n_failed_steps"].as_u64().is_some());
    // six steps from a (+56, −56, −140) m offset: the offset has shrunk
    let ez = error[2].as_f64().unwrap().abs();
    assert!(ez < 140.0, "z error {ez} m did not shrink");
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert!(lines.next().unwrap().starts_with("step,true_x_m"));
    assert_eq!(lines.count(), 6);
}

#[test]
fn the_real_preset_reports_unreliable_steps_and_the_filter_consistency() {
    let dir = temp_dir("real");
    let csv = dir.join("steps.csv");
    let output = beenav(&[
        "navigate",
        "--preset",
        "real",
        "--iterations",
        "5",
        "--json",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "stderr: {}", stderr(&output));
    let json: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert!(json["n_unreliable_steps"].as_u64().is_some());
    assert_eq!(json["measurement_noise"], "from_estimate");
    let consistency = &json["consistency"];
    assert_eq!(consistency["dof"], 3);
    assert_eq!(consistency["n_nees"], 5);
    assert!(
        consistency["mean_nees"]
            .as_f64()
            .is_some_and(f64::is_finite)
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(
        text.lines()
            .next()
            .unwrap()
            .ends_with(",status,reason,nees")
    );
    let paper = beenav(&["navigate", "--iterations", "3", "--json"]);
    let json: serde_json::Value = serde_json::from_slice(&paper.stdout).unwrap();
    assert_eq!(json["measurement_noise"], "fixed");
}

#[test]
fn the_same_seed_gives_the_same_numbers() {
    let a = beenav(&["navigate", "--iterations", "4", "--json", "--seed", "9"]);
    let b = beenav(&["navigate", "--iterations", "4", "--json", "--seed", "9"]);
    let strip = |o: &Output| {
        let mut v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        v.as_object_mut().unwrap().remove("seconds");
        v
    };
    assert_eq!(strip(&a), strip(&b));
}

#[test]
fn bad_presets_configs_and_maps_are_one_line_errors() {
    let dir = temp_dir("bad");
    assert_fails(
        &beenav(&["navigate", "--preset", "moon"]),
        &["--preset", "moon"],
    );

    let missing = dir.join("missing.toml");
    assert_fails(
        &beenav(&["navigate", "--config", missing.to_str().unwrap()]),
        &["missing.toml"],
    );

    let broken = dir.join("broken.toml");
    std::fs::write(&broken, "name = \"x\"\nseed = \"not a number\"\n").unwrap();
    assert_fails(
        &beenav(&["navigate", "--config", broken.to_str().unwrap()]),
        &["broken.toml", "line 2", "seed"],
    );

    let incomplete = dir.join("incomplete.toml");
    std::fs::write(&incomplete, "name = \"x\"\nseed = 3\n").unwrap();
    assert_fails(
        &beenav(&["navigate", "--config", incomplete.to_str().unwrap()]),
        &["incomplete.toml", "missing field"],
    );

    let no_map = dir.join("no-map.png");
    assert_fails(
        &beenav(&[
            "navigate",
            "--map",
            no_map.to_str().unwrap(),
            "--map-gsd",
            "1",
        ]),
        &["no-map.png"],
    );
    assert_fails(&beenav(&["navigate", "--map", "x.png"]), &["--map-gsd"]);
    assert_fails(
        &beenav(&["navigate", "--map", "x.png", "--map-gsd=-2"]),
        &["--map-gsd", "-2"],
    );
    assert_fails(
        &beenav(&["navigate", "--iterations", "0"]),
        &["--iterations"],
    );

    // a map too small for the camera's footprint is an error before the
    // first step (it used to end the run with `left_map`)
    let tiny = dir.join("tiny.png");
    image::GrayImage::from_fn(3, 3, |x, y| image::Luma([((x * 7 + y * 13) % 256) as u8]))
        .save(&tiny)
        .unwrap();
    assert_fails(
        &beenav(&[
            "navigate",
            "--map",
            tiny.to_str().unwrap(),
            "--map-gsd",
            "1",
            "--json",
        ]),
        &["too small", "planned_start", "map"],
    );
}

fn fixture(relative: &str) -> String {
    std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/landsat")
        .join(relative)
        .display()
        .to_string()
}

const L5_2000_B3: &str = "l5-2000-2010/LT05_L1TP_167055_20000309_20161214_01_T1_B3.TIF";
const L5_2010_B3: &str = "l5-2000-2010/LT51670552010352MLK00_B3.tif";

#[test]
fn geotiff_map_and_world_give_positions_in_the_map_crs() {
    let dir = temp_dir("geo");
    let csv = dir.join("steps.csv");
    let map = fixture(L5_2000_B3);
    let world = fixture(L5_2010_B3);
    let output = beenav(&[
        "navigate",
        "--preset",
        "tile",
        "--map",
        &map,
        "--world",
        &world,
        "--transform",
        "identity",
        "--iterations",
        "20",
        "--json",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(output.status.success(), "stderr: {}", stderr(&output));
    let json: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(json["status"], "completed");
    assert_eq!(json["map_crs"]["epsg"], 32637);
    // planned end: (1500, 1500) m + 20 × (4, 4) m = (1580, 1580) m from the
    // centre of pixel (0, 0), which is at (589 050, 756 150) in UTM 37N
    let planned = &json["final_planned"];
    assert_eq!(planned["x_m"], 1580.0);
    assert_eq!(planned["easting"], 589_050.0 + 1580.0);
    assert_eq!(planned["northing"], 756_150.0 - 1580.0);
    let truth = &json["final_truth"];
    let (e, n) = (
        truth["easting"].as_f64().unwrap(),
        truth["northing"].as_f64().unwrap(),
    );
    assert!((e - (589_050.0 + truth["x_m"].as_f64().unwrap())).abs() < 1e-6);
    assert!((n - (756_150.0 - truth["y_m"].as_f64().unwrap())).abs() < 1e-6);
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    assert!(
        header.ends_with(",true_easting,true_northing,planned_easting,planned_northing,epsg"),
        "{header}"
    );
    let first: Vec<&str> = lines.next().unwrap().rsplit(',').take(3).collect();
    assert_eq!(first, ["32637", "754650.000", "590550.000"]);
    assert_eq!(lines.count(), 19);

    // the paper camera is too big for the tile at its start: an early error
    assert_fails(
        &beenav(&["navigate", "--map", &map, "--start", "100,100,1860"]),
        &["too small", "start"],
    );
    // flags instead of the preset give the same flight
    let flags = beenav(&[
        "navigate",
        "--map",
        &map,
        "--world",
        &world,
        "--camera-size",
        "48",
        "--camera-gsd",
        "30",
        "--start",
        "1556,1444,1860",
        "--planned-start",
        "1500,1500,2000",
        "--transform",
        "identity",
        "--iterations",
        "20",
        "--json",
    ]);
    let flags: serde_json::Value = serde_json::from_slice(&flags.stdout).unwrap();
    assert_eq!(flags["final_truth"], json["final_truth"]);
}

#[test]
fn bad_geotiff_inputs_are_one_line_errors() {
    let dir = temp_dir("geo-bad");
    let map = fixture(L5_2000_B3);
    // a world in another CRS
    let mut other = geo_raster::read(&map, 1).unwrap();
    other.georef = Some(geo_raster::GeoReference {
        crs: Some(geo_raster::Crs::Projected(32636)),
        ..other.georef.unwrap()
    });
    let utm36 = dir.join("utm36.tif");
    geo_raster::write(&utm36, &other).unwrap();
    assert_fails(
        &beenav(&[
            "navigate",
            "--preset",
            "tile",
            "--map",
            &map,
            "--world",
            utm36.to_str().unwrap(),
        ]),
        &["EPSG:32637", "EPSG:32636"],
    );
    // a world elsewhere
    let mut far = geo_raster::read(&map, 1).unwrap();
    let g = far.georef.unwrap();
    far.georef = Some(geo_raster::GeoReference {
        transform: geo_raster::GeoTransform {
            origin_northing: g.transform.origin_northing + 1e5,
            ..g.transform
        },
        ..g
    });
    let far_path = dir.join("far.tif");
    geo_raster::write(&far_path, &far).unwrap();
    assert_fails(
        &beenav(&[
            "navigate",
            "--preset",
            "tile",
            "--map",
            &map,
            "--world",
            far_path.to_str().unwrap(),
        ]),
        &["do not overlap"],
    );
    // a band the file does not have, a plain TIFF without --map-gsd
    assert_fails(
        &beenav(&["navigate", "--preset", "tile", "--map", &map, "--band", "2"]),
        &["band 2", "1 band"],
    );
    let plain = dir.join("plain.tif");
    geo_raster::write(
        &plain,
        &geo_raster::GeoRaster {
            georef: None,
            ..geo_raster::read(&map, 1).unwrap()
        },
    )
    .unwrap();
    assert_fails(
        &beenav(&[
            "navigate",
            "--preset",
            "tile",
            "--map",
            plain.to_str().unwrap(),
        ]),
        &["no georeferencing", "--map-gsd"],
    );
    assert!(
        beenav(&[
            "navigate",
            "--preset",
            "tile",
            "--map",
            plain.to_str().unwrap(),
            "--map-gsd",
            "30",
            "--iterations",
            "2"
        ])
        .status
        .success()
    );
    // a bad tag
    let mut bytes = std::io::Cursor::new(Vec::new());
    {
        let mut encoder = tiff::encoder::TiffEncoder::new(&mut bytes).unwrap();
        let mut image = encoder
            .new_image::<tiff::encoder::colortype::Gray8>(2, 2)
            .unwrap();
        image
            .encoder()
            .write_tag(tiff::tags::Tag::ModelPixelScaleTag, &[0.0, 30.0, 0.0][..])
            .unwrap();
        image
            .encoder()
            .write_tag(tiff::tags::Tag::ModelTiepointTag, &[0.0; 6][..])
            .unwrap();
        image.write_data(&[1, 2, 3, 4]).unwrap();
    }
    let bad = dir.join("bad-scale.tif");
    std::fs::write(&bad, bytes.into_inner()).unwrap();
    assert_fails(
        &beenav(&["navigate", "--map", bad.to_str().unwrap()]),
        &["bad-scale.tif", "ModelPixelScaleTag"],
    );
    // flags that need others
    assert_fails(
        &beenav(&["navigate", "--world", &map]),
        &["--world needs --map"],
    );
    assert_fails(
        &beenav(&["navigate", "--band", "1"]),
        &["--band needs --map"],
    );
    assert_fails(
        &beenav(&["navigate", "--map", &map, "--world-band", "2"]),
        &["--world-band needs --world"],
    );
    assert_fails(
        &beenav(&["navigate", "--camera-gsd", "0"]),
        &["--camera-gsd"],
    );
}

#[test]
fn unknown_values_are_usage_errors() {
    let output = beenav(&["navigate", "--transform", "fourier"]);
    assert_eq!(output.status.code(), Some(2));
    assert!(!stderr(&output).contains("panicked"));
}
