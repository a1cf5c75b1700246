//! A branch-free natural logarithm that the compiler vectorises.
//!
//! `ln x = k·ln 2 + ln m` with `m = x·2^(−k) ∈ [√½, √2)` taken from the bit
//! pattern, and `ln m = 2·atanh(s)`, `s = (m − 1)/(m + 1) ∈ [−0.172, 0.172]`,
//! by its odd series up to `s¹¹`: the absolute error is below `2e-11`, far
//! inside the crate's `1e-5` tolerance, and unlike libm's `ln` the loop around
//! it turns into SIMD code on every x86-64.

/// Bit pattern of √½.
const SQRT_HALF_BITS: u64 = 0x3FE6_A09E_667F_3BCD;
/// The exponent bias, in place.
const BIAS_BITS: u64 = 1023 << 52;
/// `2^52` as bits: `from_bits(MAGIC | k) = 2^52 + k` for `k < 2^52`.
const MAGIC_BITS: u64 = 0x4330_0000_0000_0000;
/// `2^52 + 1023`.
const MAGIC_PLUS_BIAS: f64 = 4_503_599_627_370_496.0 + 1023.0;

/// Split a positive normal `x` into `(k, m)` with `x = m·2^k`, `m ∈ [√½, √2)`.
#[inline(always)]
fn split(x: f64) -> (f64, f64) {
    let bits = x.to_bits();
    let biased_k = bits.wrapping_add(BIAS_BITS).wrapping_sub(SQRT_HALF_BITS) >> 52;
    let m = f64::from_bits(bits.wrapping_add(BIAS_BITS).wrapping_sub(biased_k << 52));
    let k = f64::from_bits(MAGIC_BITS | biased_k) - MAGIC_PLUS_BIAS;
    (k, m)
}

/// `ln m` for `m ∈ [√½, √2)` given `s = (m − 1)/(m + 1)`.
#[inline(always)]
fn ln_mantissa(s: f64) -> f64 {
    let z = s * s;
    let series = 1.0
        + z * (1.0 / 3.0 + z * (1.0 / 5.0 + z * (1.0 / 7.0 + z * (1.0 / 9.0 + z * (1.0 / 11.0)))));
    2.0 * s * series
}

/// Natural logarithm of a positive normal `x` (`x ≥ f64::MIN_POSITIVE`,
/// finite). Other inputs give meaningless but finite-or-NaN values; callers
/// clamp first.
#[inline(always)]
pub(crate) fn ln(x: f64) -> f64 {
    let (k, m) = split(x);
    k * std::f64::consts::LN_2 + ln_mantissa((m - 1.0) / (m + 1.0))
}

/// `f · ln f` for `f ≥ 0` (with `0 · ln 0 = 0`).
#[inline(always)]
pub(crate) fn x_ln_x(f: f64) -> f64 {
    f * ln(f.max(f64::MIN_POSITIVE))
}

/// `(ln s, t / s)` for a positive normal `s`, with one division for both.
#[inline(always)]
pub(crate) fn ln_and_ratio(s: f64, t: f64) -> (f64, f64) {
    let (k, m) = split(s);
    let d = 1.0 / ((m + 1.0) * s);
    let ratio = t * (m + 1.0) * d;
    let ln_m = ln_mantissa((m - 1.0) * s * d);
    (k * std::f64::consts::LN_2 + ln_m, ratio)
}

/// Bit pattern of √½ in f32.
pub(crate) const SQRT_HALF_BITS_F32: u32 = 0x3F35_04F3;
/// The f32 exponent bias, in place.
pub(crate) const BIAS_BITS_F32: u32 = 127 << 23;

/// Natural logarithm of a positive normal f32 (`x ≥ f32::MIN_POSITIVE`), in
/// f32 lanes (four per SSE register): the same split, then Cephes' `logf`
/// polynomial in `t = m − 1` (no division); relative error about 1e-7.
#[inline(always)]
pub(crate) fn ln_f32(x: f32) -> f32 {
    let bits = x.to_bits();
    let biased_k = bits
        .wrapping_add(BIAS_BITS_F32)
        .wrapping_sub(SQRT_HALF_BITS_F32)
        >> 23;
    let m = f32::from_bits(
        bits.wrapping_add(BIAS_BITS_F32)
            .wrapping_sub(biased_k << 23),
    );
    let k = (biased_k as i32 - 127) as f32;
    let t = m - 1.0;
    let z = t * t;
    let p = 7.037_683_6e-2_f32;
    let p = p * t - 1.151_461e-1;
    let p = p * t + 1.167_699_9e-1;
    let p = p * t - 1.242_014_1e-1;
    let p = p * t + 1.424_932_3e-1;
    let p = p * t - 1.666_805_8e-1;
    let p = p * t + 2.000_071_5e-1;
    let p = p * t - 2.499_999_4e-1;
    let p = p * t + 3.333_333e-1;
    let y = t * z * p + k * -2.121_944_4e-4 - 0.5 * z;
    t + y + k * 0.693_359_4
}

/// `f · ln f` for `f ≥ 0` (`0 · ln 0 = 0`) with the f32 logarithm. The f32
/// product is the correctly rounded exact product, as if taken in f64 and
/// rounded once.
#[inline(always)]
pub(crate) fn x_ln_x_f32(f: f32) -> f32 {
    // A compare-and-select rather than `max`: no NaN can occur here, and
    // the select lowers to one `maxps`.
    f * ln_f32(if f > f32::MIN_POSITIVE {
        f
    } else {
        f32::MIN_POSITIVE
    })
}

/// `(ln s − t/s)` in f32 for a positive normal `s`.
#[inline(always)]
pub(crate) fn ln_minus_ratio_f32(s: f32, t: f32) -> f32 {
    ln_f32(s) - t / s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ln_f32_is_accurate_to_about_one_ulp() {
        let mut worst: f64 = 0.0;
        let mut x = f32::MIN_POSITIVE;
        while x < 1e38 {
            for f in [1.0f32, 1.1, 1.41, 1.414_3, 1.5, 1.9, 1.999_999] {
                let v = x * f;
                let exact = f64::from(v).ln();
                let err = (f64::from(ln_f32(v)) - exact).abs() / exact.abs().max(1.0);
                worst = worst.max(err);
            }
            x *= 1.7;
        }
        assert!(worst < 3e-7, "worst relative error {worst}");
        assert_eq!(x_ln_x_f32(0.0), 0.0);
    }

    #[test]
    fn ln_matches_libm_over_a_wide_range() {
        let mut worst: f64 = 0.0;
        let mut x = f64::MIN_POSITIVE;
        while x < 1e300 {
            for f in [1.0, 1.1, 1.41, 1.414_3, 1.5, 1.9, 1.999_999] {
                let v = x * f;
                worst = worst.max((ln(v) - v.ln()).abs() / v.ln().abs().max(1.0));
            }
            x *= 1.7;
        }
        assert!(worst < 1e-10, "worst relative error {worst}");
    }

    #[test]
    fn ln_near_one_is_accurate_in_absolute_terms() {
        for i in 0..2000 {
            let v = 0.7 + f64::from(i) * 0.0004;
            assert!((ln(v) - v.ln()).abs() < 2e-11, "{v}");
        }
    }

    #[test]
    fn ln_and_ratio_agree_with_separate_calls() {
        for (s, t) in [(1e-10, -3e-9), (0.5, -0.2), (3.7, 1.0), (8.1e4, 9e5)] {
            let (l, r) = ln_and_ratio(s, t);
            assert!((l - f64::ln(s)).abs() < 1e-10);
            assert!((r - t / s).abs() <= 1e-14 * (t / s).abs().max(1.0));
        }
    }

    #[test]
    fn x_ln_x_of_zero_is_zero() {
        assert_eq!(x_ln_x(0.0), 0.0);
        assert!((x_ln_x(0.5) - 0.5 * 0.5f64.ln()).abs() < 1e-15);
    }
}
