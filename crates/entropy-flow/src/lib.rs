//! Entropy flow: Lucas–Kanade between two planes (paper eq. 4–7).
//!
//! The planes are any output of an `entropy_image::PlaneTransform` (IEI, CEI
//! or the identity); this crate never knows which.
//!
//! # Equations
//!
//! Constancy of the plane value `H` along the motion gives the entropy-flow
//! constraint (eq. 4) `H_x·u + H_y·v + H_t = 0`. Over a window Ω of
//! `(2r+1)²` pixels around each point, with Gaussian weights
//! `W(x) = exp(−|x − x₀|²/2σ²)` normalised to `ΣW² = 1`, the flow minimises
//! (eq. 5) `ε = Σ_Ω W²·(H_x u + H_y v + H_t)²`, whose solution (eq. 6–7) is
//! `(AᵀW²A)·(u, v)ᵀ = AᵀW²B` with `A` the rows `∇H(x_i)` of the **reference**
//! plane and `B = −H_t = H_ref − H_live`. The 2×2 system is solved in closed
//! form. If the smaller eigenvalue of `G = AᵀW²A`,
//! `λ_min = (g_xx + g_yy)/2 − √(((g_xx − g_yy)/2)² + g_xy²)`, is under
//! [`LkConfig::min_eigenvalue`] the point is
//! [`InvalidReason::SmallEigenvalue`] and carries no flow.
//!
//! Gradients are Scharr's 3×3 kernel by default ([`Gradient`]). Measured on
//! analytic textures, Scharr and central differences converge to the same
//! points (the fixed point of the iteration does not depend on the
//! gradient, only its speed does): median error 0.054 vs 0.054 px on a
//! (2.4, 1.3) px shift; Scharr is kept for its better behaviour under noise.
//!
//! # Pyramid and iteration (beyond the paper)
//!
//! Both planes are reduced by 2 per level with the binomial kernel
//! `[1 4 6 4 1]/16` (coarse pixel `(x, y)` at fine pixel `(2x, 2y)`). On each
//! level, starting from twice the coarser result, the displacement `d` is
//! refined (Bouguet): sample the live plane bilinearly at `x + d` over the
//! window, solve `G·δ = Σ W²∇H_ref (H_ref(x) − H_live(x + d))`, `d += δ`, until
//! `|δ| <` [`LkConfig::epsilon`] or [`LkConfig::iterations`]. Coarse levels
//! are tracked on the grid thinned by 2 per level (the same spacing in that
//! level's pixels), each fine point inheriting from its nearest coarse point:
//! this keeps the coarse work at a third of the fine work. A coarse level that
//! fails (small eigenvalue, window off the padded plane) hands its guess down
//! unchanged; only the finest level decides validity. `levels = 1,
//! iterations = 1` ([`LkConfig::paper`]) is the paper's single-step estimate.
//!
//! Accuracy: an integer shift is recovered to ~0.001 px; sub-pixel shifts to a
//! median 0.05 px per point on textures with 8-px detail, limited by bilinear
//! sampling (zero-mean across points, so a global fit averages it away).
//!
//! # Conventions
//!
//! The flow maps **reference → live**: the feature at `(x, y)` of the
//! reference is at `(x + u, y + v)` in the live plane. Points lie on a grid of
//! [`LkConfig::grid_spacing`] plane pixels (default 8) with a margin of one
//! window radius; with [`PointSelection::NonZeroReference`] points where the
//! reference is zero are reported as [`InvalidReason::ZeroPlane`]. Output
//! positions and flow are in **source pixels**: positions through
//! `Mapped::map.to_source`, flow multiplied by `map.step`.
//!
//! # Examples
//!
//! ```
//! use entropy_flow::{FlowEstimator, LucasKanade, Par};
//! use entropy_image::{plane_from_vec, Identity, PlaneTransform};
//!
//! // A smooth texture and the same texture moved by (1.5, -0.5) pixels.
//! let texture = |x: f64, y: f64| 0.5 + 0.2 * (0.3 * x + 0.1 * y).sin() + 0.2 * (0.25 * y - 0.05 * x).cos();
//! let render = |dx: f64, dy: f64| {
//!     let data = (0..64 * 64).map(|i| texture((i % 64) as f64 - dx, (i / 64) as f64 - dy) as f32).collect();
//!     plane_from_vec(64, 64, data)
//! };
//! let reference = Identity.apply(&render(0.0, 0.0)?, Par::Seq)?;
//! let live = Identity.apply(&render(1.5, -0.5)?, Par::Seq)?;
//! let lk = LucasKanade::new(entropy_flow::LkConfig { levels: 3, ..Default::default() })?;
//! let flow = lk.estimate(&reference, &live, Par::Seq)?;
//! let centre = flow.valid_points().min_by(|a, b| {
//!     ((a.x - 31.5).abs() + (a.y - 31.5).abs()).total_cmp(&((b.x - 31.5).abs() + (b.y - 31.5).abs()))
//! });
//! let p = centre.ok_or("no valid point")?;
//! assert!((p.u - 1.5).abs() < 0.05 && (p.v + 0.5).abs() < 0.05, "{p:?}");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod config;
mod error;
mod field;
mod lk;

pub use config::{Gradient, LkConfig, PointSelection};
pub use entropy_image::{Mapped, Par};
pub use error::FlowError;
pub use field::{FlowField, FlowPoint, InvalidReason, PointStatus};
pub use lk::LucasKanade;

/// Estimates a flow field from a reference plane to a live plane. Both must
/// come from the same transform on source images of the same size.
pub trait FlowEstimator: Send + Sync {
    /// The flow mapping reference pixels to live pixels, in source pixels.
    ///
    /// # Errors
    /// Planes of different sizes or maps, or planes too small for the window.
    fn estimate(&self, reference: &Mapped, live: &Mapped, par: Par)
    -> Result<FlowField, FlowError>;
}

impl<T: FlowEstimator + ?Sized> FlowEstimator for Box<T> {
    fn estimate(
        &self,
        reference: &Mapped,
        live: &Mapped,
        par: Par,
    ) -> Result<FlowField, FlowError> {
        (**self).estimate(reference, live, par)
    }
}
