//! Measurement sources: the image path (scene + aligner) and the oracle.

use entropy_image::{Par, Plane};
use motion_model::{
    Affine, Aligner, GroundSampling, MotionEstimate, PoseOffset, Status, affine_from_pose,
    pose_offset, pose_offset_with_covariance,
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

/// Covariance of a measured offset `(dx, dy, dz, dyaw)`, row-major 4×4, in
/// the world frame of [`Measurement::offset`]: m², m·rad and rad².
pub type MeasurementCovariance = [[f64; 4]; 4];

/// One measured offset of the carrier from its planned pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement {
    /// Measured `true − planned`, world metres (and radians).
    pub offset: PoseDelta,
    /// The fit it came from, when there was one.
    pub fit: Option<FitSummary>,
    /// The covariance of `offset` the source reports (the aligner's
    /// parameter covariance carried through the pose conversion,
    /// [`offset_covariance_from_affine`]), `None` when it has none.
    pub covariance: Option<MeasurementCovariance>,
    /// Whether the source trusts it (`motion_model::Status`; the loop flies
    /// an unreliable one on prediction when the tracker says so).
    pub status: Status,
    /// The source's confidence in `[0, 1]` (the aligner's `|ρ|`), 0 when
    /// not assessed.
    pub confidence: f64,
}

impl Measurement {
    /// A reliable measurement of `offset` with no fit, no covariance and
    /// confidence 0.
    #[must_use]
    pub fn from_offset(offset: PoseDelta) -> Self {
        Self {
            offset,
            fit: None,
            covariance: None,
            status: Status::Ok,
            confidence: 0.0,
        }
    }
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

/// The covariance of [`offset_from_affine`]'s offset given the 6×6
/// covariance of the affine parameters (`MotionEstimate::covariance`, in the
/// units of `a`: centred source pixels): motion-model's
/// [`pose_offset_with_covariance`] gives `Σ` of `(dx, dy, z_live, ψ)` in the
/// reference image frame (metres through `gsd(z_live)`, radians); the world
/// offset is `T·(dx, dy, z_live, ψ) + const` with `T` the rotation by the
/// reference heading on `(dx, dy)` (and `dz = z_live − z_ref`, `z_ref`
/// known), so its covariance is `T Σ Tᵀ`.
///
/// # Errors
/// As [`offset_from_affine`]; a non-finite covariance.
pub fn offset_covariance_from_affine(
    affine: &Affine,
    covariance: &[[f64; 6]; 6],
    reference: &Pose,
    sampling: &GroundSampling,
) -> Result<MeasurementCovariance, NavError> {
    let (_, image) = pose_offset_with_covariance(affine, covariance, reference.z_m, sampling)?;
    let (sin, cos) = reference.yaw_rad.sin_cos();
    let t = [
        [cos, -sin, 0.0, 0.0],
        [sin, cos, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ];
    let mut world = [[0.0; 4]; 4];
    for (i, row) in world.iter_mut().enumerate() {
        for (j, value) in row.iter_mut().enumerate() {
            let mut sum = 0.0;
            for (p, image_row) in image.iter().enumerate() {
                for (q, entry) in image_row.iter().enumerate() {
                    sum += t[i][p] * entry * t[j][q];
                }
            }
            *value = sum;
        }
    }
    Ok(world)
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
///
/// With [`OracleMeasure::reporting_covariance`] it also reports a covariance:
/// its noise's own (`σ_t²` on `a3`, `a6`; `σ_s²` on `a1`, `a5` and their
/// covariance, the same draw moving both) carried through
/// [`offset_covariance_from_affine`] and scaled — 1 is honest, below 1
/// under-reports. A filter whose `R` comes from an honest oracle is
/// consistent (NEES and NIS means at their degrees of freedom).
#[derive(Clone, Debug)]
pub struct OracleMeasure {
    sampling: GroundSampling,
    translation_noise: Normal<f64>,
    scale_noise: Normal<f64>,
    rng: ChaCha8Rng,
    bounds_m: Option<[f64; 4]>,
    reported_covariance_scale: Option<f64>,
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
            reported_covariance_scale: None,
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
            reported_covariance_scale: None,
        })
    }

    /// Reports `scale ×` the covariance of its own noise with every
    /// measurement (1 = honest, < 1 = optimistic, > 1 = pessimistic).
    ///
    /// # Errors
    /// A negative or non-finite scale.
    pub fn reporting_covariance(self, scale: f64) -> Result<Self, NavError> {
        if !(scale.is_finite() && scale >= 0.0) {
            return Err(NavError::InvalidConfig {
                field: "oracle.reported_covariance_scale",
                value: scale.to_string(),
                reason: "must be finite and non-negative",
            });
        }
        Ok(Self {
            reported_covariance_scale: Some(scale),
            ..self
        })
    }

    /// The covariance of the affine noise, times `scale`.
    fn affine_covariance(&self, scale: f64) -> [[f64; 6]; 6] {
        let var_t = self.translation_noise.std_dev().powi(2) * scale;
        let var_s = self.scale_noise.std_dev().powi(2) * scale;
        let mut c = [[0.0; 6]; 6];
        for (i, j) in [(0, 0), (0, 4), (4, 0), (4, 4)] {
            c[i][j] = var_s;
        }
        c[2][2] = var_t;
        c[5][5] = var_t;
        c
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
        let covariance = self
            .reported_covariance_scale
            .map(|scale| {
                offset_covariance_from_affine(
                    &affine,
                    &self.affine_covariance(scale),
                    planned,
                    &self.sampling,
                )
            })
            .transpose()?;
        Ok(Measurement {
            offset,
            fit: Some(FitSummary {
                affine: affine.a,
                n_points: 0,
                n_inliers: 0,
                rms: 0.0,
            }),
            covariance,
            status: Status::Ok,
            confidence: 1.0,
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

thread_local! {
    /// The reference and live images of [`ImageMeasure`]'s steps, kept per
    /// thread from step to step.
    static STEP_IMAGES: std::cell::RefCell<[Plane; 2]> =
        std::cell::RefCell::new([Plane::new(0, 0), Plane::new(0, 0)]);
}

/// Images of more pixels than this are not kept in [`STEP_IMAGES`].
const MAX_KEPT_IMAGE_PX: usize = 1024 * 1024;

/// `work` on the thread's two kept step images (new ones when they are in
/// use); images above [`MAX_KEPT_IMAGE_PX`] are dropped afterwards.
fn with_step_images<R>(
    work: impl FnOnce(&mut [Plane; 2]) -> Result<R, NavError>,
) -> Result<R, NavError> {
    STEP_IMAGES.with(|cell| match cell.try_borrow_mut() {
        Ok(mut images) => {
            let result = work(&mut images);
            for image in images.iter_mut() {
                if image.len() > MAX_KEPT_IMAGE_PX {
                    *image = Plane::new(0, 0);
                }
            }
            result
        }
        Err(_) => work(&mut [Plane::new(0, 0), Plane::new(0, 0)]),
    })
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
        let prior = prior
            .filter(|p| p.is_finite())
            .and_then(|p| affine_between(planned, &planned.moved_by(p), &self.sampling).ok());
        // both images in the thread's kept planes (or borrowed from the
        // scene): no image allocated per step
        let estimate = with_step_images(|[reference_out, live_out]| {
            let reference =
                self.scene
                    .render_shared_into(planned, Role::Reference, step, reference_out)?;
            let live = self
                .scene
                .render_shared_into(truth, Role::Live, step, live_out)?;
            Ok(self
                .aligner
                .align_from(reference, live, prior.as_ref(), self.par)?)
        })?;
        let offset = offset_from_affine(&estimate.affine, planned, &self.sampling)?;
        // A non-finite parameter covariance leaves the measurement without
        // one (the fixed R), it does not fail it.
        let covariance = offset_covariance_from_affine(
            &estimate.affine,
            &estimate.covariance,
            planned,
            &self.sampling,
        )
        .ok()
        .filter(|c| c.iter().flatten().all(|v| v.is_finite()));
        Ok(Measurement {
            offset,
            fit: Some(FitSummary::from(&estimate)),
            covariance,
            status: estimate.status,
            confidence: estimate.confidence,
        })
    }

    fn contains(&self, planned: &Pose, truth: &Pose) -> bool {
        self.scene.contains(planned, Role::Reference) && self.scene.contains(truth, Role::Live)
    }
}
