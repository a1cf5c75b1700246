//! Entropy images: the intensity entropy image (IEI) and the contrast entropy
//! image (CEI) of Huang, Liu & Liu (2015), by streaming box sums.
//!
//! # Formulas
//!
//! **Block entropy**, proportional model (equations 1–2). For a non-negative
//! plane `f` and a block `B` of `n` pixels,
//!
//! ```text
//! S = Σ_B f,   p = f / S,   H = −(1/ln n)·Σ_B p ln p = (ln S − (Σ_B f ln f)/S) / ln n
//! ```
//!
//! so `H ∈ [0, 1]` (0 ln 0 = 0); a block with `S ≤ 1e-12·n·max(1, max f)` is
//! empty and has `H = 0` ([`EMPTY_BLOCK_REL`]). Both sums are box sums.
//!
//! **Histogram model**: `p` = the frequencies of the block's values quantised
//! into `bins` equal bins over the whole plane's `[min, max]`
//! (`bin = min(⌊(v − min)/(max − min)·bins⌋, bins − 1)`, a constant plane is
//! one bin), `H = −Σ p ln p / ln min(n, bins)`.
//!
//! **Contrast image** (equation 3): per block, the population standard
//! deviation `σ = sqrt(max(0, mean(I²) − mean(I)²))`, by box sums of
//! `I − c` and `(I − c)²` with `c` the plane's mid-range (which leaves σ
//! unchanged and keeps the difference well conditioned). Variances below
//! [`VARIANCE_FLOOR_REL`] of the squared half-range are rounding noise and
//! count as 0.
//!
//! **IEI** = block entropy of the intensity; **CEI** = block entropy of the
//! contrast image; both min–max normalised to [0, 1] (a constant result
//! becomes all zeros) and then values below the threshold set to 0
//! ([`normalize_threshold`]). [`Identity`] is the plane itself, the baseline.
//!
//! # Geometry
//!
//! A [`Block`] of `w × h` at stride `(sx, sy)` is placed "valid": the output
//! of a `W × H` plane is `⌊(W − w)/sx⌋ + 1` by `⌊(H − h)/sy⌋ + 1`, and output
//! pixel `(j, i)` maps back to source pixel `((w−1)/2 + sx·j, (h−1)/2 + sy·i)`
//! ([`PixelMap::block`]); the CEI's map is the contrast map followed by the
//! entropy map ([`PixelMap::then`]).
//!
//! # Speed and determinism
//!
//! Box sums are running sums in `f64`: column sums over a sliding window of
//! rows (one add and one subtract per pixel) and horizontal sums as
//! differences of a row prefix, so the cost per pixel does not depend on the
//! block size and memory is `O(block rows × width)` per task; the
//! proportional CEI streams contrast rows straight into the entropy stage.
//! The logarithms are branch-free and vectorise: `f ln f` in f32 lanes
//! (relative error about `1e-7`, four per SSE register), the IEI's finish in
//! f64 (absolute error below `2e-11`). The CEI's entropy stage works on the
//! contrast in units of the image's half-range (the proportional entropy does
//! not depend on the unit), so its masses are at most `n` and its finish
//! (`ln S`, `T/S`) runs in f32 lanes too (error of `H` against the naive f64
//! loop below `1e-6` in the property tests).
//!
//! **Fixed-point entropy stage** (proportional CEI with a contrast floor
//! `κ > 0`, e.g. the default [`DEFAULT_CONTRAST_FLOOR`]): the floored
//! contrast `f ∈ [κ, 1 + κ]` and `f ln f` are rounded to multiples of
//! `2^-s` and summed as exact wrapping `i32` integers (eight AVX2 lanes, no
//! drift, any summation order gives the same bits), with `s` the largest
//! scale at which every box sum fits an `i32` (`s = 24` for 9 × 9 blocks).
//! **Tolerance**: against the f64 sums, the raw block entropy moves by at
//! most `2^-(s+1)·(2 + max(−ln κ, ln 2))/(κ·ln n)` to first order, plus the
//! f32 finish's rounding (about `1e-6`); the stage is used only when that
//! bound is at most `5e-6` (`1.8e-7` at the paper's 5 × 5 / 9 × 9 blocks and
//! κ = 0.15, `1.8e-6` at 33 × 33), else (κ = 0, a tiny κ with a large block)
//! the f64 sums run as before. The normalised CEI moves by the bound divided
//! by the raw entropy's range over the image. Property test
//! `fixed_point_entropy_stage_is_within_its_bound` (against the f64 sums and
//! the brute-force loop). The IEI keeps f64 sums: its masses have no floor,
//! so fixed point would lose the relative precision of dark blocks.
//! This CEI also takes its logarithms from a table (`f ln f` and the
//! finish's `ln S`: eight intervals by `vpermps`, a five-term series;
//! within `1.2e-7·max(1, |ln x|)` of `ln` on `[0.01, 2]`, where Cephes'
//! nine-term `logf` of the other paths is within `3e-7`), and its contrast
//! stage's horizontal sums (blocks up to 8 wide) and entropy stage's (up to
//! 16 wide) directly instead of by the row prefix: the entropy stage's are
//! exact integers either way, the contrast stage's f64 sums round
//! differently (relative `1e-16`). Against the f64 sums the raw entropy
//! moves by at most `2.4e-7` in the tests at the paper's blocks (the
//! property test's `bound + 1e-6` holds).
//! Work is cut into strips of output rows fixed by the image and the
//! block, so [`Par::Seq`] and [`Par::Rayon`] give bit-identical results.
//!
//! **SIMD.** [`Kernel::Simd`] (the default) runs every loop inside one
//! `pulp` dispatch per strip (AVX2 on x86-64): `f ln f` and the CEI's
//! finish in explicit lanes, the sums, prefixes, contrast, scan and
//! normalisation compiled for the dispatched instruction set (through
//! `WithSimd` types, never closures: a closure handed to the dispatch is
//! compiled for the baseline target). It does the operations of
//! [`Kernel::Scalar`] in the same order and never fuses a multiply-add, so
//! the **tolerance is 0**: the two give the same bits (property test
//! `simd_kernels_equal_the_scalar_reference_bit_for_bit`). CEI 1024², 9 × 9
//! entropy, one thread: about 92 (scalar) and 53 (SIMD) instructions per
//! pixel (`benches/examples/cei_cycles.rs` under callgrind); the figures in
//! time are in the README; with the fixed-point entropy stage, about 46.
//! What is left per pixel: two f32 logarithms, the
//! contrast stage's f64 box sums (four lanes per AVX2 register) and row
//! prefix, and two passes over memory that cannot be fused without
//! changing results (the scan before the contrast stage, which needs the
//! plane's range, and the normalisation after, which needs the output's).
//! AVX-512 is not enabled: pulp's `x86-v4` feature is shared with faer's
//! pulp and would switch faer's own kernels, and so other crates' bits, too.
//!
//! # Examples
//!
//! ```
//! use entropy_image::{CeiConfig, IeiConfig, Par, PlaneTransform, plane_from_vec};
//!
//! // A 64 × 48 test image: a smooth ramp with a textured square.
//! let (w, h) = (64u32, 48u32);
//! let data = (0..w * h)
//!     .map(|i| {
//!         let (x, y) = (i % w, i / w);
//!         let texture = if (20..40).contains(&x) && (10..30).contains(&y) {
//!             0.3 * (((x * 7 + y * 13) % 5) as f32 / 4.0)
//!         } else {
//!             0.0
//!         };
//!         0.2 + 0.004 * x as f32 + texture
//!     })
//!     .collect();
//! let image = plane_from_vec(w, h, data)?;
//!
//! let cei = CeiConfig::paper().apply(&image, Par::Seq)?;
//! // 5 × 5 contrast then 9 × 9 entropy, both "valid": 64 − 4 − 8 = 52.
//! assert_eq!(cei.plane.dimensions(), (52, 36));
//! // Output pixel (0, 0) sits at source pixel (2 + 4, 2 + 4).
//! assert_eq!(cei.map.to_source(0.0, 0.0), (6.0, 6.0));
//! assert!(cei.plane.as_raw().iter().all(|v| (0.0..=1.0).contains(v)));
//!
//! let iei = IeiConfig::paper().apply(&image, Par::Rayon(0))?;
//! assert_eq!(iei.plane.dimensions(), (56, 40));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod block;
mod contrast;
mod entropy;
mod error;
mod fastmath;
mod fixed;
mod gradient;
mod images;
mod orientation;
mod plane;
pub mod pyramid;
pub mod sample;
mod scan;
mod simd;
mod sliding;
mod tablelog;
mod transform;

pub use block::Block;
pub use contrast::{VARIANCE_FLOOR_REL, contrast_image, contrast_plane};
pub use entropy::{
    DEFAULT_HISTOGRAM_BINS, EMPTY_BLOCK_REL, EntropyModel, MAX_BINS, MIN_BINS, block_entropy,
    block_entropy_plane,
};
pub use error::EntropyError;
pub use gradient::{DEFAULT_GRADIENT_RADIUS, GRADIENT_FLOOR_REL, GradientMagnitude};
pub use images::{
    CONSTANT_RANGE, CeiConfig, DEFAULT_CONTRAST_BLOCK, DEFAULT_CONTRAST_FLOOR,
    DEFAULT_ENTROPY_BLOCK, DEFAULT_THRESHOLD, IeiConfig, normalize_threshold,
};
pub use orientation::{DEFAULT_ORIENTATION_RADIUS, GradientOrientation, ORIENTATION_FLOOR_REL};
pub use plane::{Mapped, Par, PixelMap, Plane, check_finite, plane_from_vec};
pub use simd::Kernel;
pub use transform::{Identity, PlaneTransform};

#[cfg(test)]
mod tests;
