//! Photometric differences between a live image and its reference.

use entropy_image::Plane;
use entropy_image::pyramid::gaussian_blur;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::SceneError;

/// How a live image differs from the reference in brightness and quality:
///
/// ```text
/// out = clamp( gain · max(0, blur_σb(I))^γ + offset + σn · n ,  0, 1 ),   n ~ N(0, 1) per pixel
/// ```
///
/// applied in that order: optics (Gaussian blur of standard deviation
/// `blur_sigma_px` pixels: [`entropy_image::pyramid::gaussian_blur`]),
/// sensor response (gamma; negative values are taken as 0 first), exposure
/// (gain and offset), sensor noise (independent Gaussian of standard deviation
/// `noise_sigma`, from a seeded ChaCha8 stream in row-major order), and the
/// sensor's range (the result is always clamped to `[0, 1]`, as a real
/// image saturates; this is also why measured noise on a mid-grey image
/// equals `noise_sigma` but is smaller near 0 or 1).
///
/// [`Appearance::neutral`] leaves an image with values in `[0, 1]` bit for
/// bit unchanged.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Appearance {
    /// Multiplier of the intensity (finite, ≥ 0).
    pub gain: f64,
    /// Added to the intensity (finite).
    pub offset: f64,
    /// Exponent of the sensor response (finite, > 0; 1 is linear).
    pub gamma: f64,
    /// Standard deviation of the additive Gaussian sensor noise, in intensity
    /// units (finite, ≥ 0).
    pub noise_sigma: f64,
    /// Standard deviation of the Gaussian blur, in image pixels (finite,
    /// ≥ 0; 0 is no blur).
    pub blur_sigma_px: f64,
}

impl Default for Appearance {
    /// [`Appearance::neutral`].
    fn default() -> Self {
        Self::neutral()
    }
}

impl Appearance {
    /// No change at all: gain 1, offset 0, gamma 1, no noise, no blur.
    #[must_use]
    pub fn neutral() -> Self {
        Self {
            gain: 1.0,
            offset: 0.0,
            gamma: 1.0,
            noise_sigma: 0.0,
            blur_sigma_px: 0.0,
        }
    }

    /// Check every parameter's range.
    ///
    /// # Errors
    /// [`SceneError::InvalidParameter`] naming the first bad field.
    pub fn validate(&self) -> Result<(), SceneError> {
        let check = |name: &'static str, value: f64, ok: bool, reason: &'static str| {
            if value.is_finite() && ok {
                Ok(())
            } else {
                Err(SceneError::InvalidParameter {
                    name,
                    value,
                    reason,
                })
            }
        };
        check(
            "gain",
            self.gain,
            self.gain >= 0.0,
            "must be finite and >= 0",
        )?;
        check("offset", self.offset, true, "must be finite")?;
        check(
            "gamma",
            self.gamma,
            self.gamma > 0.0,
            "must be finite and > 0",
        )?;
        check(
            "noise_sigma",
            self.noise_sigma,
            self.noise_sigma >= 0.0,
            "must be finite and >= 0",
        )?;
        check(
            "blur_sigma_px",
            self.blur_sigma_px,
            self.blur_sigma_px >= 0.0,
            "must be finite and >= 0",
        )
    }

    /// Apply to `image` with the noise drawn from a ChaCha8 stream seeded by
    /// `seed` (same seed, same bytes).
    ///
    /// # Errors
    /// [`SceneError::InvalidParameter`] for a bad parameter,
    /// [`SceneError::NonFinite`] for a NaN or infinite input sample.
    pub fn apply(&self, image: &Plane, seed: u64) -> Result<Plane, SceneError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        self.apply_with_rng(image, &mut rng)
    }

    /// [`Appearance::apply`] drawing the noise from a caller's generator (a
    /// simulator can keep one stream for a whole run).
    ///
    /// # Errors
    /// As [`Appearance::apply`].
    pub fn apply_with_rng<R: Rng + ?Sized>(
        &self,
        image: &Plane,
        rng: &mut R,
    ) -> Result<Plane, SceneError> {
        self.validate()?;
        let width = image.width() as usize;
        if let Some(index) = image.as_raw().iter().position(|v| !v.is_finite()) {
            return Err(SceneError::NonFinite {
                what: "image",
                x: (index % width) as u32,
                y: (index / width) as u32,
            });
        }
        if image.is_empty() {
            return Ok(image.clone());
        }
        let mut out = if self.blur_sigma_px > 0.0 {
            gaussian_blur(image, self.blur_sigma_px)
        } else {
            image.clone()
        };
        let gain = self.gain as f32;
        let offset = self.offset as f32;
        let gamma = self.gamma as f32;
        let linear = self.gamma == 1.0;
        for v in out.iter_mut() {
            let response = if linear { *v } else { v.max(0.0).powf(gamma) };
            *v = gain * response + offset;
        }
        if self.noise_sigma > 0.0 {
            let sigma = self.noise_sigma as f32;
            for v in out.iter_mut() {
                let n: f32 = rng.sample(StandardNormal);
                *v += sigma * n;
            }
        }
        for v in out.iter_mut() {
            *v = v.clamp(0.0, 1.0);
        }
        Ok(out)
    }
}
