//! Lucas–Kanade on analytic textures with known motion.
#![allow(clippy::expect_used, clippy::unwrap_used)] // test code: a failure is the test failing

use entropy_flow::{
    FlowError, FlowEstimator, FlowField, Gradient, InvalidReason, LkConfig, LucasKanade, Par,
    PointSelection, PointStatus,
};
use entropy_image::{Identity, Mapped, PixelMap, PlaneTransform, plane_from_vec};
use test_kit::{Motion, Texture};

/// Reference and live identity-mapped planes of a texture under a motion.
fn pair(texture: &Texture, size: u32, motion: &Motion) -> (Mapped, Mapped) {
    let reference = texture.render(size, size, |x, y| (x, y));
    let live = texture.render(size, size, |x, y| motion.inverse(x, y));
    let map = PixelMap::identity(size, size);
    (
        Mapped {
            plane: reference,
            map,
        },
        Mapped { plane: live, map },
    )
}

/// Flow error `|(u, v) − truth|` of every valid point, sorted.
fn errors(flow: &FlowField, motion: &Motion) -> Vec<f64> {
    let mut out: Vec<f64> = flow
        .valid_points()
        .map(|p| {
            let (tu, tv) = motion.displacement(f64::from(p.x), f64::from(p.y));
            (f64::from(p.u) - tu).hypot(f64::from(p.v) - tv)
        })
        .collect();
    out.sort_by(f64::total_cmp);
    out
}

/// The `q`-quantile (0..=1) of sorted values.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    assert!(!sorted.is_empty(), "no values");
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

fn run(config: LkConfig, reference: &Mapped, live: &Mapped) -> entropy_flow::FlowField {
    LucasKanade::new(config)
        .expect("config")
        .estimate(reference, live, Par::Seq)
        .expect("flow")
}

/// Median and 95th-percentile error, and the valid fraction.
fn summary(config: LkConfig, size: u32, motion: &Motion, seed: u64) -> (f64, f64, f64) {
    let (reference, live) = pair(&Texture::smooth(seed), size, motion);
    let flow = run(config, &reference, &live);
    let e = errors(&flow, motion);
    let valid = e.len() as f64 / flow.points.len() as f64;
    println!(
        "{motion:?} levels {} it {}: median {:.4} p95 {:.4} valid {valid:.3}",
        config.levels,
        config.iterations,
        quantile(&e, 0.5),
        quantile(&e, 0.95)
    );
    (quantile(&e, 0.5), quantile(&e, 0.95), valid)
}

// Tolerances. The iteration samples the live plane bilinearly; at a
// fractional offset f that is a low-pass filter (amplitude loss up to 7.6 %
// at f = ½ for the shortest wavelength, 8 px), which LK reads as a local
// displacement of order ½f(1−f)·|H''|/|H'| ≈ 0.1·2π/λ px, different at every
// point. An integer shift has no such error (the 15-px test below reaches
// 0.001 px), sub-pixel shifts measure a median 0.05–0.06 px and p95 0.10–0.15
// px per point, zero-mean across points (a global fit averages it away). The
// bounds are about 1.5× the measured values.

#[test]
fn sub_pixel_translation_is_recovered() {
    let motion = Motion::translation(0.37, -0.71, 128);
    let (median, p95, valid) = summary(LkConfig::default(), 128, &motion, 1);
    assert!(median < 0.09 && p95 < 0.21, "median {median} p95 {p95}");
    assert!(valid > 0.95, "valid {valid}");
}

#[test]
fn several_pixel_translation_is_recovered() {
    let motion = Motion::translation(5.6, -3.3, 128);
    let (median, p95, valid) = summary(LkConfig::default(), 128, &motion, 2);
    assert!(median < 0.09 && p95 < 0.23, "median {median} p95 {p95}");
    assert!(valid > 0.85, "valid {valid}");
}

#[test]
fn paper_single_step_is_good_only_for_small_shifts() {
    // One linearised step samples the live plane at integer pixels (no
    // interpolation error) but is exact only to first order in the shift.
    let small = Motion::translation(0.3, 0.2, 128);
    let (median, p95, _) = summary(LkConfig::paper(), 128, &small, 3);
    assert!(median < 0.05 && p95 < 0.1, "median {median} p95 {p95}");
    let large = Motion::translation(2.4, 1.3, 128);
    let (median_one, _, _) = summary(LkConfig::paper(), 128, &large, 3);
    let (median_refined, _, _) = summary(LkConfig::default(), 128, &large, 3);
    assert!(
        median_one > 0.5,
        "one step unexpectedly good at 2.7 px: {median_one}"
    );
    assert!(median_refined < 0.09, "refined {median_refined}");
}

#[test]
fn zoom_is_recovered_pointwise() {
    // 4 % zoom: the displacement changes by 0.04 px per pixel across the
    // window; a symmetric window estimates the displacement at its centre up
    // to second-order terms.
    let motion = Motion::similarity(1.04, 0.0, 0.0, 0.0, 256);
    let (median, p95, valid) = summary(LkConfig::default(), 256, &motion, 4);
    assert!(median < 0.07 && p95 < 0.26, "median {median} p95 {p95}");
    assert!(valid > 0.85, "valid {valid}");
}

#[test]
fn small_rotation_with_translation_is_recovered_pointwise() {
    let motion = Motion::similarity(0.97, 2.0, 3.2, -1.4, 256);
    // A 3 % zoom with a 2° rotation deforms the 9×9 window by up to ±0.2 px,
    // which the translational model absorbs unevenly: measured median 0.10.
    let (median, p95, valid) = summary(LkConfig::default(), 256, &motion, 5);
    assert!(median < 0.15 && p95 < 0.33, "median {median} p95 {p95}");
    assert!(valid > 0.85, "valid {valid}");
}

#[test]
fn pyramid_converges_where_one_level_does_not() {
    let motion = Motion::translation(15.0, -6.0, 256);
    let single = LkConfig {
        levels: 1,
        iterations: 30,
        ..LkConfig::default()
    };
    let (median_single, _, _) = summary(single, 256, &motion, 6);
    let (median_pyramid, p95_pyramid, valid) = summary(LkConfig::default(), 256, &motion, 6);
    assert!(
        median_single > 1.0,
        "one level unexpectedly converged: {median_single}"
    );
    // An integer shift: no interpolation error, so the bound is tight.
    assert!(
        median_pyramid < 0.005 && p95_pyramid < 0.02,
        "pyramid {median_pyramid} {p95_pyramid}"
    );
    assert!(valid > 0.8, "valid {valid}");
}

#[test]
fn both_gradient_kernels_converge() {
    let motion = Motion::translation(2.4, 1.3, 128);
    for gradient in [Gradient::Central, Gradient::Scharr] {
        let config = LkConfig {
            gradient,
            ..LkConfig::default()
        };
        let (median, p95, _) = summary(config, 128, &motion, 7);
        assert!(
            median < 0.09 && p95 < 0.2,
            "{gradient:?}: median {median} p95 {p95}"
        );
    }
}

#[test]
fn textureless_input_gives_only_small_eigenvalue_points() {
    let plane = plane_from_vec(96, 96, vec![0.25; 96 * 96]).expect("plane");
    let mapped = Identity.apply(&plane, Par::Seq).expect("identity");
    for config in [LkConfig::default(), LkConfig::paper()] {
        let flow = run(config, &mapped, &mapped);
        assert!(!flow.points.is_empty());
        for p in &flow.points {
            assert!(
                matches!(p.status, PointStatus::Invalid(InvalidReason::SmallEigenvalue { min_eigenvalue }) if min_eigenvalue < 1e-6),
                "{p:?}"
            );
            assert_eq!((p.u, p.v), (0.0, 0.0));
        }
    }
}

#[test]
fn sequential_and_parallel_results_are_identical() {
    let motion = Motion::similarity(1.02, 1.0, 4.0, 2.0, 128);
    let (reference, live) = pair(&Texture::smooth(8), 128, &motion);
    let lk = LucasKanade::default();
    let seq = lk.estimate(&reference, &live, Par::Seq).expect("seq");
    for tasks in [0, 2, 3, 7] {
        let par = lk
            .estimate(&reference, &live, Par::Rayon(tasks))
            .expect("par");
        assert_eq!(seq, par, "Rayon({tasks})");
    }
}

#[test]
fn flow_is_reported_in_source_pixels() {
    // A plane sampled every 2 source pixels from source pixel (3, 5): a
    // translation of (2.6, -1.8) source pixels is (1.3, -0.9) plane pixels.
    let texture = Texture::chacha(9, 12, 16.0, 64.0);
    let motion = Motion::translation(2.6, -1.8, 200);
    let map = PixelMap {
        origin: [3.0, 5.0],
        step: [2.0, 2.0],
        source_size: [200, 200],
    };
    let sample = |warp: &dyn Fn(f64, f64) -> (f64, f64)| {
        texture.render(96, 96, |x, y| {
            let (sx, sy) = map.to_source(x, y);
            warp(sx, sy)
        })
    };
    let reference = Mapped {
        plane: sample(&|x, y| (x, y)),
        map,
    };
    let live = Mapped {
        plane: sample(&|x, y| motion.inverse(x, y)),
        map,
    };
    let flow = run(LkConfig::default(), &reference, &live);
    assert_eq!(flow.source_size, [200, 200]);
    let first = flow.points[0];
    // Grid: span 96 − 1 − 8 = 87, 11 points at spacing 8 from 4 + 3 = 7.
    assert_eq!((first.x, first.y), (3.0 + 2.0 * 7.0, 5.0 + 2.0 * 7.0));
    let e = errors(&flow, &motion);
    // Plane-pixel error (same bound as elsewhere) times the step of 2.
    assert!(quantile(&e, 0.5) < 0.18, "median {}", quantile(&e, 0.5));
}

#[test]
fn grid_is_centred_with_a_window_margin() {
    let lk = LucasKanade::new(LkConfig {
        window_radius: 3,
        grid_spacing: 5,
        ..LkConfig::default()
    })
    .expect("config");
    // Span 20 − 1 − 6 = 13: points 3 + 1 + {0, 5, 10} = 4, 9, 14.
    let grid = lk.grid(20, 8);
    let xs: Vec<usize> = grid
        .iter()
        .filter(|p| p.1 == grid[0].1)
        .map(|p| p.0)
        .collect();
    assert_eq!(xs, vec![4, 9, 14]);
    assert!(grid.iter().all(|&(_, y)| y == 3 || y == 4));
    assert_eq!(grid.len(), 3);
}

#[test]
fn zero_reference_points_are_skipped_when_asked() {
    let motion = Motion::translation(1.2, 0.4, 128);
    let (mut reference, live) = pair(&Texture::smooth(10), 128, &motion);
    for (x, _, p) in reference.plane.enumerate_pixels_mut() {
        if x < 64 {
            p.0[0] = 0.0;
        }
    }
    let config = LkConfig {
        points: PointSelection::NonZeroReference,
        ..LkConfig::default()
    };
    let flow = run(config, &reference, &live);
    let mut n_zero = 0;
    for p in &flow.points {
        if p.x < 64.0 {
            assert_eq!(p.status, PointStatus::Invalid(InvalidReason::ZeroPlane));
            n_zero += 1;
        } else {
            assert_ne!(p.status, PointStatus::Invalid(InvalidReason::ZeroPlane));
        }
    }
    assert!(n_zero > 0 && n_zero < flow.points.len());
    let all = run(LkConfig::default(), &reference, &live);
    assert_eq!(all.points.len(), flow.points.len());
    assert!(
        all.points
            .iter()
            .all(|p| p.status != PointStatus::Invalid(InvalidReason::ZeroPlane))
    );
}

#[test]
fn points_pushed_off_the_plane_are_out_of_bounds() {
    let motion = Motion::translation(12.0, 0.0, 128);
    let (reference, live) = pair(&Texture::smooth(11), 128, &motion);
    let flow = run(LkConfig::default(), &reference, &live);
    let r = LkConfig::default().window_radius as f32;
    let mut n_out = 0;
    for p in &flow.points {
        if p.x + 12.0 > 127.0 - r + 0.5 {
            assert_eq!(
                p.status,
                PointStatus::Invalid(InvalidReason::OutOfBounds),
                "{p:?}"
            );
            n_out += 1;
        }
    }
    assert!(n_out > 0);
}

#[test]
fn bad_input_is_a_typed_error() {
    let texture = Texture::smooth(12);
    let a = Identity
        .apply(&texture.render(64, 64, |x, y| (x, y)), Par::Seq)
        .expect("a");
    let b = Identity
        .apply(&texture.render(64, 48, |x, y| (x, y)), Par::Seq)
        .expect("b");
    let lk = LucasKanade::default();
    assert!(matches!(
        lk.estimate(&a, &b, Par::Seq),
        Err(FlowError::SizeMismatch {
            reference_w: 64,
            reference_h: 64,
            live_w: 64,
            live_h: 48
        })
    ));

    let mut shifted = a.clone();
    shifted.map.origin = [1.0, 1.0];
    assert!(matches!(
        lk.estimate(&a, &shifted, Par::Seq),
        Err(FlowError::MapMismatch { .. })
    ));

    let tiny = Identity
        .apply(&texture.render(8, 30, |x, y| (x, y)), Par::Seq)
        .expect("tiny");
    assert!(matches!(
        lk.estimate(&tiny, &tiny, Par::Seq),
        Err(FlowError::PlaneTooSmall {
            width: 8,
            height: 30,
            window: 9,
            radius: 4
        })
    ));

    let deep = LucasKanade::new(LkConfig {
        levels: 4,
        ..LkConfig::default()
    })
    .expect("config");
    // 64 → 32 → 16 → 8: the 8² level cannot hold a 9² window.
    assert!(matches!(
        deep.estimate(&a, &a, Par::Seq),
        Err(FlowError::PyramidTooDeep {
            levels: 4,
            max_levels: 3,
            ..
        })
    ));

    let mut nan = a.clone();
    nan.plane.put_pixel(5, 7, image::Luma([f32::NAN]));
    assert!(matches!(
        LucasKanade::paper().estimate(&a, &nan, Par::Seq),
        Err(FlowError::NonFinite {
            plane: "live",
            x: 5,
            y: 7
        })
    ));

    for config in [
        LkConfig {
            window_radius: 0,
            ..LkConfig::default()
        },
        LkConfig {
            window_sigma: f32::NAN,
            ..LkConfig::default()
        },
        LkConfig {
            grid_spacing: 0,
            ..LkConfig::default()
        },
        LkConfig {
            levels: 0,
            ..LkConfig::default()
        },
        LkConfig {
            iterations: 0,
            ..LkConfig::default()
        },
        LkConfig {
            epsilon: -1.0,
            ..LkConfig::default()
        },
        LkConfig {
            min_eigenvalue: f32::INFINITY,
            ..LkConfig::default()
        },
    ] {
        assert!(
            matches!(
                LucasKanade::new(config),
                Err(FlowError::InvalidParameter { .. })
            ),
            "{config:?}"
        );
    }
}

mod proptests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        // Fixed seed: same cases every run. Bound: the bilinear error is largest
        // at a half-pixel fraction on textures rich in 8-px detail (~0.09).
        #![proptest_config(ProptestConfig { cases: 48, rng_seed: proptest::test_runner::RngSeed::Fixed(7), ..ProptestConfig::default() })]

        #[test]
        fn sub_pixel_translations_have_a_small_median_error(
            seed in 0u64..1_000_000,
            tx in -1.0f64..1.0,
            ty in -1.0f64..1.0,
        ) {
            let motion = Motion::translation(tx, ty, 96);
            let (reference, live) = pair(&Texture::smooth(seed), 96, &motion);
            let flow = run(LkConfig::default(), &reference, &live);
            let e = errors(&flow, &motion);
            // Weakly textured patches are rightly invalid (small eigenvalue).
            prop_assert!(e.len() * 10 > flow.points.len() * 3, "valid {} of {}", e.len(), flow.points.len());
            prop_assert!(quantile(&e, 0.5) < 0.12, "median {}", quantile(&e, 0.5));
        }
    }
}
