//! `AlignerSpec`: serde round trips, partial and old-style input, the
//! field named by `validate`, and every estimator built.

use entropy_flow::LkConfig;
use entropy_image::{Block, DEFAULT_HISTOGRAM_BINS, Par, plane_from_vec};
use motion_model::{
    AffineFitConfig, AlignerSpec, DirectConfig, EccConfig, EccModel, EccPlane, EntropyModelKind,
    EstimatorKind, FeatureConfig, FeatureStage, GlobalMode, IntensityRefine, ModelKind,
    MotionError, RetransformConfig, TransformKind,
};

/// A spec with every field away from its default.
fn unusual() -> AlignerSpec {
    AlignerSpec {
        transform: TransformKind::Iei,
        entropy_model: EntropyModelKind::Histogram,
        histogram_bins: 24,
        threshold: 0.05,
        contrast_floor: 0.3,
        entropy_block: Block::square_strided(7, 2),
        contrast_block: Block {
            size: [3, 5],
            stride: [1, 2],
        },
        estimator: EstimatorKind::Retransform,
        inner_estimator: EstimatorKind::PyramidLk,
        motion_model: ModelKind::Similarity,
        lk: LkConfig {
            window_radius: 3,
            window_sigma: 1.5,
            min_eigenvalue: 1e-5,
            ..LkConfig::default()
        },
        fit: AffineFitConfig {
            mad_k: 2.5,
            ..AffineFitConfig::paper_defaults()
        },
        direct: DirectConfig {
            robust_k: Some(2.0),
            max_iterations: 12,
            ..DirectConfig::defaults()
        },
        retransform: RetransformConfig {
            max_rounds: 5,
            ..RetransformConfig::defaults()
        },
        gradient_radius: 7,
        ecc: EccConfig {
            model: EccModel::Similarity,
            smoothing_sigma_px: Some(1.5),
            cluster_px: 0,
            ..EccConfig::defaults()
        },
        global: GlobalMode::Always,
        intensity_refine: IntensityRefine {
            enabled: false,
            levels: 3,
            max_disagreement_sigmas: 2.5,
        },
        ecc_plane: EccPlane::Orientation,
        orientation_radius: 5,
        orientation_min_zncc: 0.25,
        features: FeatureStage {
            with_prior: true,
            levels: 2,
            matcher: FeatureConfig {
                min_inliers: 12,
                ratio: 0.7,
                ..FeatureConfig::default()
            },
            ..FeatureStage::defaults()
        },
    }
}

#[test]
fn round_trips_through_toml_and_json() {
    for spec in [AlignerSpec::default(), unusual()] {
        spec.validate().unwrap();
        let text = toml::to_string(&spec).unwrap();
        let back: AlignerSpec = toml::from_str(&text).unwrap();
        assert_eq!(back, spec, "{text}");
        let json = serde_json::to_string(&spec).unwrap();
        let back: AlignerSpec = serde_json::from_str(&json).unwrap();
        assert_eq!(back, spec, "{json}");
    }
}

#[test]
fn missing_keys_are_the_library_defaults() {
    let spec: AlignerSpec = toml::from_str("").unwrap();
    assert_eq!(spec, AlignerSpec::default());
    assert_eq!(spec.lk, LkConfig::default());
    assert_eq!(spec.fit, AffineFitConfig::paper_defaults());
    assert_eq!(spec.direct, DirectConfig::defaults());
    assert_eq!(spec.retransform, RetransformConfig::defaults());
    assert_eq!(spec.histogram_bins, DEFAULT_HISTOGRAM_BINS);
    let spec: AlignerSpec = toml::from_str("[lk]\nwindow_radius = 6\n").unwrap();
    assert_eq!(
        spec.lk,
        LkConfig {
            window_radius: 6,
            ..LkConfig::default()
        }
    );
}

#[test]
fn the_old_scenario_keys_still_parse() {
    let old = "transform = \"cei\"\nmodel = \"histogram\"\nhistogram_bins = 32\n\
               contrast_floor = 0.15\nestimator = \"paper_lk\"\n";
    let spec: AlignerSpec = toml::from_str(old).unwrap();
    assert_eq!(spec.entropy_model, EntropyModelKind::Histogram);
    assert_eq!(spec.estimator, EstimatorKind::PaperLk);
    // the command line's spellings too
    let spec: AlignerSpec =
        toml::from_str("estimator = \"pyramid-lk\"\n[lk]\npoints = \"nonzero\"\n").unwrap();
    assert_eq!(spec.estimator, EstimatorKind::PyramidLk);
    assert_eq!(
        spec.lk.points,
        entropy_flow::PointSelection::NonZeroReference
    );
}

#[test]
fn unknown_keys_are_errors() {
    for text in [
        "estimater = \"direct\"\n",
        "[direct]\nmax_iteration = 3\n",
        "[lk]\nradius = 3\n",
        "entropy_block = { size = [9, 9], stride = [1, 1], overlap = 2 }\n",
    ] {
        let error = toml::from_str::<AlignerSpec>(text).unwrap_err();
        assert!(
            error.to_string().contains("unknown field"),
            "{text}: {error}"
        );
    }
}

fn field_of(spec: &AlignerSpec) -> (String, String) {
    match spec.validate() {
        Err(MotionError::InvalidSpec { field, value, .. }) => (field, value),
        other => panic!("{spec:?}: {other:?}"),
    }
}

#[test]
fn validate_names_the_bad_field() {
    let d = AlignerSpec::default;
    let cases: Vec<(AlignerSpec, &str, &str)> = vec![
        (
            AlignerSpec {
                intensity_refine: IntensityRefine {
                    levels: 0,
                    ..IntensityRefine::defaults()
                },
                ..d()
            },
            "intensity_refine.levels",
            "0",
        ),
        (
            AlignerSpec {
                intensity_refine: IntensityRefine {
                    max_disagreement_sigmas: f64::NAN,
                    ..IntensityRefine::defaults()
                },
                ..d()
            },
            "intensity_refine.max_disagreement_sigmas",
            "NaN",
        ),
        (
            AlignerSpec {
                histogram_bins: 1,
                ..d()
            },
            "histogram_bins",
            "1",
        ),
        (
            AlignerSpec {
                orientation_radius: 0,
                ..d()
            },
            "orientation_radius",
            "0",
        ),
        (
            AlignerSpec {
                orientation_min_zncc: 1.5,
                ..d()
            },
            "orientation_min_zncc",
            "1.5",
        ),
        (
            AlignerSpec {
                threshold: 1.5,
                ..d()
            },
            "threshold",
            "1.5",
        ),
        (
            AlignerSpec {
                contrast_floor: -0.1,
                ..d()
            },
            "contrast_floor",
            "-0.1",
        ),
        (
            AlignerSpec {
                entropy_block: Block::square(1),
                ..d()
            },
            "entropy_block.size",
            "1",
        ),
        (
            AlignerSpec {
                contrast_block: Block::square_strided(5, 6),
                ..d()
            },
            "contrast_block.stride",
            "6",
        ),
        (
            AlignerSpec {
                lk: LkConfig {
                    window_sigma: -0.5,
                    ..LkConfig::default()
                },
                ..d()
            },
            "lk.window_sigma",
            "-0.5",
        ),
        (
            AlignerSpec {
                fit: AffineFitConfig {
                    mad_k: 0.0,
                    ..AffineFitConfig::paper_defaults()
                },
                ..d()
            },
            "fit.mad_k",
            "0",
        ),
        (
            AlignerSpec {
                direct: DirectConfig {
                    max_iterations: 0,
                    ..DirectConfig::defaults()
                },
                ..d()
            },
            "direct.max_iterations",
            "0",
        ),
        (
            AlignerSpec {
                direct: DirectConfig {
                    levels: 40,
                    ..DirectConfig::defaults()
                },
                ..d()
            },
            "direct.levels",
            "40",
        ),
        (
            AlignerSpec {
                retransform: RetransformConfig {
                    tolerance_px: f64::INFINITY,
                    ..RetransformConfig::defaults()
                },
                ..d()
            },
            "retransform.tolerance_px",
            "inf",
        ),
        (
            AlignerSpec {
                motion_model: ModelKind::Similarity,
                ..d()
            },
            "motion_model",
            "similarity",
        ),
        (
            AlignerSpec {
                estimator: EstimatorKind::Retransform,
                inner_estimator: EstimatorKind::Retransform,
                ..d()
            },
            "inner_estimator",
            "retransform",
        ),
    ];
    for (spec, field, value) in cases {
        assert_eq!(field_of(&spec), (field.to_string(), value.to_string()));
        let message = spec
            .build()
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(message.contains(field), "{message}");
    }
}

#[test]
fn every_estimator_builds_and_measures_a_shift() {
    let n = 96u32;
    let texture = |x: f64, y: f64| {
        0.5 + 0.2 * (0.31 * x + 0.17 * y).sin() + 0.15 * (0.23 * y - 0.41 * x + 1.0).sin()
    };
    let sample = |dx: f64| {
        let data = (0..n * n)
            .map(|k| texture(f64::from(k % n) - dx, f64::from(k / n)) as f32)
            .collect();
        plane_from_vec(n, n, data).unwrap()
    };
    let (reference, live) = (sample(0.0), sample(1.0));
    for estimator in [
        EstimatorKind::PaperLk,
        EstimatorKind::PyramidLk,
        EstimatorKind::Direct,
        EstimatorKind::Retransform,
        EstimatorKind::Ecc,
    ] {
        for inner in [EstimatorKind::Direct, EstimatorKind::PyramidLk] {
            let spec = AlignerSpec {
                transform: TransformKind::Identity,
                estimator,
                inner_estimator: inner,
                ..AlignerSpec::default()
            };
            let estimate = spec
                .build()
                .unwrap()
                .align(&reference, &live, Par::Seq)
                .unwrap();
            let (tx, _) = estimate.affine.translation();
            assert!((tx - 1.0).abs() < 0.2, "{estimator:?}/{inner:?}: {tx}");
        }
    }
    // the opt-in orientation plane of the ECC stage
    let spec = AlignerSpec {
        ecc_plane: EccPlane::Orientation,
        ..AlignerSpec::default()
    };
    let estimate = spec
        .build()
        .unwrap()
        .align(&reference, &live, Par::Seq)
        .unwrap();
    let (tx, _) = estimate.affine.translation();
    assert!((tx - 1.0).abs() < 0.05, "orientation: {tx}");
    let parsed: AlignerSpec = toml::from_str("ecc_plane = \"orientation\"").unwrap();
    assert_eq!(parsed, spec);
    // a default spec serialises without the new keys
    let text = toml::to_string(&AlignerSpec::default()).unwrap();
    assert!(
        !text.contains("orientation") && !text.contains("ecc_plane"),
        "{text}"
    );
    // the flow estimator of paper_lk is the paper's single step
    let paper = AlignerSpec {
        estimator: EstimatorKind::PaperLk,
        ..AlignerSpec::default()
    };
    assert_eq!(*paper.flow().unwrap().config(), LkConfig::paper());
}

#[test]
fn a_transform_error_names_the_image() {
    let small = plane_from_vec(8, 8, vec![0.5; 64]).unwrap();
    let values: Vec<f32> = (0..1024).map(|k| (k % 7) as f32).collect();
    let large = plane_from_vec(32, 32, values.clone()).unwrap();
    // CEI: its blocks do not fit an 8×8 image
    let aligner = AlignerSpec::paper().build().unwrap();
    // sizes are checked first, so give both the same small size
    match aligner.align(&small, &small, Par::Seq) {
        Err(MotionError::Transform { which, .. }) => assert_eq!(which, "reference"),
        other => panic!("{other:?}"),
    }
    let mut with_nan = values;
    with_nan[3 * 32 + 3] = f32::NAN;
    let nan = plane_from_vec(32, 32, with_nan).unwrap();
    match aligner.align(&large, &nan, Par::Seq) {
        Err(MotionError::Transform { which, .. }) => assert_eq!(which, "live"),
        other => panic!("{other:?}"),
    }
}
