//! Every class of bad input to the real `beenav` binary: a non-zero exit,
//! one line on stderr naming the problem and the file or flag, no panic, no
//! output file left behind. (Cases already in `entropy_cli.rs`,
//! `flow_align_cli.rs` and `navigate_cli.rs` are not repeated.)

// A test crate: helpers may unwrap (clippy.toml allows it only inside #[test]).
#![allow(clippy::unwrap_used)]

mod common;
use common::{beenav, files_in, s, temp_dir};

use std::io::Cursor;
use std::path::Path;
use std::process::Output;

/// A smooth texture the aligners lock onto.
fn texture(x: f64, y: f64) -> f64 {
    0.5 + 0.2 * (0.31 * x + 0.17 * y).sin()
        + 0.15 * (0.23 * y - 0.41 * x + 1.0).sin()
        + 0.1 * (0.53 * x + 0.37 * y + 2.0).sin()
}

fn textured(size: u32, dx: f64) -> image::GrayImage {
    image::GrayImage::from_fn(size, size, |x, y| {
        let v = texture(f64::from(x) - dx, f64::from(y));
        image::Luma([(v.clamp(0.0, 1.0) * 255.0).round() as u8])
    })
}

fn encoded(image: &image::GrayImage, format: image::ImageFormat) -> Vec<u8> {
    let mut bytes = Vec::new();
    image
        .write_to(&mut Cursor::new(&mut bytes), format)
        .unwrap();
    bytes
}

/// A 2-D `.npy` of f32 or f64 values.
fn npy_bytes<T: npyz::Serialize + npyz::AutoSerialize + Copy>(
    rows: u64,
    columns: u64,
    values: &[T],
) -> Vec<u8> {
    use npyz::WriterBuilder;
    let mut bytes = Vec::new();
    let mut writer = npyz::WriteOptions::new()
        .default_dtype()
        .shape(&[rows, columns])
        .writer(&mut bytes)
        .begin_nd()
        .unwrap();
    writer.extend(values.iter().copied()).unwrap();
    writer.finish().unwrap();
    bytes
}

fn textured_values(size: u32) -> Vec<f32> {
    (0..size * size)
        .map(|k| texture(f64::from(k % size), f64::from(k / size)) as f32)
        .collect()
}

/// Exit `code`, exactly one stderr line starting `beenav: ` that contains
/// every needle, no panic, nothing on stdout.
fn assert_one_line_failure(args: &[&str], output: &Output, code: i32, needles: &[&str]) {
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert_eq!(output.status.code(), Some(code), "{args:?}: {stderr}");
    assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    assert!(!stderr.contains("internal error"), "{args:?}: {stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "{args:?}: {stderr}");
    assert!(stderr.starts_with("beenav: "), "{args:?}: {stderr}");
    for needle in needles {
        assert!(
            stderr.contains(needle),
            "{args:?}: {needle:?} not in {stderr}"
        );
    }
    assert!(
        output.stdout.is_empty(),
        "{args:?}: printed {:?}",
        output.stdout
    );
}

#[test]
fn unreadable_inputs_name_the_file_and_the_problem() {
    let dir = temp_dir("inputs");
    let good = textured(48, 0.0);
    let good_path = dir.join("good.png");
    good.save(&good_path).unwrap();
    let mut inputs: Vec<(String, Vec<u8>, Vec<&str>)> = Vec::new();
    for (format, extension) in [
        (image::ImageFormat::Png, "png"),
        (image::ImageFormat::Jpeg, "jpg"),
        (image::ImageFormat::Tiff, "tif"),
    ] {
        let bytes = encoded(&good, format);
        // cut in the middle of the pixel data
        inputs.push((
            format!("truncated.{extension}"),
            bytes[..bytes.len() / 2].to_vec(),
            vec!["cannot read image"],
        ));
        // a valid signature followed by garbage
        let mut corrupt = bytes[..16.min(bytes.len())].to_vec();
        corrupt.extend((0..400u32).map(|k| (k.wrapping_mul(2_654_435_761) >> 13) as u8));
        inputs.push((
            format!("corrupt.{extension}"),
            corrupt,
            vec!["cannot read image"],
        ));
    }
    inputs.push(("empty.png".into(), Vec::new(), vec!["is empty"]));
    let mut nan = textured_values(48);
    nan[5 * 48 + 7] = f32::NAN;
    inputs.push((
        "nan.npy".into(),
        npy_bytes(48, 48, &nan),
        vec!["pixel (7, 5)", "NaN", "not a finite"],
    ));
    let mut inf: Vec<f64> = textured_values(48).iter().map(|&v| f64::from(v)).collect();
    inf[47] = f64::NEG_INFINITY;
    inputs.push((
        "inf.npy".into(),
        npy_bytes(48, 48, &inf),
        vec!["pixel (47, 0)", "-inf"],
    ));
    let mut huge: Vec<f64> = textured_values(48).iter().map(|&v| f64::from(v)).collect();
    huge[48] = 1e300;
    inputs.push((
        "huge.npy".into(),
        npy_bytes(48, 48, &huge),
        vec!["pixel (0, 1)", "not a finite float32"],
    ));
    inputs.push((
        "ints.npy".into(),
        npy_bytes(4, 4, &[3_i32; 16]),
        vec!["cannot read array", "float32 or float64"],
    ));
    {
        use npyz::WriterBuilder;
        let mut bytes = Vec::new();
        let mut writer = npyz::WriteOptions::new()
            .default_dtype()
            .shape(&[2, 4, 4])
            .writer(&mut bytes)
            .begin_nd()
            .unwrap();
        writer.extend([0.5_f32; 32]).unwrap();
        writer.finish().unwrap();
        inputs.push(("cube.npy".into(), bytes, vec!["not 2-D"]));
    }
    let whole = npy_bytes(48, 48, &textured_values(48));
    inputs.push((
        "short.npy".into(),
        whole[..whole.len() - 100].to_vec(),
        vec!["cannot read array"],
    ));
    for (name, bytes, _) in &inputs {
        std::fs::write(dir.join(name), bytes).unwrap();
    }
    let folder = dir.join("folder.png");
    std::fs::create_dir(&folder).unwrap();
    inputs.push(("folder.png".into(), Vec::new(), vec!["is a directory"]));
    inputs.push(("missing.png".into(), Vec::new(), vec!["cannot open"]));

    let out_png = dir.join("out.png");
    let out_csv = dir.join("out.csv");
    let g = s(&good_path);
    for (name, _, needles) in &inputs {
        let bad = dir.join(name);
        let b = s(&bad);
        let mut needles = needles.clone();
        needles.push(name.as_str());
        for args in [
            vec!["entropy", b, "-o", s(&out_png), "--kind", "cei"],
            vec!["flow", g, b, "-o", s(&out_csv)],
            vec!["flow", b, g, "-o", s(&out_png)],
            vec!["align", b, g],
            vec!["align", g, b, "--estimator", "flow-fit", "--json"],
            vec!["navigate", "--map", b, "--map-gsd", "1"],
        ] {
            let output = beenav(&args);
            assert_one_line_failure(&args, &output, 1, &needles);
        }
    }
    let mut expected: Vec<String> = inputs
        .iter()
        .map(|(n, _, _)| n.clone())
        .filter(|n| n != "missing.png")
        .chain(["good.png".to_string()])
        .collect();
    expected.sort();
    assert_eq!(
        files_in(&dir),
        expected,
        "an output or temporary file was left"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn npy_input_is_read_exactly_by_entropy_and_align() {
    let dir = temp_dir("npy");
    let size = 64;
    let values = textured_values(size);
    let reference = dir.join("ref.npy");
    std::fs::write(&reference, npy_bytes(64, 64, &values)).unwrap();
    // the live image 1.5 px to the right, as float64
    let live_values: Vec<f64> = (0..size * size)
        .map(|k| texture(f64::from(k % size) - 1.5, f64::from(k / size)))
        .collect();
    let live = dir.join("live.npy");
    std::fs::write(&live, npy_bytes(64, 64, &live_values)).unwrap();

    let out = dir.join("identity.npy");
    let output = beenav(&[
        "entropy",
        s(&reference),
        "-o",
        s(&out),
        "--kind",
        "identity",
    ]);
    assert!(output.status.success(), "{output:?}");
    let bytes = std::fs::read(&out).unwrap();
    let read: Vec<f32> = npyz::NpyFile::new(&bytes[..]).unwrap().into_vec().unwrap();
    assert_eq!(read, values, "identity of an f32 .npy must be bit-exact");

    let output = beenav(&[
        "align",
        s(&reference),
        s(&live),
        "--transform",
        "identity",
        "--json",
    ]);
    assert!(output.status.success(), "{output:?}");
    let json: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let tx = json["translation_px"][0].as_f64().unwrap();
    let ty = json["translation_px"][1].as_f64().unwrap();
    assert!((tx - 1.5).abs() < 0.05 && ty.abs() < 0.05, "({tx}, {ty})");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn degenerate_images_fail_or_succeed_as_documented() {
    let dir = temp_dir("degenerate");
    let reference = dir.join("ref.png");
    textured(64, 0.0).save(&reference).unwrap();
    let tiny = dir.join("tiny.png");
    textured(6, 0.0).save(&tiny).unwrap();
    let tiny_too = dir.join("tiny2.png");
    textured(6, 1.0).save(&tiny_too).unwrap();
    let line = dir.join("line.png");
    image::GrayImage::from_fn(64, 1, |x, _| image::Luma([(x * 4) as u8]))
        .save(&line)
        .unwrap();
    let flat = dir.join("flat.png");
    image::GrayImage::from_pixel(64, 64, image::Luma([200]))
        .save(&flat)
        .unwrap();
    let out = dir.join("out.png");
    let (t, t2) = (s(&tiny), s(&tiny_too));
    let cases: Vec<(Vec<&str>, Vec<&str>)> = vec![
        (
            vec!["entropy", s(&line), "-o", s(&out), "--kind", "iei"],
            vec!["line.png", "does not fit", "64x1"],
        ),
        (
            vec!["flow", t, t2, "-o", s(&out), "--transform", "cei"],
            vec!["tiny.png", "does not fit"],
        ),
        (
            vec!["flow", t, t2, "-o", s(&out), "--transform", "identity"],
            vec!["tiny.png", "tiny2.png", "smaller than the 9x9 window"],
        ),
        (
            vec!["align", t, t2, "--transform", "iei"],
            vec!["tiny.png", "does not fit"],
        ),
        (
            vec![
                "align",
                t,
                t2,
                "--transform",
                "identity",
                "--estimator",
                "flow-fit",
            ],
            vec!["tiny.png", "tiny2.png", "smaller than the 9x9 window"],
        ),
        (
            vec![
                "align",
                s(&reference),
                s(&flat),
                "--estimator",
                "retransform",
            ],
            vec!["flat.png", "constant"],
        ),
    ];
    for (args, needles) in cases {
        let output = beenav(&args);
        assert_one_line_failure(&args, &output, 1, &needles);
    }
    // A constant image has a well-defined entropy image: all zeros.
    let zeros = dir.join("zeros.npy");
    let output = beenav(&["entropy", s(&flat), "-o", s(&zeros), "--kind", "cei"]);
    assert!(output.status.success(), "{output:?}");
    let bytes = std::fs::read(&zeros).unwrap();
    let values: Vec<f32> = npyz::NpyFile::new(&bytes[..]).unwrap().into_vec().unwrap();
    assert!(!values.is_empty() && values.iter().all(|&v| v == 0.0));
    std::fs::remove_file(&zeros).unwrap();
    assert_eq!(
        files_in(&dir),
        ["flat.png", "line.png", "ref.png", "tiny.png", "tiny2.png"]
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Every numeric flag: zero, negative, out of range, not a number, not
/// parsable. Domain errors exit 1 naming the flag and the value; values clap
/// cannot parse exit 2, also on one line naming the flag.
#[test]
fn every_invalid_parameter_is_named() {
    let dir = temp_dir("params");
    let reference = dir.join("ref.png");
    textured(64, 0.0).save(&reference).unwrap();
    let live = dir.join("live.png");
    textured(64, 1.0).save(&live).unwrap();
    let (r, l) = (s(&reference), s(&live));
    let out = dir.join("out.png");
    let csv = dir.join("out.csv");
    let o = s(&out);
    let c = s(&csv);
    let entropy = |flag: &'static str, value: &'static str| -> Vec<String> {
        ["entropy", r, "-o", o, "--kind", "cei", "--entropy-model"]
            .iter()
            .map(|a| (*a).to_string())
            .chain(["histogram".into(), format!("{flag}={value}")])
            .collect()
    };
    let flow = |flag: &'static str, value: &'static str| -> Vec<String> {
        ["flow", r, l, "-o", c]
            .iter()
            .map(|a| (*a).to_string())
            .chain([format!("{flag}={value}")])
            .collect()
    };
    let align = |estimator: &'static str, flag: &'static str, value: &'static str| -> Vec<String> {
        ["align", r, l, "--estimator", estimator]
            .iter()
            .map(|a| (*a).to_string())
            .chain([format!("{flag}={value}")])
            .collect()
    };
    let navigate = |flag: &'static str, value: &'static str| -> Vec<String> {
        vec!["navigate".into(), format!("{flag}={value}")]
    };
    // (arguments, exit code, needles besides the flag)
    let mut cases: Vec<(Vec<String>, i32, &str)> = Vec::new();
    for (flag, value, code) in [
        ("--block", "0", 1),
        ("--block", "1", 1),
        ("--block", "-3", 2),
        ("--block", "nine", 2),
        ("--stride", "0", 1),
        ("--stride", "10", 1),
        ("--contrast-block", "0", 1),
        ("--contrast-stride", "0", 1),
        ("--contrast-stride", "6", 1),
        ("--threshold", "-0.1", 1),
        ("--threshold", "1.5", 1),
        ("--threshold", "NaN", 1),
        ("--threshold", "inf", 1),
        ("--threshold", "x", 2),
        ("--bins", "1", 1),
        ("--bins", "5000", 1),
        ("--threads", "0", 2),
        ("--threads", "-2", 2),
    ] {
        cases.push((entropy(flag, value), code, flag));
    }
    for (flag, value, code) in [
        ("--window-radius", "0", 1),
        ("--window-radius", "65", 1),
        ("--window-sigma", "0", 1),
        ("--window-sigma", "-1", 1),
        ("--window-sigma", "NaN", 1),
        ("--grid-spacing", "0", 1),
        ("--lk-levels", "0", 1),
        ("--lk-levels", "17", 1),
        ("--lk-iterations", "0", 1),
        ("--lk-epsilon", "-1", 1),
        ("--lk-epsilon", "inf", 1),
        ("--min-eigenvalue", "-0.001", 1),
        ("--min-eigenvalue", "NaN", 1),
        ("--grid-spacing", "1.5", 2),
        ("--block", "0", 1),
    ] {
        cases.push((flow(flag, value), code, flag));
    }
    for (estimator, flag, value, code) in [
        ("flow-fit", "--fit-k", "0", 1),
        ("flow-fit", "--fit-k", "NaN", 1),
        ("flow-fit", "--fit-min-threshold", "-1", 1),
        ("flow-fit", "--fit-rounds", "-1", 2),
        ("flow-fit", "--window-sigma", "0", 1),
        ("direct", "--direct-levels", "0", 1),
        ("direct", "--direct-levels", "40", 1),
        ("direct", "--direct-min-level-size", "0", 1),
        ("direct", "--direct-iterations", "0", 1),
        ("direct", "--direct-tolerance", "-1", 1),
        ("direct", "--direct-tolerance", "NaN", 1),
        ("direct", "--direct-min-gradient-energy", "-1", 1),
        ("direct", "--direct-min-gradient-energy", "NaN", 1),
        ("direct", "--direct-robust-k", "0", 1),
        ("direct", "--direct-robust-k", "-2", 1),
        ("direct", "--direct-robust-k", "inf", 1),
        ("retransform", "--retransform-tolerance", "-1", 1),
        ("retransform", "--retransform-tolerance", "NaN", 1),
        ("retransform", "--retransform-rounds", "many", 2),
        ("direct", "--ref-altitude", "0", 1),
        ("direct", "--ref-altitude", "NaN", 1),
        ("direct", "--ref-altitude", "inf", 1),
        ("direct", "--gsd-at-ref", "0", 1),
        ("direct", "--gsd-at-ref", "-2.8", 1),
        ("direct", "--gsd-at-ref", "NaN", 1),
        ("direct", "--bins", "0", 1),
    ] {
        cases.push((align(estimator, flag, value), code, flag));
    }
    for (flag, value, code) in [
        ("--iterations", "0", 1),
        ("--iterations", "-1", 2),
        ("--iterations", "lots", 2),
        ("--seed", "-1", 2),
        ("--map-seed", "x", 2),
        ("--preset", "moon", 1),
        ("--preset", "", 1),
    ] {
        cases.push((navigate(flag, value), code, flag));
    }
    for map_gsd in ["0", "-1", "NaN", "inf"] {
        cases.push((
            vec![
                "navigate".into(),
                "--map".into(),
                r.into(),
                format!("--map-gsd={map_gsd}"),
            ],
            1,
            "--map-gsd",
        ));
    }
    for (args, code, flag) in &cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let output = beenav(&args);
        let value = args.last().unwrap().split_once('=').map_or("", |(_, v)| v);
        let mut needles = vec![*flag];
        if *code == 1 && !value.is_empty() && !value.eq_ignore_ascii_case("nan") {
            needles.push(value);
        }
        assert_one_line_failure(&args, &output, *code, &needles);
    }
    assert_eq!(files_in(&dir), ["live.png", "ref.png"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn usage_errors_are_one_line_too() {
    for (args, needle) in [
        (&["entropy", "x.png", "--kind", "cei"][..], "--output"),
        (&["flow", "a.png", "b.png"], "--output"),
        (&["align", "a.png"], "<LIVE>"),
        (&["align", "a.png", "b.png", "--frobnicate"], "--frobnicate"),
        (&["teleport"], "teleport"),
        (&["navigate", "--transform", "fourier"], "fourier"),
    ] {
        let output = beenav(args);
        assert_one_line_failure(args, &output, 2, &[needle]);
    }
    // help and version still print normally and succeed
    let help = beenav(&["align", "--help"]);
    assert!(help.status.success());
    assert!(String::from_utf8_lossy(&help.stdout).lines().count() > 10);
    assert!(beenav(&["--version"]).status.success());
}

#[test]
fn unwritable_outputs_fail_and_leave_nothing() {
    let dir = temp_dir("unwritable");
    let reference = dir.join("ref.png");
    textured(96, 0.0).save(&reference).unwrap();
    let live = dir.join("live.png");
    textured(96, 1.0).save(&live).unwrap();
    let (r, l) = (s(&reference), s(&live));
    // an existing directory where the output file should go
    let occupied_png = dir.join("taken.png");
    let occupied_csv = dir.join("taken.csv");
    let occupied_npy = dir.join("taken.npy");
    for d in [&occupied_png, &occupied_csv, &occupied_npy] {
        std::fs::create_dir(d).unwrap();
    }
    let nowhere = dir.join("no/such/dir");
    let (np, nc, nn) = (
        nowhere.join("out.png"),
        nowhere.join("out.csv"),
        nowhere.join("out.npy"),
    );
    let cases: Vec<(Vec<&str>, &Path)> = vec![
        (
            vec!["entropy", r, "-o", s(&occupied_png), "--kind", "iei"],
            &occupied_png,
        ),
        (
            vec!["entropy", r, "-o", s(&occupied_npy), "--kind", "iei"],
            &occupied_npy,
        ),
        (vec!["entropy", r, "-o", s(&nn), "--kind", "identity"], &nn),
        (vec!["flow", r, l, "-o", s(&occupied_csv)], &occupied_csv),
        (vec!["flow", r, l, "-o", s(&occupied_png)], &occupied_png),
        (vec!["flow", r, l, "-o", s(&nc)], &nc),
        (vec!["flow", r, l, "-o", s(&np)], &np),
        (
            vec!["navigate", "--iterations", "1", "--csv", s(&occupied_csv)],
            &occupied_csv,
        ),
        (vec!["navigate", "--iterations", "1", "--csv", s(&nc)], &nc),
    ];
    for (args, target) in cases {
        let output = beenav(&args);
        assert_one_line_failure(&args, &output, 1, &["cannot write", s(target)]);
    }
    assert_eq!(
        files_in(&dir),
        ["live.png", "ref.png", "taken.csv", "taken.npy", "taken.png"]
    );
    for d in [&occupied_png, &occupied_csv, &occupied_npy] {
        assert!(files_in(d).is_empty(), "{d:?} received a file");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn scenario_errors_give_the_key_and_the_line() {
    let dir = temp_dir("scenario");
    let paper = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../nav-sim/scenarios/paper.toml"
    ))
    .unwrap();
    let line_of = |needle: &str| {
        paper
            .lines()
            .position(|l| l.trim() == needle)
            .unwrap_or_else(|| panic!("{needle} not in paper.toml"))
            + 1
    };
    let edit = |from: &str, to: &str| {
        assert!(paper.contains(from), "{from}");
        paper.replacen(from, to, 1)
    };
    let camera_line = line_of("[camera]");
    let noise_line = line_of("noise_sigma = 0.01");
    let transform_line = line_of("transform = \"cei\"");
    let iterations_line = line_of("iterations = 75");
    let gain_line = line_of("gain = [0.5, 0.5, 0.5]");
    let cases: Vec<(&str, String, Vec<String>)> = vec![
        (
            "missing.toml",
            edit("image_size_px = 256\n", ""),
            vec![
                format!("line {camera_line}"),
                "image_size_px".into(),
                "missing field".into(),
            ],
        ),
        (
            "unknown.toml",
            edit(
                "noise_sigma = 0.01\n",
                "noise_sigma = 0.01\nsharpness = 2\n",
            ),
            vec![
                format!("line {}", noise_line + 1),
                "sharpness".into(),
                "unknown field".into(),
            ],
        ),
        (
            "variant.toml",
            edit("transform = \"cei\"", "transform = \"sobel\""),
            vec![
                format!("line {transform_line}"),
                "sobel".into(),
                "transform".into(),
            ],
        ),
        (
            "zero.toml",
            edit("iterations = 75", "iterations = 0"),
            vec![format!("line {iterations_line}"), "iterations".into()],
        ),
        (
            "negative.toml",
            edit("noise_sigma = 0.01", "noise_sigma = -1.0"),
            vec![
                format!("line {noise_line}"),
                "noise_sigma".into(),
                "-1".into(),
            ],
        ),
        (
            "gain.toml",
            edit("gain = [0.5, 0.5, 0.5]", "gain = [0.5, -0.5, 0.5]"),
            vec![
                format!("line {gain_line}"),
                "carrier.gain".into(),
                "-0.5".into(),
            ],
        ),
        (
            "syntax.toml",
            edit("gain = [0.5, 0.5, 0.5]", "gain = [0.5, 0.5"),
            vec!["line ".into(), "expected".into()],
        ),
        (
            "empty.toml",
            String::new(),
            vec!["line 1".into(), "missing field".into()],
        ),
    ];
    for (name, text, needles) in &cases {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let args = ["navigate", "--config", s(&path)];
        let output = beenav(&args);
        let mut needles: Vec<&str> = needles.iter().map(String::as_str).collect();
        needles.push(name);
        assert_one_line_failure(&args, &output, 1, &needles);
    }
    // the unedited file is a valid scenario
    let ok = dir.join("ok.toml");
    std::fs::write(&ok, &paper).unwrap();
    let output = beenav(&[
        "navigate",
        "--config",
        s(&ok),
        "--iterations",
        "1",
        "--json",
    ]);
    assert!(output.status.success(), "{output:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}
