//! Run the real `beenav flow` and `beenav align` on generated image pairs.

// A test crate: helpers may unwrap (clippy.toml allows it only inside #[test]).
#![allow(clippy::unwrap_used)]

mod common;
use common::{assert_clean_failure, beenav, files_in, s, temp_dir};

use std::path::{Path, PathBuf};

/// A smooth aperiodic texture in [0, 1] with detail at several scales and
/// regions of different contrast (so that the CEI has structure too).
fn texture(x: f64, y: f64) -> f64 {
    let envelope = 0.55 + 0.45 * (0.021 * x - 0.017 * y + 0.4).sin();
    let detail = 0.45 * (0.31 * x + 0.17 * y).sin()
        + 0.35 * (0.23 * y - 0.41 * x + 1.0).sin()
        + 0.2 * (0.53 * x + 0.37 * y + 2.0).sin()
        + 0.25 * (0.11 * x - 0.07 * y + 0.5).sin();
    (0.5 + 0.35 * envelope * detail / 1.25).clamp(0.0, 1.0)
}

/// The texture as seen by a live camera whose image is the reference zoomed
/// by `scale` about the centre and shifted by `(dx, dy)`: the reference
/// feature at centred `c` appears at `scale·c + (dx, dy)` in the live image.
/// Each pixel averages 4×4 sub-samples (as a camera would).
fn write_pair(dir: &Path, size: u32, scale: f64, dx: f64, dy: f64) -> (PathBuf, PathBuf) {
    let centre = (f64::from(size) - 1.0) / 2.0;
    let render = |s: f64, tx: f64, ty: f64| {
        image::GrayImage::from_fn(size, size, |x, y| {
            let mut sum = 0.0;
            for i in 0..4 {
                for j in 0..4 {
                    let px = f64::from(x) + (f64::from(i) + 0.5) / 4.0 - 0.5;
                    let py = f64::from(y) + (f64::from(j) + 0.5) / 4.0 - 0.5;
                    let u = (px - centre - tx) / s + centre;
                    let v = (py - centre - ty) / s + centre;
                    sum += texture(u, v);
                }
            }
            image::Luma([(sum / 16.0 * 255.0).round() as u8])
        })
    };
    let (reference, live) = (dir.join("ref.png"), dir.join("live.png"));
    render(1.0, 0.0, 0.0).save(&reference).unwrap();
    render(scale, dx, dy).save(&live).unwrap();
    (reference, live)
}

fn align_json(args: &[&str]) -> serde_json::Value {
    let output = beenav(args);
    assert!(output.status.success(), "{args:?}: {output:?}");
    let stdout = String::from_utf8(output.stdout).unwrap();
    assert_eq!(stdout.trim_end().lines().count(), 1, "{stdout}");
    assert!(
        !stdout.contains("NaN") && !stdout.replace("\"reason\":null", "").contains("null"),
        "{stdout}"
    );
    let json: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(json["status"], "ok", "{json}");
    assert!(json["reason"].is_null(), "{json}");
    json
}

fn number(json: &serde_json::Value, key: &str) -> f64 {
    json[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} in {json}"))
}

fn numbers(json: &serde_json::Value, key: &str) -> Vec<f64> {
    json[key]
        .as_array()
        .unwrap_or_else(|| panic!("{key} in {json}"))
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect()
}

#[test]
fn align_recovers_a_known_shift_and_zoom() {
    let dir = temp_dir("align");
    let (scale, dx, dy) = (1.04, 6.3, -4.7);
    let (reference, live) = write_pair(&dir, 128, scale, dx, dy);
    let (r, l) = (s(&reference), s(&live));
    // truth: a1 = a5 = s − 1, a3 = dx, a6 = dy
    // (measured when written: identity/direct 0.002 px, 1e-5 in scale;
    // cei/direct 0.02 px, 5e-4; iei/direct 0.05 px, 6e-4; identity/flow-fit
    // 4e-4 px, 7e-5)
    let cases: [(&[&str], f64, f64); 8] = [
        // the default: gradient plane, global stage, ECC affine (nearest similarity)
        (&[], 0.08, 0.002),
        (&["--global", "never"], 0.08, 0.002),
        (
            &["--transform", "identity", "--estimator", "direct"],
            0.02,
            5e-4,
        ),
        (
            &["--transform", "cei", "--estimator", "direct"],
            0.08,
            0.002,
        ),
        (
            &["--transform", "iei", "--estimator", "direct"],
            0.15,
            0.002,
        ),
        (
            &["--transform", "cei", "--estimator", "flow-fit"],
            0.1,
            0.002,
        ),
        (
            &["--transform", "identity", "--estimator", "flow-fit"],
            0.05,
            0.001,
        ),
        (
            &[
                "--transform",
                "identity",
                "--estimator",
                "flow-fit",
                "--motion-model",
                "similarity",
            ],
            0.05,
            0.001,
        ),
    ];
    for (extra, translation_tol, scale_tol) in cases {
        let mut args = vec!["align", r, l, "--json", "--threads", "1"];
        args.extend_from_slice(extra);
        let json = align_json(&args);
        let a = numbers(&json, "a");
        assert_eq!(a.len(), 6);
        let t = numbers(&json, "translation_px");
        assert_eq!(t, [a[2], a[5]]);
        let error = (t[0] - dx).hypot(t[1] - dy);
        assert!(
            error < translation_tol,
            "{extra:?}: translation error {error}: {json}"
        );
        let found = number(&json, "scale");
        assert!(
            (found - scale).abs() < scale_tol,
            "{extra:?}: scale {found}: {json}"
        );
        assert!(
            (a[0] - (scale - 1.0)).abs() < 2.0 * scale_tol,
            "{extra:?}: {json}"
        );
        assert!(
            (a[4] - (scale - 1.0)).abs() < 2.0 * scale_tol,
            "{extra:?}: {json}"
        );
        assert!(
            a[1].abs() < 2.0 * scale_tol && a[3].abs() < 2.0 * scale_tol,
            "{json}"
        );
        assert!(number(&json, "rotation_deg").abs() < 0.2, "{json}");
        let (n, m) = (number(&json, "n_points"), number(&json, "n_inliers"));
        assert!(m >= 6.0 && m <= n, "{json}");
        assert!(number(&json, "rms") >= 0.0, "{json}");
        // pose: z_live = 2000 / s, ΔXY = −gsd(z_live)·t with 2.8 m/px at 2000 m
        let pose = &json["pose"];
        let z_live = number(pose, "z_live_m");
        assert!((z_live - 2000.0 / found).abs() < 1e-6 * z_live, "{json}");
        let gsd = 2.8 * z_live / 2000.0;
        // (up to the tiny fitted yaw, which turns t by well under a milliradian)
        assert!((number(pose, "dx_m") + gsd * t[0]).abs() < 0.01, "{json}");
        assert!((number(pose, "dy_m") + gsd * t[1]).abs() < 0.01, "{json}");
        assert!(number(pose, "yaw_deg").abs() < 0.2, "{json}");
    }
    // the text output names the affine and the pose
    let output = beenav(&[
        "align",
        r,
        l,
        "--transform",
        "identity",
        "--ref-altitude",
        "1900",
    ]);
    assert!(output.status.success(), "{output:?}");
    let text = String::from_utf8(output.stdout).unwrap();
    for needle in [
        "u = ",
        "v = ",
        "scale",
        "translation",
        "inliers",
        "pose offset",
        "1900 m",
    ] {
        assert!(text.contains(needle), "{needle} missing:\n{text}");
    }
    assert!(!text.contains("NaN"), "{text}");
    assert_eq!(files_in(&dir), ["live.png", "ref.png"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn retransform_and_thread_counts_agree_with_direct() {
    let dir = temp_dir("retransform");
    let (reference, live) = write_pair(&dir, 96, 0.97, -3.2, 2.5);
    let (r, l) = (s(&reference), s(&live));
    let base = ["align", r, l, "--json", "--transform", "cei"];
    let one = align_json(&[&base[..], &["--threads", "1"]].concat());
    let two = align_json(&[&base[..], &["--threads", "2"]].concat());
    assert_eq!(one, two, "thread count changed the result");
    let retransform = align_json(&[&base[..], &["--estimator", "retransform"]].concat());
    assert_eq!(retransform["estimator"], "retransform");
    let t = numbers(&retransform, "translation_px");
    assert!((t[0] + 3.2).hypot(t[1] - 2.5) < 0.3, "{retransform}");
    assert!(
        (number(&retransform, "scale") - 0.97).abs() < 0.006,
        "{retransform}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn flow_csv_has_the_header_and_plausible_rows() {
    let dir = temp_dir("csv");
    let (dx, dy) = (2.4, -1.3);
    let (reference, live) = write_pair(&dir, 96, 1.0, dx, dy);
    let out = dir.join("flow.csv");
    let output = beenav(&[
        "flow",
        s(&reference),
        s(&live),
        "-o",
        s(&out),
        "--transform",
        "identity",
        "--grid-spacing",
        "10",
    ]);
    assert!(output.status.success(), "{output:?}");
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("x,y,u,v,valid,reason"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert!(rows.len() >= 64, "{} rows", rows.len());
    let mut errors = Vec::new();
    for row in &rows {
        assert_eq!(row.len(), 6, "{row:?}");
        let v: Vec<f64> = row[..4].iter().map(|c| c.parse().unwrap()).collect();
        assert!(v.iter().all(|x| x.is_finite()), "{row:?}");
        assert!(
            (0.0..96.0).contains(&v[0]) && (0.0..96.0).contains(&v[1]),
            "{row:?}"
        );
        match row[4] {
            "1" => {
                assert_eq!(row[5], "");
                errors.push((v[2] - dx).hypot(v[3] - dy));
            }
            "0" => {
                assert!(!row[5].is_empty(), "{row:?}");
                assert_eq!((v[2], v[3]), (0.0, 0.0), "{row:?}");
            }
            other => panic!("valid = {other}"),
        }
    }
    assert!(
        errors.len() * 10 >= rows.len() * 8,
        "{} valid of {}",
        errors.len(),
        rows.len()
    );
    errors.sort_by(f64::total_cmp);
    let median = errors[errors.len() / 2];
    assert!(median < 0.1, "median flow error {median}");
    // nonzero points on the CEI: rows for every grid point, CEI zeros flagged
    let out_cei = dir.join("cei.csv");
    let output = beenav(&[
        "flow",
        s(&reference),
        s(&live),
        "-o",
        s(&out_cei),
        "--points",
        "nonzero",
        "--threads",
        "2",
    ]);
    assert!(output.status.success(), "{output:?}");
    let text = std::fs::read_to_string(&out_cei).unwrap();
    assert!(text.starts_with("x,y,u,v,valid,reason\n"));
    assert!(
        text.lines().skip(1).any(|l| l.ends_with(",1,")),
        "no valid CEI point"
    );
    assert_eq!(
        files_in(&dir),
        ["cei.csv", "flow.csv", "live.png", "ref.png"]
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn flow_png_decodes_with_the_image_size_and_arrows() {
    let dir = temp_dir("png");
    let (reference, live) = write_pair(&dir, 80, 1.02, 3.0, 1.0);
    let out = dir.join("flow.png");
    let output = beenav(&["flow", s(&reference), s(&live), "-o", s(&out), "--paper-lk"]);
    assert!(output.status.success(), "{output:?}");
    let picture = image::open(&out).unwrap().to_rgb8();
    assert_eq!(picture.dimensions(), (80, 80));
    // arrows are yellow; the dimmed reference is grey at most 128
    let yellow = picture.pixels().filter(|p| p.0 == [255, 220, 0]).count();
    assert!(yellow > 50, "{yellow} arrow pixels");
    assert!(picture.pixels().all(|p| p.0[0] == p.0[1] && p.0[0] <= 128
        || p.0 == [255, 220, 0]
        || p.0 == [230, 40, 40]));
    let stdout = String::from_utf8(output.stdout).unwrap();
    assert!(
        stdout.contains("valid") && stdout.contains("arrows"),
        "{stdout}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_inputs_fail_cleanly_and_leave_no_output() {
    let dir = temp_dir("bad");
    let (reference, live) = write_pair(&dir, 64, 1.0, 1.0, 0.5);
    let small = dir.join("small.png");
    image::GrayImage::from_fn(48, 64, |x, y| {
        *image::open(&live).unwrap().to_luma8().get_pixel(x, y)
    })
    .save(&small)
    .unwrap();
    let flat = dir.join("flat.png");
    image::GrayImage::from_pixel(64, 64, image::Luma([128]))
        .save(&flat)
        .unwrap();
    let missing = dir.join("missing.png");
    let (r, l) = (s(&reference), s(&live));
    let (csv, txt) = (dir.join("out.csv"), dir.join("out.txt"));
    let (csv, txt) = (s(&csv), s(&txt));

    let cases: Vec<(Vec<&str>, Vec<&str>)> = vec![
        (
            vec!["align", r, s(&small)],
            vec!["differ in size", "ref.png", "64x64", "small.png", "48x64"],
        ),
        (
            vec!["flow", r, s(&small), "-o", csv],
            vec!["differ in size", "small.png", "48x64"],
        ),
        (
            vec!["align", s(&missing), l],
            vec!["cannot open", "missing.png"],
        ),
        (
            vec!["flow", r, s(&missing), "-o", csv],
            vec!["cannot open", "missing.png"],
        ),
        (vec!["align", r, s(&flat)], vec!["constant", "flat.png"]),
        (
            vec!["align", s(&flat), l, "--estimator", "flow-fit"],
            vec!["constant", "flat.png"],
        ),
        (
            vec!["flow", s(&flat), l, "-o", csv],
            vec!["constant", "flat.png"],
        ),
        (
            vec!["flow", r, l, "-o", txt],
            vec!["unsupported output format", "out.txt", ".csv"],
        ),
        (
            vec!["flow", r, l, "-o", csv, "--window-radius", "0"],
            vec!["--window-radius", "1..=64"],
        ),
        (
            vec!["align", r, l, "--estimator", "flow-fit", "--lk-levels", "9"],
            vec!["pyramid levels", "ref.png", "live.png"],
        ),
        (
            vec![
                "align",
                r,
                l,
                "--fit-k=-1",
                "--estimator",
                "flow-fit",
                "--lk-levels",
                "3",
            ],
            vec!["--fit-k", "-1"],
        ),
        (
            vec!["align", r, l, "--block", "99", "--transform", "cei"],
            vec!["ref.png", "does not fit"],
        ),
        (
            vec![
                "align",
                r,
                l,
                "--model",
                "similarity",
                "--estimator",
                "direct",
            ],
            vec!["--estimator flow-fit"],
        ),
        (
            vec!["align", r, l, "--ref-altitude=-5"],
            vec!["--ref-altitude", "-5"],
        ),
    ];
    for (args, needles) in cases {
        let output = beenav(&args);
        let stderr = assert_clean_failure(&output);
        for needle in needles {
            assert!(
                stderr.contains(needle),
                "{args:?}: {needle} not in {stderr}"
            );
        }
        assert!(
            output.stdout.is_empty(),
            "{args:?}: printed {:?}",
            output.stdout
        );
    }
    assert_eq!(
        files_in(&dir),
        ["flat.png", "live.png", "ref.png", "small.png"]
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn usage_errors_exit_with_two_and_help_lists_every_flag() {
    for args in [
        &["align", "a.png", "b.png", "--estimator", "ransac"][..],
        &["align", "a.png", "b.png", "--model", "homography"],
        &["align", "a.png", "b.png", "--threads", "0"],
        &[
            "flow",
            "a.png",
            "b.png",
            "-o",
            "f.csv",
            "--transform",
            "sobel",
        ],
        &[
            "flow",
            "a.png",
            "b.png",
            "-o",
            "f.csv",
            "--paper-lk",
            "--lk-levels",
            "3",
        ],
        &["flow", "a.png", "b.png"],
    ] {
        let output = beenav(args);
        assert_eq!(output.status.code(), Some(2), "{args:?}");
        assert!(!String::from_utf8_lossy(&output.stderr).contains("panicked"));
    }
    let shared = [
        "--transform",
        "--block",
        "--stride",
        "--contrast-block",
        "--contrast-stride",
        "--threshold",
        "--entropy-model",
        "--bins",
        "--window-radius",
        "--window-sigma",
        "--grid-spacing",
        "--points",
        "--gradient",
        "--lk-levels",
        "--lk-iterations",
        "--lk-epsilon",
        "--min-eigenvalue",
        "--paper-lk",
        "--threads",
    ];
    let align_only = [
        "--estimator",
        "--motion-model",
        "--json",
        "--ref-altitude",
        "--gsd-at-ref",
        "--fit-k",
        "--fit-rounds",
        "--fit-min-threshold",
        "--direct-levels",
        "--direct-iterations",
        "--direct-tolerance",
        "--direct-min-level-size",
        "--direct-min-gradient-energy",
        "--direct-robust-k",
        "--direct-robust-rounds",
        "--retransform-rounds",
        "--retransform-tolerance",
        "--retransform-margin",
        "[default: ecc]",
        "[default: gradient]",
        "--global",
        "--ecc-levels",
        "--ecc-iterations",
        "--gradient-radius",
        "exit code is 3",
        "[default: 2000]",
        "[default: 2.8]",
    ];
    let flow = String::from_utf8(beenav(&["flow", "--help"]).stdout).unwrap();
    let align = String::from_utf8(beenav(&["align", "--help"]).stdout).unwrap();
    for flag in shared {
        assert!(
            flow.contains(flag),
            "{flag} missing from flow --help:\n{flow}"
        );
        assert!(
            align.contains(flag),
            "{flag} missing from align --help:\n{align}"
        );
    }
    for flag in align_only {
        assert!(
            align.contains(flag),
            "{flag} missing from align --help:\n{align}"
        );
    }
    for text in [&flow, &align] {
        for default in [
            "[default: 4]",
            "[default: 8]",
            "[default: 10]",
            "[default: 0.01]",
        ] {
            assert!(text.contains(default), "{default} missing:\n{text}");
        }
    }
}

/// `--model` was the entropy model in `entropy` and the motion model in
/// `align`; both old spellings still work (hidden), exactly as the new ones.
#[test]
fn the_old_model_flags_are_hidden_aliases() {
    let dir = temp_dir("aliases");
    let (reference, live) = write_pair(&dir, 96, 1.0, 2.5, -1.5);
    let (r, l) = (s(&reference), s(&live));
    let similarity = |flag: &str| {
        align_json(&[
            "align",
            r,
            l,
            "--json",
            "--threads",
            "1",
            "--estimator",
            "flow-fit",
            flag,
            "similarity",
        ])
    };
    let new = similarity("--motion-model");
    assert_eq!(new["model"], "similarity");
    assert_eq!(similarity("--model"), new);
    let entropy = |flag: &str, out: &str| {
        let path = dir.join(out);
        let output = beenav(&[
            "entropy",
            r,
            "-o",
            s(&path),
            "--kind",
            "cei",
            flag,
            "histogram",
        ]);
        assert!(output.status.success(), "{flag}: {output:?}");
        std::fs::read(&path).unwrap()
    };
    assert_eq!(
        entropy("--model", "old.npy"),
        entropy("--entropy-model", "new.npy")
    );
    let proportional = dir.join("p.npy");
    assert!(
        beenav(&["entropy", r, "-o", s(&proportional), "--kind", "cei"])
            .status
            .success()
    );
    assert_ne!(
        std::fs::read(&proportional).unwrap(),
        entropy("--model", "old2.npy")
    );
    for command in ["entropy", "align"] {
        let help = String::from_utf8(beenav(&[command, "--help"]).stdout).unwrap();
        assert!(
            !help.contains("--model "),
            "{command} --help shows --model:\n{help}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Broadband value noise of `seed` (a hashed lattice every 5 px, bilinear).
fn noise_png(path: &Path, size: u32, seed: i64) {
    let hash = |i: i64, j: i64| {
        let z = (i.wrapping_mul(0x9E37_79B9) ^ j.wrapping_mul(0x85EB_CA6B) ^ seed)
            .wrapping_mul(0x2C1B_3C6D);
        ((z >> 16) & 0xFFFF) as f64 / 65535.0
    };
    image::GrayImage::from_fn(size, size, |x, y| {
        let (fx, fy) = (f64::from(x) / 5.0, f64::from(y) / 5.0);
        let (i, j) = (fx.floor(), fy.floor());
        let (u, v) = (fx - i, fy - j);
        let (i, j) = (i as i64, j as i64);
        let value = (hash(i, j) * (1.0 - u) + hash(i + 1, j) * u) * (1.0 - v)
            + (hash(i, j + 1) * (1.0 - u) + hash(i + 1, j + 1) * u) * v;
        image::Luma([(value * 255.0).round() as u8])
    })
    .save(path)
    .unwrap();
}

#[test]
fn an_unrelated_pair_is_unreliable_with_exit_three_and_json_on_stdout() {
    let dir = temp_dir("unreliable");
    let (reference, live) = (dir.join("a.png"), dir.join("b.png"));
    noise_png(&reference, 128, 1);
    noise_png(&live, 128, 2);
    let output = beenav(&["align", s(&reference), s(&live), "--json", "--threads", "1"]);
    assert_eq!(output.status.code(), Some(3), "{output:?}");
    let stderr = String::from_utf8(output.stderr).unwrap();
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.starts_with("beenav: unreliable estimate: "),
        "{stderr}"
    );
    let json: serde_json::Value =
        serde_json::from_str(String::from_utf8(output.stdout).unwrap().trim()).unwrap();
    assert_eq!(json["status"], "unreliable", "{json}");
    assert!(
        json["reason"].as_str().is_some_and(|r| !r.is_empty()),
        "{json}"
    );
    assert!(json["confidence"].as_f64().is_some(), "{json}");
    assert_eq!(
        json["covariance"].as_array().map(Vec::len),
        Some(6),
        "{json}"
    );
    assert!(json["a"].as_array().is_some(), "{json}");
    // the same image against itself shifted: ok, exit 0, covariances out
    let output = beenav(&["align", s(&reference), s(&reference), "--json"]);
    assert!(output.status.success(), "{output:?}");
    let json: serde_json::Value =
        serde_json::from_str(String::from_utf8(output.stdout).unwrap().trim()).unwrap();
    assert_eq!(json["status"], "ok", "{json}");
    assert_eq!(
        json["pose_covariance"].as_array().map(Vec::len),
        Some(4),
        "{json}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
