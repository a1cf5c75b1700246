//! [`AlignerSpec`]: every method choice of a measurement and every parameter
//! of the chosen methods, in one serde-able value — the one place where a
//! transform, an estimator and a fit are chosen by name. The navigation
//! scenarios deserialize it (`[aligner]` of a scenario TOML), the command
//! line maps its flags onto it, `cargo xtask` builds its methods from it.
//!
//! # Layout
//!
//! The choices are top-level names, the parameters of each method are the
//! library's own configuration types, so each default is written once, in
//! the type that uses it:
//!
//! | key | meaning | default |
//! |---|---|---|
//! | `transform` | `identity`, `iei`, `cei`, `gradient` | `gradient` |
//! | `gradient_radius` | half-side of the gradient plane's normalisation box | [`DEFAULT_GRADIENT_RADIUS`] (15) |
//! | `entropy_model` (alias `model`) | `proportional`, `histogram` | `proportional` |
//! | `histogram_bins` | bins of the histogram model | [`DEFAULT_HISTOGRAM_BINS`] (32) |
//! | `threshold` | normalised entropy values below it become 0 | [`DEFAULT_THRESHOLD`] |
//! | `contrast_floor` | CEI contrast floor | [`DEFAULT_CONTRAST_FLOOR`] |
//! | `entropy_block`, `contrast_block` | [`Block`]s (`{ size = [9, 9], stride = [1, 1] }`) | the paper's 9² and 5² |
//! | `estimator` | `paper_lk`, `pyramid_lk`, `direct`, `retransform`, `ecc` | `ecc` |
//! | `inner_estimator` | the estimator inside `retransform` | `direct` |
//! | `motion_model` | `affine`, `similarity` (the Lucas–Kanade estimators only) | `affine` |
//! | `[lk]` | [`LkConfig`] | [`LkConfig::default`] |
//! | `[fit]` | [`AffineFitConfig`] | [`AffineFitConfig::paper_defaults`] |
//! | `[direct]` | [`DirectConfig`] | [`DirectConfig::defaults`] |
//! | `[retransform]` | [`RetransformConfig`] | [`RetransformConfig::defaults`] |
//! | `[ecc]` | [`EccConfig`] | [`EccConfig::defaults`] |
//! | `global` | `never`, `auto`, `always`: the global stage before ECC ([`GlobalMode`]; `ecc` only) | `auto` |
//! | `[intensity_refine]` | [`IntensityRefine`]: ECC once more on the raw intensities, kept when it agrees (`ecc` on a non-identity plane only) | [`IntensityRefine::defaults`] (on) |
//! | `[features]` | [`FeatureStage`]: the feature-based start when no Fourier start's refinement is `Ok` (`ecc` only; `[features.matcher]` is [`FeatureConfig`](crate::FeatureConfig)) | [`FeatureStage::defaults`] (on, without a prior only) |
//!
//! **Two defaults.** [`AlignerSpec::default`] is the method measured best
//! on real imagery across bands, sensors and contrast inversion (`cargo
//! xtask align-real`): the gradient-magnitude plane, ECC affine reported as its
//! nearest similarity, the global
//! stage when no prior converges ([`GlobalEccAligner`](crate::GlobalEccAligner)),
//! and the doubled-angle orientation channels as the fallback of an
//! estimate that is not `Ok` (`ecc_plane`, [`EccPlane::OrientationFallback`];
//! the navigation preset `nav_sim::Scenario::real` sets `transform`).
//! [`AlignerSpec::paper`] is the paper-reproduction method (CEI,
//! proportional model, the direct estimator), which `Scenario::paper` and
//! every `cargo xtask reproduce` variant pin; the two differ only in
//! `transform` and `estimator`.
//!
//! Every key may be left out (its default is used); unknown keys are errors.
//! Names are `snake_case` here and the same words in `kebab-case` on the
//! command line (`paper_lk` = `--estimator paper-lk`).
//!
//! **Histogram bins**: the command line used 16 and the scenarios 32; the one
//! default is now 32, the value every measured result of the histogram model
//! (`cargo xtask reproduce`, its figure 1 and Monte-Carlo) was made with.
//!
//! A later estimator is a new [`EstimatorKind`] with its parameters in a new
//! sub-table; a later stage (a global initialisation, a prior pose) a new
//! sub-table with its own default: nothing here moves.
//!
//! # Examples
//!
//! ```
//! use motion_model::{AlignerSpec, EstimatorKind, TransformKind};
//!
//! // A scenario gives only what differs from the defaults.
//! let spec: AlignerSpec = toml::from_str(
//!     "transform = \"iei\"\nestimator = \"retransform\"\n[direct]\nmax_iterations = 10\n",
//! )?;
//! assert_eq!(spec.transform, TransformKind::Iei);
//! assert_eq!(spec.estimator, EstimatorKind::Retransform);
//! assert_eq!(spec.direct.max_iterations, 10);
//! assert_eq!(spec.lk, AlignerSpec::default().lk);
//! let _aligner = spec.build()?;
//!
//! // validate() names the bad field.
//! let bad = AlignerSpec { threshold: 1.5, ..AlignerSpec::default() };
//! assert!(bad.validate().unwrap_err().to_string().contains("threshold"));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use entropy_flow::{FlowError, LkConfig, LucasKanade};
use entropy_image::{
    Block, CeiConfig, DEFAULT_CONTRAST_FLOOR, DEFAULT_GRADIENT_RADIUS, DEFAULT_HISTOGRAM_BINS,
    DEFAULT_ORIENTATION_RADIUS, DEFAULT_THRESHOLD, EntropyError, EntropyModel, GradientMagnitude,
    GradientOrientation, Identity, IeiConfig, PlaneTransform,
};
use serde::{Deserialize, Serialize};

use crate::{
    AffineFit, AffineFitConfig, Aligner, DEFAULT_ORIENTATION_MIN_ZNCC, DirectAligner, DirectConfig,
    DirectEstimator, EccConfig, EccEstimator, FeatureStage, FlowFitAligner, FlowThenFit,
    GlobalConfig, GlobalEccAligner, GlobalMode, IntensityRefine, ModelKind, MotionError,
    OrientationStage, RetransformAligner, RetransformConfig, SimilarityFit, assess::AssessConfig,
};

/// A transform with exactly the parameters it reads (what
/// [`AlignerSpec::same_transform`] compares).
#[derive(Clone, Copy, Debug, PartialEq)]
enum TransformChoice {
    Identity,
    Iei(IeiConfig),
    Cei(CeiConfig),
    Gradient(GradientMagnitude),
}

/// The plane the motion is estimated on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum TransformKind {
    /// The raw intensities.
    Identity,
    /// Intensity entropy image.
    Iei,
    /// Contrast entropy image.
    Cei,
    /// The normalised gradient magnitude (`entropy_image::GradientMagnitude`,
    /// radius `gradient_radius`): the plane measured best across bands and
    /// sensors and under inversion.
    #[default]
    Gradient,
}

/// The probability model of the entropy stage (ignored by `identity`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum EntropyModelKind {
    /// `p = f / Σf` (paper eq. 1–2).
    #[default]
    Proportional,
    /// Frequencies of quantised values (`histogram_bins` bins).
    Histogram,
}

/// How the global motion between the two planes is estimated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum EstimatorKind {
    /// The paper's closed-form Lucas–Kanade step (eq. 5–7: `lk` with one
    /// level and one iteration, whatever `lk.levels` and `lk.iterations`
    /// say), then the fit of `motion_model`.
    #[serde(alias = "paper-lk")]
    PaperLk,
    /// Lucas–Kanade as `lk` says (pyramidal, iterated), then the fit.
    #[serde(alias = "pyramid-lk")]
    PyramidLk,
    /// The direct six-parameter Gauss–Newton estimator, coarse to fine.
    Direct,
    /// `inner_estimator` inside the re-transforming loop (the live raw image
    /// is warped by the estimate and re-transformed each round).
    Retransform,
    /// The enhanced correlation coefficient (zero-mean normalised
    /// correlation, gain and bias per window), coarse to fine, `ecc`'s model,
    /// after the global stage as `global` says.
    #[default]
    Ecc,
}

/// Every method choice of a measurement and its parameters (see the module
/// docs for the keys and their defaults).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AlignerSpec {
    /// IEI, CEI or the raw intensities.
    pub transform: TransformKind,
    /// The entropy probability model.
    #[serde(alias = "model")]
    pub entropy_model: EntropyModelKind,
    /// Bins of the histogram model (checked whichever model is chosen).
    pub histogram_bins: usize,
    /// Normalised entropy values below this become 0; in [0, 1].
    pub threshold: f32,
    /// CEI, proportional model: the contrast floor, a fraction of the image's
    /// half-range (`entropy_image::CeiConfig::contrast_floor`; 0 is the
    /// paper's CEI).
    pub contrast_floor: f32,
    /// Entropy block and stride (IEI, and CEI over the contrast image).
    pub entropy_block: Block,
    /// Contrast block and stride (CEI).
    pub contrast_block: Block,
    /// The estimator.
    pub estimator: EstimatorKind,
    /// The estimator inside the loop when `estimator` is `retransform`:
    /// `direct`, `pyramid_lk` or `paper_lk`.
    pub inner_estimator: EstimatorKind,
    /// The motion model fitted to the flow (`similarity` needs a
    /// Lucas–Kanade estimator; the direct estimator is affine).
    pub motion_model: ModelKind,
    /// Lucas–Kanade parameters (`paper_lk`, `pyramid_lk`).
    pub lk: LkConfig,
    /// The flow fit's outlier threshold (`paper_lk`, `pyramid_lk`).
    pub fit: AffineFitConfig,
    /// The direct estimator (`direct`, `retransform`).
    pub direct: DirectConfig,
    /// The re-transforming loop (`retransform`).
    pub retransform: RetransformConfig,
    /// Half-side of the normalisation box of the `gradient` plane, pixels.
    pub gradient_radius: usize,
    /// The ECC estimator (`ecc`).
    pub ecc: EccConfig,
    /// When the global stage runs (`ecc`; ignored by the other estimators).
    pub global: GlobalMode,
    /// The refinement on the raw intensities after ECC (`ecc` on a
    /// non-identity plane; ignored otherwise).
    pub intensity_refine: IntensityRefine,
    /// The plane of the ECC stage (`ecc`; ignored otherwise): by default
    /// (`orientation_fallback`) `transform`'s plane, and the two
    /// doubled-angle orientation channels ([`GradientOrientation`] of radius
    /// `orientation_radius`) only when that gives no `Ok` estimate;
    /// `transform` for the plane only (the navigation preset's), or
    /// `orientation` for the channels only (`transform`'s plane then serves
    /// the peak-sharpness check and decides whether the intensity
    /// refinement runs).
    #[serde(skip_serializing_if = "EccPlane::is_default")]
    pub ecc_plane: EccPlane,
    /// Half-side of the normalisation box of the `orientation` ECC plane,
    /// pixels.
    #[serde(skip_serializing_if = "is_default_orientation_radius")]
    pub orientation_radius: usize,
    /// Smallest `|ρ|` accepted of the `orientation` ECC plane (the other
    /// thresholds are the gradient plane's).
    #[serde(skip_serializing_if = "is_default_orientation_min_zncc")]
    pub orientation_min_zncc: f64,
    /// The feature-based start of the `ecc` estimator
    /// (`GlobalEccAligner::features`; ignored otherwise).
    #[serde(skip_serializing_if = "FeatureStage::is_default")]
    pub features: FeatureStage,
}

/// Whether `value` is [`DEFAULT_ORIENTATION_MIN_ZNCC`] (kept out of a
/// serialised spec).
fn is_default_orientation_min_zncc(value: &f64) -> bool {
    value.to_bits() == DEFAULT_ORIENTATION_MIN_ZNCC.to_bits()
}

/// Whether `radius` is [`DEFAULT_ORIENTATION_RADIUS`] (kept out of a
/// serialised spec, so a default spec serialises as before).
fn is_default_orientation_radius(radius: &usize) -> bool {
    *radius == DEFAULT_ORIENTATION_RADIUS
}

/// The plane(s) the ECC stage of an `ecc` spec runs on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum EccPlane {
    /// The spec's `transform` (the gradient magnitude by default) only:
    /// the navigation preset's (`nav_sim::Scenario::real`).
    Transform,
    /// The two doubled-angle gradient-orientation channels
    /// (`entropy_image::GradientOrientation`), ECC over both with the
    /// `−2θ` remix (`EccEstimator::estimate_assessed_channels`).
    Orientation,
    /// `transform`'s plane first, and the orientation channels only when it
    /// gives no `Ok` estimate (`GlobalEccAligner::orientation_fallback`):
    /// the plane's cost and estimates on every pair it registers, the
    /// orientation's second chance on the others. The default.
    #[default]
    OrientationFallback,
}

impl EccPlane {
    /// Whether this is the default, [`EccPlane::OrientationFallback`].
    #[must_use]
    pub fn is_default(&self) -> bool {
        *self == Self::OrientationFallback
    }
}

impl Default for AlignerSpec {
    /// The gradient-magnitude plane, ECC affine (reported as its nearest
    /// similarity), the global stage when no
    /// prior converges, the orientation channels as the fallback of an
    /// estimate that is not `Ok` (the best measured on real imagery, `cargo
    /// xtask align-real`, README "Real imagery"), and each library type's
    /// own defaults.
    fn default() -> Self {
        let cei = CeiConfig::paper();
        Self {
            transform: TransformKind::default(),
            entropy_model: EntropyModelKind::default(),
            histogram_bins: DEFAULT_HISTOGRAM_BINS,
            threshold: DEFAULT_THRESHOLD,
            contrast_floor: DEFAULT_CONTRAST_FLOOR,
            entropy_block: cei.entropy,
            contrast_block: cei.contrast,
            estimator: EstimatorKind::default(),
            inner_estimator: EstimatorKind::Direct,
            motion_model: ModelKind::default(),
            lk: LkConfig::default(),
            fit: AffineFitConfig::paper_defaults(),
            direct: DirectConfig::defaults(),
            retransform: RetransformConfig::defaults(),
            gradient_radius: DEFAULT_GRADIENT_RADIUS,
            ecc: EccConfig::defaults(),
            global: GlobalMode::default(),
            intensity_refine: IntensityRefine::defaults(),
            ecc_plane: EccPlane::OrientationFallback,
            orientation_radius: DEFAULT_ORIENTATION_RADIUS,
            orientation_min_zncc: DEFAULT_ORIENTATION_MIN_ZNCC,
            features: FeatureStage::defaults(),
        }
    }
}

/// `[w, h]` as `w` when square, `wxh` otherwise.
fn pair(value: [usize; 2]) -> String {
    if value[0] == value[1] {
        value[0].to_string()
    } else {
        format!("{}x{}", value[0], value[1])
    }
}

/// The shortest text of a value that may have been an `f32`.
fn shortest(value: f64) -> String {
    let narrow = value as f32;
    if f64::from(narrow) == value {
        narrow.to_string()
    } else {
        value.to_string()
    }
}

fn invalid(field: impl Into<String>, value: String, why: impl Into<String>) -> MotionError {
    MotionError::InvalidSpec {
        field: field.into(),
        value,
        why: why.into(),
    }
}

impl AlignerSpec {
    /// The paper-reproduction method: CEI, proportional model, the direct
    /// estimator (the most accurate on rendered pairs with the paper's
    /// offsets, `cargo xtask align-eval`); every other field as
    /// [`AlignerSpec::default`]. `Scenario::paper` and `cargo xtask
    /// reproduce` use it.
    #[must_use]
    pub fn paper() -> Self {
        Self {
            transform: TransformKind::Cei,
            estimator: EstimatorKind::Direct,
            ..Self::default()
        }
    }

    /// The entropy model this spec names.
    #[must_use]
    pub fn entropy_model(&self) -> EntropyModel {
        match self.entropy_model {
            EntropyModelKind::Proportional => EntropyModel::Proportional,
            EntropyModelKind::Histogram => EntropyModel::Histogram {
                bins: self.histogram_bins,
            },
        }
    }

    /// The CEI configuration of these fields (IEI uses its entropy block,
    /// model and threshold).
    fn cei(&self, model: EntropyModel) -> CeiConfig {
        CeiConfig {
            contrast: self.contrast_block,
            entropy: self.entropy_block,
            model,
            threshold: self.threshold,
            contrast_floor: self.contrast_floor,
        }
    }

    /// The estimator that compares the two planes: `inner_estimator` inside
    /// `retransform`, else `estimator`.
    fn plane_estimator(&self) -> EstimatorKind {
        match self.estimator {
            EstimatorKind::Retransform => self.inner_estimator,
            other => other,
        }
    }

    /// Checks every field, used by the chosen methods or not.
    ///
    /// # Errors
    /// [`MotionError::InvalidSpec`] naming the first bad field by its dotted
    /// path (`histogram_bins`, `entropy_block.stride`, `lk.window_sigma`,
    /// `direct.max_iterations`, `motion_model`, …).
    pub fn validate(&self) -> Result<(), MotionError> {
        // The bins are checked even for the proportional model.
        let model = EntropyModel::Histogram {
            bins: self.histogram_bins,
        };
        self.cei(model)
            .validate()
            .map_err(|e| self.transform_error(&e))?;
        self.lk.validate().map_err(|e| match e {
            FlowError::InvalidParameter {
                name,
                value,
                expected,
            } => invalid(
                format!("lk.{name}"),
                shortest(value),
                format!("must be {expected}"),
            ),
            other => invalid("lk", String::new(), other.to_string()),
        })?;
        let section = |name: &'static str| {
            move |e: MotionError| match e {
                MotionError::InvalidParameter {
                    name: field,
                    value,
                    why,
                } => invalid(format!("{name}.{field}"), shortest(value), why),
                other => other,
            }
        };
        self.fit.validate().map_err(section("fit"))?;
        self.direct.validate().map_err(section("direct"))?;
        self.retransform
            .validate()
            .map_err(section("retransform"))?;
        self.ecc.validate().map_err(section("ecc"))?;
        self.intensity_refine
            .validate()
            .map_err(section("intensity_refine"))?;
        self.features.validate()?;
        if self.gradient_radius == 0 {
            return Err(invalid("gradient_radius", "0".into(), "must be at least 1"));
        }
        if !(self.orientation_min_zncc.is_finite()
            && (0.0..=1.0).contains(&self.orientation_min_zncc))
        {
            return Err(invalid(
                "orientation_min_zncc",
                shortest(self.orientation_min_zncc),
                "must be in [0, 1]",
            ));
        }
        if self.orientation_radius == 0 {
            return Err(invalid(
                "orientation_radius",
                "0".into(),
                "must be at least 1",
            ));
        }
        if matches!(
            self.inner_estimator,
            EstimatorKind::Retransform | EstimatorKind::Ecc
        ) {
            let name = if self.inner_estimator == EstimatorKind::Ecc {
                "ecc"
            } else {
                "retransform"
            };
            return Err(invalid(
                "inner_estimator",
                name.into(),
                "must be direct, pyramid_lk or paper_lk",
            ));
        }
        if self.motion_model != ModelKind::Affine
            && !matches!(
                self.plane_estimator(),
                EstimatorKind::PaperLk | EstimatorKind::PyramidLk
            )
        {
            return Err(invalid(
                "motion_model",
                "similarity".into(),
                "needs a Lucas–Kanade estimator (paper_lk or pyramid_lk): the direct estimator fits the affine model only, ecc the model of ecc.model",
            ));
        }
        Ok(())
    }

    /// An entropy-image error as the spec field it concerns.
    fn transform_error(&self, error: &EntropyError) -> MotionError {
        let block = |what: &str| {
            if what.starts_with("contrast") {
                ("contrast_block", self.contrast_block)
            } else {
                ("entropy_block", self.entropy_block)
            }
        };
        match error {
            EntropyError::ZeroBlock { what, .. } | EntropyError::SinglePixelBlock { what, .. } => {
                let (name, b) = block(what);
                invalid(
                    format!("{name}.size"),
                    pair(b.size),
                    "a block must hold at least 2 pixels",
                )
            }
            EntropyError::InvalidStride { what, .. } => {
                let (name, b) = block(what);
                invalid(
                    format!("{name}.stride"),
                    pair(b.stride),
                    "must be in 1..=the block's side",
                )
            }
            EntropyError::ThresholdOutOfRange { threshold } => {
                invalid("threshold", threshold.to_string(), "must be in [0, 1]")
            }
            EntropyError::ContrastFloorOutOfRange { floor } => invalid(
                "contrast_floor",
                floor.to_string(),
                "must be in [0, 1] (a fraction of the image's half-range)",
            ),
            EntropyError::BinsOutOfRange { bins, min, max } => invalid(
                "histogram_bins",
                bins.to_string(),
                format!("must be in {min}..={max}"),
            ),
            other => invalid("transform", String::new(), other.to_string()),
        }
    }

    /// The transform this spec names.
    ///
    /// # Errors
    /// As [`AlignerSpec::validate`].
    pub fn transform(&self) -> Result<Box<dyn PlaneTransform>, MotionError> {
        self.validate()?;
        Ok(match self.transform_choice() {
            TransformChoice::Identity => Box::new(Identity),
            TransformChoice::Iei(iei) => Box::new(iei),
            TransformChoice::Cei(cei) => Box::new(cei),
            TransformChoice::Gradient(gradient) => Box::new(gradient),
        })
    }

    /// Whether `other` names the same transform with the same parameters
    /// (its [`AlignerSpec::transform`] computes the same planes): the fields
    /// the chosen transform reads are equal, whatever the others say. A
    /// caller may then share transformed planes between the two
    /// ([`crate::TransformMemo`]).
    #[must_use]
    pub fn same_transform(&self, other: &Self) -> bool {
        self.transform_choice() == other.transform_choice()
    }

    /// The transform and exactly the parameters it reads.
    fn transform_choice(&self) -> TransformChoice {
        let cei = self.cei(self.entropy_model());
        match self.transform {
            TransformKind::Identity => TransformChoice::Identity,
            TransformKind::Iei => TransformChoice::Iei(IeiConfig {
                block: cei.entropy,
                model: cei.model,
                threshold: cei.threshold,
            }),
            TransformKind::Cei => TransformChoice::Cei(cei),
            TransformKind::Gradient => TransformChoice::Gradient(GradientMagnitude {
                radius: self.gradient_radius,
            }),
        }
    }

    /// The Lucas–Kanade configuration of `kind` (the paper's single step
    /// for `paper_lk`).
    fn lk_config(&self, kind: EstimatorKind) -> LkConfig {
        if kind == EstimatorKind::PaperLk {
            let paper = LkConfig::paper();
            LkConfig {
                levels: paper.levels,
                iterations: paper.iterations,
                ..self.lk
            }
        } else {
            self.lk
        }
    }

    /// The flow estimator of the plane estimator (`estimator`, or
    /// `inner_estimator` inside `retransform`): `lk`, with one level and one
    /// iteration for `paper_lk`. For computing a flow field alone (`beenav
    /// flow`).
    ///
    /// # Errors
    /// As [`AlignerSpec::validate`].
    pub fn flow(&self) -> Result<LucasKanade, MotionError> {
        self.validate()?;
        Ok(LucasKanade::new(self.lk_config(self.plane_estimator()))?)
    }

    /// The aligner this spec names.
    ///
    /// # Errors
    /// As [`AlignerSpec::validate`].
    pub fn build(&self) -> Result<Box<dyn Aligner>, MotionError> {
        self.build_with_transform(self.transform()?)
    }

    /// The aligner this spec names over a caller's `transform` in place of
    /// [`AlignerSpec::transform`]: for a transform that computes the same
    /// planes another way, e.g. a [`crate::MemoTransform`] sharing the
    /// reference images' transforms between aligners (the aligner is then
    /// [`AlignerSpec::build`]'s, bit for bit). Every other part is built
    /// from the spec as usual.
    ///
    /// # Errors
    /// As [`AlignerSpec::validate`].
    pub fn build_with_transform(
        &self,
        transform: Box<dyn PlaneTransform>,
    ) -> Result<Box<dyn Aligner>, MotionError> {
        self.validate()?;
        let direct = DirectEstimator {
            config: self.direct,
        };
        let kind = self.plane_estimator();
        let flow = LucasKanade::new(self.lk_config(kind))?;
        let (affine, similarity) = (
            AffineFit { config: self.fit },
            SimilarityFit { config: self.fit },
        );
        let similar = self.motion_model == ModelKind::Similarity;
        if kind == EstimatorKind::Ecc {
            let mut aligner = GlobalEccAligner::new(
                transform,
                self.global,
                GlobalConfig::default(),
                EccEstimator::new(self.ecc),
                AssessConfig::for_ecc(&self.ecc),
            )?;
            aligner.intensity_refine = self.intensity_refine;
            aligner.features = self.features;
            if matches!(
                self.ecc_plane,
                EccPlane::Orientation | EccPlane::OrientationFallback
            ) {
                aligner.orientation_fallback = self.ecc_plane == EccPlane::OrientationFallback;
                aligner.orientation = Some(OrientationStage {
                    planes: GradientOrientation {
                        radius: self.orientation_radius,
                    },
                    min_abs_zncc: self.orientation_min_zncc,
                });
            }
            return Ok(Box::new(aligner));
        }
        if self.estimator != EstimatorKind::Retransform {
            return Ok(match (kind, similar) {
                (EstimatorKind::Direct, _) => Box::new(DirectAligner {
                    transform,
                    estimator: direct,
                }),
                (_, false) => Box::new(FlowFitAligner {
                    transform,
                    flow,
                    fit: affine,
                }),
                (_, true) => Box::new(FlowFitAligner {
                    transform,
                    flow,
                    fit: similarity,
                }),
            });
        }
        let config = self.retransform;
        Ok(match (kind, similar) {
            (EstimatorKind::Direct, _) => Box::new(RetransformAligner {
                transform,
                initial: direct,
                residual: direct,
                config,
            }),
            (_, false) => {
                let inner = FlowThenFit { flow, fit: affine };
                Box::new(RetransformAligner {
                    transform,
                    initial: inner.clone(),
                    residual: inner,
                    config,
                })
            }
            (_, true) => {
                let inner = FlowThenFit {
                    flow,
                    fit: similarity,
                };
                Box::new(RetransformAligner {
                    transform,
                    initial: inner.clone(),
                    residual: inner,
                    config,
                })
            }
        })
    }
}
