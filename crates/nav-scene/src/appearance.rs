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
/// sensor response (gamma; negative values are taken as 0 first; see
/// below for its accuracy), exposure
/// (gain and offset), sensor noise (independent Gaussian of standard deviation
/// `noise_sigma`, from a seeded ChaCha8 stream in row-major order), and the
/// sensor's range (the result is always clamped to `[0, 1]`, as a real
/// image saturates; this is also why measured noise on a mid-grey image
/// equals `noise_sigma` but is smaller near 0 or 1).
///
/// [`Appearance::neutral`] leaves an image with values in `[0, 1]` bit for
/// bit unchanged.
///
/// **Gamma.** `x^γ` (with `γ` rounded to `f32`, as it is applied) is this
/// crate's own, evaluated as `2^(γ·log₂ x)` in `f64` (series of 9 and 13
/// terms by Estrin's scheme, no fused multiply-add, so the same bits on every instruction set
/// and platform, whatever its libm) in the lanes of the instruction set
/// found at run time, then rounded once to `f32`: within **1 ulp** of the
/// correctly rounded `x^γ` for every finite `x ≥ 0` and `γ > 0` (test
/// `gamma_pow_is_within_one_ulp`; on all of the 1 065 353 217 `f32` in
/// `[0, 1]` it differs from `(x as f64).powf(γ as f64) as f32` for 13, 0,
/// 16, 18 and 29 inputs at `γ` = 1.3, 0.5, 2.2, 1/2.2 and 0.8, and from
/// glibc's `powf` for 0.03 to 0.06 % of them: test `gamma_pow_exhaustive`).
/// `0^γ = 0`, `1^γ = 1` and `γ = 1` (the identity, no power taken) are
/// exact. (Before, the response was the platform's `f32::powf`.)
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
            (false, noisy) => pulp::Arch::new().dispatch(GammaSamples {
                src,
                out,
                noise: if noisy { Noise::InOut } else { Noise::None },
                gain,
                offset,
                gamma: f64::from(gamma),
                sigma,
            }),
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
            pulp::Arch::new().dispatch(GammaSamples {
                src,
                out,
                noise: Noise::Given(noise),
                gain,
                offset,
                gamma: f64::from(gamma),
                sigma,
            });
        }
    }
}

/// Where [`GammaSamples`] reads the noise deviates.
enum Noise<'a> {
    /// No noise.
    None,
    /// In `out` (drawn there first).
    InOut,
    /// In this slice.
    Given(&'a [f32]),
}

/// `out = clamp(gain · gamma_pow(max(src, 0), γ) + offset [+ σ·n], 0, 1)`,
/// compiled for the dispatched instruction set.
struct GammaSamples<'a> {
    src: &'a [f32],
    out: &'a mut [f32],
    noise: Noise<'a>,
    gain: f32,
    offset: f32,
    gamma: f64,
    sigma: f32,
}

impl pulp::WithSimd for GammaSamples<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let GammaSamples {
            src,
            out,
            noise,
            gain,
            offset,
            gamma,
            sigma,
        } = self;
        let response = |v: f32| gamma_pow(v.max(0.0), gamma);
        match noise {
            Noise::None => {
                for (o, &v) in out.iter_mut().zip(src) {
                    *o = clamp01(gain * response(v) + offset);
                }
            }
            Noise::InOut => {
                for (o, &v) in out.iter_mut().zip(src) {
                    *o = clamp01((gain * response(v) + offset) + sigma * *o);
                }
            }
            Noise::Given(noise) => {
                for ((o, &v), &n) in out.iter_mut().zip(src).zip(noise) {
                    *o = clamp01((gain * response(v) + offset) + sigma * n);
                }
            }
        }
    }
}

/// `f32` bits of the `f32` nearest √½: mantissas are taken in `[√½, √2)`.
const SQRT_HALF_BITS: u32 = 0x3F35_04F3;
/// `1.5 · 2^52`: adding and subtracting it rounds an `f64` below 2^51 in
/// magnitude to the nearest integer (ties to even), leaving the integer in
/// the low bits of the sum.
const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;

/// `log₂ m = s · Σ_k LOG2_SERIES[k] · s^(2k)` with `s = (m − 1)/(m + 1)`
/// (`ln m = 2·artanh s`): `LOG2_SERIES[k] = 2 / ((2k + 1)·ln 2)`. For `m` in
/// `[√½, √2)`, `s² ≤ 0.0295` and the 9 terms leave a relative error below
/// 10⁻¹⁵.
const LOG2_SERIES: [f64; 9] = {
    let mut c = [0.0; 9];
    let mut k = 0;
    while k < 9 {
        c[k] = 2.0 / ((2 * k + 1) as f64 * std::f64::consts::LN_2);
        k += 1;
    }
    c
};

/// `2^f = Σ_n (f·ln 2)^n / n!` for `n ≤ 12`: `EXP_SERIES[n] = 1/n!`; for
/// `|f| ≤ ½` the remainder is below 2·10⁻¹⁶.
const EXP_SERIES: [f64; 13] = {
    let mut c = [1.0; 13];
    let mut n = 1;
    while n < 13 {
        c[n] = c[n - 1] / n as f64;
        n += 1;
    }
    c
};

/// `x^γ` for a finite `x ≥ 0` and `γ > 0` (an `f32` exponent widened), as
/// `2^(γ · log₂ x)` in `f64`, rounded once to `f32`: see [`Appearance`]'s
/// docs for its accuracy. Only operations that vectorise (integer and bit
/// operations, `f64` arithmetic, conversions, selects), so the callers'
/// loops run in lanes; `0^γ = 0` and `1^γ = 1` exactly.
#[inline(always)]
pub(crate) fn gamma_pow(x: f32, gamma: f64) -> f32 {
    // x = 2^e · m with m in [√½, √2): subnormals are scaled by 2^23 first
    let subnormal = x < f32::MIN_POSITIVE;
    let scaled = if subnormal { x * 8_388_608.0 } else { x };
    let bits = scaled.to_bits();
    let e = (bits.wrapping_sub(SQRT_HALF_BITS) as i32) >> 23;
    let m = f64::from(f32::from_bits(bits.wrapping_sub((e as u32) << 23)));
    let e = e - if subnormal { 23 } else { 0 };
    let s = (m - 1.0) / (m + 1.0);
    // the series by Estrin's scheme (short dependency chains: the lanes of
    // consecutive samples overlap)
    let c = &LOG2_SERIES;
    let s2 = s * s;
    let s4 = s2 * s2;
    let s8 = s4 * s4;
    let low = (c[0] + c[1] * s2) + (c[2] + c[3] * s2) * s4;
    let high = (c[4] + c[5] * s2) + ((c[6] + c[7] * s2) + c[8] * s4) * s4;
    let log2_x = f64::from(e) + s * (low + high * s8);
    // 2^y = 2^k · 2^f, k the integer nearest y, |f| ≤ ½; y is clamped so
    // that 2^k is a normal f64 (beyond, the f32 result is 0 or ∞ anyway)
    let y = (gamma * log2_x).clamp(-1022.0, 1023.0);
    let shifted = y + ROUND_MAGIC;
    let k = shifted - ROUND_MAGIC;
    let z = (y - k) * std::f64::consts::LN_2;
    let c = &EXP_SERIES;
    let z2 = z * z;
    let z4 = z2 * z2;
    let z8 = z4 * z4;
    let low = ((c[0] + c[1] * z) + (c[2] + c[3] * z) * z2)
        + ((c[4] + c[5] * z) + (c[6] + c[7] * z) * z2) * z4;
    let high = ((c[8] + c[9] * z) + (c[10] + c[11] * z) * z2) + c[12] * z4;
    let exp = low + high * z8;
    let k_bits = shifted.to_bits().wrapping_sub(ROUND_MAGIC.to_bits());
    let scale = f64::from_bits(k_bits.wrapping_add(1023) << 52);
    let power = (exp * scale) as f32;
    if x == 0.0 { 0.0 } else { power }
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
    use proptest::prelude::{
        Just, ProptestConfig, any, prop_assert, prop_assert_eq, prop_oneof, proptest,
    };
    use rand::Rng;

    use super::*;

    /// The former implementation, three passes with the generic sampler: the
    /// reference the fused pass and the fast sampler must match bit for bit
    /// (its power is `gamma_pow` one sample at a time, not in lanes;
    /// `gamma_pow` itself is checked against `f64::powf` below).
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
                gamma_pow(v.max(0.0), f64::from(gamma))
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

    /// `(x as f64).powf(γ as f64) as f32`: the correctly rounded `x^γ` but
    /// for the rare `x^γ` within 2^-29 relative of a rounding tie.
    fn reference_pow(x: f32, gamma: f32) -> f32 {
        (f64::from(x)).powf(f64::from(gamma)) as f32
    }

    /// Distance in ulps between two non-negative `f32`.
    fn ulps(a: f32, b: f32) -> u32 {
        a.to_bits().abs_diff(b.to_bits())
    }

    /// The gammas the checks use: the photometric variant's 1.3, the usual
    /// display gammas and their inverses, extremes.
    const GAMMAS: [f32; 9] = [1.3, 0.5, 2.2, 1.0 / 2.2, 0.8, 3.0, 0.05, 12.5, 1.0e-6];

    /// Every 97th `f32` bit pattern in [0, 1] (about 11 M per γ) and the
    /// subnormals' and 1's neighbourhoods, for several γ: within 1 ulp of
    /// `f64::powf`, and equal to it for all but a handful.
    #[test]
    fn gamma_pow_is_within_one_ulp() {
        let one = 1.0_f32.to_bits();
        let patterns = (0..=one)
            .step_by(97)
            .chain(0..2000)
            .chain(0x007F_F000..0x0080_1000)
            .chain(one - 5000..=one);
        let patterns: Vec<u32> = patterns.collect();
        for gamma in GAMMAS {
            let mut differ = 0_usize;
            for &b in &patterns {
                let x = f32::from_bits(b);
                let got = gamma_pow(x, f64::from(gamma));
                let want = reference_pow(x, gamma);
                assert!(
                    ulps(got, want) <= 1,
                    "{x:e}^{gamma}: {got:e}, want {want:e}"
                );
                differ += usize::from(got != want);
            }
            assert!(
                differ * 1_000_000 <= patterns.len(),
                "γ {gamma}: {differ} differ"
            );
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]
        /// Any γ and any finite x ≥ 0, above 1 included (a blurred image
        /// may overshoot; overflow to ∞ and underflow to 0 included).
        #[test]
        fn gamma_pow_is_within_one_ulp_anywhere(
            x_bits in 0_u32..0x7F80_0000,
            gamma in prop_oneof![1.0e-3_f32..20.0, 1.0e-30_f32..1.0e30],
        ) {
            let x = f32::from_bits(x_bits);
            let got = gamma_pow(x, f64::from(gamma));
            let want = reference_pow(x, gamma);
            prop_assert!(ulps(got, want) <= 1, "{:e}^{}: {:e}, want {:e}", x, gamma, got, want);
        }
    }

    #[test]
    fn gamma_pow_is_exact_at_zero_and_one() {
        for gamma in GAMMAS.into_iter().chain([1.0, 1.0e30, 1.0e-30]) {
            let g = f64::from(gamma);
            assert_eq!(gamma_pow(0.0, g).to_bits(), 0_f32.to_bits());
            assert_eq!(gamma_pow(-0.0_f32.max(0.0), g).to_bits(), 0_f32.to_bits());
            assert_eq!(gamma_pow(1.0, g), 1.0);
        }
        // γ = 1 is the identity through the linear path, bit for bit
        let image = texture(31, 17);
        let linear = Appearance {
            gain: 0.9,
            offset: 0.05,
            ..Appearance::neutral()
        };
        let out = linear.apply(&image, 3).unwrap();
        for (o, &v) in out.iter().zip(image.as_raw()) {
            assert_eq!(o.to_bits(), (0.9_f32 * v + 0.05).clamp(0.0, 1.0).to_bits());
        }
    }

    /// Every `f32` in [0, 1] for several γ (about 10⁹ each; run with
    /// `cargo test --release -p nav-scene gamma_pow_exhaustive -- --ignored
    /// --nocapture`): prints how many differ from `f64::powf` rounded and
    /// from this platform's `f32::powf`, and asserts the 1-ulp bound.
    #[test]
    #[ignore = "about a minute per γ on two cores"]
    fn gamma_pow_exhaustive() {
        use rayon::prelude::*;
        let one = 1.0_f32.to_bits();
        for gamma in [1.3_f32, 0.5, 2.2, 1.0 / 2.2, 0.8] {
            let (vs_f64, vs_libm, worst) = (0..=one / 4096)
                .into_par_iter()
                .map(|chunk| {
                    let mut counts = (0_u64, 0_u64, 0_u32);
                    for b in chunk * 4096..((chunk + 1) * 4096).min(one + 1) {
                        let x = f32::from_bits(b);
                        let got = gamma_pow(x, f64::from(gamma));
                        let want = reference_pow(x, gamma);
                        counts.0 += u64::from(got != want);
                        counts.1 += u64::from(got != x.powf(gamma));
                        counts.2 = counts.2.max(ulps(got, want));
                    }
                    counts
                })
                .reduce(|| (0, 0, 0), |a, b| (a.0 + b.0, a.1 + b.1, a.2.max(b.2)));
            println!(
                "γ {gamma}: {} inputs in [0, 1]; differ from f64 powf: {vs_f64}, \
                 from f32::powf: {vs_libm}; worst {worst} ulp",
                one + 1
            );
            assert!(worst <= 1);
        }
    }
}
