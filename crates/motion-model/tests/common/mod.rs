//! Analytic textures for ground truth: `f(x, y) = c + Σ_k a_k·sin(w_k·(x, y) + φ_k)`,
//! seeded, sampled exactly at warped coordinates, so an image pair with a
//! known affine is exact (up to the optional sensor noise).
#![allow(dead_code)]

use entropy_image::{Plane, plane_from_vec};
use motion_model::Affine;

/// SplitMix64: a tiny seeded generator for the tests.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// A sum of sines with a roughly 1/f spectrum.
pub struct Texture {
    waves: Vec<(f64, f64, f64, f64)>, // (wx, wy, phase, amplitude)
}

impl Texture {
    /// `n_waves` components, wavelengths between `min_wavelength` and 128 px.
    pub fn new(seed: u64, n_waves: usize, min_wavelength: f64) -> Self {
        let mut rng = Rng(seed);
        let mut waves = Vec::with_capacity(n_waves);
        let (wmin, wmax) = (
            std::f64::consts::TAU / 128.0,
            std::f64::consts::TAU / min_wavelength,
        );
        let mut total = 0.0;
        for _ in 0..n_waves {
            // log-uniform frequency
            let w = (wmin.ln() + (wmax.ln() - wmin.ln()) * rng.uniform()).exp();
            let dir = rng.range(0.0, std::f64::consts::TAU);
            let amp = 1.0 / (w / wmin).sqrt();
            total += amp;
            waves.push((
                w * dir.cos(),
                w * dir.sin(),
                rng.range(0.0, std::f64::consts::TAU),
                amp,
            ));
        }
        for wave in &mut waves {
            wave.3 *= 0.4 / total.max(1e-12) * 2.0;
        }
        Self { waves }
    }

    /// The paper-like default: 40 waves, wavelengths down to 4 px.
    pub fn standard(seed: u64) -> Self {
        Self::new(seed, 40, 4.0)
    }

    pub fn value(&self, x: f64, y: f64) -> f64 {
        0.5 + self
            .waves
            .iter()
            .map(|(wx, wy, p, a)| a * (wx * x + wy * y + p).sin())
            .sum::<f64>()
    }

    /// The reference image: `f` at each pixel.
    pub fn reference(&self, n: u32) -> Plane {
        self.render(n, &Affine::identity(), 0.0, 0)
    }

    /// The image whose content has moved by `affine` (reference → live,
    /// centred pixels): `live(p) = f(A⁻¹(p))`, plus Gaussian noise `sigma`.
    pub fn render(&self, n: u32, affine: &Affine, sigma: f64, seed: u64) -> Plane {
        let inverse = affine.inverse().unwrap_or_default();
        let c = (f64::from(n) - 1.0) / 2.0;
        let mut rng = Rng(seed ^ 0xA5A5_5A5A);
        let mut data = Vec::with_capacity((n * n) as usize);
        for i in 0..n {
            for j in 0..n {
                let (x, y) = inverse.map_point(f64::from(j) - c, f64::from(i) - c);
                let mut v = self.value(x + c, y + c);
                if sigma > 0.0 {
                    v += sigma * rng.normal();
                }
                data.push(v as f32);
            }
        }
        plane_from_vec(n, n, data).unwrap_or_else(|_| Plane::new(n, n))
    }
}

/// `out = gain · clamp(v, 0, ∞)^gamma + offset`.
pub fn photometric(plane: &Plane, gain: f32, offset: f32, gamma: f32) -> Plane {
    let data = plane
        .as_raw()
        .iter()
        .map(|v| gain * v.max(0.0).powf(gamma) + offset)
        .collect();
    plane_from_vec(plane.width(), plane.height(), data).unwrap_or_else(|_| plane.clone())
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
