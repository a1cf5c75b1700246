//! Thick anti-aliased polylines (roads, rivers) merged by maximum coverage
//! and blended once, and the wandering paths they follow across the map.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Coverage of thick polylines, merged by maximum, then blended once. Stored
/// sparsely (one column span per touched row) so a road across the map
/// touches only its own pixels' memory.
pub(super) struct Strokes {
    width: usize,
    height: usize,
    /// Per row: first column of the span and the span's coverage.
    rows: Vec<(usize, Vec<f32>)>,
    touched: Vec<usize>,
}

impl Strokes {
    pub(super) fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            rows: vec![(0, Vec::new()); height],
            touched: Vec::new(),
        }
    }

    /// The coverage of row `y`, columns `[x0, x1)`, growing the row's span.
    pub(super) fn span(&mut self, y: usize, x0: usize, x1: usize) -> &mut [f32] {
        let (lo, data) = &mut self.rows[y];
        if data.is_empty() {
            self.touched.push(y);
            *lo = x0;
            data.resize(x1 - x0, 0.0);
        } else {
            let hi = *lo + data.len();
            if x0 < *lo {
                // grow to the left by at least the span's length (up to
                // column 0), so a stroke drawn leftwards copies the span a
                // logarithmic number of times; the extra columns hold zero
                // coverage, which `blend` skips
                let extra = (*lo - x0).max(data.len()).min(*lo);
                let new_lo = *lo - extra;
                let mut grown = vec![0.0; hi.max(x1) - new_lo];
                grown[extra..extra + data.len()].copy_from_slice(data);
                *data = grown;
                *lo = new_lo;
            } else if x1 > hi {
                data.resize(x1 - *lo, 0.0);
            }
        }
        &mut data[x0 - *lo..x1 - *lo]
    }

    /// Add a segment from `p` to `q` of half-width `half` (pixels), with
    /// one-pixel anti-aliasing.
    pub(super) fn segment(&mut self, p: [f32; 2], q: [f32; 2], half: f32) {
        let reach = half + 1.0;
        let x0 = (p[0].min(q[0]) - reach).floor().max(0.0) as usize;
        let y0 = (p[1].min(q[1]) - reach).floor().max(0.0) as usize;
        let x1 = ((p[0].max(q[0]) + reach).ceil().max(0.0) as usize).min(self.width);
        let y1 = ((p[1].max(q[1]) + reach).ceil().max(0.0) as usize).min(self.height);
        if x0 >= x1 || y0 >= y1 {
            return;
        }
        let d = [q[0] - p[0], q[1] - p[1]];
        let length2 = (d[0] * d[0] + d[1] * d[1]).max(1e-12);
        for y in y0..y1 {
            // the columns this row of the segment's capsule can reach
            let ry = y as f32 - p[1];
            let (lo, hi) = if d[1].abs() > 1e-6 {
                let t0 = ((ry - reach) / d[1]).clamp(0.0, 1.0);
                let t1 = ((ry + reach) / d[1]).clamp(0.0, 1.0);
                let (a, b) = (p[0] + t0 * d[0], p[0] + t1 * d[0]);
                let slack = reach * (1.0 + (d[0] / d[1]).abs());
                (a.min(b) - slack, a.max(b) + slack)
            } else {
                (p[0].min(q[0]) - reach, p[0].max(q[0]) + reach)
            };
            let cx0 = (lo.floor().max(x0 as f32) as usize).max(x0);
            let cx1 = (hi.ceil().max(0.0) as usize).min(x1);
            if cx0 >= cx1 {
                continue;
            }
            let row = self.span(y, cx0, cx1);
            for (k, c) in row.iter_mut().enumerate() {
                let r = [(cx0 + k) as f32 - p[0], ry];
                let t = ((r[0] * d[0] + r[1] * d[1]) / length2).clamp(0.0, 1.0);
                let e = [r[0] - t * d[0], r[1] - t * d[1]];
                let distance = (e[0] * e[0] + e[1] * e[1]).sqrt();
                let coverage = (half + 0.5 - distance).clamp(0.0, 1.0);
                if coverage > *c {
                    *c = coverage;
                }
            }
        }
    }

    pub(super) fn polyline(&mut self, points: &[[f32; 2]], halves: &[f32]) {
        for (k, pair) in points.windows(2).enumerate() {
            self.segment(pair[0], pair[1], halves[k.min(halves.len() - 1)]);
        }
    }

    /// Blend `value ← value + coverage · (tone(x, y, value) − value)` and clear.
    pub(super) fn blend(&mut self, plane: &mut [f32], tone: impl Fn(usize, usize, f32) -> f32) {
        for &y in &self.touched {
            let (lo, data) = &mut self.rows[y];
            let row = &mut plane[y * self.width..(y + 1) * self.width];
            for (k, &c) in data.iter().enumerate() {
                if c > 0.0 {
                    let x = *lo + k;
                    let v = row[x];
                    row[x] = v + c * (tone(x, y, v) - v);
                }
            }
            data.clear();
        }
        self.touched.clear();
    }
}

/// A wandering path from a random point on the map's border across it.
pub(super) fn crossing_path(
    width: f32,
    height: f32,
    step: f32,
    wander: f32,
    meander: Option<(f32, f32)>,
    rng: &mut ChaCha8Rng,
) -> Vec<[f32; 2]> {
    let side = rng.random_range(0..4);
    let along: f32 = rng.random_range(0.1..0.9);
    let (start, heading) = match side {
        0 => ([along * width, -step], std::f32::consts::FRAC_PI_2),
        1 => ([width + step, along * height], std::f32::consts::PI),
        2 => ([along * width, height + step], -std::f32::consts::FRAC_PI_2),
        _ => ([-step, along * height], 0.0),
    };
    let base = heading + 0.6 * (rng.random::<f32>() - 0.5);
    let phase: f32 = rng.random::<f32>() * std::f32::consts::TAU;
    let mut drift = 0.0_f32;
    let mut points = vec![start];
    let mut p = start;
    let limit = ((width + height) * 3.0 / step) as usize;
    for k in 0..limit {
        drift += wander * (rng.random::<f32>() - 0.5);
        drift = drift.clamp(-0.7, 0.7);
        let bend = meander.map_or(0.0, |(amplitude, wavelength)| {
            amplitude * (k as f32 * step / wavelength * std::f32::consts::TAU + phase).sin()
        });
        let h = base + drift + bend;
        p = [p[0] + step * h.cos(), p[1] + step * h.sin()];
        points.push(p);
        let margin = 4.0 * step;
        if p[0] < -margin || p[1] < -margin || p[0] > width + margin || p[1] > height + margin {
            break;
        }
    }
    points
}
