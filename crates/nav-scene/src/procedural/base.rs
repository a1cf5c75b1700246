//! The base layer, row by row: large- and small-scale noise, the field of
//! each pixel (decided per block where a block lies inside one parcel),
//! stripes, grain, and hedges or tracks on boundaries.

use super::noise::{Fbm, FbmRows, floor_fast};
use super::parcels::{Boundary, Parcels};

/// Side of the blocks whose field label is decided from their corners.
pub(super) const BLOCK: usize = 4;
/// Amplitude of the large-scale variation added to every field.
pub(super) const MACRO_AMPLITUDE: f32 = 0.09;
/// Size of the tile of per-pixel grain (co-prime sides, so the repeat is
/// not a short lattice).
pub(super) const GRAIN_COLUMNS: usize = 509;
pub(super) const GRAIN_ROWS: usize = 503;
/// Amplitude of the per-pixel grain.
pub(super) const GRAIN_AMPLITUDE: f32 = 0.012;

/// Triangle wave in [−1, 1] of a phase in cycles.
#[inline]
pub(super) fn triangle(phase: f32) -> f32 {
    4.0 * (phase - floor_fast(phase) - 0.5).abs() - 1.0
}

pub(super) struct Base<'a> {
    pub(super) width: usize,
    pub(super) macro_noise: &'a Fbm,
    pub(super) micro_noise: &'a Fbm,
    pub(super) parcels: &'a Parcels,
    pub(super) blocks_x: usize,
    /// Per block: the field label when the block lies at least one block
    /// inside one parcel, else `usize::MAX`.
    pub(super) block_label: Vec<usize>,
    pub(super) hedge_half_width: f32,
    /// A tile of uniform values in [−1, 1], repeated over the map.
    pub(super) grain: Vec<f32>,
}

impl Base<'_> {
    /// Render rows `y0 .. y0 + out.len()/width` into `out`.
    pub(super) fn rows(&self, y0: usize, out: &mut [f32]) {
        let w = self.width;
        let mut macro_rows = FbmRows::new(self.macro_noise, w);
        let mut micro_rows = FbmRows::new(self.micro_noise, w);
        let mut macro_row = vec![0.0_f32; w];
        let mut micro_row = vec![0.0_f32; w];
        let mut candidates = vec![(0_usize, [0_u32; 9]); self.blocks_x];
        let mut candidates_row = usize::MAX;
        let margin = self.hedge_half_width + 1.0;
        for (dy, out_row) in out.chunks_exact_mut(w).enumerate() {
            let y = y0 + dy;
            macro_rows.row(y, &mut macro_row);
            micro_rows.row(y, &mut micro_row);
            let by = y / BLOCK;
            let block_row = &self.block_label[by * self.blocks_x..][..self.blocks_x];
            if by != candidates_row {
                candidates_row = by;
                let top = (by * BLOCK) as f32;
                for (bx, (&label, (n, list))) in block_row.iter().zip(&mut candidates).enumerate() {
                    if label == usize::MAX {
                        let left = (bx * BLOCK) as f32;
                        let span = (BLOCK - 1) as f32;
                        *n = self.parcels.candidates(
                            left,
                            top,
                            left + span,
                            top + span,
                            margin,
                            list,
                        );
                    }
                }
            }
            let grain_row = &self.grain[(y % GRAIN_ROWS) * GRAIN_COLUMNS..][..GRAIN_COLUMNS];
            let yf = y as f32;
            for (bx, &label) in block_row.iter().enumerate() {
                let x0 = bx * BLOCK;
                let x1 = (x0 + BLOCK).min(w);
                let (n, list) = &candidates[bx];
                for x in x0..x1 {
                    let xf = x as f32;
                    let (parcel, mut boundary) = if label != usize::MAX {
                        (&self.parcels.parcels[label], None)
                    } else if *n == 1 {
                        (&self.parcels.parcels[list[0] as usize], None)
                    } else {
                        let (l1, d1, l2, d2) = self.parcels.nearest_two_among(&list[..*n], xf, yf);
                        let [ax, ay] = self.parcels.sites[l1];
                        let [bx2, by2] = self.parcels.sites[l2];
                        let sep = ((ax - bx2) * (ax - bx2) + (ay - by2) * (ay - by2)).sqrt();
                        // distance to the bisector of the two nearest sites
                        let edge = (d2 - d1) / (2.0 * sep.max(1e-3));
                        let boundary = if edge < self.hedge_half_width + 1.0 {
                            Some((self.parcels.boundary_between(l1, l2), edge))
                        } else {
                            None
                        };
                        (&self.parcels.parcels[l1], boundary)
                    };
                    let (field, split_distance) = parcel.field_at(xf, yf);
                    if split_distance < self.hedge_half_width + 1.0
                        && boundary.is_none_or(|(_, edge)| split_distance < edge)
                    {
                        boundary = Some((parcel.split_boundary, split_distance));
                    }
                    let micro = micro_row[x];
                    let stripe = triangle(
                        xf * field.stripe_step[0] + yf * field.stripe_step[1] + field.stripe_phase,
                    );
                    let grain = grain_row[x % GRAIN_COLUMNS];
                    let mut v = field.tone
                        + MACRO_AMPLITUDE * macro_row[x]
                        + field.micro_amplitude * micro
                        + field.stripe_amplitude * stripe
                        + GRAIN_AMPLITUDE * grain;
                    if let Some((kind, edge)) = boundary {
                        let (tone, half) = match kind {
                            Boundary::Hedge => (0.12 + 0.08 * micro, self.hedge_half_width),
                            Boundary::Track => (0.62 + 0.03 * micro, 0.5 * self.hedge_half_width),
                            Boundary::Plain => (v, 0.0),
                        };
                        let coverage = (half + 0.5 - edge).clamp(0.0, 1.0);
                        v += coverage * (tone - v);
                    }
                    out_row[x] = v;
                }
            }
        }
    }
}
