//! The Lucas–Kanade estimator: grid, pyramids, per-point refinement.

use rayon::prelude::*;

use entropy_image::pyramid::{Level, binomial_pyramid};
use entropy_image::sample::BilinearWeights;

use crate::{
    FlowError, FlowEstimator, FlowField, FlowPoint, Gradient, InvalidReason, LkConfig, Mapped, Par,
    PointSelection, PointStatus,
};

/// Pyramidal Lucas–Kanade (Bouguet) with a Gaussian window; with
/// [`LkConfig::paper`] the paper's single closed-form step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LucasKanade {
    config: LkConfig,
}

impl LucasKanade {
    /// An estimator with a checked configuration.
    ///
    /// # Errors
    /// [`FlowError::InvalidParameter`] for a field outside its domain.
    pub fn new(config: LkConfig) -> Result<Self, FlowError> {
        config.validate()?;
        Ok(Self { config })
    }

    /// The paper's single-step estimator, [`LkConfig::paper`].
    #[must_use]
    pub fn paper() -> Self {
        Self {
            config: LkConfig::paper(),
        }
    }

    /// The configuration in use.
    #[must_use]
    pub fn config(&self) -> &LkConfig {
        &self.config
    }

    /// The grid points (plane pixels `(x, y)`) this estimator examines on a
    /// `width × height` plane: spacing [`LkConfig::grid_spacing`], a margin of
    /// one window radius, the grid centred in the remaining span.
    #[must_use]
    pub fn grid(&self, width: usize, height: usize) -> Vec<(usize, usize)> {
        let (xs, ys) = (self.axis(width), self.axis(height));
        ys.iter()
            .flat_map(|&y| xs.iter().map(move |&x| (x, y)))
            .collect()
    }

    /// Grid positions along one axis of `len` pixels.
    fn axis(&self, len: usize) -> Vec<usize> {
        let r = self.config.window_radius;
        if len < 2 * r + 1 {
            return Vec::new();
        }
        let span = len - 1 - 2 * r;
        let s = self.config.grid_spacing;
        let n = span / s + 1;
        let start = r + (span - (n - 1) * s) / 2;
        (0..n).map(|k| start + k * s).collect()
    }

    fn check(&self, reference: &Mapped, live: &Mapped) -> Result<(), FlowError> {
        self.config.validate()?;
        let (rp, lp) = (&reference.plane, &live.plane);
        if rp.dimensions() != lp.dimensions() {
            return Err(FlowError::SizeMismatch {
                reference_w: rp.width(),
                reference_h: rp.height(),
                live_w: lp.width(),
                live_h: lp.height(),
            });
        }
        let (rm, lm) = (&reference.map, &live.map);
        if rm != lm {
            return Err(FlowError::MapMismatch {
                reference_origin: rm.origin,
                reference_step: rm.step,
                reference_source: rm.source_size,
                live_origin: lm.origin,
                live_step: lm.step,
                live_source: lm.source_size,
            });
        }
        let r = self.config.window_radius;
        let window = 2 * r + 1;
        let (w, h) = (rp.width() as usize, rp.height() as usize);
        if w < window || h < window {
            return Err(FlowError::PlaneTooSmall {
                width: rp.width(),
                height: rp.height(),
                window,
                radius: r,
            });
        }
        // Level l has ⌈n / 2^l⌉ samples per axis; the coarsest must hold a window.
        let mut max_levels = 1;
        let (mut cw, mut ch) = (w, h);
        while cw.div_ceil(2) >= window && ch.div_ceil(2) >= window {
            cw = cw.div_ceil(2);
            ch = ch.div_ceil(2);
            max_levels += 1;
        }
        if self.config.levels > max_levels {
            return Err(FlowError::PyramidTooDeep {
                levels: self.config.levels,
                width: rp.width(),
                height: rp.height(),
                radius: r,
                max_levels,
            });
        }
        for (plane, name) in [(rp, "reference"), (lp, "live")] {
            if let Some(index) = plane.as_raw().iter().position(|v| !v.is_finite()) {
                return Err(FlowError::NonFinite {
                    plane: name,
                    x: (index % w) as u32,
                    y: (index / w) as u32,
                });
            }
        }
        Ok(())
    }
}

impl FlowEstimator for LucasKanade {
    fn estimate(
        &self,
        reference: &Mapped,
        live: &Mapped,
        par: Par,
    ) -> Result<FlowField, FlowError> {
        self.check(reference, live)?;
        let cfg = &self.config;
        let (w, h) = (
            reference.plane.width() as usize,
            reference.plane.height() as usize,
        );
        let pad = cfg.window_radius + 2;
        let build = || {
            let levels = binomial_pyramid(Level::from_mapped(reference, pad), cfg.levels);
            let grads = levels.iter().map(|l| gradients(l, cfg.gradient)).collect();
            (levels, grads)
        };
        let build_live = || binomial_pyramid(Level::from_mapped(live, pad), cfg.levels);
        let ((ref_levels, grads), live_levels): (ReferencePyramid, Vec<Level>) = match par {
            Par::Seq => (build(), build_live()),
            Par::Rayon(_) => rayon::join(build, build_live),
        };
        let tracker = Tracker {
            cfg,
            window: window_weights(cfg.window_radius, cfg.window_sigma),
            reference: &ref_levels,
            grads: &grads,
            live: &live_levels,
        };
        let (xs, ys) = (self.axis(w), self.axis(h));
        let tasks = par.tasks();

        // Coarse levels: the grid thinned by 2 per level (spacing
        // `grid_spacing` in that level's pixels), each point starting from
        // twice the result of its nearest coarser point.
        let mut guesses: Vec<(f32, f32)> = Vec::new();
        let (mut coarse_nx, mut coarse_ny) = (0_usize, 0_usize);
        for level in (1..cfg.levels).rev() {
            let stride = 1 << level;
            let lxs: Vec<usize> = xs.iter().copied().step_by(stride).collect();
            let lys: Vec<usize> = ys.iter().copied().step_by(stride).collect();
            let (nx, ny) = (lxs.len(), lys.len());
            let mut out = vec![(0.0_f32, 0.0_f32); nx * ny];
            let parent = &guesses;
            let scale = 1.0 / stride as f32;
            let run = |first: usize, out: &mut [(f32, f32)], scratch: &mut Scratch| {
                for (offset, slot) in out.iter_mut().enumerate() {
                    let index = first + offset;
                    let (jx, jy) = (index % nx, index / nx);
                    let guess = inherited(parent, coarse_nx, coarse_ny, jx, jy);
                    let (px, py) = (lxs[jx] as f32 * scale, lys[jy] as f32 * scale);
                    *slot = match tracker.refine(level, px, py, guess, scratch) {
                        LevelOutcome::Done(d) => d,
                        LevelOutcome::Failed(_) => guess,
                    };
                }
            };
            for_chunks(&mut out, tasks, cfg.window_radius, run);
            guesses = out;
            coarse_nx = nx;
            coarse_ny = ny;
        }

        // Finest level: every grid point, with its final status.
        let map = &reference.map;
        let placeholder = FlowPoint {
            x: 0.0,
            y: 0.0,
            u: 0.0,
            v: 0.0,
            status: PointStatus::Invalid(InvalidReason::Diverged),
        };
        let nx = xs.len();
        let mut points = vec![placeholder; nx * ys.len()];
        let parent = &guesses;
        let run = |first: usize, out: &mut [FlowPoint], scratch: &mut Scratch| {
            for (offset, point) in out.iter_mut().enumerate() {
                let index = first + offset;
                let (jx, jy) = (index % nx, index / nx);
                let (x, y) = (xs[jx], ys[jy]);
                let (sx, sy) = map.to_source(x as f64, y as f64);
                let status = if cfg.points == PointSelection::NonZeroReference
                    && reference.plane.as_raw()[y * w + x] == 0.0
                {
                    Err(InvalidReason::ZeroPlane)
                } else {
                    let guess = inherited(parent, coarse_nx, coarse_ny, jx, jy);
                    match tracker.refine(0, x as f32, y as f32, guess, scratch) {
                        LevelOutcome::Done(d) => Ok(d),
                        LevelOutcome::Failed(reason) => Err(reason),
                    }
                };
                *point = match status {
                    Ok((u, v)) => FlowPoint {
                        x: sx as f32,
                        y: sy as f32,
                        u: (f64::from(u) * map.step[0]) as f32,
                        v: (f64::from(v) * map.step[1]) as f32,
                        status: PointStatus::Valid,
                    },
                    Err(reason) => FlowPoint {
                        x: sx as f32,
                        y: sy as f32,
                        u: 0.0,
                        v: 0.0,
                        status: PointStatus::Invalid(reason),
                    },
                };
            }
        };
        for_chunks(&mut points, tasks, cfg.window_radius, run);
        Ok(FlowField {
            source_size: map.source_size,
            points,
        })
    }
}

/// Reference levels and their `(∂x, ∂y)` gradients.
type ReferencePyramid = (Vec<Level>, Vec<(Level, Level)>);

/// Twice the result of the nearest point of the next coarser grid (which
/// holds every second point of this one), or zero at the coarsest level.
fn inherited(parent: &[(f32, f32)], nx: usize, ny: usize, jx: usize, jy: usize) -> (f32, f32) {
    if parent.is_empty() {
        return (0.0, 0.0);
    }
    let px = jx.div_ceil(2).min(nx - 1);
    let py = jy.div_ceil(2).min(ny - 1);
    let (u, v) = parent[py * nx + px];
    (2.0 * u, 2.0 * v)
}

/// Run `work(first_index, chunk, scratch)` over `tasks` contiguous chunks of
/// `out`, on rayon when `tasks > 1`. Every item is computed by the same code
/// whatever the split, so the results do not depend on `tasks`.
fn for_chunks<T, F>(out: &mut [T], tasks: usize, radius: usize, work: F)
where
    T: Send,
    F: Fn(usize, &mut [T], &mut Scratch) + Sync,
{
    if tasks <= 1 || out.len() < 2 {
        work(0, out, &mut Scratch::new(radius));
        return;
    }
    let chunk = out.len().div_ceil(tasks);
    out.par_chunks_mut(chunk)
        .enumerate()
        .for_each(|(k, part)| work(k * chunk, part, &mut Scratch::new(radius)));
}

/// The squared Gaussian window `W²` over `(2r+1)²` pixels, row-major,
/// normalised to `ΣW² = 1`.
fn window_weights(radius: usize, sigma: f32) -> Vec<f32> {
    let r = radius as isize;
    let s2 = f64::from(sigma) * f64::from(sigma);
    let mut w2: Vec<f64> = Vec::with_capacity((2 * radius + 1).pow(2));
    for dy in -r..=r {
        for dx in -r..=r {
            let d2 = (dx * dx + dy * dy) as f64;
            // W = exp(−d²/2σ²), so W² = exp(−d²/σ²).
            w2.push((-d2 / s2).exp());
        }
    }
    let total: f64 = w2.iter().sum();
    w2.iter().map(|v| (v / total) as f32).collect()
}

/// Per-task buffers: the reference patch, its weighted gradients, the
/// live patch.
struct Scratch {
    intensity: Vec<f32>,
    grad_x: Vec<f32>,
    grad_y: Vec<f32>,
    weighted_gx: Vec<f32>,
    weighted_gy: Vec<f32>,
    error: Vec<f32>,
}

impl Scratch {
    fn new(radius: usize) -> Self {
        let n = (2 * radius + 1).pow(2);
        Self {
            intensity: vec![0.0; n],
            grad_x: vec![0.0; n],
            grad_y: vec![0.0; n],
            weighted_gx: vec![0.0; n],
            weighted_gy: vec![0.0; n],
            error: vec![0.0; n],
        }
    }
}

/// The spatial gradients `(∂x, ∂y)` of a level, per level pixel.
fn gradients(level: &Level, kind: Gradient) -> (Level, Level) {
    match kind {
        Gradient::Central => level.central_gradients([0.5, 0.5]),
        Gradient::Scharr => level.scharr_gradients(),
    }
}

/// `Σ a·b` with eight interleaved partial sums (vectorisable, and the same
/// order of operations on every call).
#[inline]
fn dot(a: &[f32], b: &[f32]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut lanes = [0.0_f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..8 {
            lanes[k] += x[k] * y[k];
        }
    }
    let mut tail = 0.0_f32;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    lanes.iter().map(|&v| f64::from(v)).sum::<f64>() + f64::from(tail)
}

struct Tracker<'a> {
    cfg: &'a LkConfig,
    window: Vec<f32>,
    reference: &'a [Level],
    grads: &'a [(Level, Level)],
    live: &'a [Level],
}

/// What one pyramid level's refinement ended with.
enum LevelOutcome {
    /// Refined (or skipped at a coarse level); the displacement so far.
    Done((f32, f32)),
    /// No estimate at this level.
    Failed(InvalidReason),
}

impl Tracker<'_> {
    /// Refine the displacement `guess` (this level's pixels) of reference
    /// position `(px, py)` on one level: Bouguet's inner loop. With one
    /// iteration and a zero guess it is the paper's closed-form estimate
    /// `u = (AᵀW²A)⁻¹ AᵀW²B` (eq. 6).
    fn refine(
        &self,
        level: usize,
        px: f32,
        py: f32,
        guess: (f32, f32),
        scratch: &mut Scratch,
    ) -> LevelOutcome {
        let finest = level == 0;
        let r = self.cfg.window_radius;
        let (reference, (grad_x, grad_y), live) = (
            &self.reference[level],
            &self.grads[level],
            &self.live[level],
        );

        // Reference patch, its weighted gradients W²∇H and G = AᵀW²A (eq. 6–7).
        let at = BilinearWeights::at(px, py);
        if !(at.window(reference, r, &mut scratch.intensity)
            && at.window(grad_x, r, &mut scratch.grad_x)
            && at.window(grad_y, r, &mut scratch.grad_y))
        {
            return LevelOutcome::Failed(InvalidReason::OutOfBounds);
        }
        for (((wx, wy), (gx, gy)), w2) in scratch
            .weighted_gx
            .iter_mut()
            .zip(scratch.weighted_gy.iter_mut())
            .zip(scratch.grad_x.iter().zip(&scratch.grad_y))
            .zip(&self.window)
        {
            *wx = w2 * gx;
            *wy = w2 * gy;
        }
        let gxx = dot(&scratch.weighted_gx, &scratch.grad_x);
        let gxy = dot(&scratch.weighted_gx, &scratch.grad_y);
        let gyy = dot(&scratch.weighted_gy, &scratch.grad_y);
        let half_trace = 0.5 * (gxx + gyy);
        let min_eigenvalue = half_trace - (0.25 * (gxx - gyy).powi(2) + gxy * gxy).sqrt();
        let det = gxx * gyy - gxy * gxy;
        if !(min_eigenvalue >= f64::from(self.cfg.min_eigenvalue)
            && min_eigenvalue > 0.0
            && det > 0.0)
        {
            return LevelOutcome::Failed(InvalidReason::SmallEigenvalue {
                min_eigenvalue: min_eigenvalue as f32,
            });
        }

        // Live window bounds: wholly inside the plane at the finest level;
        // at coarse levels inside the replicated padding (the window's samples
        // `⌊q⌋ − r ..= ⌊q⌋ + r + 1` stay within `−pad ..= len − 1 + pad`).
        let (w, h, rf) = (live.width() as f32, live.height() as f32, r as f32);
        let (lo_x, hi_x, lo_y, hi_y) = if finest {
            (rf, w - 1.0 - rf, rf, h - 1.0 - rf)
        } else {
            let pad = live.pad() as f32;
            (rf - pad, w - 2.0 + pad - rf, rf - pad, h - 2.0 + pad - rf)
        };
        let inside = |qx: f32, qy: f32| qx >= lo_x && qx <= hi_x && qy >= lo_y && qy <= hi_y;
        let (inv_xx, inv_xy, inv_yy) = (gyy / det, -gxy / det, gxx / det);
        let eps2 = self.cfg.epsilon * self.cfg.epsilon;
        let (mut dx, mut dy) = guess;
        for _ in 0..self.cfg.iterations {
            let (qx, qy) = (px + dx, py + dy);
            if !inside(qx, qy) {
                return if finest {
                    LevelOutcome::Failed(InvalidReason::OutOfBounds)
                } else {
                    LevelOutcome::Done((dx, dy))
                };
            }
            // B = −H_t = H_ref − H_live at the current guess (eq. 7).
            if !BilinearWeights::at(qx, qy).window(live, r, &mut scratch.error) {
                return LevelOutcome::Failed(InvalidReason::OutOfBounds);
            }
            for (e, i) in scratch.error.iter_mut().zip(&scratch.intensity) {
                *e = i - *e;
            }
            let bx = dot(&scratch.error, &scratch.weighted_gx);
            let by = dot(&scratch.error, &scratch.weighted_gy);
            let step_x = (inv_xx * bx + inv_xy * by) as f32;
            let step_y = (inv_xy * bx + inv_yy * by) as f32;
            if !(step_x.is_finite() && step_y.is_finite()) {
                return LevelOutcome::Failed(InvalidReason::Diverged);
            }
            dx += step_x;
            dy += step_y;
            if step_x * step_x + step_y * step_y < eps2 {
                break;
            }
        }
        if finest && !inside(px + dx, py + dy) {
            return LevelOutcome::Failed(InvalidReason::OutOfBounds);
        }
        LevelOutcome::Done((dx, dy))
    }
}
