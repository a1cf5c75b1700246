//! `align-eval --source texture`: pairs of an analytic texture (a seeded sum
//! of sines from `test-kit`) sampled exactly at warped coordinates, so the
//! truth carries no rendering error at all — no footprint averaging, no map
//! resampling — and a bias of an estimator shows as itself. (This was
//! motion-model's `evaluate` example.)
//!
//! Pair `k` of a set seeded `seed`: the texture `Texture::detailed(1000·seed
//! + k)` (40 waves, wavelengths 4–128 px), 256², a live image zoomed by `s`
//! uniform in [0.93, 1.08] and shifted by `(tx, ty)` each uniform in ±20 px
//! (`Affine::from_similarity(s, 0, tx, ty)`), both with Gaussian noise
//! σ = 0.01 (noise seeds `2k`, `2k + 1`). The photometric set (seeded
//! `seed + 1` by align-eval) changes the live image's gain in [0.6, 1.4],
//! offset in [−0.15, 0.15] and gamma in [0.6, 1.6] — wider than the rendered
//! set's. All draws come from `SplitMix64(seed)` in that order.

use motion_model::Affine;
use test_kit::{SplitMix64, Texture, about_centre, photometric};

use crate::align_eval::Pair;

/// Side of the images, pixels.
const SIZE: u32 = 256;
/// Sensor noise, both images.
const NOISE_SIGMA: f64 = 0.01;

/// The `n × n` image of `texture` moved by the centred `affine`, with noise.
fn warped(texture: &Texture, affine: &Affine, seed: u64) -> entropy_image::Plane {
    let inverse = affine.inverse().unwrap_or_default();
    texture.render_noisy(
        SIZE,
        SIZE,
        about_centre(SIZE, |x, y| inverse.map_point(x, y)),
        NOISE_SIGMA,
        seed,
    )
}

/// `count` texture pairs (see the module docs).
pub fn make_pairs(count: usize, photometric_change: bool, seed: u64) -> Vec<Pair> {
    let mut rng = SplitMix64(seed);
    (0..count)
        .map(|k| {
            let texture = Texture::detailed(seed.wrapping_mul(1000) + k as u64);
            let truth = Affine::from_similarity(
                rng.range(0.93, 1.08),
                0.0,
                rng.range(-20.0, 20.0),
                rng.range(-20.0, 20.0),
            );
            let reference = warped(&texture, &Affine::identity(), 2 * k as u64);
            let mut live = warped(&texture, &truth, 2 * k as u64 + 1);
            if photometric_change {
                let gain = rng.range(0.6, 1.4) as f32;
                let offset = rng.range(-0.15, 0.15) as f32;
                let gamma = rng.range(0.6, 1.6) as f32;
                live = photometric(&live, gain, offset, gamma);
            }
            Pair {
                reference,
                live,
                truth,
            }
        })
        .collect()
}
