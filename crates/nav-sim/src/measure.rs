//! Measurement sources: the image path (scene + aligner) and the oracle.

use entropy_image::Par;
use motion_model::{
    Affine, Aligner, GroundSampling, MotionEstimate, PoseOffset, affine_from_pose, pose_offset,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::{NavError, Pose, PoseDelta, Role, Scene};

/// A summary of the motion fit behind a measurement, for the records.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FitSummary {
    /// `[a1, …, a6]` (centred source pixels).
    pub affine: [f64; 6],
    /// Points that entered the fit.
    pub n_points: usize,
    /// Points kept after outlier rejection.
    pub n_inliers: usize,
    /// RMS residual of the inliers.
    pub rms: f64,
}

impl From<&MotionEstimate> for FitSummary {
    fn from(estimate: &MotionEstimate) -> Self {
        Self {
            affine: estimate.affine.a,
            n_points: estimate.n_points,
            n_inliers: estimate.n_inliers,
            rms: estimate.rms,
        }
    }
}

/// One measured offset of the carrier from its planned pose.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Measurement {
    /// Measured `true − planned`, world metres (and radians).
    pub offset: PoseDelta,
    /// The fit it came from, when there was one.
    pub fit: Option<FitSummary>,
}

/// A source of offset measurements for the navigation loop.
///
/// The loop hands it the planned pose and the true pose of the step: the
/// image path uses the true pose only to *render* the live image (what the
/// camera physically sees), the oracle reads the offset off directly.
pub trait Measure {
    /// The offset `true − planned` as measured at step `step`.
    ///
    /// # Errors
    /// Any failure of rendering, alignment or conversion; the loop flies
    /// that step on prediction and records why.
    fn measure(
        &mut self,
        planned: &Pose,
        truth: &Pose,
        step: usize,
    ) -> Result<Measurement, NavError>;

    /// As [`Measure::measure`], given the filter's predicted offset
    /// `truth − planned` (the loop's prior). The default ignores it; the
    /// image path hands it to the aligner as a starting affine
    /// ([`Aligner::align_from`], which aligners that cannot use a prior
    /// ignore, so their measurements are unchanged).
    ///
    /// # Errors
    /// As [`Measure::measure`].
    fn measure_from(
        &mut self,
        planned: &Pose,
        truth: &Pose,
        step: usize,
        prior: Option<&PoseDelta>,
    ) -> Result<Measurement, NavError> {
        let _ = prior;
        self.measure(planned, truth, step)
    }

    /// Whether a measurement is possible at all (both images on the map).
    /// A `false` ends the run with [`crate::RunStatus::LeftMap`].
    fn contains(&self, planned: &Pose, truth: &Pose) -> bool {
        let _ = (planned, truth);
        true
    }
}

/// The world offset `live − reference` from an affine between a reference
/// image taken at `reference` and a live image: motion-model's
/// [`pose_offset`] (`s = 1 + (a1 + a5)/2`,
/// `z_live = z_ref/s`, `ΔXY = −gsd(z_live)·(a3, a6)`, with the rotation part
/// giving the yaw), its image-frame `ΔXY` turned into the world by the
/// reference heading.
///
/// # Errors
/// A non-finite affine or a non-positive scale.
pub fn offset_from_affine(
    affine: &Affine,
    reference: &Pose,
    sampling: &GroundSampling,
) -> Result<PoseDelta, NavError> {
    let offset = pose_offset(affine, reference.z_m, sampling)?;
    let (sin, cos) = reference.yaw_rad.sin_cos();
    Ok(PoseDelta {
        dx_m: cos * offset.dx_m - sin * offset.dy_m,
        dy_m: sin * offset.dx_m + cos * offset.dy_m,
        dz_m: offset.z_live_m - reference.z_m,
        dyaw_rad: offset.yaw_rad,
    })
}

/// The exact affine a live camera at `truth` produces against a reference
/// at `reference` (the inverse of [`offset_from_affine`]).
///
/// # Errors
/// A non-positive altitude.
pub fn affine_between(
    reference: &Pose,
    truth: &Pose,
    sampling: &GroundSampling,
) -> Result<Affine, NavError> {
    let world = truth.offset_from(reference);
    let (sin, cos) = reference.yaw_rad.sin_cos();
    let offset = PoseOffset {
        dx_m: cos * world.dx_m + sin * world.dy_m,
        dy_m: -sin * world.dx_m + cos * world.dy_m,
        z_live_m: truth.z_m,
        yaw_rad: world.dyaw_rad,
    };
    Ok(affine_from_pose(&offset, reference.z_m, sampling)?)
}

/// The oracle: the exact affine from the true and planned poses, optionally
/// perturbed (Gaussian noise on the translation `(a3, a6)` in pixels and on
/// the scale), converted back to an offset the way the image path does.
#[derive(Clone, Debug)]
pub struct OracleMeasure {
    sampling: GroundSampling,
    translation_noise: Normal<f64>,
    scale_noise: Normal<f64>,
    rng: ChaCha8Rng,
    bounds_m: Option<[f64; 4]>,
}

impl OracleMeasure {
    /// The exact oracle.
    #[must_use]
    pub fn exact(sampling: GroundSampling) -> Self {
        // σ = 0 is always a valid normal distribution.
        let zero = Normal::new(0.0, 0.0).unwrap_or_else(|_| unreachable!("σ = 0 is valid"));
        Self {
            sampling,
            translation_noise: zero,
            scale_noise: zero,
            rng: ChaCha8Rng::seed_from_u64(0),
            bounds_m: None,
        }
    }

    /// An oracle whose affine carries noise: σ `translation_sigma_px` on
    /// `a3` and `a6`, σ `scale_sigma` on `a1 = a5`.
    ///
    /// # Errors
    /// A negative or non-finite sigma.
    pub fn noisy(
        sampling: GroundSampling,
        translation_sigma_px: f64,
        scale_sigma: f64,
        seed: u64,
    ) -> Result<Self, NavError> {
        let normal = |field: &'static str, sigma: f64| {
            Normal::new(0.0, sigma).map_err(|_| NavError::InvalidConfig {
                field,
                value: sigma.to_string(),
                reason: "must be finite and non-negative",
            })
        };
        Ok(Self {
            sampling,
            translation_noise: normal("oracle.translation_sigma_px", translation_sigma_px)?,
            scale_noise: normal("oracle.scale_sigma", scale_sigma)?,
            rng: ChaCha8Rng::seed_from_u64(seed),
            bounds_m: None,
        })
    }

    /// Ends the run when the true or planned pose leaves
    /// `[x_min, y_min, x_max, y_max]` (metres).
    #[must_use]
    pub fn with_bounds(self, bounds_m: [f64; 4]) -> Self {
        Self {
            bounds_m: Some(bounds_m),
            ..self
        }
    }
}

impl Measure for OracleMeasure {
    fn measure(
        &mut self,
        planned: &Pose,
        truth: &Pose,
        _step: usize,
    ) -> Result<Measurement, NavError> {
        let mut affine = affine_between(planned, truth, &self.sampling)?;
        let ds = self.scale_noise.sample(&mut self.rng);
        affine.a[0] += ds;
        affine.a[4] += ds;
        affine.a[2] += self.translation_noise.sample(&mut self.rng);
        affine.a[5] += self.translation_noise.sample(&mut self.rng);
        let offset = offset_from_affine(&affine, planned, &self.sampling)?;
        Ok(Measurement {
            offset,
            fit: Some(FitSummary {
                affine: affine.a,
                n_points: 0,
                n_inliers: 0,
                rms: 0.0,
            }),
        })
    }

    fn contains(&self, planned: &Pose, truth: &Pose) -> bool {
        match self.bounds_m {
            None => true,
            Some([x0, y0, x1, y1]) => [planned, truth]
                .iter()
                .all(|p| p.x_m >= x0 && p.x_m <= x1 && p.y_m >= y0 && p.y_m <= y1),
        }
    }
}

/// The real measurement: render the reference image at the planned pose and
/// the live image at the true pose, align them, convert the affine to an
/// offset with [`offset_from_affine`].
#[derive(Clone, Debug)]
pub struct ImageMeasure<S, A> {
    /// Renders both images.
    pub scene: S,
    /// Any aligner (flow + fit, direct, re-transforming).
    pub aligner: A,
    /// The camera's ground sampling law (must match the scene's camera).
    pub sampling: GroundSampling,
    /// Parallelism handed to the aligner.
    pub par: Par,
}

impl<S: Scene, A: Aligner> Measure for ImageMeasure<S, A> {
    fn measure(
        &mut self,
        planned: &Pose,
        truth: &Pose,
        step: usize,
    ) -> Result<Measurement, NavError> {
        self.measure_from(planned, truth, step, None)
    }

    /// The prior offset becomes the affine a camera at `planned + prior`
    /// would see ([`affine_between`]); a prior that gives none (a
    /// non-positive altitude) is dropped.
    fn measure_from(
        &mut self,
        planned: &Pose,
        truth: &Pose,
        step: usize,
        prior: Option<&PoseDelta>,
    ) -> Result<Measurement, NavError> {
        let reference = self.scene.render(planned, Role::Reference, step)?;
        let live = self.scene.render(truth, Role::Live, step)?;
        let prior = prior
            .filter(|p| p.is_finite())
            .and_then(|p| affine_between(planned, &planned.moved_by(p), &self.sampling).ok());
        let estimate = self
            .aligner
            .align_from(&reference, &live, prior.as_ref(), self.par)?;
        let offset = offset_from_affine(&estimate.affine, planned, &self.sampling)?;
        Ok(Measurement {
            offset,
            fit: Some(FitSummary::from(&estimate)),
        })
    }

    fn contains(&self, planned: &Pose, truth: &Pose) -> bool {
        self.scene.contains(planned, Role::Reference) && self.scene.contains(truth, Role::Live)
    }
}
