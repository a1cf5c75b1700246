//! Global motion from two images or from a flow field: the six-parameter
//! affine of Huang, Liu & Liu (2015, eq. 8–10) with the automatic outlier
//! threshold, a four-parameter similarity, a direct (flow-free) estimator, a
//! re-transforming estimator, and the conversion to a pose offset.
//!
//! # The model (paper eq. 8)
//!
//! `u(x, y) = a1·x + a2·y + a3`, `v(x, y) = a4·x + a5·y + a6`: the flow from
//! reference pixels to live pixels, with `x`, `y` in **source** pixels
//! relative to the image centre `((w − 1)/2, (h − 1)/2)`, so a pure zoom has
//! no translation part.
//!
//! # Fits of a flow field (eq. 9–10)
//!
//! [`AffineFit`]: with `X = [x y 1]` over the valid points, the u and v
//! parameters solve the shared normal equations `XᵀX·α_u = Xᵀu`,
//! `XᵀX·α_v = Xᵀv` (eq. 10) by a Cholesky factorisation in faer — never an
//! explicit inverse; the covariance `σ²·(XᵀX)⁻¹` comes from solving
//! `XᵀX·C = I`. Coordinates are divided by `max(w, h)/2` before the solve so
//! the normal matrix is well conditioned; a condition number above
//! `1e12` is [`MotionError::Singular`]. Outliers go by the automatic
//! threshold `median + k·1.4826·MAD` of the residual norms, refit until the
//! inlier set is stable ([`AffineFitConfig`]). [`SimilarityFit`] fits
//! `x' = s·R(θ)·x + t` exactly (it is linear in `s·cos θ − 1`, `s·sin θ`, `t`).
//!
//! # Direct estimation
//!
//! [`DirectEstimator`] solves the six parameters straight from
//! `Hx·u + Hy·v + Ht = 0` over all pixels of two planes, Gauss–Newton coarse
//! to fine with bilinear warping of the live plane (Bergen et al. 1992), in
//! centred source coordinates through each plane's `PixelMap`.
//!
//! # Aligners
//!
//! [`FlowFitAligner`] (transform, flow, fit), [`DirectAligner`] (transform,
//! direct estimate) and [`RetransformAligner`] (warp the live raw image with
//! the current estimate, re-transform it, estimate the residual, compose)
//! implement [`Aligner`], which the navigation speaks.
//!
//! # Pose offset
//!
//! [`pose_offset`]: `s = 1 + (a1 + a5)/2` (the similarity part's scale when
//! rotated), `z_live = z_ref / s`, `ΔXY = −gsd(z_live)·R(ψ)·(a3, a6)` with
//! `gsd(z) = 2.8 m·z / 2000 m` by default ([`GroundSampling`]); frames in
//! the [`pose_offset`] module docs.
//!
//! # Examples
//!
//! ```
//! use entropy_image::{Identity, Par, plane_from_vec};
//! use motion_model::{Aligner, DirectAligner, DirectEstimator, GroundSampling, pose_offset};
//!
//! // a smooth texture, and the same texture seen 1.5 px further right and 0.75 px down
//! let texture = |x: f64, y: f64| {
//!     0.5 + 0.2 * (0.31 * x + 0.17 * y).sin() + 0.15 * (0.23 * y - 0.41 * x + 1.0).sin()
//!         + 0.1 * (0.53 * x + 0.37 * y + 2.0).sin()
//! };
//! let n = 96u32;
//! let sample = |dx: f64, dy: f64| {
//!     let data = (0..n * n)
//!         .map(|k| texture(f64::from(k % n) - dx, f64::from(k / n) - dy) as f32)
//!         .collect();
//!     plane_from_vec(n, n, data)
//! };
//! let (reference, live) = (sample(0.0, 0.0)?, sample(1.5, 0.75)?);
//! let aligner = DirectAligner { transform: Identity, estimator: DirectEstimator::default() };
//! let estimate = aligner.align(&reference, &live, Par::Seq)?;
//! let (tx, ty) = estimate.affine.translation();
//! assert!((tx - 1.5).abs() < 0.01 && (ty - 0.75).abs() < 0.01);
//! let offset = pose_offset(&estimate.affine, 2000.0, &GroundSampling::paper())?;
//! assert!((offset.dx_m + 1.5 * 2.8).abs() < 0.05);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod affine;
mod aligners;
pub mod assess;
mod direct;
mod ecc;
mod error;
mod fit;
mod global_ecc;
mod linalg;
mod memo;
pub mod pose;
mod spec;

pub use affine::Affine;

/// The direct and ECC estimators keep each thread's planes, pyramids and
/// buffers of its last estimate for the next one (no allocation nor zeroing
/// per call). ECC's holds about ten `f32` per reference pixel (by its
/// buffers: six planes of the finest level and its pyramid, two sample
/// buffers), so some 40 MB at 1024². After an estimate whose reference plane
/// has more pixels than this, they are released instead: a one-off large pair does not pin its memory for the
/// thread's life. Results do not depend on it (only storage is kept).
pub const MAX_KEPT_WORKSPACE_PX: usize = 1024 * 1024;

/// Run `estimate` on this thread's kept workspace in `key` (a fresh one when
/// it is in use: a nested estimate on the same thread), and release the kept
/// one afterwards when the reference plane has more than
/// [`MAX_KEPT_WORKSPACE_PX`] pixels.
pub(crate) fn with_kept_workspace<W: Default + 'static, R>(
    key: &'static std::thread::LocalKey<std::cell::RefCell<W>>,
    pixels: usize,
    estimate: impl FnOnce(&mut W) -> R,
) -> R {
    key.with(|cell| match cell.try_borrow_mut() {
        Ok(mut workspace) => {
            let result = estimate(&mut workspace);
            if pixels > MAX_KEPT_WORKSPACE_PX {
                *workspace = W::default();
            }
            result
        }
        Err(_) => estimate(&mut W::default()),
    })
}
pub use aligners::{
    CropRect, DirectAligner, FlowFitAligner, FlowThenFit, PlaneMotion, RetransformAligner,
    RetransformConfig, valid_crop, warp_crop,
};
pub use assess::{
    AssessConfig, Assessment, Sharpness, Status, Unreliable, assess_estimate, assess_planes,
    check_sharpness, corner_std, peak_sharpness,
};
pub use direct::{DirectConfig, DirectEstimator};
pub use ecc::{
    DEFAULT_CLUSTER_PX, DEFAULT_REFIT_MIN_SHEAR_PX, EccAligner, EccConfig, EccEstimator, EccModel,
    MAX_ECC_CHANNELS,
};
pub use entropy_flow::FlowField;
pub use entropy_image::{Par, Plane};
pub use error::MotionError;
pub use fit::{AffineFit, AffineFitConfig, MAD_TO_SIGMA, SimilarityFit};
pub use global_align::FeatureConfig;
pub use global_align::{GlobalConfig, SimilarityEstimate};
pub use global_ecc::{
    DEFAULT_GLOBAL_CANDIDATES, DEFAULT_ORIENTATION_MIN_ZNCC, FeatureStage, GlobalEccAligner,
    GlobalEccOutcome, GlobalMode, IntensityRefine, OrientationStage,
};
pub use linalg::MAX_CONDITION;
pub use memo::{MemoTransform, TransformMemo};
pub use pose::{
    GroundSampling, PoseCovariance, PoseOffset, affine_from_pose, pose_offset,
    pose_offset_with_covariance,
};
pub use spec::{AlignerSpec, EccPlane, EntropyModelKind, EstimatorKind, TransformKind};

/// Which motion model produced an estimate (or, in an [`AlignerSpec`], is
/// fitted).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum ModelKind {
    /// Six-parameter affine.
    #[default]
    Affine,
    /// Four-parameter similarity (scale, rotation, translation).
    Similarity,
    /// Two-parameter translation.
    Translation,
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
    /// RMS residual over the inliers, source pixels. For the direct
    /// estimator: the RMS intensity residual divided by the RMS gradient
    /// magnitude (the displacement it is worth along the gradient).
    pub rms: f64,
    /// The model fitted.
    pub model: ModelKind,
    /// Whether the estimate can be trusted; set by the estimator (e.g. not
    /// converged) and by the shared assessment every [`Aligner`] runs
    /// ([`assess_estimate`]). An estimator used on its own reports
    /// [`Status::Ok`] unless it found a problem itself.
    pub status: Status,
    /// `|ρ|` of the reference against the warped live plane over the
    /// overlap, in `[0, 1]` (see [`assess`]); 0 when not assessed.
    pub confidence: f64,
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
    fn align(
        &self,
        reference: &Plane,
        live: &Plane,
        par: Par,
    ) -> Result<MotionEstimate, MotionError>;

    /// As [`Aligner::align`], given a prior estimate of the motion (e.g. the
    /// navigation filter's prediction as an affine, [`affine_from_pose`]).
    /// The default ignores the prior and calls [`Aligner::align`], so an
    /// aligner that cannot use one computes exactly what it always did; the
    /// ECC aligners start from it ([`EccAligner`], [`GlobalEccAligner`]).
    ///
    /// # Errors
    /// As [`Aligner::align`].
    fn align_from(
        &self,
        reference: &Plane,
        live: &Plane,
        prior: Option<&Affine>,
        par: Par,
    ) -> Result<MotionEstimate, MotionError> {
        let _ = prior;
        self.align(reference, live, par)
    }
}

impl<T: Aligner + ?Sized> Aligner for Box<T> {
    fn align(
        &self,
        reference: &Plane,
        live: &Plane,
        par: Par,
    ) -> Result<MotionEstimate, MotionError> {
        (**self).align(reference, live, par)
    }

    fn align_from(
        &self,
        reference: &Plane,
        live: &Plane,
        prior: Option<&Affine>,
        par: Par,
    ) -> Result<MotionEstimate, MotionError> {
        (**self).align_from(reference, live, prior, par)
    }
}

impl<T: Aligner + ?Sized> Aligner for std::sync::Arc<T> {
    fn align(
        &self,
        reference: &Plane,
        live: &Plane,
        par: Par,
    ) -> Result<MotionEstimate, MotionError> {
        (**self).align(reference, live, par)
    }

    fn align_from(
        &self,
        reference: &Plane,
        live: &Plane,
        prior: Option<&Affine>,
        par: Par,
    ) -> Result<MotionEstimate, MotionError> {
        (**self).align_from(reference, live, prior, par)
    }
}

impl<T: MotionFit + ?Sized> MotionFit for Box<T> {
    fn fit(&self, flow: &FlowField) -> Result<MotionEstimate, MotionError> {
        (**self).fit(flow)
    }
}

#[cfg(test)]
mod kept_workspace_tests {
    use super::{MAX_KEPT_WORKSPACE_PX, with_kept_workspace};
    use std::cell::RefCell;

    thread_local! {
        static KEPT: RefCell<Vec<u8>> = const { RefCell::new(Vec::new()) };
    }

    #[test]
    fn a_workspace_is_kept_up_to_the_bound_released_above_it_and_fresh_when_nested() {
        // kept: the next estimate finds the storage (and the values) of the last
        with_kept_workspace(&KEPT, MAX_KEPT_WORKSPACE_PX, |w| w.resize(1000, 7));
        let seen = with_kept_workspace(&KEPT, 16, |w| (w.len(), w.capacity()));
        assert_eq!(seen.0, 1000);
        assert!(seen.1 >= 1000);
        // nested: a fresh one, the kept one untouched
        let nested = with_kept_workspace(&KEPT, 16, |_| {
            with_kept_workspace(&KEPT, 16, |inner: &mut Vec<u8>| inner.len())
        });
        assert_eq!(nested, 0);
        // above the bound: released after the estimate
        let during = with_kept_workspace(&KEPT, MAX_KEPT_WORKSPACE_PX + 1, |w| w.len());
        assert_eq!(during, 1000);
        let after = with_kept_workspace(&KEPT, 16, |w| (w.len(), w.capacity()));
        assert_eq!(after, (0, 0));
    }
}
