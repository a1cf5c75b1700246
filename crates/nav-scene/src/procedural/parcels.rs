//! Field parcels: Voronoi cells of a jittered grid of sites, each one or
//! two fields (land use, tone, row direction and period) with hedges and
//! tracks on some boundaries.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::base::BLOCK;
use super::noise::{Fbm, floor_fast};

#[derive(Clone, Copy)]
pub(super) struct Field {
    pub(super) tone: f32,
    pub(super) micro_amplitude: f32,
    pub(super) stripe_amplitude: f32,
    /// Stripe phase per pixel along x and y (direction / period).
    pub(super) stripe_step: [f32; 2],
    pub(super) stripe_phase: f32,
}

/// Voronoi parcels over a jittered grid of sites.
pub(super) struct Parcels {
    pub(super) cell: f32,
    /// Grid of sites with a margin of one cell: site of grid cell (a, b) is
    /// at index (a + 1) + (b + 1)·stride.
    pub(super) stride: usize,
    pub(super) rows: usize,
    pub(super) sites: Vec<[f32; 2]>,
    pub(super) parcels: Vec<Parcel>,
}

/// A Voronoi cell, optionally split in two fields by a straight line
/// `normal · p = offset` (side `>` is `second`).
pub(super) struct Parcel {
    pub(super) first: Field,
    pub(super) second: Field,
    pub(super) normal: [f32; 2],
    pub(super) offset: f32,
    pub(super) split_boundary: Boundary,
}

impl Parcel {
    /// The field at `(x, y)` and the distance to the split line.
    #[inline]
    pub(super) fn field_at(&self, x: f32, y: f32) -> (&Field, f32) {
        let signed = self.normal[0] * x + self.normal[1] * y - self.offset;
        let field = if signed > 0.0 {
            &self.second
        } else {
            &self.first
        };
        (field, signed.abs())
    }
}

/// What a field boundary looks like.
#[derive(Clone, Copy, PartialEq)]
pub(super) enum Boundary {
    Plain,
    Hedge,
    Track,
}

impl Parcels {
    pub(super) fn new(
        cell: f32,
        width: usize,
        height: usize,
        landuse: &Fbm,
        rng: &mut ChaCha8Rng,
    ) -> Self {
        let cell = cell.max(4.0);
        let span_x = width.max(width.div_ceil(BLOCK) * BLOCK) as f32;
        let span_y = height.max(height.div_ceil(BLOCK) * BLOCK) as f32;
        let cells_x = (span_x / cell) as usize + 1;
        let cells_y = (span_y / cell) as usize + 1;
        let stride = cells_x + 2;
        let rows = cells_y + 2;
        let mut sites = Vec::with_capacity(stride * rows);
        let mut parcels = Vec::with_capacity(stride * rows);
        for b in 0..rows {
            for a in 0..stride {
                let jitter = 0.85;
                let sx = (a as f32 - 1.0 + 0.5 + jitter * (rng.random::<f32>() - 0.5)) * cell;
                let sy = (b as f32 - 1.0 + 0.5 + jitter * (rng.random::<f32>() - 0.5)) * cell;
                sites.push([sx, sy]);
                let use_here = landuse.sample(sx, sy);
                let first = random_field(use_here, rng);
                let second = random_field(use_here, rng);
                let (normal, offset) = if rng.random::<f32>() < 0.55 {
                    let angle = rng.random::<f32>() * std::f32::consts::PI;
                    let (sin, cos) = angle.sin_cos();
                    let shift = 0.3 * cell * (rng.random::<f32>() - 0.5);
                    ([cos, sin], cos * sx + sin * sy + shift)
                } else {
                    ([0.0, 0.0], 1.0e9)
                };
                let split_boundary = match rng.random_range(0..4) {
                    0 => Boundary::Hedge,
                    1 => Boundary::Track,
                    _ => Boundary::Plain,
                };
                parcels.push(Parcel {
                    first,
                    second,
                    normal,
                    offset,
                    split_boundary,
                });
            }
        }
        Self {
            cell,
            stride,
            rows,
            sites,
            parcels,
        }
    }

    /// Nearest site's label only.
    #[inline]
    pub(super) fn nearest(&self, x: f32, y: f32) -> usize {
        let (a, b) = self.grid_cell(x, y);
        let mut best = (usize::MAX, f32::INFINITY);
        for row in b - 1..=b + 1 {
            for label in row * self.stride + a - 1..=row * self.stride + a + 1 {
                let [sx, sy] = self.sites[label];
                let d = (x - sx) * (x - sx) + (y - sy) * (y - sy);
                if d < best.1 {
                    best = (label, d);
                }
            }
        }
        best.0
    }

    /// Grid cell (with the margin offset) of a point, clamped so that its
    /// 3 × 3 neighbourhood exists.
    #[inline]
    pub(super) fn grid_cell(&self, x: f32, y: f32) -> (usize, usize) {
        let a =
            (floor_fast(x / self.cell) as isize + 1).clamp(1, self.stride as isize - 2) as usize;
        let b = (floor_fast(y / self.cell) as isize + 1).clamp(1, self.rows as isize - 2) as usize;
        (a, b)
    }

    /// The sites that can be nearest, or second nearest within `margin`
    /// pixels of an edge, for some pixel of the rectangle `[x0, x1] × [y0, y1]`:
    /// site `j` is kept when its distance to the rectangle is at most
    /// `min_k (farthest corner distance of k) + 2·margin` (the second nearest
    /// `d2` of a pixel within `e` of the bisector has `d2 − d1 ≤ 2e`).
    pub(super) fn candidates(
        &self,
        x0: f32,
        y0: f32,
        x1: f32,
        y1: f32,
        margin: f32,
        out: &mut [u32; 9],
    ) -> usize {
        let (a, b) = self.grid_cell(0.5 * (x0 + x1), 0.5 * (y0 + y1));
        let mut near = [0.0_f32; 9];
        let mut labels = [0_u32; 9];
        let mut best_far = f32::INFINITY;
        let mut k = 0;
        for row in b - 1..=b + 1 {
            for label in row * self.stride + a - 1..=row * self.stride + a + 1 {
                let [sx, sy] = self.sites[label];
                let dx = (x0 - sx).max(sx - x1).max(0.0);
                let dy = (y0 - sy).max(sy - y1).max(0.0);
                let fx = (sx - x0).abs().max((sx - x1).abs());
                let fy = (sy - y0).abs().max((sy - y1).abs());
                near[k] = (dx * dx + dy * dy).sqrt();
                best_far = best_far.min((fx * fx + fy * fy).sqrt());
                labels[k] = label as u32;
                k += 1;
            }
        }
        let mut n = 0;
        for k in 0..9 {
            if near[k] <= best_far + 2.0 * margin {
                out[n] = labels[k];
                n += 1;
            }
        }
        n
    }

    /// Nearest and second nearest among `candidates` (at least two).
    #[inline]
    pub(super) fn nearest_two_among(
        &self,
        candidates: &[u32],
        x: f32,
        y: f32,
    ) -> (usize, f32, usize, f32) {
        let mut best = (usize::MAX, f32::INFINITY);
        let mut second = (usize::MAX, f32::INFINITY);
        for &label in candidates {
            let label = label as usize;
            let [sx, sy] = self.sites[label];
            let d = (x - sx) * (x - sx) + (y - sy) * (y - sy);
            if d < best.1 {
                second = best;
                best = (label, d);
            } else if d < second.1 {
                second = (label, d);
            }
        }
        (best.0, best.1, second.0, second.1)
    }

    pub(super) fn boundary_between(&self, a: usize, b: usize) -> Boundary {
        let (lo, hi) = if a < b { (a, b) } else { (b, a) };
        let h =
            hash32((lo as u32).wrapping_mul(0x9E37_79B9) ^ (hi as u32).wrapping_add(0x7F4A_7C15));
        match h % 8 {
            0..=2 => Boundary::Hedge,
            3 => Boundary::Track,
            _ => Boundary::Plain,
        }
    }
}

pub(super) fn random_field(landuse: f32, rng: &mut ChaCha8Rng) -> Field {
    let angle = if rng.random::<f32>() < 0.6 {
        // most parcels are farmed roughly along the grid
        (rng.random_range(0..4) as f32) * std::f32::consts::FRAC_PI_2
            + 0.15 * (rng.random::<f32>() - 0.5)
    } else {
        rng.random::<f32>() * std::f32::consts::PI
    };
    let u: f32 = rng.random();
    let t: f32 = rng.random();
    // (tone, micro amplitude, stripe amplitude, stripe period px)
    let (tone, micro, stripes, period) = if landuse < -0.4 || u < 0.06 {
        // forest: dark, strong canopy texture
        (0.13 + 0.08 * t, 0.16, 0.0, 4.0)
    } else if u < 0.30 {
        // ploughed soil: mid tone, strong furrows
        (0.38 + 0.14 * t, 0.05, 0.06, 2.5 + 2.0 * rng.random::<f32>())
    } else if u < 0.62 {
        // green crop in rows
        (
            0.24 + 0.14 * t,
            0.06,
            0.035,
            3.0 + 3.0 * rng.random::<f32>(),
        )
    } else if u < 0.80 {
        // stubble / dry: bright, faint rows
        (0.56 + 0.18 * t, 0.05, 0.03, 4.0 + 4.0 * rng.random::<f32>())
    } else {
        // meadow: no rows, patchy
        (0.30 + 0.16 * t, 0.10, 0.0, 4.0)
    };
    let (sin, cos) = angle.sin_cos();
    Field {
        tone,
        micro_amplitude: micro,
        stripe_amplitude: stripes,
        stripe_step: [cos / period, sin / period],
        stripe_phase: rng.random(),
    }
}

/// A small integer hash (lowbias32).
#[inline]
pub(super) fn hash32(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7FEB_352D);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846C_A68B);
    x ^= x >> 16;
    x
}
