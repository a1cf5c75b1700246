//! The crate's one error type.

/// Everything that can go wrong in this crate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MotionError {
    /// Fewer valid points than the model needs.
    #[error("too few valid points: {found}, the {model} model needs at least {needed}")]
    TooFewPoints {
        /// Valid points found.
        found: usize,
        /// Minimum for the model.
        needed: usize,
        /// Model name.
        model: &'static str,
    },
    /// The transform failed.
    #[error(transparent)]
    Transform(#[from] entropy_image::EntropyError),
    /// The flow estimator failed.
    #[error(transparent)]
    Flow(#[from] entropy_flow::FlowError),
}
