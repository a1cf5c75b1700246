//! Entropy flow: Lucas–Kanade between two planes (paper eq. 4–7).

mod error;
mod field;

pub use entropy_image::{Mapped, Par};
pub use error::FlowError;
pub use field::{FlowField, FlowPoint, InvalidReason, PointStatus};

/// Estimates a flow field from a reference plane to a live plane. Both must
/// come from the same transform on source images of the same size.
pub trait FlowEstimator: Send + Sync {
    /// The flow mapping reference pixels to live pixels, in source pixels.
    ///
    /// # Errors
    /// Planes of different sizes or maps, or planes too small for the window.
    fn estimate(&self, reference: &Mapped, live: &Mapped, par: Par) -> Result<FlowField, FlowError>;
}
