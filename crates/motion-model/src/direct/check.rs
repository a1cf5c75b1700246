//! The checks on the estimator's input pair and on its result.

use entropy_image::Mapped;

use crate::{MotionError, MotionEstimate};

/// `estimate` if every number in it is finite, else
/// [`MotionError::NonFiniteEstimate`] naming the first bad part.
pub(crate) fn finite_estimate(
    estimate: MotionEstimate,
    model: &'static str,
) -> Result<MotionEstimate, MotionError> {
    let bad = [
        (
            "affine",
            estimate.affine.a.iter().copied().find(|v| !v.is_finite()),
        ),
        ("rms", Some(estimate.rms).filter(|v| !v.is_finite())),
        (
            "covariance",
            estimate
                .covariance
                .iter()
                .flatten()
                .copied()
                .find(|v| !v.is_finite()),
        ),
    ]
    .into_iter()
    .find_map(|(what, value)| value.map(|v| (what, v)));
    match bad {
        Some((what, value)) => Err(MotionError::NonFiniteEstimate { what, value, model }),
        None => Ok(estimate),
    }
}

/// Same size, same map, finite samples.
pub(crate) fn check_pair(reference: &Mapped, live: &Mapped) -> Result<(), MotionError> {
    let (rw, rh) = reference.plane.dimensions();
    let (lw, lh) = live.plane.dimensions();
    if (rw, rh) != (lw, lh) {
        return Err(MotionError::SizeMismatch {
            reference_w: rw,
            reference_h: rh,
            live_w: lw,
            live_h: lh,
            what: "planes",
        });
    }
    if reference.map != live.map {
        return Err(MotionError::SizeMismatch {
            reference_w: reference.map.source_size[0],
            reference_h: reference.map.source_size[1],
            live_w: live.map.source_size[0],
            live_h: live.map.source_size[1],
            what: "pixel maps",
        });
    }
    for (which, m) in [("reference", reference), ("live", live)] {
        let samples = m.plane.as_raw();
        if all_finite(samples) {
            continue;
        }
        if let Some(index) = samples.iter().position(|v| !v.is_finite()) {
            return Err(MotionError::NonFinitePlane {
                which,
                x: (index % rw as usize) as u32,
                y: (index / rw as usize) as u32,
            });
        }
    }
    Ok(())
}

/// Samples tested per block by [`all_finite`].
const FINITE_BLOCK: usize = 64;

/// Every sample is finite: a branch-free test per block of
/// [`FINITE_BLOCK`] samples (the compiler vectorises it), so that the
/// common all-finite case costs a fraction of a search for the first bad
/// sample.
fn all_finite(samples: &[f32]) -> bool {
    samples.chunks(FINITE_BLOCK).all(|block| {
        block
            .iter()
            .fold(true, |finite, v| finite & (v.abs() < f32::INFINITY))
    })
}

#[cfg(test)]
mod tests {
    use super::all_finite;

    #[test]
    fn all_finite_finds_any_bad_sample() {
        let mut samples = vec![1.0_f32; 200];
        assert!(all_finite(&samples));
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            for at in [0, 63, 64, 199] {
                samples[at] = bad;
                assert!(!all_finite(&samples), "{bad} at {at}");
                samples[at] = 1.0;
            }
        }
    }
}
