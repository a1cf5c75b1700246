//! The Lucas–Kanade configuration and its documented defaults.

use crate::FlowError;

/// Which finite-difference kernel gives the reference plane's spatial
/// gradients `∂H/∂x`, `∂H/∂y`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "snake_case")
)]
#[non_exhaustive]
pub enum Gradient {
    /// Central differences, `(H(x+1) − H(x−1)) / 2`.
    Central,
    /// Scharr's 3×3 kernel `[3 10 3]ᵀ·[−1 0 1] / 32`: the same slope on a ramp
    /// as central differences, with cross-smoothing that makes it closer to
    /// rotation-invariant and less noise-sensitive. The default (see the crate
    /// docs for the measured comparison).
    #[default]
    Scharr,
}

/// Where flow points are placed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "snake_case")
)]
#[non_exhaustive]
pub enum PointSelection {
    /// Every grid point.
    #[default]
    Grid,
    /// Only grid points where the reference plane is non-zero; the others are
    /// reported as [`InvalidReason::ZeroPlane`](crate::InvalidReason::ZeroPlane)
    /// without any work. Meant for sparse planes such as a thresholded CEI.
    #[cfg_attr(feature = "serde", serde(alias = "nonzero"))]
    NonZeroReference,
}

/// Parameters of [`LucasKanade`](crate::LucasKanade).
///
/// [`LkConfig::default`] is the pyramidal, iterative estimator (Bouguet);
/// [`LkConfig::paper`] the paper's single-step estimate (one level, one
/// iteration).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(default, deny_unknown_fields)
)]
pub struct LkConfig {
    /// Radius `r` of the square window Ω, `(2r+1)²` pixels. Default 4.
    pub window_radius: usize,
    /// Standard deviation of the Gaussian window `W`, pixels. Default 2.
    pub window_sigma: f32,
    /// Spacing of the point grid, in plane pixels. Default 8 (961 points on a
    /// 256² plane: enough for a six-parameter fit, and about 0.8 ms of flow).
    pub grid_spacing: usize,
    /// Which grid points are examined. Default [`PointSelection::Grid`].
    pub points: PointSelection,
    /// Gradient kernel. Default [`Gradient::Scharr`].
    pub gradient: Gradient,
    /// Pyramid levels, 1 = no pyramid. Default 4 (a 256² plane is tracked on
    /// 32², 64², 128², 256²; displacements of ±20 px become ±2.5 px at the top).
    pub levels: usize,
    /// Most refinement iterations per level. Default 10.
    pub iterations: usize,
    /// Stop refining a level once the update is shorter than this, in that
    /// level's pixels. Default 0.01.
    pub epsilon: f32,
    /// A point whose structure matrix `AᵀW²A` (window normalised to
    /// `ΣW² = 1`, so in plane units² per pixel²) has its smaller eigenvalue
    /// under this is invalid. Default 1e-6 (a gradient of about 0.001 per
    /// pixel on a plane in [0, 1]).
    pub min_eigenvalue: f32,
}

impl Default for LkConfig {
    /// The pyramidal estimator with the defaults listed on each field.
    fn default() -> Self {
        Self {
            window_radius: 4,
            window_sigma: 2.0,
            grid_spacing: 8,
            points: PointSelection::Grid,
            gradient: Gradient::Scharr,
            levels: 4,
            iterations: 10,
            epsilon: 0.01,
            min_eigenvalue: 1e-6,
        }
    }
}

impl LkConfig {
    /// The paper's estimate (eq. 5–7): one level, one closed-form step, the
    /// other fields as in [`LkConfig::default`].
    #[must_use]
    pub fn paper() -> Self {
        Self {
            levels: 1,
            iterations: 1,
            ..Self::default()
        }
    }

    /// Check every field's domain.
    ///
    /// # Errors
    /// [`FlowError::InvalidParameter`] naming the first bad field.
    pub fn validate(&self) -> Result<(), FlowError> {
        let bad = |name, value: f64, expected| {
            Err(FlowError::InvalidParameter {
                name,
                value,
                expected,
            })
        };
        if self.window_radius == 0 || self.window_radius > 64 {
            return bad("window_radius", self.window_radius as f64, "1..=64");
        }
        if !(self.window_sigma.is_finite() && self.window_sigma > 0.0) {
            return bad(
                "window_sigma",
                f64::from(self.window_sigma),
                "finite and > 0",
            );
        }
        if self.grid_spacing == 0 {
            return bad("grid_spacing", 0.0, ">= 1");
        }
        if self.levels == 0 || self.levels > 16 {
            return bad("levels", self.levels as f64, "1..=16");
        }
        if self.iterations == 0 {
            return bad("iterations", 0.0, ">= 1");
        }
        if !(self.epsilon.is_finite() && self.epsilon >= 0.0) {
            return bad("epsilon", f64::from(self.epsilon), "finite and >= 0");
        }
        if !(self.min_eigenvalue.is_finite() && self.min_eigenvalue >= 0.0) {
            return bad(
                "min_eigenvalue",
                f64::from(self.min_eigenvalue),
                "finite and >= 0",
            );
        }
        Ok(())
    }
}
