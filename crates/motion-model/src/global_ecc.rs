//! [`GlobalEccAligner`]: a global similarity (FFT phase correlation and
//! Fourier–Mellin, crate `global-align`) followed by the local ECC
//! refinement — any yaw, zoom 0.5–2×, shifts up to half the side, and an
//! honest status.
//!
//! # Order of work (cost-aware)
//!
//! - **No prior** ([`GlobalMode::Auto`] or [`GlobalMode::Always`]): the
//!   global similarity of the two **raw** images (the stage was measured on
//!   raw images: 214/216 real windows at any yaw, zoom 0.8–1.25, shift
//!   ≤ 25 %; it detects a contrast inversion by the sign of its peak), then
//!   ECC from it on the transformed planes; when that is not `Ok`, from the
//!   next of up to [`GlobalEccAligner::candidates`] rotation–scale peaks in
//!   turn, until one is. When the global stage is
//!   unreliable (`psr <` [`global_align::MIN_RELIABLE_PSR`]) or fails, ECC
//!   from the identity is tried too and the better result kept.
//! - **A prior** ([`GlobalMode::Auto`]): ECC from the prior first; only if
//!   that result is not [`Status::Ok`] is the global stage run and ECC
//!   refined from it; the better of the two is kept (an `Ok` status first,
//!   then the higher confidence). [`GlobalMode::Always`] runs both starts.
//! - [`GlobalMode::Never`]: ECC from the prior, or the identity.
//! - **The feature start** ([`GlobalEccAligner::features`]): when no
//!   Fourier start (the candidates, then the translation-only phase
//!   correlation) gives an `Ok` refinement, and there is no prior (unless
//!   [`FeatureStage::with_prior`]), the similarity of matched oriented
//!   corners of the raw images ([`global_align::FeatureMatcher`]), when it
//!   is reliable, is refined by ECC over at most [`FeatureStage::levels`]
//!   levels (3: it starts within a few pixels, and the coarse levels of a
//!   scene with parallax blend its layers: over all levels three of the
//!   five forest pairs below end 5.2–12.4 px off again; 1 or 2 levels
//!   measured as 3), and kept when better.
//!   Measured with `cargo xtask align-real` (seeds 2026–2029, row "default
//!   without the feature start" for before): the consecutive drone frames
//!   5/15 → 0/15 beyond 5 px of the SIFT reference (the pairs are the
//!   same on every seed; the forest strip, 12–121 px off before, 1.3–3.5 px now, still flagged:
//!   its correlation stays at 0.14–0.28), far offsets 1/2/2/1 → 0/2/0/0
//!   failures, no other cell changed. It costs 15 ms at 256², 67 ms at 512² where it
//!   runs, nothing where a Fourier start is `Ok`; a navigation loop passes
//!   its prior, so `cargo xtask reproduce` is unchanged.
//!
//! Whatever the path, the status is the ECC refinement's own (converged,
//! correlation, conditioning, overlap, plausibility; [`crate::assess`]):
//! when the global stage was unreliable and no refinement is `Ok`, the
//! result is [`Status::Unreliable`].
//!
//! # Refinement on the intensities
//!
//! The gradient-magnitude plane is what makes the first estimate robust
//! across bands, sensors and inversion; where the raw intensities of the
//! two images are in fact related linearly (same band at another
//! resolution, a gain and gamma, an inversion), ECC on the intensities
//! themselves is the more accurate. So, when the estimate is `Ok` and
//! [`IntensityRefine::enabled`], ECC runs once more on the raw images
//! ([`Identity`]'s planes, read in place rather than copied; the same
//! [`EccConfig`](crate::EccConfig) with
//! [`IntensityRefine::levels`] levels) from it, and that estimate replaces
//! the first only when it is `Ok` itself and the two **agree**: their
//! largest corner difference is at most
//! [`IntensityRefine::max_disagreement_sigmas`] times
//! `sqrt(σ₁² + σ₂²)`, the two corner standard deviations of their
//! covariances, and `σ₂ ≤ σ₁` (an imprecise intensity estimate, e.g. under
//! shading that does not move with the scene, agrees easily because its σ
//! is large, and must not replace a precise one). A disagreement means the intensities carry a bias the
//! gradients do not (measured: Landsat 5 March vs December, where shading
//! moves the intensity optimum by ≈ 0.5–1 px), and the first estimate is
//! kept. The stage never changes a status: it only replaces an `Ok`
//! estimate by an `Ok` one that agrees with it. [`GlobalEccOutcome`] says
//! whether it did.
//!
//! Measured with `cargo xtask align-real` (the README's table, rows
//! "default" and "default without intensity refinement"): the medians fall
//! on the exact-truth columns (cross-resolution 0.491 → 0.263 px, any yaw
//! 0.067 → 0.043, far offset 0.073 → 0.035, same sensor 0.016 → 0.007,
//! gain-gamma 0.019 → 0.008; cross-band 0.141 → 0.149; cross-sensor/year
//! unchanged), with the same failures, flags and false alarms.
//!
//! # The FFT plans
//!
//! The global stage plans its FFTs per image size. The aligner keeps one
//! planned [`GlobalAligner`] behind a [`Mutex`]; a call that finds it busy
//! (another thread aligning at the same time) plans a fresh one rather than
//! wait, so the aligner is `Send + Sync` and never blocks.

use std::borrow::Cow;
use std::sync::Mutex;

use entropy_image::{GradientOrientation, Identity, Mapped, Par, Plane, PlaneTransform};
use global_align::{
    CandidateSearch, FeatureConfig, FeatureEstimate, FeatureMatcher, GlobalAligner, GlobalConfig,
    GlobalError, SimilarityEstimate,
};
use serde::{Deserialize, Serialize};

use crate::aligners::{check_images, transform_pair};
use crate::assess::{AssessConfig, Status, check_sharpness, corner_std};
use crate::{Affine, Aligner, EccEstimator, MotionError, MotionEstimate};

/// Default [`GlobalEccAligner::candidates`]: the rotation–scale peaks
/// refined at most. Measured on the far-offset and any-yaw columns of `cargo
/// xtask align-real` (module docs of `xtask/src/align_real.rs`): a far shift
/// leaves little common content and the true peak is then often the second
/// or third; the extra refinements run only when the stronger candidates'
/// are not `Ok`.
pub const DEFAULT_GLOBAL_CANDIDATES: usize = 3;

/// When the global stage runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum GlobalMode {
    /// Never: ECC from the prior or the identity only.
    Never,
    /// Without a prior, and when the refinement from the prior is not `Ok`.
    #[default]
    Auto,
    /// Always, beside the refinement from the prior when there is one.
    Always,
}

/// The refinement on the raw intensities after the plane's estimate (see
/// the module docs; the `[intensity_refine]` table of an
/// [`AlignerSpec`](crate::AlignerSpec), every key optional).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IntensityRefine {
    /// Run it (default true). Ignored when the plane is the intensities.
    pub enabled: bool,
    /// Pyramid levels of the refinement at most (it starts within the
    /// first estimate's accuracy, so 1 suffices).
    pub levels: usize,
    /// Largest corner difference of the two estimates accepted, in units of
    /// `sqrt(σ₁² + σ₂²)` of their corner standard deviations.
    pub max_disagreement_sigmas: f64,
}

impl IntensityRefine {
    /// On, 1 level, 2 σ. Measured on `cargo xtask align-real` (default
    /// aligner, medians in px of cross-sensor/year, cross-resolution, any
    /// yaw; the others by `--only spec: --spec 'intensity_refine = {
    /// max_disagreement_sigmas = 3.0 }'` and so on): 2 σ gives 0.450, 0.270,
    /// 0.039 (without the stage 0.450, 0.491, 0.067); 1 σ 0.450, 0.491,
    /// 0.065 (it accepts almost nothing); 3 σ 0.450, 0.270, 0.033 with one
    /// more cross-resolution failure, and it silent; `levels = 2` 0.450,
    /// 0.263, 0.043 at 2.3 M more instructions per 256² call. Without the
    /// precision condition `σ₂ ≤ σ₁` (a temporary change during development,
    /// no switch) 2 σ let the Landsat 5 cross-season intensity bias through
    /// (cross-sensor/year 0.487), and the shaded pairs of the test
    /// `the_intensity_refinement_is_kept_only_when_it_agrees` got worse.
    #[must_use]
    pub fn defaults() -> Self {
        Self {
            enabled: true,
            levels: 1,
            max_disagreement_sigmas: 2.0,
        }
    }

    /// Off.
    #[must_use]
    pub fn off() -> Self {
        Self {
            enabled: false,
            ..Self::defaults()
        }
    }

    /// Check every field.
    ///
    /// # Errors
    /// [`MotionError::InvalidParameter`] naming the first bad field.
    pub fn validate(&self) -> Result<(), MotionError> {
        if self.levels == 0 {
            return Err(MotionError::InvalidParameter {
                name: "levels",
                value: 0.0,
                why: "need at least one level",
            });
        }
        if !(self.max_disagreement_sigmas.is_finite() && self.max_disagreement_sigmas >= 0.0) {
            return Err(MotionError::InvalidParameter {
                name: "max_disagreement_sigmas",
                value: self.max_disagreement_sigmas,
                why: "must be finite and non-negative",
            });
        }
        Ok(())
    }

    /// Whether `refined` may replace `first` (both estimates of the same
    /// `width × height` pair): both `Ok`, their largest corner difference
    /// within the agreement bound, and `refined` at least as precise (its
    /// corner standard deviation at most `first`'s).
    #[must_use]
    pub fn accepts(
        &self,
        first: &MotionEstimate,
        refined: &MotionEstimate,
        width: u32,
        height: u32,
    ) -> bool {
        if !(first.status.is_ok() && refined.status.is_ok()) {
            return false;
        }
        let (half_w, half_h) = (f64::from(width) / 2.0, f64::from(height) / 2.0);
        let difference = Affine {
            a: std::array::from_fn(|k| refined.affine.a[k] - first.affine.a[k]),
        }
        .max_corner_flow(half_w, half_h);
        let sigma1 = corner_std(&first.covariance, half_w, half_h);
        let sigma2 = corner_std(&refined.covariance, half_w, half_h);
        let bound = self.max_disagreement_sigmas * sigma1.hypot(sigma2);
        // and only a more precise estimate replaces the first
        difference.is_finite() && bound.is_finite() && difference <= bound && sigma2 <= sigma1
    }
}

impl Default for IntensityRefine {
    fn default() -> Self {
        Self::defaults()
    }
}

/// The estimate of [`GlobalEccAligner::align_detailed`] and how it was
/// reached.
#[derive(Clone, Debug, PartialEq)]
pub struct GlobalEccOutcome {
    /// The final (refined, assessed) estimate.
    pub estimate: MotionEstimate,
    /// The global stage's candidate the kept refinement started from (the
    /// strongest when none was kept), when the stage ran and did not fail.
    pub global: Option<SimilarityEstimate>,
    /// Whether the global stage was run at all.
    pub global_ran: bool,
    /// Whether the estimate kept is the refinement from the global stage.
    pub from_global: bool,
    /// The feature-based estimate ([`FeatureStage`]), when that stage ran
    /// (every Fourier start's refinement was not `Ok`) and found one.
    pub features: Option<FeatureEstimate>,
    /// Whether the estimate kept is the refinement from the feature-based
    /// estimate.
    pub from_features: bool,
    /// Whether the estimate is the refinement on the raw intensities
    /// ([`IntensityRefine`]).
    pub intensity_refined: bool,
    /// Whether the ECC stage that gave the estimate ran on the orientation
    /// channels ([`GlobalEccAligner::orientation`]; with
    /// [`GlobalEccAligner::orientation_fallback`], only after the
    /// transform's plane gave no `Ok` estimate).
    pub orientation_used: bool,
}

/// The orientation ECC stage of a [`GlobalEccAligner`]: ECC over the two
/// channels of [`GradientOrientation`], remixed by `−2θ`
/// ([`EccEstimator::estimate_assessed_channels`]), judged as the aligner's
/// [`AssessConfig`] says but for the correlation threshold, which is the
/// stage's own (the pooled orientation `ρ` runs lower than the gradient
/// magnitude's on a true match).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OrientationStage {
    /// The planes.
    pub planes: GradientOrientation,
    /// Smallest `|ρ|` of the orientation channels accepted
    /// ([`AssessConfig::min_abs_zncc`] of this stage).
    pub min_abs_zncc: f64,
}

/// Default [`OrientationStage::min_abs_zncc`]. Measured (2026-12-22, `cargo
/// xtask align-real --spec 'ecc_plane = "orientation"'`, on the same cases
/// it was chosen on): with the gradient magnitude's 0.3, 15 of the 16
/// false alarms were low correlation at `ρ` 0.11–0.30, the 6 failures so
/// flagged at 0.02–0.15.
pub const DEFAULT_ORIENTATION_MIN_ZNCC: f64 = 0.2;

impl OrientationStage {
    /// [`GradientOrientation::defaults`], [`DEFAULT_ORIENTATION_MIN_ZNCC`].
    #[must_use]
    pub fn defaults() -> Self {
        Self {
            planes: GradientOrientation::defaults(),
            min_abs_zncc: DEFAULT_ORIENTATION_MIN_ZNCC,
        }
    }
}

impl Default for OrientationStage {
    fn default() -> Self {
        Self::defaults()
    }
}

/// The feature-based start ([`FeatureMatcher`]: oriented corners, binary
/// descriptors, RANSAC), tried when every Fourier start's refinement is not
/// `Ok` (the `[features]` table of an [`AlignerSpec`](crate::AlignerSpec),
/// every key optional).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FeatureStage {
    /// Run it (default true).
    pub enabled: bool,
    /// Run it also when a prior is given (default false: a navigation loop
    /// that loses the scene keeps its prior, and the stage costs 15 ms per
    /// 256² pair, far more than the rest; see the module docs).
    pub with_prior: bool,
    /// Pyramid levels of the ECC refinement from the feature estimate at
    /// most (it starts within a few pixels, and the coarse levels of a
    /// scene with parallax blend its layers).
    pub levels: usize,
    /// The matcher's settings.
    pub matcher: FeatureConfig,
}

impl FeatureStage {
    /// On without a prior, [`FeatureConfig::default`].
    #[must_use]
    pub fn defaults() -> Self {
        Self {
            enabled: true,
            with_prior: false,
            levels: 3,
            matcher: FeatureConfig::default(),
        }
    }

    /// Whether this is [`FeatureStage::defaults`] (kept out of a serialised
    /// spec).
    #[must_use]
    pub fn is_default(&self) -> bool {
        *self == Self::defaults()
    }

    /// # Errors
    /// [`MotionError::InvalidParameter`] naming the first bad field.
    pub fn validate(&self) -> Result<(), MotionError> {
        if self.levels == 0 {
            return Err(MotionError::InvalidParameter {
                name: "features.levels",
                value: 0.0,
                why: "must be at least 1",
            });
        }
        self.matcher.validate().map_err(global_error)
    }
}

impl Default for FeatureStage {
    fn default() -> Self {
        Self::defaults()
    }
}

/// Global similarity, then ECC refinement; see the module docs.
pub struct GlobalEccAligner<T> {
    /// The plane ECC refines on (the gradient magnitude by default).
    pub transform: T,
    /// When the global stage runs.
    pub mode: GlobalMode,
    /// The local refinement.
    pub estimator: EccEstimator,
    /// Thresholds of the status.
    pub assess: AssessConfig,
    /// Global candidates refined at most, strongest first, until one is
    /// `Ok` ([`DEFAULT_GLOBAL_CANDIDATES`]; 1 = the strongest only).
    pub candidates: usize,
    /// The refinement on the raw intensities ([`IntensityRefine::defaults`]:
    /// on).
    pub intensity_refine: IntensityRefine,
    /// Opt-in (`None` by default): run the ECC stage on the two
    /// doubled-angle orientation channels of the raw images
    /// ([`OrientationStage`]) instead of on `transform`'s plane, which then
    /// serves the peak-sharpness check only. The global stage and the
    /// intensity refinement are unchanged.
    pub orientation: Option<OrientationStage>,
    /// With [`GlobalEccAligner::orientation`]: run every stage on
    /// `transform`'s plane first, as without it, and the orientation
    /// channels only when that gives no `Ok` estimate; their estimate
    /// replaces it only when it is `Ok` (off by default: the orientation
    /// channels replace the plane's ECC stage).
    pub orientation_fallback: bool,
    /// The feature-based start when no Fourier start's refinement is `Ok`
    /// ([`FeatureStage::defaults`]: on, without a prior only).
    pub features: FeatureStage,
    config: GlobalConfig,
    planned: Mutex<Option<GlobalAligner>>,
}

impl<T: std::fmt::Debug> std::fmt::Debug for GlobalEccAligner<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GlobalEccAligner")
            .field("transform", &self.transform)
            .field("mode", &self.mode)
            .field("estimator", &self.estimator)
            .field("assess", &self.assess)
            .field("candidates", &self.candidates)
            .field("intensity_refine", &self.intensity_refine)
            .field("orientation", &self.orientation)
            .field("orientation_fallback", &self.orientation_fallback)
            .field("features", &self.features)
            .field("global", &self.config)
            .finish_non_exhaustive()
    }
}

impl<T: Clone> Clone for GlobalEccAligner<T> {
    fn clone(&self) -> Self {
        Self {
            transform: self.transform.clone(),
            mode: self.mode,
            estimator: self.estimator,
            assess: self.assess,
            candidates: self.candidates,
            intensity_refine: self.intensity_refine,
            orientation: self.orientation,
            orientation_fallback: self.orientation_fallback,
            features: self.features,
            config: self.config,
            planned: Mutex::new(None),
        }
    }
}

/// A global-stage configuration error as a motion-model error.
fn global_error(error: GlobalError) -> MotionError {
    match error {
        GlobalError::InvalidConfig {
            field,
            value,
            expected,
        } => MotionError::InvalidParameter {
            name: field,
            value,
            why: expected,
        },
        _ => MotionError::InvalidParameter {
            name: "global",
            value: f64::NAN,
            why: "invalid global-stage configuration",
        },
    }
}

/// `a` is better than `b`: an `Ok` status first, then the confidence.
fn better(a: &MotionEstimate, b: &MotionEstimate) -> bool {
    match (a.status.is_ok(), b.status.is_ok()) {
        (true, false) => true,
        (false, true) => false,
        _ => a.confidence > b.confidence,
    }
}

impl<T> GlobalEccAligner<T> {
    /// The aligner with the global stage's `config`.
    ///
    /// # Errors
    /// [`MotionError::InvalidParameter`] naming a bad field of `config`
    /// or of `estimator`'s configuration.
    pub fn new(
        transform: T,
        mode: GlobalMode,
        config: GlobalConfig,
        estimator: EccEstimator,
        assess: AssessConfig,
    ) -> Result<Self, MotionError> {
        estimator.config.validate()?;
        let planned = GlobalAligner::new(config).map_err(global_error)?;
        Ok(Self {
            transform,
            mode,
            estimator,
            assess,
            candidates: DEFAULT_GLOBAL_CANDIDATES,
            intensity_refine: IntensityRefine::defaults(),
            orientation: None,
            orientation_fallback: false,
            features: FeatureStage::defaults(),
            config,
            planned: Mutex::new(Some(planned)),
        })
    }

    /// The global stage's configuration.
    #[must_use]
    pub fn global_config(&self) -> &GlobalConfig {
        &self.config
    }

    /// The global stage's `count` similarity candidates as a search, going
    /// on from `resume` (the same candidates as a fresh search of `count`,
    /// without its log-polar stage again) when the kept aligner still holds
    /// it, else afresh; `None` when the stage fails.
    fn global_search(
        &self,
        reference: &Plane,
        live: &Plane,
        count: usize,
        resume: Option<&CandidateSearch>,
    ) -> Option<CandidateSearch> {
        self.with_planned(|aligner| {
            if let Some(search) = resume
                && let Some(more) = aligner.resume_similarity_candidates(search, count)
            {
                return more.ok();
            }
            aligner
                .similarity_candidates_resumable(reference, live, count)
                .ok()
        })
    }

    /// The translation-only phase correlation, as a start (the fallback
    /// when the similarity's refinement is not `Ok`).
    fn global_translation(&self, reference: &Plane, live: &Plane) -> Option<Affine> {
        self.with_planned(|aligner| aligner.translation(reference, live).ok())
            .map(|t| Affine::from_similarity(1.0, 0.0, t.translation[0], t.translation[1]))
    }

    /// `run` on the kept plans when they are free, else on fresh ones.
    fn with_planned<R>(&self, run: impl Fn(&mut GlobalAligner) -> Option<R>) -> Option<R> {
        if let Ok(mut guard) = self.planned.try_lock() {
            if let Some(aligner) = guard.as_mut() {
                return run(aligner);
            }
            let mut aligner = GlobalAligner::new(self.config).ok()?;
            let result = run(&mut aligner);
            *guard = Some(aligner);
            return result;
        }
        run(&mut GlobalAligner::new(self.config).ok()?)
    }

    /// ECC from `start` on the transformed planes, assessed.
    fn refine(
        &self,
        planes: &StagePlanes<'_>,
        start: &Affine,
        par: Par,
    ) -> Result<MotionEstimate, MotionError> {
        self.refine_with(&self.estimator, planes, start, par)
    }

    /// [`GlobalEccAligner::refine`] with `estimator`.
    fn refine_with(
        &self,
        estimator: &EccEstimator,
        planes: &StagePlanes<'_>,
        start: &Affine,
        par: Par,
    ) -> Result<MotionEstimate, MotionError> {
        let (r, l) = (&planes.reference, &planes.live);
        match &planes.orientation {
            None => estimator.estimate_assessed(r, l, start, &self.assess, par),
            Some((rc, lc)) => {
                let assess = AssessConfig {
                    min_abs_zncc: self
                        .orientation
                        .map_or(self.assess.min_abs_zncc, |o| o.min_abs_zncc),
                    ..self.assess
                };
                let estimate = estimator.estimate_assessed_channels(
                    rc,
                    lc,
                    Some([0, 1]),
                    start,
                    &assess,
                    par,
                )?;
                // the sharpness on the rotation-invariant plane
                Ok(check_sharpness(estimate, r, l, &self.assess))
            }
        }
    }
}

/// The planes the ECC stage runs on: the transform's pair, and with
/// [`GlobalEccAligner::orientation`] the two orientation channels of each
/// image.
struct StagePlanes<'t> {
    /// Borrowed when the transform holds them ([`PlaneTransform::apply_shared`]).
    reference: Cow<'t, Mapped>,
    live: Cow<'t, Mapped>,
    orientation: Option<([Mapped; 2], [Mapped; 2])>,
}

impl<'t> StagePlanes<'t> {
    /// The transform's pair (the orientation channels not yet).
    fn new<T: PlaneTransform>(
        transform: &'t T,
        reference: &Plane,
        live: &Plane,
        par: Par,
    ) -> Result<Self, MotionError> {
        let (reference, live) = transform_pair(transform, reference, live, par)?;
        Ok(Self {
            reference,
            live,
            orientation: None,
        })
    }

    /// Add the orientation channels of `stage`: the ECC stage then runs on
    /// them.
    fn add_orientation(
        &mut self,
        stage: &OrientationStage,
        reference: &Plane,
        live: &Plane,
    ) -> Result<(), MotionError> {
        let channels = |image: &Plane, which| {
            stage
                .planes
                .channels(image)
                .map_err(|source| MotionError::Transform { which, source })
        };
        self.orientation = Some((channels(reference, "reference")?, channels(live, "live")?));
        Ok(())
    }
}

/// The global stage's results for one pair, computed when first asked for:
/// a fallback's second run of the stages reuses them.
#[derive(Default)]
struct GlobalMemo {
    /// The strongest candidate's search (`None` inside: the stage failed),
    /// which the other candidates go on from.
    first: Option<Option<CandidateSearch>>,
    /// [`GlobalEccAligner::candidates`] of them.
    all: Option<Vec<SimilarityEstimate>>,
    /// The translation-only start.
    translation: Option<Option<Affine>>,
    /// The feature-based estimate (`None` inside: none, or the stage
    /// failed).
    features: Option<Option<FeatureEstimate>>,
}

impl GlobalMemo {
    /// The global stage's `count` (1, or the aligner's `candidates`)
    /// similarity candidates, each list computed once, the longer one going
    /// on from the strongest's search (empty when the stage fails).
    fn global<T>(
        &mut self,
        aligner: &GlobalEccAligner<T>,
        reference: &Plane,
        live: &Plane,
        count: usize,
    ) -> Vec<SimilarityEstimate> {
        let Self { first, all, .. } = self;
        let first = first
            .get_or_insert_with(|| aligner.global_search(reference, live, 1, None))
            .as_ref();
        let candidates = |search: Option<&CandidateSearch>| {
            search.map(|s| s.candidates().to_vec()).unwrap_or_default()
        };
        if count == 1 {
            return candidates(first);
        }
        all.get_or_insert_with(|| {
            candidates(
                aligner
                    .global_search(reference, live, count, first)
                    .as_ref(),
            )
        })
        .clone()
    }

    /// [`GlobalEccAligner::global_translation`], computed once.
    fn translation<T>(
        &mut self,
        aligner: &GlobalEccAligner<T>,
        reference: &Plane,
        live: &Plane,
    ) -> Option<Affine> {
        *self
            .translation
            .get_or_insert_with(|| aligner.global_translation(reference, live))
    }
}

impl GlobalMemo {
    /// The feature-based estimate of the raw pair, computed once (`None`
    /// when the matcher finds none; a bad matcher configuration is an
    /// error).
    fn features(
        &mut self,
        stage: &FeatureStage,
        reference: &Plane,
        live: &Plane,
    ) -> Result<Option<FeatureEstimate>, MotionError> {
        if let Some(found) = self.features {
            return Ok(found);
        }
        let matcher = FeatureMatcher::new(stage.matcher).map_err(global_error)?;
        // an image the Fourier stages accepted is one the matcher accepts:
        // its errors are the same input checks, so none is expected here
        let found = matcher.similarity(reference, live).ok().flatten();
        self.features = Some(found);
        Ok(found)
    }
}

/// The better of two refinements (either may have failed); the first
/// error when both did.
fn keep_better(
    first: Result<MotionEstimate, MotionError>,
    second: Result<MotionEstimate, MotionError>,
) -> (Result<MotionEstimate, MotionError>, bool) {
    match (first, second) {
        (Ok(a), Ok(b)) => {
            if better(&b, &a) {
                (Ok(b), true)
            } else {
                (Ok(a), false)
            }
        }
        (Ok(a), Err(_)) => (Ok(a), false),
        (Err(_), Ok(b)) => (Ok(b), true),
        (Err(e), Err(_)) => (Err(e), false),
    }
}

impl<T: PlaneTransform> GlobalEccAligner<T> {
    /// [`Aligner::align_from`] with the record of which stages ran.
    ///
    /// # Errors
    /// Images of different sizes, a failed transform; an ECC error when
    /// every refinement failed.
    pub fn align_detailed(
        &self,
        reference: &Plane,
        live: &Plane,
        prior: Option<&Affine>,
        par: Par,
    ) -> Result<GlobalEccOutcome, MotionError> {
        check_images(reference, live)?;
        let mut planes = StagePlanes::new(&self.transform, reference, live, par)?;
        let mut memo = GlobalMemo::default();
        let mut outcome = match self.orientation.as_ref() {
            None => self.plane_stages(&planes, reference, live, prior, &mut memo, par)?,
            Some(stage) if self.orientation_fallback => {
                let first = self.plane_stages(&planes, reference, live, prior, &mut memo, par)?;
                if first.estimate.status.is_ok() {
                    first
                } else {
                    // the same stages on the channels, the global stage's
                    // results and the transform's planes reused
                    planes.add_orientation(stage, reference, live)?;
                    match self.plane_stages(&planes, reference, live, prior, &mut memo, par) {
                        Ok(second) if second.estimate.status.is_ok() => second,
                        _ => first,
                    }
                }
            }
            Some(stage) => {
                planes.add_orientation(stage, reference, live)?;
                self.plane_stages(&planes, reference, live, prior, &mut memo, par)?
            }
        };
        let refine = self.intensity_refine;
        if refine.enabled
            && self.transform.name() != Identity.name()
            && outcome.estimate.status.is_ok()
        {
            refine.validate()?;
            let estimator = EccEstimator::new(crate::EccConfig {
                levels: refine.levels,
                ..self.estimator.config
            });
            // the raw images as they are (no copy into Identity planes)
            if let Ok(refined) = estimator.estimate_assessed_raw(
                reference,
                live,
                &outcome.estimate.affine,
                &self.assess,
                par,
            )? && refine.accepts(
                &outcome.estimate,
                &refined,
                reference.width(),
                reference.height(),
            ) {
                outcome.estimate = refined;
                outcome.intensity_refined = true;
            }
        }
        Ok(outcome)
    }

    /// The global stage and ECC on the transformed planes (every stage but
    /// the intensity refinement).
    fn plane_stages(
        &self,
        planes: &StagePlanes<'_>,
        reference: &Plane,
        live: &Plane,
        prior: Option<&Affine>,
        memo: &mut GlobalMemo,
        par: Par,
    ) -> Result<GlobalEccOutcome, MotionError> {
        let orientation_used = planes.orientation.is_some();
        let identity = Affine::identity();
        let local_start = prior.unwrap_or(&identity);
        let outcome = |estimate, global, global_ran, from_global| GlobalEccOutcome {
            estimate,
            global,
            global_ran,
            from_global,
            features: None,
            from_features: false,
            intensity_refined: false,
            orientation_used,
        };
        let local = match (self.mode, prior) {
            (GlobalMode::Never, _) => {
                let estimate = self.refine(planes, local_start, par)?;
                return Ok(outcome(estimate, None, false, false));
            }
            (GlobalMode::Auto, Some(start)) => {
                let first = self.refine(planes, start, par);
                if let Ok(estimate) = &first
                    && estimate.status == Status::Ok
                {
                    return Ok(outcome(estimate.clone(), None, false, false));
                }
                Some(first)
            }
            (GlobalMode::Always, Some(start)) => Some(self.refine(planes, start, par)),
            (_, None) => None,
        };
        // the strongest candidate first; the others (which cost a
        // translation correlation each) only when its refinement is not Ok
        let mut candidates = memo.global(self, reference, live, 1);
        let mut global = candidates.first().copied();
        let mut from_global: Result<MotionEstimate, MotionError> = Err(MotionError::BadAffine {
            a: [f64::NAN; 6],
            why: "global stage failed",
        });
        let mut next = 0;
        while next < candidates.len() {
            let candidate = candidates[next];
            let refined = self.refine(
                planes,
                &Affine {
                    a: candidate.affine,
                },
                par,
            );
            let (kept, replaced) = keep_better(from_global, refined);
            from_global = kept;
            if replaced {
                global = Some(candidate);
            }
            if from_global.as_ref().is_ok_and(|e| e.status.is_ok()) {
                break;
            }
            next += 1;
            if next == 1 && self.candidates > 1 {
                candidates = memo.global(self, reference, live, self.candidates);
            }
        }
        if from_global.as_ref().map_or(true, |e| !e.status.is_ok())
            && let Some(start) = memo.translation(self, reference, live)
        {
            // a far shift with little rotation: the plain phase correlation
            from_global = keep_better(from_global, self.refine(planes, &start, par)).0;
        }
        let mut features = None;
        let mut features_kept = false;
        if from_global.as_ref().map_or(true, |e| !e.status.is_ok())
            && self.features.enabled
            && (prior.is_none() || self.features.with_prior)
            && let Some(found) = memo.features(&self.features, reference, live)?
        {
            features = Some(found);
        }
        if let Some(found) = features.filter(FeatureEstimate::is_reliable) {
            // the motion of whatever part of the scene agrees (parallax,
            // a road's edges correlating at any shift along them)
            let start = Affine { a: found.affine };
            let estimator = EccEstimator::new(crate::EccConfig {
                levels: self.features.levels.min(self.estimator.config.levels),
                ..self.estimator.config
            });
            let refined = self.refine_with(&estimator, planes, &start, par);
            (from_global, features_kept) = keep_better(from_global, refined);
        }
        let outcome = |estimate, global, from_global: bool| GlobalEccOutcome {
            features,
            from_features: from_global && features_kept,
            ..outcome(estimate, global, true, from_global)
        };
        let local = match local {
            Some(local) => local,
            // no prior: the identity is the fallback of a weak global stage
            None if global.as_ref().is_none_or(|g| !g.is_reliable())
                || from_global.as_ref().map_or(true, |e| !e.status.is_ok()) =>
            {
                self.refine(planes, &identity, par)
            }
            None => {
                let estimate = from_global?;
                return Ok(outcome(estimate, global, true));
            }
        };
        let (kept, chose_global) = keep_better(local, from_global);
        Ok(outcome(kept?, global, chose_global))
    }
}

impl<T: PlaneTransform> Aligner for GlobalEccAligner<T> {
    fn align(
        &self,
        reference: &Plane,
        live: &Plane,
        par: Par,
    ) -> Result<MotionEstimate, MotionError> {
        self.align_from(reference, live, None, par)
    }

    fn align_from(
        &self,
        reference: &Plane,
        live: &Plane,
        prior: Option<&Affine>,
        par: Par,
    ) -> Result<MotionEstimate, MotionError> {
        self.align_detailed(reference, live, prior, par)
            .map(|outcome| outcome.estimate)
    }
}
