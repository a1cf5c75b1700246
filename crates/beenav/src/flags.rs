//! Flag groups shared by the subcommands, so that `entropy`, `flow` and
//! `align` spell the same parameter the same way with the same default:
//! entropy-image parameters, Lucas–Kanade, the flow fit, the direct estimator,
//! the re-transforming estimator and the thread count.
//!
//! The flags only *name* values (ripgrep's low-level arguments): each group
//! writes its values into a [`motion_model::AlignerSpec`] (`apply`), the
//! spec's `validate()` is the one check of the library parameters, and
//! [`spec_error`] turns the spec field it names back into the flag. Every
//! default is the spec's (that is, the library's), read from
//! `AlignerSpec::default()`; only command-line things (paths, threads, the
//! camera law of `align`) are checked here.

use clap::{Args, ValueEnum};
use entropy_flow::{Gradient, LkConfig, PointSelection};
use entropy_image::Block;
use motion_model::{
    AffineFitConfig, AlignerSpec, DirectConfig, EccConfig, EccModel, EccPlane, EntropyModelKind,
    EstimatorKind, GlobalMode, MotionError, RetransformConfig, TransformKind,
};

use crate::error::CliError;

/// A real flag that must be finite and `> min` (`strict`) or `>= min`.
pub(crate) fn check_real(
    flag: &'static str,
    value: f64,
    min: f64,
    strict: bool,
    why: &'static str,
) -> Result<(), CliError> {
    let above = if strict { value > min } else { value >= min };
    if value.is_finite() && above {
        Ok(())
    } else {
        Err(CliError::InvalidArgument {
            flag,
            value: value.to_string(),
            why: why.into(),
        })
    }
}

/// The flag that sets a field of the spec (its dotted path).
fn flag_of(field: &str) -> Option<&'static str> {
    Some(match field {
        "transform" => "--transform",
        "entropy_model" => "--entropy-model",
        "histogram_bins" => "--bins",
        "threshold" => "--threshold",
        "contrast_floor" => "--contrast-floor",
        "entropy_block.size" => "--block",
        "entropy_block.stride" => "--stride",
        "contrast_block.size" => "--contrast-block",
        "contrast_block.stride" => "--contrast-stride",
        "estimator" => "--estimator",
        "motion_model" => "--motion-model",
        "lk.window_radius" => "--window-radius",
        "lk.window_sigma" => "--window-sigma",
        "lk.grid_spacing" => "--grid-spacing",
        "lk.levels" => "--lk-levels",
        "lk.iterations" => "--lk-iterations",
        "lk.epsilon" => "--lk-epsilon",
        "lk.min_eigenvalue" => "--min-eigenvalue",
        "fit.mad_k" => "--fit-k",
        "fit.max_rounds" => "--fit-rounds",
        "fit.min_threshold_px" => "--fit-min-threshold",
        "direct.levels" => "--direct-levels",
        "direct.min_level_size" => "--direct-min-level-size",
        "direct.max_iterations" => "--direct-iterations",
        "direct.tolerance_px" => "--direct-tolerance",
        "direct.min_gradient_energy" => "--direct-min-gradient-energy",
        "direct.robust_k" => "--direct-robust-k",
        "direct.robust_rounds" => "--direct-robust-rounds",
        "retransform.max_rounds" => "--retransform-rounds",
        "retransform.tolerance_px" => "--retransform-tolerance",
        "retransform.crop_margin_px" => "--retransform-margin",
        "gradient_radius" => "--gradient-radius",
        "ecc.levels" => "--ecc-levels",
        "ecc.min_level_size" => "--ecc-min-level-size",
        "ecc.max_iterations" => "--ecc-iterations",
        "ecc.tolerance_px" => "--ecc-tolerance",
        "ecc.max_step_px" => "--ecc-max-step",
        "ecc.smoothing_sigma_px" => "--ecc-smoothing",
        _ => return None,
    })
}

/// A spec error as the flag that set the bad field
/// (`invalid --direct-iterations 0: need at least one iteration`).
pub(crate) fn spec_error(error: MotionError) -> CliError {
    match error {
        MotionError::InvalidSpec { field, value, why } => match flag_of(&field) {
            Some(flag) => CliError::InvalidArgument { flag, value, why },
            None => CliError::Spec {
                source: Box::new(MotionError::InvalidSpec { field, value, why }),
            },
        },
        other => CliError::Spec {
            source: Box::new(other),
        },
    }
}

/// [`AlignerSpec::validate`] with the error naming the flag.
pub(crate) fn validate(spec: &AlignerSpec) -> Result<(), CliError> {
    spec.validate().map_err(spec_error)
}

/// Which plane to compute.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Kind {
    /// Intensity entropy image: block entropy of the intensity.
    Iei,
    /// Contrast entropy image: block entropy of the contrast image.
    Cei,
    /// The luma plane itself (the baseline).
    Identity,
    /// Normalised gradient magnitude |∇I| / local RMS (radius
    /// --gradient-radius): for a map and a view from different sensors.
    Gradient,
}

impl From<Kind> for TransformKind {
    fn from(kind: Kind) -> Self {
        match kind {
            Kind::Iei => TransformKind::Iei,
            Kind::Cei => TransformKind::Cei,
            Kind::Identity => TransformKind::Identity,
            Kind::Gradient => TransformKind::Gradient,
        }
    }
}

/// Probability model of the block entropy.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Model {
    /// p = f / Σf over the block (the paper's equations 1–2).
    Proportional,
    /// p = frequencies of the values in --bins equal bins over the plane's range.
    Histogram,
}

impl From<Model> for EntropyModelKind {
    fn from(model: Model) -> Self {
        match model {
            Model::Proportional => EntropyModelKind::Proportional,
            Model::Histogram => EntropyModelKind::Histogram,
        }
    }
}

/// The spec's defaults, which are the flags' defaults.
fn defaults() -> AlignerSpec {
    AlignerSpec::default()
}

/// Parameters of the entropy images (IEI, CEI); ignored by `identity`.
#[derive(Clone, Debug, Args)]
pub struct EntropyFlags {
    /// Entropy block side in pixels (for iei and cei), >= 2.
    #[arg(long, default_value_t = defaults().entropy_block.size[0])]
    pub block: usize,
    /// Entropy block stride in pixels, 1..=block (1 is dense).
    #[arg(long, default_value_t = defaults().entropy_block.stride[0])]
    pub stride: usize,
    /// Contrast block side in pixels (cei only), >= 2.
    #[arg(long, default_value_t = defaults().contrast_block.size[0])]
    pub contrast_block: usize,
    /// Contrast block stride in pixels, 1..=contrast-block (cei only).
    #[arg(long, default_value_t = defaults().contrast_block.stride[0])]
    pub contrast_stride: usize,
    /// Normalised values below this become 0; in [0, 1].
    #[arg(long, default_value_t = defaults().threshold)]
    pub threshold: f32,
    /// CEI, proportional model: constant added to every contrast value before
    /// the entropy stage, as a fraction of the image's half-range, in [0, 1]
    /// (0 = the paper's CEI; keeps sensor noise on flat ground from deciding
    /// the entropy there).
    #[arg(long, default_value_t = defaults().contrast_floor)]
    pub contrast_floor: f32,
    /// Probability model of the block entropy.
    #[arg(long, value_enum, default_value_t = Model::Proportional)]
    pub entropy_model: Model,
    /// Number of histogram bins (histogram entropy model only), 2..=1024.
    #[arg(long, default_value_t = defaults().histogram_bins)]
    pub bins: usize,
}

impl EntropyFlags {
    /// Write these flags into `spec`.
    pub fn apply(&self, spec: &mut AlignerSpec) {
        spec.entropy_block = Block::square_strided(self.block, self.stride);
        spec.contrast_block = Block::square_strided(self.contrast_block, self.contrast_stride);
        spec.threshold = self.threshold;
        spec.contrast_floor = self.contrast_floor;
        spec.entropy_model = self.entropy_model.into();
        spec.histogram_bins = self.bins;
    }
}

/// The worker-thread count.
#[derive(Debug, Args)]
pub struct ThreadFlags {
    /// Worker threads (1 = sequential; results are identical for any count).
    /// Default: all available cores.
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..))]
    pub threads: Option<u16>,
}

/// Where flow points are placed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Points {
    /// Every grid point.
    Grid,
    /// Only grid points where the reference plane is non-zero (for sparse
    /// planes such as a thresholded CEI).
    Nonzero,
}

/// Gradient kernel of the reference plane.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum GradientKind {
    /// Scharr's 3×3 kernel.
    Scharr,
    /// Central differences.
    Central,
}

/// Parameters of the Lucas–Kanade flow (defaults: `LkConfig::default()`, the
/// pyramidal iterative estimator).
#[derive(Debug, Args)]
pub struct LkFlags {
    /// Radius r of the square Lucas–Kanade window, (2r+1)² pixels, 1..=64.
    #[arg(long, default_value_t = defaults().lk.window_radius)]
    pub window_radius: usize,
    /// Standard deviation of the Gaussian window, plane pixels, > 0.
    #[arg(long, default_value_t = defaults().lk.window_sigma)]
    pub window_sigma: f32,
    /// Spacing of the flow-point grid, plane pixels, >= 1.
    #[arg(long, default_value_t = defaults().lk.grid_spacing)]
    pub grid_spacing: usize,
    /// Which grid points are examined.
    #[arg(long, value_enum, default_value_t = Points::Grid)]
    pub points: Points,
    /// Gradient kernel of the reference plane.
    #[arg(long, value_enum, default_value_t = GradientKind::Scharr)]
    pub gradient: GradientKind,
    /// Lucas–Kanade pyramid levels, 1 = no pyramid, 1..=16.
    #[arg(long, default_value_t = defaults().lk.levels)]
    pub lk_levels: usize,
    /// Lucas–Kanade refinement iterations per level at most, >= 1.
    #[arg(long, default_value_t = defaults().lk.iterations)]
    pub lk_iterations: usize,
    /// Stop refining a level once the update is shorter than this (that
    /// level's pixels), >= 0.
    #[arg(long, default_value_t = defaults().lk.epsilon)]
    pub lk_epsilon: f32,
    /// Smallest accepted minimum eigenvalue of a point's structure matrix
    /// (window normalised to ΣW² = 1); points under it are invalid, >= 0.
    #[arg(long, default_value_t = defaults().lk.min_eigenvalue)]
    pub min_eigenvalue: f32,
    /// The paper's single-step estimate (the paper-lk estimator): one level,
    /// one iteration; the other flow flags still apply.
    #[arg(long, conflicts_with_all = ["lk_levels", "lk_iterations"])]
    pub paper_lk: bool,
}

impl LkFlags {
    /// Write these flags into `spec` (the Lucas–Kanade parameters; the
    /// estimator is [`LkFlags::estimator`]).
    pub fn apply(&self, spec: &mut AlignerSpec) {
        spec.lk = LkConfig {
            window_radius: self.window_radius,
            window_sigma: self.window_sigma,
            grid_spacing: self.grid_spacing,
            points: match self.points {
                Points::Grid => PointSelection::Grid,
                Points::Nonzero => PointSelection::NonZeroReference,
            },
            gradient: match self.gradient {
                GradientKind::Scharr => Gradient::Scharr,
                GradientKind::Central => Gradient::Central,
            },
            levels: self.lk_levels,
            iterations: self.lk_iterations,
            epsilon: self.lk_epsilon,
            min_eigenvalue: self.min_eigenvalue,
        };
    }

    /// The Lucas–Kanade estimator these flags name: `paper-lk` with
    /// `--paper-lk`, else `pyramid-lk`.
    pub fn estimator(&self) -> EstimatorKind {
        if self.paper_lk {
            EstimatorKind::PaperLk
        } else {
            EstimatorKind::PyramidLk
        }
    }
}

/// Parameters of the flow fit's automatic outlier threshold (defaults:
/// `AffineFitConfig::paper_defaults()`).
#[derive(Debug, Args)]
pub struct FitFlags {
    /// k of the outlier threshold median + k·1.4826·MAD of the residuals, > 0.
    #[arg(long, default_value_t = defaults().fit.mad_k)]
    pub fit_k: f64,
    /// Most outlier-rejection rounds of the fit (0 = plain least squares).
    #[arg(long, default_value_t = defaults().fit.max_rounds)]
    pub fit_rounds: usize,
    /// Floor of the outlier threshold, source pixels, >= 0.
    #[arg(long, default_value_t = defaults().fit.min_threshold_px)]
    pub fit_min_threshold: f64,
}

impl FitFlags {
    /// Write these flags into `spec`.
    pub fn apply(&self, spec: &mut AlignerSpec) {
        spec.fit = AffineFitConfig {
            mad_k: self.fit_k,
            max_rounds: self.fit_rounds,
            min_threshold_px: self.fit_min_threshold,
        };
    }
}

/// Parameters of the direct estimator (defaults: `DirectConfig::defaults()`).
#[derive(Debug, Args)]
pub struct DirectFlags {
    /// Pyramid levels of the direct estimator at most, 1..=16.
    #[arg(long, default_value_t = defaults().direct.levels)]
    pub direct_levels: usize,
    /// Smallest side of a direct-estimator pyramid level, pixels, >= 2.
    #[arg(long, default_value_t = defaults().direct.min_level_size)]
    pub direct_min_level_size: u32,
    /// Gauss–Newton iterations per level at most, >= 1.
    #[arg(long, default_value_t = defaults().direct.max_iterations)]
    pub direct_iterations: usize,
    /// Stop a level when an update moves no image corner by more than this,
    /// source pixels, >= 0.
    #[arg(long, default_value_t = defaults().direct.tolerance_px)]
    pub direct_tolerance: f64,
    /// Smallest mean squared gradient per source pixel² of the finest level;
    /// below it the planes are textureless.
    #[arg(long, default_value_t = defaults().direct.min_gradient_energy)]
    pub direct_min_gradient_energy: f64,
    /// Trim pixels with |residual| > median + k·1.4826·MAD at the finest
    /// level and re-run. Default: no trimming.
    #[arg(long)]
    pub direct_robust_k: Option<f64>,
    /// Trimming rounds when --direct-robust-k is given.
    #[arg(long, default_value_t = defaults().direct.robust_rounds)]
    pub direct_robust_rounds: usize,
}

impl DirectFlags {
    /// Write these flags into `spec`.
    pub fn apply(&self, spec: &mut AlignerSpec) {
        spec.direct = DirectConfig {
            levels: self.direct_levels,
            min_level_size: self.direct_min_level_size,
            max_iterations: self.direct_iterations,
            tolerance_px: self.direct_tolerance,
            min_gradient_energy: self.direct_min_gradient_energy,
            robust_k: self.direct_robust_k,
            robust_rounds: self.direct_robust_rounds,
        };
    }
}

/// Parameters of the re-transforming estimator (defaults:
/// `RetransformConfig::defaults()`).
#[derive(Debug, Args)]
pub struct RetransformFlags {
    /// Re-transform rounds at most after the initial estimate.
    #[arg(long, default_value_t = defaults().retransform.max_rounds)]
    pub retransform_rounds: usize,
    /// Stop re-transforming when a round's residual motion moves no image
    /// corner by more than this, source pixels.
    #[arg(long, default_value_t = defaults().retransform.tolerance_px)]
    pub retransform_tolerance: f64,
    /// Pixels shaved off each side of the valid crop, source pixels.
    #[arg(long, default_value_t = defaults().retransform.crop_margin_px)]
    pub retransform_margin: u32,
}

impl RetransformFlags {
    /// Write these flags into `spec`.
    pub fn apply(&self, spec: &mut AlignerSpec) {
        spec.retransform = RetransformConfig {
            max_rounds: self.retransform_rounds,
            tolerance_px: self.retransform_tolerance,
            crop_margin_px: self.retransform_margin,
        };
    }
}

/// When the global stage (FFT phase correlation, Fourier–Mellin) runs
/// before ECC.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum GlobalArg {
    /// Never: ECC from the identity.
    Never,
    /// Unless a prior converges (`align` has no prior: always).
    Auto,
    /// Always.
    Always,
}

impl From<GlobalArg> for GlobalMode {
    fn from(mode: GlobalArg) -> Self {
        match mode {
            GlobalArg::Never => GlobalMode::Never,
            GlobalArg::Auto => GlobalMode::Auto,
            GlobalArg::Always => GlobalMode::Always,
        }
    }
}

/// A switch.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum OnOff {
    /// On.
    On,
    /// Off.
    Off,
}

impl From<bool> for OnOff {
    fn from(on: bool) -> Self {
        if on { OnOff::On } else { OnOff::Off }
    }
}

/// The ECC estimator's motion model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum EccModelArg {
    /// Six parameters.
    Affine,
    /// Scale, rotation, translation.
    Similarity,
    /// Translation only.
    Translation,
}

/// The plane(s) ECC runs on (motion-model's `EccPlane`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum EccPlaneArg {
    /// The gradient (or entropy) plane, and the doubled-angle orientation
    /// channels only when it gives no `ok` estimate (the default).
    OrientationFallback,
    /// The gradient (or entropy) plane only (the navigation preset's).
    Transform,
    /// The orientation channels only (about twice the time).
    Orientation,
}

impl From<EccPlaneArg> for EccPlane {
    fn from(plane: EccPlaneArg) -> Self {
        match plane {
            EccPlaneArg::OrientationFallback => EccPlane::OrientationFallback,
            EccPlaneArg::Transform => EccPlane::Transform,
            EccPlaneArg::Orientation => EccPlane::Orientation,
        }
    }
}

/// Parameters of the ECC estimator and its global stage (defaults:
/// `EccConfig::defaults()`, `GlobalMode::Auto`), and of the gradient plane.
#[derive(Debug, Args)]
pub struct EccFlags {
    /// The global stage before ECC.
    #[arg(long, value_enum, default_value_t = GlobalArg::Auto)]
    pub global: GlobalArg,
    /// The model ECC fits.
    #[arg(long, value_enum, default_value_t = EccModelArg::Affine)]
    pub ecc_model: EccModelArg,
    /// ECC pyramid levels at most, >= 1.
    #[arg(long, default_value_t = defaults().ecc.levels)]
    pub ecc_levels: usize,
    /// Smallest side of an ECC pyramid level, pixels, >= 4.
    #[arg(long, default_value_t = defaults().ecc.min_level_size)]
    pub ecc_min_level_size: u32,
    /// ECC Gauss–Newton iterations per level at most, >= 1.
    #[arg(long, default_value_t = defaults().ecc.max_iterations)]
    pub ecc_iterations: usize,
    /// Stop an ECC level when a step moves no corner more than this, px.
    #[arg(long, default_value_t = defaults().ecc.tolerance_px)]
    pub ecc_tolerance: f64,
    /// Largest ECC step, level pixels at the corners, > 0.
    #[arg(long, default_value_t = defaults().ecc.max_step_px)]
    pub ecc_max_step: f64,
    /// Gaussian pre-smoothing of both planes, σ in pixels (default: none).
    #[arg(long)]
    pub ecc_smoothing: Option<f64>,
    /// Refuse a contrast inversion (maximise ρ, not ρ²).
    #[arg(long)]
    pub ecc_no_inversion: bool,
    /// Report the affine with its shear (default: its nearest similarity,
    /// the shear judged by the status only).
    #[arg(long)]
    pub ecc_keep_shear: bool,
    /// Report the affine's nearest similarity in the fit's own metric
    /// instead of the plain projection (default off; see motion-model's
    /// `EccConfig::weighted_similarity`).
    #[arg(long)]
    pub ecc_weighted_similarity: bool,
    /// Refit the similarity from an ok affine's nearest one on the finest
    /// level and report that when the affine's shear is large (default on:
    /// see motion-model's `EccConfig::refit_similarity`).
    #[arg(long, value_enum, default_value_t = OnOff::from(defaults().ecc.refit_similarity))]
    pub ecc_refit_similarity: OnOff,
    /// Refit only when the affine's shear moves a corner more than this,
    /// source pixels (0: every affine).
    #[arg(long, default_value_t = defaults().ecc.refit_min_shear_px)]
    pub ecc_refit_min_shear: f64,
    /// Side of the clusters of ECC's cluster-robust covariance, plane
    /// pixels; 0 for the classic σ²·(XᵀX)⁻¹.
    #[arg(long, default_value_t = defaults().ecc.cluster_px)]
    pub ecc_cluster: usize,
    /// After ECC on the gradient (or entropy) plane, refine on the raw
    /// intensities and keep that estimate only when it agrees within its
    /// uncertainty (default on; `off` reports the plane's estimate alone).
    #[arg(long, value_enum, default_value_t = OnOff::from(defaults().intensity_refine.enabled))]
    pub intensity_refine: OnOff,
    /// Half-side of the gradient plane's normalisation box, pixels, >= 1.
    #[arg(long, default_value_t = defaults().gradient_radius)]
    pub gradient_radius: usize,
    /// The plane(s) of the ECC stage.
    #[arg(long, value_enum, default_value_t = EccPlaneArg::OrientationFallback)]
    pub ecc_plane: EccPlaneArg,
    /// When no Fourier start's refinement is ok (and no prior is given),
    /// match oriented corners (RANSAC similarity) and refine from that
    /// (default on: scenes with parallax, far offsets; see motion-model's
    /// `FeatureStage`).
    #[arg(long, value_enum, default_value_t = OnOff::from(defaults().features.enabled))]
    pub feature_start: OnOff,
}

impl EccFlags {
    /// Write these flags into `spec`.
    pub fn apply(&self, spec: &mut AlignerSpec) {
        spec.global = self.global.into();
        spec.gradient_radius = self.gradient_radius;
        spec.ecc = EccConfig {
            model: match self.ecc_model {
                EccModelArg::Affine => EccModel::Affine,
                EccModelArg::Similarity => EccModel::Similarity,
                EccModelArg::Translation => EccModel::Translation,
            },
            levels: self.ecc_levels,
            min_level_size: self.ecc_min_level_size,
            max_iterations: self.ecc_iterations,
            tolerance_px: self.ecc_tolerance,
            max_step_px: self.ecc_max_step,
            smoothing_sigma_px: self.ecc_smoothing,
            sign_invariant: !self.ecc_no_inversion,
            nearest_similarity: !self.ecc_keep_shear,
            weighted_similarity: self.ecc_weighted_similarity,
            refit_similarity: self.ecc_refit_similarity == OnOff::On,
            refit_min_shear_px: self.ecc_refit_min_shear,
            cluster_px: self.ecc_cluster,
        };
        spec.intensity_refine.enabled = self.intensity_refine == OnOff::On;
        spec.ecc_plane = self.ecc_plane.into();
        spec.features.enabled = self.feature_start == OnOff::On;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct All {
        #[command(flatten)]
        entropy: EntropyFlags,
        #[command(flatten)]
        lk: LkFlags,
        #[command(flatten)]
        fit: FitFlags,
        #[command(flatten)]
        direct: DirectFlags,
        #[command(flatten)]
        retransform: RetransformFlags,
        #[command(flatten)]
        ecc: EccFlags,
    }

    fn spec_of(args: &[&str]) -> AlignerSpec {
        let all = All::parse_from(args);
        let mut spec = AlignerSpec::default();
        all.entropy.apply(&mut spec);
        all.lk.apply(&mut spec);
        all.fit.apply(&mut spec);
        all.direct.apply(&mut spec);
        all.retransform.apply(&mut spec);
        all.ecc.apply(&mut spec);
        spec
    }

    #[test]
    fn the_ecc_plane_flag_names_each_plane() {
        for (flag, plane) in [
            ("transform", EccPlane::Transform),
            ("orientation", EccPlane::Orientation),
            ("orientation-fallback", EccPlane::OrientationFallback),
        ] {
            assert_eq!(spec_of(&["x", "--ecc-plane", flag]).ecc_plane, plane);
        }
        assert_eq!(spec_of(&["x"]).ecc_plane, EccPlane::default());
    }

    #[test]
    fn flag_defaults_are_the_library_defaults() {
        let spec = spec_of(&["x"]);
        assert_eq!(spec, AlignerSpec::default());
        assert_eq!(spec.lk, LkConfig::default());
        assert_eq!(spec.fit, AffineFitConfig::paper_defaults());
        assert_eq!(spec.direct, DirectConfig::defaults());
        assert_eq!(spec.retransform, RetransformConfig::defaults());
        spec.validate().unwrap();
        let paper = All::parse_from(["x", "--paper-lk"]);
        assert_eq!(paper.lk.estimator(), EstimatorKind::PaperLk);
        let spec = AlignerSpec {
            estimator: paper.lk.estimator(),
            ..spec
        };
        assert_eq!(*spec.flow().unwrap().config(), LkConfig::paper());
    }

    #[test]
    fn every_spec_field_a_flag_sets_maps_back_to_that_flag() {
        for (args, flag, value) in [
            (&["x", "--bins", "1"][..], "--bins", "1"),
            (&["x", "--stride", "10"], "--stride", "10"),
            (&["x", "--contrast-block", "1"], "--contrast-block", "1"),
            (&["x", "--threshold=-0.1"], "--threshold", "-0.1"),
            (&["x", "--window-sigma=-1"], "--window-sigma", "-1"),
            (
                &["x", "--min-eigenvalue=-0.001"],
                "--min-eigenvalue",
                "-0.001",
            ),
            (&["x", "--fit-k", "0"], "--fit-k", "0"),
            (
                &["x", "--direct-iterations", "0"],
                "--direct-iterations",
                "0",
            ),
            (&["x", "--direct-levels", "40"], "--direct-levels", "40"),
            (
                &["x", "--retransform-tolerance", "inf"],
                "--retransform-tolerance",
                "inf",
            ),
            (&["x", "--ecc-iterations", "0"], "--ecc-iterations", "0"),
            (&["x", "--ecc-max-step", "0"], "--ecc-max-step", "0"),
            (&["x", "--gradient-radius", "0"], "--gradient-radius", "0"),
        ] {
            match validate(&spec_of(args)) {
                Err(CliError::InvalidArgument {
                    flag: f, value: v, ..
                }) => assert_eq!((f, v.as_str()), (flag, value), "{args:?}"),
                other => panic!("{args:?}: {other:?}"),
            }
        }
    }
}
