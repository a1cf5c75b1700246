//! Analytic textures: `f(x, y) = 0.5 + Σ_k a_k·sin(kx_k·x + ky_k·y + φ_k)`,
//! seeded, with wavelengths log-uniform over a band and amplitudes
//! `a_k ∝ √λ_k` (more energy at low frequencies, as in natural images).
//!
//! Two recipes, each kept bit for bit because the suites' expectations were
//! set on them: [`Texture::splitmix`] (the motion-model suite's) and
//! [`Texture::chacha`] (the entropy-flow suite's). They differ in their
//! generator, in how the band is given and in their total amplitude.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::{Plane, SplitMix64, plane_of};

/// The longest wavelength of [`Texture::splitmix`], pixels.
const SPLITMIX_MAX_WAVELENGTH: f64 = 128.0;
/// Seed offset of the sensor noise of [`Texture::render_noisy`].
const NOISE_SEED_MIX: u64 = 0xA5A5_5A5A;

/// One sine component.
#[derive(Clone, Copy, Debug)]
struct Wave {
    kx: f64,
    ky: f64,
    phase: f64,
    amplitude: f64,
}

/// A seeded sum of sines (see the module docs).
#[derive(Clone, Debug)]
pub struct Texture {
    waves: Vec<Wave>,
}

impl Texture {
    /// `n_waves` components drawn from [`SplitMix64`]`(seed)`: angular
    /// frequency log-uniform in `[2π/128, 2π/min_wavelength]`, direction and
    /// phase uniform, amplitude `∝ 1/√(ω/ω_min)`, amplitudes summing to 0.8.
    pub fn splitmix(seed: u64, n_waves: usize, min_wavelength: f64) -> Self {
        let mut rng = SplitMix64(seed);
        let mut waves = Vec::with_capacity(n_waves);
        let (wmin, wmax) = (
            std::f64::consts::TAU / SPLITMIX_MAX_WAVELENGTH,
            std::f64::consts::TAU / min_wavelength,
        );
        let mut total = 0.0;
        for _ in 0..n_waves {
            // log-uniform frequency
            let w = (wmin.ln() + (wmax.ln() - wmin.ln()) * rng.uniform()).exp();
            let dir = rng.range(0.0, std::f64::consts::TAU);
            let amp = 1.0 / (w / wmin).sqrt();
            total += amp;
            waves.push(Wave {
                kx: w * dir.cos(),
                ky: w * dir.sin(),
                phase: rng.range(0.0, std::f64::consts::TAU),
                amplitude: amp,
            });
        }
        for wave in &mut waves {
            wave.amplitude *= 0.4 / total.max(1e-12) * 2.0;
        }
        Self { waves }
    }

    /// `n_waves` components drawn from ChaCha8 seeded with `seed`:
    /// wavelength log-uniform in `[min_wavelength, max_wavelength]` pixels,
    /// direction and phase uniform, amplitude `∝ √λ`, amplitudes summing
    /// to 0.4.
    pub fn chacha(seed: u64, n_waves: usize, min_wavelength: f64, max_wavelength: f64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut waves: Vec<Wave> = (0..n_waves)
            .map(|_| {
                let wavelength =
                    (rng.random_range(min_wavelength.ln()..=max_wavelength.ln())).exp();
                let angle = rng.random_range(0.0..std::f64::consts::TAU);
                let k = std::f64::consts::TAU / wavelength;
                let phase = rng.random_range(0.0..std::f64::consts::TAU);
                Wave {
                    kx: k * angle.cos(),
                    ky: k * angle.sin(),
                    phase,
                    amplitude: wavelength.sqrt(),
                }
            })
            .collect();
        let total: f64 = waves.iter().map(|w| w.amplitude).sum();
        for w in &mut waves {
            w.amplitude *= 0.4 / total;
        }
        Self { waves }
    }

    /// Fine detail for the estimators: [`Texture::splitmix`] with 40 waves,
    /// wavelengths 4–128 px, values in about 0.5 ± 0.8.
    pub fn detailed(seed: u64) -> Self {
        Self::splitmix(seed, 40, 4.0)
    }

    /// Smooth, for flow: [`Texture::chacha`] with 16 waves, wavelengths
    /// 8–128 px, values in 0.5 ± 0.4.
    pub fn smooth(seed: u64) -> Self {
        Self::chacha(seed, 16, 8.0, 128.0)
    }

    /// `f(x, y)`.
    pub fn value(&self, x: f64, y: f64) -> f64 {
        0.5 + self
            .waves
            .iter()
            .map(|w| w.amplitude * (w.kx * x + w.ky * y + w.phase).sin())
            .sum::<f64>()
    }

    /// A `width × height` plane whose pixel `(x, y)` holds `f(warp(x, y))`:
    /// `warp` says which texture point each pixel sees (for a live image, the
    /// inverse of the motion, e.g. [`crate::Motion::inverse`]).
    pub fn render(&self, width: u32, height: u32, warp: impl Fn(f64, f64) -> (f64, f64)) -> Plane {
        self.render_noisy(width, height, warp, 0.0, 0)
    }

    /// As [`Texture::render`], plus Gaussian sensor noise of standard
    /// deviation `sigma` drawn in raster order from
    /// [`SplitMix64`]`(seed ^ 0xA5A5_5A5A)` (no draw at all when `sigma` is 0).
    pub fn render_noisy(
        &self,
        width: u32,
        height: u32,
        warp: impl Fn(f64, f64) -> (f64, f64),
        sigma: f64,
        seed: u64,
    ) -> Plane {
        let mut rng = SplitMix64(seed ^ NOISE_SEED_MIX);
        let mut data = Vec::with_capacity(width as usize * height as usize);
        for y in 0..height {
            for x in 0..width {
                let (sx, sy) = warp(f64::from(x), f64::from(y));
                let mut v = self.value(sx, sy);
                if sigma > 0.0 {
                    v += sigma * rng.normal();
                }
                data.push(v as f32);
            }
        }
        plane_of(width, height, data)
    }
}

/// A live camera's photometric change: `out = gain · max(v, 0)^gamma + offset`.
pub fn photometric(plane: &Plane, gain: f32, offset: f32, gamma: f32) -> Plane {
    let data = plane
        .as_raw()
        .iter()
        .map(|v| gain * v.max(0.0).powf(gamma) + offset)
        .collect();
    plane_of(plane.width(), plane.height(), data)
}

#[cfg(test)]
mod tests {
    use super::Texture;

    #[test]
    fn a_texture_stays_in_its_band_of_values() {
        for (texture, half_range) in [(Texture::detailed(1), 0.8), (Texture::smooth(1), 0.4)] {
            let plane = texture.render(64, 64, |x, y| (x, y));
            for v in plane.as_raw() {
                assert!((f64::from(*v) - 0.5).abs() <= half_range + 1e-6, "{v}");
            }
        }
    }

    #[test]
    fn noise_free_rendering_draws_no_noise() {
        let texture = Texture::detailed(4);
        let a = texture.render(16, 16, |x, y| (x, y));
        let b = texture.render_noisy(16, 16, |x, y| (x, y), 0.0, 99);
        assert_eq!(a.as_raw(), b.as_raw());
        let c = texture.render_noisy(16, 16, |x, y| (x, y), 0.01, 99);
        assert_ne!(a.as_raw(), c.as_raw());
    }
}
