//! `cargo xtask fuzz`: mutation fuzzing of `beenav`'s decode-and-transform
//! path on the stable toolchain. Seed inputs (PNG 8/16-bit grey and RGB,
//! JPEG, TIFF, BMP, PGM, `.npy`, all made in memory) are mutated with random
//! bit flips, byte overwrites, truncations, insertions and chunk
//! duplications; each mutant goes through `beenav::decode_and_transform`
//! (a random transform of identity, IEI, CEI) inside `catch_unwind`. Every
//! input that panics is saved under `target/fuzz/` and the task fails.

use std::io::Cursor;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};

use beenav::Kind;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Options of the task.
pub struct Options {
    /// Mutants to try.
    pub iterations: usize,
    /// Seed of the mutation stream.
    pub seed: u64,
    /// Where panicking inputs are saved.
    pub out: PathBuf,
}

/// What a run found.
#[derive(Debug, Default)]
pub struct Summary {
    /// Mutants decoded and transformed without error.
    pub accepted: usize,
    /// Mutants rejected with an error (the expected outcome for most).
    pub rejected: usize,
    /// Iteration numbers and messages of the mutants that panicked.
    pub panics: Vec<(usize, String)>,
}

fn texture(x: u32, y: u32) -> f64 {
    let (x, y) = (f64::from(x), f64::from(y));
    0.5 + 0.25 * (0.37 * x + 0.21 * y).sin() + 0.2 * (0.19 * y - 0.43 * x).cos()
}

fn encode(image: image::DynamicImage, format: image::ImageFormat) -> Result<Vec<u8>, String> {
    let mut bytes = Vec::new();
    image
        .write_to(&mut Cursor::new(&mut bytes), format)
        .map_err(|e| format!("cannot encode a {format:?} seed: {e}"))?;
    Ok(bytes)
}

/// The valid seed inputs, 24×20 pixels each.
pub fn seeds() -> Result<Vec<Vec<u8>>, String> {
    use image::{DynamicImage, ImageFormat};
    let (w, h) = (24, 20);
    let grey = image::GrayImage::from_fn(w, h, |x, y| image::Luma([(texture(x, y) * 255.0) as u8]));
    let grey16 = image::ImageBuffer::<image::Luma<u16>, _>::from_fn(w, h, |x, y| {
        image::Luma([(texture(x, y) * 65535.0) as u16])
    });
    let rgb = image::RgbImage::from_fn(w, h, |x, y| {
        let v = (texture(x, y) * 255.0) as u8;
        image::Rgb([v, v / 2, 255 - v])
    });
    let mut seeds = vec![
        encode(DynamicImage::ImageLuma8(grey.clone()), ImageFormat::Png)?,
        encode(DynamicImage::ImageLuma16(grey16), ImageFormat::Png)?,
        encode(DynamicImage::ImageRgb8(rgb.clone()), ImageFormat::Png)?,
        encode(DynamicImage::ImageLuma8(grey.clone()), ImageFormat::Jpeg)?,
        encode(DynamicImage::ImageRgb8(rgb.clone()), ImageFormat::Tiff)?,
        encode(DynamicImage::ImageLuma8(grey.clone()), ImageFormat::Tiff)?,
        encode(DynamicImage::ImageRgb8(rgb), ImageFormat::Bmp)?,
        encode(DynamicImage::ImageLuma8(grey), ImageFormat::Pnm)?,
    ];
    // A float32 .npy: the magic, a header padded to 16 bytes, the data.
    let header = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({h}, {w}), }}");
    let total = 10 + header.len() + 1;
    let padded = format!("{header}{}\n", " ".repeat((16 - total % 16) % 16));
    let mut npy = b"\x93NUMPY\x01\x00".to_vec();
    npy.extend((padded.len() as u16).to_le_bytes());
    npy.extend(padded.as_bytes());
    for y in 0..h {
        for x in 0..w {
            npy.extend((texture(x, y) as f32).to_le_bytes());
        }
    }
    seeds.push(npy);
    Ok(seeds)
}

/// One to four random edits of `bytes`.
fn mutate(bytes: &mut Vec<u8>, rng: &mut ChaCha8Rng) {
    for _ in 0..rng.random_range(1..=4) {
        let n = bytes.len();
        match rng.random_range(0..6) {
            0 if n > 0 => {
                let i = rng.random_range(0..n);
                bytes[i] ^= 1 << rng.random_range(0..8);
            }
            1 if n > 0 => {
                let i = rng.random_range(0..n);
                // interesting values: 0, 255, 127, 128, or anything
                bytes[i] = [0, 0xFF, 0x7F, 0x80, rng.random()][rng.random_range(0..5)];
            }
            2 if n > 0 => bytes.truncate(rng.random_range(0..n)),
            3 => {
                let i = rng.random_range(0..=n);
                let extra: Vec<u8> = (0..rng.random_range(1..16)).map(|_| rng.random()).collect();
                bytes.splice(i..i, extra);
            }
            4 if n > 1 => {
                let start = rng.random_range(0..n);
                let end = (start + rng.random_range(1..64)).min(n);
                let chunk = bytes[start..end].to_vec();
                let at = rng.random_range(0..=n);
                bytes.splice(at..at, chunk);
            }
            _ if n > 8 => {
                // overwrite a header-region byte (sizes, types, chunk lengths)
                let i = rng.random_range(0..n.min(64));
                bytes[i] = rng.random();
            }
            _ => {}
        }
    }
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "non-string panic payload".into())
}

/// Fuzz for `options.iterations` mutants; panicking inputs are written to
/// `options.out` as `panic-<iteration>.bin`.
pub fn fuzz(options: &Options) -> Result<Summary, String> {
    let seeds = seeds()?;
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    let mut summary = Summary::default();
    // Quiet: a panic is recorded, not printed.
    let previous_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let mut saved = Vec::new();
    for iteration in 0..options.iterations {
        let mut bytes = seeds[rng.random_range(0..seeds.len())].clone();
        mutate(&mut bytes, &mut rng);
        let kind = [Kind::Identity, Kind::Iei, Kind::Cei][rng.random_range(0..3)];
        match catch_unwind(AssertUnwindSafe(|| {
            beenav::decode_and_transform(&bytes, kind)
        })) {
            Ok(Ok(plane)) => {
                if plane.as_raw().iter().any(|v| !v.is_finite()) {
                    summary
                        .panics
                        .push((iteration, format!("non-finite output of {kind:?}")));
                    saved.push((iteration, bytes));
                } else {
                    summary.accepted += 1;
                }
            }
            Ok(Err(_)) => summary.rejected += 1,
            Err(payload) => {
                summary.panics.push((
                    iteration,
                    format!("{kind:?}: {}", panic_message(payload.as_ref())),
                ));
                saved.push((iteration, bytes));
            }
        }
    }
    std::panic::set_hook(previous_hook);
    if !saved.is_empty() {
        std::fs::create_dir_all(&options.out)
            .map_err(|e| format!("cannot create {}: {e}", options.out.display()))?;
        for (iteration, bytes) in &saved {
            let path = options.out.join(format!("panic-{iteration}.bin"));
            crate::output::write_atomic(&path, bytes)
                .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
        }
    }
    Ok(summary)
}

/// The task: fuzz, print a summary, fail listing every panicking input.
pub fn run(options: &Options) -> Result<(), String> {
    let started = std::time::Instant::now();
    let summary = fuzz(options)?;
    println!(
        "fuzz: {} mutants (seed {}) in {:.1} s: {} decoded and transformed, {} rejected with an error, {} panicked",
        options.iterations,
        options.seed,
        started.elapsed().as_secs_f64(),
        summary.accepted,
        summary.rejected,
        summary.panics.len()
    );
    if summary.panics.is_empty() {
        return Ok(());
    }
    let list: Vec<String> = summary
        .panics
        .iter()
        .map(|(i, m)| {
            format!(
                "{}: {m}",
                Path::new(&options.out)
                    .join(format!("panic-{i}.bin"))
                    .display()
            )
        })
        .collect();
    Err(format!(
        "{} inputs panicked: {}",
        list.len(),
        list.join("; ")
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_seed_is_accepted_unmutated() {
        for (index, seed) in seeds().unwrap().iter().enumerate() {
            for kind in [Kind::Identity, Kind::Iei, Kind::Cei] {
                let plane = beenav::decode_and_transform(seed, kind)
                    .unwrap_or_else(|e| panic!("seed {index} {kind:?}: {e}"));
                assert!(plane.as_raw().iter().all(|v| v.is_finite()));
            }
        }
    }

    #[test]
    fn a_short_run_finds_no_panic() {
        let out = std::env::temp_dir().join(format!("beenav-fuzz-test-{}", std::process::id()));
        let summary = fuzz(&Options {
            iterations: 2000,
            seed: 7,
            out: out.clone(),
        })
        .unwrap();
        assert!(
            summary.panics.is_empty(),
            "{:?} (saved under {out:?})",
            summary.panics
        );
        // the mutations really produce both outcomes
        assert!(
            summary.accepted > 50 && summary.rejected > 50,
            "{summary:?}"
        );
    }
}
