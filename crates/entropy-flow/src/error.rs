//! The crate's one error type.

/// Everything that can go wrong in this crate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FlowError {
    /// Reference and live planes differ in size.
    #[error("planes differ in size: reference {reference_w}x{reference_h}, live {live_w}x{live_h}")]
    SizeMismatch {
        /// Reference width.
        reference_w: u32,
        /// Reference height.
        reference_h: u32,
        /// Live width.
        live_w: u32,
        /// Live height.
        live_h: u32,
    },
}
