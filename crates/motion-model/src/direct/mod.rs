//! The direct estimator: the six affine parameters solved straight from the
//! brightness (entropy) constancy constraint `Hx·u + Hy·v + Ht = 0` over all
//! pixels, coarse to fine with warping (Gauss–Newton), after Bergen, Anandan,
//! Hanna & Hingorani (1992), in the inverse-compositional form of Baker &
//! Matthews (2004).
//!
//! With `R` the reference plane and `L` the live plane, the estimate `A`
//! minimises `Σ_c [L(A(c)) − R(c)]²` over the reference pixels `c` (centred
//! **source** coordinates). Each Gauss–Newton step linearises about the
//! reference: `e(c) = L(A(c)) − R(c)`, `J(c) = ∇R(c)·∂(flow)/∂a =
//! [Rx·x, Rx·y, Rx, Ry·x, Ry·y, Ry]`, `Δa = (ΣJᵀJ)⁻¹ ΣJᵀe` — the flow
//! constraint with `Ht = e` summed over the image (paper eq. 4 with the
//! affine flow of eq. 8 substituted) — and the update composes inversely,
//! `A ← A ∘ (Δa)⁻¹`, so `ΣJᵀJ` depends on the reference only (it is kept
//! per row and updated only where the pixels whose warp lands inside the
//! live plane change).
//!
//! **Step gain.** The inverse-compositional step assumes the live plane
//! responds to motion as the reference does. Entropy planes of a noisy live
//! image and a clean reference do not: their contrast differs (on the
//! paper scenario the live CEI responds about 1.8× as strongly), and the
//! plain step overshoots, oscillating at a ratio `1 − k` per iteration. The
//! step is therefore taken as `g·Δa`, with the response `k` measured by the
//! secant of successive steps (`Δa' ≈ (1 − k·g)·Δa`, projected in the
//! `ΣJᵀJ` metric), `g = 1/k` clamped to [0.25, 2], carried from level to
//! level. A step that raises the mean squared residual is undone and retried
//! at half the gain (twice at most), unless it was already below 0.1 level
//! pixels, which is the noise floor.
//!
//! **Where each part lives**: [`config`] the settings, [`pyramid`] the
//! levels and the reference side of a level, [`warp`] the estimate as a
//! plane-to-plane warp and the rows' inside intervals, [`moments`] `ΣJᵀJ`
//! per row, [`residuals`] `ΣJᵀe` and `Σe²` (and the trimming mask),
//! [`solve`] one level of Gauss–Newton with the step gain, [`check`] the
//! input and output checks; this file runs the levels coarse to fine.

mod check;
mod config;
mod moments;
mod pyramid;
mod residuals;
mod solve;
pub(crate) mod warp;

use entropy_image::{Mapped, Par};

use crate::{Affine, ModelKind, MotionError, MotionEstimate};

thread_local! {
    /// Each thread's planes of its last estimate, reused by the next one
    /// (see [`Workspace`]).
    static WORKSPACE: std::cell::RefCell<Workspace> = std::cell::RefCell::default();
}
pub(crate) use check::{check_pair, check_planes, finite_estimate};
pub use config::DirectConfig;
use pyramid::{RefLevel, Workspace};
use residuals::trim_mask;
use warp::{PlaneWarp, row_interval};

/// Estimates the affine between two planes directly (no flow field). See the
/// module docs for the formulation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DirectEstimator {
    /// Settings.
    pub config: DirectConfig,
}

impl DirectEstimator {
    /// With [`DirectConfig::defaults`].
    #[must_use]
    pub fn new(config: DirectConfig) -> Self {
        Self { config }
    }

    /// Estimate the affine from `reference` to `live` (planes of the same
    /// transform, same size and pixel map), starting from the identity.
    ///
    /// # Errors
    /// Planes of different sizes or maps, non-finite samples, a plane too
    /// small, textureless planes, a singular system at the finest level.
    pub fn estimate(
        &self,
        reference: &Mapped,
        live: &Mapped,
        par: Par,
    ) -> Result<MotionEstimate, MotionError> {
        self.estimate_from(reference, live, &Affine::identity(), par)
    }

    /// As [`DirectEstimator::estimate`], starting from `initial`.
    ///
    /// # Errors
    /// As [`DirectEstimator::estimate`]; also a non-finite `initial`.
    pub fn estimate_from(
        &self,
        reference: &Mapped,
        live: &Mapped,
        initial: &Affine,
        par: Par,
    ) -> Result<MotionEstimate, MotionError> {
        self.config.validate()?;
        check_pair(reference, live)?;
        if !initial.is_finite() {
            return Err(MotionError::BadAffine {
                a: initial.a,
                why: "initial estimate is not finite",
            });
        }
        if reference.plane.width() < 4 || reference.plane.height() < 4 {
            return Err(MotionError::PlaneTooSmall {
                width: reference.plane.width(),
                height: reference.plane.height(),
                min: 4,
                what: "direct estimator",
            });
        }
        let pixels = reference.plane.width() as usize * reference.plane.height() as usize;
        // (not reentrant today; a nested estimate would get its own)
        crate::with_kept_workspace(&WORKSPACE, pixels, |workspace| {
            self.estimate_in(workspace, reference, live, initial, par)
        })
    }

    /// [`DirectEstimator::estimate_from`] after the checks, its planes in
    /// `workspace`.
    fn estimate_in(
        &self,
        workspace: &mut Workspace,
        reference: &Mapped,
        live: &Mapped,
        initial: &Affine,
        par: Par,
    ) -> Result<MotionEstimate, MotionError> {
        let min = self.config.min_level_size.max(4);
        workspace.build(reference, live, self.config.levels, min as usize);
        let Workspace {
            reference: ref_levels,
            live: live_levels,
            gradients,
            scratch,
            coords,
        } = workspace;
        let centre = reference.map.source_centre();
        coords.resize_with(ref_levels.len(), Default::default);
        for (coords, level) in coords.iter_mut().zip(ref_levels.iter()) {
            coords.fill(level, centre);
        }
        let mut affine = *initial;
        let mut gain = 1.0;
        let n_levels = ref_levels.len();
        let mut finest = None;
        for level in (0..n_levels).rev() {
            let rl = RefLevel::new(
                &ref_levels[level],
                &gradients[level],
                &coords[level],
                centre,
                level,
            );
            let result =
                self.run_level(&rl, &live_levels[level], (affine, gain), None, scratch, par);
            match result {
                Ok(r) => {
                    if level == 0 {
                        finest = Some((r, rl));
                    } else {
                        affine = r.affine;
                        gain = r.gain;
                    }
                }
                // a coarse level without enough structure is skipped
                Err(e) if level > 0 => {
                    let _ = e;
                }
                Err(e) => return Err(e),
            }
        }
        let Some((mut result, rl)) = finest else {
            return Err(MotionError::BadAffine {
                a: affine.a,
                why: "finest level produced no estimate",
            });
        };
        let n_points = result.count;
        if let Some(k) = self.config.robust_k {
            for _ in 0..self.config.robust_rounds {
                let warp =
                    PlaneWarp::new(&result.affine, rl.level.map(), live_levels[0].map(), centre);
                let intervals: Vec<_> = (0..rl.level.height())
                    .map(|i| row_interval(&rl, &live_levels[0], &warp, i))
                    .collect();
                let mask = trim_mask(&rl, &live_levels[0], &warp, &intervals, k);
                result = self.run_level(
                    &rl,
                    &live_levels[0],
                    (result.affine, result.gain),
                    Some(&mask),
                    scratch,
                    par,
                )?;
            }
        }
        let dof = (result.count as f64 - 6.0).max(1.0);
        let variance = result.sse / dof;
        // the factor of the last level run: `result`'s
        let mut inverse = [0.0; 36];
        match scratch.factor.as_mut() {
            Some(factor) => factor.inverse_into(&mut inverse),
            None => {
                return Err(MotionError::BadAffine {
                    a: result.affine.a,
                    why: "finest level produced no estimate",
                });
            }
        }
        let mut covariance = [[0.0; 6]; 6];
        for (i, row) in covariance.iter_mut().enumerate() {
            for (j, value) in row.iter_mut().enumerate() {
                *value = variance * inverse[i * 6 + j];
            }
        }
        let rms_intensity = (result.sse / result.count.max(1) as f64).sqrt();
        finite_estimate(
            MotionEstimate {
                affine: result.affine,
                covariance,
                n_points,
                n_inliers: result.count,
                rms: rms_intensity / result.gradient_energy.sqrt(),
                model: ModelKind::Affine,
                status: crate::Status::Ok,
                confidence: 0.0,
            },
            "direct",
        )
    }
}
