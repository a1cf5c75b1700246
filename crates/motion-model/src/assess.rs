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
//!   singular values of `M = I + [[a1, a2], [a4, a5]]`);
//! - **peak sharpness**, last and only for an estimate that passed the
//!   others ([`peak_sharpness`], [`check_sharpness`]): whether `ρ` has a
//!   distinct peak there — a point 4 px away must correlate clearly less
//!   ([`Sharpness::neighbour_ratio`] ≤ 0.97) and the peak must not be much
//!   flatter than the reference plane's own autocorrelation
//!   ([`Sharpness::relative`] ≥ 0.15); otherwise [`Unreliable::Ambiguous`].
//!
//! The thresholds are named fields of [`AssessConfig`]; their defaults were
//! chosen on the real-imagery cases of `cargo xtask align-real` (24 per
//! column): `|ρ| ≥ 0.3` flags every failure of identity/ECC that a lower
//! bound would miss (0.25 lets 3 through) at the cost of 5 false alarms in
//! 20 good cross-band cases on the gradient-magnitude plane; the corner
//! standard deviation bound 0.5 px (classic covariance; 0.75 px for ECC's
//! cluster-robust one, [`AssessConfig::for_ecc`]) is above every good ECC
//! estimate there.
//! On smooth planes (identity, IEI, CEI) wrong local optima keep a high
//! `ρ` and a small covariance (the residuals are spatially correlated, so
//! `σ²·N⁻¹` is optimistic) and passed every check up to session 7: 40
//! estimates of local methods started at the identity, each more than
//! 16 px off (up to 372 px), had status `ok` in `cargo xtask align-real`.
//! The peak-sharpness check flags all 40 and no good estimate of any method
//! (its thresholds in [`peak_sharpness`]'s docs). **Known gap**: biased
//! estimates a few pixels off (2–16 px, e.g. IEI or CEI with SSD across
//! sensors) sit on a real, shifted peak and still pass. ECC reports a
//! cluster-robust covariance by default, which accounts for the residuals'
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
    /// The correlation has no distinct peak at the estimate: a point
    /// [`AssessConfig::probe_radius_px`] away correlates about as well (or
    /// better), or the peak is much flatter than the reference plane's own
    /// autocorrelation — a wrong local optimum on a smooth plane, or an
    /// estimate that is not an optimum of the correlation at all
    /// ([`peak_sharpness`]).
    Ambiguous {
        /// [`Sharpness::neighbour_ratio`].
        neighbour_ratio: f64,
        /// [`Sharpness::relative`]; NaN when the ratio alone decided (the
        /// reference's autocorrelation is then not measured).
        relative_sharpness: f64,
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
            Self::Ambiguous {
                neighbour_ratio,
                relative_sharpness,
            } => {
                write!(
                    f,
                    "ambiguous: no distinct correlation peak (a neighbour correlates {neighbour_ratio:.3} of the estimate's |zncc|"
                )?;
                // not measured when the ratio alone decided
                if relative_sharpness.is_finite() {
                    write!(
                        f,
                        ", peak sharpness {relative_sharpness:.3} of the reference's own"
                    )?;
                }
                write!(f, ")")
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
    /// Distance of the peak-sharpness probes from the estimate, reference
    /// pixels ([`peak_sharpness`]); 0 turns the check off.
    pub probe_radius_px: f64,
    /// Largest [`Sharpness::neighbour_ratio`] accepted.
    pub max_neighbour_ratio: f64,
    /// Smallest [`Sharpness::relative`] accepted.
    pub min_relative_sharpness: f64,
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
/// Default [`AssessConfig::probe_radius_px`].
pub const DEFAULT_PROBE_RADIUS_PX: f64 = 4.0;
/// Default [`AssessConfig::max_neighbour_ratio`].
pub const DEFAULT_MAX_NEIGHBOUR_RATIO: f64 = 0.97;
/// Default [`AssessConfig::min_relative_sharpness`].
pub const DEFAULT_MIN_RELATIVE_SHARPNESS: f64 = 0.15;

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
            probe_radius_px: DEFAULT_PROBE_RADIUS_PX,
            max_neighbour_ratio: DEFAULT_MAX_NEIGHBOUR_RATIO,
            min_relative_sharpness: DEFAULT_MIN_RELATIVE_SHARPNESS,
        }
    }

    /// The peak-sharpness verdict: [`Unreliable::Ambiguous`] when
    /// `sharpness` fails either bound, `None` when it passes (or was not
    /// measured: NaN figures, e.g. a flat reference, pass — the correlation
    /// check sees such planes).
    #[must_use]
    pub fn judge_sharpness(&self, sharpness: &Sharpness) -> Option<Unreliable> {
        let ambiguous = sharpness.neighbour_ratio > self.max_neighbour_ratio
            || sharpness.relative < self.min_relative_sharpness;
        ambiguous.then_some(Unreliable::Ambiguous {
            neighbour_ratio: sharpness.neighbour_ratio,
            relative_sharpness: sharpness.relative,
        })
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
    estimate: MotionEstimate,
    reference: &Mapped,
    live: &Mapped,
    config: &AssessConfig,
) -> MotionEstimate {
    let estimate = assess_checks(estimate, reference, live, config);
    check_sharpness(estimate, reference, live, config)
}

/// [`assess_estimate`] without the peak-sharpness check (for a caller that
/// runs more checks before it).
pub(crate) fn assess_checks(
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

/// The peak-sharpness check of an estimate that passed every other one
/// (only then is it measured: one warp of the live plane onto a sparse grid
/// and thirteen correlations there, [`peak_sharpness`]): its status becomes [`Unreliable::Ambiguous`] when
/// [`AssessConfig::judge_sharpness`] says so.
#[must_use]
pub fn check_sharpness(
    mut estimate: MotionEstimate,
    reference: &Mapped,
    live: &Mapped,
    config: &AssessConfig,
) -> MotionEstimate {
    if estimate.status.is_ok() && config.probe_radius_px > 0.0 {
        // for a ratio ≤ 1, `relative ≥ 1 − ratio` (the reference's own `|ρ|`
        // is in [0, 1]), so the reference's autocorrelation can only decide
        // when the ratio passes its own bound and is above 1 or `1 − ratio`
        // is below the relative bound
        let decides = |ratio: f64| {
            ratio <= config.max_neighbour_ratio
                && !(ratio <= 1.0 && 1.0 - ratio >= config.min_relative_sharpness)
        };
        let sharpness = sharpness_with(
            reference,
            live,
            &estimate.affine,
            config.probe_radius_px,
            &decides,
        );
        if let Some(why) = config.judge_sharpness(&sharpness) {
            estimate.status = Status::Unreliable(why);
        }
    }
    estimate
}

/// How distinct the correlation peak at an estimate is ([`peak_sharpness`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sharpness {
    /// `max_δ |ρ(R∘δ, L∘A)| / |ρ(R, L∘A)|` over the eight lags `δ` of the
    /// probe ring: near or above 1 when a neighbour correlates as well — a
    /// flat or sloping correlation surface, no peak here.
    pub neighbour_ratio: f64,
    /// `(1 − neighbour_ratio) / (1 − ac)`, with `ac` the reference plane's
    /// own largest autocorrelation `|ρ(R∘δ, R)|` over the same ring: how
    /// sharp the peak is against the sharpest it could be on this plane. A
    /// true match of two views of one scene lands near 1 (lower across
    /// sensors or blur); a wrong optimum on a smooth plane near 0.
    pub relative: f64,
}

/// Reference grid points each correlation of [`peak_sharpness`] uses at
/// least, when the plane has them: the grid's stride is the largest divisor
/// of the probe radius that keeps this many.
pub const SHARPNESS_GRID_PIXELS: usize = 4096;

/// The sharpness of the correlation peak at `affine` (see [`Sharpness`]).
///
/// The live plane is warped by `affine` once, onto a regular grid of
/// reference pixels (stride `g`, a divisor of the radius, the largest that
/// keeps [`SHARPNESS_GRID_PIXELS`] points); the probes then shift the
/// *reference* by the lags `δ ∈ {−r, 0, r}² ∖ {0}` (`r` = `radius_px`
/// rounded, reference plane pixels; the ring is a square, its diagonals
/// `r√2` away), which needs no more resampling: `ρ(R∘δ, L∘A)` equals `ρ` at
/// the warp moved by `−M·δ` (`M` the estimate's linear part). The same lags
/// on the reference alone (four, by symmetry) give its own autocorrelation.
/// Figures are NaN when a correlation is undefined (a flat plane, no
/// overlap, a radius below one pixel).
///
/// Calibration (`cargo xtask align-real`, seed 2026, session 8; the
/// figures are its `real.csv` columns `neighbour_ratio` and `sharpness`): a
/// wrong local optimum on a smooth plane (identity or IEI ECC/direct from
/// the identity, on consecutive drone frames, far or any-yaw poses) keeps
/// `|ρ| ≈ 0.3–0.9` and a small covariance, so the other checks pass it — 40
/// such `ok` estimates before this check, from 5 to 372 px off. With
/// `r = 4`, 37 of them have `neighbour_ratio` > 0.97 (many above 1: not an
/// optimum of `ρ` at all) and 39 `relative` < 0.15; every one fails one of
/// the two bounds. The 3140 good `ok` estimates of all methods stay at
/// `neighbour_ratio` ≤ 0.952 and `relative` ≥ 0.227 (the lowest: the
/// default on consecutive drone frames, with parallax), so neither bound
/// flags any of them.
#[must_use]
pub fn peak_sharpness(
    reference: &Mapped,
    live: &Mapped,
    affine: &Affine,
    radius_px: f64,
) -> Sharpness {
    sharpness_with(reference, live, affine, radius_px, &|_| true)
}

/// [`peak_sharpness`], measuring the reference's own autocorrelation only
/// when `own_wanted(neighbour_ratio)` (else `relative` is NaN).
fn sharpness_with(
    reference: &Mapped,
    live: &Mapped,
    affine: &Affine,
    radius_px: f64,
    own_wanted: &dyn Fn(f64) -> bool,
) -> Sharpness {
    let undefined = Sharpness {
        neighbour_ratio: f64::NAN,
        relative: f64::NAN,
    };
    let (w, h) = (
        reference.plane.width() as usize,
        reference.plane.height() as usize,
    );
    let (lw, lh) = (live.plane.width() as usize, live.plane.height() as usize);
    let lag = radius_px.round();
    if !(lag >= 1.0 && lag < (w.min(h) / 2) as f64) || lw < 2 || lh < 2 {
        return undefined;
    }
    // released after a plane above MAX_KEPT_WORKSPACE_PX, as the estimators'
    crate::with_kept_workspace(&SHARPNESS_SPACE, w * h, |space| {
        space
            .measure(reference, live, affine, lag as usize, own_wanted)
            .unwrap_or(undefined)
    })
}

thread_local! {
    /// Each thread's grids of its last sharpness check (see [`SharpnessSpace`]).
    static SHARPNESS_SPACE: std::cell::RefCell<SharpnessSpace> = std::cell::RefCell::default();
}

/// The buffers of one sharpness check, kept for the next one on the thread
/// (no allocation nor page faults per call; results do not depend on it).
#[derive(Default)]
struct SharpnessSpace {
    reference_grid: Vec<f64>,
    live_grid: Vec<f64>,
    live_mask: Vec<f64>,
    ones: Vec<f64>,
    line: Vec<f32>,
}

impl SharpnessSpace {
    /// [`sharpness_with`] for a lag its caller checked (`None` when the
    /// live plane has no view).
    fn measure(
        &mut self,
        reference: &Mapped,
        live: &Mapped,
        affine: &Affine,
        lag: usize,
        own_wanted: &dyn Fn(f64) -> bool,
    ) -> Option<Sharpness> {
        let (w, h) = (
            reference.plane.width() as usize,
            reference.plane.height() as usize,
        );
        let (lw, lh) = (live.plane.width() as usize, live.plane.height() as usize);
        let view = PlaneView::of_plane(&live.plane)?;
        let g = grid_stride(w, h, lag);
        let grid = Grid {
            width: w.div_ceil(g),
            height: h.div_ceil(g),
        };
        let points = grid.width * grid.height;
        let r = reference.plane.as_raw();
        self.reference_grid.clear();
        for gi in 0..grid.height {
            let row = &r[gi * g * w..][..w];
            self.reference_grid
                .extend(row.iter().step_by(g).map(|&v| f64::from(v)));
        }
        // the live plane warped onto the grid, and a mask of 1 where the warp
        // lands inside (0 and a 0 sample elsewhere)
        for buffer in [&mut self.live_grid, &mut self.live_mask] {
            buffer.clear();
            buffer.resize(points, 0.0);
        }
        let warp = PlaneWarp::new(
            affine,
            &reference.map,
            &live.map,
            reference.map.source_centre(),
        );
        for gi in 0..grid.height {
            let i = gi * g;
            let (j0, j1) = warp.row_interval(i, (0, w - 1), (lw, lh));
            let first = j0.div_ceil(g) * g;
            if first >= j1 {
                continue;
            }
            self.line.resize((j1 - first).div_ceil(g), 0.0);
            let start = (warp.x0 + warp.xy * i as f64, warp.y0 + warp.yy * i as f64);
            view.bilinear_clamped_line(start, (warp.xx, warp.yx), first, g, &mut self.line);
            let at = gi * grid.width + first / g;
            for ((v, m), &sample) in self.live_grid[at..]
                .iter_mut()
                .zip(&mut self.live_mask[at..])
                .zip(&self.line)
            {
                // a non-finite sample (a non-finite plane) stays masked out
                if sample.is_finite() {
                    *v = f64::from(sample);
                    *m = 1.0;
                }
            }
        }
        let s = (lag / g) as isize;
        let (reference_grid, live_grid, live_mask) =
            (&self.reference_grid, &self.live_grid, &self.live_mask);
        let centre = grid
            .correlation(reference_grid, live_grid, live_mask, (0, 0))
            .abs();
        const HALF_RING: [(isize, isize); 4] = [(0, 1), (1, 0), (1, 1), (1, -1)];
        let mut neighbours = f64::NAN;
        for (di, dj) in HALF_RING {
            for sign in [1, -1] {
                let lag = (sign * di * s, sign * dj * s);
                let rho = grid.correlation(reference_grid, live_grid, live_mask, lag);
                neighbours = neighbours.max(rho.abs());
            }
        }
        let neighbour_ratio = neighbours / centre;
        if !own_wanted(neighbour_ratio) {
            return Some(Sharpness {
                neighbour_ratio,
                relative: f64::NAN,
            });
        }
        // all ones (never written but here)
        self.ones.resize(points, 1.0);
        let mut own = f64::NAN;
        for (di, dj) in HALF_RING {
            let rho = grid.correlation(
                reference_grid,
                reference_grid,
                &self.ones[..points],
                (di * s, dj * s),
            );
            own = own.max(rho.abs());
        }
        Some(Sharpness {
            neighbour_ratio,
            relative: (1.0 - neighbour_ratio) / (1.0 - own).max(f64::EPSILON),
        })
    }
}

/// The stride of [`peak_sharpness`]'s grid on a `w × h` plane for the lag
/// `lag`: its largest divisor that keeps [`SHARPNESS_GRID_PIXELS`] points (1
/// on planes too small for that).
fn grid_stride(w: usize, h: usize, lag: usize) -> usize {
    (1..=lag)
        .rev()
        .find(|&g| lag.is_multiple_of(g) && w.div_ceil(g) * h.div_ceil(g) >= SHARPNESS_GRID_PIXELS)
        .unwrap_or(1)
}

/// The sampling grid of [`peak_sharpness`].
struct Grid {
    width: usize,
    height: usize,
}

impl Grid {
    /// `ρ` of `shifted` moved by `(di, dj)` grid steps (`shifted[i + di][j +
    /// dj]`) against `fixed[i][j]`, over the points where both exist and
    /// `mask` (of `fixed`, 1 or 0) is 1; `fixed` is 0 where `mask` is.
    fn correlation(
        &self,
        shifted: &[f64],
        fixed: &[f64],
        mask: &[f64],
        lag: (isize, isize),
    ) -> f64 {
        let s = pulp::Arch::new().dispatch(LagSums {
            grid: self,
            shifted,
            fixed,
            mask,
            lag,
        });
        let [n, sa, saa, sb, sbb, sab] = s.map(|lanes| lanes.iter().sum::<f64>());
        zncc_from_sums(&[sa, saa, sb, sbb, sab], n.round() as usize)
    }

    /// The rows of `shifted` moved by `(di, dj)` and of `fixed`, `mask`
    /// over their common columns: `(a, b, m)` slices of one length.
    fn row_triples<'a>(
        &self,
        shifted: &'a [f64],
        fixed: &'a [f64],
        mask: &'a [f64],
        (di, dj): (isize, isize),
    ) -> impl Iterator<Item = (&'a [f64], &'a [f64], &'a [f64])> + 'a {
        let range = |len: usize, d: isize| {
            let len = len as isize;
            (0.max(-d) as usize)..((len - d.max(0)).max(0) as usize)
        };
        let columns = range(self.width, dj);
        let width = self.width;
        let shift = |index: usize, d: isize| (index as isize + d) as usize;
        // lags beyond the grid leave no common points (and no rows to slice)
        let rows = if columns.is_empty() {
            0..0
        } else {
            range(self.height, di)
        };
        rows.map(move |i| {
            let at = i * width + columns.start;
            let len = columns.len();
            let a = &shifted[shift(shift(i, di) * width + columns.start, dj)..][..len];
            (a, &fixed[at..][..len], &mask[at..][..len])
        })
    }
}

/// The six sums of [`Grid::correlation`] — `[Σm, Σm·a, Σm·a², Σb, Σb²,
/// Σm·a·b]` — in [`LAG_PARTIALS`] partials each: in every row, point `k` of
/// each whole group of four goes to partial `k`, the row's last points (fewer
/// than four) to partial 0, in order; every product and sum a separate `f64`
/// operation, never fused. So AVX2, SSE and the portable [`pulp::Scalar`]
/// path give the same bits as [`lag_sums_reference`] (property test
/// `lag_sums_are_the_same_on_every_instruction_set`).
struct LagSums<'a> {
    grid: &'a Grid,
    shifted: &'a [f64],
    fixed: &'a [f64],
    mask: &'a [f64],
    lag: (isize, isize),
}

/// Partials per sum of [`LagSums`] (a multiple of every `f64` lane count of
/// `pulp` up to AVX2).
const LAG_PARTIALS: usize = 4;

/// [`LagSums`]' sums, one point at a time in the partials' order.
fn lag_sums_reference(k: &LagSums<'_>) -> [[f64; LAG_PARTIALS]; 6] {
    let mut s = [[0.0_f64; LAG_PARTIALS]; 6];
    for (a, b, m) in k.grid.row_triples(k.shifted, k.fixed, k.mask, k.lag) {
        let (a4, b4, m4) = (a.chunks_exact(4), b.chunks_exact(4), m.chunks_exact(4));
        let tail = (a4.remainder(), b4.remainder(), m4.remainder());
        for ((a, b), m) in a4.zip(b4).zip(m4) {
            for k in 0..4 {
                add_point(&mut s, k, a[k], b[k], m[k]);
            }
        }
        for ((&a, &b), &m) in tail.0.iter().zip(tail.1).zip(tail.2) {
            add_point(&mut s, 0, a, b, m);
        }
    }
    s
}

impl pulp::WithSimd for LagSums<'_> {
    type Output = [[f64; LAG_PARTIALS]; 6];

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) -> Self::Output {
        let lanes = S::F64_LANES;
        if lanes == 0 || lanes > LAG_PARTIALS || !LAG_PARTIALS.is_multiple_of(lanes) {
            return lag_sums_reference(&self);
        }
        // vectors per group of LAG_PARTIALS points
        let per = LAG_PARTIALS / lanes;
        let mut s = [[0.0_f64; LAG_PARTIALS]; 6];
        let zero = simd.splat_f64s(0.0);
        for (a, b, m) in self
            .grid
            .row_triples(self.shifted, self.fixed, self.mask, self.lag)
        {
            let whole = a.len() - a.len() % LAG_PARTIALS;
            // acc[v] holds partials v·lanes .. (v + 1)·lanes of the six sums
            let mut acc = [[zero; 6]; LAG_PARTIALS];
            for (v, acc) in acc.iter_mut().enumerate().take(per) {
                for (q, acc) in acc.iter_mut().enumerate() {
                    *acc = simd.partial_load_f64s(&s[q][v * lanes..(v + 1) * lanes]);
                }
            }
            let (av, _) = S::as_simd_f64s(&a[..whole]);
            let (bv, _) = S::as_simd_f64s(&b[..whole]);
            let (mv, _) = S::as_simd_f64s(&m[..whole]);
            for (k, ((&a, &b), &m)) in av.iter().zip(bv).zip(mv).enumerate() {
                let acc = &mut acc[k % per];
                let ma = simd.mul_f64s(m, a);
                acc[0] = simd.add_f64s(acc[0], m);
                acc[1] = simd.add_f64s(acc[1], ma);
                acc[2] = simd.add_f64s(acc[2], simd.mul_f64s(ma, a));
                acc[3] = simd.add_f64s(acc[3], b);
                acc[4] = simd.add_f64s(acc[4], simd.mul_f64s(b, b));
                acc[5] = simd.add_f64s(acc[5], simd.mul_f64s(ma, b));
            }
            for (v, acc) in acc.iter().enumerate().take(per) {
                for (q, &acc) in acc.iter().enumerate() {
                    simd.partial_store_f64s(&mut s[q][v * lanes..(v + 1) * lanes], acc);
                }
            }
            for ((&a, &b), &m) in a[whole..].iter().zip(&b[whole..]).zip(&m[whole..]) {
                add_point(&mut s, 0, a, b, m);
            }
        }
        s
    }
}

/// One point into partial `k` of [`LagSums`].
#[inline(always)]
fn add_point(s: &mut [[f64; 4]; 6], k: usize, a: f64, b: f64, m: f64) {
    let ma = m * a;
    s[0][k] += m;
    s[1][k] += ma;
    s[2][k] += ma * a;
    s[3][k] += b;
    s[4][k] += b * b;
    s[5][k] += ma * b;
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
    // the row buffer kept in the thread (a nested call gets its own)
    ZNCC_ROW.with(|cell| match cell.try_borrow_mut() {
        Ok(mut lives) => zncc_sums(reference, (&view, (lw, lh)), &warp, stride, &mut lives),
        Err(_) => zncc_sums(reference, (&view, (lw, lh)), &warp, stride, &mut Vec::new()),
    })
}

thread_local! {
    /// [`zncc_overlap`]'s row of live samples.
    static ZNCC_ROW: std::cell::RefCell<Vec<f32>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// [`zncc_overlap`] after its checks, the live samples of a row in `lives`.
fn zncc_sums(
    reference: &Mapped,
    (view, (lw, lh)): (&PlaneView<'_>, (usize, usize)),
    warp: &PlaneWarp,
    stride: usize,
    lives: &mut Vec<f32>,
) -> (f64, f64) {
    let (w, h) = (
        reference.plane.width() as usize,
        reference.plane.height() as usize,
    );
    let r = reference.plane.as_raw();
    let mut s = [0.0_f64; 5];
    let (mut n, mut sampled) = (0usize, 0usize);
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
        view.bilinear_clamped_line((ax, ay), (warp.xx, warp.yx), first, stride, lives);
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
    use proptest::prelude::*;

    use super::*;
    use crate::ModelKind;

    fn ok_estimate(affine: Affine) -> MotionEstimate {
        MotionEstimate {
            affine,
            covariance: [[0.0; 6]; 6],
            n_points: 1,
            n_inliers: 1,
            rms: 0.0,
            model: ModelKind::Affine,
            status: Status::Ok,
            confidence: 1.0,
        }
    }

    /// A smooth plane: one broad bump and a ramp, no detail at a few pixels.
    fn smooth(n: u32, dx: f64) -> Plane {
        let c = f64::from(n) / 2.0;
        Plane::from_fn(n, n, |x, y| {
            let (u, v) = (f64::from(x) - dx - c, f64::from(y) - c);
            let bump = (-(u * u + v * v) / (2.0 * 60.0 * 60.0)).exp();
            [(0.2 + 0.5 * bump + 0.001 * (f64::from(x) - dx)) as f32].into()
        })
    }

    fn mapped(plane: &Plane) -> Mapped {
        Identity.apply(plane, Par::Seq).unwrap()
    }

    /// At the truth of a textured pair the peak is sharp, as sharp as the
    /// reference's own, and the check keeps the estimate `ok`.
    #[test]
    fn a_true_match_on_texture_has_a_sharp_peak() {
        let (r, l) = (mapped(&texture(256, 0.0)), mapped(&texture(256, 6.5)));
        let truth = Affine::from_similarity(1.0, 0.0, 6.5, 0.0);
        let sharpness = peak_sharpness(&r, &l, &truth, DEFAULT_PROBE_RADIUS_PX);
        assert!(sharpness.neighbour_ratio < 0.9, "{sharpness:?}");
        assert!(sharpness.relative > 0.8, "{sharpness:?}");
        let checked = check_sharpness(ok_estimate(truth), &r, &l, &AssessConfig::defaults());
        assert_eq!(checked.status, Status::Ok);
    }

    /// A wrong estimate on a smooth pair (40 px off) still correlates well
    /// — the correlation and the other checks pass it — but its neighbours
    /// correlate as well: ambiguous. With the probe radius 0 the check is
    /// off and the estimate stays `ok`.
    #[test]
    fn a_wrong_optimum_on_a_smooth_plane_is_ambiguous() {
        let (r, l) = (mapped(&smooth(192, 0.0)), mapped(&smooth(192, 40.0)));
        let wrong = Affine::identity();
        let a = assess_planes(&r, &l, &ok_estimate(wrong));
        assert!(a.zncc > 0.5, "{a:?}");
        assert_eq!(AssessConfig::defaults().judge(&a), Status::Ok);
        let sharpness = peak_sharpness(&r, &l, &wrong, DEFAULT_PROBE_RADIUS_PX);
        let config = AssessConfig::defaults();
        assert!(
            config.judge_sharpness(&sharpness).is_some(),
            "{sharpness:?}"
        );
        let checked = check_sharpness(ok_estimate(wrong), &r, &l, &config);
        assert!(
            matches!(
                checked.status,
                Status::Unreliable(Unreliable::Ambiguous { .. })
            ),
            "{:?}",
            checked.status
        );
        let off = AssessConfig {
            probe_radius_px: 0.0,
            ..config
        };
        assert_eq!(
            check_sharpness(ok_estimate(wrong), &r, &l, &off).status,
            Status::Ok
        );
        // the same smooth pair at its truth is not a wrong optimum
        let truth = Affine::from_similarity(1.0, 0.0, 40.0, 0.0);
        let at_truth = peak_sharpness(&r, &l, &truth, DEFAULT_PROBE_RADIUS_PX);
        assert!(at_truth.neighbour_ratio < 1.0, "{at_truth:?}");
        assert!(
            at_truth.relative > sharpness.relative,
            "{at_truth:?} {sharpness:?}"
        );
    }

    /// An estimate already unreliable is not probed (its status stays), a
    /// flat reference gives undefined figures, which pass.
    #[test]
    fn only_ok_estimates_are_probed_and_undefined_figures_pass() {
        let (r, l) = (mapped(&smooth(128, 0.0)), mapped(&smooth(128, 30.0)));
        let mut flagged = ok_estimate(Affine::identity());
        let low = Unreliable::LowCorrelation {
            zncc: 0.1,
            min: 0.3,
        };
        flagged.status = Status::Unreliable(low);
        let checked = check_sharpness(flagged, &r, &l, &AssessConfig::defaults());
        assert_eq!(checked.status, Status::Unreliable(low));
        let flat = mapped(&Plane::from_fn(64, 64, |_, _| [0.5_f32].into()));
        let s = peak_sharpness(&flat, &flat, &Affine::identity(), 4.0);
        assert!(s.neighbour_ratio.is_nan() && s.relative.is_nan(), "{s:?}");
        assert_eq!(AssessConfig::defaults().judge_sharpness(&s), None);
    }

    /// One pair `(a, b)` into the naive sums `[Σa, Σa², Σb, Σb², Σab]`.
    fn push_pair(s: &mut [f64; 5], n: &mut usize, a: f64, b: f64) {
        s[0] += a;
        s[1] += a * a;
        s[2] += b;
        s[3] += b * b;
        s[4] += a * b;
        *n += 1;
    }

    /// `ρ` of the reference shifted by `(di, dj)` pixels against the
    /// reference itself, point by point on the grid of stride `g`.
    fn naive_own(r: &Mapped, g: usize, (di, dj): (isize, isize)) -> f64 {
        let (w, h) = (r.plane.width() as isize, r.plane.height() as isize);
        let raw = r.plane.as_raw();
        let at = |i: isize, j: isize| f64::from(raw[(i * w + j) as usize]);
        let mut s = [0.0_f64; 5];
        let mut n = 0;
        for i in (0..h).step_by(g) {
            for j in (0..w).step_by(g) {
                let (si, sj) = (i + di, j + dj);
                if (0..h).contains(&si) && (0..w).contains(&sj) {
                    push_pair(&mut s, &mut n, at(si, sj), at(i, j));
                }
            }
        }
        zncc_from_sums(&s, n)
    }

    /// `ρ` of the reference shifted by `(di, dj)` pixels against the live
    /// plane warped by `affine`, point by point on the grid of stride `g`
    /// (the naive reference of [`peak_sharpness`]).
    fn naive_rho(
        r: &Mapped,
        l: &Mapped,
        affine: &Affine,
        g: usize,
        (di, dj): (isize, isize),
    ) -> f64 {
        let (w, h) = (r.plane.width() as usize, r.plane.height() as usize);
        let (lw, lh) = (l.plane.width() as usize, l.plane.height() as usize);
        let view = PlaneView::of_plane(&l.plane).unwrap();
        let warp = PlaneWarp::new(affine, &r.map, &l.map, r.map.source_centre());
        let raw = r.plane.as_raw();
        let mut s = [0.0_f64; 5];
        let mut n = 0;
        for i in (0..h).step_by(g) {
            // the columns whose warp lands inside (the rows' intervals)
            let (j0, j1) = warp.row_interval(i, (0, w - 1), (lw, lh));
            for j in (0..w).step_by(g) {
                let (x, y) = (
                    warp.x0 + warp.xx * j as f64 + warp.xy * i as f64,
                    warp.y0 + warp.yx * j as f64 + warp.yy * i as f64,
                );
                let (si, sj) = (i as isize + di, j as isize + dj);
                let inside = (j0..j1).contains(&j);
                if !inside || si < 0 || sj < 0 || si as usize >= h || sj as usize >= w {
                    continue;
                }
                let a = f64::from(raw[si as usize * w + sj as usize]);
                push_pair(&mut s, &mut n, a, f64::from(view.bilinear_clamped(x, y)));
            }
        }
        zncc_from_sums(&s, n)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// The check's shortcut (the reference's autocorrelation only when
        /// it can decide) gives the verdict of the full figures, with the
        /// bounds put just either side of the estimate's own figures so that
        /// each bound decides in turn.
        #[test]
        fn the_check_gives_the_verdict_of_the_full_figures(
            shift in (-30.0f64..30.0, -30.0f64..30.0),
            smooth_pair in any::<bool>(),
            ratio_above in any::<bool>(),
            relative_above in any::<bool>(),
            margin in 0.001f64..0.2,
        ) {
            let make = |dx: f64| if smooth_pair { smooth(96, dx) } else { texture(96, dx) };
            let (r, l) = (mapped(&make(0.0)), mapped(&make(12.0)));
            let affine = Affine::from_similarity(1.0, 0.0, shift.0, shift.1);
            let radius = DEFAULT_PROBE_RADIUS_PX;
            let full = peak_sharpness(&r, &l, &affine, radius);
            prop_assume!(full.neighbour_ratio.is_finite() && full.relative.is_finite());
            let side = |above: bool, v: f64| if above { v + margin } else { v - margin };
            let config = AssessConfig {
                max_neighbour_ratio: side(ratio_above, full.neighbour_ratio),
                min_relative_sharpness: side(relative_above, full.relative),
                ..AssessConfig::defaults()
            };
            let expected = config.judge_sharpness(&full).map_or(Status::Ok, Status::Unreliable);
            let checked = check_sharpness(ok_estimate(affine), &r, &l, &config);
            let same = match (checked.status, expected) {
                (Status::Ok, Status::Ok) => true,
                (
                    Status::Unreliable(Unreliable::Ambiguous { neighbour_ratio: x, .. }),
                    Status::Unreliable(Unreliable::Ambiguous { neighbour_ratio: y, .. }),
                ) => x == y,
                _ => false,
            };
            prop_assert!(same, "{:?} vs {:?} ({full:?})", checked.status, expected);
        }

        /// The grid implementation equals the naive point-by-point
        /// correlations (same grid, same lags, the same bilinear samples).
        #[test]
        fn peak_sharpness_equals_the_naive_correlations(
            n in prop_oneof![40u32..90, 128u32..140, 256u32..262],
            shift in (-6.0f64..6.0, -6.0f64..6.0),
            angle in -0.2f64..0.2,
            scale in 0.9f64..1.1,
            radius in 1.0f64..6.0,
        ) {
            let (r, l) = (mapped(&texture(n, 0.0)), mapped(&texture(n, 2.0)));
            let affine = Affine::from_similarity(scale, angle, shift.0, shift.1);
            let got = peak_sharpness(&r, &l, &affine, radius);
            let lag = radius.round() as usize;
            let (w, h) = (n as usize, n as usize);
            let g = grid_stride(w, h, lag);
            let s = lag as isize;
            let centre = naive_rho(&r, &l, &affine, g, (0, 0)).abs();
            // a ratio over a near-zero centre only measures round-off
            prop_assume!(centre > 1e-3);
            let ring = [(0, 1), (1, 0), (1, 1), (1, -1), (0, -1), (-1, 0), (-1, -1), (-1, 1)];
            let neighbours = ring
                .iter()
                .map(|&(di, dj)| naive_rho(&r, &l, &affine, g, (di * s, dj * s)).abs())
                .fold(f64::NAN, f64::max);
            prop_assert!((naive_own(&r, g, (0, 0)) - 1.0).abs() < 1e-9);
            let own = ring[..4]
                .iter()
                .map(|&(di, dj)| naive_own(&r, g, (di * s, dj * s)).abs())
                .fold(f64::NAN, f64::max);
            let ratio = neighbours / centre;
            prop_assert!((got.neighbour_ratio - ratio).abs() < 1e-9 * ratio.abs().max(1.0), "{got:?} vs {ratio}");
            let relative = (1.0 - ratio) / (1.0 - own).max(f64::EPSILON);
            prop_assert!((got.relative - relative).abs() < 1e-6 * relative.abs().max(1.0), "{got:?} vs {relative}");
        }

        /// The grid sums in SIMD lanes are the one-point-at-a-time sums, bit
        /// for bit, on the dispatched instruction set and the portable path,
        /// for any grid shape (row lengths with and without a tail), lag and
        /// mask.
        #[test]
        fn lag_sums_are_the_same_on_every_instruction_set(
            (width, height, values) in (1usize..23, 1usize..9).prop_flat_map(|(w, h)| {
                (Just(w), Just(h), proptest::collection::vec((-3.0f64..3.0, -3.0f64..3.0, any::<bool>()), w * h))
            }),
            lag in (-4isize..5, -6isize..7),
        ) {
            let grid = Grid { width, height };
            let shifted: Vec<f64> = values.iter().map(|v| v.0).collect();
            let mask: Vec<f64> = values.iter().map(|v| f64::from(u8::from(v.2))).collect();
            let fixed: Vec<f64> = values.iter().zip(&mask).map(|(v, m)| v.1 * m).collect();
            let kernel = || LagSums { grid: &grid, shifted: &shifted, fixed: &fixed, mask: &mask, lag };
            let bits = |s: [[f64; LAG_PARTIALS]; 6]| s.map(|p| p.map(f64::to_bits));
            let reference = bits(lag_sums_reference(&kernel()));
            prop_assert_eq!(bits(pulp::Arch::new().dispatch(kernel())), reference);
            prop_assert_eq!(bits(pulp::WithSimd::with_simd(kernel(), pulp::Scalar::new())), reference);
            #[cfg(target_arch = "x86_64")]
            if let Some(v3) = pulp::x86::V3::try_new() {
                prop_assert_eq!(bits(pulp::WithSimd::with_simd(kernel(), v3)), reference);
            }
            #[cfg(target_arch = "x86_64")]
            if let Some(v2) = pulp::x86::V2::try_new() {
                prop_assert_eq!(bits(pulp::WithSimd::with_simd(kernel(), v2)), reference);
            }
        }
    }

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
