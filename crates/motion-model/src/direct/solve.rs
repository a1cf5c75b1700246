//! One level of Gauss–Newton with the step gain and the backtracking
//! safeguard (see the module docs).

use entropy_image::Par;

use super::DirectEstimator;
use super::moments::RowMoments;
use entropy_image::pyramid::Level;

use super::pyramid::RefLevel;
use super::residuals::{RowScratch, gradient_pass};
use super::warp::{PlaneWarp, row_interval};
use crate::linalg::SpdFactor;
use crate::{Affine, MotionError};

/// The buffers of one level's Gauss–Newton, kept in the thread's workspace
/// from level to level and call to call (no allocation per iteration or
/// per level; results do not depend on them).
#[derive(Default)]
pub(super) struct LevelScratch {
    moments: RowMoments,
    rows: RowScratch,
    /// This iteration's row intervals.
    intervals: Vec<(usize, usize)>,
    /// The intervals the cached system was built over.
    cached_intervals: Vec<(usize, usize)>,
    /// The factor of `ΣJᵀJ` over the cached intervals (its buffers kept
    /// from system to system). After a level's `Ok`, its last system: the
    /// one [`DirectEstimator::run_level`] returned.
    pub(super) factor: Option<SpdFactor>,
}

/// What one level returns.
pub(super) struct LevelResult {
    pub(super) affine: Affine,
    pub(super) sse: f64,
    pub(super) count: usize,
    pub(super) gradient_energy: f64,
    /// The step gain reached (handed to the next finer level).
    pub(super) gain: f64,
}

impl DirectEstimator {
    /// One level from the estimate `start` and the step gain reached so far.
    pub(super) fn run_level(
        &self,
        rl: &RefLevel<'_>,
        live: &Level,
        (start, start_gain): (Affine, f64),
        mask: Option<&[bool]>,
        space: &mut LevelScratch,
        par: Par,
    ) -> Result<LevelResult, MotionError> {
        let centre = rl.centre;
        let level_index_energy_floor = self.config.min_gradient_energy;
        let mut affine = start;
        // the cached system's gradient energy and pixel count (its factor
        // in `factor`)
        let mut cached: Option<(f64, usize)> = None;
        let LevelScratch {
            moments,
            rows: scratch,
            intervals,
            cached_intervals,
            factor: kept_factor,
        } = space;
        moments.reset(rl.level.height());
        let mut last_sse = 0.0;
        let mut last_count = 0;
        // the last accepted point: estimate, mean squared residual, raw step
        let mut previous: Option<Accepted> = None;
        let mut gain = start_gain;
        let mut backtracks = 0;
        let level_step = rl.level.map().step[0].max(rl.level.map().step[1]);
        let tol = self.config.tolerance_px * level_step;
        let small = NOISE_FLOOR_STEP_PX * level_step;
        let mut last_step = f64::INFINITY;
        let (half_w, half_h) = (
            f64::from(rl.level.map().source_size[0]) / 2.0,
            f64::from(rl.level.map().source_size[1]) / 2.0,
        );
        for _ in 0..self.config.max_iterations {
            let warp = PlaneWarp::new(&affine, rl.level.map(), live.map(), centre);
            intervals.clear();
            intervals.extend((0..rl.level.height()).map(|i| row_interval(rl, live, &warp, i)));
            let reuse = cached.is_some() && *cached_intervals == *intervals;
            if !reuse {
                moments.update(rl, intervals, mask);
                let h = moments.hessian(rl);
                let count = moments.count();
                if count < 6 {
                    return Err(MotionError::TooFewPoints {
                        found: count,
                        needed: 6,
                        model: "direct",
                    });
                }
                let energy = (h[2 * 6 + 2] + h[5 * 6 + 5]) / count as f64;
                if energy.is_nan() || energy < level_index_energy_floor || energy == 0.0 {
                    return Err(MotionError::Textureless {
                        level: rl.index,
                        gradient_energy: energy,
                        n_pixels: count,
                        min_energy: level_index_energy_floor,
                    });
                }
                match kept_factor {
                    Some(factor) => factor.refactor(6, &h, "direct")?,
                    None => *kept_factor = Some(SpdFactor::new(6, &h, "direct")?),
                }
                cached_intervals.clone_from(intervals);
                cached = Some((energy, count));
            }
            let (Some(_), Some(factor)) = (&cached, kept_factor.as_mut()) else {
                break;
            };
            let sums = gradient_pass(rl, live, &warp, intervals, mask, par, scratch);
            let (b, sse, count) = (sums.b, sums.sse, sums.count);
            let mean = sse / count.max(1) as f64;
            let raw: [f64; 6];
            match &mut previous {
                // safeguard: a step that raised the mean squared residual is
                // undone and retried at half the gain, twice at most
                Some(p) if mean > p.mean => {
                    backtracks += 1;
                    affine = p.affine;
                    // a small step that did not pay is the noise floor
                    if backtracks > 2 || last_step < small {
                        break;
                    }
                    gain *= 0.5;
                    p.gain = gain;
                    raw = p.raw;
                }
                _ => {
                    // secant estimate of the response: after the step
                    // `g·Δp` the new raw step is `Δ ≈ (1 − k·g)·Δp`; with
                    // `⟨Δ, Δp⟩_H = Δ·bp` this gives `k`, and the gain `1/k`
                    let mut delta = [0.0; 6];
                    factor.solve_into(&b, &mut delta);
                    raw = delta;
                    if let Some(p) = &previous {
                        let along: f64 = raw.iter().zip(&p.b).map(|(d, b)| d * b).sum();
                        let norm: f64 = p.raw.iter().zip(&p.b).map(|(d, b)| d * b).sum();
                        let k = (1.0 - along / norm) / p.gain;
                        if norm > 0.0 && k.is_finite() && k > 0.0 {
                            gain = (1.0 / k).clamp(MIN_GAIN, MAX_GAIN);
                        }
                    }
                    previous = Some(Accepted {
                        affine,
                        mean,
                        raw,
                        b,
                        gain,
                    });
                    last_sse = sse;
                    last_count = count;
                }
            }
            let step = Affine {
                a: raw.map(|v| v * gain),
            };
            let Some(step_inverse) = step.inverse() else {
                return Err(MotionError::BadAffine {
                    a: step.a,
                    why: "Gauss–Newton update is not invertible",
                });
            };
            let next = affine.compose(&step_inverse);
            if !next.is_finite() {
                return Err(MotionError::BadAffine {
                    a: next.a,
                    why: "Gauss–Newton diverged",
                });
            }
            affine = next;
            last_step = step.max_corner_flow(half_w, half_h);
            if last_step < tol {
                break;
            }
        }
        let Some((energy, _)) = cached else {
            return Err(MotionError::TooFewPoints {
                found: 0,
                needed: 6,
                model: "direct",
            });
        };
        Ok(LevelResult {
            affine,
            sse: last_sse,
            count: last_count,
            gradient_energy: energy,
            gain,
        })
    }
}

/// Smallest Gauss–Newton step gain.
const MIN_GAIN: f64 = 0.25;
/// Largest Gauss–Newton step gain.
const MAX_GAIN: f64 = 2.0;
/// A step below this (level pixels at the image corners) that raised the
/// mean squared residual ends the level without backtracking: it is the
/// noise floor, not an overshoot.
const NOISE_FLOOR_STEP_PX: f64 = 0.1;

/// The last accepted Gauss–Newton point of a level.
struct Accepted {
    affine: Affine,
    mean: f64,
    /// `(ΣJᵀJ)⁻¹ ΣJᵀe` there.
    raw: [f64; 6],
    /// `ΣJᵀe` there.
    b: [f64; 6],
    /// The gain the step from here was taken with.
    gain: f64,
}
