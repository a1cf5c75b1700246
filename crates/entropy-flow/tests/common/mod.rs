//! Analytic test textures: a sum of sinusoids evaluated at exactly warped
//! coordinates, so a pair with a known motion has no interpolation error.

#![allow(dead_code, clippy::expect_used)]

use entropy_flow::{FlowField, FlowPoint};
use entropy_image::{Mapped, PixelMap, Plane, plane_from_vec};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// f(x, y) = 0.5 + Σ_k a_k sin(ω_k·(x, y) + φ_k).
pub struct Texture {
    waves: Vec<(f64, f64, f64, f64)>,
}

impl Texture {
    /// `n` waves with wavelengths log-uniform in `[min_wavelength,
    /// max_wavelength]` pixels, amplitude ∝ √wavelength (more energy at low
    /// frequencies, as in natural images), amplitudes summing to 0.4, random
    /// directions and phases.
    pub fn new(seed: u64, n: usize, min_wavelength: f64, max_wavelength: f64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut waves: Vec<(f64, f64, f64, f64)> = (0..n)
            .map(|_| {
                let wavelength =
                    (rng.random_range(min_wavelength.ln()..=max_wavelength.ln())).exp();
                let angle = rng.random_range(0.0..std::f64::consts::TAU);
                let k = std::f64::consts::TAU / wavelength;
                let phase = rng.random_range(0.0..std::f64::consts::TAU);
                (k * angle.cos(), k * angle.sin(), phase, wavelength.sqrt())
            })
            .collect();
        let total: f64 = waves.iter().map(|w| w.3).sum();
        for w in &mut waves {
            w.3 *= 0.4 / total;
        }
        Self { waves }
    }

    /// The default test texture: 16 waves, wavelengths 8–128 px.
    pub fn standard(seed: u64) -> Self {
        Self::new(seed, 16, 8.0, 128.0)
    }

    pub fn at(&self, x: f64, y: f64) -> f64 {
        0.5 + self
            .waves
            .iter()
            .map(|&(kx, ky, phase, a)| a * (kx * x + ky * y + phase).sin())
            .sum::<f64>()
    }

    /// A `w × h` plane whose pixel `(x, y)` holds `f(warp(x, y))`.
    pub fn render(&self, w: u32, h: u32, warp: impl Fn(f64, f64) -> (f64, f64)) -> Plane {
        let mut data = Vec::with_capacity(w as usize * h as usize);
        for y in 0..h {
            for x in 0..w {
                let (sx, sy) = warp(f64::from(x), f64::from(y));
                data.push(self.at(sx, sy) as f32);
            }
        }
        plane_from_vec(w, h, data).expect("plane")
    }
}

/// A known motion: the feature at reference `p` appears in the live image at
/// `c + m·(p − c) + t`, `c` the image centre.
#[derive(Clone, Copy, Debug)]
pub struct Motion {
    pub m: [[f64; 2]; 2],
    pub t: [f64; 2],
    pub centre: [f64; 2],
}

impl Motion {
    pub fn translation(tx: f64, ty: f64, size: u32) -> Self {
        Self::similarity(1.0, 0.0, tx, ty, size)
    }

    /// Zoom `scale` and rotation `degrees` about the centre, then `(tx, ty)`.
    pub fn similarity(scale: f64, degrees: f64, tx: f64, ty: f64, size: u32) -> Self {
        let (s, c) = degrees.to_radians().sin_cos();
        let centre = (f64::from(size) - 1.0) / 2.0;
        Self {
            m: [[scale * c, -scale * s], [scale * s, scale * c]],
            t: [tx, ty],
            centre: [centre, centre],
        }
    }

    /// Where reference point `(x, y)` goes.
    pub fn forward(&self, x: f64, y: f64) -> (f64, f64) {
        let (dx, dy) = (x - self.centre[0], y - self.centre[1]);
        (
            self.centre[0] + self.m[0][0] * dx + self.m[0][1] * dy + self.t[0],
            self.centre[1] + self.m[1][0] * dx + self.m[1][1] * dy + self.t[1],
        )
    }

    /// Which reference point lands on live pixel `(x, y)`.
    pub fn inverse(&self, x: f64, y: f64) -> (f64, f64) {
        let (dx, dy) = (
            x - self.centre[0] - self.t[0],
            y - self.centre[1] - self.t[1],
        );
        let det = self.m[0][0] * self.m[1][1] - self.m[0][1] * self.m[1][0];
        (
            self.centre[0] + (self.m[1][1] * dx - self.m[0][1] * dy) / det,
            self.centre[1] + (-self.m[1][0] * dx + self.m[0][0] * dy) / det,
        )
    }

    /// True displacement of reference point `(x, y)`.
    pub fn displacement(&self, x: f64, y: f64) -> (f64, f64) {
        let (fx, fy) = self.forward(x, y);
        (fx - x, fy - y)
    }
}

/// Reference and live identity-mapped planes of a texture under a motion.
pub fn pair(texture: &Texture, size: u32, motion: &Motion) -> (Mapped, Mapped) {
    let reference = texture.render(size, size, |x, y| (x, y));
    let live = texture.render(size, size, |x, y| motion.inverse(x, y));
    let map = PixelMap::identity(size, size);
    (
        Mapped {
            plane: reference,
            map,
        },
        Mapped { plane: live, map },
    )
}

/// Flow error `|(u, v) − truth|` of every valid point, sorted.
pub fn errors(flow: &FlowField, motion: &Motion) -> Vec<f64> {
    let mut out: Vec<f64> = flow
        .valid_points()
        .map(|p: &FlowPoint| {
            let (tu, tv) = motion.displacement(f64::from(p.x), f64::from(p.y));
            (f64::from(p.u) - tu).hypot(f64::from(p.v) - tv)
        })
        .collect();
    out.sort_by(f64::total_cmp);
    out
}

/// The `q`-quantile (0..=1) of sorted values.
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    assert!(!sorted.is_empty(), "no values");
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}
