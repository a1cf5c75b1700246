//! A memoised transform gives the aligners' estimates bit for bit, and
//! computes each source's transform once.

// Test helpers may unwrap (clippy.toml allows it only inside #[test] fns).
#![allow(clippy::unwrap_used)]

use std::borrow::Cow;
use std::sync::Arc;

use entropy_image::{Mapped, Par, PixelMap, Plane, PlaneTransform, plane_from_vec};
use motion_model::{
    AlignerSpec, EntropyModelKind, EstimatorKind, MemoTransform, TransformKind, TransformMemo,
};

fn texture(n: u32, dx: f64, dy: f64) -> Plane {
    let data = (0..n * n)
        .map(|k| {
            let (x, y) = (f64::from(k % n) - dx, f64::from(k / n) - dy);
            (0.5 + 0.2 * (0.31 * x + 0.17 * y).sin()
                + 0.15 * (0.23 * y - 0.41 * x + 1.0).sin()
                + 0.1 * (0.53 * x + 0.37 * y + 2.0).sin()) as f32
        })
        .collect();
    plane_from_vec(n, n, data).unwrap()
}

fn specs() -> Vec<AlignerSpec> {
    let paper = AlignerSpec::paper();
    let with = |transform, estimator| AlignerSpec {
        transform,
        estimator,
        ..paper
    };
    vec![
        paper,
        with(TransformKind::Cei, EstimatorKind::PyramidLk),
        with(TransformKind::Cei, EstimatorKind::PaperLk),
        with(TransformKind::Iei, EstimatorKind::Direct),
        with(TransformKind::Iei, EstimatorKind::PaperLk),
        with(TransformKind::Identity, EstimatorKind::Direct),
        with(TransformKind::Cei, EstimatorKind::Retransform),
        with(TransformKind::Gradient, EstimatorKind::Ecc),
        AlignerSpec {
            entropy_model: EntropyModelKind::Histogram,
            ..paper
        },
    ]
}

/// Every estimator over a memoised transform: the plain estimate bit for
/// bit (Debug prints each f64 exactly), the reference's transform computed
/// once per memo however many aligners and steps use it.
#[test]
fn memoised_aligners_give_the_plain_estimates_bit_for_bit() {
    let n = 96;
    let references: Vec<Arc<Plane>> = (0..3)
        .map(|k| Arc::new(texture(n, 0.0, f64::from(k) * 7.0)))
        .collect();
    let lives: Vec<Plane> = (0..3)
        .map(|k| texture(n, 1.25, f64::from(k) * 7.0 - 0.5))
        .collect();
    for spec in specs() {
        let memo = Arc::new(TransformMemo::new(
            spec.transform().unwrap(),
            references.iter().cloned(),
        ));
        let plain = spec.build().unwrap();
        for _aligner in 0..2 {
            let memoised = spec
                .build_with_transform(Box::new(MemoTransform::new(Arc::clone(&memo))))
                .unwrap();
            for (reference, live) in references.iter().zip(&lives) {
                let expected = plain.align(reference, live, Par::Seq);
                let got = memoised.align(reference, live, Par::Seq);
                assert_eq!(format!("{got:?}"), format!("{expected:?}"), "{spec:?}");
            }
        }
        assert_eq!(memo.computed(), references.len(), "{spec:?}");
    }
}

/// Planes that are not sources (a live image, a source with one bit
/// flipped) are transformed, not served; a failing source gives the plain
/// error.
#[test]
fn only_bit_equal_planes_are_served() {
    let n = 48;
    let source = Arc::new(texture(n, 0.0, 0.0));
    let transform = AlignerSpec::paper().transform().unwrap();
    let memo = Arc::new(TransformMemo::new(
        AlignerSpec::paper().transform().unwrap(),
        [Arc::clone(&source)],
    ));
    let handle = MemoTransform::new(Arc::clone(&memo));
    let mut nearly = (*source).clone();
    let last = nearly.as_raw().len() - 1;
    let v = nearly.as_mut()[last];
    nearly.as_mut()[last] = f32::from_bits(v.to_bits() ^ 1);
    assert_eq!(
        handle.apply(&nearly, Par::Seq).unwrap(),
        transform.apply(&nearly, Par::Seq).unwrap()
    );
    assert_eq!(memo.computed(), 0);
    assert_eq!(
        handle.apply(&source, Par::Seq).unwrap(),
        transform.apply(&source, Par::Seq).unwrap()
    );
    assert_eq!(memo.computed(), 1);
    assert_eq!(handle.name(), transform.name());
    // served borrowed, the same plane; a plane not in the memo is computed
    let served = handle.apply_shared(&source, Par::Seq).unwrap();
    assert!(matches!(served, Cow::Borrowed(_)));
    assert_eq!(*served, transform.apply(&source, Par::Seq).unwrap());
    let other = handle.apply_shared(&nearly, Par::Seq).unwrap();
    assert!(matches!(other, Cow::Owned(_)));
    assert_eq!(*other, transform.apply(&nearly, Par::Seq).unwrap());
    assert_eq!(memo.computed(), 1);
    // into a caller's plane: the source served borrowed (the memo's own
    // plane, `out` untouched), any other plane made in `out`
    let mut out = Mapped {
        plane: Plane::new(0, 0),
        map: PixelMap::identity(0, 0),
    };
    let served = handle
        .apply_shared_into(&source, Par::Seq, &mut out)
        .unwrap();
    assert!(std::ptr::eq(
        served,
        &*handle.apply_shared(&source, Par::Seq).unwrap()
    ));
    assert_eq!(*served, transform.apply(&source, Par::Seq).unwrap());
    let made = handle
        .apply_shared_into(&nearly, Par::Seq, &mut out)
        .unwrap();
    assert_eq!(*made, transform.apply(&nearly, Par::Seq).unwrap());
    assert_eq!(out, transform.apply(&nearly, Par::Seq).unwrap());
    assert_eq!(memo.computed(), 1);

    let mut bad = (*source).clone();
    bad.as_mut()[5] = f32::NAN;
    let bad = Arc::new(bad);
    let memo = Arc::new(TransformMemo::new(
        AlignerSpec::paper().transform().unwrap(),
        [Arc::clone(&bad)],
    ));
    let handle = MemoTransform::new(memo);
    assert_eq!(
        format!("{:?}", handle.apply(&bad, Par::Seq)),
        format!("{:?}", transform.apply(&bad, Par::Seq))
    );
}

/// same_transform compares exactly what the transform reads.
#[test]
fn same_transform_compares_the_transform_parameters() {
    let paper = AlignerSpec::paper();
    let lk = AlignerSpec {
        estimator: EstimatorKind::PaperLk,
        ..paper
    };
    assert!(paper.same_transform(&lk));
    let no_floor = AlignerSpec {
        contrast_floor: 0.0,
        ..paper
    };
    assert!(!paper.same_transform(&no_floor));
    let iei = AlignerSpec {
        transform: TransformKind::Iei,
        ..paper
    };
    // IEI does not read the contrast floor or the contrast block
    assert!(iei.same_transform(&AlignerSpec {
        transform: TransformKind::Iei,
        ..no_floor
    }));
    assert!(!iei.same_transform(&paper));
    let histogram = AlignerSpec {
        entropy_model: EntropyModelKind::Histogram,
        ..paper
    };
    assert!(!paper.same_transform(&histogram));
    // the bins matter only to the histogram model
    let bins = |b| AlignerSpec {
        histogram_bins: b,
        ..paper
    };
    assert!(bins(16).same_transform(&bins(32)));
    let hist_bins = |b| AlignerSpec {
        histogram_bins: b,
        ..histogram
    };
    assert!(!hist_bins(16).same_transform(&hist_bins(32)));
}
