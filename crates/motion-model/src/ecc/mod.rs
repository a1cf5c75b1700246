//! The enhanced-correlation-coefficient (ECC) estimator: the warp that
//! maximises the zero-mean normalised correlation of the reference and the
//! warped live plane, after Evangelidis & Psarakis (2008), coarse to fine
//! over a 2× pyramid, in the inverse-compositional form of Baker & Matthews
//! (2004) with a per-window gain and bias.
//!
//! # Criterion
//!
//! With `R` the reference plane and `L_A(c) = L(A(c))` the live plane warped
//! by the current affine `A` (centred **source** coordinates, reference →
//! live, exactly as [`DirectEstimator`](crate::DirectEstimator)), each
//! Gauss–Newton step solves the linear least-squares problem
//!
//! ```text
//! min over (q, g, b)   Σ_c [ L_A(c) − g·R(c) − b − J(c)·q ]²,
//! J(c) = ∇R(c)·∂W/∂p = [Rx·x, Rx·y, Rx, Ry·x, Ry·y, Ry]·P
//! ```
//!
//! (`P` the 6×k basis of the model: affine, similarity or translation), the
//! linearisation of `L_A ≈ g·R∘W(Δp) + b` with `q = g·Δp`. It is linear in
//! `(q, g, b)`, and its normal matrix `Σ [J R 1]ᵀ[J R 1]` depends on the
//! reference and the overlap only; then `Δp = q / g` and `A ← A ∘ W(Δp)⁻¹`.
//! At the optimum over `(g, b)` the residual is `Σ(L_A − L̄_A)²·(1 − ρ²)`, so
//! the iteration maximises `ρ²`: the ECC criterion (Evangelidis & Psarakis
//! 2008, eq. 3) made **sign-invariant** — a contrast inversion (`ρ = −1`) is
//! found as a negative gain `g` and is as good a match as `ρ = +1`
//! ([`EccConfig::sign_invariant`]; when it is off, a negative `ρ` is
//! reported unreliable).
//!
//! A step that lowers `ρ²` is undone and retried at half length (twice at
//! most; a step below 0.1 level pixels that does not pay is the noise floor
//! and ends the level). Steps are clamped to [`EccConfig::max_step_px`].
//!
//! # Cost
//!
//! Per level, the reference side (smoothing, gradients, and per row the 20
//! moments `Σ Rx²·(1, x, x²)`, …, `Σ R`, `n` from which the normal matrix of
//! any column interval is assembled) is computed once, the row moments in
//! SIMD lanes (`pulp`, eight fixed partial sums per moment, so the same bits
//! on every instruction set). Per iteration: one bilinear pass over the
//! overlap with seven sums per pixel (the lerps and the sums in SIMD lanes),
//! the normal matrix from the row moments (only the rows whose interval
//! moved since the last iteration are re-summed, and of those only the
//! columns that left the overlap), and a Cholesky solve of at most 8×8 on
//! the stack — no allocation. [`Par::Rayon`] splits the pass into fixed
//! chunks of rows whose sums are added in order, so it equals [`Par::Seq`]
//! bit for bit.
//!
//! Per estimate, the planes and buffers (both pyramids, each level's
//! reference side, the pass's work buffers and samples) live in a per-thread
//! workspace kept for the next estimate: once warm, an estimate allocates
//! and zeroes no plane (its values are all recomputed; about 2.5 MB per
//! thread at 256², four times that at 512²). Measured on `cargo bench -p
//! benches --bench bench_ecc -- default_align` (the default aligner calls ECC
//! twice per pair, on the gradient plane and on the raw images): the
//! allocations had cost a page fault per 4 kB touched each call, about a
//! quarter of the time at 256² and more at 512² (see the README's speed
//! notes).
//!
//! # Numerical tolerance of the lanes
//!
//! Against the scalar pass (serial `f32` row moments, the scalar
//! fixed-point sampler), which this replaced: the row moments' eight
//! partials folded in a tree err by at most `(n/8 + 4)·2⁻²⁴·Σ|term|` per row
//! (below the serial sum's bound; test
//! `row_moments_are_within_the_f32_bound_of_the_f64_sum`); a lane sample
//! differs from the scalar one by at most `2⁻²³·(|b − a| + |d − c| +
//! |bottom − top|)` of its cell plus an ulp or two (the fractions truncated
//! to 23 bits), so each pass sum moves by at most about `2⁻²⁰·Σ|q|·max|L|`
//! (test `pass_matches_the_scalar_sampler_within_the_lerp_bound`, which
//! allows `2⁻¹⁶`). Measured: the default aligner's estimates move by
//! ≈ 1e-7 px on the bench pair, and `cargo xtask align-real`'s counts do
//! not move.
//!
//! # Reported model
//!
//! With [`EccConfig::nearest_similarity`] (the default) the affine model is
//! fitted and assessed, then reported as its nearest similarity: the shear
//! stays a diagnostic (a large one flags the estimate) without reaching the
//! caller's corners.
//!
//! # Covariance
//!
//! From the final system `N = XᵀX` (`X` the rows `[J R 1]`, `θ = (q, g,
//! b)`), two forms ([`EccConfig::cluster_px`]):
//!
//! - **cluster-robust** (the default, 16 px clusters, smaller ones when the
//!   plane has room for fewer than 64): the sandwich
//!   `Cov(θ) = N⁻¹·(G/(G − 1)·Σ_c s_c s_cᵀ)·N⁻¹` over the `G` square clusters
//!   of the reference plane, `s_c = Σ_{p∈c} x_p·e_p` the cluster's score at
//!   the estimate (White 1980; Liang & Zeger 1986 for clusters), or the
//!   classic form below when that has the larger trace over the motion
//!   parameters (so it is never the more optimistic of the two). The
//!   residuals of a real pair are spatially correlated (an edge that differs
//!   between the sensors, parallax, a wrong local optimum that fits part of
//!   the window), so the classic form, which counts every pixel as an
//!   independent sample, is optimistic. Measured on `cargo xtask
//!   align-real` (its calibration table: median error / corner σ over the
//!   good cases, rows "default" and "default with the classic covariance"):
//!   3.3–4.0 → 1.8–3.1 over the Landsat, any-yaw and far-offset columns, and
//!   the one silent cross-resolution failure of the classic form (2.2 px,
//!   corner σ 0.28 px) is flagged. It costs one pass over the overlap per
//!   estimate, on the last pass's samples.
//! - **classic** (`cluster_px = 0`): `Cov(θ) = σ²·N⁻¹`, `σ² = SSE/(n − k − 2)`.
//!
//! Then `Cov(Δp) = Cov(q)/g²` (the gain and bias marginalised), mapped to
//! the six affine parameters by `P·Cov·Pᵀ`.

use entropy_image::pyramid::Level;
use entropy_image::sample::{FixedPointWalk, RowCorners};
use entropy_image::{Identity, Mapped, Par, PixelMap, Plane, PlaneTransform};
use rayon::prelude::*;

use crate::assess::{
    AssessConfig, Status, Unreliable, assess_checks, assess_measured, check_sharpness, corner_std,
};
use crate::direct::warp::PlaneWarp;
use crate::direct::{check_planes, finite_estimate};
use crate::linalg::SpdFactor;
use crate::{Affine, Aligner, ModelKind, MotionError, MotionEstimate, PlaneMotion};

mod lanes;

/// The motion model the ECC estimator fits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum EccModel {
    /// `(a3, a6)` only.
    Translation,
    /// `a1 = a5`, `a4 = −a2`, `(a3, a6)`: scale, rotation, translation.
    Similarity,
    /// All six parameters.
    Affine,
}

impl EccModel {
    /// Parameters of the model.
    #[must_use]
    pub fn dof(self) -> usize {
        match self {
            Self::Translation => 2,
            Self::Similarity => 4,
            Self::Affine => 6,
        }
    }

    /// The affine increment of each unit parameter (the columns of `P`).
    fn basis(self) -> &'static [[f64; 6]] {
        const TRANSLATION: [[f64; 6]; 2] = [[0., 0., 1., 0., 0., 0.], [0., 0., 0., 0., 0., 1.]];
        const SIMILARITY: [[f64; 6]; 4] = [
            [1., 0., 0., 0., 1., 0.],
            [0., -1., 0., 1., 0., 0.],
            [0., 0., 1., 0., 0., 0.],
            [0., 0., 0., 0., 0., 1.],
        ];
        const AFFINE: [[f64; 6]; 6] = [
            [1., 0., 0., 0., 0., 0.],
            [0., 1., 0., 0., 0., 0.],
            [0., 0., 1., 0., 0., 0.],
            [0., 0., 0., 1., 0., 0.],
            [0., 0., 0., 0., 1., 0.],
            [0., 0., 0., 0., 0., 1.],
        ];
        match self {
            Self::Translation => &TRANSLATION,
            Self::Similarity => &SIMILARITY,
            Self::Affine => &AFFINE,
        }
    }

    fn kind(self) -> ModelKind {
        match self {
            Self::Translation => ModelKind::Translation,
            Self::Similarity => ModelKind::Similarity,
            Self::Affine => ModelKind::Affine,
        }
    }
}

/// Settings of [`EccEstimator`] (the `[ecc]` table of an
/// [`AlignerSpec`](crate::AlignerSpec); every key optional).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EccConfig {
    /// The motion model.
    pub model: EccModel,
    /// Pyramid levels at most (1 = full resolution only).
    pub levels: usize,
    /// A level is built only while its smaller side stays at least this.
    pub min_level_size: u32,
    /// Gauss–Newton iterations per level at most.
    pub max_iterations: usize,
    /// The finest level ends when a step moves no image corner by more than
    /// this, source pixels; a coarser one at the larger of this and 0.1,
    /// times the level's step.
    pub tolerance_px: f64,
    /// Largest step per iteration, level pixels at the image corners (a
    /// longer one is shortened): keeps an early step, taken when `ρ` is still
    /// small and `q / g` unreliable, from throwing the estimate away.
    pub max_step_px: f64,
    /// Gaussian pre-smoothing of both planes, standard deviation in plane
    /// pixels of the finest level; `None` for none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub smoothing_sigma_px: Option<f64>,
    /// Maximise `ρ²` (a contrast inversion is a match, with a negative gain)
    /// rather than `ρ`.
    pub sign_invariant: bool,
    /// Report the nearest similarity of the affine estimate (its scale,
    /// rotation and translation, the shear dropped; covariance mapped
    /// alike), **after** the assessment judged the affine itself, so the
    /// status keeps the affine model's shear check
    /// ([`AssessConfig::max_anisotropy`]). No effect on the other models.
    pub nearest_similarity: bool,
    /// With [`EccConfig::nearest_similarity`] (opt-in): the nearest similarity **in
    /// the fit's own metric** — `argmin (p − a)ᵀ·H·(p − a)` over the
    /// similarities, `H` the inverse of the affine's classic covariance:
    /// to first order the similarity model's own least-squares optimum, no
    /// pass needed — rather than the plain orthogonal projection in
    /// parameter space (`a1 = a5 = (a1 + a5)/2`, `a4 = −a2`, the
    /// translation kept), which keeps the translation that the affine's
    /// shear pulled. Measured (2026-12-22, `cargo xtask align-real`, row
    /// "default with the nearest similarity in the fit's metric" against
    /// the default):
    /// failures 17 → 15 (cross-resolution 6 → 5, consecutive frames 6 → 5,
    /// their median against SIFT 4.72 → 2.71 px), `ok` estimates more than
    /// 2 px off 8 → 4 and none beyond its column's tolerance (was 1:
    /// consecutive 30 → 31, 5.3 px), false alarms 9/218 → 10/220 (4.5 %);
    /// but the small-warp medians rise (cross-band 0.148 → 0.176,
    /// cross-sensor/year 0.450 → 0.477, cross-resolution 0.270 → 0.291,
    /// any yaw 0.039 → 0.048 px): across sensors the affine's shear also
    /// absorbs differences that a similarity has to explain by moving. And
    /// in navigation (full `cargo xtask reproduce`, 100 runs) the altitude
    /// gets worse on both cross-sensor flights (Landsat 7 → 8: Z median
    /// 20.6 → 25.9 m, runs within 10 m 15 → 7 %; Landsat 5 2000 → 2010: Z
    /// 5.1 → 6.3 m), X and Y slightly better. So it is **off by default**.
    pub weighted_similarity: bool,
    /// With [`EccConfig::nearest_similarity`] and the affine model: after
    /// the affine is fitted and judged `Ok`, **refit the similarity** from
    /// its nearest similarity on the finest level (the similarity model's
    /// own Gauss–Newton from the reference side the affine fit built, its
    /// own assessment and cluster-robust covariance) and report that, with
    /// its own status — when the affine's shear moves a corner more than
    /// [`EccConfig::refit_min_shear_px`]. An affine that is not `Ok`, or
    /// nearly a similarity, or whose refit fails (an error), is reported as
    /// its projection. The projection keeps the affine's translation, which
    /// its shear pulled (parallax, a sensor's differences); the refit is the
    /// pair's own best similarity.
    ///
    /// **On by default since session 11**, measured (2026-12-22, `cargo
    /// xtask align-real --seed S --only spec: --spec 'ecc = {
    /// refit_similarity = true }'`, seeds 2026–2029, beside the default
    /// rows of the same seeds): every failure reported `ok` by the
    /// projection is mended — consecutive frames 30 → 31 (5.3 → 2.1 px
    /// against SIFT, every seed), a cross-resolution window 2.9 → 0.7 px
    /// (seed 2027) and another 2.6 → 1.5 px (2029), an Olinda band 4/5
    /// window 3.2 → 0.4 px (2028) — so silent failures 7 → 0 over the four
    /// seeds, failures 56 → 49, false alarms 5 → 5 of about 890 good cases.
    /// In navigation (`cargo xtask reproduce --only -default --real-spec
    /// …`, the real pairs' preset, 100 runs) it removes the one Olinda
    /// near-infrared/red step the projection let through as `Ok`; Landsat
    /// 7 → 8: X median 6.0 → 4.7 m, Z 20.6 → 22.5 m, within 10 m 17 → 19 %;
    /// the Landsat 5 flights unchanged; flight time unchanged (20.7 → 20.6
    /// CPU s).
    ///
    /// History: up to session 10 it was an opt-in that refitted every
    /// affine, `Ok` or not (the not-`Ok` ones kept the affine's status):
    /// measured in session 7 against that session's default it cut
    /// failures 17 → 13 but raised false alarms to 5.4 % and cost 22.5 →
    /// 30.7 M instructions per 256² call with a prior; judging the refit by
    /// its own status where the affine was low in correlation or
    /// ill-conditioned let 2 wrong steps (27 m off) of `reproduce`'s Olinda
    /// NIR/red flight through as `Ok` — hence only `Ok` affines are
    /// refitted. The shear gate keeps the small-warp medians (see
    /// [`DEFAULT_REFIT_MIN_SHEAR_PX`]) and the cost of a pair that is a
    /// similarity (the criterion bench's) unchanged.
    pub refit_similarity: bool,
    /// [`EccConfig::refit_similarity`] only when the affine's shear (the
    /// affine minus its nearest similarity) moves a corner of the source
    /// frame more than this, source pixels; a smaller shear reports the
    /// projection, from which the refit would start. 0 refits every affine.
    pub refit_min_shear_px: f64,
    /// Side of the square clusters of the **cluster-robust** ("sandwich")
    /// covariance, finest-level plane pixels; 0 for the classic
    /// `σ²·(XᵀX)⁻¹` (see [`EccEstimator`]'s covariance section).
    pub cluster_px: usize,
}

impl EccConfig {
    /// Defaults, measured on the real-imagery cases of `cargo xtask
    /// align-real`: the affine model, reported as its nearest similarity (a
    /// nadir view of flat ground is a similarity; the affine model's two
    /// extra parameters absorb parallax and sensor differences as a shear
    /// that the window's corners magnify, while a large shear is the
    /// clearest sign of a wrong convergence — so the affine is fitted and
    /// judged, and the similarity reported);
    /// 4 levels (±8 px at the full level is ±1 px at the top, the capture
    /// range of a local method; a global stage or a prior brings the start
    /// that close); levels no smaller than 16 px (a smaller one has too few
    /// pixels for eight unknowns to be stable); 30 iterations per level and a
    /// 0.01 px tolerance (below the accuracy on real pairs, ≈ 0.05 px; the
    /// usual count is 3–6); steps at most 2 level pixels; a Gaussian of
    /// σ = 1 px (sensor noise and aliasing of a second sensor's grid hurt the
    /// gradients more than the blur costs); sign-invariant.
    #[must_use]
    pub fn defaults() -> Self {
        Self {
            model: EccModel::Affine,
            levels: 4,
            min_level_size: 16,
            max_iterations: 30,
            tolerance_px: 1e-2,
            max_step_px: 2.0,
            smoothing_sigma_px: None,
            sign_invariant: true,
            nearest_similarity: true,
            weighted_similarity: false,
            refit_similarity: true,
            refit_min_shear_px: DEFAULT_REFIT_MIN_SHEAR_PX,
            cluster_px: DEFAULT_CLUSTER_PX,
        }
    }

    /// Check every field.
    ///
    /// # Errors
    /// [`MotionError::InvalidParameter`] naming the first bad field.
    pub fn validate(&self) -> Result<(), MotionError> {
        let bad = |name: &'static str, value: f64, why: &'static str| {
            Err(MotionError::InvalidParameter { name, value, why })
        };
        if self.levels == 0 {
            return bad("levels", 0.0, "need at least one level");
        }
        if self.min_level_size < 4 {
            return bad(
                "min_level_size",
                f64::from(self.min_level_size),
                "must be at least 4",
            );
        }
        if self.max_iterations == 0 {
            return bad("max_iterations", 0.0, "need at least one iteration");
        }
        if !(self.tolerance_px.is_finite() && self.tolerance_px >= 0.0) {
            return bad(
                "tolerance_px",
                self.tolerance_px,
                "must be finite and non-negative",
            );
        }
        if !(self.max_step_px.is_finite() && self.max_step_px > 0.0) {
            return bad(
                "max_step_px",
                self.max_step_px,
                "must be finite and positive",
            );
        }
        if !(self.refit_min_shear_px.is_finite() && self.refit_min_shear_px >= 0.0) {
            return bad(
                "refit_min_shear_px",
                self.refit_min_shear_px,
                "must be finite and non-negative",
            );
        }
        if let Some(sigma) = self.smoothing_sigma_px
            && !(sigma.is_finite() && sigma > 0.0 && sigma <= MAX_SMOOTHING_SIGMA_PX)
        {
            return bad(
                "smoothing_sigma_px",
                sigma,
                "must be finite, positive and at most 16",
            );
        }
        Ok(())
    }
}

impl Default for EccConfig {
    fn default() -> Self {
        Self::defaults()
    }
}

/// Largest pre-smoothing accepted, plane pixels.
const MAX_SMOOTHING_SIGMA_PX: f64 = 16.0;
/// Default [`EccConfig::cluster_px`]: 16 px clusters. Measured with `cargo
/// xtask align-real --only spec: --spec 'ecc = { cluster_px = 8 }' --spec
/// 'ecc = { cluster_px = 32 }'` beside the default row: 8, 16 and 32 give
/// the same failures, flags and false alarms in every column, any yaw
/// 0.044 / 0.039 / 0.049 px; 0 (classic) lets the one cross-resolution
/// failure (2.2 px) through with status `ok`.
pub const DEFAULT_CLUSTER_PX: usize = 16;
/// Default [`EccConfig::refit_min_shear_px`]: refit the similarity when
/// the affine's shear moves a corner by more than half a source pixel.
/// Measured (2026-12-22, `cargo xtask align-real --seed S --only spec:
/// --spec 'ecc = { refit_similarity = true, refit_min_shear_px = X }'`,
/// seeds 2026–2029, counted by `xtask/scripts/real_seeds.py --rows
/// spec:`): 0.25, 0.5 and 1 px give the same failures (12, 14, 13, 10),
/// no silent failure and the same false alarms (1, 1, 1, 2) on every
/// seed, and the default's small-warp medians (cross-sensor/year 0.450,
/// cross-resolution 0.270, any yaw 0.039 px on seed 2026) where refitting
/// every affine (0 px) moves them to 0.470, 0.249, 0.048 px; 2 px lets one
/// failure through with status `ok` (seed 2029) and 4 px three.
pub const DEFAULT_REFIT_MIN_SHEAR_PX: f64 = 0.5;
/// Fewest clusters of the cluster-robust covariance: a plane too small for
/// this many clusters of [`EccConfig::cluster_px`] gets smaller clusters
/// (down to [`MIN_CLUSTER_PX`]). The scores of `G` clusters sum to zero, so
/// their outer products have rank `G − 1` at most; with few clusters the
/// sandwich is singular in some directions and optimistic (measured: 4
/// clusters of a 32² navigation camera gave a wrong step `Ok`).
const MIN_CLUSTERS: usize = 64;
/// Smallest cluster side, plane pixels.
const MIN_CLUSTER_PX: usize = 2;
/// Rows per chunk of the parallel pass (fixed, so the sums do not depend on
/// the thread count).
const CHUNK_ROWS: usize = 16;
/// Tolerance of the coarse levels (every level but the finest), level
/// pixels at the image corners: the next level starts within 0.2 of its own
/// pixels, far inside its capture range, and refines on. Measured with
/// `cargo xtask align-real` (no accuracy lost at the finest level) and the
/// callgrind counts of `benches/examples/count_default_align.rs` (fewer
/// coarse iterations; most at 512²).
const COARSE_TOLERANCE_PX: f64 = 0.1;
/// Backtracking halvings of a step that lowered the criterion, at most.
const MAX_BACKTRACKS: usize = 2;
/// A step below this (level pixels at the corners) that did not pay is the
/// noise floor: the level ends there, converged.
const NOISE_FLOOR_STEP_PX: f64 = 0.1;
/// A gain `|g|` below this relative to `σ_L/σ_R` means the planes do not
/// correlate and `q / g` is meaningless.
const MIN_RELATIVE_GAIN: f64 = 1e-6;

/// Estimates the warp between two planes by ECC; see the module docs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EccEstimator {
    /// Settings.
    pub config: EccConfig,
}

/// Number of per-row moments of the reference.
const N_MOMENTS: usize = 20;
/// Moment indices: `Σ g_ab·x^p` at `3·ab + p` (ab = xx, xy, yy), then
/// `Σ Rx·R·(1, x)`, `Σ Ry·R·(1, x)`, `Σ Rx·(1, x)`, `Σ Ry·(1, x)`, `Σ R²`,
/// `Σ R`, `n`.
const M_GXR: usize = 9;
const M_GYR: usize = 11;
const M_GX: usize = 13;
const M_GY: usize = 15;
const M_RR: usize = 17;
const M_R: usize = 18;
const M_N: usize = 19;

/// The reference side of one level.
struct RefSide {
    level: Level,
    /// Gradient per **source** pixel (central differences / step), zero on
    /// the outermost rows and columns; no border, like `level`.
    gx: Level,
    gy: Level,
    /// Centred source coordinate of each column (f32, for the per-pixel
    /// sums) and row.
    cx32: Vec<f32>,
    /// `Rx·x` and `Ry·x` per pixel (`x` the centred column coordinate):
    /// the pass's weights of `L` beside `Rx`, `Ry` and `R`.
    gx_x: Vec<f32>,
    gy_x: Vec<f32>,
    cy: Vec<f64>,
    /// Moments of each row over the usable columns `[1, w − 1)`.
    full: Vec<[f64; N_MOMENTS]>,
    /// Which moment and power of `y` gives each entry of the 8×8 matrix.
    table: [[(usize, usize); 8]; 8],
    index: usize,
}

/// The moment index and power of `y` of entry `(c1, c2)` of `Σ [J_aff R 1]ᵀ[J_aff R 1]`.
fn entry_table() -> [[(usize, usize); 8]; 8] {
    // column c < 6: gradient c / 3 (0 = Rx, 1 = Ry) times φ = (x, y, 1)[c % 3]
    let x_pow = |c: usize| usize::from(c.is_multiple_of(3));
    let y_pow = |c: usize| usize::from(c % 3 == 1);
    let mut table = [[(0, 0); 8]; 8];
    for (c1, row) in table.iter_mut().enumerate() {
        for (c2, entry) in row.iter_mut().enumerate() {
            *entry = match (c1.min(c2), c1.max(c2)) {
                (a, b) if b < 6 => {
                    let ab = (a / 3) + (b / 3); // 0 xx, 1 xy, 2 yy
                    (3 * ab + x_pow(a) + x_pow(b), y_pow(a) + y_pow(b))
                }
                (a, 6) if a < 6 => (if a < 3 { M_GXR } else { M_GYR } + x_pow(a), y_pow(a)),
                (a, 7) if a < 6 => (if a < 3 { M_GX } else { M_GY } + x_pow(a), y_pow(a)),
                (6, 6) => (M_RR, 0),
                (6, 7) => (M_R, 0),
                _ => (M_N, 0),
            };
        }
    }
    table
}

/// `g·x` per pixel (`x` the centred column coordinate `cx32`) into `out`,
/// row by row (the compiler vectorises the products; a flattened iterator
/// would not); every sample of `out` is written.
fn times_x_into(g: &Level, cx32: &[f32], out: &mut Vec<f32>) {
    let w = g.width().max(1);
    out.resize(g.data().len(), 0.0);
    for (o_row, row) in out.chunks_exact_mut(w).zip(g.data().chunks_exact(w)) {
        for ((o, v), x) in o_row.iter_mut().zip(row).zip(cx32) {
            *o = v * x;
        }
    }
}

impl RefSide {
    /// Storage for [`RefSide::rebuild`] (nothing computed yet).
    fn empty() -> Self {
        Self {
            level: Level::default(),
            gx: Level::default(),
            gy: Level::default(),
            cx32: Vec::new(),
            gx_x: Vec::new(),
            gy_x: Vec::new(),
            cy: Vec::new(),
            full: Vec::new(),
            table: entry_table(),
            index: 0,
        }
    }

    /// The reference side of `level`.
    #[cfg(test)]
    fn new(level: Level, centre: (f64, f64), index: usize) -> Self {
        let mut side = Self::empty();
        side.level = level;
        side.rebuild(centre, index);
        side
    }

    /// Everything but the level itself recomputed from `self.level` (which
    /// the caller assigned), in the storage already there: the same values,
    /// bit for bit, as a side built afresh.
    fn rebuild(&mut self, centre: (f64, f64), index: usize) {
        let (w, h) = (self.level.width(), self.level.height());
        let map = *self.level.map();
        let sx = (0.5 / map.step[0]) as f32;
        let sy = (0.5 / map.step[1]) as f32;
        self.level
            .central_gradients_into([sx, sy], &mut self.gx, &mut self.gy);
        self.cx32.clear();
        self.cx32
            .extend((0..w).map(|j| (map.to_source(j as f64, 0.0).0 - centre.0) as f32));
        self.cy.clear();
        self.cy
            .extend((0..h).map(|i| map.to_source(0.0, i as f64).1 - centre.1));
        times_x_into(&self.gx, &self.cx32, &mut self.gx_x);
        times_x_into(&self.gy, &self.cx32, &mut self.gy_x);
        self.index = index;
        let mut full = std::mem::take(&mut self.full);
        full.clear();
        full.extend((0..h).map(|i| {
            if i == 0 || i + 1 >= h {
                [0.0; N_MOMENTS]
            } else {
                self.columns(i, 1, w - 1)
            }
        }));
        self.full = full;
    }

    /// Moments of columns `a..b` of row `i` (f32 within the row in
    /// [`lanes::PARTIALS`] partial sums, [`lanes::RowMoments`]; f64 out).
    fn columns(&self, i: usize, a: usize, b: usize) -> [f64; N_MOMENTS] {
        let mut out = [0.0_f64; N_MOMENTS];
        if b <= a {
            return out;
        }
        let w = self.level.width();
        let row = i * w + a..i * w + b;
        let sums = pulp::Arch::new().dispatch(lanes::RowMoments {
            gx: &self.gx.data()[row.clone()],
            gy: &self.gy.data()[row.clone()],
            r: &self.level.data()[row],
            x: &self.cx32[a..b],
        });
        for (o, v) in out.iter_mut().zip(sums) {
            *o = f64::from(v);
        }
        out[M_N] = (b - a) as f64;
        out
    }

    /// Moments of row `i` over the interval `[j0, j1)`: the full row minus
    /// the columns left out, or the interval itself when it is the smaller.
    #[inline(always)]
    fn interval(&self, i: usize, (j0, j1): (usize, usize)) -> [f64; N_MOMENTS] {
        let w = self.level.width();
        if j1 <= j0 {
            return [0.0; N_MOMENTS];
        }
        let inside = j1 - j0;
        let outside = (w - 2) - inside;
        if inside <= outside {
            return self.columns(i, j0, j1);
        }
        let mut m = self.full[i];
        for (a, b) in [(1, j0), (j1, w - 1)] {
            if b > a {
                let out = self.columns(i, a, b);
                for (v, o) in m.iter_mut().zip(out) {
                    *v -= o;
                }
            }
        }
        m
    }
}

/// Per-chunk sums of the pass: `Σ L·[Rx·x, Rx, Ry·x, Ry]` kept per row
/// with `y`, as the 8 augmented right-hand sides, and `Σ L²`.
#[derive(Clone, Copy, Default)]
struct ChunkSums {
    b: [f64; 8],
    ll: f64,
}

/// The system at one estimate.
#[derive(Clone, Copy)]
struct Evaluation {
    /// Reduced normal matrix `(k + 2)²`, row-major in an 8×8 array.
    normal: [f64; 64],
    /// Reduced right-hand side.
    rhs: [f64; 8],
    /// `Σ L²` over the overlap.
    ll: f64,
    /// `ρ` over the overlap.
    rho: f64,
    /// Pixels in the overlap.
    n: usize,
    /// Mean `|∇R|²` over the overlap.
    gradient_energy: f64,
    /// `(Σ(R − R̄)², Σ(L − L̄)²)`.
    variances: (f64, f64),
    /// With several channels: per channel, the bias column of its own
    /// reduced system (`Σ x_p` over the overlap for the model's columns and
    /// `R`, then `Σ L` at the bias index), whose Schur complement the pooled
    /// system is (zeros for a single channel).
    bias: [[f64; 8]; MAX_ECC_CHANNELS],
    /// Channels pooled (1 for a single plane): `n·channels` observations.
    channels: usize,
}

/// A row's moments and the column interval they are of.
type CachedMoments = ((usize, usize), [f64; N_MOMENTS]);

/// Work buffers of one level (kept in the [`Workspace`], reset per level).
#[derive(Default)]
struct Work {
    intervals: Vec<(usize, usize)>,
    /// The moments of each row at the interval they were last computed for.
    moments: Vec<Option<CachedMoments>>,
    chunks: Vec<ChunkSums>,
    scratch: PassScratch,
    /// The live samples of the last pass, row-major over the reference
    /// plane (row `i` at `i·w + j0 .. i·w + j1` of its interval; the rest
    /// stale, and the buffer possibly longer): the cluster-robust
    /// covariance reads them back.
    samples: Vec<f32>,
    /// Per row, the [`lanes::WeightedSums`] of the last
    /// [`pass_remixed_pair`] (row `i` valid where its interval is not
    /// empty).
    row_sums: Vec<RowSums>,
}

/// One row's [`lanes::WeightedSums`]: `Σ q·L` for the five weights, `Σ L`,
/// `Σ L²`.
type RowSums = ([f32; lanes::N_WEIGHTS], f32, f32);

/// The buffers of one estimate, kept per thread across estimates so that
/// an estimate does not allocate (nor zero) its planes: the reference
/// sides and live levels of the pyramid (finest first), the pass's work
/// buffers and the accepted pass's samples. Every value is recomputed per
/// estimate; only the storage is kept.
#[derive(Default)]
struct ChannelSpace {
    sides: Vec<RefSide>,
    live: Vec<Level>,
    work: Work,
    /// The live samples of the last accepted pass of the current level
    /// (swapped with [`Work::samples`]).
    last_samples: Vec<f32>,
}

/// One [`ChannelSpace`] per channel of the estimate (one for a single
/// plane; see [`EccEstimator::estimate_assessed_channels`]).
#[derive(Default)]
struct Workspace {
    channels: Vec<ChannelSpace>,
}

/// One channel at one level: its reference side, live level, work buffers
/// and last accepted samples.
struct ChanLevel<'a> {
    side: &'a RefSide,
    live: &'a Level,
    work: &'a mut Work,
    last_samples: &'a mut Vec<f32>,
}

/// Most channels of a multi-channel estimate.
pub const MAX_ECC_CHANNELS: usize = 4;

/// The channels of `channels` at pyramid level `index`.
fn level_channels(channels: &mut [ChannelSpace], index: usize) -> Vec<ChanLevel<'_>> {
    channels
        .iter_mut()
        .filter_map(|c| {
            let ChannelSpace {
                sides,
                live,
                work,
                last_samples,
            } = c;
            Some(ChanLevel {
                side: sides.get(index)?,
                live: live.get(index)?,
                work,
                last_samples,
            })
        })
        .collect()
}

thread_local! {
    /// Each thread's [`Workspace`] of its last estimate, reused by the next.
    static WORKSPACE: std::cell::RefCell<Workspace> = std::cell::RefCell::default();
}

/// A plane and its pixel map, borrowed (a [`Mapped`]'s parts, or a raw
/// image with the identity map).
#[derive(Clone, Copy)]
struct PlaneRef<'a> {
    plane: &'a Plane,
    map: PixelMap,
}

impl<'a> From<&'a Mapped> for PlaneRef<'a> {
    fn from(mapped: &'a Mapped) -> Self {
        Self {
            plane: &mapped.plane,
            map: mapped.map,
        }
    }
}

/// What one level returns.
struct LevelResult {
    affine: Affine,
    /// The system at the last accepted point (within the tolerance of
    /// `affine` when converged), which gives the covariance.
    last: Option<Evaluation>,
    /// Where `last` was evaluated (its pass's live samples are the
    /// workspace's `last_samples`).
    last_at: Affine,
    converged: bool,
    iterations: usize,
    last_step_px: f64,
}

/// The assessment from what the estimator's last pass measured (ρ and the
/// overlap on the interior pixels of these very planes).
fn measured_assessment(
    estimate: MotionEstimate,
    reference: PlaneRef<'_>,
    assess: &AssessConfig,
) -> MotionEstimate {
    let (w, h) = (
        reference.plane.width() as usize,
        reference.plane.height() as usize,
    );
    let interior = (w.saturating_sub(2) * h.saturating_sub(2)).max(1);
    let overlap = estimate.n_inliers as f64 / interior as f64;
    let zncc = estimate.confidence;
    assess_measured(estimate, zncc, overlap, reference.map.source_size, assess)
}

impl EccEstimator {
    /// [`EccEstimator::estimate_from`], then the assessment against
    /// `assess`. Without pre-smoothing the estimator's last pass already
    /// measured ρ and the overlap on these very planes (interior pixels), so
    /// no second pass is made; with it, [`assess_estimate`](crate::assess_estimate) measures them.
    ///
    /// # Errors
    /// As [`EccEstimator::estimate_from`].
    pub fn estimate_assessed(
        &self,
        reference: &Mapped,
        live: &Mapped,
        initial: &Affine,
        assess: &AssessConfig,
        par: Par,
    ) -> Result<MotionEstimate, MotionError> {
        let judged = |estimate: MotionEstimate, classic: &[[f64; 6]; 6]| {
            let estimate = if self.config.smoothing_sigma_px.is_some() {
                assess_checks(estimate, reference, live, assess)
            } else {
                measured_assessment(estimate, reference.into(), assess)
            };
            let estimate = self.classic_check(estimate, classic, reference.map.source_size, assess);
            check_sharpness(estimate, reference, live, assess)
        };
        self.estimate_judged(reference, live, initial, par, judged)
    }

    /// Whether [`EccConfig::refit_similarity`] applies.
    fn refits(&self) -> bool {
        let config = &self.config;
        config.refit_similarity && config.nearest_similarity && config.model == EccModel::Affine
    }

    /// The estimator that refits the similarity on the finest level.
    fn refit_estimator(&self) -> Self {
        Self::new(EccConfig {
            model: EccModel::Similarity,
            levels: 1,
            nearest_similarity: false,
            weighted_similarity: false,
            refit_similarity: false,
            ..self.config
        })
    }

    /// [`EccEstimator::estimate_assessed`] on two raw images, as on their
    /// [`Identity`](entropy_image::Identity) planes but without copying them
    /// into planes first: the outer error is `Identity`'s (an empty or
    /// non-finite image, as [`MotionError::Transform`]), the inner result
    /// the estimate's.
    ///
    /// # Errors
    /// `Identity`'s errors on either image.
    pub(crate) fn estimate_assessed_raw(
        &self,
        reference: &Plane,
        live: &Plane,
        initial: &Affine,
        assess: &AssessConfig,
        par: Par,
    ) -> Result<Result<MotionEstimate, MotionError>, MotionError> {
        // Identity::apply's checks, image by image
        for (which, image) in [("reference", reference), ("live", live)] {
            Identity::check(image).map_err(|source| MotionError::Transform { which, source })?;
        }
        if self.config.smoothing_sigma_px.is_some() {
            // the assessment measures on the smoothed planes: the Mapped path
            let (r, l) = crate::aligners::transform_pair(&Identity, reference, live, par)?;
            return Ok(self.estimate_assessed(&r, &l, initial, assess, par));
        }
        let r = PlaneRef {
            plane: reference,
            map: PixelMap::identity(reference.width(), reference.height()),
        };
        let l = PlaneRef {
            plane: live,
            map: PixelMap::identity(live.width(), live.height()),
        };
        let judged = |estimate: MotionEstimate, classic: &[[f64; 6]; 6]| {
            let estimate = measured_assessment(estimate, r, assess);
            self.classic_check(estimate, classic, r.map.source_size, assess)
        };
        Ok(self.fitted_planes(&[r], &[l], None, initial, par, false, judged))
    }

    /// With the cluster-robust covariance, an `Ok` estimate must also pass
    /// [`AssessConfig::max_classic_corner_std_px`] on the classic one (see
    /// [`DEFAULT_MAX_CORNER_STD_CLUSTERED_PX`](crate::assess::DEFAULT_MAX_CORNER_STD_CLUSTERED_PX)).
    fn classic_check(
        &self,
        mut estimate: MotionEstimate,
        classic: &[[f64; 6]; 6],
        source_size: [u32; 2],
        assess: &AssessConfig,
    ) -> MotionEstimate {
        if self.config.cluster_px == 0 || !estimate.status.is_ok() {
            return estimate;
        }
        let [sw, sh] = source_size;
        let sigma = corner_std(classic, f64::from(sw) / 2.0, f64::from(sh) / 2.0);
        if sigma.is_nan() || sigma > assess.max_classic_corner_std_px {
            estimate.status = Status::Unreliable(Unreliable::IllConditioned {
                corner_std_px: sigma,
                max: assess.max_classic_corner_std_px,
            });
        }
        estimate
    }

    /// The estimate as reported: its nearest similarity when
    /// [`EccConfig::nearest_similarity`] and the model is affine.
    fn reported(&self, estimate: MotionEstimate, classic: &[[f64; 6]; 6]) -> MotionEstimate {
        if self.config.nearest_similarity && self.config.model == EccModel::Affine {
            if self.config.weighted_similarity
                && let Some(weighted) = weighted_similarity(&estimate, classic)
            {
                return weighted;
            }
            nearest_similarity(estimate)
        } else {
            estimate
        }
    }

    /// With the given settings.
    #[must_use]
    pub fn new(config: EccConfig) -> Self {
        Self { config }
    }

    /// Estimate the warp from `reference` to `live` (planes of the same
    /// transform, same size and pixel map), starting from the identity.
    ///
    /// # Errors
    /// As [`EccEstimator::estimate_from`].
    pub fn estimate(
        &self,
        reference: &Mapped,
        live: &Mapped,
        par: Par,
    ) -> Result<MotionEstimate, MotionError> {
        self.estimate_from(reference, live, &Affine::identity(), par)
    }

    /// Estimate starting from `initial` (a global stage's or the
    /// navigation prior's estimate). The status is
    /// [`Unreliable::NotConverged`] when the finest level ran out of
    /// iterations, [`Unreliable::LowCorrelation`] for a negative `ρ` when
    /// not [`EccConfig::sign_invariant`]; the confidence is `|ρ|` on the
    /// (smoothed) finest level. Run [`assess_estimate`](crate::assess_estimate) for the other checks
    /// ([`EccAligner`] does).
    ///
    /// # Errors
    /// An invalid config, planes of different sizes or maps, non-finite
    /// samples or `initial`, a plane too small, too little overlap or a
    /// singular system at the finest level.
    pub fn estimate_from(
        &self,
        reference: &Mapped,
        live: &Mapped,
        initial: &Affine,
        par: Par,
    ) -> Result<MotionEstimate, MotionError> {
        self.estimate_judged(reference, live, initial, par, |estimate, _| estimate)
    }

    /// [`EccEstimator::fitted_planes`] of one channel.
    fn estimate_judged<F>(
        &self,
        reference: &Mapped,
        live: &Mapped,
        initial: &Affine,
        par: Par,
        judged: F,
    ) -> Result<MotionEstimate, MotionError>
    where
        F: Fn(MotionEstimate, &[[f64; 6]; 6]) -> MotionEstimate,
    {
        self.fitted_planes(
            &[reference.into()],
            &[live.into()],
            None,
            initial,
            par,
            true,
            judged,
        )
    }

    /// [`EccEstimator::estimate_assessed`] over **several channels** at
    /// once: `reference[c]` against `live[c]` (every plane of one size and
    /// pixel map), the criterion the pooled correlation
    ///
    /// ```text
    /// ρ = Σ_c Σ (R_c − R̄_c)(L_c − L̄_c) / sqrt(Σ_c Σ (R_c − R̄_c)² · Σ_c Σ (L_c − L̄_c)²)
    /// ```
    ///
    /// (a bias per channel, one common gain): each Gauss–Newton system is
    /// the sum over the channels of each channel's system with its bias
    /// eliminated (its Schur complement), the update and everything after
    /// it as for one plane. With `remix = Some([a, b])`, channels `a` and
    /// `b` are the two components of a doubled-angle orientation
    /// (`entropy_image::GradientOrientation`): the warped live pair is
    /// turned by `−2θ`, `θ = atan2(a4 − a2, 2 + a1 + a5)` the rotation of
    /// the current warp, before each pass's sums (the remix's own term in
    /// the Jacobian is left out: measured not to matter by
    /// `xtask/scripts/orientation_ecc.py`). One channel and no remix is
    /// [`EccEstimator::estimate_assessed`] bit for bit, without its
    /// peak-sharpness check, which needs one plane: the caller runs
    /// [`check_sharpness`] on a plane of its choice
    /// ([`GlobalEccAligner`](crate::GlobalEccAligner) on its gradient
    /// magnitude). The assessment uses the pass's own pooled `ρ` and
    /// overlap, also with pre-smoothing.
    ///
    /// # Errors
    /// As [`EccEstimator::estimate_from`]; no channel, more than
    /// [`MAX_ECC_CHANNELS`], different counts of reference and live
    /// channels, or a bad `remix` pair: [`MotionError::InvalidParameter`].
    pub fn estimate_assessed_channels(
        &self,
        reference: &[Mapped],
        live: &[Mapped],
        remix: Option<[usize; 2]>,
        initial: &Affine,
        assess: &AssessConfig,
        par: Par,
    ) -> Result<MotionEstimate, MotionError> {
        let r: Vec<PlaneRef<'_>> = reference.iter().map(PlaneRef::from).collect();
        let l: Vec<PlaneRef<'_>> = live.iter().map(PlaneRef::from).collect();
        // called only after `fitted_planes` checked the channels (one at least)
        let judged = |estimate: MotionEstimate, classic: &[[f64; 6]; 6]| {
            let first = r[0];
            let estimate = measured_assessment(estimate, first, assess);
            self.classic_check(estimate, classic, first.map.source_size, assess)
        };
        self.fitted_planes(&r, &l, remix, initial, par, true, judged)
    }

    /// The estimate of borrowed planes as reported: fitted, judged by
    /// `judged` (which assesses an estimate of the planes given its classic
    /// covariance, as the caller's path does), then reported as
    /// [`EccEstimator::reported`] — or, when [`EccConfig::refit_similarity`]
    /// applies, the judged affine is `Ok` and its shear passes
    /// [`EccConfig::refit_min_shear_px`], as the judged similarity refit.
    /// The samples' finiteness is checked only when `check_samples` (false:
    /// the caller did).
    #[allow(clippy::too_many_arguments)] // crate-internal: the three public paths pass their parts
    fn fitted_planes<F>(
        &self,
        references: &[PlaneRef<'_>],
        lives: &[PlaneRef<'_>],
        remix: Option<[usize; 2]>,
        initial: &Affine,
        par: Par,
        check_samples: bool,
        judged: F,
    ) -> Result<MotionEstimate, MotionError>
    where
        F: Fn(MotionEstimate, &[[f64; 6]; 6]) -> MotionEstimate,
    {
        let config = &self.config;
        config.validate()?;
        let n_channels = references.len();
        let (Some(&reference), Some(_)) = (references.first(), lives.first()) else {
            return Err(MotionError::InvalidParameter {
                name: "channels",
                value: 0.0,
                why: "need at least one channel",
            });
        };
        if lives.len() != n_channels || n_channels > MAX_ECC_CHANNELS {
            return Err(MotionError::InvalidParameter {
                name: "channels",
                value: n_channels as f64,
                why: "reference and live need the same number of channels, at most 4",
            });
        }
        if let Some([a, b]) = remix
            && (a == b || a >= n_channels || b >= n_channels)
        {
            return Err(MotionError::InvalidParameter {
                name: "remix",
                value: a.max(b) as f64,
                why: "the remixed pair must be two distinct channels",
            });
        }
        for (r, l) in references.iter().zip(lives) {
            check_planes((r.plane, &r.map), (l.plane, &l.map), check_samples)?;
        }
        for r in &references[1..] {
            check_planes((reference.plane, &reference.map), (r.plane, &r.map), false)?;
        }
        if !initial.is_finite() {
            return Err(MotionError::BadAffine {
                a: initial.a,
                why: "initial estimate is not finite",
            });
        }
        if reference.plane.width() < 4 || reference.plane.height() < 4 {
            return Err(MotionError::PlaneTooSmall {
                width: reference.plane.width(),
                height: reference.plane.height(),
                min: 4,
                what: "ECC estimator",
            });
        }
        let pixels = reference.plane.width() as usize * reference.plane.height() as usize;
        // a nested estimate on this thread (rayon may run one while a pass
        // waits) gets its own workspace
        crate::with_kept_workspace(&WORKSPACE, pixels, |workspace| {
            let (estimate, classic) =
                self.fitted_in(workspace, references, lives, remix, initial, par)?;
            let affine = judged(estimate, &classic);
            // only an `Ok` affine is refitted: one that is not keeps its
            // reason (the similarity's own judgement alone let wrong steps
            // through, see the field's docs), and its projection is reported
            if self.refits() && affine.status.is_ok() {
                let [w, h] = reference.map.source_size;
                let half = [f64::from(w) / 2.0, f64::from(h) / 2.0];
                if let Some((similarity, classic)) =
                    self.refit_in(workspace, n_channels, &affine, half, remix, par)
                {
                    return Ok(judged(similarity, &classic));
                }
            }
            Ok(self.reported(affine, &classic))
        })
    }

    /// [`EccConfig::refit_similarity`]'s refit after [`EccEstimator::fitted_in`]
    /// on the same workspace: the similarity from `affine`'s nearest one on
    /// the finest level, whose reference side (gradients, row moments) the
    /// affine fit left built for these planes, so only the Gauss–Newton
    /// passes are new. `None` — the projection is reported — when the
    /// affine's corner shear is below [`EccConfig::refit_min_shear_px`] (or
    /// not finite), or when the refit fails.
    fn refit_in(
        &self,
        workspace: &mut Workspace,
        n_channels: usize,
        affine: &MotionEstimate,
        half: [f64; 2],
        remix: Option<[usize; 2]>,
        par: Par,
    ) -> Option<(MotionEstimate, [[f64; 6]; 6])> {
        let start = nearest_similarity(affine.clone()).affine;
        let shear = Affine {
            a: std::array::from_fn(|k| affine.affine.a[k] - start.a[k]),
        }
        .max_corner_flow(half[0], half[1]);
        // an affine (nearly) a similarity: its projection is the refit's start
        // and, to within the shear, its end
        if shear < self.config.refit_min_shear_px || !shear.is_finite() {
            return None;
        }
        let refit = self.refit_estimator();
        let channels = workspace.channels.get_mut(..n_channels)?;
        let mut chans = level_channels(channels, 0);
        if chans.len() != n_channels {
            return None;
        }
        let result = refit.run_level(&mut chans, start, remix, par).ok()?;
        refit.finish(&mut chans, &result, remix, par).ok()
    }

    /// [`EccEstimator::fitted_planes`] after the checks, its planes in
    /// `workspace`.
    fn fitted_in(
        &self,
        workspace: &mut Workspace,
        references: &[PlaneRef<'_>],
        lives: &[PlaneRef<'_>],
        remix: Option<[usize; 2]>,
        initial: &Affine,
        par: Par,
    ) -> Result<(MotionEstimate, [[f64; 6]; 6]), MotionError> {
        let n_channels = references.len();
        let channels = &mut workspace.channels;
        if channels.len() < n_channels {
            channels.resize_with(n_channels, ChannelSpace::default);
        }
        let channels = &mut channels[..n_channels];
        let mut count = 0;
        for (channel, (reference, live)) in channels.iter_mut().zip(references.iter().zip(lives)) {
            count = self.build_pyramids(channel, *reference, *live);
        }
        let centre = references[0].map.source_centre();
        let mut affine = *initial;
        let mut finest = None;
        for index in (0..count).rev() {
            for channel in channels.iter_mut() {
                channel.sides[index].rebuild(centre, index);
            }
            let mut chans = level_channels(channels, index);
            match self.run_level(&mut chans, affine, remix, par) {
                Ok(result) => {
                    affine = result.affine;
                    if index == 0 {
                        finest = Some(result);
                    }
                }
                // a coarse level without enough overlap or structure is skipped
                Err(_) if index > 0 => {}
                Err(e) => return Err(e),
            }
        }
        let Some(result) = finest else {
            return Err(MotionError::BadAffine {
                a: affine.a,
                why: "finest level produced no estimate",
            });
        };
        let mut chans = level_channels(channels, 0);
        self.finish(&mut chans, &result, remix, par)
    }

    /// Both box pyramids of one channel (finest first, as `box_pyramid` of
    /// the finest level, smoothed or not), the reference one in the sides'
    /// levels; the number of levels.
    fn build_pyramids(
        &self,
        channel: &mut ChannelSpace,
        reference: PlaneRef<'_>,
        live: PlaneRef<'_>,
    ) -> usize {
        let config = &self.config;
        let ChannelSpace {
            sides,
            live: live_levels,
            ..
        } = channel;
        let min = config.min_level_size as usize;
        let mut count = 0;
        while count < config.levels {
            if count > 0 {
                let last = &sides[count - 1].level;
                if (last.width() / 2).min(last.height() / 2) < min {
                    break;
                }
            }
            if sides.len() == count {
                sides.push(RefSide::empty());
            }
            if live_levels.len() == count {
                live_levels.push(Level::default());
            }
            if count == 0 {
                sides[0]
                    .level
                    .assign_plane(reference.plane, reference.map, 0);
                live_levels[0].assign_plane(live.plane, live.map, 0);
                if let Some(sigma) = config.smoothing_sigma_px {
                    sides[0].level = sides[0].level.gaussian_blurred(sigma);
                    live_levels[0] = live_levels[0].gaussian_blurred(sigma);
                }
            } else {
                let (done, rest) = sides.split_at_mut(count);
                done[count - 1].level.box_down_into(&mut rest[0].level);
                let (done, rest) = live_levels.split_at_mut(count);
                done[count - 1].box_down_into(&mut rest[0]);
            }
            count += 1;
        }
        count
    }

    /// A reduced `(q, g, b)` covariance as the six affine parameters' one:
    /// `P·Cov(q)·Pᵀ / g²`.
    fn affine_covariance(
        &self,
        reduced: &[f64],
        k: usize,
        size: usize,
        gain: f64,
    ) -> [[f64; 6]; 6] {
        let basis = self.config.model.basis();
        let scale = if gain.abs() > 0.0 {
            1.0 / (gain * gain)
        } else {
            f64::INFINITY
        };
        let mut covariance = [[0.0; 6]; 6];
        for (r, row) in covariance.iter_mut().enumerate() {
            for (c, value) in row.iter_mut().enumerate() {
                let mut s = 0.0;
                for p in 0..k {
                    for q in 0..k {
                        s += basis[p][r] * reduced[p * size + q] * basis[q][c];
                    }
                }
                *value = scale * s;
            }
        }
        covariance
    }

    /// The estimate, covariance and status at the end of the finest level,
    /// with the classic covariance beside it (the same as the estimate's
    /// when `cluster_px` is 0).
    fn finish(
        &self,
        chans: &mut [ChanLevel<'_>],
        result: &LevelResult,
        remix: Option<[usize; 2]>,
        par: Par,
    ) -> Result<(MotionEstimate, [[f64; 6]; 6]), MotionError> {
        let model = self.config.model;
        let k = model.dof();
        let (side, live) = (chans[0].side, chans[0].live);
        let (eval, at, fresh) = match result.last {
            Some(eval) if result.converged => (eval, result.last_at, false),
            _ => {
                // a fresh evaluation (no cached moments)
                for chan in chans.iter_mut() {
                    chan.work.reset(side.level.height());
                }
                let eval = evaluate_channels(chans, &result.affine, model, remix, par);
                (eval, result.affine, true)
            }
        };
        let observations = eval.n * eval.channels;
        let size = k + 2;
        let needed = 4 * size;
        if eval.n < needed {
            return Err(MotionError::TooFewPoints {
                found: eval.n,
                needed,
                model: "ecc",
            });
        }
        let normal: Vec<f64> = (0..size * size)
            .map(|e| eval.normal[(e / size) * 8 + e % size])
            .collect();
        let mut factor = SpdFactor::new(size, &normal, "ecc")?;
        let theta = factor.solve(&eval.rhs[..size]);
        let gain = theta[k];
        let fitted: f64 = theta.iter().zip(&eval.rhs).map(|(t, b)| t * b).sum();
        let sse = (eval.ll - fitted).max(0.0);
        let variance = sse / (observations as f64 - size as f64).max(1.0);
        let inverse = factor.inverse();
        // the reduced covariance of θ: classic σ²·(XᵀX)⁻¹, or the sandwich
        // (XᵀX)⁻¹·(Σ_c s_c s_cᵀ)·(XᵀX)⁻¹ over the clusters' scores
        let classic: Vec<f64> = inverse.iter().map(|v| v * variance).collect();
        let classic_affine = self.affine_covariance(&classic, k, size, gain);
        let reduced = if self.config.cluster_px == 0 {
            classic
        } else {
            // at least MIN_CLUSTERS clusters (a small window gets smaller
            // ones), and never below the classic form
            let pixels = (side.level.width() * side.level.height()) as f64;
            let side_px = ((pixels / MIN_CLUSTERS as f64).sqrt().floor() as usize)
                .clamp(MIN_CLUSTER_PX, self.config.cluster_px.max(MIN_CLUSTER_PX));
            let scores = if let [only] = &*chans {
                let samples = if fresh {
                    &only.work.samples[..]
                } else {
                    &only.last_samples[..]
                };
                cluster_scores(side, live, &at, samples, model, &theta, side_px)
            } else {
                pooled_cluster_scores(chans, &eval, &at, fresh, model, &theta, side_px)
            };
            let robust = sandwich(&inverse, &scores, size);
            let trace = |m: &[f64]| (0..k).map(|p| m[p * size + p]).sum::<f64>();
            if trace(&robust) >= trace(&classic) {
                robust
            } else {
                classic
            }
        };
        let covariance = self.affine_covariance(&reduced, k, size, gain);
        let rms = (sse / observations as f64).sqrt() / (gain.abs() * eval.gradient_energy.sqrt());
        let status = if !result.converged {
            Status::Unreliable(Unreliable::NotConverged {
                iterations: result.iterations,
                last_step_px: result.last_step_px,
            })
        } else if !self.config.sign_invariant && (eval.rho.is_nan() || eval.rho <= 0.0) {
            Status::Unreliable(Unreliable::LowCorrelation {
                zncc: eval.rho,
                min: 0.0,
            })
        } else {
            Status::Ok
        };
        finite_estimate(
            MotionEstimate {
                affine: result.affine,
                covariance,
                n_points: side.level.width() * side.level.height(),
                n_inliers: eval.n,
                rms,
                model: model.kind(),
                status,
                confidence: if eval.rho.is_finite() {
                    eval.rho.abs()
                } else {
                    0.0
                },
            },
            "ecc",
        )
        .map(|estimate| (estimate, classic_affine))
    }

    fn run_level(
        &self,
        chans: &mut [ChanLevel<'_>],
        start: Affine,
        remix: Option<[usize; 2]>,
        par: Par,
    ) -> Result<LevelResult, MotionError> {
        let Some(side) = chans.first().map(|c| c.side) else {
            return Err(MotionError::InvalidParameter {
                name: "channels",
                value: 0.0,
                why: "need at least one channel",
            });
        };
        let config = &self.config;
        let model = config.model;
        let k = model.dof();
        let size = k + 2;
        let needed = 4 * size;
        let basis = model.basis();
        let level_step = side.level.map().step[0].max(side.level.map().step[1]);
        // a coarse level only has to hand the next one a start well inside
        // its capture range; the finest level converges to the tolerance
        let tolerance = if side.index > 0 {
            config.tolerance_px.max(COARSE_TOLERANCE_PX)
        } else {
            config.tolerance_px
        } * level_step;
        let noise_floor = NOISE_FLOOR_STEP_PX * level_step;
        let max_step = config.max_step_px * level_step;
        let [sw, sh] = side.level.map().source_size;
        let (half_w, half_h) = (f64::from(sw) / 2.0, f64::from(sh) / 2.0);
        for chan in chans.iter_mut() {
            chan.work.reset(side.level.height());
        }
        let mut affine = start;
        // the last accepted point: estimate, criterion, its step, its length
        let mut previous: Option<(Affine, f64, [f64; 6], f64)> = None;
        let mut last: Option<Evaluation> = None;
        let mut last_at = start;
        let mut fraction = 1.0;
        let mut backtracks = 0;
        let mut converged = false;
        let mut iterations = 0;
        let mut last_step_px = f64::INFINITY;
        for iteration in 0..config.max_iterations {
            iterations = iteration + 1;
            let eval = evaluate_channels(chans, &affine, model, remix, par);
            if eval.n < needed {
                return Err(MotionError::TooFewPoints {
                    found: eval.n,
                    needed,
                    model: "ecc",
                });
            }
            let criterion = if config.sign_invariant {
                eval.rho * eval.rho
            } else {
                eval.rho
            };
            if !criterion.is_finite() {
                return Err(MotionError::Textureless {
                    level: side.index,
                    gradient_energy: eval.gradient_energy,
                    n_pixels: eval.n,
                    min_energy: 0.0,
                });
            }
            if let Some((at, best, step, length)) = previous
                && criterion < best
            {
                // undo, and retry at half length unless it is the noise floor
                backtracks += 1;
                if backtracks > MAX_BACKTRACKS || length * fraction < noise_floor {
                    affine = at;
                    converged = true;
                    break;
                }
                fraction *= 0.5;
                let half = Affine {
                    a: step.map(|v| v * fraction),
                };
                affine = compose_inverse(&at, &half)?;
                last_step_px = length * fraction;
                continue;
            }
            let Some(theta) = solve_small(&eval.normal, &eval.rhs, size) else {
                return Err(MotionError::Singular {
                    model: "ecc",
                    condition: f64::INFINITY,
                    max_condition: crate::MAX_CONDITION,
                });
            };
            let gain = theta[k];
            let typical_gain = (eval.variances.1 / eval.variances.0.max(f64::MIN_POSITIVE)).sqrt();
            if gain.is_nan() || gain.abs() <= MIN_RELATIVE_GAIN * typical_gain {
                break;
            }
            let mut delta = [0.0; 6];
            for (p, column) in basis.iter().enumerate() {
                for (d, c) in delta.iter_mut().zip(column) {
                    *d += c * theta[p] / gain;
                }
            }
            let mut length = Affine { a: delta }.max_corner_flow(half_w, half_h);
            if length > max_step {
                let shrink = max_step / length;
                delta = delta.map(|v| v * shrink);
                length = max_step;
            }
            previous = Some((affine, criterion, delta, length));
            last = Some(eval);
            // keep this pass's samples with it (the next pass writes the
            // other buffer)
            last_at = affine;
            for chan in chans.iter_mut() {
                std::mem::swap(chan.last_samples, &mut chan.work.samples);
            }
            fraction = 1.0;
            affine = compose_inverse(&affine, &Affine { a: delta })?;
            last_step_px = length;
            if length < tolerance {
                converged = true;
                break;
            }
        }
        Ok(LevelResult {
            affine,
            last,
            last_at,
            converged,
            iterations,
            last_step_px,
        })
    }
}

/// The nearest similarity of an affine estimate: `a1 = a5 = (a1 + a5)/2`,
/// `a4 = −a2 = (a4 − a2)/2`, the translation kept (the orthogonal projection
/// onto the similarities in parameter space), the covariance mapped by the
/// same linear map `P` (`P·C·Pᵀ`); the model becomes the similarity.
fn nearest_similarity(mut estimate: MotionEstimate) -> MotionEstimate {
    let a = estimate.affine.a;
    let (c, s) = ((a[0] + a[4]) / 2.0, (a[3] - a[1]) / 2.0);
    estimate.affine = Affine {
        a: [c, -s, a[2], s, c, a[5]],
    };
    // rows of P: each projected parameter as a combination of the fitted ones
    let p: [[f64; 6]; 6] = [
        [0.5, 0.0, 0.0, 0.0, 0.5, 0.0],
        [0.0, 0.5, 0.0, -0.5, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        [0.0, -0.5, 0.0, 0.5, 0.0, 0.0],
        [0.5, 0.0, 0.0, 0.0, 0.5, 0.0],
        [0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
    ];
    estimate.covariance = crate::linalg::congruence(&p, &estimate.covariance);
    estimate.model = ModelKind::Similarity;
    estimate
}

/// The similarity nearest an affine estimate **in the fit's own metric**:
/// `argmin over similarities p of (p − a)ᵀ·H·(p − a)`, `H = C⁻¹` the
/// information of the affine parameters (`classic` their classic
/// covariance, whose scale cancels), i.e. `p = P·(PᵀHP)⁻¹·PᵀH·a` with `P`
/// the similarities' basis in parameter space — to first order the
/// similarity model's own least-squares optimum (the Gauss–Newton system
/// restricted to the subspace), without a pass. The covariance maps by the
/// same linear map (`L·Cov·Lᵀ`, `L = P·(PᵀHP)⁻¹·PᵀH`). `None` when `classic`
/// is not positive definite.
fn weighted_similarity(
    estimate: &MotionEstimate,
    classic: &[[f64; 6]; 6],
) -> Option<MotionEstimate> {
    // p[k][i]: the similarity model's basis, parameter k along a_i
    let p = EccModel::Similarity.basis();
    let flat: Vec<f64> = classic.iter().flatten().copied().collect();
    let h = SpdFactor::new(6, &flat, "ecc").ok()?.inverse();
    // W = PᵀH (4×6), M = W·P (4×4)
    let w: [[f64; 6]; 4] = std::array::from_fn(|k| {
        std::array::from_fn(|j| (0..6).map(|i| p[k][i] * h[i * 6 + j]).sum())
    });
    let m: Vec<f64> = (0..16)
        .map(|e| (0..6).map(|j| w[e / 4][j] * p[e % 4][j]).sum())
        .collect();
    let m_inv = SpdFactor::new(4, &m, "ecc").ok()?.inverse();
    // G = M⁻¹·W (4×6): q = G·a, L = P·G
    let g: [[f64; 6]; 4] = std::array::from_fn(|k| {
        std::array::from_fn(|j| (0..4).map(|l| m_inv[k * 4 + l] * w[l][j]).sum())
    });
    let a = estimate.affine.a;
    let q: [f64; 4] = std::array::from_fn(|k| (0..6).map(|j| g[k][j] * a[j]).sum());
    let l: [[f64; 6]; 6] =
        std::array::from_fn(|i| std::array::from_fn(|j| (0..4).map(|k| p[k][i] * g[k][j]).sum()));
    let mut out = estimate.clone();
    out.affine = Affine {
        a: [q[0], -q[1], q[2], q[1], q[0], q[3]],
    };
    out.covariance = crate::linalg::congruence(&l, &estimate.covariance);
    out.model = ModelKind::Similarity;
    (out.affine.is_finite() && out.covariance.iter().flatten().all(|v| v.is_finite()))
        .then_some(out)
}

/// `outer ∘ step⁻¹`, refusing a non-invertible step or a non-finite result.
fn compose_inverse(outer: &Affine, step: &Affine) -> Result<Affine, MotionError> {
    let Some(inverse) = step.inverse() else {
        return Err(MotionError::BadAffine {
            a: step.a,
            why: "ECC update is not invertible",
        });
    };
    let next = outer.compose(&inverse);
    if !next.is_finite() {
        return Err(MotionError::BadAffine {
            a: next.a,
            why: "ECC diverged",
        });
    }
    Ok(next)
}

impl Work {
    #[cfg(test)]
    fn new(height: usize) -> Self {
        let mut work = Self::default();
        work.reset(height);
        work
    }

    /// Ready for a level of `height` rows: no cached moments (the samples'
    /// storage kept).
    fn reset(&mut self, height: usize) {
        self.intervals.clear();
        self.intervals.resize(height, (0, 0));
        self.moments.clear();
        self.moments.resize(height, None);
        self.chunks.clear();
        self.chunks
            .resize(height.div_ceil(CHUNK_ROWS), ChunkSums::default());
    }
}

/// The columns of each row whose warped cells lie inside `live` (empty
/// for the outermost rows).
fn fill_intervals(
    side: &RefSide,
    live: &Level,
    warp: &PlaneWarp,
    intervals: &mut [(usize, usize)],
) {
    let (w, h) = (side.level.width(), side.level.height());
    for (i, interval) in intervals.iter_mut().enumerate() {
        *interval = if i == 0 || i + 1 >= h || w < 3 {
            (0, 0)
        } else {
            warp.row_interval(i, (1, w - 2), (live.width(), live.height()))
        };
    }
}

/// The reduced system, `ρ` and the overlap at `affine`.
fn evaluate(
    side: &RefSide,
    live: &Level,
    affine: &Affine,
    model: EccModel,
    work: &mut Work,
    par: Par,
) -> Evaluation {
    let (warp, full, moment_total) = reference_system(side, live, affine, work);
    pass(side, live, &warp, work, par);
    let mut b8 = [0.0_f64; 8];
    let mut ll = 0.0;
    for chunk in &work.chunks {
        for (t, v) in b8.iter_mut().zip(chunk.b) {
            *t += v;
        }
        ll += chunk.ll;
    }
    reduced_system(&full, &moment_total, &b8, ll, model)
}

/// The reference half of [`evaluate`] at `affine`: the warp, each row's
/// interval (in `work`), the augmented 8×8 matrix and the moments' totals
/// over the intervals (rows whose interval did not move keep their cached
/// moments).
#[inline(always)]
#[allow(clippy::needless_range_loop)] // index arithmetic over small fixed arrays
fn reference_system(
    side: &RefSide,
    live: &Level,
    affine: &Affine,
    work: &mut Work,
) -> (PlaneWarp, [f64; 64], [f64; N_MOMENTS]) {
    let centre = side.level.map().source_centre();
    let warp = PlaneWarp::new(affine, side.level.map(), live.map(), centre);
    fill_intervals(side, live, &warp, &mut work.intervals);
    // the augmented 8×8 matrix from the row moments
    let mut full = [0.0_f64; 64];
    let mut moment_total = [0.0_f64; N_MOMENTS];
    for (i, (&interval, cached)) in work.intervals.iter().zip(&mut work.moments).enumerate() {
        if interval.1 <= interval.0 {
            continue;
        }
        // a row whose interval did not move since the last iteration keeps
        // its moments (the same computation, so the same bits)
        let m = match cached {
            Some((at, m)) if *at == interval => *m,
            _ => {
                let m = side.interval(i, interval);
                *cached = Some((interval, m));
                m
            }
        };
        let y = side.cy[i];
        let y_pows = [1.0, y, y * y];
        for c1 in 0..8 {
            for c2 in c1..8 {
                let (index, power) = side.table[c1][c2];
                full[c1 * 8 + c2] += y_pows[power] * m[index];
            }
        }
        for (t, v) in moment_total.iter_mut().zip(m) {
            *t += v;
        }
    }
    for c1 in 0..8 {
        for c2 in 0..c1 {
            full[c1 * 8 + c2] = full[c2 * 8 + c1];
        }
    }
    (warp, full, moment_total)
}

/// The second half of [`evaluate`]: the system reduced by the model's
/// basis, `ρ`, the variances and the overlap, from the reference's matrix
/// and moments and the pass's right-hand sides `b8` and `Σ L²`.
#[inline(always)]
#[allow(clippy::needless_range_loop)] // index arithmetic over small fixed arrays
fn reduced_system(
    full: &[f64; 64],
    moment_total: &[f64; N_MOMENTS],
    b8: &[f64; 8],
    ll: f64,
    model: EccModel,
) -> Evaluation {
    // reduce by the augmented basis: columns k of the model, then R and 1
    let basis = model.basis();
    let k = basis.len();
    let column = |p: usize, c: usize| -> f64 {
        if p < k {
            if c < 6 { basis[p][c] } else { 0.0 }
        } else {
            f64::from(u8::from(c == p + 6 - k))
        }
    };
    let size = k + 2;
    let mut normal = [0.0_f64; 64];
    let mut rhs = [0.0_f64; 8];
    for p in 0..size {
        for c in 0..8 {
            let f = column(p, c);
            if f != 0.0 {
                rhs[p] += f * b8[c];
            }
        }
        for q in 0..size {
            let mut s = 0.0;
            for c1 in 0..8 {
                let f1 = column(p, c1);
                if f1 == 0.0 {
                    continue;
                }
                for c2 in 0..8 {
                    let f2 = column(q, c2);
                    if f2 != 0.0 {
                        s += f1 * full[c1 * 8 + c2] * f2;
                    }
                }
            }
            normal[p * 8 + q] = s;
        }
    }
    let n = moment_total[M_N] as usize;
    let nf = (n as f64).max(1.0);
    let sums = [moment_total[M_R], moment_total[M_RR], b8[7], ll, b8[6]];
    let rho = crate::assess::zncc_from_sums(&sums, n);
    let variances = (
        sums[1] - sums[0] * sums[0] / nf,
        sums[3] - sums[2] * sums[2] / nf,
    );
    Evaluation {
        normal,
        rhs,
        ll,
        rho,
        n,
        gradient_energy: (moment_total[0] + moment_total[6]) / nf,
        variances,
        bias: [[0.0; 8]; MAX_ECC_CHANNELS],
        channels: 1,
    }
}

/// The system at `affine` over every channel of `chans`: one channel is
/// [`evaluate`] itself; several are each evaluated, the `remix` pair's
/// samples turned by `−2θ` and re-summed, then [`pool`]ed.
fn evaluate_channels(
    chans: &mut [ChanLevel<'_>],
    affine: &Affine,
    model: EccModel,
    remix: Option<[usize; 2]>,
    par: Par,
) -> Evaluation {
    if let [only] = chans {
        return evaluate(only.side, only.live, affine, model, only.work, par);
    }
    let mut evals = [None; MAX_ECC_CHANNELS];
    if let Some(pair) = remix {
        let (sin, cos) = (2.0 * rotation_angle(affine)).sin_cos();
        let remixed =
            evaluate_remixed_pair(chans, pair, affine, model, [cos as f32, sin as f32], par);
        for (c, eval) in pair.into_iter().zip(remixed) {
            evals[c] = Some(eval);
        }
    }
    for (chan, eval) in chans.iter_mut().zip(evals.iter_mut()) {
        if eval.is_none() {
            *eval = Some(evaluate(
                chan.side, chan.live, affine, model, chan.work, par,
            ));
        }
    }
    let evals: Vec<Evaluation> = evals.into_iter().flatten().collect();
    pool(&evals, model.dof())
}

/// The doubled-angle pair `(a, b)` of `chans` evaluated at `affine` with
/// its live samples turned by `−2θ` (`[cos, sin]` of `2θ`): each channel's
/// reference system, then one pass over both ([`pass_remixed_pair`]: each
/// row of both sampled, turned, and summed once), the right-hand sides and
/// `Σ L²` from the turned samples. The same bits as evaluating each
/// channel, turning the stored samples and re-summing them
/// ([`evaluate_remixed_pair_separately`], the fallback when the two
/// channels' rows do not cover the same columns; test
/// `fused_remix_equals_the_separate_remix_bit_for_bit`), one sweep fewer.
fn evaluate_remixed_pair<'a>(
    chans: &mut [ChanLevel<'a>],
    [a, b]: [usize; 2],
    affine: &Affine,
    model: EccModel,
    [cos, sin]: [f32; 2],
    par: Par,
) -> [Evaluation; 2] {
    let (lo, hi) = (a.min(b), a.max(b));
    let (left, right) = chans.split_at_mut(hi);
    let (first, second) = (&mut left[lo], &mut right[0]);
    let (re, im) = if a < b {
        (first, second)
    } else {
        (second, first)
    };
    let (warp_re, full_re, total_re) = reference_system(re.side, re.live, affine, re.work);
    // the same warp as the real channel's when their maps agree (checked next)
    let (_, full_im, total_im) = reference_system(im.side, im.live, affine, im.work);
    if re.work.intervals != im.work.intervals
        || re.side.level.map() != im.side.level.map()
        || re.live.map() != im.live.map()
    {
        return evaluate_remixed_pair_separately(re, im, affine, model, [cos, sin], par);
    }
    pass_remixed_pair(
        [re.side, im.side],
        [re.live, im.live],
        &warp_re,
        [&mut *re.work, &mut *im.work],
        [cos, sin],
        par,
    );
    // in the pair's order: the real channel `a`, then `b`
    [(full_re, total_re, &*re), (full_im, total_im, &*im)].map(|(full, total, chan)| {
        let (b8, ll) = row_sums_total(chan.side, chan.work);
        let mut eval = reduced_system(&full, &total, &b8, ll, model);
        (eval.rhs, eval.ll) = resum_reduced(&b8, ll, model);
        eval
    })
}

/// [`evaluate_remixed_pair`] the long way (`re`, `im` the pair's channels):
/// each channel evaluated, the stored samples turned, then re-summed.
fn evaluate_remixed_pair_separately<'a>(
    re: &mut ChanLevel<'a>,
    im: &mut ChanLevel<'a>,
    affine: &Affine,
    model: EccModel,
    [cos, sin]: [f32; 2],
    par: Par,
) -> [Evaluation; 2] {
    let mut evals =
        [&mut *re, &mut *im].map(|c| evaluate(c.side, c.live, affine, model, c.work, par));
    remix_samples(re, im, cos, sin);
    for (eval, chan) in evals.iter_mut().zip([&*re, &*im]) {
        (eval.rhs, eval.ll) = resum(chan.side, chan.work, model);
    }
    evals
}

/// The rotation of an affine `u = a1 x + a2 y + a3, v = a4 x + a5 y + a6`:
/// the angle of its nearest similarity, `atan2(a4 − a2, 2 + a1 + a5)`.
fn rotation_angle(affine: &Affine) -> f64 {
    let a = affine.a;
    (a[3] - a[1]).atan2(2.0 + a[0] + a[4])
}

/// Turn the live samples of the doubled-angle pair `(re, im)` by `−2θ`
/// (`cos`, `sin` of `2θ`): `(re, im) → (c·re + s·im, −s·re + c·im)` over
/// each row's interval (the real channel's).
fn remix_samples<'a>(re_chan: &mut ChanLevel<'a>, im_chan: &mut ChanLevel<'a>, cos: f32, sin: f32) {
    let w = re_chan.side.level.width();
    let Work {
        intervals, samples, ..
    } = &mut *re_chan.work;
    let im_samples = &mut im_chan.work.samples;
    for (i, &(j0, j1)) in intervals.iter().enumerate() {
        if j1 <= j0 {
            continue;
        }
        let row = i * w + j0..i * w + j1;
        for (re, im) in samples[row.clone()].iter_mut().zip(&mut im_samples[row]) {
            let (x, y) = (*re, *im);
            *re = cos * x + sin * y;
            *im = -sin * x + cos * y;
        }
    }
}

/// The reduced right-hand side and `Σ L²` of one channel from its pass's
/// samples as they are now ([`pass`]'s sums, re-run on remixed samples).
fn resum(side: &RefSide, work: &Work, model: EccModel) -> ([f64; 8], f64) {
    let w = side.level.width();
    let arch = pulp::Arch::new();
    let mut b = [0.0_f64; 8];
    let mut ll = 0.0;
    for (i, &(j0, j1)) in work.intervals.iter().enumerate() {
        if j1 <= j0 {
            continue;
        }
        let row = i * w + j0..i * w + j1;
        let sums = arch.dispatch(lanes::WeightedSums {
            inputs: [
                &side.gx.data()[row.clone()],
                &side.gx_x[row.clone()],
                &side.gy.data()[row.clone()],
                &side.gy_x[row.clone()],
                &side.level.data()[row.clone()],
            ],
            l: &work.samples[row],
        });
        add_row_sums(&mut b, &mut ll, side.cy[i], sums);
    }
    resum_reduced(&b, ll, model)
}

/// One row's [`lanes::WeightedSums`] added to the right-hand sides `b` and
/// `Σ L²` (`y` the row's centred coordinate), in [`pass`]'s order.
#[inline(always)]
fn add_row_sums(
    b: &mut [f64; 8],
    ll: &mut f64,
    y: f64,
    ([s_gx, s_gxx, s_gy, s_gyx, s_r], s_l, s_ll): RowSums,
) {
    let (s_gx, s_gy) = (f64::from(s_gx), f64::from(s_gy));
    b[0] += f64::from(s_gxx);
    b[1] += y * s_gx;
    b[2] += s_gx;
    b[3] += f64::from(s_gyx);
    b[4] += y * s_gy;
    b[5] += s_gy;
    b[6] += f64::from(s_r);
    b[7] += f64::from(s_l);
    *ll += f64::from(s_ll);
}

/// The row sums [`pass_remixed_pair`] stored in `work`, added row after row
/// as [`resum`] adds them: the 8 right-hand sides and `Σ L²`.
fn row_sums_total(side: &RefSide, work: &Work) -> ([f64; 8], f64) {
    let mut b = [0.0_f64; 8];
    let mut ll = 0.0;
    for (i, (&(j0, j1), &sums)) in work.intervals.iter().zip(&work.row_sums).enumerate() {
        if j1 > j0 {
            add_row_sums(&mut b, &mut ll, side.cy[i], sums);
        }
    }
    (b, ll)
}

/// [`resum`]'s reduction of the 8 right-hand sides `b` by the model's
/// basis (then `R` and `1`), and `Σ L²` as it is.
fn resum_reduced(b: &[f64; 8], ll: f64, model: EccModel) -> ([f64; 8], f64) {
    let basis = model.basis();
    let k = basis.len();
    let mut rhs = [0.0_f64; 8];
    for (p, column) in basis.iter().enumerate() {
        rhs[p] = column.iter().zip(b).map(|(c, v)| c * v).sum();
    }
    rhs[k] = b[6];
    rhs[k + 1] = b[7];
    (rhs, ll)
}

/// The pooled system of several channels' evaluations (`k` the model's
/// parameters, the bias at `k + 1`): per channel its bias eliminated (the
/// Schur complement `N − c·cᵀ/n`, `rhs − c·ΣL/n`, `c` its bias column),
/// summed; the bias row and column of the result are `n` on the diagonal
/// and zero elsewhere, so the solve gives a zero bias and the pooled
/// `(q, g)`. `ρ`, the variances and `Σ L²` are of the channels' zero-meaned
/// values, pooled.
#[allow(clippy::needless_range_loop)] // index arithmetic over small fixed arrays
fn pool(evals: &[Evaluation], k: usize) -> Evaluation {
    let nb = k + 1;
    let n = evals.iter().map(|e| e.n).min().unwrap_or(0);
    let nf = (n as f64).max(1.0);
    let mut normal = [0.0_f64; 64];
    let mut rhs = [0.0_f64; 8];
    let (mut ll, mut cov, mut var_r, mut energy) = (0.0, 0.0, 0.0, 0.0);
    let mut bias = [[0.0_f64; 8]; MAX_ECC_CHANNELS];
    for (e, b) in evals.iter().zip(bias.iter_mut()) {
        let col = |p: usize| e.normal[p * 8 + nb];
        for p in 0..nb {
            for q in 0..nb {
                normal[p * 8 + q] += e.normal[p * 8 + q] - col(p) * col(q) / nf;
            }
            rhs[p] += e.rhs[p] - col(p) * e.rhs[nb] / nf;
            b[p] = col(p);
        }
        b[nb] = e.rhs[nb];
        ll += e.ll - e.rhs[nb] * e.rhs[nb] / nf;
        cov += e.rhs[k] - col(k) * e.rhs[nb] / nf;
        var_r += e.normal[k * 8 + k] - col(k) * col(k) / nf;
        energy += e.gradient_energy;
    }
    normal[nb * 8 + nb] = nf;
    let rho = if var_r > 0.0 && ll > 0.0 {
        cov / (var_r * ll).sqrt()
    } else {
        f64::NAN
    };
    let channels = evals.len().max(1);
    Evaluation {
        normal,
        rhs,
        ll: ll.max(0.0),
        rho,
        n,
        gradient_energy: energy / channels as f64,
        variances: (var_r, ll),
        bias,
        channels,
    }
}

/// [`cluster_scores`] of a pooled system: per channel at its own optimal
/// bias `b_c = (Σ L − Σ_p θ_p·Σ x_p)/n`, each score's columns reduced by the
/// channel's bias elimination (`s_p − (Σ x_p / n)·s_b`, the bias's own
/// score set to zero), summed over the channels cluster by cluster (the
/// channels share the reference geometry, hence the clusters).
fn pooled_cluster_scores(
    chans: &[ChanLevel<'_>],
    eval: &Evaluation,
    at: &Affine,
    fresh: bool,
    model: EccModel,
    theta: &[f64],
    cluster: usize,
) -> Vec<[f64; 8]> {
    let nb = model.dof() + 1;
    let nf = (eval.n as f64).max(1.0);
    let mut total: Vec<[f64; 8]> = Vec::new();
    for (chan, bias) in chans.iter().zip(&eval.bias) {
        let mut t = theta.to_vec();
        t[nb] = (bias[nb] - (0..nb).map(|p| theta[p] * bias[p]).sum::<f64>()) / nf;
        let samples = if fresh {
            &chan.work.samples[..]
        } else {
            &chan.last_samples[..]
        };
        let scores = cluster_scores(chan.side, chan.live, at, samples, model, &t, cluster);
        if total.is_empty() {
            total = vec![[0.0; 8]; scores.len()];
        }
        for (sum, score) in total.iter_mut().zip(&scores) {
            for p in 0..nb {
                sum[p] += score[p] - bias[p] / nf * score[nb];
            }
        }
    }
    total
}

/// The cluster-robust middle of the sandwich: `(XᵀX)⁻¹·M·(XᵀX)⁻¹` with
/// `M = G/(G − 1)·Σ_c s_c s_cᵀ` over the `G` clusters' scores (the small-
/// sample factor of the usual cluster-robust estimator), `size × size`.
fn sandwich(inverse: &[f64], scores: &[[f64; 8]], size: usize) -> Vec<f64> {
    let mut meat = vec![0.0; size * size];
    for s in scores {
        for p in 0..size {
            for q in 0..size {
                meat[p * size + q] += s[p] * s[q];
            }
        }
    }
    let g = scores.len() as f64;
    let small_sample = if g > 1.0 { g / (g - 1.0) } else { 1.0 };
    let mut half = vec![0.0; size * size];
    for p in 0..size {
        for q in 0..size {
            half[p * size + q] = (0..size)
                .map(|a| inverse[p * size + a] * meat[a * size + q])
                .sum();
        }
    }
    let mut out = vec![0.0; size * size];
    for p in 0..size {
        for q in 0..size {
            out[p * size + q] = small_sample
                * (0..size)
                    .map(|b| half[p * size + b] * inverse[b * size + q])
                    .sum::<f64>();
        }
    }
    out
}

/// One row of [`cluster_scores`]: the residuals
/// `e = L − (c0·Rx·x + c1·Rx + c2·Ry·x + c3·Ry + c4·R + c5)` (0 where `L`
/// is NaN) and their eight products added into the bands, in one fused loop
/// compiled for the dispatched instruction set (element-wise `f32`
/// operations, none fused: every set gives the same bits).
struct ClusterRow<'a> {
    /// `L`, `Rx`, `Rx·x`, `Ry`, `Ry·x`, `R` of the row's interval.
    inputs: [&'a [f32]; 6],
    c: [f32; 6],
    /// The row's centred `y`.
    y32: f32,
    /// The bands' columns of the row's interval.
    bands: [&'a mut [f32]; 8],
}

impl pulp::WithSimd for ClusterRow<'_> {
    type Output = ();

    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // one index over fourteen parallel slices
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let Self {
            inputs: [l, u, ux, v, vx, rv],
            c,
            y32,
            bands: [b0, b1, b2, b3, b4, b5, b6, b7],
        } = self;
        let n = l.len();
        let (l, u, ux, v, vx, rv) = (&l[..n], &u[..n], &ux[..n], &v[..n], &vx[..n], &rv[..n]);
        let (b0, b1, b2, b3) = (&mut b0[..n], &mut b1[..n], &mut b2[..n], &mut b3[..n]);
        let (b4, b5, b6, b7) = (&mut b4[..n], &mut b5[..n], &mut b6[..n], &mut b7[..n]);
        // one fused loop (the residual, then its eight products into the
        // bands): each band's sum runs over the rows in the same order with
        // the same products as separate loops would (a factor 1 is exact),
        // so the same bits
        for k in 0..n {
            let value = l[k]
                - (c[0] * ux[k] + c[1] * u[k] + c[2] * vx[k] + c[3] * v[k] + c[4] * rv[k] + c[5]);
            // a sample outside the live view (NaN) contributes nothing
            let e = if value.is_nan() { 0.0 } else { value };
            b0[k] += e * ux[k];
            b1[k] += e * u[k] * y32;
            b2[k] += e * u[k];
            b3[k] += e * vx[k];
            b4[k] += e * v[k] * y32;
            b5[k] += e * v[k];
            b6[k] += e * rv[k];
            b7[k] += e;
        }
    }
}

/// Per `cluster × cluster` square of the reference plane (clusters with no
/// pixel in the overlap left out), the score `s_c = Σ_{p∈c} x_p·e_p` of the
/// reduced regression `L ≈ Xθ` at the final estimate: `x_p` the reduced
/// row `[J·basis, R, 1]` of pixel `p`, `e_p = L(p) − x_p·θ`, at the affine
/// of the evaluation that gave `θ`: its intervals and its pass's live
/// `samples` ([`Work::samples`], no second sampling); each
/// column's products are summed in `f32` over the cluster's rows (at most
/// `cluster` terms), then the columns of a cluster in `f64` — a statistic,
/// so `f32` rounding is far below its own sampling error.
#[allow(clippy::needless_range_loop)] // rows index intervals, gradients and coordinates alike
fn cluster_scores(
    side: &RefSide,
    live: &Level,
    affine: &Affine,
    samples: &[f32],
    model: EccModel,
    theta: &[f64],
    cluster: usize,
) -> Vec<[f64; 8]> {
    let centre = side.level.map().source_centre();
    let warp = PlaneWarp::new(affine, side.level.map(), live.map(), centre);
    let (w, h) = (side.level.width(), side.level.height());
    let mut intervals = vec![(0, 0); h];
    fill_intervals(side, live, &warp, &mut intervals);
    let basis = model.basis();
    let k = basis.len();
    // θ over the full eight columns [J_aff R 1], so a pixel needs no basis
    let mut t = [0.0_f64; 8];
    for p in 0..k {
        for c in 0..6 {
            t[c] += theta[p] * basis[p][c];
        }
    }
    t[6] = theta[k];
    t[7] = theta[k + 1];
    let columns = w.div_ceil(cluster);
    // per cluster: Σ e·(Rx·x, Rx·y, Rx, Ry·x, Ry·y, Ry, R, 1)
    let mut full_scores = vec![[0.0_f64; 8]; columns * h.div_ceil(cluster)];
    let mut used = vec![false; full_scores.len()];
    // per column, the eight products summed over the rows of the current
    // band of clusters: one array per product, so every loop below is
    // element-wise and vectorises
    let mut band = vec![vec![0.0_f32; w]; 8];
    let (gx, gy, r) = (side.gx.data(), side.gy.data(), side.level.data());
    let arch = pulp::Arch::new();
    for i in 0..h {
        let (j0, j1) = intervals[i];
        if j1 > j0 {
            let l = &samples[i * w + j0..i * w + j1];
            let y = side.cy[i];
            // e = L − t0·Rx·x − (t1·y + t2)·Rx − t3·Ry·x − (t4·y + t5)·Ry − t6·R − t7
            let c = [
                t[0] as f32,
                (t[1] * y + t[2]) as f32,
                t[3] as f32,
                (t[4] * y + t[5]) as f32,
                t[6] as f32,
                t[7] as f32,
            ];
            let row = i * w + j0..i * w + j1;
            let (u, ux, v, vx, rv) = (
                &gx[row.clone()],
                &side.gx_x[row.clone()],
                &gy[row.clone()],
                &side.gy_x[row.clone()],
                &r[row],
            );
            let y32 = y as f32;
            let [b0, b1, b2, b3, b4, b5, b6, b7] = &mut band[..] else {
                unreachable!("eight bands")
            };
            let (b0, b1, b2, b3) = (
                &mut b0[j0..j1],
                &mut b1[j0..j1],
                &mut b2[j0..j1],
                &mut b3[j0..j1],
            );
            let (b4, b5, b6, b7) = (
                &mut b4[j0..j1],
                &mut b5[j0..j1],
                &mut b6[j0..j1],
                &mut b7[j0..j1],
            );
            arch.dispatch(ClusterRow {
                inputs: [l, u, ux, v, vx, rv],
                c,
                y32,
                bands: [b0, b1, b2, b3, b4, b5, b6, b7],
            });
            for cell in j0 / cluster..=(j1 - 1) / cluster {
                used[(i / cluster) * columns + cell] = true;
            }
        }
        // the band's last row: fold its columns into the clusters
        if (i + 1) % cluster == 0 || i + 1 == h {
            let base = (i / cluster) * columns;
            for (product, values) in band.iter_mut().enumerate() {
                for (cell, chunk) in values.chunks_mut(cluster).enumerate() {
                    full_scores[base + cell][product] +=
                        chunk.iter().map(|&v| f64::from(v)).sum::<f64>();
                    chunk.fill(0.0);
                }
            }
        }
    }
    // reduce to the model's columns: s_p = Σ_c basis[p][c]·s_c, then R and 1
    full_scores
        .into_iter()
        .zip(used)
        .filter(|(_, u)| *u)
        .map(|(f, _)| {
            let mut out = [0.0_f64; 8];
            for p in 0..k {
                out[p] = (0..6).map(|c| basis[p][c] * f[c]).sum();
            }
            out[k] = f[6];
            out[k + 1] = f[7];
            out
        })
        .collect()
}

/// The per-row scratch of one chunk of the pass (kept by [`Work`] for
/// [`Par::Seq`], one per task for [`Par::Rayon`]).
#[derive(Default)]
struct PassScratch {
    corners: RowCorners,
}

/// The bilinear pass: per chunk of rows, `Σ L·[J_aff R 1]` and `Σ L²`.
/// Each row is sampled first into a scratch row (a 32.32 fixed-point walk,
/// the lerps in SIMD lanes: [`FixedPointWalk::sample_row_lanes`]; a row
/// with a cell outside the live view is sampled by
/// [`FixedPointWalk::sample_row_or_nan`]), then its seven sums run as one
/// fused loop of dot products in SIMD lanes ([`lanes::WeightedSums`]).
///
/// The lanes' lerps take the positions' fractions truncated to 23 bits
/// rather than rounded to `f32`, so a sample differs from
/// [`FixedPointWalk::sample`]'s by at most `2⁻²³·(|b − a| + |d − c| +
/// |bottom − top|)` of its cell plus an ulp or two (entropy-image's property
/// tests); the sums then move by at most `Σ|q|·|Δl|` beside their own `f32`
/// rounding (test `pass_matches_the_scalar_sampler_within_the_lerp_bound`).
#[allow(clippy::needless_range_loop)] // rows index intervals, gradients and coordinates alike
fn pass(side: &RefSide, live: &Level, warp: &PlaneWarp, work: &mut Work, par: Par) {
    pass_with(side, live, warp, work, par, true);
}

/// [`pass`], with the lanes' sampler or (`lanes` false, the tests'
/// reference) the scalar [`FixedPointWalk::sample_row_or_nan`].
#[allow(clippy::needless_range_loop)] // rows index intervals, gradients and coordinates alike
fn pass_with(
    side: &RefSide,
    live: &Level,
    warp: &PlaneWarp,
    work: &mut Work,
    par: Par,
    use_lanes: bool,
) {
    let Work {
        intervals,
        chunks,
        scratch,
        samples,
        ..
    } = work;
    let intervals = &*intervals;
    let h = side.level.height();
    let w = side.level.width();
    // grown when short, never shrunk (only the intervals' samples are read)
    if samples.len() < w * h {
        samples.resize(w * h, 0.0);
    }
    let arch = pulp::Arch::new();
    // inside the live plane by construction of the intervals (the walk's
    // cell clamp never moves a point by more than its rounding)
    let view = live.view();
    let run = |scratch: &mut PassScratch,
               (c, (out, rows)): (usize, (&mut ChunkSums, &mut [f32]))| {
        let mut sums = ChunkSums::default();
        for i in c * CHUNK_ROWS..((c + 1) * CHUNK_ROWS).min(h) {
            let (j0, j1) = intervals[i];
            if j1 <= j0 {
                continue;
            }
            let row = i * w + j0..i * w + j1;
            let (ax, ay) = (warp.x0 + warp.xy * i as f64, warp.y0 + warp.yy * i as f64);
            let walk = FixedPointWalk::new(
                (ax + warp.xx * j0 as f64, ay + warp.yx * j0 as f64),
                (warp.xx, warp.yx),
            );
            let first = (i - c * CHUNK_ROWS) * w;
            let l_row = &mut rows[first + j0..first + j1];
            if !(use_lanes && walk.sample_row_lanes(&view, &mut scratch.corners, l_row)) {
                walk.sample_row_or_nan(&view, l_row);
            }
            // f32 within a row (at most a few thousand terms), f64 across rows
            let ([s_gx, s_gxx, s_gy, s_gyx, s_r], s_l, s_ll) = arch.dispatch(lanes::WeightedSums {
                inputs: [
                    &side.gx.data()[row.clone()],
                    &side.gx_x[row.clone()],
                    &side.gy.data()[row.clone()],
                    &side.gy_x[row.clone()],
                    &side.level.data()[row],
                ],
                l: l_row,
            });
            let y = side.cy[i];
            let (s_gx, s_gy) = (f64::from(s_gx), f64::from(s_gy));
            let b = &mut sums.b;
            b[0] += f64::from(s_gxx);
            b[1] += y * s_gx;
            b[2] += s_gx;
            b[3] += f64::from(s_gyx);
            b[4] += y * s_gy;
            b[5] += s_gy;
            b[6] += f64::from(s_r);
            b[7] += f64::from(s_l);
            sums.ll += f64::from(s_ll);
        }
        *out = sums;
    };
    match par {
        Par::Seq => chunks
            .iter_mut()
            .zip(samples.chunks_mut(CHUNK_ROWS * w))
            .enumerate()
            .for_each(|chunk| run(scratch, chunk)),
        Par::Rayon(_) => chunks
            .par_iter_mut()
            .zip(samples.par_chunks_mut(CHUNK_ROWS * w))
            .enumerate()
            .for_each_init(PassScratch::default, run),
    }
}

/// [`pass`] over the doubled-angle pair (`[re, im]`, the same warp and
/// intervals, those of `works[0]`): per row both channels sampled into
/// their samples along one walk
/// ([`FixedPointWalk::sample_planes_row_lanes`]: the positions and
/// fractions made once, each channel's bits those of
/// [`FixedPointWalk::sample_row_lanes`]), then in one dispatched kernel
/// ([`lanes::RemixedPairSums`]) turned by `−2θ` (`[cos, sin]` of `2θ`) as
/// [`remix_samples`] turns them and each channel's seven sums of the
/// turned row taken ([`lanes::WeightedSums`]), stored per row in
/// [`Work::row_sums`] (added up by [`row_sums_total`] in [`resum`]'s order).
#[allow(clippy::needless_range_loop)] // rows index intervals, gradients and coordinates alike
fn pass_remixed_pair(
    sides: [&RefSide; 2],
    lives: [&Level; 2],
    warp: &PlaneWarp,
    works: [&mut Work; 2],
    [cos, sin]: [f32; 2],
    par: Par,
) {
    let h = sides[0].level.height();
    let w = sides[0].level.width();
    let [work_re, work_im] = works;
    for work in [&mut *work_re, &mut *work_im] {
        // grown when short, never shrunk (only the intervals' samples are read)
        if work.samples.len() < w * h {
            work.samples.resize(w * h, 0.0);
        }
        work.row_sums.clear();
        work.row_sums.resize(h, ([0.0; lanes::N_WEIGHTS], 0.0, 0.0));
    }
    let intervals = &work_re.intervals[..];
    let arch = pulp::Arch::new();
    let views = lives.map(Level::view);
    fn weights(side: &RefSide, row: std::ops::Range<usize>) -> [&[f32]; lanes::N_WEIGHTS] {
        [
            &side.gx.data()[row.clone()],
            &side.gx_x[row.clone()],
            &side.gy.data()[row.clone()],
            &side.gy_x[row.clone()],
            &side.level.data()[row],
        ]
    }
    type ChunkOut<'b> = (
        (&'b mut [f32], &'b mut [RowSums]),
        (&'b mut [f32], &'b mut [RowSums]),
    );
    let run = |scratch: &mut PassScratch,
               (c, ((re_rows, re_sums), (im_rows, im_sums))): (usize, ChunkOut<'_>)| {
        for i in c * CHUNK_ROWS..((c + 1) * CHUNK_ROWS).min(h) {
            let (j0, j1) = intervals[i];
            if j1 <= j0 {
                continue;
            }
            let (ax, ay) = (warp.x0 + warp.xy * i as f64, warp.y0 + warp.yy * i as f64);
            let walk = FixedPointWalk::new(
                (ax + warp.xx * j0 as f64, ay + warp.yx * j0 as f64),
                (warp.xx, warp.yx),
            );
            let first = (i - c * CHUNK_ROWS) * w;
            let re_row = &mut re_rows[first + j0..first + j1];
            let im_row = &mut im_rows[first + j0..first + j1];
            // one walk for both channels: per channel the bits of
            // `sample_row_lanes`
            let sampled = walk.sample_planes_row_lanes(
                [&views[0], &views[1]],
                &mut scratch.corners,
                [&mut *re_row, &mut *im_row],
            );
            for ((view, l_row), ok) in views.iter().zip([&mut *re_row, &mut *im_row]).zip(sampled) {
                if !ok {
                    walk.sample_row_or_nan(view, l_row);
                }
            }
            let row = i * w + j0..i * w + j1;
            let k = i - c * CHUNK_ROWS;
            [re_sums[k], im_sums[k]] = arch.dispatch(lanes::RemixedPairSums {
                inputs: sides.map(|side| weights(side, row.clone())),
                rows: [re_row, im_row],
                turn: [cos, sin],
            });
        }
    };
    let Work {
        samples: re_samples,
        row_sums: re_row_sums,
        scratch,
        ..
    } = work_re;
    let Work {
        samples: im_samples,
        row_sums: im_row_sums,
        ..
    } = work_im;
    match par {
        Par::Seq => re_samples
            .chunks_mut(CHUNK_ROWS * w)
            .zip(re_row_sums.chunks_mut(CHUNK_ROWS))
            .zip(
                im_samples
                    .chunks_mut(CHUNK_ROWS * w)
                    .zip(im_row_sums.chunks_mut(CHUNK_ROWS)),
            )
            .enumerate()
            .for_each(|chunk| run(scratch, chunk)),
        Par::Rayon(_) => re_samples
            .par_chunks_mut(CHUNK_ROWS * w)
            .zip(re_row_sums.par_chunks_mut(CHUNK_ROWS))
            .zip(
                im_samples
                    .par_chunks_mut(CHUNK_ROWS * w)
                    .zip(im_row_sums.par_chunks_mut(CHUNK_ROWS)),
            )
            .enumerate()
            .for_each_init(PassScratch::default, run),
    }
}

/// Solve the `n × n` (n ≤ 8) symmetric positive definite system stored in
/// the top-left of an 8×8 array, by a Jacobi-scaled Cholesky on the stack.
#[allow(clippy::needless_range_loop)] // triangular index arithmetic
fn solve_small(normal: &[f64; 64], rhs: &[f64; 8], n: usize) -> Option<[f64; 8]> {
    let mut d = [0.0_f64; 8];
    for i in 0..n {
        let v = normal[i * 8 + i];
        if !(v > 0.0 && v.is_finite()) {
            return None;
        }
        d[i] = 1.0 / v.sqrt();
    }
    let mut l = [0.0_f64; 64];
    for i in 0..n {
        for j in 0..=i {
            let mut s = normal[i * 8 + j] * d[i] * d[j];
            for p in 0..j {
                s -= l[i * 8 + p] * l[j * 8 + p];
            }
            if i == j {
                if s.is_nan() || s <= SMALL_PIVOT {
                    return None;
                }
                l[i * 8 + i] = s.sqrt();
            } else {
                l[i * 8 + j] = s / l[j * 8 + j];
            }
        }
    }
    let mut z = [0.0_f64; 8];
    for i in 0..n {
        let mut s = rhs[i] * d[i];
        for p in 0..i {
            s -= l[i * 8 + p] * z[p];
        }
        z[i] = s / l[i * 8 + i];
    }
    let mut x = [0.0_f64; 8];
    for i in (0..n).rev() {
        let mut s = z[i];
        for p in i + 1..n {
            s -= l[p * 8 + i] * x[p];
        }
        x[i] = s / l[i * 8 + i];
    }
    for i in 0..n {
        x[i] *= d[i];
    }
    Some(x)
}

/// Smallest pivot of the scaled Cholesky (the scaled matrix has a unit
/// diagonal, so this is a condition bound of about 1e12).
const SMALL_PIVOT: f64 = 1e-12;

impl PlaneMotion for EccEstimator {
    fn estimate_planes(
        &self,
        reference: &Mapped,
        live: &Mapped,
        par: Par,
    ) -> Result<MotionEstimate, MotionError> {
        self.estimate(reference, live, par)
    }
}

/// Transform both images, estimate by ECC, assess: the aligner to put
/// behind `Box<dyn Aligner>`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EccAligner<T> {
    /// Identity, IEI, CEI or any plane transform.
    pub transform: T,
    /// The estimator.
    pub estimator: EccEstimator,
    /// Thresholds of the status.
    pub assess: AssessConfig,
}

impl<T: PlaneTransform> EccAligner<T> {
    /// As [`Aligner::align`], starting from `initial` (the global stage's or
    /// the navigation prior's estimate).
    ///
    /// # Errors
    /// Any error of the transform or the estimator.
    pub fn align_from(
        &self,
        reference: &entropy_image::Plane,
        live: &entropy_image::Plane,
        initial: &Affine,
        par: Par,
    ) -> Result<MotionEstimate, MotionError> {
        crate::aligners::check_images(reference, live)?;
        let (r, l) = crate::aligners::transform_pair(&self.transform, reference, live, par)?;
        self.estimator
            .estimate_assessed(&r, &l, initial, &self.assess, par)
    }
}

impl<T: PlaneTransform> Aligner for EccAligner<T> {
    fn align(
        &self,
        reference: &entropy_image::Plane,
        live: &entropy_image::Plane,
        par: Par,
    ) -> Result<MotionEstimate, MotionError> {
        EccAligner::align_from(self, reference, live, &Affine::identity(), par)
    }

    /// Starts from the prior (the identity without one).
    fn align_from(
        &self,
        reference: &entropy_image::Plane,
        live: &entropy_image::Plane,
        prior: Option<&Affine>,
        par: Par,
    ) -> Result<MotionEstimate, MotionError> {
        let start = prior.copied().unwrap_or_else(Affine::identity);
        EccAligner::align_from(self, reference, live, &start, par)
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // index arithmetic over parallel test vectors
mod tests {
    use entropy_image::{PixelMap, plane_from_vec};
    use proptest::prelude::*;

    use super::*;

    fn estimate_at(a: [f64; 6], covariance: [[f64; 6]; 6]) -> MotionEstimate {
        MotionEstimate {
            affine: Affine { a },
            covariance,
            n_points: 1,
            n_inliers: 1,
            rms: 0.0,
            model: ModelKind::Affine,
            status: Status::Ok,
            confidence: 1.0,
        }
    }

    /// `(p − a)ᵀ·C⁻¹·(p − a)`, `C⁻¹` by a naive Gauss–Jordan inverse.
    fn quadratic_form(p: &[f64; 6], a: &[f64; 6], c: &[[f64; 6]; 6]) -> f64 {
        let mut m: Vec<Vec<f64>> = (0..6)
            .map(|i| {
                (0..12)
                    .map(|j| {
                        if j < 6 {
                            c[i][j]
                        } else {
                            f64::from(u8::from(j - 6 == i))
                        }
                    })
                    .collect()
            })
            .collect();
        for col in 0..6 {
            let pivot = (col..6)
                .max_by(|&x, &y| m[x][col].abs().total_cmp(&m[y][col].abs()))
                .unwrap_or(col);
            m.swap(col, pivot);
            let d = m[col][col];
            for v in &mut m[col] {
                *v /= d;
            }
            for r in 0..6 {
                if r != col {
                    let f = m[r][col];
                    let pivot_row = m[col].clone();
                    for (v, pv) in m[r].iter_mut().zip(pivot_row) {
                        *v -= f * pv;
                    }
                }
            }
        }
        let d: Vec<f64> = (0..6).map(|i| p[i] - a[i]).collect();
        (0..6)
            .map(|i| (0..6).map(|j| d[i] * m[i][6 + j] * d[j]).sum::<f64>())
            .sum()
    }

    proptest! {
        /// The weighted nearest similarity is a similarity, and no
        /// similarity near it is closer to the affine in the metric of
        /// the affine's covariance (against a naive inverse).
        #[test]
        fn the_weighted_similarity_minimises_the_fit_metric(
            a in proptest::array::uniform6(-2.0f64..2.0),
            factor in proptest::collection::vec(-1.0f64..1.0, 36),
            step in proptest::array::uniform4(-1e-3f64..1e-3),
        ) {
            // a positive definite covariance F·Fᵀ + 0.1·I
            let c: [[f64; 6]; 6] = std::array::from_fn(|i| {
                std::array::from_fn(|j| {
                    (0..6).map(|k| factor[i * 6 + k] * factor[j * 6 + k]).sum::<f64>()
                        + if i == j { 0.1 } else { 0.0 }
                })
            });
            let estimate = estimate_at(a, c);
            let w = weighted_similarity(&estimate, &c).unwrap();
            let p = w.affine.a;
            prop_assert!(p[0] == p[4] && p[1] == -p[3]);
            prop_assert_eq!(w.model, ModelKind::Similarity);
            let best = quadratic_form(&p, &a, &c);
            let q = [p[0] + step[0], p[1] - step[1], p[2] + step[2], p[3] + step[1], p[4] + step[0], p[5] + step[3]];
            prop_assert!(quadratic_form(&q, &a, &c) >= best - 1e-9 * (1.0 + best));
        }
    }

    /// With an isotropic covariance the fit's metric is the plain one: the
    /// weighted similarity is the orthogonal projection.
    #[test]
    fn an_isotropic_metric_gives_the_plain_projection() {
        let c: [[f64; 6]; 6] =
            std::array::from_fn(|i| std::array::from_fn(|j| if i == j { 0.04 } else { 0.0 }));
        let estimate = estimate_at([0.03, -0.2, 1.5, 0.1, -0.01, -2.5], c);
        let w = weighted_similarity(&estimate, &c).unwrap();
        let plain = nearest_similarity(estimate);
        for (x, y) in w.affine.a.iter().zip(plain.affine.a) {
            assert!(
                (x - y).abs() < 1e-12,
                "{:?} vs {:?}",
                w.affine.a,
                plain.affine.a
            );
        }
        for (row, plain_row) in w.covariance.iter().zip(plain.covariance) {
            for (x, y) in row.iter().zip(plain_row) {
                assert!((x - y).abs() < 1e-12);
            }
        }
    }

    /// A smooth texture of `n × n` samples, shifted by `phase`.
    fn level(n: usize, phase: f32) -> Level {
        let data = (0..n * n)
            .map(|k| {
                let (x, y) = ((k % n) as f32, (k / n) as f32);
                (0.31 * x + phase).sin() * (0.17 * y - 0.4 * phase).cos()
                    + 0.5 * (0.05 * (x + 2.0 * y) + phase).sin()
            })
            .collect();
        let side = u32::try_from(n).unwrap_or(u32::MAX);
        let plane =
            plane_from_vec(side, side, data).unwrap_or_else(|_| entropy_image::Plane::new(1, 1));
        let map = PixelMap::identity(side, side);
        Level::from_mapped(&Mapped { plane, map }, 0)
    }

    /// An `n × n` texture plane (the phase shifts it), for whole estimates.
    fn texture(n: u32, phase: f32) -> entropy_image::Plane {
        let data = (0..n * n)
            .map(|k| {
                let (x, y) = ((k % n) as f32, (k / n) as f32);
                (0.21 * x + phase).sin() * (0.13 * y - 0.3 * phase).cos()
                    + 0.4 * (0.07 * (x - 1.5 * y) + 0.5 * phase).sin()
            })
            .collect();
        plane_from_vec(n, n, data).unwrap_or_else(|_| entropy_image::Plane::new(n, n))
    }

    /// The estimate's numbers as bits (or the error's text), to compare
    /// whole estimates exactly.
    fn bits(result: &Result<MotionEstimate, MotionError>) -> String {
        match result {
            Ok(e) => format!(
                "{:?} {:?} {:?} {} {} {:?}",
                e.affine.a.map(f64::to_bits),
                e.covariance.map(|row| row.map(f64::to_bits)),
                e.status,
                e.rms.to_bits(),
                e.confidence.to_bits(),
                (e.n_points, e.n_inliers)
            ),
            Err(error) => format!("error: {error}"),
        }
    }

    /// The per-thread workspace keeps only storage: estimates of different
    /// sizes, levels and models in turn on one thread give, bit for bit,
    /// what each gives on a thread of its own (a fresh workspace), and the
    /// raw-image entry what the `Identity` planes give.
    #[test]
    fn reused_workspace_and_raw_images_give_the_fresh_estimates() {
        let assess = AssessConfig::default();
        let start = Affine::from_similarity(1.01, 0.02, 1.5, -1.0);
        // (side, reference phase, live phase, config): same-sized pairs of
        // other content in turn (as the default aligner's two estimates),
        // other sizes, levels and models
        let one_level = EccConfig {
            levels: 1,
            ..EccConfig::defaults()
        };
        let similarity = EccConfig {
            model: EccModel::Similarity,
            cluster_px: 0,
            ..EccConfig::defaults()
        };
        let cases: Vec<(u32, f32, f32, EccConfig)> = vec![
            (96, 0.0, 0.4, EccConfig::defaults()),
            (96, 1.0, 1.3, one_level),
            (96, 2.0, 2.2, one_level),
            (64, 0.0, 0.3, EccConfig::defaults()),
            (80, 0.5, 0.7, similarity),
            (96, 0.0, 0.4, EccConfig::defaults()),
        ];
        let run = move |n: u32, reference_phase: f32, phase: f32, config: EccConfig| {
            let (reference, live) = (texture(n, reference_phase), texture(n, phase));
            let estimator = EccEstimator::new(config);
            let planes = crate::aligners::transform_pair(
                &entropy_image::Identity,
                &reference,
                &live,
                Par::Seq,
            );
            let Ok((r, l)) = planes else {
                return ("no planes".to_string(), String::new());
            };
            let mapped = estimator.estimate_assessed(&r, &l, &start, &assess, Par::Seq);
            let raw = estimator
                .estimate_assessed_raw(&reference, &live, &start, &assess, Par::Seq)
                .and_then(|inner| inner);
            (bits(&mapped), bits(&raw))
        };
        let in_turn: Vec<_> = cases.iter().map(|&(n, q, p, c)| run(n, q, p, c)).collect();
        for (k, &(n, q, p, c)) in cases.iter().enumerate() {
            let fresh = std::thread::spawn(move || run(n, q, p, c))
                .join()
                .unwrap_or_default();
            assert!(fresh.0.starts_with('['), "case {k}: {}", fresh.0);
            assert_eq!(in_turn[k].0, fresh.0, "case {k}: reused vs fresh workspace");
            assert_eq!(
                in_turn[k].1, fresh.0,
                "case {k}: raw images vs Identity planes"
            );
        }
        assert_eq!(in_turn[0], in_turn[5]);
    }

    proptest! {
        /// The pass with the lanes' sampler against the scalar sampler
        /// (`sample_row_or_nan`, the pass before the lanes): every sum within
        /// `2⁻¹⁶·Σ|q|·max|L|` (the lerp bound `2⁻²⁰·max|L|` per sample plus
        /// both sides' `f32` roundings, generously), and the lanes' pass the
        /// same bit for bit sequential and parallel.
        #[test]
        fn pass_matches_the_scalar_sampler_within_the_lerp_bound(
            n in 8_usize..80,
            phase in 0.0_f32..6.0,
            (scale, angle, tx, ty) in (0.9..1.1, -0.2..0.2, -6.0..6.0, -6.0..6.0),
        ) {
            let reference = level(n, 0.0);
            let live = level(n, phase);
            let centre = reference.map().source_centre();
            let side = RefSide::new(reference, centre, 0);
            let affine = Affine::from_similarity(scale, angle, tx, ty);
            let warp = PlaneWarp::new(&affine, side.level.map(), live.map(), centre);
            let h = side.level.height();
            let w = side.level.width();
            let run = |use_lanes: bool, par: Par| {
                let mut work = Work::new(h);
                fill_intervals(&side, &live, &warp, &mut work.intervals);
                pass_with(&side, &live, &warp, &mut work, par, use_lanes);
                (work.chunks, work.intervals)
            };
            let (lanes, intervals) = run(true, Par::Seq);
            let (scalar, _) = run(false, Par::Seq);
            let (parallel, _) = run(true, Par::Rayon(2));
            let max_l = live.data().iter().fold(0.0_f32, |m, v| m.max(v.abs()));
            // Σ|q| per quantity over the overlap
            let mut weight = [0.0_f64; 9];
            for (i, &(j0, j1)) in intervals.iter().enumerate() {
                let y = side.cy[i].abs();
                for j in j0..j1 {
                    let k = i * w + j;
                    let (gx, gy) = (f64::from(side.gx.data()[k].abs()), f64::from(side.gy.data()[k].abs()));
                    let terms = [
                        f64::from(side.gx_x[k].abs()), y * gx, gx,
                        f64::from(side.gy_x[k].abs()), y * gy, gy,
                        f64::from(side.level.data()[k].abs()), 1.0, 2.0 * f64::from(max_l),
                    ];
                    for (s, t) in weight.iter_mut().zip(terms) {
                        *s += t;
                    }
                }
            }
            let total = |chunks: &[ChunkSums]| {
                let mut t = [0.0_f64; 9];
                for c in chunks {
                    for (s, v) in t.iter_mut().zip(c.b.iter().chain([&c.ll])) {
                        *s += v;
                    }
                }
                t
            };
            let (got, want) = (total(&lanes), total(&scalar));
            for q in 0..9 {
                let bound = 2f64.powi(-16) * weight[q] * f64::from(max_l) + 1e-30;
                prop_assert!(
                    (got[q] - want[q]).abs() <= bound,
                    "sum {q}: {} vs {} (bound {bound})", got[q], want[q]
                );
            }
            for (a, b) in lanes.iter().zip(&parallel) {
                prop_assert_eq!(a.b.map(f64::to_bits), b.b.map(f64::to_bits));
                prop_assert_eq!(a.ll.to_bits(), b.ll.to_bits());
            }
        }
    }

    proptest! {
        /// [`ClusterRow`] on the dispatched instruction set and on pulp's
        /// portable one, against the loop one term at a time (NaN samples
        /// among the live ones), bit for bit.
        #[test]
        fn cluster_rows_are_the_same_on_every_instruction_set(
            rows in (0_usize..200).prop_flat_map(|n| {
                proptest::collection::vec(proptest::collection::vec(-4.0_f32..4.0, n), 14)
            }),
            c in proptest::array::uniform6(-2.0_f32..2.0),
            y32 in -50.0_f32..50.0,
            nan_every in 2_usize..40,
        ) {
            let mut l = rows[0].clone();
            for v in l.iter_mut().step_by(nan_every) {
                *v = f32::NAN;
            }
            let inputs: [&[f32]; 6] = [&l, &rows[1], &rows[2], &rows[3], &rows[4], &rows[5]];
            let start: Vec<Vec<f32>> = rows[6..].to_vec();
            let mut want = start.clone();
            for k in 0..l.len() {
                let [l, u, ux, v, vx, rv] = inputs.map(|q| q[k]);
                let value = l - (c[0] * ux + c[1] * u + c[2] * vx + c[3] * v + c[4] * rv + c[5]);
                let e = if value.is_nan() { 0.0 } else { value };
                let products = [e * ux, e * u * y32, e * u, e * vx, e * v * y32, e * v, e * rv, e];
                for (band, p) in want.iter_mut().zip(products) {
                    band[k] += p;
                }
            }
            let bits = |b: &[Vec<f32>]| b.iter().map(|r| r.iter().map(|v| v.to_bits()).collect::<Vec<_>>()).collect::<Vec<_>>();
            for portable in [false, true] {
                let mut got = start.clone();
                let [b0, b1, b2, b3, b4, b5, b6, b7] = &mut got[..] else {
                    unreachable!("eight bands")
                };
                let row = ClusterRow {
                    inputs,
                    c,
                    y32,
                    bands: [b0, b1, b2, b3, b4, b5, b6, b7].map(|b| &mut b[..]),
                };
                if portable {
                    pulp::WithSimd::with_simd(row, pulp::Scalar::new());
                } else {
                    pulp::Arch::new().dispatch(row);
                }
                prop_assert_eq!(bits(&got), bits(&want));
            }
        }
    }

    proptest! {
        /// The remixed pair in one pass ([`evaluate_remixed_pair`]) against
        /// evaluating each channel, turning the stored samples and
        /// re-summing them: the same systems and samples, bit for bit,
        /// whichever channel is the real one, sequential or parallel.
        #[test]
        fn fused_remix_equals_the_separate_remix_bit_for_bit(
            n in 8_usize..70,
            phase in 0.0_f32..6.0,
            (scale, angle, tx, ty) in (0.9..1.1, -0.4..0.4, -6.0..6.0, -6.0..6.0),
            swap in any::<bool>(),
            parallel in any::<bool>(),
            model in prop_oneof![Just(EccModel::Affine), Just(EccModel::Similarity)],
        ) {
            let references = [level(n, 0.0), level(n, 1.3)];
            let lives = [level(n, phase), level(n, phase + 1.3)];
            let centre = references[0].map().source_centre();
            let sides = references.map(|r| RefSide::new(r, centre, 0));
            let affine = Affine::from_similarity(scale, angle, tx, ty);
            let (sin, cos) = (2.0 * rotation_angle(&affine)).sin_cos();
            let turn = [cos as f32, sin as f32];
            let pair = if swap { [1, 0] } else { [0, 1] };
            let par = if parallel { Par::Rayon(2) } else { Par::Seq };
            let h = sides[0].level.height();
            let mut works = [Work::new(h), Work::new(h), Work::new(h), Work::new(h)];
            let mut kept = [Vec::new(), Vec::new(), Vec::new(), Vec::new()];
            let [w0, w1, w2, w3] = &mut works;
            let [k0, k1, k2, k3] = &mut kept;
            let chan = |c: usize, work, last_samples| ChanLevel {
                side: &sides[c],
                live: &lives[c],
                work,
                last_samples,
            };
            let mut fused_chans = [chan(0, w0, k0), chan(1, w1, k1)];
            let fused = evaluate_remixed_pair(&mut fused_chans, pair, &affine, model, turn, par);
            let [mut s0, mut s1] = [chan(0, w2, k2), chan(1, w3, k3)];
            // both in the pair's order: [real, imaginary]
            let separate = if swap {
                evaluate_remixed_pair_separately(&mut s1, &mut s0, &affine, model, turn, Par::Seq)
            } else {
                evaluate_remixed_pair_separately(&mut s0, &mut s1, &affine, model, turn, Par::Seq)
            };
            for (f, e) in fused.iter().zip(&separate) {
                prop_assert_eq!(f.normal.map(f64::to_bits), e.normal.map(f64::to_bits));
                prop_assert_eq!(f.rhs.map(f64::to_bits), e.rhs.map(f64::to_bits));
                prop_assert_eq!(f.ll.to_bits(), e.ll.to_bits());
                prop_assert_eq!(f.n, e.n);
                prop_assert_eq!(f.gradient_energy.to_bits(), e.gradient_energy.to_bits());
            }
            let w = sides[0].level.width();
            for (a, b) in [(&fused_chans[0], &s0), (&fused_chans[1], &s1)] {
                prop_assert_eq!(&a.work.intervals, &b.work.intervals);
                for (i, &(j0, j1)) in a.work.intervals.iter().enumerate() {
                    for j in j0..j1 {
                        prop_assert_eq!(a.work.samples[i * w + j].to_bits(), b.work.samples[i * w + j].to_bits());
                    }
                }
            }
        }
    }
}
