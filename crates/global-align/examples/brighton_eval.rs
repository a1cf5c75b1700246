//! Accuracy tables of the global stage on the Brighton Beach photographs
//! (`../shared/data/brighton-beach`, beside the checkout):
//! `cargo run --release -p global-align --example brighton_eval [side] [poses]`.

#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "../tests/support/mod.rs"]
mod support;

use std::time::Instant;

use global_align::{GlobalAligner, GlobalConfig, MIN_RELIABLE_PSR, Similarity};
use support::{
    CONSECUTIVE_TOLERANCE_PX, Photometric, SIFT_REFERENCE, brighton_frames, errors, half,
    random_centre, random_pose, window_pair,
};

/// A success: the local refinement's capture range.
const MAX_ROTATION_DEG: f64 = 2.0;
const MAX_SCALE_REL: f64 = 0.02;
const MAX_TRANSLATION_PX: f64 = 2.0;

fn main() {
    let side: u32 = env_or("GA_SIDE", 192);
    let poses: usize = env_or("GA_POSES", 4);
    let defaults = GlobalConfig::default();
    let max_side: u32 = env_or("GA_MAX_SIDE", defaults.max_side);
    let Some(frames) = brighton_frames() else {
        return;
    };
    let config = GlobalConfig {
        max_side,
        window_taper: env_or("GA_TAPER", defaults.window_taper),
        peak_sigma: env_or("GA_SIGMA", defaults.peak_sigma),
        ..defaults
    };
    println!("{config:?}");
    let mut aligner = GlobalAligner::new(config).unwrap();
    let max_shift = env_or("GA_SHIFT", 0.25) * f64::from(side);
    println!(
        "windows {side}², {poses} poses per frame × 18 frames, max_side {max_side}, shift ≤ {max_shift} px"
    );
    println!(
        "| live | success | median rot° | median scale % | median t px | flagged among failures | false alarms | psr min ok / max fail |"
    );
    let mut psr_unrelated = Vec::new();
    for mode in Photometric::ALL {
        let mut state = 0x5EED_u64 + mode as u64;
        let (mut ok, mut total, mut flagged_fail, mut false_alarm) = (0, 0, 0, 0);
        let (mut rot, mut sc, mut tr) = (Vec::new(), Vec::new(), Vec::new());
        let (mut psr_ok_min, mut psr_fail_max) = (f64::INFINITY, 0.0f64);
        let mut elapsed = 0.0;
        for photo in &frames {
            for _ in 0..poses {
                let truth = random_pose(&mut state, max_shift);
                let centre = random_centre(&mut state, photo, side, max_shift);
                let (reference, mut live) = window_pair(photo, centre, side, &truth);
                mode.apply(&mut live);
                let start = Instant::now();
                let est = aligner.similarity(&reference, &live).unwrap();
                elapsed += start.elapsed().as_secs_f64();
                let (r, s, t) = errors(&est.similarity, &truth);
                rot.push(r);
                sc.push(100.0 * s);
                tr.push(t);
                total += 1;
                let good = r <= MAX_ROTATION_DEG && s <= MAX_SCALE_REL && t <= MAX_TRANSLATION_PX;
                if good {
                    ok += 1;
                    psr_ok_min = psr_ok_min.min(est.confidence.psr);
                    if !est.is_reliable() {
                        false_alarm += 1;
                    }
                } else {
                    psr_fail_max = psr_fail_max.max(est.confidence.psr);
                    if !est.is_reliable() {
                        flagged_fail += 1;
                    }
                    if std::env::var_os("VERBOSE").is_some() {
                        println!(
                            "  fail: truth {truth:?} est {:?} conf {:?} twin {:.1} rot {:.1}",
                            est.similarity,
                            est.confidence,
                            est.twin_confidence.psr,
                            est.rotation_confidence.psr
                        );
                    }
                }
            }
        }
        println!(
            "| {mode:?} | {ok}/{total} | {:.2} | {:.2} | {:.2} | {flagged_fail}/{} | {false_alarm}/{ok} | {psr_ok_min:.1} / {psr_fail_max:.1} |  ({:.2} ms/pair)",
            median(&mut rot),
            median(&mut sc),
            median(&mut tr),
            total - ok,
            1e3 * elapsed / total as f64
        );
        // Unrelated pairs: two windows of one photo ≥ 440 px apart.
        for photo in &frames {
            let truth = random_pose(&mut state, max_shift);
            let (reference, _) = window_pair(photo, [260.0, 281.0], side, &Similarity::identity());
            let (_, mut live) = window_pair(photo, [740.0, 281.0], side, &truth);
            mode.apply(&mut live);
            let est = aligner.similarity(&reference, &live).unwrap();
            psr_unrelated.push(est.confidence.psr);
        }
    }
    psr_unrelated.sort_by(f64::total_cmp);
    let passed = psr_unrelated
        .iter()
        .filter(|p| **p >= MIN_RELIABLE_PSR)
        .count();
    println!(
        "unrelated pairs: psr median {:.1}, max {:.1}; called reliable (psr ≥ {MIN_RELIABLE_PSR}): {passed}/{}",
        psr_unrelated[psr_unrelated.len() / 2],
        psr_unrelated[psr_unrelated.len() - 1],
        psr_unrelated.len()
    );

    // Consecutive frames at 500 × 281 within each strip.
    println!(
        "consecutive frames at 500×281 (translation only | similarity), against OpenCV SIFT + RANSAC:"
    );
    let small: Vec<_> = frames.iter().map(half).collect();
    let mut pair = 0;
    let (mut t_ok, mut s_ok, mut t_flag, mut s_flag, mut t_false, mut s_false) = (0, 0, 0, 0, 0, 0);
    for strip in [18..23, 24..29, 30..35] {
        for n in strip {
            let (a, b) = (&small[n - 18], &small[n - 17]);
            let t = aligner.translation(a, b).unwrap();
            let s = aligner.similarity(a, b).unwrap();
            let sift = SIFT_REFERENCE[pair];
            pair += 1;
            let t_good = (t.translation[0] - sift[2]).hypot(t.translation[1] - sift[3])
                <= CONSECUTIVE_TOLERANCE_PX;
            let s_good = (s.similarity.translation[0] - sift[2])
                .hypot(s.similarity.translation[1] - sift[3])
                <= CONSECUTIVE_TOLERANCE_PX
                && (s.similarity.rotation_rad.to_degrees() - sift[1]).abs()
                    <= 2.0 * MAX_ROTATION_DEG;
            t_ok += usize::from(t_good);
            s_ok += usize::from(s_good);
            t_flag += usize::from(!t_good && !t.is_reliable());
            s_flag += usize::from(!s_good && !s.is_reliable());
            t_false += usize::from(t_good && !t.is_reliable());
            s_false += usize::from(s_good && !s.is_reliable());
            println!(
                "  {n}->{}: t ({:7.1}, {:7.1}) psr {:5.1} | s {:.3} rot {:6.2}° t ({:7.1}, {:7.1}) psr {:5.1}",
                n + 1,
                t.translation[0],
                t.translation[1],
                t.confidence.psr,
                s.similarity.scale,
                s.similarity.rotation_rad.to_degrees(),
                s.similarity.translation[0],
                s.similarity.translation[1],
                s.confidence.psr
            );
        }
    }
    println!(
        "consecutive: translation {t_ok}/15 within {CONSECUTIVE_TOLERANCE_PX} px of SIFT (failures flagged {t_flag}/{}, false alarms {t_false}); \
         similarity {s_ok}/15 (flagged {s_flag}/{}, false alarms {s_false})",
        15 - t_ok,
        15 - s_ok
    );
}

fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    values.get(values.len() / 2).copied().unwrap_or(f64::NAN)
}
