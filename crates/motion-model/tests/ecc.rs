//! The ECC estimator and the honest output: known warps on analytic
//! textures (plain, inverted, gain and bias), covariance behaviour, flagged
//! divergence, pose covariance against finite differences, config validation.

mod common;

use common::AffineTexture;
use entropy_image::{Identity, Mapped, Par, Plane};
use motion_model::{
    Affine, Aligner, EccAligner, EccConfig, EccEstimator, EccModel, GroundSampling, MotionError,
    Status, Unreliable, pose_offset, pose_offset_with_covariance,
};
use test_kit::{Texture, photometric};

fn mapped(plane: &Plane) -> Mapped {
    Mapped {
        plane: plane.clone(),
        map: entropy_image::PixelMap::identity(plane.width(), plane.height()),
    }
}

/// Max corner displacement error of `estimate` against `truth`, half-size `half`.
fn corner_error(estimate: &Affine, truth: &Affine, half: f64) -> f64 {
    let d = Affine {
        a: std::array::from_fn(|k| estimate.a[k] - truth.a[k]),
    };
    d.max_corner_flow(half, half)
}

/// A similarity exactly (`a1 = a5`, `a4 = −a2`), reported as one.
fn assert_is_similarity(estimate: &motion_model::MotionEstimate) {
    let p = estimate.affine.a;
    assert!(
        (p[0] - p[4]).abs() < 1e-15 && (p[1] + p[3]).abs() < 1e-15,
        "{p:?}"
    );
    assert_eq!(estimate.model, motion_model::ModelKind::Similarity);
}

fn truth() -> Affine {
    Affine::from_similarity(1.02, 3f64.to_radians(), 2.3, -1.6)
}

fn aligner() -> EccAligner<Identity> {
    EccAligner {
        transform: Identity,
        ..EccAligner::default()
    }
}

#[test]
fn recovers_a_known_warp() -> Result<(), MotionError> {
    let texture = Texture::detailed(7);
    let n = 128;
    let truth = truth();
    let (reference, live) = (texture.reference(n), texture.warped(n, &truth, 0.01, 1));
    for model in [EccModel::Affine, EccModel::Similarity] {
        let mut a = aligner();
        a.estimator.config.model = model;
        let estimate = a.align(&reference, &live, Par::Seq)?;
        let error = corner_error(&estimate.affine, &truth, 64.0);
        assert!(error < 0.1, "{model:?}: corner error {error}");
        assert_eq!(estimate.status, Status::Ok, "{model:?}");
        assert!(estimate.confidence > 0.95, "{}", estimate.confidence);
    }
    Ok(())
}

#[test]
fn recovers_under_inversion_and_gain_bias() -> Result<(), MotionError> {
    let texture = Texture::detailed(11);
    let n = 128;
    let truth = truth();
    let reference = texture.reference(n);
    let live = texture.warped(n, &truth, 0.01, 2);
    for (gain, offset, gamma) in [
        (-1.0, 1.0, 1.0),
        (0.4, 0.3, 1.0),
        (-2.0, 0.5, 1.0),
        (1.0, 0.0, 0.6),
    ] {
        let changed = photometric(&live, gain, offset, gamma);
        let estimate = aligner().align(&reference, &changed, Par::Seq)?;
        let error = corner_error(&estimate.affine, &truth, 64.0);
        assert!(
            error < 0.15,
            "gain {gain} gamma {gamma}: corner error {error}"
        );
        assert_eq!(estimate.status, Status::Ok);
    }
    Ok(())
}

#[test]
fn sign_sensitive_flags_an_inversion() -> Result<(), MotionError> {
    let texture = Texture::detailed(11);
    let n = 96;
    let reference = texture.reference(n);
    let live = photometric(&texture.warped(n, &truth(), 0.0, 2), -1.0, 1.0, 1.0);
    let mut a = aligner();
    a.estimator.config.sign_invariant = false;
    let estimate = a.align(&reference, &live, Par::Seq)?;
    assert!(
        matches!(
            estimate.status,
            Status::Unreliable(Unreliable::LowCorrelation { .. })
        ),
        "{:?}",
        estimate.status
    );
    Ok(())
}

#[test]
fn parallel_equals_sequential() -> Result<(), MotionError> {
    let texture = Texture::detailed(3);
    let n = 128;
    let (reference, live) = (texture.reference(n), texture.warped(n, &truth(), 0.02, 4));
    let seq = aligner().align(&reference, &live, Par::Seq)?;
    let par = aligner().align(&reference, &live, Par::Rayon(3))?;
    assert_eq!(seq, par);
    Ok(())
}

#[test]
fn covariance_shrinks_with_less_noise_and_more_pixels() -> Result<(), MotionError> {
    let texture = Texture::detailed(5);
    let estimator = EccEstimator::default();
    let spread = |n: u32, sigma: f64| -> Result<f64, MotionError> {
        let (r, l) = (texture.reference(n), texture.warped(n, &truth(), sigma, 9));
        let e = estimator.estimate(&mapped(&r), &mapped(&l), Par::Seq)?;
        // the translation's standard deviation, which does not grow with the side
        Ok((e.covariance[2][2] + e.covariance[5][5]).sqrt())
    };
    let (noisy, clean) = (spread(96, 0.08)?, spread(96, 0.02)?);
    assert!(clean < 0.5 * noisy, "noise: {clean} vs {noisy}");
    let (small, large) = (spread(64, 0.05)?, spread(160, 0.05)?);
    assert!(large < 0.7 * small, "pixels: {large} vs {small}");
    Ok(())
}

#[test]
fn unrelated_images_are_flagged() -> Result<(), MotionError> {
    let n = 96;
    let (a, b) = (
        Texture::detailed(1).reference(n),
        Texture::detailed(2).reference(n),
    );
    // an error is a flagged failure too
    if let Ok(e) = aligner().align(&a, &b, Par::Seq) {
        assert!(
            matches!(
                e.status,
                Status::Unreliable(
                    Unreliable::LowCorrelation { .. }
                        | Unreliable::NotConverged { .. }
                        | Unreliable::TooLittleOverlap { .. }
                        | Unreliable::ImplausibleWarp { .. }
                )
            ),
            "unrelated pair reported {:?}",
            e.status
        );
    }
    Ok(())
}

#[test]
fn a_start_far_away_is_flagged() -> Result<(), MotionError> {
    let texture = Texture::detailed(8);
    let n = 96;
    let (reference, live) = (texture.reference(n), texture.warped(n, &truth(), 0.01, 3));
    let far = Affine::from_similarity(1.0, 0.0, 60.0, 0.0);
    let result = aligner().align_from(&reference, &live, &far, Par::Seq);
    if let Ok(e) = result {
        let error = corner_error(&e.affine, &truth(), 48.0);
        assert!(
            error <= 2.0 || !e.status.is_ok(),
            "off by {error} px with status ok"
        );
        assert!(!e.status.is_ok(), "{:?}", e.status);
    }
    Ok(())
}

#[test]
fn config_validation_names_the_field() {
    let texture = Texture::detailed(8);
    let plane = mapped(&texture.reference(32));
    type Spoil = fn(&mut EccConfig);
    let cases: [(&str, Spoil); 7] = [
        ("levels", |c| c.levels = 0),
        ("max_iterations", |c| c.max_iterations = 0),
        ("tolerance_px", |c| c.tolerance_px = f64::NAN),
        ("max_step_px", |c| c.max_step_px = 0.0),
        ("refit_min_shear_px", |c| c.refit_min_shear_px = -0.5),
        ("refit_min_shear_px", |c| c.refit_min_shear_px = f64::NAN),
        ("smoothing_sigma_px", |c| c.smoothing_sigma_px = Some(-1.0)),
    ];
    for (name, spoil) in cases {
        let mut config = EccConfig::defaults();
        spoil(&mut config);
        assert!(
            matches!(config.validate(), Err(MotionError::InvalidParameter { name: n, .. }) if n == name),
            "{name}"
        );
        let result = EccEstimator::new(config).estimate(&plane, &plane, Par::Seq);
        assert!(
            matches!(result, Err(MotionError::InvalidParameter { name: n, .. }) if n == name),
            "{name}"
        );
    }
}

#[test]
#[allow(clippy::needless_range_loop)] // matrix index arithmetic
fn pose_covariance_matches_finite_differences() -> Result<(), MotionError> {
    let sampling = GroundSampling::paper();
    let z_ref = 1800.0;
    let affine = Affine {
        a: [0.03, -0.12, 4.0, 0.1, 0.01, -7.5],
    };
    // a covariance with correlations: C = B·Bᵀ
    let b: [[f64; 6]; 6] = std::array::from_fn(|i| {
        std::array::from_fn(|j| {
            1e-3 * ((i * 7 + j * 3) % 5) as f64 + if i == j { 1e-3 } else { 0.0 }
        })
    });
    let c: [[f64; 6]; 6] =
        std::array::from_fn(|i| std::array::from_fn(|j| (0..6).map(|k| b[i][k] * b[j][k]).sum()));
    let (_, analytic) = pose_offset_with_covariance(&affine, &c, z_ref, &sampling)?;
    // numerical Jacobian by central differences
    let pose = |a: &Affine| -> Result<[f64; 4], MotionError> {
        let p = pose_offset(a, z_ref, &sampling)?;
        Ok([p.dx_m, p.dy_m, p.z_live_m, p.yaw_rad])
    };
    let mut jacobian = [[0.0; 6]; 4];
    let h = 1e-6;
    for p in 0..6 {
        let (mut plus, mut minus) = (affine, affine);
        plus.a[p] += h;
        minus.a[p] -= h;
        let (fp, fm) = (pose(&plus)?, pose(&minus)?);
        for r in 0..4 {
            jacobian[r][p] = (fp[r] - fm[r]) / (2.0 * h);
        }
    }
    for r in 0..4 {
        for s in 0..4 {
            let numeric: f64 = (0..6)
                .flat_map(|p| (0..6).map(move |q| (p, q)))
                .map(|(p, q)| jacobian[r][p] * c[p][q] * jacobian[s][q])
                .sum();
            let scale = analytic[r][r].abs().sqrt() * analytic[s][s].abs().sqrt();
            assert!(
                (numeric - analytic[r][s]).abs() <= 1e-6 * scale.max(1e-12),
                "({r}, {s}): {numeric} vs {}",
                analytic[r][s]
            );
        }
    }
    Ok(())
}

/// The default reports the affine fit's nearest similarity: exactly a
/// similarity, as accurate on a similarity truth; on a strongly sheared
/// view (no camera motion makes one) the status is still the affine
/// model's, which sees the shear, so the similarity reported is flagged
/// rather than silently wrong.
#[test]
fn the_nearest_similarity_is_reported_and_the_shear_still_judged() -> Result<(), MotionError> {
    let texture = Texture::detailed(11);
    let n = 128;
    let a = aligner();
    assert!(a.estimator.config.nearest_similarity);
    assert_eq!(a.estimator.config.model, EccModel::Affine);
    let truth = truth();
    let (reference, live) = (texture.reference(n), texture.warped(n, &truth, 0.01, 5));
    let estimate = a.align(&reference, &live, Par::Seq)?;
    assert_is_similarity(&estimate);
    assert_eq!(estimate.status, Status::Ok);
    assert!(corner_error(&estimate.affine, &truth, 64.0) < 0.1);
    let c = estimate.covariance;
    for (i, row) in c.iter().enumerate() {
        assert!(row[i] >= 0.0);
        for (j, v) in row.iter().enumerate() {
            assert!((v - c[j][i]).abs() <= 1e-12 * (1.0 + v.abs()), "asymmetric");
        }
    }
    // a1 and a5 of a similarity are one parameter: equal variances
    assert!((c[0][0] - c[4][4]).abs() <= 1e-12 * c[0][0].abs().max(1e-30));

    let shear = Affine {
        a: [0.18, 0.22, 1.0, 0.0, -0.12, -0.5],
    };
    let live = texture.warped(n, &shear, 0.01, 5);
    let estimate = a.align(&reference, &live, Par::Seq)?;
    let error = corner_error(&estimate.affine, &shear, 64.0);
    assert!(error > 2.0, "a similarity cannot fit the shear: {error}");
    assert!(
        matches!(
            estimate.status,
            Status::Unreliable(Unreliable::ImplausibleWarp { .. })
        ),
        "off by {error:.1} px: {:?}",
        estimate.status
    );
    // fitting the similarity model itself cannot see the shear
    let mut fitted = aligner();
    fitted.estimator.config.model = EccModel::Similarity;
    let similarity = fitted.align(&reference, &live, Par::Seq)?;
    assert!(corner_error(&similarity.affine, &shear, 64.0) > 2.0);
    Ok(())
}

/// `refit_similarity` (on by default, gated by the affine's shear): the
/// similarity refitted on the finest level is reported — exactly a
/// similarity, with its own covariance, at least as close to a similarity
/// truth as the projection; under the default gate an affine that is
/// nearly a similarity (the truth is one here) is reported as its
/// projection, bit for bit; and an affine that is not `Ok` is not refitted
/// (it keeps its status and is reported as its projection), so the shear
/// check still flags a view no camera motion makes, and no refit is `Ok`
/// where its affine was not.
#[test]
fn the_refitted_similarity_is_reported_and_the_affine_still_judged() -> Result<(), MotionError> {
    let texture = Texture::detailed(11);
    let n = 128;
    let defaults = aligner().estimator.config;
    assert!(defaults.refit_similarity);
    assert_eq!(
        defaults.refit_min_shear_px,
        motion_model::DEFAULT_REFIT_MIN_SHEAR_PX
    );
    let with = |refit_similarity: bool, refit_min_shear_px: f64| {
        let mut a = aligner();
        a.estimator.config.refit_similarity = refit_similarity;
        a.estimator.config.refit_min_shear_px = refit_min_shear_px;
        a
    };
    let (projecting, always) = (with(false, 0.0), with(true, 0.0));
    let truth = truth();
    let (reference, live) = (texture.reference(n), texture.warped(n, &truth, 0.01, 5));
    let projected = projecting.align(&reference, &live, Par::Seq)?;
    let estimate = always.align(&reference, &live, Par::Seq)?;
    assert_is_similarity(&estimate);
    assert_eq!(estimate.status, Status::Ok);
    let (e_refit, e_projected) = (
        corner_error(&estimate.affine, &truth, 64.0),
        corner_error(&projected.affine, &truth, 64.0),
    );
    assert!(e_refit < 0.1, "{e_refit}");
    assert!(e_refit <= e_projected + 0.01, "{e_refit} vs {e_projected}");
    assert_ne!(estimate.covariance, projected.covariance);
    // a1 and a5 of a similarity are one parameter: equal variances
    let c = estimate.covariance;
    assert!((c[0][0] - c[4][4]).abs() <= 1e-12 * c[0][0].abs().max(1e-30));
    // the default gate: this affine is nearly a similarity, so it is
    // reported as its projection
    let gated = aligner().align(&reference, &live, Par::Seq)?;
    assert_eq!(gated.affine.a, projected.affine.a);
    assert_eq!(gated.covariance, projected.covariance);

    for (live, what) in [
        (
            texture.warped(
                n,
                &Affine {
                    a: [0.18, 0.22, 1.0, 0.0, -0.12, -0.5],
                },
                0.01,
                5,
            ),
            "shear",
        ),
        (Texture::detailed(99).reference(n), "another scene"),
    ] {
        let affine = projecting.align(&reference, &live, Par::Seq)?;
        let refitted = always.align(&reference, &live, Par::Seq)?;
        assert!(!affine.status.is_ok(), "{what}: {:?}", affine.status);
        assert_eq!(refitted.status, affine.status, "{what}");
        assert_eq!(refitted.affine.a, affine.affine.a, "{what}: not refitted");
    }
    Ok(())
}

/// The gate's other side: a mild shear (0.8 px at a corner, which the
/// affine's checks accept) passes `DEFAULT_REFIT_MIN_SHEAR_PX`, so the
/// default reports the refitted similarity, not the projection.
#[test]
fn an_ok_affine_with_a_shear_beyond_the_gate_is_refitted() -> Result<(), MotionError> {
    let texture = Texture::detailed(11);
    let n = 128;
    let sheared = Affine {
        a: [0.0, 0.0125, 1.5, 0.0, 0.0, -0.5],
    };
    let (reference, live) = (texture.reference(n), texture.warped(n, &sheared, 0.01, 5));
    let mut projecting = aligner();
    projecting.estimator.config.refit_similarity = false;
    let projected = projecting.align(&reference, &live, Par::Seq)?;
    assert_eq!(projected.status, Status::Ok, "{:?}", projected.status);
    let refitted = aligner().align(&reference, &live, Par::Seq)?;
    assert_is_similarity(&refitted);
    assert_eq!(refitted.status, Status::Ok, "{:?}", refitted.status);
    assert_ne!(refitted.affine.a, projected.affine.a);
    assert_ne!(refitted.covariance, projected.covariance);
    Ok(())
}

/// A live view with a smooth structured difference that does not move with
/// the scene (a second sensor's pattern): the residuals are spatially
/// correlated, which the classic covariance ignores.
fn correlated_pair(seed: u64, n: u32) -> (Plane, Plane) {
    let texture = Texture::detailed(seed);
    let pattern = Texture::smooth(1000 + seed).reference(n);
    let live = texture.warped(n, &truth(), 0.02, seed);
    let data = live
        .as_raw()
        .iter()
        .zip(pattern.as_raw())
        .map(|(v, p)| v + 0.6 * (p - 0.5))
        .collect();
    (
        texture.reference(n),
        entropy_image::plane_from_vec(n, n, data).unwrap_or(live),
    )
}

fn corner_sigma(c: &[[f64; 6]; 6], half: f64) -> f64 {
    motion_model::corner_std(c, half, half)
}

#[test]
fn the_cluster_robust_covariance_covers_correlated_residuals() -> Result<(), MotionError> {
    let n = 96;
    let half = f64::from(n) / 2.0;
    let (mut beyond_classic, mut beyond_clustered) = (0, 0);
    let seeds = 0..16u64;
    for seed in seeds.clone() {
        let (reference, live) = correlated_pair(seed, n);
        let run = |cluster_px: usize| {
            EccEstimator::new(EccConfig {
                cluster_px,
                ..EccConfig::defaults()
            })
            .estimate(&mapped(&reference), &mapped(&live), Par::Seq)
        };
        let (classic, clustered) = (run(0)?, run(16)?);
        // the same estimate; only its covariance differs
        assert_eq!(classic.affine, clustered.affine);
        let error = corner_error(&clustered.affine, &truth(), half);
        let (s0, s1) = (
            corner_sigma(&classic.covariance, half),
            corner_sigma(&clustered.covariance, half),
        );
        eprintln!("seed {seed}: error {error:.4} classic σ {s0:.4} clustered σ {s1:.4}");
        assert!(
            s1 >= s0 * 0.999,
            "seed {seed}: clustered σ {s1} below classic {s0}"
        );
        beyond_classic += usize::from(error > 3.0 * s0);
        beyond_clustered += usize::from(error > 3.0 * s1);
    }
    // the classic form is optimistic here (the test's premise), the
    // cluster-robust one covers the errors
    assert!(
        beyond_classic >= 8,
        "classic: {beyond_classic} of 16 beyond 3σ"
    );
    assert!(
        beyond_clustered <= 2,
        "clustered: {beyond_clustered} of 16 beyond 3σ"
    );
    Ok(())
}
