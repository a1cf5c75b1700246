//! The multi-channel ECC (`EccEstimator::estimate_assessed_channels`): one
//! channel is the single-plane estimate bit for bit; duplicated and
//! affinely related channels pool to the single-plane optimum; on the
//! doubled-angle orientation channels it recovers a known warp across a
//! contrast inversion and, with the `−2θ` remix, under a quarter turn.

mod common;

use common::AffineTexture;
use entropy_image::{GradientOrientation, Mapped, Par, PixelMap, Plane};
use motion_model::{
    Affine, AssessConfig, EccConfig, EccEstimator, MotionError, MotionEstimate, Status,
};
use test_kit::{Texture, photometric};

fn mapped(plane: &Plane) -> Mapped {
    Mapped {
        plane: plane.clone(),
        map: PixelMap::identity(plane.width(), plane.height()),
    }
}

fn corner_error(estimate: &Affine, truth: &Affine, half: f64) -> f64 {
    Affine {
        a: std::array::from_fn(|k| estimate.a[k] - truth.a[k]),
    }
    .max_corner_flow(half, half)
}

fn bits(result: &Result<MotionEstimate, MotionError>) -> String {
    match result {
        Ok(e) => format!(
            "{:?} {:?} {:?} {} {} {:?}",
            e.affine.a.map(f64::to_bits),
            e.covariance.map(|row| row.map(f64::to_bits)),
            e.status,
            e.rms.to_bits(),
            e.confidence.to_bits(),
            (e.n_points, e.n_inliers)
        ),
        Err(error) => format!("error: {error}"),
    }
}

/// The assessment without the peak-sharpness probe (the channel entry
/// leaves that check to its caller).
fn no_probe(config: &EccConfig) -> AssessConfig {
    AssessConfig {
        probe_radius_px: 0.0,
        ..AssessConfig::for_ecc(config)
    }
}

/// One channel, no remix: the single-plane estimate bit for bit, over
/// textures, warps, starts and configs (affine and similarity, the
/// similarity refit, classic and clustered covariance, pre-smoothing off).
#[test]
fn one_channel_is_the_single_plane_estimate_bit_for_bit() {
    let configs = [
        EccConfig::defaults(),
        EccConfig {
            model: motion_model::EccModel::Similarity,
            ..EccConfig::defaults()
        },
        EccConfig {
            refit_similarity: true,
            cluster_px: 0,
            ..EccConfig::defaults()
        },
        EccConfig {
            levels: 1,
            max_iterations: 3,
            ..EccConfig::defaults()
        },
    ];
    let mut compared = 0;
    for seed in 0..4u64 {
        let texture = Texture::detailed(seed + 11);
        let n = 64 + 32 * (seed as u32 % 2);
        let truth = Affine::from_similarity(
            1.0 + 0.01 * seed as f64,
            (1.5 * seed as f64).to_radians(),
            1.3 - seed as f64,
            0.7 * seed as f64,
        );
        let (r, l) = (
            mapped(&texture.reference(n)),
            mapped(&texture.warped(n, &truth, 0.01, seed)),
        );
        for config in configs {
            let estimator = EccEstimator::new(config);
            let assess = no_probe(&config);
            for start in [Affine::identity(), truth] {
                let single = estimator.estimate_assessed(&r, &l, &start, &assess, Par::Seq);
                let multi = estimator.estimate_assessed_channels(
                    std::slice::from_ref(&r),
                    std::slice::from_ref(&l),
                    None,
                    &start,
                    &assess,
                    Par::Seq,
                );
                assert_eq!(bits(&single), bits(&multi), "seed {seed} {config:?}");
                compared += usize::from(single.is_ok());
            }
        }
    }
    assert!(compared >= 24, "only {compared} estimates succeeded");
}

/// Two channels that are the same plane (the second with another gain and
/// offset: a bias per channel, one common gain up to the sign) pool to the
/// single-plane optimum, within the f32 noise of the sums.
#[test]
fn related_channels_pool_to_the_single_plane_optimum() -> Result<(), MotionError> {
    let texture = Texture::detailed(5);
    let n = 96;
    let truth = Affine::from_similarity(1.015, 2f64.to_radians(), 1.7, -2.2);
    let reference = texture.reference(n);
    let live = texture.warped(n, &truth, 0.0, 0);
    let config = EccConfig::defaults();
    let estimator = EccEstimator::new(config);
    let assess = no_probe(&config);
    let start = Affine::identity();
    let single = estimator.estimate_assessed(
        &mapped(&reference),
        &mapped(&live),
        &start,
        &assess,
        Par::Seq,
    )?;
    let shifted = |p: &Plane| mapped(&photometric(p, 1.0, 0.37, 1.0));
    let pooled = estimator.estimate_assessed_channels(
        &[mapped(&reference), shifted(&reference)],
        &[mapped(&live), shifted(&live)],
        None,
        &start,
        &assess,
        Par::Seq,
    )?;
    let half = f64::from(n) / 2.0;
    assert!(
        corner_error(&single.affine, &truth, half) < 0.05,
        "{single:?}"
    );
    let d = corner_error(&pooled.affine, &single.affine, half);
    assert!(
        d < 1e-3,
        "pooled {:?} single {:?} ({d})",
        pooled.affine,
        single.affine
    );
    assert!((pooled.confidence - single.confidence).abs() < 1e-4);
    Ok(())
}

fn orientation(plane: &Plane) -> Result<[Mapped; 2], MotionError> {
    GradientOrientation::defaults()
        .channels(plane)
        .map_err(|source| MotionError::Transform {
            which: "test",
            source,
        })
}

/// Orientation ECC from the identity across a contrast inversion (the
/// doubled angle does not see the sign of an edge).
#[test]
fn orientation_recovers_a_warp_across_an_inversion() -> Result<(), MotionError> {
    let texture = Texture::detailed(3);
    let n = 128;
    let truth = Affine::from_similarity(1.02, 3f64.to_radians(), 2.3, -1.6);
    let reference = texture.reference(n);
    let live = photometric(&texture.warped(n, &truth, 0.005, 2), -1.5, 1.8, 1.0);
    let config = EccConfig::defaults();
    let estimate = EccEstimator::new(config).estimate_assessed_channels(
        &orientation(&reference)?,
        &orientation(&live)?,
        Some([0, 1]),
        &Affine::identity(),
        &no_probe(&config),
        Par::Seq,
    )?;
    let error = corner_error(&estimate.affine, &truth, f64::from(n) / 2.0);
    assert!(error < 0.1, "{error} px: {estimate:?}");
    assert_eq!(estimate.status, Status::Ok, "{estimate:?}");
    assert!(estimate.covariance.iter().flatten().all(|v| v.is_finite()));
    Ok(())
}

/// From a start 2° off 45° and 90° (a global stage's), orientation ECC
/// converges with the `−2θ` remix. Without it the live pair is turned by
/// `2θ` against the reference's, and the pooled `ρ` is `cos 2θ` at the true
/// warp: 0 at 45° (ECC fails), −1 at 90°, which only the sign-invariant
/// criterion absorbs (with `sign_invariant` off only the remix gives a
/// positive `ρ`). The pair named the other way round turns by `+2θ`, i.e.
/// `4θ` off: at 45° a negation, flagged with `sign_invariant` off.
#[test]
fn orientation_under_large_rotations_needs_the_remix() -> Result<(), MotionError> {
    let texture = Texture::detailed(9);
    let n = 128;
    let half = f64::from(n) / 2.0;
    let config = EccConfig::defaults();
    let estimator = EccEstimator::new(config);
    let assess = no_probe(&config);
    for degrees in [90.0_f64, 45.0] {
        let truth = Affine::from_similarity(1.0, degrees.to_radians(), 1.4, -0.8);
        let start = Affine::from_similarity(1.01, (degrees - 2.0).to_radians(), 0.4, 0.3);
        let reference = texture.reference(n);
        let live = texture.warped(n, &truth, 0.005, 4);
        let (rc, lc) = (orientation(&reference)?, orientation(&live)?);
        let run = |remix| {
            estimator.estimate_assessed_channels(&rc, &lc, remix, &start, &assess, Par::Seq)
        };
        let remixed = run(Some([0, 1]))?;
        let error = corner_error(&remixed.affine, &truth, half);
        assert!(error < 0.1, "{degrees}° remixed: {error} px {remixed:?}");
        assert_eq!(remixed.status, Status::Ok);
        let signed = EccEstimator::new(EccConfig {
            sign_invariant: false,
            ..config
        });
        let run_signed =
            |remix| signed.estimate_assessed_channels(&rc, &lc, remix, &start, &assess, Par::Seq);
        let wrong = if degrees == 45.0 {
            vec![
                ("plain", run(None)),
                ("swapped, signed", run_signed(Some([1, 0]))),
            ]
        } else {
            let remixed = run_signed(Some([0, 1]))?;
            let error = corner_error(&remixed.affine, &truth, half);
            assert!(
                error < 0.1,
                "{degrees}° remixed, signed: {error} px {remixed:?}"
            );
            assert_eq!(remixed.status, Status::Ok);
            vec![("plain, signed", run_signed(None))]
        };
        for (what, result) in wrong {
            if let Ok(e) = result {
                let error = corner_error(&e.affine, &truth, half);
                assert!(
                    error > 0.5 || !e.status.is_ok(),
                    "{degrees}° {what}: {error} px with status {:?}",
                    e.status
                );
            }
        }
    }
    Ok(())
}

#[test]
fn bad_channel_sets_are_errors() {
    let p = mapped(&Plane::new(32, 32));
    let small = mapped(&Plane::new(16, 32));
    let e = EccEstimator::default();
    let a = AssessConfig::for_ecc(&e.config);
    let i = Affine::identity();
    let run = |r: &[Mapped], l: &[Mapped], remix| {
        e.estimate_assessed_channels(r, l, remix, &i, &a, Par::Seq)
    };
    assert!(matches!(
        run(&[], &[], None),
        Err(MotionError::InvalidParameter { .. })
    ));
    assert!(matches!(
        run(std::slice::from_ref(&p), &[p.clone(), p.clone()], None),
        Err(MotionError::InvalidParameter { .. })
    ));
    assert!(matches!(
        run(
            &[p.clone(), p.clone()],
            &[p.clone(), p.clone()],
            Some([0, 0])
        ),
        Err(MotionError::InvalidParameter { .. })
    ));
    assert!(matches!(
        run(
            &[p.clone(), p.clone()],
            &[p.clone(), p.clone()],
            Some([0, 2])
        ),
        Err(MotionError::InvalidParameter { .. })
    ));
    assert!(matches!(
        run(&[p.clone(), small.clone()], &[p.clone(), small], None),
        Err(MotionError::SizeMismatch { .. })
    ));
    let five = vec![p.clone(); 5];
    assert!(matches!(
        run(&five, &five, None),
        Err(MotionError::InvalidParameter { .. })
    ));
}
