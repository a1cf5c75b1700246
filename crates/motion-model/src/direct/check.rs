//! The checks on the estimator's input pair and on its result.

use entropy_image::{EntropyError, Mapped, PixelMap, Plane, check_finite};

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
    check_planes(
        (&reference.plane, &reference.map),
        (&live.plane, &live.map),
        true,
    )
}

/// [`check_pair`] of planes and maps held apart; the samples' finiteness
/// only when `finite` (a caller that checked it already passes false).
pub(crate) fn check_planes(
    (reference, reference_map): (&Plane, &PixelMap),
    (live, live_map): (&Plane, &PixelMap),
    finite: bool,
) -> Result<(), MotionError> {
    let (rw, rh) = reference.dimensions();
    let (lw, lh) = live.dimensions();
    if (rw, rh) != (lw, lh) {
        return Err(MotionError::SizeMismatch {
            reference_w: rw,
            reference_h: rh,
            live_w: lw,
            live_h: lh,
            what: "planes",
        });
    }
    if reference_map != live_map {
        return Err(MotionError::SizeMismatch {
            reference_w: reference_map.source_size[0],
            reference_h: reference_map.source_size[1],
            live_w: live_map.source_size[0],
            live_h: live_map.source_size[1],
            what: "pixel maps",
        });
    }
    if finite {
        for (which, plane) in [("reference", reference), ("live", live)] {
            if let Err(EntropyError::NonFinite { x, y }) = check_finite(plane) {
                return Err(MotionError::NonFinitePlane { which, x, y });
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use entropy_image::{PixelMap, plane_from_vec};

    use super::*;

    #[test]
    fn check_pair_finds_any_bad_sample() {
        let (w, h) = (20_u32, 10_u32);
        let mapped = |samples: Vec<f32>| Mapped {
            plane: plane_from_vec(w, h, samples)
                .unwrap_or_else(|_| entropy_image::Plane::new(w, h)),
            map: PixelMap::identity(w, h),
        };
        let mut samples = vec![1.0_f32; (w * h) as usize];
        let good = mapped(samples.clone());
        assert!(check_pair(&good, &good).is_ok());
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            for at in [0, 63, 64, 199] {
                samples[at] = bad;
                let want = ((at % 20) as u32, (at / 20) as u32);
                assert!(
                    matches!(
                        check_pair(&good, &mapped(samples.clone())),
                        Err(MotionError::NonFinitePlane { which: "live", x, y }) if (x, y) == want
                    ),
                    "{bad} at {at}"
                );
                samples[at] = 1.0;
            }
        }
    }
}
