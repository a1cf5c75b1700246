//! The feature-based similarity ([`global_align::FeatureMatcher`]) on the
//! Brighton Beach photographs (`../shared/data/brighton-beach`, beside the
//! checkout): the 15 consecutive-frame pairs at 500×281 against the SIFT
//! reference, and 192² windows under random similarities (any yaw, zoom
//! 0.8–1.25, shift ≤ 25 %), with the time per call:
//! `cargo run --release -p global-align --example feature_eval [poses]`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "../tests/support/mod.rs"]
mod support;

use std::time::Instant;

use global_align::{FeatureConfig, FeatureMatcher, Similarity};
use support::{
    CONSECUTIVE_TOLERANCE_PX, Photometric, SIFT_REFERENCE, brighton_frames, half, random_centre,
    random_pose, window_pair,
};

/// Largest corner displacement between two similarities over a `w × h` image.
fn corner_error(a: &Similarity, b: &Similarity, w: u32, h: u32) -> f64 {
    let (cx, cy) = ((f64::from(w) - 1.0) / 2.0, (f64::from(h) - 1.0) / 2.0);
    [(-cx, -cy), (cx, -cy), (-cx, cy), (cx, cy)]
        .iter()
        .map(|&(x, y)| {
            let (p, q) = (a.map_point(x, y), b.map_point(x, y));
            (p.0 - q.0).hypot(p.1 - q.1)
        })
        .fold(0.0, f64::max)
}

fn main() {
    let poses: usize = std::env::args().nth(1).map_or(2, |s| s.parse().unwrap());
    let Some(frames) = brighton_frames() else {
        return;
    };
    let matcher = FeatureMatcher::new(FeatureConfig::default()).unwrap();
    let small: Vec<_> = frames.iter().map(half).collect();
    let mut pair = 0;
    let mut failures = 0;
    let mut elapsed = 0.0;
    println!("consecutive frames (500×281), corner error against SIFT:");
    for strip in [18..23, 24..29, 30..35] {
        for n in strip {
            let [scale, rotation_deg, tx, ty] = SIFT_REFERENCE[pair];
            pair += 1;
            let truth = Similarity {
                scale,
                rotation_rad: rotation_deg.to_radians(),
                translation: [tx, ty],
            };
            let (r, l) = (&small[n - 18], &small[n - 17]);
            let start = Instant::now();
            let found = matcher.similarity(r, l).unwrap();
            elapsed += start.elapsed().as_secs_f64();
            match found {
                Some(e) => {
                    let err = corner_error(&e.similarity, &truth, r.width(), r.height());
                    if err > CONSECUTIVE_TOLERANCE_PX {
                        failures += 1;
                    }
                    println!(
                        "  {n} -> {}: {err:7.2} px, keypoints {:?}, matches {}, inliers {} (reliable {}), rms {:.2}",
                        n + 1,
                        e.keypoints,
                        e.matches,
                        e.inliers,
                        e.is_reliable(),
                        e.rms_px
                    );
                }
                None => {
                    failures += 1;
                    println!("  {n} -> {}: none", n + 1);
                }
            }
        }
    }
    println!(
        "  failures > {CONSECUTIVE_TOLERANCE_PX} px: {failures}/15, {:.1} ms per pair",
        elapsed * 1e3 / 15.0
    );
    let side = 192;
    for mode in Photometric::ALL {
        let mut state = 0x5EED_u64 + mode as u64;
        let (mut ok, mut total, mut reliable_wrong, mut unreliable) = (0, 0, 0, 0);
        let mut elapsed = 0.0;
        let mut wrong_inliers: Vec<usize> = Vec::new();
        let mut good_inliers: Option<usize> = None;
        let mut most_wrong_inliers = 0;
        for photo in &frames {
            for _ in 0..poses {
                let truth = random_pose(&mut state, 0.25 * f64::from(side));
                let centre = random_centre(&mut state, photo, side, 0.25 * f64::from(side));
                let (reference, mut live) = window_pair(photo, centre, side, &truth);
                mode.apply(&mut live);
                let start = Instant::now();
                let found = matcher.similarity(&reference, &live).unwrap();
                elapsed += start.elapsed().as_secs_f64();
                total += 1;
                let Some(e) = found else {
                    unreliable += 1;
                    continue;
                };
                let right = corner_error(&e.similarity, &truth, side, side) <= 2.0;
                if right {
                    good_inliers = Some(good_inliers.map_or(e.inliers, |g| g.min(e.inliers)));
                } else {
                    // the chance consensus, reliable or not
                    most_wrong_inliers = most_wrong_inliers.max(e.inliers);
                }
                match (e.is_reliable(), right) {
                    (true, true) => ok += 1,
                    (true, false) => {
                        reliable_wrong += 1;
                        wrong_inliers.push(e.inliers);
                    }
                    (false, _) => unreliable += 1,
                }
            }
        }
        println!(
            "windows {side}² any yaw, live {mode:?}: within 2 px {ok}/{total}, fewest inliers of the right estimates {good_inliers:?}, most of the wrong ones {most_wrong_inliers}, reliable but wrong {reliable_wrong} (inliers {wrong_inliers:?}), unreliable {unreliable}, {:.1} ms per pair",
            elapsed * 1e3 / total as f64
        );
    }
}
