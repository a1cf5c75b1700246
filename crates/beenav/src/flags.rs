//! Flag groups shared by the subcommands, so that `entropy`, `flow` and
//! `align` spell the same parameter the same way with the same default:
//! entropy-image parameters, Lucas–Kanade, the flow fit, the direct estimator,
//! the re-transforming estimator and the thread count.

use clap::{Args, ValueEnum};
use entropy_flow::{Gradient, LkConfig, PointSelection};
use entropy_image::{
    Block, CeiConfig, DEFAULT_CONTRAST_BLOCK, DEFAULT_CONTRAST_FLOOR, DEFAULT_ENTROPY_BLOCK,
    DEFAULT_THRESHOLD, EntropyModel, Identity, IeiConfig, PlaneTransform,
};
use motion_model::{AffineFitConfig, DirectConfig, RetransformConfig};

use crate::error::CliError;

/// An integer flag in `min..=max`.
pub(crate) fn check_range(
    flag: &'static str,
    value: usize,
    min: usize,
    max: usize,
    why: &'static str,
) -> Result<(), CliError> {
    if (min..=max).contains(&value) {
        Ok(())
    } else {
        Err(CliError::InvalidArgument {
            flag,
            value: value.to_string(),
            why,
        })
    }
}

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
            why,
        })
    }
}

/// [`check_real`] for an `f32` flag, printed as given.
fn check_real32(
    flag: &'static str,
    value: f32,
    min: f64,
    strict: bool,
    why: &'static str,
) -> Result<(), CliError> {
    check_real(flag, f64::from(value), min, strict, why).map_err(|_| CliError::InvalidArgument {
        flag,
        value: value.to_string(),
        why,
    })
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
}

/// Probability model of the block entropy.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Model {
    /// p = f / Σf over the block (the paper's equations 1–2).
    Proportional,
    /// p = frequencies of the values in --bins equal bins over the plane's range.
    Histogram,
}

/// Default number of histogram bins.
pub const DEFAULT_BINS: usize = 16;

/// Parameters of the entropy images (IEI, CEI); ignored by `identity`.
#[derive(Clone, Debug, Args)]
pub struct EntropyFlags {
    /// Entropy block side in pixels (for iei and cei).
    #[arg(long, default_value_t = DEFAULT_ENTROPY_BLOCK)]
    pub block: usize,
    /// Entropy block stride in pixels, 1..=block (1 is dense).
    #[arg(long, default_value_t = 1)]
    pub stride: usize,
    /// Contrast block side in pixels (cei only).
    #[arg(long, default_value_t = DEFAULT_CONTRAST_BLOCK)]
    pub contrast_block: usize,
    /// Contrast block stride in pixels, 1..=contrast-block (cei only).
    #[arg(long, default_value_t = 1)]
    pub contrast_stride: usize,
    /// Normalised values below this become 0; in [0, 1].
    #[arg(long, default_value_t = DEFAULT_THRESHOLD)]
    pub threshold: f32,
    /// CEI, proportional model: constant added to every contrast value before
    /// the entropy stage, as a fraction of the image's half-range, in [0, 1]
    /// (0 = the paper's CEI; keeps sensor noise on flat ground from deciding
    /// the entropy there).
    #[arg(long, default_value_t = DEFAULT_CONTRAST_FLOOR)]
    pub contrast_floor: f32,
    /// Probability model of the block entropy.
    #[arg(long, value_enum, default_value_t = Model::Proportional)]
    pub entropy_model: Model,
    /// Number of histogram bins (histogram entropy model only), 2..=1024.
    #[arg(long, default_value_t = DEFAULT_BINS)]
    pub bins: usize,
}

impl EntropyFlags {
    /// The flags' defaults (the paper's: `DEFAULT_ENTROPY_BLOCK`, dense,
    /// `DEFAULT_CONTRAST_BLOCK`, `DEFAULT_THRESHOLD`, proportional model).
    pub fn defaults() -> Self {
        Self {
            block: DEFAULT_ENTROPY_BLOCK,
            stride: 1,
            contrast_block: DEFAULT_CONTRAST_BLOCK,
            contrast_stride: 1,
            threshold: DEFAULT_THRESHOLD,
            contrast_floor: DEFAULT_CONTRAST_FLOOR,
            entropy_model: Model::Proportional,
            bins: DEFAULT_BINS,
        }
    }

    /// Check every flag's domain (before any file is read), naming the flag.
    ///
    /// # Errors
    /// [`CliError::InvalidArgument`] for the first value out of range.
    pub fn validate(&self) -> Result<(), CliError> {
        check_range(
            "--block",
            self.block,
            2,
            usize::MAX,
            "must be at least 2 pixels (an entropy needs two samples)",
        )?;
        check_range(
            "--stride",
            self.stride,
            1,
            self.block,
            "must be in 1..=--block",
        )?;
        check_range(
            "--contrast-block",
            self.contrast_block,
            2,
            usize::MAX,
            "must be at least 2 pixels",
        )?;
        check_range(
            "--contrast-stride",
            self.contrast_stride,
            1,
            self.contrast_block,
            "must be in 1..=--contrast-block",
        )?;
        if !(0.0..=1.0).contains(&self.threshold) {
            return Err(CliError::InvalidArgument {
                flag: "--threshold",
                value: self.threshold.to_string(),
                why: "must be in [0, 1]",
            });
        }
        if !(0.0..=1.0).contains(&self.contrast_floor) {
            return Err(CliError::InvalidArgument {
                flag: "--contrast-floor",
                value: self.contrast_floor.to_string(),
                why: "must be in [0, 1]",
            });
        }
        check_range("--bins", self.bins, 2, 1024, "must be in 2..=1024")
    }

    /// The transform of `kind` with these parameters.
    pub fn transform(&self, kind: Kind) -> Box<dyn PlaneTransform> {
        let model = match self.entropy_model {
            Model::Proportional => EntropyModel::Proportional,
            Model::Histogram => EntropyModel::Histogram { bins: self.bins },
        };
        let entropy = Block::square_strided(self.block, self.stride);
        match kind {
            Kind::Identity => Box::new(Identity),
            Kind::Iei => Box::new(IeiConfig {
                block: entropy,
                model,
                threshold: self.threshold,
            }),
            Kind::Cei => Box::new(CeiConfig {
                contrast: Block::square_strided(self.contrast_block, self.contrast_stride),
                entropy,
                model,
                threshold: self.threshold,
                contrast_floor: self.contrast_floor,
            }),
        }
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

// The defaults below are `LkConfig::default()`; a test checks they agree.
/// Parameters of the Lucas–Kanade flow (defaults: `LkConfig::default()`, the
/// pyramidal iterative estimator).
#[derive(Debug, Args)]
pub struct LkFlags {
    /// Radius r of the square Lucas–Kanade window, (2r+1)² pixels, 1..=64.
    #[arg(long, default_value_t = 4)]
    pub window_radius: usize,
    /// Standard deviation of the Gaussian window, plane pixels, > 0.
    #[arg(long, default_value_t = 2.0)]
    pub window_sigma: f32,
    /// Spacing of the flow-point grid, plane pixels, >= 1.
    #[arg(long, default_value_t = 8)]
    pub grid_spacing: usize,
    /// Which grid points are examined.
    #[arg(long, value_enum, default_value_t = Points::Grid)]
    pub points: Points,
    /// Gradient kernel of the reference plane.
    #[arg(long, value_enum, default_value_t = GradientKind::Scharr)]
    pub gradient: GradientKind,
    /// Lucas–Kanade pyramid levels, 1 = no pyramid, 1..=16.
    #[arg(long, default_value_t = 4)]
    pub lk_levels: usize,
    /// Lucas–Kanade refinement iterations per level at most, >= 1.
    #[arg(long, default_value_t = 10)]
    pub lk_iterations: usize,
    /// Stop refining a level once the update is shorter than this (that
    /// level's pixels), >= 0.
    #[arg(long, default_value_t = 0.01)]
    pub lk_epsilon: f32,
    /// Smallest accepted minimum eigenvalue of a point's structure matrix
    /// (window normalised to ΣW² = 1); points under it are invalid, >= 0.
    #[arg(long, default_value_t = 1e-6)]
    pub min_eigenvalue: f32,
    /// The paper's single-step estimate (LkConfig::paper): one level, one
    /// iteration; the other flow flags still apply.
    #[arg(long, conflicts_with_all = ["lk_levels", "lk_iterations"])]
    pub paper_lk: bool,
}

impl LkFlags {
    /// Check every flag's domain (the ranges of `LkConfig`), naming the flag.
    ///
    /// # Errors
    /// [`CliError::InvalidArgument`] for the first value out of range.
    pub fn validate(&self) -> Result<(), CliError> {
        check_range(
            "--window-radius",
            self.window_radius,
            1,
            64,
            "must be in 1..=64",
        )?;
        check_real32(
            "--window-sigma",
            self.window_sigma,
            0.0,
            true,
            "must be finite and > 0",
        )?;
        check_range(
            "--grid-spacing",
            self.grid_spacing,
            1,
            usize::MAX,
            "must be at least 1",
        )?;
        check_range("--lk-levels", self.lk_levels, 1, 16, "must be in 1..=16")?;
        check_range(
            "--lk-iterations",
            self.lk_iterations,
            1,
            usize::MAX,
            "must be at least 1",
        )?;
        check_real32(
            "--lk-epsilon",
            self.lk_epsilon,
            0.0,
            false,
            "must be finite and >= 0",
        )?;
        check_real32(
            "--min-eigenvalue",
            self.min_eigenvalue,
            0.0,
            false,
            "must be finite and >= 0",
        )
    }

    /// The Lucas–Kanade configuration these flags describe (checked later by
    /// `LucasKanade::new`).
    pub fn config(&self) -> LkConfig {
        let (levels, iterations) = if self.paper_lk {
            let paper = LkConfig::paper();
            (paper.levels, paper.iterations)
        } else {
            (self.lk_levels, self.lk_iterations)
        };
        LkConfig {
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
            levels,
            iterations,
            epsilon: self.lk_epsilon,
            min_eigenvalue: self.min_eigenvalue,
        }
    }
}

/// Parameters of the flow fit's automatic outlier threshold (defaults:
/// `AffineFitConfig::paper_defaults()`).
#[derive(Debug, Args)]
pub struct FitFlags {
    /// k of the outlier threshold median + k·1.4826·MAD of the residuals, > 0.
    #[arg(long, default_value_t = 3.0)]
    pub fit_k: f64,
    /// Most outlier-rejection rounds of the fit (0 = plain least squares).
    #[arg(long, default_value_t = 10)]
    pub fit_rounds: usize,
    /// Floor of the outlier threshold, source pixels, >= 0.
    #[arg(long, default_value_t = 1e-3)]
    pub fit_min_threshold: f64,
}

impl FitFlags {
    /// Check every flag's domain, naming the flag.
    ///
    /// # Errors
    /// [`CliError::InvalidArgument`] for the first value out of range.
    pub fn validate(&self) -> Result<(), CliError> {
        check_real("--fit-k", self.fit_k, 0.0, true, "must be finite and > 0")?;
        check_real(
            "--fit-min-threshold",
            self.fit_min_threshold,
            0.0,
            false,
            "must be finite and >= 0",
        )
    }

    /// The fit configuration.
    pub fn config(&self) -> AffineFitConfig {
        AffineFitConfig {
            mad_k: self.fit_k,
            max_rounds: self.fit_rounds,
            min_threshold_px: self.fit_min_threshold,
        }
    }
}

/// Parameters of the direct estimator (defaults: `DirectConfig::defaults()`).
#[derive(Debug, Args)]
pub struct DirectFlags {
    /// Pyramid levels of the direct estimator at most, >= 1.
    #[arg(long, default_value_t = DirectConfig::defaults().levels)]
    pub direct_levels: usize,
    /// Smallest side of a direct-estimator pyramid level, pixels.
    #[arg(long, default_value_t = DirectConfig::defaults().min_level_size)]
    pub direct_min_level_size: u32,
    /// Gauss–Newton iterations per level at most, >= 1.
    #[arg(long, default_value_t = DirectConfig::defaults().max_iterations)]
    pub direct_iterations: usize,
    /// Stop a level when an update moves no image corner by more than this,
    /// source pixels, >= 0.
    #[arg(long, default_value_t = DirectConfig::defaults().tolerance_px)]
    pub direct_tolerance: f64,
    /// Smallest mean squared gradient per source pixel² of the finest level;
    /// below it the planes are textureless.
    #[arg(long, default_value_t = DirectConfig::defaults().min_gradient_energy)]
    pub direct_min_gradient_energy: f64,
    /// Trim pixels with |residual| > median + k·1.4826·MAD at the finest
    /// level and re-run. Default: no trimming.
    #[arg(long)]
    pub direct_robust_k: Option<f64>,
    /// Trimming rounds when --direct-robust-k is given.
    #[arg(long, default_value_t = DirectConfig::defaults().robust_rounds)]
    pub direct_robust_rounds: usize,
}

impl DirectFlags {
    /// Check every flag's domain, naming the flag.
    ///
    /// # Errors
    /// [`CliError::InvalidArgument`] for the first value out of range.
    pub fn validate(&self) -> Result<(), CliError> {
        check_range(
            "--direct-levels",
            self.direct_levels,
            1,
            16,
            "must be in 1..=16",
        )?;
        check_range(
            "--direct-min-level-size",
            self.direct_min_level_size as usize,
            2,
            usize::MAX,
            "must be at least 2 pixels",
        )?;
        check_range(
            "--direct-iterations",
            self.direct_iterations,
            1,
            usize::MAX,
            "must be at least 1",
        )?;
        check_real(
            "--direct-tolerance",
            self.direct_tolerance,
            0.0,
            false,
            "must be finite and >= 0",
        )?;
        check_real(
            "--direct-min-gradient-energy",
            self.direct_min_gradient_energy,
            0.0,
            false,
            "must be finite and >= 0",
        )?;
        if let Some(k) = self.direct_robust_k {
            check_real("--direct-robust-k", k, 0.0, true, "must be finite and > 0")?;
        }
        Ok(())
    }

    /// The direct-estimator configuration.
    pub fn config(&self) -> DirectConfig {
        DirectConfig {
            levels: self.direct_levels,
            min_level_size: self.direct_min_level_size,
            max_iterations: self.direct_iterations,
            tolerance_px: self.direct_tolerance,
            min_gradient_energy: self.direct_min_gradient_energy,
            robust_k: self.direct_robust_k,
            robust_rounds: self.direct_robust_rounds,
        }
    }
}

/// Parameters of the re-transforming estimator (defaults:
/// `RetransformConfig::defaults()`).
#[derive(Debug, Args)]
pub struct RetransformFlags {
    /// Re-transform rounds at most after the initial estimate.
    #[arg(long, default_value_t = 3)]
    pub retransform_rounds: usize,
    /// Stop re-transforming when a round's residual motion moves no image
    /// corner by more than this, source pixels.
    #[arg(long, default_value_t = 0.01)]
    pub retransform_tolerance: f64,
    /// Pixels shaved off each side of the valid crop, source pixels.
    #[arg(long, default_value_t = 2)]
    pub retransform_margin: u32,
}

impl RetransformFlags {
    /// Check every flag's domain, naming the flag.
    ///
    /// # Errors
    /// [`CliError::InvalidArgument`] for the first value out of range.
    pub fn validate(&self) -> Result<(), CliError> {
        check_real(
            "--retransform-tolerance",
            self.retransform_tolerance,
            0.0,
            false,
            "must be finite and >= 0",
        )
    }

    /// The re-transforming configuration.
    pub fn config(&self) -> RetransformConfig {
        RetransformConfig {
            max_rounds: self.retransform_rounds,
            tolerance_px: self.retransform_tolerance,
            crop_margin_px: self.retransform_margin,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Entropy {
        #[command(flatten)]
        entropy: EntropyFlags,
    }

    #[test]
    fn entropy_defaults_are_the_flag_defaults() {
        let parsed = Entropy::parse_from(["x"]).entropy;
        let defaults = EntropyFlags::defaults();
        assert_eq!(format!("{parsed:?}"), format!("{defaults:?}"));
        defaults.validate().unwrap();
    }

    #[derive(Debug, Parser)]
    struct All {
        #[command(flatten)]
        lk: LkFlags,
        #[command(flatten)]
        fit: FitFlags,
        #[command(flatten)]
        direct: DirectFlags,
        #[command(flatten)]
        retransform: RetransformFlags,
    }

    #[test]
    fn flag_defaults_are_the_library_defaults() {
        let all = All::parse_from(["x"]);
        assert_eq!(all.lk.config(), LkConfig::default());
        assert_eq!(all.fit.config(), AffineFitConfig::paper_defaults());
        assert_eq!(all.direct.config(), DirectConfig::defaults());
        assert_eq!(all.retransform.config(), RetransformConfig::defaults());
        all.lk.validate().unwrap();
        all.fit.validate().unwrap();
        all.direct.validate().unwrap();
        all.retransform.validate().unwrap();
        let paper = All::parse_from(["x", "--paper-lk"]);
        assert_eq!(paper.lk.config(), LkConfig::paper());
    }
}
