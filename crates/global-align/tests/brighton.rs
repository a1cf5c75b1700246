//! Real photographs: windows of the Brighton Beach nadir frames under exact
//! known similarity warps at any yaw, zoom 0.8–1.25, shifts up to 25 % of the
//! side, with the live view unchanged, inverted or gain-gamma changed; and
//! consecutive frames at 500 × 281. Needs `../shared/data/brighton-beach`
//! beside the checkout (BSD-2, not part of the repository) and passes with a
//! message when it is absent.

#![allow(clippy::unwrap_used, clippy::expect_used)]

mod support;

use entropy_image::{GradientMagnitude, Par, PlaneTransform};
use global_align::{DEFAULT_MIN_OVERLAP, GlobalAligner, GlobalConfig, Similarity};
use support::{
    CONSECUTIVE_TOLERANCE_PX, Photometric, SIFT_REFERENCE, brighton_frames, errors, half,
    random_centre, random_pose, window_pair,
};

const SIDE: u32 = 192;

#[test]
fn any_yaw_windows_are_recovered_or_flagged() {
    let Some(frames) = brighton_frames() else {
        return;
    };
    let mut aligner = GlobalAligner::new(GlobalConfig::default()).unwrap();
    let max_shift = 0.25 * f64::from(SIDE);
    for mode in Photometric::ALL {
        let mut state = 0xB41_u64 + mode as u64;
        let mut successes = 0;
        for photo in &frames {
            let truth = random_pose(&mut state, max_shift);
            let centre = random_centre(&mut state, photo, SIDE, max_shift);
            let (reference, mut live) = window_pair(photo, centre, SIDE, &truth);
            mode.apply(&mut live);
            let est = aligner.similarity(&reference, &live).unwrap();
            let (rotation, scale, translation) = errors(&est.similarity, &truth);
            let good = rotation <= 2.0 && scale <= 0.02 && translation <= 2.0;
            successes += usize::from(good);
            // Never a silent failure.
            assert!(good || !est.is_reliable(), "{mode:?}: {truth:?} → {est:?}");
            if good {
                assert_eq!(
                    est.inverted,
                    mode == Photometric::Inverted,
                    "{mode:?}: {est:?}"
                );
            }
        }
        assert!(
            successes >= frames.len() - 1,
            "{mode:?}: {successes}/{}",
            frames.len()
        );
    }
}

#[test]
fn unrelated_windows_are_unreliable() {
    let Some(frames) = brighton_frames() else {
        return;
    };
    let mut aligner = GlobalAligner::new(GlobalConfig::default()).unwrap();
    let mut state = 0x0DD_u64;
    for photo in &frames {
        // Two windows of one photo 480 px apart: the same kind of scene, no
        // common content.
        let truth = random_pose(&mut state, 0.25 * f64::from(SIDE));
        let (reference, _) = window_pair(photo, [260.0, 281.0], SIDE, &Similarity::identity());
        let (_, live) = window_pair(photo, [740.0, 281.0], SIDE, &truth);
        let est = aligner.similarity(&reference, &live).unwrap();
        assert!(!est.is_reliable(), "{est:?}");
        assert!(
            !aligner
                .translation(&reference, &live)
                .unwrap()
                .is_reliable()
        );
    }
}

#[test]
fn consecutive_frames_agree_with_sift_or_are_flagged() {
    let Some(frames) = brighton_frames() else {
        return;
    };
    let small: Vec<_> = frames.iter().map(half).collect();
    let mut aligner = GlobalAligner::new(GlobalConfig::default()).unwrap();
    let pairs = (18..23).chain(24..29).chain(30..35);
    let mut agree = 0;
    for (n, sift) in pairs.zip(SIFT_REFERENCE) {
        let est = aligner.similarity(&small[n - 18], &small[n - 17]).unwrap();
        let t = est.similarity.translation;
        let close = (t[0] - sift[2]).hypot(t[1] - sift[3]) <= CONSECUTIVE_TOLERANCE_PX;
        agree += usize::from(close);
        assert!(
            close || !est.is_reliable(),
            "{n}→{}: {est:?} vs SIFT {sift:?}",
            n + 1
        );
    }
    // Measured: 6/15 (strip 1, lawn and trees, fails everywhere and is flagged).
    assert!(agree >= 5, "{agree}/15");
}

/// The overlap-normalised correlation of the gradient planes finds the
/// ≈ 105 px (37 % of the height) shift of consecutive frames more often
/// than the windowed phase correlation of the raw frames: the SIFT shift
/// lies within 12 px (3 working pixels) of one of its three strongest
/// peaks.
#[test]
fn the_overlap_correlation_finds_consecutive_frame_shifts() {
    let Some(frames) = brighton_frames() else {
        return;
    };
    let small: Vec<_> = frames.iter().map(half).collect();
    let mut aligner = GlobalAligner::new(GlobalConfig::default()).unwrap();
    let gradient = GradientMagnitude::defaults();
    let pairs = (18..23).chain(24..29).chain(30..35);
    let (mut overlap_found, mut windowed_found) = (0, 0);
    // the forest strip, frames 18→19 to 22→23
    let (mut forest_overlap, mut forest_windowed) = (0, 0);
    let near = |t: [f64; 2], sift: [f64; 4]| (t[0] - sift[2]).hypot(t[1] - sift[3]) <= 12.0;
    for (n, sift) in pairs.zip(SIFT_REFERENCE) {
        let (reference, live) = (&small[n - 18], &small[n - 17]);
        let windowed = aligner.translation(reference, live).unwrap();
        let windowed_near = usize::from(near(windowed.translation, sift));
        windowed_found += windowed_near;
        let (r, l) = (
            gradient.apply(reference, Par::Seq).unwrap().plane,
            gradient.apply(live, Par::Seq).unwrap().plane,
        );
        let found = aligner
            .overlap_candidates(&r, &l, 3, DEFAULT_MIN_OVERLAP)
            .unwrap();
        let overlap_near = usize::from(found.iter().any(|c| near(c.translation, sift)));
        overlap_found += overlap_near;
        if n < 23 {
            forest_overlap += overlap_near;
            forest_windowed += windowed_near;
        }
    }
    // the figures the docs quote (`cargo test -p global-align --test
    // brighton overlap -- --nocapture`)
    eprintln!(
        "overlap correlation {overlap_found}/15 (forest {forest_overlap}/5), \
         windowed phase correlation {windowed_found}/15 (forest {forest_windowed}/5)"
    );
    // Measured: 13/15 (the two misses, 24→25 and 30→31, rotate by 11° and
    // 6°) against the windowed correlation's 10/15 (it misses four of the
    // five forest pairs, 19→20 to 22→23, and 24→25).
    assert!(overlap_found >= 12, "{overlap_found}/15");
    assert!(
        overlap_found > windowed_found,
        "{overlap_found} vs {windowed_found}"
    );
}
