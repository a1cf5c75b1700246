//! The workspace's dev-only test kit: what the test suites share to make
//! inputs with a known truth and to hold outputs against committed goldens.
//!
//! - [`Texture`]: a seeded sum of sines `f(x, y) = 0.5 + Σ_k a_k·sin(k_k·(x, y) + φ_k)`,
//!   evaluated exactly at warped coordinates, so a rendered pair with a known
//!   motion carries no interpolation error;
//! - [`SplitMix64`]: the tiny seeded generator the tests draw motions,
//!   outliers and sensor noise from;
//! - [`Motion`] and [`about_centre`]: known warps about the image centre;
//! - [`photometric`]: a gain / offset / gamma change of a live image;
//! - [`golden`]: `.npy` goldens under the workspace's `fixtures/`, compared
//!   within a tolerance and rewritten only on purpose (`REGENERATE=1`).
//!
//! It depends on none of the workspace's crates (a plane is the image
//! crate's `ImageBuffer<Luma<f32>, Vec<f32>>`, as `entropy_image::Plane`),
//! so every crate may take it as a dev-dependency without a cycle. It is
//! not published and no library depends on it.
//!
//! # Examples
//!
//! ```
//! use test_kit::{Motion, Texture};
//!
//! let texture = Texture::smooth(7);
//! let motion = Motion::translation(2.0, -1.0, 64);
//! let reference = texture.render(64, 64, |x, y| (x, y));
//! let live = texture.render(64, 64, |x, y| motion.inverse(x, y));
//! // The feature at reference (20, 30) is at (22, 29) in the live image.
//! assert_eq!(motion.forward(20.0, 30.0), (22.0, 29.0));
//! assert_eq!(live.get_pixel(22, 29), reference.get_pixel(20, 30));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod golden;
mod rng;
mod texture;
mod warp;

pub use rng::SplitMix64;
pub use texture::{Texture, photometric};
pub use warp::{Motion, about_centre};

/// A luma plane of f32 samples: the same type as `entropy_image::Plane`.
pub type Plane = image::ImageBuffer<image::Luma<f32>, Vec<f32>>;

/// The plane of `width × height` row-major samples (a blank plane if the
/// length is wrong, which the kit's own callers never do).
fn plane_of(width: u32, height: u32, data: Vec<f32>) -> Plane {
    Plane::from_raw(width, height, data).unwrap_or_else(|| Plane::new(width, height))
}
