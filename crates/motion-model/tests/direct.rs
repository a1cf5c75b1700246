//! The direct estimator and the aligners on analytic texture pairs.

// Test helpers may unwrap (clippy.toml allows it only inside #[test] fns).
#![allow(clippy::unwrap_used)]

use entropy_image::{Identity, Mapped, Par, PixelMap, Plane, PlaneTransform, plane_from_vec};
use motion_model::{
    Affine, Aligner, DirectAligner, DirectConfig, DirectEstimator, MotionError, RetransformAligner,
    RetransformConfig,
};

mod common;
use common::{AffineTexture, errors};
use test_kit::{Texture, photometric};

const N: u32 = 128;

fn mapped(p: &Plane) -> Mapped {
    Identity.apply(p, Par::Seq).unwrap()
}

fn direct() -> DirectEstimator {
    DirectEstimator::default()
}

fn check(truth: Affine, tol_px: f64, tol_scale: f64) {
    let tex = Texture::detailed(11);
    let r = tex.reference(N);
    let l = tex.warped(N, &truth, 0.0, 1);
    let est = direct()
        .estimate(&mapped(&r), &mapped(&l), Par::Seq)
        .unwrap();
    let (dt, ds) = errors(&est.affine, &truth);
    assert!(
        dt < tol_px && ds < tol_scale,
        "truth {truth:?} est {:?}: {dt} px {ds}",
        est.affine
    );
}

#[test]
fn translation_is_recovered() {
    check(
        Affine {
            a: [0.0, 0.0, 20.0, 0.0, 0.0, -16.0],
        },
        0.02,
        2e-4,
    );
}

#[test]
fn zoom_is_recovered() {
    check(Affine::from_similarity(1.06, 0.0, 0.0, 0.0), 0.02, 2e-4);
    check(Affine::from_similarity(0.94, 0.0, 0.0, 0.0), 0.02, 2e-4);
}

#[test]
fn small_rotation_is_recovered() {
    let truth = Affine::from_similarity(1.0, 0.03, 0.0, 0.0);
    check(truth, 0.02, 2e-4);
}

#[test]
fn zoom_rotation_and_translation_are_recovered() {
    check(Affine::from_similarity(1.05, -0.02, -6.4, 4.2), 0.02, 2e-4);
}

#[test]
fn pyramid_converges_where_one_level_does_not() {
    // (with the adaptive step gain a single level converges from (14, −11)
    // on this smooth texture; (20, −16) is beyond it, and within the
    // pyramid's reach)
    let tex = Texture::detailed(5);
    let truth = Affine {
        a: [0.0, 0.0, 20.0, 0.0, 0.0, -16.0],
    };
    let r = mapped(&tex.reference(N));
    let l = mapped(&tex.warped(N, &truth, 0.0, 1));
    let pyramid = direct().estimate(&r, &l, Par::Seq).unwrap();
    assert!(errors(&pyramid.affine, &truth).0 < 0.02);
    let single = DirectEstimator::new(DirectConfig {
        levels: 1,
        ..DirectConfig::defaults()
    });
    // An error is as good a failure to converge as a wrong answer.
    if let Ok(e) = single.estimate(&r, &l, Par::Seq) {
        assert!(
            errors(&e.affine, &truth).0 > 1.0,
            "one level should not converge: {:?}",
            e.affine
        );
    }
}

#[test]
fn sequential_and_parallel_paths_agree() {
    let tex = Texture::detailed(3);
    let truth = Affine::from_similarity(1.03, 0.01, 2.0, -3.0);
    let r = mapped(&tex.reference(N));
    let l = mapped(&tex.warped(N, &truth, 0.01, 9));
    let a = direct().estimate(&r, &l, Par::Seq).unwrap();
    let b = direct().estimate(&r, &l, Par::Rayon(2)).unwrap();
    assert_eq!(a, b);
}

#[test]
fn textureless_planes_are_a_typed_error() {
    let flat = plane_from_vec(64, 64, vec![0.5; 64 * 64]).unwrap();
    let m = mapped(&flat);
    assert!(matches!(
        direct().estimate(&m, &m, Par::Seq),
        Err(MotionError::Textureless { level: 0, .. })
    ));
}

#[test]
fn mismatched_planes_are_a_typed_error() {
    let a = mapped(&plane_from_vec(64, 64, vec![0.5; 64 * 64]).unwrap());
    let b = mapped(&plane_from_vec(64, 60, vec![0.5; 64 * 60]).unwrap());
    assert!(matches!(
        direct().estimate(&a, &b, Par::Seq),
        Err(MotionError::SizeMismatch { what: "planes", .. })
    ));
    let mut c = a.clone();
    c.map = PixelMap {
        origin: [1.0, 1.0],
        ..c.map
    };
    assert!(matches!(
        direct().estimate(&a, &c, Par::Seq),
        Err(MotionError::SizeMismatch {
            what: "pixel maps",
            ..
        })
    ));
}

#[test]
fn non_finite_plane_is_a_typed_error() {
    let a = mapped(&plane_from_vec(64, 64, vec![0.5; 64 * 64]).unwrap());
    let mut data = vec![0.5; 64 * 64];
    data[2 * 64 + 3] = f32::NAN;
    let b = Mapped {
        plane: plane_from_vec(64, 64, data).unwrap(),
        map: a.map,
    };
    assert!(matches!(
        direct().estimate(&a, &b, Par::Seq),
        Err(MotionError::NonFinitePlane {
            which: "live",
            x: 3,
            y: 2
        })
    ));
}

/// A transform with a stride: keeps every second pixel from (1, 1), so the
/// map has origin 1 and step 2 — the estimate must still come out in source pixels.
struct Decimate;

impl PlaneTransform for Decimate {
    fn apply(&self, src: &Plane, _par: Par) -> Result<Mapped, entropy_image::EntropyError> {
        let (w, h) = ((src.width() - 1) / 2, (src.height() - 1) / 2);
        let plane = Plane::from_fn(w, h, |x, y| *src.get_pixel(2 * x + 1, 2 * y + 1));
        Ok(Mapped {
            plane,
            map: PixelMap {
                origin: [1.0, 1.0],
                step: [2.0, 2.0],
                source_size: [src.width(), src.height()],
            },
        })
    }
    fn name(&self) -> &'static str {
        "decimate"
    }
}

#[test]
fn pixel_maps_are_honoured() {
    let tex = Texture::splitmix(21, 30, 10.0);
    let truth = Affine::from_similarity(1.04, 0.01, 5.5, -2.25);
    let r = tex.reference(N);
    let l = tex.warped(N, &truth, 0.0, 1);
    let est = DirectAligner {
        transform: Decimate,
        estimator: direct(),
    }
    .align(&r, &l, Par::Seq)
    .unwrap();
    let (dt, ds) = errors(&est.affine, &truth);
    assert!(dt < 0.05 && ds < 5e-4, "{:?}: {dt} {ds}", est.affine);
}

#[test]
fn direct_aligner_survives_noise_and_large_offsets() {
    let tex = Texture::detailed(8);
    let n = 256;
    let truth = Affine::from_similarity(0.94, 0.0, -18.0, 17.0);
    let r = tex.warped(n, &Affine::identity(), 0.01, 2);
    let l = tex.warped(n, &truth, 0.01, 3);
    let est = DirectAligner {
        transform: Identity,
        estimator: direct(),
    }
    .align(&r, &l, Par::Seq)
    .unwrap();
    let (dt, ds) = errors(&est.affine, &truth);
    assert!(dt < 0.05 && ds < 5e-4, "{:?}: {dt} {ds}", est.affine);
}

#[test]
fn retransform_aligner_with_identity_is_exact() {
    let tex = Texture::detailed(4);
    let truth = Affine::from_similarity(1.07, 0.01, 9.0, -12.0);
    let r = tex.reference(N);
    let l = tex.warped(N, &truth, 0.0, 1);
    let aligner = RetransformAligner {
        transform: Identity,
        initial: direct(),
        residual: DirectEstimator::new(DirectConfig {
            levels: 2,
            ..DirectConfig::defaults()
        }),
        config: RetransformConfig::defaults(),
    };
    let est = aligner.align(&r, &l, Par::Seq).unwrap();
    let (dt, ds) = errors(&est.affine, &truth);
    assert!(dt < 0.02 && ds < 2e-4, "{:?}: {dt} {ds}", est.affine);
}

#[test]
fn identity_direct_estimate_stays_finite_under_a_gain_change() {
    let tex = Texture::detailed(6);
    let truth = Affine {
        a: [0.0, 0.0, 20.0, 0.0, 0.0, -16.0],
    };
    let r = tex.reference(N);
    let l = photometric(&tex.warped(N, &truth, 0.0, 1), 1.3, 0.05, 1.0);
    let est = DirectAligner {
        transform: Identity,
        estimator: direct(),
    }
    .align(&r, &l, Par::Seq)
    .unwrap();
    assert!(est.affine.is_finite());
}

#[test]
fn images_of_different_sizes_are_an_error() {
    let a = plane_from_vec(64, 64, vec![0.5; 64 * 64]).unwrap();
    let b = plane_from_vec(64, 65, vec![0.5; 64 * 65]).unwrap();
    let aligner = DirectAligner {
        transform: Identity,
        estimator: direct(),
    };
    assert!(matches!(
        aligner.align(&a, &b, Par::Seq),
        Err(MotionError::SizeMismatch { what: "images", .. })
    ));
}

#[test]
fn flow_fit_aligner_recovers_a_warp() {
    use entropy_flow::LucasKanade;
    use motion_model::{AffineFit, FlowFitAligner, SimilarityFit};
    let tex = Texture::detailed(12);
    let truth = Affine::from_similarity(1.05, 0.01, -7.0, 9.5);
    let r = tex.reference(N);
    let l = tex.warped(N, &truth, 0.0, 1);
    let affine = FlowFitAligner {
        transform: Identity,
        flow: LucasKanade::default(),
        fit: AffineFit::paper_defaults(),
    };
    let est = affine.align(&r, &l, Par::Seq).unwrap();
    let (dt, ds) = errors(&est.affine, &truth);
    assert!(dt < 0.05 && ds < 5e-4, "{:?}: {dt} {ds}", est.affine);
    let similarity = FlowFitAligner {
        transform: Identity,
        flow: LucasKanade::default(),
        fit: SimilarityFit::paper_defaults(),
    };
    let est = similarity.align(&r, &l, Par::Seq).unwrap();
    let (dt, ds) = errors(&est.affine, &truth);
    assert!(dt < 0.05 && ds < 5e-4, "{:?}: {dt} {ds}", est.affine);
}

#[test]
fn cei_direct_aligner_survives_gain_offset_and_gamma() {
    use entropy_image::CeiConfig;
    let tex = Texture::detailed(13);
    let truth = Affine::from_similarity(0.95, 0.0, 11.0, -6.0);
    let n = 192;
    let r = tex.warped(n, &Affine::identity(), 0.01, 4);
    let l = photometric(&tex.warped(n, &truth, 0.01, 5), 1.3, -0.1, 1.4);
    let cei = DirectAligner {
        transform: CeiConfig::paper(),
        estimator: direct(),
    };
    let (dt, ds) = errors(&cei.align(&r, &l, Par::Seq).unwrap().affine, &truth);
    // Gamma is not an affine change of intensity, so the CEI is not exactly
    // invariant: the scale error is ~1e-3 here (1.07e-3 with the default
    // contrast floor). On this smooth analytic pair the direct estimator on
    // raw intensities survives too (0.009 px); where it breaks is measured by
    // `cargo xtask align-eval` on rendered maps.
    assert!(dt < 0.1 && ds < 2e-3, "cei: {dt} {ds}");
}
