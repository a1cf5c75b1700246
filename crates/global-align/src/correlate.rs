//! Whitened cross-power spectrum, its correlation surface, and the signed
//! sub-pixel peak with its confidence figures.

use realfft::num_complex::Complex32;

/// Half-width of the box around the main peak that the second peak and the
/// side-lobe statistics exclude (bins).
pub const PEAK_EXCLUSION_RADIUS: usize = 3;

/// Relative floor of the cross-power normalisation: bins whose product
/// magnitude is below this fraction of the mean are damped, not amplified.
const WHITENING_FLOOR_REL: f32 = 1e-3;
/// Absolute floor of the normalisation (an all-flat pair has no spectrum).
const WHITENING_FLOOR_ABS: f32 = 1e-20;

/// How strong a correlation peak is: the figures a caller uses to decide
/// whether to trust an estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Confidence {
    /// Signed peak of the whitened correlation, in `[−1, 1]`: close to 1 for
    /// identical images (bins whose power is far below the mean are damped,
    /// so a smooth image scores less), close to −1 for inverted contrast,
    /// ≈ 0 for unrelated ones (whose peak is ≈ 4.5 / √(pixels)). It reads as
    /// the fraction of the (weighted) spectrum that moves coherently.
    pub peak: f64,
    /// `|peak| / |second peak|`, the second peak taken outside a box of
    /// ±[`PEAK_EXCLUSION_RADIUS`] bins around the first: ≈ 1 when the peak is
    /// not unique.
    pub peak_ratio: f64,
    /// Peak-to-sidelobe ratio `(|peak| − μ)/σ` of the sign-corrected surface
    /// outside the exclusion box: the peak's height in noise standard
    /// deviations.
    pub psr: f64,
}

/// A located correlation peak.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Peak {
    /// Sub-pixel shift `(dx, dy)` in bins, signed (circular wrap undone).
    pub shift: [f64; 2],
    /// Confidence figures.
    pub confidence: Confidence,
}

/// `out = w · conj(a)·b / |conj(a)·b|` (whitened cross-power): its inverse
/// transform peaks at `d` when `b(x) = a(x − d)`.
pub(crate) fn cross_power(a: &[Complex32], b: &[Complex32], weight: &[f32], out: &mut [Complex32]) {
    let mut sum = 0.0f64;
    for ((o, x), y) in out.iter_mut().zip(a).zip(b) {
        let q = x.conj() * y;
        sum += f64::from(q.norm_sqr().sqrt());
        *o = q;
    }
    let floor =
        ((sum / out.len().max(1) as f64) as f32 * WHITENING_FLOOR_REL).max(WHITENING_FLOOR_ABS);
    for (o, w) in out.iter_mut().zip(weight) {
        let m = o.norm_sqr().sqrt();
        *o *= w / (m + floor);
    }
}

/// Signed circular index → shift: `i` for `i ≤ n/2`, `i − n` above.
fn signed(i: usize, n: usize) -> i64 {
    if i > n / 2 {
        i as i64 - n as i64
    } else {
        i as i64
    }
}

/// Circular distance between two indices.
fn circular_distance(a: usize, b: usize, n: usize) -> usize {
    let d = a.abs_diff(b);
    d.min(n - d)
}

/// Three-point parabola vertex offset in `[−0.5, 0.5]` (0 when not a maximum).
pub(crate) fn parabola(left: f64, centre: f64, right: f64) -> f64 {
    let curvature = left - 2.0 * centre + right;
    if curvature < 0.0 {
        (0.5 * (left - right) / curvature).clamp(-0.5, 0.5)
    } else {
        0.0
    }
}

/// The allowed indices `|signed(i)| ≤ limit` of a circular axis of `n`, as
/// up to two half-open ranges.
fn segments(n: usize, limit: usize) -> [(usize, usize); 2] {
    if 2 * limit + 1 >= n {
        [(0, n), (n, n)]
    } else {
        [(0, limit + 1), (n - limit, n)]
    }
}

/// The extreme of `|r|` over shifts with `|dx| ≤ limit_x`, `|dy| ≤ limit_y`
/// (`r` row-major `nx × ny`), refined by a parabola per axis, with its
/// confidence.
pub(crate) fn find_peak(r: &[f32], nx: usize, ny: usize, limit_x: usize, limit_y: usize) -> Peak {
    let (cols, rows) = (segments(nx, limit_x), segments(ny, limit_y));
    // Pass 1: the extreme, and the sums for the side-lobe statistics.
    let (mut best, mut best_x, mut best_y) = (-1.0f32, 0usize, 0usize);
    let (mut sum, mut sum_sq, mut count) = (0.0f64, 0.0f64, 0usize);
    for &(y0, y1) in &rows {
        for y in y0..y1 {
            let row = &r[y * nx..(y + 1) * nx];
            for &(x0, x1) in &cols {
                let (mut s, mut q) = (0.0f32, 0.0f32);
                for (x, &value) in row[x0..x1].iter().enumerate() {
                    s += value;
                    q += value * value;
                    if value.abs() > best {
                        best = value.abs();
                        best_x = x0 + x;
                        best_y = y;
                    }
                }
                sum += f64::from(s);
                sum_sq += f64::from(q);
                count += x1 - x0;
            }
        }
    }
    let centre = f64::from(r[best_y * nx + best_x]);
    let sign = if centre < 0.0 { -1.0 } else { 1.0 };
    let at = |x: usize, y: usize| sign * f64::from(r[y * nx + x]);
    let (left, right) = ((best_x + nx - 1) % nx, (best_x + 1) % nx);
    let (up, down) = ((best_y + ny - 1) % ny, (best_y + 1) % ny);
    let peak_value = sign * centre;
    let fx = parabola(at(left, best_y), peak_value, at(right, best_y));
    let fy = parabola(at(best_x, up), peak_value, at(best_x, down));

    // Pass 2: the second peak outside the exclusion box; the box's own
    // samples leave the sums.
    let in_range =
        |i: usize, segs: &[(usize, usize); 2]| segs.iter().any(|&(a, b)| i >= a && i < b);
    let mut second = 0.0f32;
    for &(y0, y1) in &rows {
        for y in y0..y1 {
            let row = &r[y * nx..(y + 1) * nx];
            let near_y = circular_distance(y, best_y, ny) <= PEAK_EXCLUSION_RADIUS;
            for &(x0, x1) in &cols {
                if near_y {
                    for (x, &value) in row.iter().enumerate().take(x1).skip(x0) {
                        if circular_distance(x, best_x, nx) > PEAK_EXCLUSION_RADIUS {
                            second = second.max(value.abs());
                        }
                    }
                } else {
                    second = row[x0..x1].iter().fold(second, |m, v| m.max(v.abs()));
                }
            }
        }
    }
    let radius = PEAK_EXCLUSION_RADIUS.min(nx / 2).min(ny / 2);
    let mut seen = Vec::with_capacity((2 * radius + 1) * (2 * radius + 1));
    for dy in 0..=2 * radius {
        let y = (best_y + ny + dy - radius) % ny;
        for dx in 0..=2 * radius {
            let x = (best_x + nx + dx - radius) % nx;
            if in_range(x, &cols) && in_range(y, &rows) && !seen.contains(&(x, y)) {
                seen.push((x, y));
                let value = f64::from(r[y * nx + x]);
                sum -= value;
                sum_sq -= value * value;
                count -= 1;
            }
        }
    }
    let (peak_ratio, psr) = if count > 1 && peak_value.is_finite() && peak_value > 0.0 {
        let mean = sign * sum / count as f64;
        let std = (sum_sq / count as f64 - mean * mean).max(0.0).sqrt();
        (
            peak_value / f64::from(second).max(f64::MIN_POSITIVE),
            (peak_value - mean) / std.max(f64::MIN_POSITIVE),
        )
    } else {
        (1.0, 0.0)
    };
    let (peak_ratio, psr) = if peak_ratio.is_finite() && psr.is_finite() {
        (peak_ratio, psr)
    } else {
        (1.0, 0.0)
    };
    Peak {
        shift: [
            signed(best_x, nx) as f64 + fx,
            signed(best_y, ny) as f64 + fy,
        ],
        confidence: Confidence {
            peak: centre,
            peak_ratio: peak_ratio.min(MAX_FIGURE),
            psr: psr.min(MAX_FIGURE),
        },
    }
}

/// Cap of the ratio figures (a flawless synthetic match has no side lobes).
const MAX_FIGURE: f64 = 1e6;

/// The weight of each half-spectrum bin: a Gaussian low-pass that makes the
/// correlation peak a Gaussian of `sigma` bins (0 = no smoothing), scaled so
/// that identical images give a peak of exactly 1.
pub(crate) fn peak_weights(nx: usize, ny: usize, sigma: f64) -> Vec<f32> {
    let hx = nx / 2 + 1;
    let mut weight = vec![0.0f32; hx * ny];
    let mut total = 0.0f64;
    let c = 2.0 * std::f64::consts::PI * std::f64::consts::PI * sigma * sigma;
    for kx in 0..hx {
        let fx = kx as f64 / nx as f64;
        // Bins kx = 0 (and nx/2 for even nx) stand for themselves, the others
        // for their conjugate twin too.
        let multiplicity = if kx == 0 || (nx.is_multiple_of(2) && kx == nx / 2) {
            1.0
        } else {
            2.0
        };
        for ky in 0..ny {
            let fy = signed(ky, ny) as f64 / ny as f64;
            let w = (-c * (fx * fx + fy * fy)).exp();
            weight[kx * ny + ky] = w as f32;
            total += multiplicity * w;
        }
    }
    // The mean-free images have no DC: drop the bin rather than whiten noise.
    total -= f64::from(weight[0]);
    weight[0] = 0.0;
    let mean = total / (nx * ny) as f64;
    for w in &mut weight {
        *w = (f64::from(*w) / mean) as f32;
    }
    weight
}
