//! Honest output: the one assessment every aligner runs after estimating,
//! which sets [`MotionEstimate::status`] and [`MotionEstimate::confidence`].
//!
//! Measured on the pair of planes the aligner estimated from (reference `R`,
//! live `L`, both through their [`PixelMap`](entropy_image::PixelMap)s):
//!
//! - **correlation**: the zero-mean normalised cross-correlation
//!   `ρ = Σ(R − R̄)(L∘A − L̄) / sqrt(Σ(R − R̄)² · Σ(L∘A − L̄)²)` over the
//!   reference pixels whose warp lands inside the live plane; `|ρ|` is the
//!   confidence (a contrast inversion gives `ρ ≈ −1` and is as good as `+1`);
//! - **overlap**: the fraction of reference pixels whose warp lands inside;
//! - **corner standard deviation**: the largest over the four image corners of
//!   `sqrt(φᵀC_u φ + φᵀC_v φ)`, `φ = (x, y, 1)`, with `C_u`, `C_v` the 3×3
//!   blocks of the estimate's covariance: how far the estimate could be off
//!   by its own Gauss–Newton system (ill-conditioning, or a flat criterion);
//! - **plausibility**: the similarity scale and the anisotropy (ratio of the
//!   singular values of `M = I + [[a1, a2], [a4, a5]]`).
//!
//! The thresholds are named fields of [`AssessConfig`]; their defaults were
//! chosen on the real-imagery cases of `cargo xtask align-real` (24 per
//! column): `|ρ| ≥ 0.3` flags every failure of identity/ECC that a lower
//! bound would miss (0.25 lets 3 through) at the cost of 5 false alarms in
//! 20 good cross-band cases on the gradient-magnitude plane; the corner
//! standard deviation bound 0.5 px (classic covariance; 0.75 px for ECC's
//! cluster-robust one, [`AssessConfig::for_ecc`]) is above every good ECC
//! estimate there.
//! **Known gap**: on smooth planes (IEI, CEI) wrong local optima keep a high
//! `ρ` and a small covariance (the residuals are spatially correlated, so
//! `σ²·N⁻¹` is optimistic) and pass; see `target/align-real/real.csv`. ECC
//! reports a cluster-robust covariance by default, which accounts for that
//! correlation (`crate::ecc`, section Covariance); the direct and flow-fit
//! estimators keep the classic one.

use entropy_image::Mapped;
use entropy_image::sample::PlaneView;

use crate::direct::warp::PlaneWarp;
use crate::{Affine, MotionEstimate};

/// Whether an estimate can be used.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum Status {
    /// Passed every check.
    Ok,
    /// Failed a check; the estimate is still reported, not to be trusted.
    Unreliable(Unreliable),
}

impl Status {
    /// `true` for [`Status::Ok`].
    #[must_use]
    pub fn is_ok(&self) -> bool {
        matches!(self, Status::Ok)
    }
}

/// Why an estimate is unreliable.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum Unreliable {
    /// The iteration stopped at its limit with a step still above tolerance.
    NotConverged {
        /// Iterations run at the finest level.
        iterations: usize,
        /// The last step, source pixels at the image corners.
        last_step_px: f64,
    },
    /// The planes do not correlate at the estimate.
    LowCorrelation {
        /// `ρ` at the estimate.
        zncc: f64,
        /// Smallest `|ρ|` accepted (or `ρ` when inversion is not allowed).
        min: f64,
    },
    /// The estimate's own uncertainty is too large.
    IllConditioned {
        /// Largest corner standard deviation, source pixels.
        corner_std_px: f64,
        /// Largest accepted.
        max: f64,
    },
    /// Too few reference pixels land inside the live image.
    TooLittleOverlap {
        /// Fraction of reference pixels inside.
        fraction: f64,
        /// Smallest accepted.
        min: f64,
    },
    /// A scale or shear no camera motion produces.
    ImplausibleWarp {
        /// `"scale"` or `"anisotropy"`.
        what: &'static str,
        /// The value found.
        value: f64,
    },
}

impl std::fmt::Display for Unreliable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NotConverged {
                iterations,
                last_step_px,
            } => write!(
                f,
                "not converged: last step {last_step_px:.3} px after {iterations} iterations"
            ),
            Self::LowCorrelation { zncc, min } => {
                write!(f, "low correlation: zncc {zncc:.3}, need |zncc| >= {min}")
            }
            Self::IllConditioned { corner_std_px, max } => write!(
                f,
                "ill-conditioned: corner standard deviation {corner_std_px:.3} px exceeds {max} px"
            ),
            Self::TooLittleOverlap { fraction, min } => write!(
                f,
                "left the image: overlap {fraction:.3} of the reference, need {min}"
            ),
            Self::ImplausibleWarp { what, value } => {
                write!(f, "implausible warp: {what} {value:.4}")
            }
        }
    }
}

/// The measurements of an estimate (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Assessment {
    /// `ρ` over the overlap (NaN when the overlap is empty or flat).
    pub zncc: f64,
    /// Fraction of reference plane pixels whose warp lands inside the live plane.
    pub overlap: f64,
    /// Largest corner standard deviation from the covariance, source pixels.
    pub corner_std_px: f64,
    /// Similarity scale `|((2 + a1 + a5)/2, (a4 − a2)/2)|`.
    pub scale: f64,
    /// Ratio of the larger to the smaller singular value of `M`.
    pub anisotropy: f64,
}

/// Thresholds of the assessment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AssessConfig {
    /// Smallest `|ρ|` accepted.
    pub min_abs_zncc: f64,
    /// Smallest overlap fraction accepted.
    pub min_overlap: f64,
    /// Largest corner standard deviation accepted, source pixels, of the
    /// covariance the estimator reports.
    pub max_corner_std_px: f64,
    /// Largest corner standard deviation of the **classic** covariance
    /// `σ²·(XᵀX)⁻¹` accepted, for an estimator that reports another one
    /// (ECC's cluster-robust covariance checks both); ignored by the others,
    /// whose reported covariance is the classic one.
    pub max_classic_corner_std_px: f64,
    /// Accepted similarity scale range (a camera's altitude change between
    /// map and view).
    pub scale_range: (f64, f64),
    /// Largest singular-value ratio of `M` accepted (a nadir camera sees a
    /// similarity; a little shear from terrain and lens is tolerated).
    pub max_anisotropy: f64,
}

/// Default [`AssessConfig::min_abs_zncc`].
pub const DEFAULT_MIN_ABS_ZNCC: f64 = 0.3;
/// Default [`AssessConfig::min_overlap`].
pub const DEFAULT_MIN_OVERLAP: f64 = 0.5;
/// Default [`AssessConfig::max_corner_std_px`] for an estimator with the
/// classic covariance `σ²·(XᵀX)⁻¹` (the direct and flow-fit estimators).
pub const DEFAULT_MAX_CORNER_STD_PX: f64 = 0.5;
/// [`AssessConfig::max_corner_std_px`] of [`AssessConfig::for_ecc`] when
/// ECC reports its cluster-robust covariance (larger than the classic one
/// by 1.5–2× on real pairs, `crate::ecc` module docs), beside
/// [`AssessConfig::max_classic_corner_std_px`] = 0.5 px on the classic one,
/// so an estimate passes only when both are small. Measured: the clustered
/// bound alone at 0.75 px (`cargo xtask reproduce` at `dda1299`, before the
/// classic bound) let the Olinda NIR → red flight accept 0.34 wrong steps
/// per run (`real-olinda-nir-red-default`: 74.66 unreliable steps of 75,
/// worst Y 450 m) that the classic bound flags; with this constant at
/// 0.5 px alone (a temporary change) it flagged 70 of 75 steps of the
/// Landsat 7 → 8 flight (32 px camera) and 3 more good cross-resolution
/// cases of `align-real`. Both bounds together keep every Olinda step
/// flagged, the Landsat 7 → 8 flight at 26 of 75, and flag the one
/// cross-resolution failure (2.2 px, clustered σ 0.80 px, classic
/// 0.28 px) that the classic bound alone passed.
pub const DEFAULT_MAX_CORNER_STD_CLUSTERED_PX: f64 = 0.75;
/// Default [`AssessConfig::scale_range`].
pub const DEFAULT_SCALE_RANGE: (f64, f64) = (0.5, 2.0);
/// Default [`AssessConfig::max_anisotropy`].
pub const DEFAULT_MAX_ANISOTROPY: f64 = 1.15;

impl AssessConfig {
    /// The defaults ([`DEFAULT_MIN_ABS_ZNCC`] …), calibrated as the module
    /// docs say.
    #[must_use]
    pub fn defaults() -> Self {
        Self {
            min_abs_zncc: DEFAULT_MIN_ABS_ZNCC,
            min_overlap: DEFAULT_MIN_OVERLAP,
            max_corner_std_px: DEFAULT_MAX_CORNER_STD_PX,
            max_classic_corner_std_px: DEFAULT_MAX_CORNER_STD_PX,
            scale_range: DEFAULT_SCALE_RANGE,
            max_anisotropy: DEFAULT_MAX_ANISOTROPY,
        }
    }

    /// The defaults for the ECC estimator of `config`: the corner bound
    /// [`DEFAULT_MAX_CORNER_STD_CLUSTERED_PX`] when it reports the
    /// cluster-robust covariance (`cluster_px > 0`), else
    /// [`DEFAULT_MAX_CORNER_STD_PX`].
    #[must_use]
    pub fn for_ecc(config: &crate::EccConfig) -> Self {
        Self {
            max_corner_std_px: if config.cluster_px > 0 {
                DEFAULT_MAX_CORNER_STD_CLUSTERED_PX
            } else {
                DEFAULT_MAX_CORNER_STD_PX
            },
            ..Self::defaults()
        }
    }

    /// The first check `assessment` fails, in the order overlap,
    /// plausibility, correlation, conditioning; [`Status::Ok`] if none.
    #[must_use]
    pub fn judge(&self, a: &Assessment) -> Status {
        let bad = if a.overlap.is_nan() || a.overlap < self.min_overlap {
            Some(Unreliable::TooLittleOverlap {
                fraction: a.overlap,
                min: self.min_overlap,
            })
        } else if a.scale.is_nan() || !(self.scale_range.0..=self.scale_range.1).contains(&a.scale)
        {
            Some(Unreliable::ImplausibleWarp {
                what: "scale",
                value: a.scale,
            })
        } else if a.anisotropy.is_nan() || a.anisotropy > self.max_anisotropy {
            Some(Unreliable::ImplausibleWarp {
                what: "anisotropy",
                value: a.anisotropy,
            })
        } else if a.zncc.is_nan() || a.zncc.abs() < self.min_abs_zncc {
            Some(Unreliable::LowCorrelation {
                zncc: a.zncc,
                min: self.min_abs_zncc,
            })
        } else if a.corner_std_px.is_nan() || a.corner_std_px > self.max_corner_std_px {
            Some(Unreliable::IllConditioned {
                corner_std_px: a.corner_std_px,
                max: self.max_corner_std_px,
            })
        } else {
            None
        };
        bad.map_or(Status::Ok, Status::Unreliable)
    }
}

impl Default for AssessConfig {
    fn default() -> Self {
        Self::defaults()
    }
}

/// Measure `estimate` on the planes it came from (same size and map; see the
/// module docs). Costs one bilinear pass over the reference plane (a quarter
/// of one on planes of at least [`ZNCC_FULL_BELOW_PIXELS`]).
#[must_use]
pub fn assess_planes(reference: &Mapped, live: &Mapped, estimate: &MotionEstimate) -> Assessment {
    let (zncc, overlap) = zncc_overlap(reference, live, &estimate.affine);
    let [w, h] = reference.map.source_size;
    let (half_w, half_h) = (f64::from(w) / 2.0, f64::from(h) / 2.0);
    Assessment {
        zncc,
        overlap,
        corner_std_px: corner_std(&estimate.covariance, half_w, half_h),
        scale: estimate.affine.similarity_scale(),
        anisotropy: anisotropy(&estimate.affine),
    }
}

/// Run the assessment and write its verdict into the estimate: the status
/// becomes the first failed check (an `Unreliable` status the estimator set
/// itself is kept), the confidence `|ρ|` (0 when undefined).
#[must_use]
pub fn assess_estimate(
    mut estimate: MotionEstimate,
    reference: &Mapped,
    live: &Mapped,
    config: &AssessConfig,
) -> MotionEstimate {
    let assessment = assess_planes(reference, live, &estimate);
    if estimate.status.is_ok() {
        estimate.status = config.judge(&assessment);
    }
    estimate.confidence = if assessment.zncc.is_finite() {
        assessment.zncc.abs().min(1.0)
    } else {
        0.0
    };
    estimate
}

/// [`assess_estimate`] with the correlation and overlap already measured
/// (by an estimator whose last pass was over the same planes).
pub(crate) fn assess_measured(
    mut estimate: MotionEstimate,
    zncc: f64,
    overlap: f64,
    source_size: [u32; 2],
    config: &AssessConfig,
) -> MotionEstimate {
    let (half_w, half_h) = (
        f64::from(source_size[0]) / 2.0,
        f64::from(source_size[1]) / 2.0,
    );
    let assessment = Assessment {
        zncc,
        overlap,
        corner_std_px: corner_std(&estimate.covariance, half_w, half_h),
        scale: estimate.affine.similarity_scale(),
        anisotropy: anisotropy(&estimate.affine),
    };
    if estimate.status.is_ok() {
        estimate.status = config.judge(&assessment);
    }
    estimate.confidence = if zncc.is_finite() {
        zncc.abs().min(1.0)
    } else {
        0.0
    };
    estimate
}

/// Planes with fewer pixels than this are measured at every pixel; larger
/// ones on every [`ZNCC_STRIDE`]-th row and column.
pub const ZNCC_FULL_BELOW_PIXELS: usize = 128 * 128;
/// Row and column stride of the correlation on a large plane: `ρ` from a
/// quarter of the pixels (still ≥ 4096 of them) differs from the full `ρ` by
/// far less than the margins of the thresholds (measured on the real cases
/// of `cargo xtask align-real`, see the module docs), at a quarter of the
/// cost. The overlap is counted exactly, on every row.
pub const ZNCC_STRIDE: usize = 2;

/// `ρ` and the overlap fraction of `reference` against `live` warped by
/// `affine` (`ρ` on a [`ZNCC_STRIDE`] grid for planes of at least
/// [`ZNCC_FULL_BELOW_PIXELS`]).
pub(crate) fn zncc_overlap(reference: &Mapped, live: &Mapped, affine: &Affine) -> (f64, f64) {
    let (w, h) = (
        reference.plane.width() as usize,
        reference.plane.height() as usize,
    );
    let (lw, lh) = (live.plane.width() as usize, live.plane.height() as usize);
    if w == 0 || h == 0 || lw < 2 || lh < 2 {
        return (f64::NAN, 0.0);
    }
    let Some(view) = PlaneView::of_plane(&live.plane) else {
        return (f64::NAN, 0.0);
    };
    let stride = if w * h < ZNCC_FULL_BELOW_PIXELS {
        1
    } else {
        ZNCC_STRIDE
    };
    let centre = reference.map.source_centre();
    let warp = PlaneWarp::new(affine, &reference.map, &live.map, centre);
    let r = reference.plane.as_raw();
    let mut s = [0.0_f64; 5];
    let (mut n, mut sampled) = (0usize, 0usize);
    let mut lives: Vec<f32> = Vec::new();
    for i in 0..h {
        let (j0, j1) = warp.row_interval(i, (0, w - 1), (lw, lh));
        n += j1.saturating_sub(j0);
        if i % stride != 0 || j1 <= j0 {
            continue;
        }
        let (ax, ay) = (warp.x0 + warp.xy * i as f64, warp.y0 + warp.yy * i as f64);
        // a fixed column grid (multiples of the stride), whatever the interval
        let first = j0.div_ceil(stride) * stride;
        let columns = (first..j1).step_by(stride);
        // the row's live samples in one pass (in lanes), then the sums in
        // column order, as point by point
        lives.resize(columns.len(), 0.0);
        view.bilinear_clamped_line((ax, ay), (warp.xx, warp.yx), first, stride, &mut lives);
        for (j, &live) in columns.zip(lives.iter()) {
            let lv = f64::from(live);
            let rv = f64::from(r[i * w + j]);
            s[0] += rv;
            s[1] += rv * rv;
            s[2] += lv;
            s[3] += lv * lv;
            s[4] += rv * lv;
            sampled += 1;
        }
    }
    (zncc_from_sums(&s, sampled), n as f64 / (w * h) as f64)
}

/// `ρ` from `[ΣR, ΣR², ΣL, ΣL², ΣRL]` over `n` pixels.
pub(crate) fn zncc_from_sums(s: &[f64; 5], n: usize) -> f64 {
    if n < 2 {
        return f64::NAN;
    }
    let nf = n as f64;
    let var_r = s[1] - s[0] * s[0] / nf;
    let var_l = s[3] - s[2] * s[2] / nf;
    let cov = s[4] - s[0] * s[2] / nf;
    let denominator = (var_r * var_l).sqrt();
    if denominator > 0.0 {
        (cov / denominator).clamp(-1.0, 1.0)
    } else {
        f64::NAN
    }
}

/// Largest corner standard deviation of the flow under `covariance` (of
/// `a1..a6`, centred pixel coordinates) over the corners `(±half_w,
/// ±half_h)`: `max sqrt(φᵀC_uφ + φᵀC_vφ)`, `φ = (x, y, 1)` — the figure
/// [`Assessment::corner_std_px`] holds and the status bounds.
///
/// ```
/// // a translation-only uncertainty of 0.1 px per axis
/// let mut c = [[0.0; 6]; 6];
/// c[2][2] = 0.01;
/// c[5][5] = 0.01;
/// let sigma = motion_model::corner_std(&c, 64.0, 64.0);
/// assert!((sigma - 0.02_f64.sqrt()).abs() < 1e-12);
/// ```
#[must_use]
pub fn corner_std(covariance: &[[f64; 6]; 6], half_w: f64, half_h: f64) -> f64 {
    let mut worst = 0.0_f64;
    for (x, y) in [
        (-half_w, -half_h),
        (half_w, -half_h),
        (-half_w, half_h),
        (half_w, half_h),
    ] {
        let phi = [x, y, 1.0];
        let mut var = 0.0;
        for base in [0, 3] {
            for (p, fp) in phi.iter().enumerate() {
                for (q, fq) in phi.iter().enumerate() {
                    var += fp * fq * covariance[base + p][base + q];
                }
            }
        }
        worst = worst.max(var.max(0.0).sqrt());
    }
    worst
}

/// Ratio of the singular values of `M`.
fn anisotropy(affine: &Affine) -> f64 {
    let (m, _) = affine.matrix();
    // singular values of a 2×2 from the similarity and anti-similarity parts
    let e = (m[0][0] + m[1][1]) / 2.0;
    let f = (m[0][0] - m[1][1]) / 2.0;
    let g = (m[1][0] + m[0][1]) / 2.0;
    let hh = (m[1][0] - m[0][1]) / 2.0;
    let q = e.hypot(hh);
    let r = f.hypot(g);
    let (s1, s2) = (q + r, (q - r).abs());
    if s2 > 0.0 { s1 / s2 } else { f64::INFINITY }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use entropy_image::{Identity, Par, Plane, PlaneTransform};

    use super::*;

    fn texture(n: u32, dx: f64) -> Plane {
        Plane::from_fn(n, n, |x, y| {
            let (u, v) = (f64::from(x) - dx, f64::from(y));
            [(0.5 + 0.2 * (0.21 * u + 0.07 * v).sin() + 0.1 * (0.05 * u - 0.3 * v).cos()) as f32]
                .into()
        })
    }

    /// On a plane large enough to be subsampled, `ρ` at the truth is still
    /// ≈ 1 and far from it low, and the overlap is counted on every row.
    #[test]
    fn subsampled_correlation_keeps_its_power_and_the_overlap_is_exact() {
        let n = 256;
        let shift = 10.0;
        let r = Identity.apply(&texture(n, 0.0), Par::Seq).unwrap();
        let l = Identity.apply(&texture(n, shift), Par::Seq).unwrap();
        let truth = Affine::from_similarity(1.0, 0.0, shift, 0.0);
        let (rho, overlap) = zncc_overlap(&r, &l, &truth);
        assert!(rho > 0.999, "{rho}");
        let expected = (f64::from(n) - shift) / f64::from(n);
        // the rows' intervals are conservative by up to two columns
        assert!(
            (overlap - expected).abs() <= 3.0 / f64::from(n),
            "{overlap}"
        );
        let wrong = Affine::from_similarity(1.0, 0.0, shift + 7.0, 5.0);
        let (low, _) = zncc_overlap(&r, &l, &wrong);
        assert!(low.abs() < 0.7, "{low}");
    }
}
