//! [`DirectConfig`]: the direct estimator's settings and their checks.

use crate::MotionError;

/// Most pyramid levels of [`DirectConfig`] (a 2¹⁵ reduction is beyond any
/// image; the same bound as Lucas–Kanade's).
const MAX_LEVELS: usize = 16;

/// Settings of [`DirectEstimator`](super::DirectEstimator).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DirectConfig {
    /// Pyramid levels at most (1 = full resolution only). Each level halves
    /// the plane by 2×2 averaging; a displacement of `d` source pixels is
    /// `d / 2^(levels−1)` at the coarsest level, where Gauss–Newton needs it
    /// to be about a pixel or two.
    pub levels: usize,
    /// A level is built only while its smaller side stays at least this.
    pub min_level_size: u32,
    /// Gauss–Newton iterations per level at most.
    pub max_iterations: usize,
    /// Stop a level when the update moves no corner of the image by more
    /// than this, in source pixels times the level's step.
    pub tolerance_px: f64,
    /// Smallest mean squared gradient `|∇R|²` (per source pixel²) over the
    /// used pixels of the finest level; below it the planes are textureless.
    pub min_gradient_energy: f64,
    /// Optional trimming at the finest level: after convergence, pixels with
    /// `|e| > median + k·1.4826·MAD` are dropped and the level re-run,
    /// `robust_rounds` times. `None` is plain least squares.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub robust_k: Option<f64>,
    /// Trimming rounds when `robust_k` is set.
    pub robust_rounds: usize,
}

impl DirectConfig {
    /// Defaults: 5 levels (down to 16² from 256², so ±20 px is ±1.25 px at
    /// the top), levels no smaller than 12 px, 30 iterations per level,
    /// tolerance 0.01 px (below the estimator's accuracy on rendered pairs,
    /// about 0.02 px; a tighter one only spends iterations at the noise
    /// floor), minimum gradient energy 1e-10, no trimming.
    #[must_use]
    pub fn defaults() -> Self {
        Self {
            levels: 5,
            min_level_size: 12,
            max_iterations: 30,
            tolerance_px: 1e-2,
            min_gradient_energy: 1e-10,
            robust_k: None,
            robust_rounds: 2,
        }
    }

    /// Check every field's domain.
    pub(crate) fn validate(&self) -> Result<(), MotionError> {
        if !(1..=MAX_LEVELS).contains(&self.levels) {
            return Err(MotionError::InvalidParameter {
                name: "levels",
                value: self.levels as f64,
                why: "must be in 1..=16",
            });
        }
        if self.min_level_size < 2 {
            return Err(MotionError::InvalidParameter {
                name: "min_level_size",
                value: f64::from(self.min_level_size),
                why: "must be at least 2 pixels",
            });
        }
        if self.max_iterations == 0 {
            return Err(MotionError::InvalidParameter {
                name: "max_iterations",
                value: 0.0,
                why: "need at least one iteration",
            });
        }
        if !(self.tolerance_px.is_finite() && self.tolerance_px >= 0.0) {
            return Err(MotionError::InvalidParameter {
                name: "tolerance_px",
                value: self.tolerance_px,
                why: "must be finite and non-negative",
            });
        }
        if !(self.min_gradient_energy.is_finite() && self.min_gradient_energy >= 0.0) {
            return Err(MotionError::InvalidParameter {
                name: "min_gradient_energy",
                value: self.min_gradient_energy,
                why: "must be finite and non-negative",
            });
        }
        if let Some(k) = self.robust_k
            && !(k.is_finite() && k > 0.0)
        {
            return Err(MotionError::InvalidParameter {
                name: "robust_k",
                value: k,
                why: "must be finite and positive",
            });
        }
        Ok(())
    }
}

impl Default for DirectConfig {
    fn default() -> Self {
        Self::defaults()
    }
}
