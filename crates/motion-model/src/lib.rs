//! Global motion from flow: the six-parameter affine of the paper (eq. 8–10).

mod affine;
mod error;

pub use affine::Affine;
pub use entropy_flow::FlowField;
pub use entropy_image::{Par, Plane};
pub use error::MotionError;

/// Which motion model produced an estimate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ModelKind {
    /// Six-parameter affine.
    Affine,
    /// Four-parameter similarity (scale, rotation, translation).
    Similarity,
}

/// A fitted global motion.
#[derive(Clone, Debug, PartialEq)]
pub struct MotionEstimate {
    /// The motion, always expressed as a full affine.
    pub affine: Affine,
    /// Covariance of `affine.a` (6×6, row-major), in the units of `a`.
    pub covariance: [[f64; 6]; 6],
    /// Points (or pixels) that entered the fit before outlier rejection.
    pub n_points: usize,
    /// Points kept after outlier rejection.
    pub n_inliers: usize,
    /// RMS residual over the inliers, source pixels.
    pub rms: f64,
    /// The model fitted.
    pub model: ModelKind,
}

/// Fits a global motion to a flow field.
pub trait MotionFit: Send + Sync {
    /// # Errors
    /// Too few valid points, a singular system, non-finite flow.
    fn fit(&self, flow: &FlowField) -> Result<MotionEstimate, MotionError>;
}

/// The whole measurement: from a reference image and a live image (raw
/// intensities, same size) to their global motion. Implemented by the
/// flow-then-fit pipeline, the direct estimator and the re-transforming
/// estimator; the navigation simulator speaks only this trait.
pub trait Aligner: Send + Sync {
    /// # Errors
    /// Any error of the transform, the flow or the fit.
    fn align(&self, reference: &Plane, live: &Plane, par: Par) -> Result<MotionEstimate, MotionError>;
}
