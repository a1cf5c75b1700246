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

    // a map too small for the camera's footprint ends the run with a status
    let tiny = dir.join("tiny.png");
    image::GrayImage::from_fn(64, 64, |x, y| image::Luma([((x * 7 + y * 13) % 256) as u8]))
        .save(&tiny)
        .unwrap();
    let output = beenav(&[
        "navigate",
        "--map",
        tiny.to_str().unwrap(),
        "--map-gsd",
        "1",
        "--json",
    ]);
    assert!(output.status.success(), "stderr: {}", stderr(&output));
    let json: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(json["status"], "left_map");
}

#[test]
fn unknown_values_are_usage_errors() {
    let output = beenav(&["navigate", "--transform", "fourier"]);
    assert_eq!(output.status.code(), Some(2));
    assert!(!stderr(&output).contains("panicked"));
}
