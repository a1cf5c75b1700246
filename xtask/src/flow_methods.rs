//! Flow-based estimators for the evaluation (pyramidal Lucas–Kanade, then a
//! fit); kept apart so the list grows with the flow crate.

use entropy_image::PlaneTransform;
use motion_model::Aligner;

/// Flow-then-fit aligners for `transform`.
pub fn methods<T: PlaneTransform + Clone + 'static>(
    _transform: T,
) -> Vec<(String, Box<dyn Aligner>)> {
    Vec::new()
}
