//! Unit tests on analytic textures (always run).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use proptest::prelude::*;
use realfft::num_complex::Complex32;

use super::*;
use crate::correlate::find_peak;
use crate::fft2::{Fft2, Planners, fast_len};

/// Deterministic pseudo-random numbers in [0, 1) (SplitMix64).
pub(crate) fn unit_random(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

/// Largest blob radius of [`texture`], pixels.
const BLOB_MAX_RADIUS: f64 = 5.0;
/// A blob's reach: `exp(−9) ≈ 1e-4` of its peak, `√18 · r`.
const BLOB_REACH: f64 = 4.25 * BLOB_MAX_RADIUS;

/// An analytic texture: Gaussian blobs of radius 1.5–5 px scattered over a
/// disc larger than the image, seen through `sim` (reference → live):
/// `live(S·x) = texture(x)`, exact at any pose. Blobs are bucketed in cells
/// of [`BLOB_REACH`] so each pixel visits only its 3 × 3 cells.
pub(crate) fn texture(width: u32, height: u32, sim: &Similarity, seed: u64) -> Plane {
    let (cx, cy) = (
        (f64::from(width) - 1.0) / 2.0,
        (f64::from(height) - 1.0) / 2.0,
    );
    // Independent of `sim`, so reference and live see the same blobs.
    let extent = 3.0 * f64::from(width.max(height));
    let cells = (extent / BLOB_REACH).ceil() as usize + 2;
    let mut grid: Vec<Vec<[f64; 4]>> = vec![Vec::new(); cells * cells];
    let mut state = seed;
    let half = cells as f64 * BLOB_REACH / 2.0;
    for _ in 0..(extent * extent / 30.0) as usize {
        let x = (unit_random(&mut state) - 0.5) * extent;
        let y = (unit_random(&mut state) - 0.5) * extent;
        let r = 1.5 + (BLOB_MAX_RADIUS - 1.5) * unit_random(&mut state).powi(2);
        let a = unit_random(&mut state) - 0.5;
        let (i, j) = (
            ((x + half) / BLOB_REACH) as usize,
            ((y + half) / BLOB_REACH) as usize,
        );
        grid[j * cells + i].push([x, y, 1.0 / (2.0 * r * r), a]);
    }
    let (sin, cos) = sim.rotation_rad.sin_cos();
    let s = sim.scale;
    Plane::from_fn(width, height, |x, y| {
        // Inverse similarity: x = R(−θ)(x' − t)/s.
        let (px, py) = (
            f64::from(x) - cx - sim.translation[0],
            f64::from(y) - cy - sim.translation[1],
        );
        let (u, v) = ((cos * px + sin * py) / s, (-sin * px + cos * py) / s);
        let (i, j) = (
            ((u + half) / BLOB_REACH) as i64,
            ((v + half) / BLOB_REACH) as i64,
        );
        let mut value = 0.5;
        for dj in -1..=1 {
            for di in -1..=1 {
                let (ci, cj) = (i + di, j + dj);
                if ci < 0 || cj < 0 || ci >= cells as i64 || cj >= cells as i64 {
                    continue;
                }
                for b in &grid[cj as usize * cells + ci as usize] {
                    let e = ((u - b[0]).powi(2) + (v - b[1]).powi(2)) * b[2];
                    if e < 9.0 {
                        value += b[3] * (-e).exp();
                    }
                }
            }
        }
        [value as f32].into()
    })
}

fn aligner() -> GlobalAligner {
    GlobalAligner::new(GlobalConfig::default()).unwrap()
}

fn angle_error_deg(a: f64, b: f64) -> f64 {
    ((a - b).to_degrees() + 180.0).rem_euclid(360.0) - 180.0
}

fn invert(plane: &mut Plane) {
    for p in plane.pixels_mut() {
        p.0[0] = 1.0 - p.0[0];
    }
}

#[test]
fn identical_images_give_zero_shift_and_a_unit_peak() {
    let reference = texture(96, 80, &Similarity::identity(), 3);
    let est = aligner().translation(&reference, &reference).unwrap();
    assert!(
        est.translation[0].abs() < 1e-3 && est.translation[1].abs() < 1e-3,
        "{est:?}"
    );
    assert!(
        est.confidence.peak > 0.6 && est.confidence.peak <= 1.0,
        "{est:?}"
    );
    assert!(!est.inverted && est.is_reliable());
}

#[test]
fn translation_up_to_almost_half_the_side_and_inverted() {
    let mut aligner = aligner();
    for (tx, ty, inverted) in [(17.3, -40.6, false), (-44.0, 30.2, true), (0.4, 0.0, true)] {
        let truth = Similarity {
            scale: 1.0,
            rotation_rad: 0.0,
            translation: [tx, ty],
        };
        let reference = texture(200, 160, &Similarity::identity(), 1);
        let mut live = texture(200, 160, &truth, 1);
        if inverted {
            invert(&mut live);
        }
        let est = aligner.translation(&reference, &live).unwrap();
        assert!(
            (est.translation[0] - tx).abs() < 1.0 && (est.translation[1] - ty).abs() < 1.0,
            "{est:?}"
        );
        assert_eq!(est.inverted, inverted);
        assert!(est.is_reliable(), "{est:?}");
    }
}

/// Bounds of [`recovered_at_any_yaw`]: degrees, relative scale, pixels.
struct Within {
    deg: f64,
    scale: f64,
    px: f64,
}

/// Each `(yaw°, zoom, inverted)` case of a `side`² texture pair shifted by
/// `shift` recovered by the default aligner within `within` (the inversion
/// detected); the estimates, for further checks.
fn recovered_at_any_yaw(
    side: u32,
    seed: u64,
    shift: [f64; 2],
    cases: &[(f64, f64, bool)],
    within: &Within,
) -> Vec<SimilarityEstimate> {
    let mut aligner = aligner();
    let reference = texture(side, side, &Similarity::identity(), seed);
    let mut estimates = Vec::new();
    for &(deg, scale, inverted) in cases {
        let truth = Similarity {
            scale,
            rotation_rad: f64::to_radians(deg),
            translation: shift,
        };
        let mut live = texture(side, side, &truth, seed);
        if inverted {
            invert(&mut live);
        }
        let est = aligner.similarity(&reference, &live).unwrap();
        let found = est.similarity;
        assert!(
            angle_error_deg(found.rotation_rad, truth.rotation_rad).abs() < within.deg,
            "{deg}: {est:?}"
        );
        assert!(
            (found.scale / scale - 1.0).abs() < within.scale,
            "{deg}: {est:?}"
        );
        let t_error = (found.translation[0] - shift[0]).hypot(found.translation[1] - shift[1]);
        assert!(t_error < within.px, "{deg}: {est:?}");
        assert_eq!(est.inverted, inverted, "{deg}: {est:?}");
        estimates.push(est);
    }
    estimates
}

#[test]
fn similarity_at_any_yaw_resolves_the_180_degree_twin() {
    let cases = [
        (0.0, 1.0, false),
        (100.0, 0.8, false),
        (200.0, 1.25, true),
        (-120.0, 1.6, false),
        (275.0, 0.6, true),
    ];
    let within = Within {
        deg: 1.0,
        scale: 0.02,
        px: 1.0,
    };
    for est in recovered_at_any_yaw(160, 2, [12.0, -7.0], &cases, &within) {
        assert!(
            est.is_reliable() && est.confidence.psr > 2.0 * est.twin_confidence.psr,
            "{est:?}"
        );
    }
}

#[test]
fn the_polar_grid_follows_the_working_size_up_to_the_configured_one() {
    let config = GlobalConfig::default();
    // the default working size keeps the configured grid
    assert_eq!(crate::aligner::polar_grid(&config, 128, 128), (128, 256));
    assert_eq!(crate::aligner::polar_grid(&config, 128, 72), (128, 256));
    // smaller spectra get a grid no finer than they resolve (fast lengths)
    assert_eq!(crate::aligner::polar_grid(&config, 48, 48), (48, 96));
    assert_eq!(crate::aligner::polar_grid(&config, 50, 32), (50, 100));
    assert_eq!(crate::aligner::polar_grid(&config, 97, 97), (100, 200));
    // a configured grid smaller than the spectrum's is kept
    let coarse = GlobalConfig {
        polar_angles: 64,
        polar_radii: 32,
        ..config
    };
    assert_eq!(crate::aligner::polar_grid(&coarse, 128, 128), (32, 64));
}

/// A 48-px pair (a navigation camera's size: its own 48 × 96 polar grid)
/// at any yaw and zoom 0.8–1.25, inverted or not.
#[test]
fn a_small_image_at_any_yaw_is_recovered_on_its_smaller_polar_grid() {
    let cases = [
        (35.0, 1.0, false),
        (150.0, 0.85, true),
        (-100.0, 1.2, false),
        (250.0, 1.1, true),
    ];
    let within = Within {
        deg: 2.0,
        scale: 0.04,
        px: 1.5,
    };
    recovered_at_any_yaw(48, 5, [3.0, -2.0], &cases, &within);
}

#[test]
fn unrelated_textures_are_unreliable() {
    let mut aligner = aligner();
    for seed in 0..4 {
        let a = texture(128, 128, &Similarity::identity(), 10 + seed);
        let b = texture(128, 128, &Similarity::identity(), 20 + seed);
        let s = aligner.similarity(&a, &b).unwrap();
        let t = aligner.translation(&a, &b).unwrap();
        assert!(!s.is_reliable() && !t.is_reliable(), "{s:?} {t:?}");
    }
}

#[test]
fn a_large_image_is_downsampled_and_estimated_in_source_pixels() {
    // 400 × 300 with max_side 128: factor 4, working 100 × 75 (remainder
    // columns dropped, the centre offset corrected).
    let truth = Similarity {
        scale: 1.05,
        rotation_rad: 0.4,
        translation: [-61.0, 33.0],
    };
    let reference = texture(402, 301, &Similarity::identity(), 5);
    let live = texture(402, 301, &truth, 5);
    let est = aligner().similarity(&reference, &live).unwrap();
    let found = est.similarity;
    assert!(
        angle_error_deg(found.rotation_rad, 0.4).abs() < 1.0,
        "{est:?}"
    );
    assert!((found.scale / 1.05 - 1.0).abs() < 0.02, "{est:?}");
    assert!(
        (found.translation[0] + 61.0).hypot(found.translation[1] - 33.0) < 3.0,
        "{est:?}"
    );
}

#[test]
fn the_aligner_replans_when_the_size_changes() {
    let mut aligner = aligner();
    for (w, h) in [(64, 64), (90, 50), (64, 64)] {
        let truth = Similarity {
            scale: 1.0,
            rotation_rad: 0.0,
            translation: [5.0, -3.0],
        };
        let est = aligner
            .translation(
                &texture(w, h, &Similarity::identity(), 7),
                &texture(w, h, &truth, 7),
            )
            .unwrap();
        assert!(
            (est.translation[0] - 5.0).abs() < 0.5 && (est.translation[1] + 3.0).abs() < 0.5,
            "{est:?}"
        );
    }
}

#[test]
fn bad_input_is_a_typed_error() {
    let mut aligner = aligner();
    let good = texture(32, 32, &Similarity::identity(), 1);
    let empty = Plane::new(0, 32);
    assert!(matches!(
        aligner.similarity(&empty, &good),
        Err(GlobalError::EmptyImage {
            image: "reference",
            ..
        })
    ));
    assert!(matches!(
        aligner.translation(&good, &Plane::new(32, 31)),
        Err(GlobalError::SizeMismatch { .. })
    ));
    let tiny = Plane::new(8, 40);
    assert!(matches!(
        aligner.similarity(&tiny, &tiny),
        Err(GlobalError::TooSmall { width: 8, .. })
    ));
    // 2000 × 20 is downsampled by 16 to 125 × 1: too small to correlate.
    let strip = Plane::new(2000, 20);
    assert!(matches!(
        aligner.translation(&strip, &strip),
        Err(GlobalError::TooSmall { .. })
    ));
    let mut bad = good.clone();
    bad.put_pixel(3, 5, [f32::NAN].into());
    assert!(matches!(
        aligner.similarity(&good, &bad),
        Err(GlobalError::NonFinite {
            image: "live",
            x: 3,
            y: 5
        })
    ));
    for config in [
        GlobalConfig {
            max_side: 4,
            ..GlobalConfig::default()
        },
        GlobalConfig {
            window_taper: 1.5,
            ..GlobalConfig::default()
        },
        GlobalConfig {
            peak_sigma: f64::NAN,
            ..GlobalConfig::default()
        },
        GlobalConfig {
            min_scale: 0.0,
            ..GlobalConfig::default()
        },
        GlobalConfig {
            max_scale: f64::INFINITY,
            ..GlobalConfig::default()
        },
        GlobalConfig {
            polar_angles: 3,
            ..GlobalConfig::default()
        },
    ] {
        assert!(matches!(
            GlobalAligner::new(config),
            Err(GlobalError::InvalidConfig { .. })
        ));
    }
}

#[test]
fn constant_images_give_finite_unreliable_estimates() {
    let flat = Plane::from_pixel(64, 64, [0.5].into());
    let mut aligner = aligner();
    let s = aligner.similarity(&flat, &flat).unwrap();
    assert!(
        s.affine.iter().all(|a| a.is_finite()) && !s.is_reliable(),
        "{s:?}"
    );
    let t = aligner.translation(&flat, &flat).unwrap();
    assert!(
        t.translation.iter().all(|a| a.is_finite()) && !t.is_reliable(),
        "{t:?}"
    );
}

#[test]
fn fast_lengths_have_only_small_factors() {
    assert_eq!(fast_len(97), 100);
    assert_eq!(fast_len(128), 128);
    assert_eq!(fast_len(1), 1);
    assert_eq!(fast_len(241), 243);
}

/// The naive 2-D DFT bin `(kx, ky)` of a row-major `nx × ny` signal.
fn naive_dft(input: &[f32], nx: usize, ny: usize, kx: usize, ky: usize) -> (f64, f64) {
    let (mut re, mut im) = (0.0, 0.0);
    for y in 0..ny {
        for x in 0..nx {
            let phase = -std::f64::consts::TAU
                * ((kx * x) as f64 / nx as f64 + (ky * y) as f64 / ny as f64);
            re += f64::from(input[y * nx + x]) * phase.cos();
            im += f64::from(input[y * nx + x]) * phase.sin();
        }
    }
    (re, im)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// The planned 2-D FFT against the naive DFT, and its inverse round trip.
    #[test]
    fn fft2_matches_the_naive_dft(nx in 2usize..13, ny in 2usize..11, seed in 0u64..1000) {
        let mut state = seed;
        let input: Vec<f32> = (0..nx * ny).map(|_| unit_random(&mut state) as f32 - 0.5).collect();
        let mut planners = Planners::new();
        let mut fft = Fft2::new(&mut planners, nx, ny);
        let mut spectrum = vec![Complex32::new(0.0, 0.0); fft.spectrum_len()];
        fft.forward(&input, ny, &mut spectrum).unwrap();
        for kx in 0..=nx / 2 {
            for ky in 0..ny {
                let (re, im) = naive_dft(&input, nx, ny, kx, ky);
                let got = spectrum[kx * ny + ky];
                prop_assert!((f64::from(got.re) - re).abs() < 1e-4 * (nx * ny) as f64);
                prop_assert!((f64::from(got.im) - im).abs() < 1e-4 * (nx * ny) as f64);
            }
        }
        let mut back = vec![0.0f32; nx * ny];
        fft.inverse(&mut spectrum, &mut back).unwrap();
        for (a, b) in input.iter().zip(&back) {
            prop_assert!((a - b).abs() < 1e-5 * (nx * ny) as f32);
        }
    }

    /// The peak search against a naive scan of |r| over the allowed shifts.
    #[test]
    fn find_peak_matches_a_naive_scan(nx in 8usize..24, ny in 8usize..24, lx in 1usize..12, ly in 1usize..12, seed in 0u64..1000) {
        let mut state = seed;
        let r: Vec<f32> = (0..nx * ny).map(|_| unit_random(&mut state) as f32 * 2.0 - 1.0).collect();
        let peak = find_peak(&r, nx, ny, lx, ly);
        let signed = |i: usize, n: usize| if i > n / 2 { i as i64 - n as i64 } else { i as i64 };
        let mut best = (0.0f32, 0i64, 0i64);
        for y in 0..ny {
            for x in 0..nx {
                let (sx, sy) = (signed(x, nx), signed(y, ny));
                if sx.unsigned_abs() as usize <= lx && sy.unsigned_abs() as usize <= ly && r[y * nx + x].abs() > best.0.abs() {
                    best = (r[y * nx + x], sx, sy);
                }
            }
        }
        prop_assert_eq!(peak.confidence.peak, f64::from(best.0));
        prop_assert!((peak.shift[0] - best.1 as f64).abs() <= 0.5 && (peak.shift[1] - best.2 as f64).abs() <= 0.5);
    }

    /// Random similarities of the analytic texture are recovered.
    #[test]
    fn random_similarities_are_recovered(
        deg in -180.0f64..180.0,
        log_scale in -0.223f64..0.223,
        tx in -30.0f64..30.0,
        ty in -30.0f64..30.0,
        seed in 0u64..100,
    ) {
        let truth = Similarity { scale: log_scale.exp(), rotation_rad: deg.to_radians(), translation: [tx, ty] };
        let reference = texture(128, 128, &Similarity::identity(), seed);
        let live = texture(128, 128, &truth, seed);
        let est = aligner().similarity(&reference, &live).unwrap();
        let found = est.similarity;
        prop_assert!(angle_error_deg(found.rotation_rad, truth.rotation_rad).abs() < 1.5, "{:?}", est);
        prop_assert!((found.scale / truth.scale - 1.0).abs() < 0.02, "{:?}", est);
        prop_assert!((found.translation[0] - tx).hypot(found.translation[1] - ty) < 2.0, "{:?}", est);
        prop_assert!(est.is_reliable());
    }
}

/// A 160² texture and the same turned by 140°, zoomed 0.9 and shifted
/// (30, −20) px, with that similarity.
fn turned_pair() -> (Plane, Plane, Similarity) {
    let reference = texture(160, 160, &Similarity::identity(), 5);
    let truth = Similarity {
        scale: 0.9,
        rotation_rad: f64::to_radians(140.0),
        translation: [30.0, -20.0],
    };
    let live = texture(160, 160, &truth, 5);
    (reference, live, truth)
}

#[test]
fn candidates_start_with_the_similarity_and_are_distinct_peaks() {
    let mut aligner = aligner();
    let (reference, live, truth) = turned_pair();
    let best = aligner.similarity(&reference, &live).unwrap();
    let candidates = aligner.similarity_candidates(&reference, &live, 4).unwrap();
    assert_eq!(candidates.len(), 4);
    assert_eq!(candidates[0], best);
    assert!(angle_error_deg(best.similarity.rotation_rad, truth.rotation_rad).abs() < 1.0);
    // the later ones come from other rotation–scale peaks, weaker ones
    for pair in candidates.windows(2) {
        let (a, b) = (&pair[0], &pair[1]);
        assert!(a.rotation_confidence.peak.abs() >= b.rotation_confidence.peak.abs());
        let same_angle =
            angle_error_deg(a.similarity.rotation_rad, b.similarity.rotation_rad).abs() < 0.5;
        let same_scale = (a.similarity.scale / b.similarity.scale - 1.0).abs() < 1e-3;
        assert!(!(same_angle && same_scale), "{a:?} {b:?}");
    }
    assert!(
        aligner
            .similarity_candidates(&reference, &live, 0)
            .unwrap()
            .is_empty()
    );
}

/// A resumed search gives a fresh search's candidates bit for bit, from any
/// point; it refuses after another load or on another aligner.
#[test]
fn a_resumed_search_is_a_fresh_search() {
    let (reference, live, _) = turned_pair();
    let mut fresh = aligner();
    for (from, to) in [(1, 3), (1, 4), (2, 4), (3, 3), (4, 2), (0, 3)] {
        let expected = fresh.similarity_candidates(&reference, &live, to).unwrap();
        let mut resumer = aligner();
        let search = resumer
            .similarity_candidates_resumable(&reference, &live, from)
            .unwrap();
        assert_eq!(
            search.candidates(),
            &fresh
                .similarity_candidates(&reference, &live, from)
                .unwrap()[..]
        );
        let more = resumer
            .resume_similarity_candidates(&search, to)
            .expect("the aligner still holds the search")
            .unwrap();
        let bits = |c: &[SimilarityEstimate]| -> Vec<u64> {
            c.iter().flat_map(|e| e.affine.map(f64::to_bits)).collect()
        };
        assert_eq!(more.candidates(), &expected[..], "{from} -> {to}");
        assert_eq!(bits(more.candidates()), bits(&expected), "{from} -> {to}");
        // going on again from the extended search (not from a shortened one)
        let again = resumer.resume_similarity_candidates(&more, to + 1);
        if from > to {
            assert!(again.is_none(), "{from} -> {to} -> {}", to + 1);
            continue;
        }
        let again = again.expect("still held").unwrap();
        assert_eq!(
            again.candidates(),
            &fresh
                .similarity_candidates(&reference, &live, to + 1)
                .unwrap()[..]
        );
    }
    // another load in between, or another aligner: no resumption
    let mut resumer = aligner();
    let search = resumer
        .similarity_candidates_resumable(&reference, &live, 1)
        .unwrap();
    assert!(aligner().resume_similarity_candidates(&search, 3).is_none());
    resumer.translation(&reference, &live).unwrap();
    assert!(resumer.resume_similarity_candidates(&search, 3).is_none());
}

/// The naive zero-mean NCC of `f` and `g` (`w × h`) over their overlap at
/// the integer shift `(dx, dy)` (`g(x + d)` against `f(x)`).
fn naive_overlap_ncc(f: &[f32], g: &[f32], w: usize, h: usize, dx: i64, dy: i64) -> f64 {
    let mut pairs = Vec::new();
    for y in 0..h as i64 {
        for x in 0..w as i64 {
            let (u, v) = (x + dx, y + dy);
            if (0..w as i64).contains(&u) && (0..h as i64).contains(&v) {
                pairs.push((
                    f64::from(f[(y as usize) * w + x as usize]),
                    f64::from(g[(v as usize) * w + u as usize]),
                ));
            }
        }
    }
    let n = pairs.len() as f64;
    let (mf, mg) = (
        pairs.iter().map(|p| p.0).sum::<f64>() / n,
        pairs.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let (mut sfg, mut sff, mut sgg) = (0.0, 0.0, 0.0);
    for (a, b) in &pairs {
        sfg += (a - mf) * (b - mg);
        sff += (a - mf) * (a - mf);
        sgg += (b - mg) * (b - mg);
    }
    sfg / (sff * sgg).sqrt()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    /// The overlap correlation (one FFT and summed-area tables) against the
    /// naive NCC at every searched shift; the others are not searched.
    #[test]
    fn the_overlap_correlation_matches_the_naive_ncc(
        w in 4usize..14, h in 4usize..11, min_overlap in 0.1f64..0.7, seed in 0u64..1000,
    ) {
        let mut state = seed;
        let f: Vec<f32> = (0..w * h).map(|_| 5.0 + unit_random(&mut state) as f32).collect();
        let g: Vec<f32> = (0..w * h).map(|_| 5.0 + unit_random(&mut state) as f32).collect();
        let mut work = crate::overlap::OverlapWork::new(&mut Planners::new(), w, h);
        work.correlate(&f, &g, min_overlap).unwrap();
        let surface = work.surface_for_tests();
        for dy in -(h as i64 - 1)..h as i64 {
            for dx in -(w as i64 - 1)..w as i64 {
                let (ox, oy) = (w - dx.unsigned_abs() as usize, h - dy.unsigned_abs() as usize);
                let got = surface[(dy + h as i64 - 1) as usize * (2 * w - 1) + (dx + w as i64 - 1) as usize];
                if (ox * oy) as f64 >= min_overlap * (w * h) as f64 && ox >= 2 && oy >= 2 {
                    let want = naive_overlap_ncc(&f, &g, w, h, dx, dy);
                    prop_assert!((got - want).abs() < 1e-4, "({dx}, {dy}): {got} vs {want}");
                } else {
                    prop_assert!(got.is_nan());
                }
            }
        }
    }
}

#[test]
fn overlap_candidates_find_far_shifts_and_inversion() {
    let mut aligner = aligner();
    // 40 % and 38 % of the side: 37 % of the image in common
    for (tx, ty, inverted) in [
        (64.3, -45.6, false),
        (-60.0, 41.2, true),
        (2.4, -1.0, false),
    ] {
        let truth = Similarity {
            scale: 1.0,
            rotation_rad: 0.0,
            translation: [tx, ty],
        };
        let reference = texture(160, 120, &Similarity::identity(), 7);
        let mut live = texture(160, 120, &truth, 7);
        if inverted {
            invert(&mut live);
        }
        let found = aligner
            .overlap_candidates(&reference, &live, 3, DEFAULT_MIN_OVERLAP)
            .unwrap();
        assert_eq!(found.len(), 3);
        let best = found[0];
        assert!(
            (best.translation[0] - tx).abs() < 1.0 && (best.translation[1] - ty).abs() < 1.0,
            "{best:?}"
        );
        assert_eq!(best.ncc < 0.0, inverted, "{best:?}");
        assert!(best.ncc.abs() > 0.9, "{best:?}");
        let expected_overlap = (1.0 - tx.abs() / 160.0) * (1.0 - ty.abs() / 120.0);
        assert!((best.overlap - expected_overlap).abs() < 0.02, "{best:?}");
        // the others are weaker and distinct
        for pair in found.windows(2) {
            assert!(pair[0].ncc.abs() >= pair[1].ncc.abs());
        }
        assert!(found[1..].iter().all(|c| c.ncc.abs() < 0.5), "{found:?}");
    }
}

#[test]
fn overlap_candidates_check_their_input() {
    let mut aligner = aligner();
    let reference = texture(64, 48, &Similarity::identity(), 2);
    for bad in [0.0, -0.1, 1.5, f64::NAN] {
        assert!(matches!(
            aligner.overlap_candidates(&reference, &reference, 2, bad),
            Err(GlobalError::InvalidConfig {
                field: "min_overlap",
                ..
            })
        ));
    }
    let constant = Plane::from_fn(64, 48, |_, _| [0.5].into());
    let found = aligner
        .overlap_candidates(&constant, &constant, 2, 0.5)
        .unwrap();
    // a flat pair correlates nowhere: no candidate, never a NaN
    assert!(found.is_empty(), "{found:?}");
    let small = texture(8, 40, &Similarity::identity(), 2);
    assert!(matches!(
        aligner.overlap_candidates(&small, &small, 2, 0.5),
        Err(GlobalError::TooSmall { .. })
    ));
}
