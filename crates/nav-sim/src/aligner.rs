//! From a scenario's description of the measurement to a
//! `motion_model::Aligner`: the one place where transforms, flow estimators
//! and motion fits are chosen by name.

use entropy_flow::LucasKanade;
use entropy_image::{CeiConfig, EntropyModel, Identity, IeiConfig, PlaneTransform};
use motion_model::{
    AffineFit, Aligner, DirectAligner, DirectEstimator, FlowFitAligner, RetransformAligner,
    RetransformConfig,
};
use serde::{Deserialize, Serialize};

use crate::{NavError, TransformKind};

/// How the global motion between the reference and live planes is
/// estimated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EstimatorKind {
    /// The paper's single closed-form Lucas–Kanade step (eq. 5–7, one level,
    /// one iteration) then the affine fit with the automatic threshold.
    PaperLk,
    /// Pyramidal, iterated Lucas–Kanade then the affine fit.
    PyramidLk,
    /// The direct six-parameter Gauss–Newton estimator, coarse to fine.
    Direct,
    /// The direct estimator inside the re-transforming loop (the live raw
    /// image is warped by the estimate and re-transformed each round).
    Retransform,
}

/// Which probability model the entropy stage uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    /// `p = f / Σf` (paper eq. 1–2).
    Proportional,
    /// Frequencies of quantised values (`histogram_bins` bins).
    Histogram,
}

/// The measurement's transform, entropy model and estimator.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AlignerSpec {
    /// IEI, CEI or the raw intensities.
    pub transform: TransformKind,
    /// The entropy probability model (ignored for `identity`).
    pub model: ModelKind,
    /// Bins of the histogram model.
    pub histogram_bins: usize,
    /// CEI with the proportional model: the contrast floor, a fraction of the
    /// image's half-range (`entropy_image::CeiConfig::contrast_floor`; 0 is
    /// the paper's CEI).
    pub contrast_floor: f32,
    /// The estimator.
    pub estimator: EstimatorKind,
}

/// Bins of the histogram model by default.
pub const DEFAULT_HISTOGRAM_BINS: usize = 32;

impl Default for AlignerSpec {
    /// CEI, proportional model, and the direct estimator: the most accurate
    /// on rendered pairs with the paper's offsets (`cargo xtask align-eval`).
    fn default() -> Self {
        Self {
            transform: TransformKind::Cei,
            model: ModelKind::Proportional,
            histogram_bins: DEFAULT_HISTOGRAM_BINS,
            contrast_floor: entropy_image::DEFAULT_CONTRAST_FLOOR,
            estimator: EstimatorKind::Direct,
        }
    }
}

impl AlignerSpec {
    /// The entropy model this spec names.
    #[must_use]
    pub fn entropy_model(&self) -> EntropyModel {
        match self.model {
            ModelKind::Proportional => EntropyModel::Proportional,
            ModelKind::Histogram => EntropyModel::Histogram {
                bins: self.histogram_bins,
            },
        }
    }

    /// The transform this spec names, with the crate's documented defaults
    /// for blocks and threshold.
    ///
    /// # Errors
    /// [`NavError::InvalidConfig`] for an invalid model (e.g. bins < 2).
    pub fn transform(&self) -> Result<Box<dyn PlaneTransform>, NavError> {
        let model = self.entropy_model();
        let invalid = |e: entropy_image::EntropyError| NavError::InvalidConfig {
            field: "aligner",
            value: format!(
                "histogram_bins {}, contrast_floor {} ({e})",
                self.histogram_bins, self.contrast_floor
            ),
            reason: "not a valid entropy transform",
        };
        Ok(match self.transform {
            TransformKind::Identity => Box::new(Identity),
            TransformKind::Iei => {
                let config = IeiConfig {
                    model,
                    ..IeiConfig::paper()
                };
                config.validate().map_err(invalid)?;
                Box::new(config)
            }
            TransformKind::Cei => {
                let config = CeiConfig {
                    model,
                    contrast_floor: self.contrast_floor,
                    ..CeiConfig::paper()
                };
                config.validate().map_err(invalid)?;
                Box::new(config)
            }
        })
    }

    /// The aligner this spec names.
    ///
    /// # Errors
    /// As [`AlignerSpec::transform`].
    pub fn build(&self) -> Result<Box<dyn Aligner>, NavError> {
        let transform = self.transform()?;
        let direct = DirectEstimator::default();
        Ok(match self.estimator {
            EstimatorKind::PaperLk => Box::new(FlowFitAligner {
                transform,
                flow: LucasKanade::paper(),
                fit: AffineFit::paper_defaults(),
            }),
            EstimatorKind::PyramidLk => Box::new(FlowFitAligner {
                transform,
                flow: LucasKanade::default(),
                fit: AffineFit::paper_defaults(),
            }),
            EstimatorKind::Direct => Box::new(DirectAligner {
                transform,
                estimator: direct,
            }),
            EstimatorKind::Retransform => Box::new(RetransformAligner {
                transform,
                initial: direct,
                residual: direct,
                config: RetransformConfig::defaults(),
            }),
        })
    }
}
