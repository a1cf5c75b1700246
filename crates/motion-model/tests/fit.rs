//! The flow fits: exactness, outlier rejection, typed errors.

use entropy_flow::{FlowField, FlowPoint, InvalidReason, PointStatus};
use motion_model::{
    Affine, AffineFit, AffineFitConfig, ModelKind, MotionError, MotionFit, SimilarityFit,
};
use proptest::prelude::*;

use test_kit::SplitMix64;

const N: u32 = 256;

/// Flow points on a grid with the flow of `affine`, as f32.
fn grid_flow(affine: &Affine, spacing: u32) -> FlowField {
    let c = (f64::from(N) - 1.0) / 2.0;
    let mut points = Vec::new();
    for y in (4..N - 4).step_by(spacing as usize) {
        for x in (4..N - 4).step_by(spacing as usize) {
            let (u, v) = affine.flow_at(f64::from(x) - c, f64::from(y) - c);
            points.push(FlowPoint {
                x: x as f32,
                y: y as f32,
                u: u as f32,
                v: v as f32,
                status: PointStatus::Valid,
            });
        }
    }
    FlowField {
        source_size: [N, N],
        points,
    }
}

/// Dyadic parameters (k / 2^14), so the flow at integer-or-half pixels is exact in f32.
fn dyadic_affine() -> impl Strategy<Value = Affine> {
    proptest::array::uniform6(-800i32..800).prop_map(|k| {
        let mut a = [0.0; 6];
        for (ai, ki) in a.iter_mut().zip(k) {
            *ai = f64::from(ki) / 16384.0;
        }
        // translations larger
        a[2] *= 64.0;
        a[5] *= 64.0;
        Affine { a }
    })
}

fn max_diff(a: &Affine, b: &Affine) -> f64 {
    a.a.iter()
        .zip(&b.a)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    #[test]
    fn exact_affine_flow_is_fitted_exactly(truth in dyadic_affine(), spacing in 8u32..24) {
        let flow = grid_flow(&truth, spacing);
        let fit = AffineFit::paper_defaults().fit(&flow).unwrap();
        prop_assert!(max_diff(&fit.affine, &truth) < 1e-9, "{:?} vs {:?}", fit.affine, truth);
        prop_assert_eq!(fit.n_inliers, flow.points.len());
        prop_assert!(fit.rms < 1e-9);
        prop_assert_eq!(fit.model, ModelKind::Affine);
    }

    #[test]
    fn exact_similarity_flow_is_fitted_exactly(
        scale in 0.9f64..1.1, angle in -0.1f64..0.1, tx in -20.0f64..20.0, ty in -20.0f64..20.0,
    ) {
        let truth = Affine::from_similarity(scale, angle, tx, ty);
        let flow = grid_flow(&truth, 12);
        let fit = SimilarityFit::paper_defaults().fit(&flow).unwrap();
        // flow stored in f32: ~1e-6 px
        prop_assert!(max_diff(&fit.affine, &truth) < 1e-5);
        prop_assert!((fit.affine.similarity_scale() - scale).abs() < 1e-7);
        prop_assert_eq!(fit.model, ModelKind::Similarity);
        // the affine fit agrees on a similarity flow
        let affine = AffineFit::paper_defaults().fit(&flow).unwrap();
        prop_assert!(max_diff(&affine.affine, &fit.affine) < 1e-5);
    }

    #[test]
    fn thirty_percent_gross_outliers_are_rejected(truth in dyadic_affine(), seed in any::<u64>()) {
        let mut flow = grid_flow(&truth, 8);
        let mut rng = SplitMix64(seed);
        // small noise on every point, gross errors on 30 %
        let mut outliers = 0;
        for p in &mut flow.points {
            p.u += (0.02 * rng.normal()) as f32;
            p.v += (0.02 * rng.normal()) as f32;
            if rng.uniform() < 0.3 {
                p.u += rng.range(-15.0, 15.0) as f32;
                p.v += rng.range(-15.0, 15.0) as f32;
                outliers += 1;
            }
        }
        let plain = AffineFit { config: AffineFitConfig { max_rounds: 0, ..AffineFitConfig::paper_defaults() } }
            .fit(&flow).unwrap();
        let robust = AffineFit::paper_defaults().fit(&flow).unwrap();
        let (tx, ty) = robust.affine.translation();
        let (ux, uy) = truth.translation();
        prop_assert!((tx - ux).hypot(ty - uy) < 0.02, "translation {tx},{ty} vs {ux},{uy}");
        prop_assert!((robust.affine.scale() - truth.scale()).abs() < 2e-4);
        prop_assert!(robust.n_inliers <= flow.points.len() - outliers + 20);
        prop_assert!(robust.n_inliers >= (flow.points.len() - outliers) * 9 / 10);
        // and the plain least-squares fit is visibly worse
        prop_assert!(max_diff(&plain.affine, &truth) > max_diff(&robust.affine, &truth));
    }
}

#[test]
fn invalid_points_are_ignored() {
    let truth = Affine {
        a: [0.01, 0.0, 3.0, 0.0, 0.01, -2.0],
    };
    let mut flow = grid_flow(&truth, 16);
    for p in flow.points.iter_mut().step_by(3) {
        p.u = 1000.0;
        p.status = PointStatus::Invalid(InvalidReason::OutOfBounds);
    }
    let fit = AffineFit::paper_defaults().fit(&flow).unwrap();
    assert!(max_diff(&fit.affine, &truth) < 1e-6);
    assert_eq!(fit.n_points, flow.n_valid());
}

#[test]
fn covariance_matches_the_scatter_of_repeated_fits() {
    // σ = 0.1 px per component; compare the reported variance of a3 with the
    // empirical variance over many noisy fits
    let truth = Affine {
        a: [0.02, -0.01, 4.0, 0.01, -0.03, -6.0],
    };
    let mut rng = SplitMix64(7);
    let mut a3 = Vec::new();
    let mut reported = 0.0;
    for _ in 0..200 {
        let mut flow = grid_flow(&truth, 16);
        for p in &mut flow.points {
            p.u += (0.1 * rng.normal()) as f32;
            p.v += (0.1 * rng.normal()) as f32;
        }
        let fit = AffineFit {
            config: AffineFitConfig {
                max_rounds: 0,
                ..AffineFitConfig::paper_defaults()
            },
        }
        .fit(&flow)
        .unwrap();
        a3.push(fit.affine.a[2]);
        reported += fit.covariance[2][2] / 200.0;
    }
    let mean = a3.iter().sum::<f64>() / a3.len() as f64;
    let var = a3.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (a3.len() - 1) as f64;
    assert!(
        (var / reported - 1.0).abs() < 0.3,
        "empirical {var} reported {reported}"
    );
}

#[test]
fn too_few_points_is_a_typed_error() {
    let mut flow = grid_flow(&Affine::identity(), 16);
    flow.points.truncate(2);
    assert!(matches!(
        AffineFit::paper_defaults().fit(&flow),
        Err(MotionError::TooFewPoints {
            found: 2,
            needed: 3,
            ..
        })
    ));
    flow.points.truncate(1);
    assert!(matches!(
        SimilarityFit::paper_defaults().fit(&flow),
        Err(MotionError::TooFewPoints {
            found: 1,
            needed: 2,
            ..
        })
    ));
}

#[test]
fn collinear_points_are_singular() {
    let mut flow = grid_flow(&Affine::identity(), 8);
    flow.points.retain(|p| p.y == 100.0);
    assert!(flow.points.len() > 10);
    match AffineFit::paper_defaults().fit(&flow) {
        Err(MotionError::Singular { condition, .. }) => assert!(condition > 1e12),
        other => panic!("expected Singular, got {other:?}"),
    }
}

#[test]
fn non_finite_flow_is_a_typed_error() {
    let mut flow = grid_flow(&Affine::identity(), 16);
    flow.points[5].v = f32::NAN;
    assert!(matches!(
        AffineFit::paper_defaults().fit(&flow),
        Err(MotionError::NonFiniteFlow { index: 5, .. })
    ));
}

#[test]
fn bad_config_is_a_typed_error() {
    let flow = grid_flow(&Affine::identity(), 16);
    let fit = AffineFit {
        config: AffineFitConfig {
            mad_k: -1.0,
            ..AffineFitConfig::paper_defaults()
        },
    };
    assert!(matches!(
        fit.fit(&flow),
        Err(MotionError::InvalidParameter { name: "mad_k", .. })
    ));
}
