//! The contrast image: per block, the population standard deviation
//! (equation 3), by box sums.

use crate::scan::{Range, scan};
use crate::sliding::{SlidingBox, run_strips, strip_rows};
use crate::{Block, EntropyError, Mapped, Par, Plane};

/// A block variance below `VARIANCE_FLOOR_REL · ((max − min)/2)²` of the
/// plane is taken as 0: it is below the rounding noise of the running sums
/// (a relative `1e-13` or so), and without the floor a flat region would get
/// a contrast of noise instead of 0. In standard deviations the floor is
/// `1e-5` of the plane's half-range.
pub const VARIANCE_FLOOR_REL: f64 = 1e-10;

pub(crate) const WHAT: &str = "contrast block";

/// Constants of the contrast stage for one source plane.
///
/// Samples are mapped to `x = (I − c)/r ∈ [−1, 1]` with `c` the mid-range and
/// `r` the half-range before squaring: σ is unchanged up to the factor `r`
/// (multiplied back at the end), `mean(x²) − mean(x)²` stays well
/// conditioned, and no square can overflow.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ContrastStage {
    pub(crate) block: Block,
    /// Subtracted from every sample before squaring.
    offset: f64,
    /// `1/r` (0 for a constant plane).
    inv_half: f64,
    /// `r` as f32, the factor back to intensity units.
    half: f32,
    inv_n: f64,
}

impl ContrastStage {
    pub(crate) fn new(block: Block, range: Range) -> Self {
        let half = range.half_width();
        Self {
            block,
            offset: range.midpoint(),
            inv_half: if half > 0.0 { 1.0 / half } else { 0.0 },
            half: half as f32,
            inv_n: 1.0 / block.pixels() as f64,
        }
    }

    /// `x = (I − c)/r` and its square.
    #[inline(always)]
    pub(crate) fn quantities(&self, v: f32) -> (f64, f64) {
        let x = (f64::from(v) - self.offset) * self.inv_half;
        (x, x * x)
    }

    /// `r·sqrt(max(0, mean(x²) − mean(x)²))` from the block sums, with the
    /// variance floor.
    #[inline(always)]
    pub(crate) fn finish(&self, sum: f64, sum_sq: f64) -> f32 {
        let mean = sum * self.inv_n;
        let var = sum_sq * self.inv_n - mean * mean;
        let var = if var > VARIANCE_FLOOR_REL { var } else { 0.0 };
        (var as f32).sqrt() * self.half
    }

    /// The standard deviation in units of the half-range, `σ/r ∈ [0, 1]`:
    /// [`ContrastStage::finish`] without the factor back to intensity units.
    /// Proportional entropy does not depend on that factor, and in these
    /// units the logarithms of the entropy stage stay small, which keeps its
    /// f32 arithmetic accurate for every gain.
    #[inline(always)]
    pub(crate) fn finish_unit(&self, sum: f64, sum_sq: f64) -> f32 {
        let mean = sum * self.inv_n;
        let var = sum_sq * self.inv_n - mean * mean;
        let var = if var > VARIANCE_FLOOR_REL { var } else { 0.0 };
        (var as f32).sqrt()
    }
}

/// Contrast blocks up to this width take their horizontal sums directly
/// ([`ContrastStage::finish_unit_direct`]); wider ones by the row prefix.
pub(crate) const DIRECT_MAX_WIDTH: usize = 8;

impl ContrastStage {
    /// Whether [`ContrastStage::finish_unit_direct`] applies to this block.
    pub(crate) fn direct(&self) -> bool {
        self.block.size[0] <= DIRECT_MAX_WIDTH
    }

    /// `out[j] = finish_unit(Σa, Σb) + floor` for every block of a window
    /// whose column sums are `col_a`, `col_b`, with each horizontal sum
    /// taken directly, `((c[j] + c[j+1]) + c[j+2]) + …` left to right,
    /// instead of as a difference of the row prefix: no serial chain along
    /// the row (the blocks run four to an AVX2 register when `fast` is
    /// given, in the same order of operations as the scalar loop, so the
    /// same bits), and no cancellation between two large prefixes. The
    /// sums differ from the prefix differences only by f64 roundings
    /// (relative `~1e-16`), which move the f32 contrast by an ulp at most,
    /// rarely.
    #[inline(always)]
    pub(crate) fn finish_unit_direct(
        &self,
        fast: Option<crate::fixed::FastLanes>,
        col_a: &[f64],
        col_b: &[f64],
        out: &mut [f32],
        floor: f32,
    ) {
        let w = self.block.size[0];
        let stride = self.block.stride[0];
        let done = match fast {
            #[cfg(target_arch = "x86_64")]
            Some(v3) if stride == 1 => direct_lanes::finish(v3, self, col_a, col_b, out, floor),
            _ => 0,
        };
        for (j, o) in out.iter_mut().enumerate().skip(done) {
            let c = j * stride;
            let (mut a, mut b) = (col_a[c], col_b[c]);
            for k in 1..w {
                a += col_a[c + k];
                b += col_b[c + k];
            }
            *o = self.finish_unit(a, b) + floor;
        }
    }
}

/// The AVX2 loop of [`ContrastStage::finish_unit_direct`] (stride 1).
#[cfg(target_arch = "x86_64")]
mod direct_lanes {
    use super::{ContrastStage, VARIANCE_FLOOR_REL};
    use pulp::bytemuck::cast;
    use pulp::x86::V3;
    use std::arch::x86_64::{__m128, __m256, __m256d};

    #[inline(always)]
    fn load(s: &[f64]) -> __m256d {
        let a: [f64; 4] = s.try_into().unwrap_or([0.0; 4]);
        cast(a)
    }

    /// Eight blocks per iteration; returns the outputs done. The block
    /// width is a constant in each copy, so the inner sums unroll.
    #[inline(always)]
    pub(super) fn finish(
        v3: V3,
        stage: &ContrastStage,
        col_a: &[f64],
        col_b: &[f64],
        out: &mut [f32],
        floor: f32,
    ) -> usize {
        match stage.block.size[0] {
            2 => finish_w::<2>(v3, stage, col_a, col_b, out, floor),
            3 => finish_w::<3>(v3, stage, col_a, col_b, out, floor),
            4 => finish_w::<4>(v3, stage, col_a, col_b, out, floor),
            5 => finish_w::<5>(v3, stage, col_a, col_b, out, floor),
            6 => finish_w::<6>(v3, stage, col_a, col_b, out, floor),
            7 => finish_w::<7>(v3, stage, col_a, col_b, out, floor),
            8 => finish_w::<8>(v3, stage, col_a, col_b, out, floor),
            _ => 0,
        }
    }

    /// The variances of blocks `j..j + 4`, rounded to f32 (a function, not
    /// a closure: a closure is compiled outside the dispatched target).
    #[inline(always)]
    fn variance<const W: usize>(
        v3: V3,
        col_a: &[f64],
        col_b: &[f64],
        j: usize,
        inv_n: __m256d,
        var_floor: __m256d,
    ) -> __m128 {
        let avx = v3.avx;
        let (wa, wb) = (&col_a[j..j + W + 3], &col_b[j..j + W + 3]);
        let (mut a, mut b) = (load(&wa[..4]), load(&wb[..4]));
        for k in 1..W {
            a = avx._mm256_add_pd(a, load(&wa[k..k + 4]));
            b = avx._mm256_add_pd(b, load(&wb[k..k + 4]));
        }
        let mean = avx._mm256_mul_pd(a, inv_n);
        let var = avx._mm256_sub_pd(avx._mm256_mul_pd(b, inv_n), avx._mm256_mul_pd(mean, mean));
        let keep = avx._mm256_cmp_pd::<{ std::arch::x86_64::_CMP_GT_OQ }>(var, var_floor);
        avx._mm256_cvtpd_ps(avx._mm256_and_pd(var, keep))
    }

    #[inline(always)]
    fn finish_w<const W: usize>(
        v3: V3,
        stage: &ContrastStage,
        col_a: &[f64],
        col_b: &[f64],
        out: &mut [f32],
        floor: f32,
    ) -> usize {
        let avx = v3.avx;
        // Every load `c[j + k .. j + k + 4]` stays inside the columns.
        let n = out
            .len()
            .min((col_a.len().min(col_b.len()) + 1).saturating_sub(W))
            / 8
            * 8;
        let inv_n = avx._mm256_set1_pd(stage.inv_n);
        let var_floor = avx._mm256_set1_pd(VARIANCE_FLOOR_REL);
        let floor_v = avx._mm256_set1_ps(floor);
        for (q, o) in out[..n].chunks_exact_mut(8).enumerate() {
            let j = 8 * q;
            // One 8-lane square root for both halves (its throughput is
            // the loop's limit).
            let var = avx._mm256_set_m128(
                variance::<W>(v3, col_a, col_b, j + 4, inv_n, var_floor),
                variance::<W>(v3, col_a, col_b, j, inv_n, var_floor),
            );
            let sigma: __m256 = avx._mm256_add_ps(avx._mm256_sqrt_ps(var), floor_v);
            o.copy_from_slice(&cast::<__m256, [f32; 8]>(sigma));
        }
        n
    }
}

/// Contrast image of `src` into a buffer the caller owns: per block, the
/// population standard deviation `sqrt(max(0, mean(I²) − mean(I)²))`
/// (equation 3). Returns the output size `[columns, rows]`.
///
/// # Errors
/// Invalid block, block larger than `src`, `out` of the wrong length,
/// non-finite samples.
pub fn contrast_image(
    src: &Plane,
    block: Block,
    par: Par,
    out: &mut [f32],
) -> Result<[usize; 2], EntropyError> {
    let size = block.output_size(WHAT, src.width() as usize, src.height() as usize)?;
    crate::entropy::check_out_len(out, size)?;
    let range = scan(src)?;
    contrast_checked(src, ContrastStage::new(block, range), par, out);
    Ok(size)
}

/// [`contrast_image`] into a new plane, with the map back to `src`.
///
/// # Errors
/// Those of [`contrast_image`].
pub fn contrast_plane(src: &Plane, block: Block, par: Par) -> Result<Mapped, EntropyError> {
    let [w, h] = block.output_size(WHAT, src.width() as usize, src.height() as usize)?;
    let mut out = vec![0.0; w * h];
    contrast_image(src, block, par, &mut out)?;
    Ok(Mapped {
        plane: crate::plane_from_vec(w as u32, h as u32, out)?,
        map: block.map(src.width(), src.height()),
    })
}

/// The contrast stage over a checked plane.
pub(crate) fn contrast_checked(src: &Plane, stage: ContrastStage, par: Par, out: &mut [f32]) {
    let width = src.width() as usize;
    let data = src.as_raw();
    let block = stage.block;
    let out_width = (width - block.size[0]) / block.stride[0] + 1;
    run_strips(
        out,
        out_width,
        strip_rows(block.size[1]),
        par,
        |first, rows| {
            let mut sliding = SlidingBox::new(width, block, false);
            let mut next_row = first * block.stride[1];
            for out_row in rows.chunks_exact_mut(out_width) {
                loop {
                    let new = &data[next_row * width..(next_row + 1) * width];
                    let old = sliding.full().then(|| {
                        let r = next_row - block.size[1];
                        &data[r * width..(r + 1) * width]
                    });
                    next_row += 1;
                    if sliding.push(new, old, |v| stage.quantities(v)) {
                        break;
                    }
                }
                sliding.finish(out_row, |s, q| stage.finish(s, q));
            }
        },
    );
}
