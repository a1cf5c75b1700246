//! A table-driven f32 logarithm for the fixed-point CEI (`crate::fixed`):
//! `f ln f` of every contrast value and the finish `ln S − T/S` of every
//! output pixel, in eight AVX2 lanes with a scalar twin that does the same
//! operations (so [`crate::Kernel::Scalar`] and [`crate::Kernel::Simd`] give
//! the same bits).
//!
//! `x = m·2^k` with `m ∈ [0.75, 1.5)` taken from the bit pattern; the top
//! three bits of `m`'s mantissa pick one of eight intervals (width 1/8 on
//! `[1, 1.5)`, 1/16 on `[0.75, 1)`) with centre `c`, and
//!
//! ```text
//! ln x = k·ln 2 + ln c + ln(1 + r),   r = (m − c)·(1/c),   |r| ≤ 1/17,
//! ln(1 + r) ≈ r + r²·(−1/2 + r·(1/3 + r·(−1/4 + r/5)))
//! ```
//!
//! `m − c` is exact (Sterbenz), the three table values are one in-register
//! permute each (`vpermps`), and the polynomial has five terms instead of
//! the Cephes `logf`'s nine ([`crate::fastmath::ln_f32`], which the IEI and
//! the f64-sum CEI keep). **Accuracy**: the truncation is below
//! `|r|⁶/6 ≤ 7·10⁻⁹`, the roundings a few f32 ulps of the terms; the unit
//! tests bound the error by `2·10⁻⁷·max(1, |ln x|)` over every binade and
//! by `1.2·10⁻⁷·max(1, |ln x|)` on `[0.01, 2]`, the CEI's range of `f`
//! (Cephes' `ln_f32`: `3·10⁻⁷` in its test). `m ∈ [0.75, 1.5)` keeps `k = 0` around
//! `x = 1`, so there is no cancellation between `k·ln 2` and `ln m` where
//! `ln x` is small. Against `ln_f32` the result moves by about 1e-7
//! (absolute, for the CEI's `f ∈ [κ, 1 + κ]` and `S ≤ n(1 + κ)`), which is
//! below the fixed-point stage's rounding of `f ln f` to `2^-s` only for
//! `s ≤ 23`; the change in `H` is inside the f32 finish's `1e-6`.

/// Bit pattern of 0.75: `x − 0.75·2^k`'s exponent gives `k`.
const THREE_QUARTERS_BITS: i32 = 0x3F40_0000;
/// Interval centres: `[1, 1.5)` in eighths (index 0–3), `[0.75, 1)` in
/// sixteenths (index 4–7), as the top three mantissa bits of `m` pick them.
const CENTRE: [f32; 8] = [
    1.0625, 1.1875, 1.3125, 1.4375, 0.78125, 0.84375, 0.90625, 0.96875,
];
/// `1/c`, rounded to f32 (an error here scales `r` by `1 ± 2^-24`).
const INV_CENTRE: [f32; 8] = [
    1.0 / CENTRE[0],
    1.0 / CENTRE[1],
    1.0 / CENTRE[2],
    1.0 / CENTRE[3],
    1.0 / CENTRE[4],
    1.0 / CENTRE[5],
    1.0 / CENTRE[6],
    1.0 / CENTRE[7],
];
/// `ln c` (f64 logarithm rounded to f32; checked by a unit test).
const LN_CENTRE: [f32; 8] = [
    6.062_462e-2,
    1.718_502_6e-1,
    2.719_337e-1,
    3.629_055e-1,
    -2.468_600_7e-1,
    -1.698_990_3e-1,
    -9.844_007e-2,
    -3.174_869_7e-2,
];
const C2: f32 = -0.5;
const C3: f32 = 1.0 / 3.0;
const C4: f32 = -0.25;
const C5: f32 = 0.2;

/// `ln x` for a positive normal f32 (`x ≥ f32::MIN_POSITIVE`, finite); the
/// scalar twin of the lanes, operation for operation.
#[inline(always)]
pub(crate) fn ln_table_f32(x: f32) -> f32 {
    let bits = x.to_bits() as i32;
    let k = bits.wrapping_sub(THREE_QUARTERS_BITS) >> 23;
    let m_bits = bits.wrapping_sub(k << 23);
    let m = f32::from_bits(m_bits as u32);
    let i = ((m_bits >> 20) & 7) as usize;
    let r = (m - CENTRE[i]) * INV_CENTRE[i];
    let r2 = r * r;
    let p = C5 * r + C4;
    let p = p * r + C3;
    let p = p * r + C2;
    let p = p * r2 + r;
    (k as f32 * std::f32::consts::LN_2 + LN_CENTRE[i]) + p
}

/// `f ln f` (`0 ln 0 = 0`) with [`ln_table_f32`].
#[inline(always)]
pub(crate) fn x_ln_x_table_f32(f: f32) -> f32 {
    f * ln_table_f32(if f > f32::MIN_POSITIVE {
        f
    } else {
        f32::MIN_POSITIVE
    })
}

/// `H = clamp((ln S − T/S)/ln n, 0, 1)`, 0 for an empty block
/// (`S ≤ empty`), with [`ln_table_f32`]: the finish of
/// `crate::entropy::proportional_finish_f32` with the table logarithm.
#[inline(always)]
pub(crate) fn finish_table_f32(s: f32, t: f32, empty: f32, inv_ln_n: f32) -> f32 {
    let s_c = if s > f32::MIN_POSITIVE {
        s
    } else {
        f32::MIN_POSITIVE
    };
    let h = (ln_table_f32(s_c) - t / s_c) * inv_ln_n;
    let h = if h > 0.0 { h } else { 0.0 };
    let h = if h < 1.0 { h } else { 1.0 };
    if s > empty { h } else { 0.0 }
}

/// `dst[j] = f ln f` of `src[j]` ([`x_ln_x_table_f32`]), in AVX2 lanes when
/// `fast` is given; equal lengths.
#[inline(always)]
pub(crate) fn x_ln_x_row(fast: Option<crate::fixed::FastLanes>, src: &[f32], dst: &mut [f32]) {
    let done = match fast {
        #[cfg(target_arch = "x86_64")]
        Some(v3) => lanes::x_ln_x(v3, src, dst),
        _ => 0,
    };
    for (d, &f) in dst[done..].iter_mut().zip(&src[done..]) {
        *d = x_ln_x_table_f32(f);
    }
}

/// `out[j] = finish_table_f32(s[j], t[j], empty, inv_ln_n)`, in AVX2 lanes
/// when `fast` is given; equal lengths.
#[inline(always)]
pub(crate) fn finish_row(
    fast: Option<crate::fixed::FastLanes>,
    s: &[f32],
    t: &[f32],
    out: &mut [f32],
    empty: f32,
    inv_ln_n: f32,
) {
    let done = match fast {
        #[cfg(target_arch = "x86_64")]
        Some(v3) => lanes::finish(v3, s, t, out, empty, inv_ln_n),
        _ => 0,
    };
    for ((o, &sv), &tv) in out[done..].iter_mut().zip(&s[done..]).zip(&t[done..]) {
        *o = finish_table_f32(sv, tv, empty, inv_ln_n);
    }
}

/// The AVX2 loops over whole vectors; each returns the elements done.
#[cfg(target_arch = "x86_64")]
mod lanes {
    use super::{C2, C3, C4, C5, CENTRE, INV_CENTRE, LN_CENTRE, THREE_QUARTERS_BITS};
    use pulp::bytemuck::cast;
    use pulp::x86::V3;
    use std::arch::x86_64::__m256;

    #[inline(always)]
    fn load(s: &[f32]) -> __m256 {
        let a: [f32; 8] = s.try_into().unwrap_or([0.0; 8]);
        cast(a)
    }

    #[inline(always)]
    fn store(d: &mut [f32], v: __m256) {
        d.copy_from_slice(&cast::<__m256, [f32; 8]>(v));
    }

    /// The tables and constants, in registers for a whole row.
    #[derive(Clone, Copy)]
    struct Consts {
        centre: __m256,
        inv_centre: __m256,
        ln_centre: __m256,
        c2: __m256,
        c3: __m256,
        c4: __m256,
        c5: __m256,
        ln2: __m256,
        tiny: __m256,
    }

    #[inline(always)]
    fn consts(v3: V3) -> Consts {
        let s = |x: f32| v3.avx._mm256_set1_ps(x);
        Consts {
            centre: cast(CENTRE),
            inv_centre: cast(INV_CENTRE),
            ln_centre: cast(LN_CENTRE),
            c2: s(C2),
            c3: s(C3),
            c4: s(C4),
            c5: s(C5),
            ln2: s(std::f32::consts::LN_2),
            tiny: s(f32::MIN_POSITIVE),
        }
    }

    /// [`super::ln_table_f32`] of eight positive normal values.
    #[inline(always)]
    fn ln(v3: V3, c: Consts, x: __m256) -> __m256 {
        let (avx, avx2) = (v3.avx, v3.avx2);
        let bits = avx._mm256_castps_si256(x);
        let k = avx2._mm256_srai_epi32::<23>(
            avx2._mm256_sub_epi32(bits, avx._mm256_set1_epi32(THREE_QUARTERS_BITS)),
        );
        let m_bits = avx2._mm256_sub_epi32(bits, avx2._mm256_slli_epi32::<23>(k));
        let m = avx._mm256_castsi256_ps(m_bits);
        // `vpermps` reads the low three bits of each index.
        let i = avx2._mm256_srli_epi32::<20>(m_bits);
        let centre = avx2._mm256_permutevar8x32_ps(c.centre, i);
        let inv_centre = avx2._mm256_permutevar8x32_ps(c.inv_centre, i);
        let ln_centre = avx2._mm256_permutevar8x32_ps(c.ln_centre, i);
        let r = avx._mm256_mul_ps(avx._mm256_sub_ps(m, centre), inv_centre);
        let r2 = avx._mm256_mul_ps(r, r);
        let p = avx._mm256_add_ps(avx._mm256_mul_ps(c.c5, r), c.c4);
        let p = avx._mm256_add_ps(avx._mm256_mul_ps(p, r), c.c3);
        let p = avx._mm256_add_ps(avx._mm256_mul_ps(p, r), c.c2);
        let p = avx._mm256_add_ps(avx._mm256_mul_ps(p, r2), r);
        let kf = avx._mm256_cvtepi32_ps(k);
        avx._mm256_add_ps(
            avx._mm256_add_ps(avx._mm256_mul_ps(kf, c.ln2), ln_centre),
            p,
        )
    }

    /// [`super::x_ln_x_row`] over whole vectors.
    #[inline(always)]
    pub(super) fn x_ln_x(v3: V3, src: &[f32], dst: &mut [f32]) -> usize {
        let n = src.len().min(dst.len()) / 8 * 8;
        let c = consts(v3);
        for (d, f) in dst[..n].chunks_exact_mut(8).zip(src[..n].chunks_exact(8)) {
            let f = load(f);
            // `max(f, tiny)` is the scalar's select: no NaN occurs, and
            // equal operands give the same value.
            let clamped = v3.avx._mm256_max_ps(f, c.tiny);
            store(d, v3.avx._mm256_mul_ps(f, ln(v3, c, clamped)));
        }
        n
    }

    /// [`super::finish_row`] over whole vectors.
    #[inline(always)]
    pub(super) fn finish(
        v3: V3,
        s: &[f32],
        t: &[f32],
        out: &mut [f32],
        empty: f32,
        inv_ln_n: f32,
    ) -> usize {
        let avx = v3.avx;
        let n = s.len().min(t.len()).min(out.len()) / 8 * 8;
        let c = consts(v3);
        let (zero, one) = (avx._mm256_setzero_ps(), avx._mm256_set1_ps(1.0));
        let (empty_v, inv_v) = (avx._mm256_set1_ps(empty), avx._mm256_set1_ps(inv_ln_n));
        let rows = s[..n].chunks_exact(8).zip(t[..n].chunks_exact(8));
        for (o, (sv, tv)) in out[..n].chunks_exact_mut(8).zip(rows) {
            let (sv, tv) = (load(sv), load(tv));
            let s_c = avx._mm256_max_ps(sv, c.tiny);
            let h = avx._mm256_mul_ps(
                avx._mm256_sub_ps(ln(v3, c, s_c), avx._mm256_div_ps(tv, s_c)),
                inv_v,
            );
            // max(h, 0) returns +0.0 for ±0 (the second operand), as the
            // scalar select does; min(h, 1) likewise.
            let h = avx._mm256_min_ps(avx._mm256_max_ps(h, zero), one);
            let full = avx._mm256_cmp_ps::<{ std::arch::x86_64::_CMP_GT_OQ }>(sv, empty_v);
            store(o, avx._mm256_and_ps(h, full));
        }
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The table of `ln c` is the f64 logarithm rounded to f32, and the
    /// index bits pick the interval each centre lies in.
    #[test]
    fn tables_are_the_rounded_logarithms_of_the_centres() {
        for (i, &c) in CENTRE.iter().enumerate() {
            assert_eq!(LN_CENTRE[i], f64::from(c).ln() as f32, "{c}");
            let bits = c.to_bits() as i32;
            assert_eq!(((bits >> 20) & 7) as usize, i, "{c}");
        }
    }

    #[test]
    fn ln_table_is_accurate_over_every_binade() {
        let mut worst: f64 = 0.0;
        let mut x = f32::MIN_POSITIVE;
        while x < f32::MAX / 2.0 {
            for k in 0..64 {
                let v = x * (1.0 + k as f32 / 64.0);
                let exact = f64::from(v).ln();
                let err = (f64::from(ln_table_f32(v)) - exact).abs() / exact.abs().max(1.0);
                worst = worst.max(err);
            }
            x *= 2.0;
        }
        assert!(worst < 2e-7, "worst relative error {worst}");
        // The CEI's range of `f` in fine steps, around 1 included (no
        // cancellation there: the error stays absolute where `ln x` → 0).
        let mut worst: f64 = 0.0;
        for k in 0..200_000 {
            let v = 0.01 + k as f32 * 1e-5;
            let exact = f64::from(v).ln();
            let err = (f64::from(ln_table_f32(v)) - exact).abs() / exact.abs().max(1.0);
            worst = worst.max(err);
        }
        assert!(worst < 1.2e-7, "worst error {worst}");
        assert_eq!(x_ln_x_table_f32(0.0), 0.0);
    }

    /// The lanes give the scalar twin's bits, on a length with a tail.
    #[test]
    fn lanes_equal_the_scalar_bits() {
        let mut src = vec![0.0, -0.0, f32::MIN_POSITIVE, 1e-30, 0.5, 1.0, 2.0];
        let mut x = 1e-38f32;
        while x < 1e30 {
            for f in [1.0f32, 1.1, 1.414, 1.4143, 1.499, 1.5, 1.7, 1.99] {
                src.push(x * f);
            }
            x *= 3.1;
        }
        let fast = crate::fixed::fast_lanes();
        let mut dst = vec![0.0; src.len()];
        x_ln_x_row(fast, &src, &mut dst);
        for (d, &f) in dst.iter().zip(&src) {
            assert_eq!(d.to_bits(), x_ln_x_table_f32(f).to_bits(), "{f}");
        }
        let t: Vec<f32> = src
            .iter()
            .map(|&v| x_ln_x_table_f32(v) * 0.7 - 0.01)
            .collect();
        let mut out = vec![0.0; src.len()];
        finish_row(fast, &src, &t, &mut out, 1e-20, 0.45);
        for ((o, &s), &tv) in out.iter().zip(&src).zip(&t) {
            assert_eq!(
                o.to_bits(),
                finish_table_f32(s, tv, 1e-20, 0.45).to_bits(),
                "{s}"
            );
        }
    }
}
