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
    #[cfg(test)]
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

/// Field labels of blocks: a block is uniform when the 4×4 block corners
/// around it (one block of margin) share a nearest site; Voronoi cells are
/// convex, so the block then lies inside that cell, at least BLOCK pixels
/// from its edge. Per block (row-major), that site's label, else
/// `usize::MAX`.
///
/// The corners' nearest sites are found a run of corners at a time (the
/// corners of a row sharing a grid cell share their nine candidate sites)
/// in the dispatched instruction set's lanes, by the comparisons of
/// [`Parcels::nearest`] in its order; the uniform test compares each
/// corner with its right neighbour and the one below once.
pub(super) fn block_labels(parcels: &Parcels, blocks_x: usize, blocks_y: usize) -> Vec<usize> {
    let corners_x = blocks_x + 3;
    let corners_y = blocks_y + 3;
    let arch = pulp::Arch::new();
    let xs: Vec<f32> = (0..corners_x)
        .map(|c| (c as f32 - 1.0) * BLOCK as f32)
        .collect();
    let mut corner_label = vec![0_usize; corners_x * corners_y];
    let mut nearest = vec![0_u32; corners_x];
    let mut best_d = vec![0.0_f32; corners_x];
    for (cy, labels) in corner_label.chunks_exact_mut(corners_x).enumerate() {
        let y = (cy as f32 - 1.0) * BLOCK as f32;
        let mut start = 0;
        while start < corners_x {
            let (a, b) = parcels.grid_cell(xs[start], y);
            let mut end = start + 1;
            while end < corners_x && parcels.grid_cell(xs[end], y).0 == a {
                end += 1;
            }
            let mut sites = [[0.0_f32; 2]; 9];
            let mut site_labels = [0_usize; 9];
            let mut k = 0;
            for row in b - 1..=b + 1 {
                for label in row * parcels.stride + a - 1..=row * parcels.stride + a + 1 {
                    sites[k] = parcels.sites[label];
                    site_labels[k] = label;
                    k += 1;
                }
            }
            arch.dispatch(NearestOfNine {
                sites: &sites,
                xs: &xs[start..end],
                y,
                best_d: &mut best_d[start..end],
                out: &mut nearest[start..end],
            });
            for (label, &k) in labels[start..end].iter_mut().zip(&nearest[start..end]) {
                *label = site_labels.get(k as usize).copied().unwrap_or(usize::MAX);
            }
            start = end;
        }
    }
    // per corner: equal to the next three corners of its row, and to the
    // next three of its column
    let mut across = vec![false; corners_x * corners_y];
    for (flags, labels) in across
        .chunks_exact_mut(corners_x)
        .zip(corner_label.chunks_exact(corners_x))
    {
        for (flag, four) in flags.iter_mut().zip(labels.windows(4)) {
            *flag = four[1] == four[0] && four[2] == four[0] && four[3] == four[0];
        }
    }
    let mut block_label = Vec::with_capacity(blocks_x * blocks_y);
    for by in 0..blocks_y {
        // the four corner rows of this block row; corners bx-1 ..= bx+2 of
        // a block are stored from index bx
        let rows: [(&[usize], &[bool]); 4] = std::array::from_fn(|dy| {
            let start = (by + dy) * corners_x;
            (
                &corner_label[start..start + corners_x],
                &across[start..start + corners_x],
            )
        });
        block_label.extend((0..blocks_x).map(|bx| {
            let first = rows[0].0[bx];
            let uniform = rows
                .iter()
                .all(|(labels, flags)| flags[bx] && labels[bx] == first);
            if uniform { first } else { usize::MAX }
        }));
    }
    block_label
}

/// [`block_labels`] as first written, corner by corner through
/// [`Parcels::nearest`]: the reference.
#[cfg(test)]
pub(super) fn block_labels_reference(
    parcels: &Parcels,
    blocks_x: usize,
    blocks_y: usize,
) -> Vec<usize> {
    let corners_x = blocks_x + 3;
    let corners_y = blocks_y + 3;
    let corner_label: Vec<usize> = (0..corners_x * corners_y)
        .map(|k| {
            let cx = (k % corners_x) as f32 - 1.0;
            let cy = (k / corners_x) as f32 - 1.0;
            parcels.nearest(cx * BLOCK as f32, cy * BLOCK as f32)
        })
        .collect();
    (0..blocks_x * blocks_y)
        .map(|k| {
            let (bx, by) = (k % blocks_x, k / blocks_x);
            // corners bx-1 ..= bx+2 are stored at index +1
            let first = corner_label[by * corners_x + bx];
            let uniform = (0..4).all(|dy| {
                corner_label[(by + dy) * corners_x + bx..][..4]
                    .iter()
                    .all(|&l| l == first)
            });
            if uniform { first } else { usize::MAX }
        })
        .collect()
}

/// The nearest of nine sites to each point `(xs[i], y)`, as an index into
/// `sites` (9 when none is nearer than infinity): [`Parcels::nearest`]'s
/// squared distances and strict comparisons, in its order, compiled for
/// the dispatched instruction set.
struct NearestOfNine<'a> {
    sites: &'a [[f32; 2]; 9],
    xs: &'a [f32],
    y: f32,
    /// Scratch: the nearest squared distance so far.
    best_d: &'a mut [f32],
    out: &'a mut [u32],
}

impl pulp::WithSimd for NearestOfNine<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let NearestOfNine {
            sites,
            xs,
            y,
            best_d,
            out,
        } = self;
        let n = xs.len().min(out.len()).min(best_d.len());
        let (xs, out, best_d) = (&xs[..n], &mut out[..n], &mut best_d[..n]);
        out.fill(9);
        best_d.fill(f32::INFINITY);
        // site by site (the reference's order), every point of the run in lanes
        for (k, &[sx, sy]) in sites.iter().enumerate() {
            let dy2 = (y - sy) * (y - sy);
            for ((o, b), &x) in out.iter_mut().zip(best_d.iter_mut()).zip(xs) {
                let d = (x - sx) * (x - sx) + dy2;
                let nearer = d < *b;
                *b = if nearer { d } else { *b };
                *o = if nearer { k as u32 } else { *o };
            }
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

#[cfg(test)]
mod tests {
    use proptest::prelude::*;
    use rand::SeedableRng;

    use super::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]

        /// The run-wise, dispatched block labels are the corner-by-corner
        /// reference's, for any parcel size and map size.
        #[test]
        fn block_labels_equal_the_reference(
            seed in any::<u64>(),
            cell in 4.0_f32..300.0,
            width in 1_usize..500,
            height in 1_usize..200,
        ) {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let landuse = Fbm::new(&[600.0, 300.0], 1.0, width, height, &mut rng);
            let parcels = Parcels::new(cell, width, height, &landuse, &mut rng);
            let (blocks_x, blocks_y) = (width.div_ceil(BLOCK), height.div_ceil(BLOCK));
            prop_assert_eq!(
                block_labels(&parcels, blocks_x, blocks_y),
                block_labels_reference(&parcels, blocks_x, blocks_y)
            );
        }
    }
}
