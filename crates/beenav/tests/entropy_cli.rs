//! Run the real `beenav` binary on generated images.

// A test crate: helpers may unwrap (clippy.toml allows it only inside #[test]).
#![allow(clippy::unwrap_used)]

mod common;
use common::{assert_clean_failure, beenav, files_in, temp_dir};

use std::path::Path;

/// A textured 8-bit test image.
fn write_png(path: &Path, width: u32, height: u32) {
    let image = image::GrayImage::from_fn(width, height, |x, y| {
        let v = (x * 37 + y * 91 + (x * y) % 17) % 256;
        image::Luma([v as u8])
    });
    image.save(path).unwrap();
}

#[test]
fn cei_to_png_has_the_valid_size() {
    let dir = temp_dir("png");
    let input = dir.join("in.png");
    write_png(&input, 64, 48);
    let out = dir.join("cei.png");
    let output = beenav(&[
        "entropy",
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--kind",
        "cei",
    ]);
    assert!(output.status.success(), "{output:?}");
    let image = image::open(&out).unwrap();
    // 64 − 4 − 8 = 52, 48 − 4 − 8 = 36.
    assert_eq!((image.width(), image.height()), (52, 36));
    assert_eq!(files_in(&dir), ["cei.png", "in.png"]);
}

#[test]
fn iei_to_npy_is_exact_f32_in_unit_range() {
    let dir = temp_dir("npy");
    let input = dir.join("in.png");
    write_png(&input, 40, 30);
    let out = dir.join("iei.npy");
    let output = beenav(&[
        "entropy",
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--kind",
        "iei",
        "--block",
        "7",
        "--stride",
        "2",
        "--threshold",
        "0",
        "--threads",
        "2",
    ]);
    assert!(output.status.success(), "{output:?}");
    let bytes = std::fs::read(&out).unwrap();
    let npy = npyz::NpyFile::new(&bytes[..]).unwrap();
    // ⌊(40 − 7)/2⌋ + 1 = 17 columns, ⌊(30 − 7)/2⌋ + 1 = 12 rows.
    assert_eq!(npy.shape(), &[12, 17]);
    let values: Vec<f32> = npy.into_vec().unwrap();
    assert_eq!(values.len(), 12 * 17);
    assert!(values.iter().all(|v| (0.0..=1.0).contains(v)));
    assert!(values.iter().any(|v| *v > 0.5));
}

#[test]
fn identity_keeps_the_luma_plane() {
    let dir = temp_dir("identity");
    let input = dir.join("in.png");
    write_png(&input, 20, 10);
    let out = dir.join("id.npy");
    let output = beenav(&[
        "entropy",
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--kind",
        "identity",
        "--entropy-model",
        "histogram",
    ]);
    assert!(output.status.success(), "{output:?}");
    let bytes = std::fs::read(&out).unwrap();
    let values: Vec<f32> = npyz::NpyFile::new(&bytes[..]).unwrap().into_vec().unwrap();
    let source = image::open(&input).unwrap().to_luma8();
    for (v, s) in values.iter().zip(source.as_raw()) {
        assert_eq!(*v, f32::from(*s) / 255.0);
    }
}

#[test]
fn bad_inputs_fail_cleanly_and_leave_no_output() {
    let dir = temp_dir("bad");
    let good = dir.join("good.png");
    write_png(&good, 32, 32);
    let tiny = dir.join("tiny.png");
    write_png(&tiny, 6, 6);
    let truncated = dir.join("truncated.png");
    let bytes = std::fs::read(&good).unwrap();
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let not_image = dir.join("text.png");
    std::fs::write(&not_image, "not an image").unwrap();
    let missing = dir.join("missing.png");
    let out = dir.join("out.png");
    let (g, o) = (good.to_str().unwrap(), out.to_str().unwrap());
    let (jpg, bare, nodir) = (
        dir.join("out.jpg"),
        dir.join("out"),
        dir.join("no/such/dir/out.png"),
    );
    let (jpg, bare, nodir) = (
        jpg.to_str().unwrap(),
        bare.to_str().unwrap(),
        nodir.to_str().unwrap(),
    );

    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec![
                "entropy",
                missing.to_str().unwrap(),
                "-o",
                o,
                "--kind",
                "cei",
            ],
            "missing.png",
        ),
        (
            vec![
                "entropy",
                truncated.to_str().unwrap(),
                "-o",
                o,
                "--kind",
                "cei",
            ],
            "truncated.png",
        ),
        (
            vec![
                "entropy",
                not_image.to_str().unwrap(),
                "-o",
                o,
                "--kind",
                "iei",
            ],
            "text.png",
        ),
        (
            vec!["entropy", tiny.to_str().unwrap(), "-o", o, "--kind", "cei"],
            "does not fit",
        ),
        (
            vec!["entropy", g, "-o", o, "--kind", "iei", "--block", "0"],
            "--block",
        ),
        (
            vec!["entropy", g, "-o", o, "--kind", "iei", "--stride", "10"],
            "--stride",
        ),
        (
            vec!["entropy", g, "-o", o, "--kind", "cei", "--threshold", "1.5"],
            "threshold",
        ),
        (
            vec!["entropy", g, "-o", o, "--kind", "cei", "--threshold", "NaN"],
            "threshold",
        ),
        (
            vec![
                "entropy",
                g,
                "-o",
                o,
                "--kind",
                "iei",
                "--entropy-model",
                "histogram",
                "--bins",
                "1",
            ],
            "bins",
        ),
        (
            vec!["entropy", g, "-o", jpg, "--kind", "cei"],
            "unsupported output format",
        ),
        (
            vec!["entropy", g, "-o", bare, "--kind", "cei"],
            "unsupported",
        ),
        (
            vec!["entropy", g, "-o", nodir, "--kind", "cei"],
            "cannot write",
        ),
    ];
    for (args, needle) in cases {
        let output = beenav(&args);
        let stderr = assert_clean_failure(&output);
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
    }
    assert_eq!(
        files_in(&dir),
        ["good.png", "text.png", "tiny.png", "truncated.png"]
    );
}

#[test]
fn usage_errors_exit_with_two() {
    let output = beenav(&["entropy", "x.png", "--kind", "nonsense", "-o", "y.png"]);
    assert_eq!(output.status.code(), Some(2));
    let output = beenav(&[
        "entropy",
        "x.png",
        "-o",
        "y.png",
        "--kind",
        "cei",
        "--threads",
        "0",
    ]);
    assert_eq!(output.status.code(), Some(2));
    let help = beenav(&["entropy", "--help"]);
    let text = String::from_utf8_lossy(&help.stdout);
    for flag in [
        "--block",
        "--stride",
        "--contrast-block",
        "--contrast-stride",
        "--threshold",
        "--entropy-model",
        "--bins",
        "--threads",
        "[default: 9]",
        "[default: 0.1]",
    ] {
        assert!(text.contains(flag), "{flag} missing from --help:\n{text}");
    }
}
