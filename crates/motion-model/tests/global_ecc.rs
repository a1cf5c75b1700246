//! The composite aligner (global similarity, then ECC): any yaw, zoom
//! 0.8/1.25, a 25 % shift, contrast inversion; the prior path skips the
//! global stage when the prior converges and falls back to it when it does
//! not; unrelated images are unreliable; the spec builds it by default.

use entropy_image::{GradientMagnitude, Par, Plane};
use motion_model::{
    Affine, Aligner, AlignerSpec, AssessConfig, EccEstimator, EstimatorKind, GlobalConfig,
    GlobalEccAligner, GlobalMode, IntensityRefine, MotionError, OrientationStage, Status,
    TransformKind,
};
use test_kit::photometric;

/// Side of the test images.
const N: u32 = 128;

fn aligner(mode: GlobalMode) -> Result<GlobalEccAligner<GradientMagnitude>, MotionError> {
    GlobalEccAligner::new(
        GradientMagnitude::defaults(),
        mode,
        GlobalConfig::default(),
        EccEstimator::default(),
        AssessConfig::defaults(),
    )
}

/// Max corner displacement error of `estimate` against `truth`.
fn corner_error(estimate: &Affine, truth: &Affine) -> f64 {
    let d = Affine {
        a: std::array::from_fn(|k| estimate.a[k] - truth.a[k]),
    };
    d.max_corner_flow(f64::from(N) / 2.0, f64::from(N) / 2.0)
}

/// Broadband value noise (a hashed lattice every 4 px, bilinear, plus a
/// finer octave), like a real photograph's spectrum: a sum of a few sine
/// waves has a sparse spectrum, whose phase correlation is ambiguous
/// modulo the periods, so it cannot test far shifts.
fn value_noise(seed: u64, x: f64, y: f64) -> f64 {
    let hash = |i: i64, j: i64| {
        let z = (i.wrapping_mul(0x9E37_79B9) ^ j.wrapping_mul(0x85EB_CA6B) ^ seed as i64)
            .wrapping_mul(0x2C1B_3C6D);
        ((z >> 16) & 0xFFFF) as f64 / 65535.0
    };
    let octave = |cell: f64, x: f64, y: f64| {
        let (i, j) = ((x / cell).floor(), (y / cell).floor());
        let (fx, fy) = (x / cell - i, y / cell - j);
        let (i, j) = (i as i64, j as i64);
        (hash(i, j) * (1.0 - fx) + hash(i + 1, j) * fx) * (1.0 - fy)
            + (hash(i, j + 1) * (1.0 - fx) + hash(i + 1, j + 1) * fx) * fy
    };
    0.6 * octave(6.0, x, y) + 0.4 * octave(2.5, x + 1000.0, y - 1000.0)
}

/// The reference and the live image under `truth` (reference → live,
/// centred pixels), small noise.
fn pair(truth: &Affine, seed: u64) -> (Plane, Plane) {
    let c = (f64::from(N) - 1.0) / 2.0;
    let inverse = truth.inverse().unwrap_or_default();
    let mut noise = test_kit::SplitMix64(seed);
    let reference = Plane::from_fn(N, N, |x, y| {
        [value_noise(seed, f64::from(x) - c, f64::from(y) - c) as f32].into()
    });
    let live = Plane::from_fn(N, N, |x, y| {
        let (u, v) = inverse.map_point(f64::from(x) - c, f64::from(y) - c);
        [(value_noise(seed, u, v) + 0.01 * noise.normal()) as f32].into()
    });
    (reference, live)
}

#[test]
fn recovers_any_yaw_zoom_and_far_shift() -> Result<(), MotionError> {
    let shift = 0.25 * f64::from(N);
    let cases = [
        (
            "yaw 137°",
            Affine::from_similarity(1.0, 137f64.to_radians(), 3.0, -2.0),
        ),
        (
            "yaw 250°",
            Affine::from_similarity(1.0, 250f64.to_radians(), -4.0, 2.5),
        ),
        ("zoom 0.8", Affine::from_similarity(0.8, 0.2, 2.0, 1.0)),
        ("zoom 1.25", Affine::from_similarity(1.25, -0.3, -1.0, 2.0)),
        (
            "shift 25 %",
            Affine::from_similarity(1.0, 0.05, shift, -0.6 * shift),
        ),
    ];
    let a = aligner(GlobalMode::Auto)?;
    for (seed, (name, truth)) in (1..).zip(cases) {
        let (reference, live) = pair(&truth, seed);
        let outcome = a.align_detailed(&reference, &live, None, Par::Seq)?;
        let error = corner_error(&outcome.estimate.affine, &truth);
        assert!(outcome.global_ran, "{name}");
        assert!(error < 0.5, "{name}: corner error {error} px, {outcome:?}");
        assert_eq!(outcome.estimate.status, Status::Ok, "{name}");
    }
    Ok(())
}

#[test]
fn recovers_any_yaw_under_inversion() -> Result<(), MotionError> {
    let truth = Affine::from_similarity(1.1, 200f64.to_radians(), 5.0, 3.0);
    let (reference, live) = pair(&truth, 11);
    let inverted = photometric(&live, -1.0, 1.0, 1.0);
    let estimate = aligner(GlobalMode::Auto)?.align(&reference, &inverted, Par::Seq)?;
    let error = corner_error(&estimate.affine, &truth);
    assert!(error < 0.5, "corner error {error} px");
    assert_eq!(estimate.status, Status::Ok);
    Ok(())
}

#[test]
fn a_good_prior_skips_the_global_stage() -> Result<(), MotionError> {
    let truth = Affine::from_similarity(1.03, 0.1, 6.0, -4.0);
    let (reference, live) = pair(&truth, 21);
    let prior = Affine::from_similarity(1.02, 0.09, 5.0, -3.0);
    let a = aligner(GlobalMode::Auto)?;
    let outcome = a.align_detailed(&reference, &live, Some(&prior), Par::Seq)?;
    assert!(!outcome.global_ran && !outcome.from_global);
    assert!(corner_error(&outcome.estimate.affine, &truth) < 0.3);
    assert_eq!(outcome.estimate.status, Status::Ok);
    // the trait method gives the same estimate
    let via_trait = a.align_from(&reference, &live, Some(&prior), Par::Seq)?;
    assert_eq!(via_trait, outcome.estimate);
    Ok(())
}

#[test]
fn an_unreachable_prior_falls_back_to_the_global_stage() -> Result<(), MotionError> {
    let truth = Affine::from_similarity(1.0, 150f64.to_radians(), 8.0, 4.0);
    let (reference, live) = pair(&truth, 31);
    let prior = Affine::identity();
    let outcome =
        aligner(GlobalMode::Auto)?.align_detailed(&reference, &live, Some(&prior), Par::Seq)?;
    assert!(outcome.global_ran && outcome.from_global, "{outcome:?}");
    assert!(corner_error(&outcome.estimate.affine, &truth) < 0.5);
    assert_eq!(outcome.estimate.status, Status::Ok);
    // never: the prior only, and an honest status for a start that far off
    let never =
        aligner(GlobalMode::Never)?.align_detailed(&reference, &live, Some(&prior), Par::Seq)?;
    assert!(!never.global_ran);
    assert!(!never.estimate.status.is_ok() || corner_error(&never.estimate.affine, &truth) < 2.0);
    Ok(())
}

#[test]
fn unrelated_images_are_unreliable() -> Result<(), MotionError> {
    let (reference, _) = pair(&Affine::identity(), 41);
    let (live, _) = pair(&Affine::identity(), 42);
    for mode in [GlobalMode::Auto, GlobalMode::Always] {
        // failing outright is honest too
        if let Ok(outcome) = aligner(mode)?.align_detailed(&reference, &live, None, Par::Seq) {
            assert!(
                !outcome.estimate.status.is_ok(),
                "{mode:?}: {:?}",
                outcome.estimate
            );
            assert!(outcome.global.is_some_and(|g| !g.is_reliable()));
        }
    }
    Ok(())
}

#[test]
fn the_default_spec_builds_the_composite_and_paper_is_pinned() -> Result<(), MotionError> {
    let spec = AlignerSpec::default();
    assert_eq!(spec.transform, TransformKind::Gradient);
    assert_eq!(spec.estimator, EstimatorKind::Ecc);
    assert_eq!(spec.global, GlobalMode::Auto);
    let paper = AlignerSpec::paper();
    assert_eq!(
        (paper.transform, paper.estimator),
        (TransformKind::Cei, EstimatorKind::Direct)
    );
    let truth = Affine::from_similarity(1.0, 100f64.to_radians(), 2.0, 1.0);
    let (reference, live) = pair(&truth, 51);
    let estimate = spec.build()?.align(&reference, &live, Par::Seq)?;
    assert!(corner_error(&estimate.affine, &truth) < 0.5);
    // serde round trip of the new keys
    let text = toml::to_string(&spec).map_err(|e| MotionError::InvalidSpec {
        field: "toml".into(),
        value: String::new(),
        why: e.to_string(),
    })?;
    let back: AlignerSpec = toml::from_str(&text).map_err(|e| MotionError::InvalidSpec {
        field: "toml".into(),
        value: String::new(),
        why: e.to_string(),
    })?;
    assert_eq!(back, spec);
    let custom: AlignerSpec = toml::from_str(
        "global = \"never\"\ngradient_radius = 7\n[ecc]\nmodel = \"similarity\"\nlevels = 3\n",
    )
    .map_err(|e| MotionError::InvalidSpec {
        field: "toml".into(),
        value: String::new(),
        why: e.to_string(),
    })?;
    assert_eq!(custom.global, GlobalMode::Never);
    assert_eq!(custom.ecc.levels, 3);
    let bad = AlignerSpec {
        gradient_radius: 0,
        ..spec
    };
    assert!(
        bad.validate()
            .unwrap_err()
            .to_string()
            .contains("gradient_radius")
    );
    Ok(())
}

/// Far offsets (35–40 % of the side) at several yaws: no silent failure
/// whatever the candidate count, and more candidates recover at least as
/// many (the extra ones run only when the stronger one's refinement is not
/// `Ok`).
#[test]
fn far_offsets_are_recovered_or_flagged_and_candidates_help() -> Result<(), MotionError> {
    let side = f64::from(N);
    let poses = [
        (0.38, 20.0, 1.0),
        (0.36, 135.0, 0.9),
        (0.40, -70.0, 1.1),
        (0.35, 200.0, 1.0),
    ];
    let mut recovered = [0usize; 2];
    for (k, candidates) in [1usize, 3].into_iter().enumerate() {
        let mut a = aligner(GlobalMode::Auto)?;
        a.candidates = candidates;
        for (seed, (shift, yaw, zoom)) in (30..).zip(poses) {
            let angle = f64::to_radians(yaw);
            let (tx, ty) = (shift * side * angle.cos(), -shift * side * angle.sin());
            let truth = Affine::from_similarity(zoom, angle, tx, ty);
            let (reference, live) = pair(&truth, seed);
            let estimate = a.align(&reference, &live, Par::Seq)?;
            let error = corner_error(&estimate.affine, &truth);
            if estimate.status.is_ok() {
                assert!(error < 2.0, "silent failure: {error} px, {estimate:?}");
                recovered[k] += 1;
            }
        }
    }
    assert!(recovered[1] >= recovered[0], "{recovered:?}");
    assert!(recovered[1] >= 3, "{recovered:?}");
    Ok(())
}

/// `pair`'s live view plus a smooth structured field that does not move with
/// the scene (shading, a second sensor's pattern): it biases ECC on the raw
/// intensities much more than on the gradient plane.
fn shaded_pair(truth: &Affine, seed: u64) -> (Plane, Plane) {
    let (reference, live) = pair(truth, seed);
    let c = f64::from(N) / 2.0;
    let data = live
        .as_raw()
        .iter()
        .enumerate()
        .map(|(k, v)| {
            let (x, y) = ((k as u32 % N) as f64 - c, (k as u32 / N) as f64 - c);
            v + (0.35 * ((x * 0.09 + seed as f64).sin() * (y * 0.07).cos())) as f32
        })
        .collect();
    (
        reference,
        entropy_image::plane_from_vec(N, N, data).unwrap_or(live),
    )
}

#[test]
fn the_intensity_refinement_is_kept_only_when_it_agrees() -> Result<(), MotionError> {
    let truth = Affine::from_similarity(1.03, 4f64.to_radians(), 2.6, -1.9);
    let mut on = aligner(GlobalMode::Auto)?;
    on.assess = AssessConfig::for_ecc(&on.estimator.config);
    let mut off = on.clone();
    off.intensity_refine = IntensityRefine::off();
    for seed in 0..4 {
        // a gain and gamma: the intensities are still related monotonically,
        // ECC on them is kept and at least as accurate
        let (reference, live) = pair(&truth, seed);
        let live = photometric(&live, 0.7, 0.1, 0.8);
        let (with, without) = (
            on.align_detailed(&reference, &live, None, Par::Seq)?,
            off.align_detailed(&reference, &live, None, Par::Seq)?,
        );
        assert!(!without.intensity_refined);
        assert_eq!(with.estimate.status, Status::Ok, "seed {seed}");
        assert!(with.intensity_refined, "seed {seed}: not refined");
        let (e_with, e_without) = (
            corner_error(&with.estimate.affine, &truth),
            corner_error(&without.estimate.affine, &truth),
        );
        eprintln!("gain-gamma seed {seed}: {e_without:.4} -> {e_with:.4}");
        assert!(
            e_with <= e_without + 0.02,
            "seed {seed}: {e_without} -> {e_with}"
        );
        // shading that does not move with the scene: the intensity estimate
        // is biased and imprecise (its clustered σ says so), so it is not kept
        // — or, if kept, no worse
        let (reference, live) = shaded_pair(&truth, seed);
        let (with, without) = (
            on.align_detailed(&reference, &live, None, Par::Seq)?,
            off.align_detailed(&reference, &live, None, Par::Seq)?,
        );
        let (e_with, e_without) = (
            corner_error(&with.estimate.affine, &truth),
            corner_error(&without.estimate.affine, &truth),
        );
        eprintln!(
            "shaded seed {seed}: {e_without:.4} -> {e_with:.4} (refined {})",
            with.intensity_refined
        );
        if with.intensity_refined {
            assert!(
                e_with <= e_without + 0.05,
                "shaded seed {seed}: {e_without} -> {e_with}"
            );
        } else {
            assert_eq!(with.estimate, without.estimate);
        }
    }
    Ok(())
}

#[test]
fn the_agreement_gate_needs_two_ok_estimates_within_the_bound() -> Result<(), MotionError> {
    let truth = Affine::from_similarity(1.0, 0.0, 1.5, -0.5);
    let (reference, live) = pair(&truth, 7);
    let first = aligner(GlobalMode::Auto)?.align(&reference, &live, Par::Seq)?;
    assert_eq!(first.status, Status::Ok);
    let gate = IntensityRefine::defaults();
    assert!(gate.accepts(&first, &first, N, N));
    // moved by far more than 2 σ of either: refused
    let mut moved = first.clone();
    moved.affine.a[2] += 5.0;
    assert!(!gate.accepts(&first, &moved, N, N));
    // an unreliable estimate is never accepted
    let mut flagged = first.clone();
    flagged.status = Status::Unreliable(motion_model::Unreliable::LowCorrelation {
        zncc: 0.1,
        min: 0.3,
    });
    assert!(!gate.accepts(&first, &flagged, N, N));
    assert!(!gate.accepts(&flagged, &first, N, N));
    // a bound of 0 σ accepts only the identical estimate
    let strict = IntensityRefine {
        max_disagreement_sigmas: 0.0,
        ..gate
    };
    assert!(strict.accepts(&first, &first, N, N));
    let mut nudged = first.clone();
    nudged.affine.a[2] += 1e-3;
    assert!(!strict.accepts(&first, &nudged, N, N));
    Ok(())
}

/// The orientation fallback (`ecc_plane = "orientation_fallback"`): with the
/// plane's estimate `Ok`, the outcome is the plane-only aligner's, bit for
/// bit, and the orientation channels never ran; with the plane's estimate
/// made unreliable (a correlation bound no match reaches) the orientation
/// channels' `Ok` estimate replaces it; with theirs unreliable too the
/// plane's is kept as it was.
#[test]
fn the_orientation_fallback_runs_only_on_an_unreliable_plane_estimate() -> Result<(), MotionError> {
    let truth = Affine::from_similarity(1.05, 40f64.to_radians(), 9.0, -6.0);
    let (reference, live) = pair(&truth, 11);
    let with = |assess: AssessConfig, stage_min: f64| -> Result<_, MotionError> {
        let mut plane = GlobalEccAligner::new(
            GradientMagnitude::defaults(),
            GlobalMode::Auto,
            GlobalConfig::default(),
            EccEstimator::default(),
            assess,
        )?;
        plane.intensity_refine = IntensityRefine {
            enabled: false,
            ..IntensityRefine::defaults()
        };
        let mut fallback = plane.clone();
        fallback.orientation = Some(OrientationStage {
            min_abs_zncc: stage_min,
            ..OrientationStage::defaults()
        });
        fallback.orientation_fallback = true;
        Ok((
            plane.align_detailed(&reference, &live, None, Par::Seq)?,
            fallback.align_detailed(&reference, &live, None, Par::Seq)?,
        ))
    };
    let bits = |e: &motion_model::MotionEstimate| {
        format!(
            "{:?} {:?} {:?}",
            e.affine.a.map(f64::to_bits),
            e.status,
            e.confidence.to_bits()
        )
    };
    // the plane registers the pair: nothing else runs
    let (plane, fallback) = with(AssessConfig::defaults(), 0.2)?;
    assert_eq!(plane.estimate.status, Status::Ok, "{plane:?}");
    assert!(corner_error(&plane.estimate.affine, &truth) < 0.5);
    assert_eq!(bits(&fallback.estimate), bits(&plane.estimate));
    assert!(!plane.orientation_used && !fallback.orientation_used);
    // the plane's estimates all fail a bound no match reaches; the
    // orientation stage keeps its own bound
    let strict = AssessConfig {
        min_abs_zncc: 0.9999,
        ..AssessConfig::defaults()
    };
    let (plane, fallback) = with(strict, 0.2)?;
    assert!(!plane.estimate.status.is_ok(), "{plane:?}");
    assert_eq!(fallback.estimate.status, Status::Ok, "{fallback:?}");
    assert!(fallback.orientation_used);
    let error = corner_error(&fallback.estimate.affine, &truth);
    assert!(error < 0.5, "{error} px: {fallback:?}");
    // both unreliable: the plane's estimate, unchanged
    let (plane, fallback) = with(strict, 0.9999)?;
    assert!(!fallback.estimate.status.is_ok());
    assert!(!fallback.orientation_used);
    assert_eq!(bits(&fallback.estimate), bits(&plane.estimate));
    Ok(())
}

/// The feature-based start runs only when no Fourier start's refinement is
/// `Ok`, without a prior unless `with_prior`, and never when disabled.
#[test]
fn the_feature_stage_runs_only_when_no_fourier_start_is_ok() -> Result<(), MotionError> {
    let truth = Affine::from_similarity(1.05, 0.5, 4.0, -3.0);
    let (reference, live) = pair(&truth, 51);
    let easy = aligner(GlobalMode::Auto)?.align_detailed(&reference, &live, None, Par::Seq)?;
    assert_eq!(easy.estimate.status, Status::Ok);
    assert!(easy.features.is_none() && !easy.from_features, "{easy:?}");

    let (reference, _) = pair(&Affine::identity(), 41);
    let (live, _) = pair(&Affine::identity(), 42);
    let unrelated = aligner(GlobalMode::Auto)?.align_detailed(&reference, &live, None, Par::Seq)?;
    assert!(!unrelated.estimate.status.is_ok());
    assert!(
        unrelated.features.is_some_and(|f| !f.is_reliable()),
        "the stage ran and matched something, unreliably: {:?}",
        unrelated.features
    );
    assert!(!unrelated.from_features);

    let prior = Affine::identity();
    let mut a = aligner(GlobalMode::Auto)?;
    let with_prior = a.align_detailed(&reference, &live, Some(&prior), Par::Seq)?;
    assert!(with_prior.features.is_none(), "{with_prior:?}");
    a.features.with_prior = true;
    let asked = a.align_detailed(&reference, &live, Some(&prior), Par::Seq)?;
    assert!(asked.features.is_some(), "{asked:?}");
    a.features.enabled = false;
    let off = a.align_detailed(&reference, &live, None, Par::Seq)?;
    assert!(off.features.is_none(), "{off:?}");
    Ok(())
}

/// A bad matcher setting is a named error of the spec.
#[test]
fn a_bad_feature_setting_is_a_named_error() -> Result<(), toml::de::Error> {
    let spec: AlignerSpec = toml::from_str("[features.matcher]\nratio = 1.5\n")?;
    let error = spec.build().err().map(|e| e.to_string());
    assert!(
        error
            .as_deref()
            .is_some_and(|e| e.contains("features.ratio")),
        "{error:?}"
    );
    let spec: AlignerSpec = toml::from_str("[features]\nlevels = 0\n")?;
    assert!(spec.build().is_err());
    assert!(toml::from_str::<AlignerSpec>("[features]\nlevel = 2\n").is_err());
    Ok(())
}
