//! The motion-model suite's glue over the workspace's `test-kit`: the live
//! image of a kit texture under a centred [`Affine`] (the crate's own
//! convention, so it cannot live in the kit, which names no crate of ours)
//! and the errors of an estimate against the truth.
#![allow(dead_code)]

use entropy_image::Plane;
use motion_model::Affine;
use test_kit::{Texture, about_centre};

/// Images of a texture under a centred affine.
pub trait AffineTexture {
    /// The reference image: `f` at each pixel.
    fn reference(&self, n: u32) -> Plane;
    /// The `n × n` image whose content has moved by `affine` (reference →
    /// live, centred pixels): `live(p) = f(A⁻¹(p))`, plus Gaussian noise
    /// `sigma` drawn from `seed`.
    fn warped(&self, n: u32, affine: &Affine, sigma: f64, seed: u64) -> Plane;
}

impl AffineTexture for Texture {
    fn reference(&self, n: u32) -> Plane {
        self.warped(n, &Affine::identity(), 0.0, 0)
    }

    fn warped(&self, n: u32, affine: &Affine, sigma: f64, seed: u64) -> Plane {
        let inverse = affine.inverse().unwrap_or_default();
        self.render_noisy(
            n,
            n,
            about_centre(n, |x, y| inverse.map_point(x, y)),
            sigma,
            seed,
        )
    }
}

/// Translation error (px, at the centre) and scale error (relative) of an
/// estimate against the truth.
pub fn errors(estimate: &Affine, truth: &Affine) -> (f64, f64) {
    let (tx, ty) = estimate.translation();
    let (ux, uy) = truth.translation();
    (
        (tx - ux).hypot(ty - uy),
        (estimate.similarity_scale() / truth.similarity_scale() - 1.0).abs(),
    )
}
