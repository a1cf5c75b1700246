//! Global alignment (draft).

mod aligner;
mod correlate;
mod error;
mod fft2;
mod logpolar;
mod prepare;
#[cfg(test)]
mod tests;

pub use aligner::{
    GlobalAligner, GlobalConfig, MIN_RELIABLE_PSR, MIN_SIDE, Similarity, SimilarityEstimate,
    TranslationEstimate,
};
pub use correlate::{Confidence, PEAK_EXCLUSION_RADIUS};
pub use entropy_image::Plane;
pub use error::GlobalError;
