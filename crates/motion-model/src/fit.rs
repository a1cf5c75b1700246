//! Least-squares fits of a flow field with the automatic outlier threshold:
//! the six-parameter affine of the paper (eq. 8–10) and a four-parameter
//! similarity.

use entropy_flow::FlowField;

use crate::linalg::solve_spd;
use crate::{Affine, ModelKind, MotionError, MotionEstimate, MotionFit};

/// The Gaussian consistency factor of the MAD: `σ ≈ 1.4826 · MAD`.
pub const MAD_TO_SIGMA: f64 = 1.4826;

/// Settings of the flow fits ([`AffineFit`], [`SimilarityFit`]).
///
/// The automatic threshold (after the paper's "auto-selecting algorithm of
/// assessment threshold"): fit all valid points, take each point's residual
/// `r_i = |flow_i − model(x_i)|` (Euclidean norm, source pixels), keep the
/// points with `r_i ≤ max(median(r) + k·1.4826·MAD(r), min_threshold_px)`,
/// refit, and repeat until the inlier set stops changing or `max_rounds`
/// rejections have been made. Residuals, median and MAD are taken over **all**
/// valid points each round, so a point rejected early may come back.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AffineFitConfig {
    /// `k` of `median + k·1.4826·MAD`.
    pub mad_k: f64,
    /// Most rejection rounds; `0` is a plain least-squares fit of all points.
    pub max_rounds: usize,
    /// Floor of the threshold, source pixels, so that an exact flow (all
    /// residuals at round-off level) does not shed points to round-off.
    pub min_threshold_px: f64,
}

impl AffineFitConfig {
    /// Defaults: `k = 3` (a three-sigma cut for Gaussian residuals; the
    /// residual norms of isotropic Gaussian flow noise are Rayleigh, for which
    /// it keeps about 99 % of the inliers), at most 10 rounds, a floor of
    /// 0.001 px.
    #[must_use]
    pub fn paper_defaults() -> Self {
        Self {
            mad_k: 3.0,
            max_rounds: 10,
            min_threshold_px: 1e-3,
        }
    }

    pub(crate) fn validate(&self) -> Result<(), MotionError> {
        if !(self.mad_k.is_finite() && self.mad_k > 0.0) {
            return Err(MotionError::InvalidParameter {
                name: "mad_k",
                value: self.mad_k,
                why: "must be finite and positive",
            });
        }
        if !(self.min_threshold_px.is_finite() && self.min_threshold_px >= 0.0) {
            return Err(MotionError::InvalidParameter {
                name: "min_threshold_px",
                value: self.min_threshold_px,
                why: "must be finite and non-negative",
            });
        }
        Ok(())
    }
}

impl Default for AffineFitConfig {
    fn default() -> Self {
        Self::paper_defaults()
    }
}

/// The six-parameter affine fit (paper eq. 8–10): `u = a1·x + a2·y + a3`,
/// `v = a4·x + a5·y + a6` by least squares over the valid flow points, with
/// `(x, y)` relative to the image centre. The u and v fits share the design
/// matrix `X = [x y 1]`, so one Cholesky factorisation of `XᵀX` serves both.
///
/// Covariance: `σ_u²·(XᵀX)⁻¹` for `(a1, a2, a3)` and `σ_v²·(XᵀX)⁻¹` for
/// `(a4, a5, a6)` (u and v noise taken as independent, so the cross block is
/// zero), with `σ_u² = Σ r_u² / (m − 3)` over the `m` inliers.
/// `rms = sqrt(Σ (r_u² + r_v²) / m)`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AffineFit {
    /// Threshold settings.
    pub config: AffineFitConfig,
}

/// The four-parameter similarity fit: `x' = s·R(θ)·x + t`, which is **exactly**
/// linear in `α = s·cos θ − 1`, `β = s·sin θ`, `t`:
/// `u = α·x − β·y + tx`, `v = β·x + α·y + ty` (no small-angle approximation).
/// The result is the affine `[α, −β, tx, β, α, ty]` with `model: Similarity`;
/// its covariance is `J·(σ²·N⁻¹)·Jᵀ` for the 6×4 map `J` from
/// `(α, β, tx, ty)` to `a`, with `σ² = Σ(r_u² + r_v²)/(2m − 4)`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SimilarityFit {
    /// Threshold settings.
    pub config: AffineFitConfig,
}

impl AffineFit {
    /// With the documented defaults.
    #[must_use]
    pub fn paper_defaults() -> Self {
        Self {
            config: AffineFitConfig::paper_defaults(),
        }
    }
}

impl SimilarityFit {
    /// With the documented defaults.
    #[must_use]
    pub fn paper_defaults() -> Self {
        Self {
            config: AffineFitConfig::paper_defaults(),
        }
    }
}

/// A valid flow point in normalised centred coordinates.
#[derive(Clone, Copy)]
struct Sample {
    x: f64,
    y: f64,
    u: f64,
    v: f64,
}

/// One fitted model on normalised coordinates (`x / norm`).
struct Fitted {
    affine: Affine,
    covariance: [[f64; 6]; 6],
    rms: f64,
}

fn gather(flow: &FlowField) -> Result<(Vec<Sample>, f64), MotionError> {
    let (cx, cy) = flow.source_centre();
    let norm = (f64::from(flow.source_size[0].max(flow.source_size[1])) / 2.0).max(1.0);
    let mut samples = Vec::with_capacity(flow.points.len());
    for (index, p) in flow.points.iter().enumerate() {
        if !p.is_valid() {
            continue;
        }
        if !(p.x.is_finite() && p.y.is_finite() && p.u.is_finite() && p.v.is_finite()) {
            return Err(MotionError::NonFiniteFlow {
                index,
                x: p.x,
                y: p.y,
                u: p.u,
                v: p.v,
            });
        }
        samples.push(Sample {
            x: (f64::from(p.x) - cx) / norm,
            y: (f64::from(p.y) - cy) / norm,
            u: f64::from(p.u),
            v: f64::from(p.v),
        });
    }
    Ok((samples, norm))
}

/// Scale `a` and its covariance from normalised coordinates back to pixels:
/// the coefficients of x and y (indices 0, 1, 3, 4) are divided by `norm`.
fn unnormalise(mut a: [f64; 6], mut cov: [[f64; 6]; 6], norm: f64) -> ([f64; 6], [[f64; 6]; 6]) {
    let d = [1.0 / norm, 1.0 / norm, 1.0, 1.0 / norm, 1.0 / norm, 1.0];
    for i in 0..6 {
        a[i] *= d[i];
        for j in 0..6 {
            cov[i][j] *= d[i] * d[j];
        }
    }
    (a, cov)
}

fn fit_affine_once(samples: &[Sample], inlier: &[bool], norm: f64) -> Result<Fitted, MotionError> {
    let mut n = [0.0_f64; 9];
    let mut bu = [0.0_f64; 3];
    let mut bv = [0.0_f64; 3];
    let mut count = 0usize;
    for (s, _) in samples.iter().zip(inlier).filter(|(_, keep)| **keep) {
        let phi = [s.x, s.y, 1.0];
        for i in 0..3 {
            for j in 0..=i {
                n[i * 3 + j] += phi[i] * phi[j];
            }
            bu[i] += phi[i] * s.u;
            bv[i] += phi[i] * s.v;
        }
        count += 1;
    }
    if count < 3 {
        return Err(MotionError::TooFewPoints {
            found: count,
            needed: 3,
            model: "affine",
        });
    }
    let solved = solve_spd(3, &n, &[&bu, &bv], "affine")?;
    let (pu, pv) = (&solved.solution[0], &solved.solution[1]);
    let a = [pu[0], pu[1], pu[2], pv[0], pv[1], pv[2]];
    let (mut ssu, mut ssv) = (0.0, 0.0);
    for (s, _) in samples.iter().zip(inlier).filter(|(_, keep)| **keep) {
        let ru = s.u - (a[0] * s.x + a[1] * s.y + a[2]);
        let rv = s.v - (a[3] * s.x + a[4] * s.y + a[5]);
        ssu += ru * ru;
        ssv += rv * rv;
    }
    let dof = (count as f64 - 3.0).max(1.0);
    let (var_u, var_v) = (ssu / dof, ssv / dof);
    let mut cov = [[0.0; 6]; 6];
    for i in 0..3 {
        for j in 0..3 {
            cov[i][j] = var_u * solved.inverse[i * 3 + j];
            cov[i + 3][j + 3] = var_v * solved.inverse[i * 3 + j];
        }
    }
    let (a, covariance) = unnormalise(a, cov, norm);
    Ok(Fitted {
        affine: Affine { a },
        covariance,
        rms: ((ssu + ssv) / count as f64).sqrt(),
    })
}

fn fit_similarity_once(
    samples: &[Sample],
    inlier: &[bool],
    norm: f64,
) -> Result<Fitted, MotionError> {
    // rows (x, −y, 1, 0) for u and (y, x, 0, 1) for v
    let (mut srr, mut sx, mut sy) = (0.0, 0.0, 0.0);
    let mut b = [0.0_f64; 4];
    let mut count = 0usize;
    for (s, _) in samples.iter().zip(inlier).filter(|(_, keep)| **keep) {
        srr += s.x * s.x + s.y * s.y;
        sx += s.x;
        sy += s.y;
        b[0] += s.x * s.u + s.y * s.v;
        b[1] += -s.y * s.u + s.x * s.v;
        b[2] += s.u;
        b[3] += s.v;
        count += 1;
    }
    if count < 2 {
        return Err(MotionError::TooFewPoints {
            found: count,
            needed: 2,
            model: "similarity",
        });
    }
    let m = count as f64;
    #[rustfmt::skip]
    let n = [
        srr, 0.0, sx, sy,
        0.0, srr, -sy, sx,
        sx, -sy, m, 0.0,
        sy, sx, 0.0, m,
    ];
    let solved = solve_spd(4, &n, &[&b], "similarity")?;
    let p = &solved.solution[0];
    let a = [p[0], -p[1], p[2], p[1], p[0], p[3]];
    let mut ss = 0.0;
    for (s, _) in samples.iter().zip(inlier).filter(|(_, keep)| **keep) {
        let ru = s.u - (a[0] * s.x + a[1] * s.y + a[2]);
        let rv = s.v - (a[3] * s.x + a[4] * s.y + a[5]);
        ss += ru * ru + rv * rv;
    }
    let var = ss / (2.0 * m - 4.0).max(1.0);
    // J maps (α, β, tx, ty) to a
    let jac: [[f64; 4]; 6] = [
        [1.0, 0.0, 0.0, 0.0],
        [0.0, -1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ];
    let mut cov = [[0.0; 6]; 6];
    for (i, ji) in jac.iter().enumerate() {
        for (j, jj) in jac.iter().enumerate() {
            let mut acc = 0.0;
            for (k, jik) in ji.iter().enumerate() {
                for (l, jjl) in jj.iter().enumerate() {
                    acc += jik * solved.inverse[k * 4 + l] * jjl;
                }
            }
            cov[i][j] = var * acc;
        }
    }
    let (a, covariance) = unnormalise(a, cov, norm);
    Ok(Fitted {
        affine: Affine { a },
        covariance,
        rms: (ss / m).sqrt(),
    })
}

/// Median of `values` (upper median for an even count); reorders `values`.
pub(crate) fn median_in_place(values: &mut [f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let mid = values.len() / 2;
    let (_, m, _) = values.select_nth_unstable_by(mid, f64::total_cmp);
    *m
}

/// `median(r) + k·1.4826·MAD(r)`.
pub(crate) fn mad_threshold(residuals: &[f64], k: f64) -> f64 {
    let mut work = residuals.to_vec();
    let median = median_in_place(&mut work);
    for w in &mut work {
        *w = (*w - median).abs();
    }
    let mad = median_in_place(&mut work);
    median + k * MAD_TO_SIGMA * mad
}

type OnceFit = fn(&[Sample], &[bool], f64) -> Result<Fitted, MotionError>;

fn robust_fit(
    flow: &FlowField,
    config: &AffineFitConfig,
    needed: usize,
    model_name: &'static str,
    model: ModelKind,
    once: OnceFit,
) -> Result<MotionEstimate, MotionError> {
    config.validate()?;
    let (samples, norm) = gather(flow)?;
    if samples.len() < needed {
        return Err(MotionError::TooFewPoints {
            found: samples.len(),
            needed,
            model: model_name,
        });
    }
    let mut inlier = vec![true; samples.len()];
    let mut fitted = once(&samples, &inlier, norm)?;
    let mut residuals = vec![0.0; samples.len()];
    for _ in 0..config.max_rounds {
        let a = &fitted.affine;
        for (r, s) in residuals.iter_mut().zip(&samples) {
            let (u, v) = a.flow_at(s.x * norm, s.y * norm);
            *r = (s.u - u).hypot(s.v - v);
        }
        let threshold = mad_threshold(&residuals, config.mad_k).max(config.min_threshold_px);
        let next: Vec<bool> = residuals.iter().map(|r| *r <= threshold).collect();
        if next == inlier || next.iter().filter(|k| **k).count() < needed {
            break;
        }
        inlier = next;
        fitted = once(&samples, &inlier, norm)?;
    }
    Ok(MotionEstimate {
        affine: fitted.affine,
        covariance: fitted.covariance,
        n_points: samples.len(),
        n_inliers: inlier.iter().filter(|k| **k).count(),
        rms: fitted.rms,
        model,
        status: crate::Status::Ok,
        confidence: 0.0,
    })
}

impl MotionFit for AffineFit {
    fn fit(&self, flow: &FlowField) -> Result<MotionEstimate, MotionError> {
        robust_fit(
            flow,
            &self.config,
            3,
            "affine",
            ModelKind::Affine,
            fit_affine_once,
        )
    }
}

impl MotionFit for SimilarityFit {
    fn fit(&self, flow: &FlowField) -> Result<MotionEstimate, MotionError> {
        robust_fit(
            flow,
            &self.config,
            2,
            "similarity",
            ModelKind::Similarity,
            fit_similarity_once,
        )
    }
}
