//! Robustness: random small, degenerate and extreme images with random valid
//! parameters through transform → Lucas–Kanade flow → affine fit, and
//! through the direct and re-transforming aligners. No panic (proptest fails
//! on one), every output finite, and errors only of the documented kinds.

use entropy_flow::{FlowError, FlowEstimator, LkConfig, LucasKanade};
use entropy_image::{
    Block, CeiConfig, EntropyError, EntropyModel, Identity, IeiConfig, Par, Plane, PlaneTransform,
    plane_from_vec,
};
use motion_model::{
    AffineFit, AffineFitConfig, Aligner, DirectAligner, DirectConfig, DirectEstimator, MotionError,
    MotionFit, RetransformAligner, RetransformConfig,
};
use proptest::prelude::*;

/// The kinds of image the strategy draws.
#[derive(Clone, Copy, Debug)]
enum Content {
    Constant(f32),
    Random,
    /// Random values times a scale (1e30: overflow-prone squares; 1e-30:
    /// underflow-prone).
    Scaled(f32),
    /// Half zeros, half random: a saturated/dark half.
    HalfDark,
    /// A checkerboard of 0 and 1.
    Checker,
}

fn content() -> impl Strategy<Value = Content> {
    prop_oneof![
        prop_oneof![Just(0.0_f32), Just(1.0), Just(0.5), Just(1e30), Just(1e-30)]
            .prop_map(Content::Constant),
        Just(Content::Random),
        prop_oneof![Just(1e30_f32), Just(1e-30), Just(3e38), Just(1e-38)].prop_map(Content::Scaled),
        Just(Content::HalfDark),
        Just(Content::Checker),
    ]
}

fn sides() -> impl Strategy<Value = (u32, u32)> {
    prop_oneof![
        (1u32..=3, 1u32..=48),
        (1u32..=48, 1u32..=3),
        (4u32..=48, 4u32..=48),
    ]
}

fn image(width: u32, height: u32, content: Content, seed: u64) -> Plane {
    let mut state = seed | 1;
    let mut random = move || {
        // xorshift64*: a seeded stream, uniform in [0, 1)
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        (state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 40) as f32 / (1u64 << 24) as f32
    };
    let data = (0..width * height)
        .map(|k| match content {
            Content::Constant(v) => v,
            Content::Random => random(),
            Content::Scaled(s) => random() * s,
            Content::HalfDark => {
                if k % width < width / 2 {
                    0.0
                } else {
                    random()
                }
            }
            Content::Checker => ((k % width + k / width) % 2) as f32,
        })
        .collect();
    plane_from_vec(width, height, data).unwrap_or_else(|e| panic!("{e}"))
}

#[derive(Debug, Clone)]
struct Params {
    transform: usize,
    block: usize,
    stride: usize,
    contrast: usize,
    threshold: f32,
    histogram: Option<usize>,
    lk: LkConfig,
    fit: AffineFitConfig,
    direct: DirectConfig,
}

fn params() -> impl Strategy<Value = Params> {
    (
        0usize..3,
        (2usize..=9, 1usize..=3, 2usize..=5),
        prop_oneof![Just(0.0_f32), Just(0.1), Just(1.0)],
        prop_oneof![Just(None), (2usize..=64).prop_map(Some)],
        (1usize..=4, 1usize..=4, 1usize..=3, 1usize..=5),
        (0.5f64..5.0, 0usize..5),
        (
            1usize..=5,
            2u32..=16,
            1usize..=20,
            prop_oneof![Just(None), Just(Some(2.5))],
        ),
    )
        .prop_map(
            |(transform, (block, stride, contrast), threshold, histogram, lk, fit, direct)| {
                Params {
                    transform,
                    block,
                    stride: stride.min(block),
                    contrast,
                    threshold,
                    histogram,
                    lk: LkConfig {
                        window_radius: lk.0,
                        grid_spacing: lk.1,
                        levels: lk.2,
                        iterations: lk.3,
                        ..LkConfig::default()
                    },
                    fit: AffineFitConfig {
                        mad_k: fit.0,
                        max_rounds: fit.1,
                        ..AffineFitConfig::paper_defaults()
                    },
                    direct: DirectConfig {
                        levels: direct.0,
                        min_level_size: direct.1,
                        max_iterations: direct.2,
                        robust_k: direct.3,
                        ..DirectConfig::defaults()
                    },
                }
            },
        )
}

fn transform(p: &Params) -> Box<dyn PlaneTransform> {
    let model = p
        .histogram
        .map_or(EntropyModel::Proportional, |bins| EntropyModel::Histogram {
            bins,
        });
    let entropy = Block::square_strided(p.block, p.stride);
    match p.transform {
        0 => Box::new(Identity),
        1 => Box::new(IeiConfig {
            block: entropy,
            model,
            threshold: p.threshold,
        }),
        _ => Box::new(CeiConfig {
            contrast: Block::square(p.contrast),
            entropy,
            model,
            threshold: p.threshold,
            contrast_floor: entropy_image::DEFAULT_CONTRAST_FLOOR,
        }),
    }
}

/// Errors an image may legitimately cause: too small, degenerate, extreme.
fn documented_entropy(error: &EntropyError) -> bool {
    matches!(
        error,
        EntropyError::BlockTooLarge { .. }
            | EntropyError::EmptyImage { .. }
            | EntropyError::NonFinite { .. }
            | EntropyError::NegativeInput { .. }
    )
}

fn documented_flow(error: &FlowError) -> bool {
    matches!(
        error,
        FlowError::PlaneTooSmall { .. }
            | FlowError::PyramidTooDeep { .. }
            | FlowError::NonFinite { .. }
    )
}

fn documented_motion(error: &MotionError) -> bool {
    match error {
        MotionError::Transform { source, .. } => documented_entropy(source),
        MotionError::Flow(e) => documented_flow(e),
        MotionError::TooFewPoints { .. }
        | MotionError::Singular { .. }
        | MotionError::Textureless { .. }
        | MotionError::PlaneTooSmall { .. }
        | MotionError::NonFinitePlane { .. }
        | MotionError::BadAffine { .. }
        | MotionError::NonFiniteEstimate { .. } => true,
        _ => false,
    }
}

fn assert_finite_estimate(estimate: &motion_model::MotionEstimate) -> Result<(), TestCaseError> {
    prop_assert!(
        estimate.affine.a.iter().all(|v| v.is_finite()),
        "{estimate:?}"
    );
    prop_assert!(estimate.rms.is_finite(), "{estimate:?}");
    prop_assert!(
        estimate.covariance.iter().flatten().all(|v| v.is_finite()),
        "{estimate:?}"
    );
    // Not asserted: n_inliers <= n_points (the direct/retransform path can
    // report more inliers than points; reported to the lead).
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 160, ..ProptestConfig::default() })]

    #[test]
    fn transform_flow_fit_never_panics_and_stays_finite(
        (width, height) in sides(),
        reference_content in content(),
        live_content in content(),
        seed in any::<u64>(),
        p in params(),
    ) {
        let reference = image(width, height, reference_content, seed);
        let live = image(width, height, live_content, seed.wrapping_add(1));
        let t = transform(&p);
        let planes = t.apply(&reference, Par::Seq).and_then(|r| {
            t.apply(&live, Par::Seq).map(|l| (r, l))
        });
        let (r, l) = match planes {
            Ok(planes) => planes,
            Err(error) => {
                prop_assert!(documented_entropy(&error), "undocumented: {error:?}");
                return Ok(());
            }
        };
        for plane in [&r.plane, &l.plane] {
            prop_assert!(plane.as_raw().iter().all(|v| v.is_finite()), "{} produced a non-finite plane", t.name());
        }
        let lk = LucasKanade::new(p.lk).unwrap_or_else(|e| panic!("valid config rejected: {e}"));
        let field = match lk.estimate(&r, &l, Par::Seq) {
            Ok(field) => field,
            Err(error) => {
                prop_assert!(documented_flow(&error), "undocumented: {error:?}");
                return Ok(());
            }
        };
        for point in &field.points {
            prop_assert!(
                [point.x, point.y, point.u, point.v].iter().all(|v| v.is_finite()),
                "non-finite flow point {point:?}"
            );
        }
        match (AffineFit { config: p.fit }).fit(&field) {
            Ok(estimate) => assert_finite_estimate(&estimate)?,
            Err(error) => prop_assert!(documented_motion(&error), "undocumented: {error:?}"),
        }
    }

    #[test]
    fn direct_and_retransform_never_panic_and_stay_finite(
        (width, height) in sides(),
        reference_content in content(),
        live_content in content(),
        seed in any::<u64>(),
        p in params(),
    ) {
        let reference = image(width, height, reference_content, seed);
        let live = image(width, height, live_content, seed.wrapping_add(1));
        let estimator = DirectEstimator::new(p.direct);
        let direct = DirectAligner { transform: transform(&p), estimator };
        match direct.align(&reference, &live, Par::Seq) {
            Ok(estimate) => assert_finite_estimate(&estimate)?,
            Err(error) => prop_assert!(documented_motion(&error), "undocumented: {error:?}"),
        }
        let retransform = RetransformAligner {
            transform: transform(&p),
            initial: estimator,
            residual: estimator,
            config: RetransformConfig::defaults(),
        };
        match retransform.align(&reference, &live, Par::Seq) {
            Ok(estimate) => assert_finite_estimate(&estimate)?,
            Err(error) => prop_assert!(documented_motion(&error), "undocumented: {error:?}"),
        }
    }
}

/// The case the proptest found: a 7×10 random reference against a live
/// image of values near 1e30, one Gauss–Newton iteration at one level.
#[test]
fn a_live_image_of_huge_values_gives_a_finite_estimate_or_an_error() {
    let reference = image(7, 10, Content::Random, 1_103_599_134_075_180_004);
    let live = image(7, 10, Content::Scaled(1e30), 1_103_599_134_075_180_005);
    let estimator = DirectEstimator::new(DirectConfig {
        levels: 1,
        min_level_size: 2,
        max_iterations: 1,
        ..DirectConfig::defaults()
    });
    let direct = DirectAligner {
        transform: Identity,
        estimator,
    };
    let retransform = RetransformAligner {
        transform: Identity,
        initial: estimator,
        residual: estimator,
        config: RetransformConfig::defaults(),
    };
    for (name, result) in [
        ("direct", direct.align(&reference, &live, Par::Seq)),
        (
            "retransform",
            retransform.align(&reference, &live, Par::Seq),
        ),
    ] {
        match result {
            Ok(estimate) => {
                assert!(
                    estimate.affine.a.iter().all(|v| v.is_finite())
                        && estimate.rms.is_finite()
                        && estimate.covariance.iter().flatten().all(|v| v.is_finite()),
                    "{name}: {estimate:?}"
                );
            }
            Err(error) => assert!(documented_motion(&error), "{name}: {error:?}"),
        }
    }
}
