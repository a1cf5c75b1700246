//! Entropy images: the intensity entropy image (IEI) and the contrast entropy
//! image (CEI) of Huang, Liu & Liu (2015), by summed-area block entropy.

mod error;
mod plane;
mod transform;

pub use error::EntropyError;
pub use plane::{Mapped, Par, PixelMap, Plane, check_finite, plane_from_vec};
pub use transform::{Identity, PlaneTransform};
