//! The three [`Aligner`]s: flow then fit, direct, and re-transforming.

use std::borrow::Cow;

use entropy_flow::FlowEstimator;
use entropy_image::sample::PlaneView;
use entropy_image::{Mapped, Par, PixelMap, Plane, PlaneTransform};

use crate::assess::{AssessConfig, assess_estimate};
use crate::direct::finite_estimate;
use crate::{Affine, Aligner, DirectEstimator, MotionError, MotionEstimate, MotionFit};

/// Estimates the global motion between two transformed planes (same
/// transform, same map). Implemented by [`DirectEstimator`],
/// [`EccEstimator`](crate::EccEstimator) and [`FlowThenFit`]; the inner step
/// of [`RetransformAligner`].
pub trait PlaneMotion: Send + Sync {
    /// The affine from `reference` to `live`, in centred source pixels.
    ///
    /// # Errors
    /// Whatever the estimator reports.
    fn estimate_planes(
        &self,
        reference: &Mapped,
        live: &Mapped,
        par: Par,
    ) -> Result<MotionEstimate, MotionError>;
}

impl PlaneMotion for DirectEstimator {
    fn estimate_planes(
        &self,
        reference: &Mapped,
        live: &Mapped,
        par: Par,
    ) -> Result<MotionEstimate, MotionError> {
        self.estimate(reference, live, par)
    }
}

/// A flow estimator followed by a flow fit, as one [`PlaneMotion`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FlowThenFit<F, M> {
    /// Any flow estimator (pyramidal Lucas–Kanade in this workspace).
    pub flow: F,
    /// [`AffineFit`](crate::AffineFit) or [`SimilarityFit`](crate::SimilarityFit).
    pub fit: M,
}

impl<F: FlowEstimator, M: MotionFit> PlaneMotion for FlowThenFit<F, M> {
    fn estimate_planes(
        &self,
        reference: &Mapped,
        live: &Mapped,
        par: Par,
    ) -> Result<MotionEstimate, MotionError> {
        let field = self.flow.estimate(reference, live, par)?;
        self.fit.fit(&field)
    }
}

/// The transform of one image, naming it (`"reference"` or `"live"`) on
/// failure.
fn transform_one<'t, T: PlaneTransform + ?Sized>(
    transform: &'t T,
    image: &Plane,
    which: &'static str,
    par: Par,
) -> Result<Cow<'t, Mapped>, MotionError> {
    transform
        .apply_shared(image, par)
        .map_err(|source| MotionError::Transform { which, source })
}

/// The transforms of both images (borrowed where the transform holds them,
/// see [`PlaneTransform::apply_shared`]).
pub(crate) fn transform_pair<'t, T: PlaneTransform + ?Sized>(
    transform: &'t T,
    reference: &Plane,
    live: &Plane,
    par: Par,
) -> Result<(Cow<'t, Mapped>, Cow<'t, Mapped>), MotionError> {
    Ok((
        transform_one(transform, reference, "reference", par)?,
        transform_one(transform, live, "live", par)?,
    ))
}

/// The planes [`with_transformed_pair`] transforms into, kept per thread.
struct PairPlanes([Mapped; 2]);

impl Default for PairPlanes {
    fn default() -> Self {
        let empty = || Mapped {
            plane: Plane::new(0, 0),
            map: PixelMap::identity(0, 0),
        };
        Self([empty(), empty()])
    }
}

thread_local! {
    /// The thread's [`PairPlanes`].
    static PAIR_PLANES: std::cell::RefCell<PairPlanes> =
        std::cell::RefCell::new(PairPlanes::default());
}

/// `work` on the transforms of both images ([`transform_pair`]'s planes,
/// bit for bit), made in the thread's kept planes or borrowed where the
/// transform holds them ([`PlaneTransform::apply_shared_into`]): no plane
/// allocated per call. Planes above [`crate::MAX_KEPT_WORKSPACE_PX`] pixels
/// are not kept.
pub(crate) fn with_transformed_pair<T: PlaneTransform + ?Sized, R>(
    transform: &T,
    reference: &Plane,
    live: &Plane,
    par: Par,
    work: impl FnOnce(&Mapped, &Mapped) -> Result<R, MotionError>,
) -> Result<R, MotionError> {
    let pixels = reference.width() as usize * reference.height() as usize;
    crate::with_kept_workspace(&PAIR_PLANES, pixels, |PairPlanes([r_out, l_out])| {
        let r = transform
            .apply_shared_into(reference, par, r_out)
            .map_err(|source| MotionError::Transform {
                which: "reference",
                source,
            })?;
        let l = transform
            .apply_shared_into(live, par, l_out)
            .map_err(|source| MotionError::Transform {
                which: "live",
                source,
            })?;
        work(r, l)
    })
}

pub(crate) fn check_images(reference: &Plane, live: &Plane) -> Result<(), MotionError> {
    if reference.dimensions() != live.dimensions() {
        return Err(MotionError::SizeMismatch {
            reference_w: reference.width(),
            reference_h: reference.height(),
            live_w: live.width(),
            live_h: live.height(),
            what: "images",
        });
    }
    Ok(())
}

/// Transform both images, compute the flow, fit the model: the paper's
/// pipeline.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FlowFitAligner<T, F, M> {
    /// IEI, CEI or identity.
    pub transform: T,
    /// The flow estimator.
    pub flow: F,
    /// The fit.
    pub fit: M,
}

impl<T: PlaneTransform, F: FlowEstimator, M: MotionFit> Aligner for FlowFitAligner<T, F, M> {
    fn align(
        &self,
        reference: &Plane,
        live: &Plane,
        par: Par,
    ) -> Result<MotionEstimate, MotionError> {
        check_images(reference, live)?;
        with_transformed_pair(&self.transform, reference, live, par, |r, l| {
            let field = self.flow.estimate(r, l, par)?;
            let estimate = self.fit.fit(&field)?;
            // the shared assessment, default thresholds
            Ok(assess_estimate(estimate, r, l, &AssessConfig::defaults()))
        })
    }
}

/// Transform both images and estimate the affine directly between the planes.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DirectAligner<T> {
    /// IEI, CEI or identity.
    pub transform: T,
    /// The direct estimator.
    pub estimator: DirectEstimator,
}

impl<T: PlaneTransform> Aligner for DirectAligner<T> {
    fn align(
        &self,
        reference: &Plane,
        live: &Plane,
        par: Par,
    ) -> Result<MotionEstimate, MotionError> {
        check_images(reference, live)?;
        with_transformed_pair(&self.transform, reference, live, par, |r, l| {
            // the estimator checks the pair and the finiteness of its result
            let estimate = self.estimator.estimate(r, l, par)?;
            Ok(assess_estimate(estimate, r, l, &AssessConfig::defaults()))
        })
    }
}

/// Settings of [`RetransformAligner`].
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RetransformConfig {
    /// Re-transform rounds at most after the initial estimate.
    pub max_rounds: usize,
    /// Stop when a round's residual motion moves no image corner by more
    /// than this, source pixels.
    pub tolerance_px: f64,
    /// Extra pixels shaved off each side of the valid crop (see
    /// [`RetransformAligner`]) so later, sub-pixel corrections stay inside.
    pub crop_margin_px: u32,
}

impl RetransformConfig {
    /// Defaults: 3 rounds, 0.01 px, a 2 px margin.
    #[must_use]
    pub fn defaults() -> Self {
        Self {
            max_rounds: 3,
            tolerance_px: 0.01,
            crop_margin_px: 2,
        }
    }

    /// Check the fields on their own.
    pub(crate) fn validate(&self) -> Result<(), MotionError> {
        if !(self.tolerance_px.is_finite() && self.tolerance_px >= 0.0) {
            return Err(MotionError::InvalidParameter {
                name: "tolerance_px",
                value: self.tolerance_px,
                why: "must be finite and non-negative",
            });
        }
        Ok(())
    }
}

impl Default for RetransformConfig {
    fn default() -> Self {
        Self::defaults()
    }
}

/// Warps the live **raw image** toward the reference with the current
/// estimate, recomputes the transform of the warped image, estimates the
/// residual motion between the reference's transform and the warped live's
/// transform, and composes it into the estimate: `A ← A ∘ B`, because the
/// warped live is `L_w(c) = L(A(c))` and the residual `B` has
/// `L_w(B(c)) ≈ R(c)`, hence `L(A(B(c))) ≈ R(c)`.
///
/// Why this is unbiased at convergence while fitting the transformed planes
/// is not: the entropy blocks are fixed in pixels, so for a zoom the entropy
/// image of the zoomed image is not the zoomed entropy image (each block
/// covers a different patch of ground) and the planes `T(R)` and `T(L)` are
/// not warps of each other — an estimate from them is biased. Here, when
/// `A` is the true motion, `L∘A` equals `R` up to noise and interpolation, so
/// `T(L∘A) ≈ T(R)` whatever `T` does to a zoom, the residual estimate is zero
/// and the truth is a fixed point.
///
/// Pixels warped from outside the live image: the estimate is computed on a
/// **crop**. After the initial estimate `A₀` (by `initial` on `T(R)`, `T(L)`),
/// the largest axis-aligned rectangle of reference pixels whose warp under
/// `A₀` lies inside the live image is found (shrunk by `crop_margin_px`); the
/// reference crop is transformed once, and each round warps only that
/// rectangle (a sample that a later round's estimate sends outside is clamped
/// to the border, which the margin makes rare). The crop's pixel map keeps
/// the full image's size, so all affines stay centred on the full image.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RetransformAligner<T, E> {
    /// IEI, CEI or identity.
    pub transform: T,
    /// Estimator of the initial motion between `T(R)` and `T(L)` (e.g. a full
    /// pyramid).
    pub initial: E,
    /// Estimator of each round's residual motion (small; e.g. one or two
    /// pyramid levels).
    pub residual: E,
    /// Rounds and tolerance.
    pub config: RetransformConfig,
}

/// Inclusive integer rectangle `[x0, x1] × [y0, y1]` of reference pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CropRect {
    /// First column.
    pub x0: u32,
    /// First row.
    pub y0: u32,
    /// Last column.
    pub x1: u32,
    /// Last row.
    pub y1: u32,
}

/// The largest axis-aligned rectangle of reference pixels (within
/// `width × height`) whose image under `affine` (centred coordinates) lies in
/// `[0, w−1] × [0, h−1]` of the live image, shrunk by `margin` on each side;
/// `None` when nothing remains.
#[must_use]
pub fn valid_crop(affine: &Affine, width: u32, height: u32, margin: u32) -> Option<CropRect> {
    let inverse = affine.inverse()?;
    let (cx, cy) = (
        (f64::from(width) - 1.0) / 2.0,
        (f64::from(height) - 1.0) / 2.0,
    );
    let (wm, hm) = (f64::from(width) - 1.0, f64::from(height) - 1.0);
    // the live corners pulled back into the reference
    let back = |x: f64, y: f64| {
        let (u, v) = inverse.map_point(x - cx, y - cy);
        (u + cx, v + cy)
    };
    let (tl, tr, bl, br) = (back(0.0, 0.0), back(wm, 0.0), back(0.0, hm), back(wm, hm));
    let mut x0 = tl.0.max(bl.0).max(0.0).ceil();
    let mut x1 = tr.0.min(br.0).min(wm).floor();
    let mut y0 = tl.1.max(tr.1).max(0.0).ceil();
    let mut y1 = bl.1.min(br.1).min(hm).floor();
    let inside = |x: f64, y: f64| {
        let (u, v) = affine.map_point(x - cx, y - cy);
        let (u, v) = (u + cx, v + cy);
        (-1e-9..=wm + 1e-9).contains(&u) && (-1e-9..=hm + 1e-9).contains(&v)
    };
    // a rotation slants the edges: shrink until all four corners are inside
    while x0 <= x1 && y0 <= y1 {
        if inside(x0, y0) && inside(x1, y0) && inside(x0, y1) && inside(x1, y1) {
            break;
        }
        x0 += 1.0;
        y0 += 1.0;
        x1 -= 1.0;
        y1 -= 1.0;
    }
    let m = f64::from(margin);
    let (x0, y0, x1, y1) = (x0 + m, y0 + m, x1 - m, y1 - m);
    if !(x0.is_finite() && y0.is_finite() && x1.is_finite() && y1.is_finite()) || x1 < x0 || y1 < y0
    {
        return None;
    }
    Some(CropRect {
        x0: x0 as u32,
        y0: y0 as u32,
        x1: x1 as u32,
        y1: y1 as u32,
    })
}

/// The pixels of `image` inside `rect`.
fn crop(image: &Plane, rect: CropRect) -> Plane {
    let (w, h) = (rect.x1 - rect.x0 + 1, rect.y1 - rect.y0 + 1);
    Plane::from_fn(w, h, |x, y| *image.get_pixel(x + rect.x0, y + rect.y0))
}

/// `out(c) = live(A(c))` for the reference pixels `c` of `rect` (bilinear;
/// samples outside `live` clamped to its border).
#[must_use]
pub fn warp_crop(live: &Plane, affine: &Affine, rect: CropRect) -> Plane {
    let (w, h) = (rect.x1 - rect.x0 + 1, rect.y1 - rect.y0 + 1);
    let Some(view) = PlaneView::of_plane(live) else {
        return Plane::new(w, h);
    };
    let (cx, cy) = (
        (view.width() as f64 - 1.0) / 2.0,
        (view.height() as f64 - 1.0) / 2.0,
    );
    let mut out = Vec::with_capacity(w as usize * h as usize);
    let (m, t) = affine.matrix();
    for i in 0..h {
        let yc = f64::from(rect.y0 + i) - cy;
        for j in 0..w {
            let xc = f64::from(rect.x0 + j) - cx;
            let x = m[0][0] * xc + m[0][1] * yc + t[0] + cx;
            let y = m[1][0] * xc + m[1][1] * yc + t[1] + cy;
            out.push(view.bilinear_clamped(x, y));
        }
    }
    Plane::from_raw(w, h, out).unwrap_or_else(|| Plane::new(w, h))
}

/// Transform a crop and give its map the full image's frame.
fn transform_crop<T: PlaneTransform>(
    transform: &T,
    image: &Plane,
    rect: CropRect,
    full: [u32; 2],
    which: &'static str,
    par: Par,
) -> Result<Mapped, MotionError> {
    let mut m = transform_one(transform, image, which, par)?.into_owned();
    let offset = PixelMap {
        origin: [f64::from(rect.x0), f64::from(rect.y0)],
        step: [1.0, 1.0],
        source_size: full,
    };
    m.map = offset.then(&m.map);
    Ok(m)
}

impl<T: PlaneTransform, E: PlaneMotion> Aligner for RetransformAligner<T, E> {
    fn align(
        &self,
        reference: &Plane,
        live: &Plane,
        par: Par,
    ) -> Result<MotionEstimate, MotionError> {
        check_images(reference, live)?;
        let (r, l) = transform_pair(&self.transform, reference, live, par)?;
        let assess = |e: MotionEstimate| {
            finite_estimate(e, "retransform")
                .map(|e| assess_estimate(e, &r, &l, &AssessConfig::defaults()))
        };
        let mut estimate = self.initial.estimate_planes(&r, &l, par)?;
        if self.config.max_rounds == 0 {
            return assess(estimate);
        }
        let (w, h) = reference.dimensions();
        let Some(rect) = valid_crop(&estimate.affine, w, h, self.config.crop_margin_px) else {
            return assess(estimate);
        };
        let r_crop = transform_crop(
            &self.transform,
            &crop(reference, rect),
            rect,
            [w, h],
            "reference",
            par,
        )?;
        let (half_w, half_h) = (f64::from(w) / 2.0, f64::from(h) / 2.0);
        for _ in 0..self.config.max_rounds {
            let warped = warp_crop(live, &estimate.affine, rect);
            let l_crop = transform_crop(&self.transform, &warped, rect, [w, h], "live", par)?;
            let residual = self.residual.estimate_planes(&r_crop, &l_crop, par)?;
            let step = residual.affine;
            estimate = MotionEstimate {
                affine: estimate.affine.compose(&step),
                ..residual
            };
            if step.max_corner_flow(half_w, half_h) < self.config.tolerance_px {
                break;
            }
        }
        assess(estimate)
    }
}
