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
//!
//! Whatever the path, the status is the ECC refinement's own (converged,
//! correlation, conditioning, overlap, plausibility; [`crate::assess`]):
//! when the global stage was unreliable and no refinement is `Ok`, the
//! result is [`Status::Unreliable`].
//!
//! # The FFT plans
//!
//! The global stage plans its FFTs per image size. The aligner keeps one
//! planned [`GlobalAligner`] behind a [`Mutex`]; a call that finds it busy
//! (another thread aligning at the same time) plans a fresh one rather than
//! wait, so the aligner is `Send + Sync` and never blocks.

use std::sync::Mutex;

use entropy_image::{Mapped, Par, Plane, PlaneTransform};
use global_align::{GlobalAligner, GlobalConfig, GlobalError, SimilarityEstimate};
use serde::{Deserialize, Serialize};

use crate::aligners::{check_images, transform_pair};
use crate::assess::{AssessConfig, Status};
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
            config,
            planned: Mutex::new(Some(planned)),
        })
    }

    /// The global stage's configuration.
    #[must_use]
    pub fn global_config(&self) -> &GlobalConfig {
        &self.config
    }

    /// The global similarity candidates of the raw images (strongest
    /// first), with the kept plans when they are free; empty when the stage
    /// fails (too small, …).
    fn global(&self, reference: &Plane, live: &Plane, count: usize) -> Vec<SimilarityEstimate> {
        self.with_planned(|aligner| aligner.similarity_candidates(reference, live, count).ok())
            .unwrap_or_default()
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
        r: &Mapped,
        l: &Mapped,
        start: &Affine,
        par: Par,
    ) -> Result<MotionEstimate, MotionError> {
        self.estimator
            .estimate_assessed(r, l, start, &self.assess, par)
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
        let (r, l) = transform_pair(&self.transform, reference, live, par)?;
        let identity = Affine::identity();
        let local_start = prior.unwrap_or(&identity);
        let outcome = |estimate, global, global_ran, from_global| GlobalEccOutcome {
            estimate,
            global,
            global_ran,
            from_global,
        };
        let local = match (self.mode, prior) {
            (GlobalMode::Never, _) => {
                let estimate = self.refine(&r, &l, local_start, par)?;
                return Ok(outcome(estimate, None, false, false));
            }
            (GlobalMode::Auto, Some(start)) => {
                let first = self.refine(&r, &l, start, par);
                if let Ok(estimate) = &first
                    && estimate.status == Status::Ok
                {
                    return Ok(outcome(estimate.clone(), None, false, false));
                }
                Some(first)
            }
            (GlobalMode::Always, Some(start)) => Some(self.refine(&r, &l, start, par)),
            (_, None) => None,
        };
        // the strongest candidate first; the others (which cost a
        // translation correlation each) only when its refinement is not Ok
        let mut candidates = self.global(reference, live, 1);
        let mut global = candidates.first().copied();
        let mut from_global: Result<MotionEstimate, MotionError> = Err(MotionError::BadAffine {
            a: [f64::NAN; 6],
            why: "global stage failed",
        });
        let mut next = 0;
        while next < candidates.len() {
            let candidate = candidates[next];
            let refined = self.refine(
                &r,
                &l,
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
                candidates = self.global(reference, live, self.candidates);
            }
        }
        if from_global.as_ref().map_or(true, |e| !e.status.is_ok())
            && let Some(start) = self.global_translation(reference, live)
        {
            // a far shift with little rotation: the plain phase correlation
            from_global = keep_better(from_global, self.refine(&r, &l, &start, par)).0;
        }
        let local = match local {
            Some(local) => local,
            // no prior: the identity is the fallback of a weak global stage
            None if global.as_ref().is_none_or(|g| !g.is_reliable())
                || from_global.as_ref().map_or(true, |e| !e.status.is_ok()) =>
            {
                self.refine(&r, &l, &identity, par)
            }
            None => {
                let estimate = from_global?;
                return Ok(outcome(estimate, global, true, true));
            }
        };
        let (kept, chose_global) = keep_better(local, from_global);
        Ok(outcome(kept?, global, true, chose_global))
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
