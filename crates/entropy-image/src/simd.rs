//! Explicit SIMD for the entropy kernels, dispatched at run time through
//! [`pulp`] (faer's own SIMD layer): the widest instruction set the CPU has
//! (AVX2 + FMA on x86-64, NEON on aarch64, else portable lanes), with no
//! `unsafe` here.
//!
//! Every kernel does the operations of its scalar reference in
//! `fastmath.rs` / `entropy.rs` in the same order, lane by lane, and never
//! fuses a multiply and an add, so [`Kernel::Simd`] and [`Kernel::Scalar`]
//! give **bit-identical** results (the property tests assert equality; the
//! documented tolerance is 0 ulp). What the explicit lanes buy is width: the
//! baseline x86-64 target the compiler vectorises for has 4 f32 / 2 f64
//! lanes (SSE2), the dispatched code 8 / 4 (AVX2), and the `f · ln f`
//! polynomial, the finish (`ln S − T/S`, clamps, the empty test) and the
//! running f64 column sums run at that width.
//!
//! Everything a kernel calls is `#[inline(always)]` and reaches the dispatch
//! as a [`WithSimd`] type (the strips, the scan, the normalisation): a
//! closure handed to `pulp::Arch::dispatch` is compiled as a separate
//! function for the baseline target, so its loops lose the dispatched
//! width (measured: the CEI's scan ran in SSE registers that way).

use pulp::{Simd, WithSimd};

use crate::fastmath::{BIAS_BITS_F32, SQRT_HALF_BITS_F32, x_ln_x_f32};

/// Which implementation of the entropy kernels runs. Both give bit-identical
/// results; [`Kernel::Scalar`] is kept as the naive reference and for
/// side-by-side benchmarks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
#[non_exhaustive]
pub enum Kernel {
    /// The portable loops, compiled for the baseline target (SSE2 on
    /// x86-64) and vectorised by the compiler alone.
    Scalar,
    /// Explicit SIMD lanes of the best instruction set found at run time
    /// (`pulp::Arch::new().dispatch`); the default.
    #[default]
    Simd,
}

impl Kernel {
    /// Run `op` with this kernel's SIMD: the dispatched instruction set for
    /// [`Kernel::Simd`], pulp's one-lane scalar type for [`Kernel::Scalar`]
    /// (callers with a separate reference path branch before this).
    #[inline(always)]
    pub(crate) fn dispatch<Op: WithSimd>(self, op: Op) -> Op::Output {
        match self {
            Kernel::Scalar => op.with_simd(pulp::Scalar::new()),
            Kernel::Simd => pulp::Arch::new().dispatch(op),
        }
    }
}

/// `2^23` as f32 bits: `from_bits(MAGIC | k) = 2^23 + k` for `k < 2^23`.
const MAGIC_BITS_F32: u32 = 0x4B00_0000;
/// `2^23 + 127`: subtracted to turn the biased exponent into `k`, exactly
/// (the scalar path converts `k − 127` from an integer; both are exact).
const MAGIC_PLUS_BIAS_F32: f32 = 8_388_608.0 + 127.0;

/// `ln x` in lanes: `fastmath::ln_f32` operation for operation.
#[inline(always)]
fn ln_lanes<S: Simd>(simd: S, x: S::f32s) -> S::f32s {
    let bits = simd.transmute_u32s_f32s(x);
    let shifted = simd.sub_u32s(
        simd.add_u32s(bits, simd.splat_u32s(BIAS_BITS_F32)),
        simd.splat_u32s(SQRT_HALF_BITS_F32),
    );
    let biased_k = simd.wrapping_dyn_shr_u32s(shifted, simd.splat_u32s(23));
    let m = simd.transmute_f32s_u32s(simd.sub_u32s(
        simd.add_u32s(bits, simd.splat_u32s(BIAS_BITS_F32)),
        simd.wrapping_dyn_shl_u32s(biased_k, simd.splat_u32s(23)),
    ));
    let k = simd.sub_f32s(
        simd.transmute_f32s_u32s(simd.or_u32s(biased_k, simd.splat_u32s(MAGIC_BITS_F32))),
        simd.splat_f32s(MAGIC_PLUS_BIAS_F32),
    );
    let c = |v: f32| simd.splat_f32s(v);
    let t = simd.sub_f32s(m, c(1.0));
    let z = simd.mul_f32s(t, t);
    let p = c(7.037_683_6e-2);
    let p = simd.sub_f32s(simd.mul_f32s(p, t), c(1.151_461e-1));
    let p = simd.add_f32s(simd.mul_f32s(p, t), c(1.167_699_9e-1));
    let p = simd.sub_f32s(simd.mul_f32s(p, t), c(1.242_014_1e-1));
    let p = simd.add_f32s(simd.mul_f32s(p, t), c(1.424_932_3e-1));
    let p = simd.sub_f32s(simd.mul_f32s(p, t), c(1.666_805_8e-1));
    let p = simd.add_f32s(simd.mul_f32s(p, t), c(2.000_071_5e-1));
    let p = simd.sub_f32s(simd.mul_f32s(p, t), c(2.499_999_4e-1));
    let p = simd.add_f32s(simd.mul_f32s(p, t), c(3.333_333e-1));
    // y = t·z·p + k·(−2.121_944_4e-4) − 0.5·z
    let y = simd.sub_f32s(
        simd.add_f32s(
            simd.mul_f32s(simd.mul_f32s(t, z), p),
            simd.mul_f32s(k, c(-2.121_944_4e-4)),
        ),
        simd.mul_f32s(c(0.5), z),
    );
    simd.add_f32s(simd.add_f32s(t, y), simd.mul_f32s(k, c(0.693_359_4)))
}

/// `dst[j] = f ln f` of `src[j]` (`0 ln 0 = 0`), as
/// [`crate::fastmath::x_ln_x_f32`]; the slices have equal lengths.
#[inline(always)]
pub(crate) fn x_ln_x_row<S: Simd>(simd: S, src: &[f32], dst: &mut [f32]) {
    let (src_head, src_tail) = S::as_simd_f32s(src);
    let (dst_head, dst_tail) = S::as_mut_simd_f32s(dst);
    let tiny = simd.splat_f32s(f32::MIN_POSITIVE);
    for (d, &f) in dst_head.iter_mut().zip(src_head) {
        let clamped = simd.select_f32s(simd.greater_than_f32s(f, tiny), f, tiny);
        *d = simd.mul_f32s(f, ln_lanes(simd, clamped));
    }
    for (d, &f) in dst_tail.iter_mut().zip(src_tail) {
        *d = x_ln_x_f32(f);
    }
}

/// `out[j] = proportional_finish_f32(s[j], t[j], empty, inv_ln_n)` in lanes:
/// `H = clamp((ln S − T/S)/ln n, 0, 1)`, 0 for an empty block.
#[inline(always)]
pub(crate) fn proportional_finish_row<S: Simd>(
    simd: S,
    s: &[f32],
    t: &[f32],
    out: &mut [f32],
    empty: f32,
    inv_ln_n: f32,
) {
    let (s_head, s_tail) = S::as_simd_f32s(s);
    let (t_head, t_tail) = S::as_simd_f32s(t);
    let (out_head, out_tail) = S::as_mut_simd_f32s(out);
    let (tiny, zero, one) = (
        simd.splat_f32s(f32::MIN_POSITIVE),
        simd.splat_f32s(0.0),
        simd.splat_f32s(1.0),
    );
    let (empty_v, inv_v) = (simd.splat_f32s(empty), simd.splat_f32s(inv_ln_n));
    for ((o, &sv), &tv) in out_head.iter_mut().zip(s_head).zip(t_head) {
        let s_c = simd.select_f32s(simd.greater_than_f32s(sv, tiny), sv, tiny);
        let h = simd.mul_f32s(
            simd.sub_f32s(ln_lanes(simd, s_c), simd.div_f32s(tv, s_c)),
            inv_v,
        );
        let h = simd.select_f32s(simd.greater_than_f32s(h, zero), h, zero);
        let h = simd.select_f32s(simd.less_than_f32s(h, one), h, one);
        *o = simd.select_f32s(simd.greater_than_f32s(sv, empty_v), h, zero);
    }
    for ((o, &sv), &tv) in out_tail.iter_mut().zip(s_tail).zip(t_tail) {
        *o = crate::entropy::proportional_finish_f32(sv, tv, empty, inv_ln_n);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::entropy::proportional_finish_f32;

    /// Values over many binades, the clamp region and zero.
    fn samples() -> Vec<f32> {
        let mut v = vec![0.0, -0.0, f32::MIN_POSITIVE, 1e-30, 0.5, 1.0, 2.0];
        let mut x = 1e-38f32;
        while x < 1e30 {
            for f in [1.0f32, 1.1, 1.414, 1.4143, 1.7, 1.99] {
                v.push(x * f);
            }
            x *= 3.1;
        }
        v
    }

    #[test]
    fn x_ln_x_lanes_equal_the_scalar_bits() {
        let src = samples();
        for kernel in [Kernel::Scalar, Kernel::Simd] {
            let mut dst = vec![0.0; src.len()];
            struct Op<'a>(&'a [f32], &'a mut [f32]);
            impl WithSimd for Op<'_> {
                type Output = ();
                #[inline(always)]
                fn with_simd<S: Simd>(self, simd: S) {
                    x_ln_x_row(simd, self.0, self.1);
                }
            }
            kernel.dispatch(Op(&src, &mut dst));
            for (d, &f) in dst.iter().zip(&src) {
                assert_eq!(d.to_bits(), x_ln_x_f32(f).to_bits(), "{f}");
            }
        }
    }

    #[test]
    fn finish_lanes_equal_the_scalar_bits() {
        let s = samples();
        let t: Vec<f32> = s.iter().map(|v| x_ln_x_f32(*v) * 0.7 - 0.01).collect();
        struct Op<'a>(&'a [f32], &'a [f32], &'a mut [f32]);
        impl WithSimd for Op<'_> {
            type Output = ();
            #[inline(always)]
            fn with_simd<S: Simd>(self, simd: S) {
                proportional_finish_row(simd, self.0, self.1, self.2, 1e-20, 0.45);
            }
        }
        let mut out = vec![0.0; s.len()];
        Kernel::Simd.dispatch(Op(&s, &t, &mut out));
        for ((o, &sv), &tv) in out.iter().zip(&s).zip(&t) {
            let expected = proportional_finish_f32(sv, tv, 1e-20, 0.45);
            assert_eq!(o.to_bits(), expected.to_bits(), "{sv} {tv}");
        }
    }
}
