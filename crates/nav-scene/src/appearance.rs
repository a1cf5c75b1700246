//! Photometric differences between a live image and its reference.

use std::borrow::Cow;

use entropy_image::Plane;
use entropy_image::pyramid::gaussian_blur;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::SceneError;
use crate::normal::NormalStream;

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
        let mut out = Plane::new(0, 0);
        self.apply_into(image, seed, &mut out)?;
        Ok(out)
    }

    /// [`Appearance::apply`] into a buffer the caller keeps between images
    /// (resized to `image`'s size when it differs, so a loop of same-sized
    /// images allocates nothing): the same bytes as [`Appearance::apply`].
    ///
    /// The noise is `rand_distr::StandardNormal` drawn from
    /// `ChaCha8Rng::seed_from_u64(seed)` in row-major order, by a sampler
    /// that reproduces it draw for draw without its per-draw overhead.
    ///
    /// # Errors
    /// As [`Appearance::apply`]; `out` is left unspecified on error.
    pub fn apply_into(&self, image: &Plane, seed: u64, out: &mut Plane) -> Result<(), SceneError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let Some(source) = self.prepare(image)? else {
            out.clone_from(image);
            return Ok(());
        };
        resize(out, image.width(), image.height());
        let mut noise = NormalStream::new(&mut rng);
        self.map_samples(source.as_raw(), out.as_mut(), |n| {
            for v in n {
                *v = noise.sample() as f32;
            }
        });
        noise.finish();
        Ok(())
    }

    /// The standard normal deviates [`Appearance::apply_into`] draws for an
    /// image of `len` samples and `seed`, in row-major order, into `out`
    /// (cleared first; its allocation is reused): with them,
    /// [`Appearance::apply_with_noise_into`] gives the bytes of
    /// [`Appearance::apply_into`] without drawing them again, so images that
    /// share a seed and a size (the live images of one step under several
    /// aligners) can share one draw.
    ///
    /// # Examples
    ///
    /// ```
    /// use entropy_image::Plane;
    /// use nav_scene::Appearance;
    ///
    /// let image = Plane::from_fn(32, 32, |x, y| [((x + y) % 7) as f32 / 7.0].into());
    /// let appearance = Appearance { noise_sigma: 0.01, ..Appearance::neutral() };
    /// let mut noise = Vec::new();
    /// Appearance::standard_noise_into(7, 32 * 32, &mut noise);
    /// let mut shared = Plane::new(0, 0);
    /// appearance.apply_with_noise_into(&image, &noise, &mut shared)?;
    /// assert_eq!(shared, appearance.apply(&image, 7)?);
    /// # Ok::<(), nav_scene::SceneError>(())
    /// ```
    pub fn standard_noise_into(seed: u64, len: usize, out: &mut Vec<f32>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut noise = NormalStream::new(&mut rng);
        out.clear();
        out.extend((0..len).map(|_| noise.sample() as f32));
        noise.finish();
    }

    /// [`Appearance::apply_into`] with the sensor noise's standard normal
    /// deviates given (one per sample, row-major; unused without noise):
    /// with those of [`Appearance::standard_noise_into`] for `seed`, the
    /// bytes of `apply_into(image, seed, out)`.
    ///
    /// # Errors
    /// As [`Appearance::apply`]; [`SceneError::InvalidParameter`] when the
    /// image has noise and `noise` is not one deviate per sample.
    pub fn apply_with_noise_into(
        &self,
        image: &Plane,
        noise: &[f32],
        out: &mut Plane,
    ) -> Result<(), SceneError> {
        let Some(source) = self.prepare(image)? else {
            out.clone_from(image);
            return Ok(());
        };
        if self.noise_sigma > 0.0 && noise.len() != source.as_raw().len() {
            return Err(SceneError::InvalidParameter {
                name: "noise",
                value: noise.len() as f64,
                reason: "needs one deviate per image sample",
            });
        }
        resize(out, image.width(), image.height());
        if self.noise_sigma > 0.0 {
            self.map_samples_with_noise(source.as_raw(), noise, out.as_mut());
        } else {
            self.map_samples(source.as_raw(), out.as_mut(), |_| {});
        }
        Ok(())
    }

    /// [`Appearance::apply_with_noise_into`] into a new plane: the same
    /// bytes.
    ///
    /// # Errors
    /// As [`Appearance::apply_with_noise_into`].
    pub fn apply_with_noise(&self, image: &Plane, noise: &[f32]) -> Result<Plane, SceneError> {
        let mut out = Plane::new(0, 0);
        self.apply_with_noise_into(image, noise, &mut out)?;
        Ok(out)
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
        let Some(source) = self.prepare(image)? else {
            return Ok(image.clone());
        };
        let mut out = Plane::new(image.width(), image.height());
        self.map_samples(source.as_raw(), out.as_mut(), |n| {
            for v in n {
                *v = rng.sample(StandardNormal);
            }
        });
        Ok(out)
    }

    /// Checks the parameters and the image; `None` for an empty image (given
    /// back unchanged), else the image the response applies to (blurred
    /// when there is a blur).
    fn prepare<'a>(&self, image: &'a Plane) -> Result<Option<Cow<'a, Plane>>, SceneError> {
        self.validate()?;
        if let Err(entropy_image::EntropyError::NonFinite { x, y }) =
            entropy_image::check_finite(image)
        {
            return Err(SceneError::NonFinite {
                what: "image",
                x,
                y,
            });
        }
        if image.is_empty() {
            return Ok(None);
        }
        Ok(Some(if self.blur_sigma_px > 0.0 {
            Cow::Owned(gaussian_blur(image, self.blur_sigma_px))
        } else {
            Cow::Borrowed(image)
        }))
    }

    /// `out = clamp(gain · response(src) + offset + σn · n, 0, 1)` sample by
    /// sample, `n` the deviates `normal` writes into its slice in row-major
    /// order (called only when `σn > 0`, with `out` itself: the deviates are
    /// drawn first, in one tight loop, then the arithmetic runs as a second,
    /// vectorisable pass). The same `f32` operations in the same order as
    /// the former three passes (response and exposure, noise, clamp), so the
    /// same bytes.
    fn map_samples(&self, src: &[f32], out: &mut [f32], normal: impl FnOnce(&mut [f32])) {
        let gain = self.gain as f32;
        let offset = self.offset as f32;
        let gamma = self.gamma as f32;
        let linear = self.gamma == 1.0;
        let sigma = self.noise_sigma as f32;
        let noisy = self.noise_sigma > 0.0;
        if noisy {
            normal(out);
        }
        // Four monomorphic loops, so that the linear ones vectorise.
        match (linear, noisy) {
            (true, true) => {
                for (o, &v) in out.iter_mut().zip(src) {
                    *o = clamp01((gain * v + offset) + sigma * *o);
                }
            }
            (true, false) => {
                for (o, &v) in out.iter_mut().zip(src) {
                    *o = clamp01(gain * v + offset);
                }
            }
            (false, true) => {
                for (o, &v) in out.iter_mut().zip(src) {
                    *o = clamp01((gain * v.max(0.0).powf(gamma) + offset) + sigma * *o);
                }
            }
            (false, false) => {
                for (o, &v) in out.iter_mut().zip(src) {
                    *o = clamp01(gain * v.max(0.0).powf(gamma) + offset);
                }
            }
        }
    }

    /// [`Appearance::map_samples`] with noise (`σn > 0`) whose deviates are
    /// given: the same operations on the same values, read from `noise`
    /// instead of a copy of it in `out`, so the same bytes.
    fn map_samples_with_noise(&self, src: &[f32], noise: &[f32], out: &mut [f32]) {
        let gain = self.gain as f32;
        let offset = self.offset as f32;
        let gamma = self.gamma as f32;
        let sigma = self.noise_sigma as f32;
        if self.gamma == 1.0 {
            for ((o, &v), &n) in out.iter_mut().zip(src).zip(noise) {
                *o = clamp01((gain * v + offset) + sigma * n);
            }
        } else {
            for ((o, &v), &n) in out.iter_mut().zip(src).zip(noise) {
                *o = clamp01((gain * v.max(0.0).powf(gamma) + offset) + sigma * n);
            }
        }
    }
}

/// `v.clamp(0.0, 1.0)` (the same value for every input, NaN included).
#[inline(always)]
fn clamp01(v: f32) -> f32 {
    v.clamp(0.0, 1.0)
}

/// Make `out` a `width × height` plane, reusing its allocation when the size
/// already matches (the samples are overwritten by the caller).
pub(crate) fn resize(out: &mut Plane, width: u32, height: u32) {
    if out.dimensions() != (width, height) {
        *out = Plane::new(width, height);
    }
}

#[cfg(test)]
mod tests {
    use proptest::prelude::{Just, ProptestConfig, any, prop_assert_eq, prop_oneof, proptest};
    use rand::Rng;

    use super::*;

    /// The former implementation, three passes with the generic sampler: the
    /// reference the fused pass and the fast sampler must match bit for bit.
    fn three_passes(a: &Appearance, image: &Plane, seed: u64) -> Plane {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut out = if a.blur_sigma_px > 0.0 {
            gaussian_blur(image, a.blur_sigma_px)
        } else {
            image.clone()
        };
        let (gain, offset, gamma) = (a.gain as f32, a.offset as f32, a.gamma as f32);
        for v in out.iter_mut() {
            let response = if a.gamma == 1.0 {
                *v
            } else {
                v.max(0.0).powf(gamma)
            };
            *v = gain * response + offset;
        }
        if a.noise_sigma > 0.0 {
            let sigma = a.noise_sigma as f32;
            for v in out.iter_mut() {
                let n: f32 = rng.sample(StandardNormal);
                *v += sigma * n;
            }
        }
        for v in out.iter_mut() {
            *v = v.clamp(0.0, 1.0);
        }
        out
    }

    fn texture(w: u32, h: u32) -> Plane {
        Plane::from_fn(w, h, |x, y| {
            image::Luma([0.5 + 0.45 * ((x as f32) * 0.37 + (y as f32) * 0.11).sin()])
        })
    }

    fn bits(p: &Plane) -> Vec<u32> {
        p.as_raw().iter().map(|v| v.to_bits()).collect()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        #[test]
        fn fused_pass_matches_the_three_passes(
            gain in 0.0..2.0_f64,
            offset in -0.3..0.3_f64,
            gamma in prop_oneof![Just(1.0_f64), 0.3..3.0_f64],
            noise_sigma in prop_oneof![Just(0.0_f64), 0.0..0.2_f64],
            blur_sigma_px in prop_oneof![Just(0.0_f64), 0.0..2.0_f64],
            seed in any::<u64>(),
            w in 1_u32..40,
            h in 1_u32..40,
        ) {
            let a = Appearance { gain, offset, gamma, noise_sigma, blur_sigma_px };
            let image = texture(w, h);
            let expected = bits(&three_passes(&a, &image, seed));
            prop_assert_eq!(bits(&a.apply(&image, seed).unwrap()), expected.clone());
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            prop_assert_eq!(bits(&a.apply_with_rng(&image, &mut rng).unwrap()), expected.clone());
            // a reused buffer, first of another size
            let mut out = texture(3, 5);
            a.apply_into(&image, seed, &mut out).unwrap();
            prop_assert_eq!(bits(&out), expected);
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]
        /// Shared deviates give the bytes of drawing them in place.
        #[test]
        fn given_noise_matches_drawn_noise(
            gain in 0.0..2.0_f64,
            gamma in prop_oneof![Just(1.0_f64), 0.3..3.0_f64],
            noise_sigma in prop_oneof![Just(0.0_f64), 0.0..0.2_f64],
            blur_sigma_px in prop_oneof![Just(0.0_f64), 0.0..2.0_f64],
            seed in any::<u64>(),
            w in 1_u32..40,
            h in 1_u32..40,
        ) {
            let a = Appearance { gain, offset: 0.02, gamma, noise_sigma, blur_sigma_px };
            let image = texture(w, h);
            let mut noise = vec![1.0; 3];
            Appearance::standard_noise_into(seed, (w * h) as usize, &mut noise);
            let mut out = texture(2, 2);
            a.apply_with_noise_into(&image, &noise, &mut out).unwrap();
            let expected = bits(&a.apply(&image, seed).unwrap());
            prop_assert_eq!(bits(&out), expected.clone());
            prop_assert_eq!(bits(&a.apply_with_noise(&image, &noise).unwrap()), expected);
        }
    }

    #[test]
    fn noise_of_the_wrong_length_is_an_error() {
        let a = Appearance {
            noise_sigma: 0.01,
            ..Appearance::neutral()
        };
        let mut out = Plane::new(0, 0);
        assert!(matches!(
            a.apply_with_noise_into(&texture(4, 4), &[0.0; 15], &mut out),
            Err(SceneError::InvalidParameter { name: "noise", .. })
        ));
        assert!(matches!(
            a.apply_with_noise(&texture(4, 4), &[0.0; 17]),
            Err(SceneError::InvalidParameter { name: "noise", .. })
        ));
    }

    #[test]
    fn paper_noise_on_a_camera_image_matches_the_three_passes() {
        let a = Appearance {
            noise_sigma: 0.01,
            ..Appearance::neutral()
        };
        let image = texture(256, 256);
        let mut out = Plane::new(256, 256);
        for seed in [0, 2015 ^ 0x5EED_1AAE, u64::MAX] {
            a.apply_into(&image, seed, &mut out).unwrap();
            assert_eq!(bits(&out), bits(&three_passes(&a, &image, seed)));
        }
    }
}
