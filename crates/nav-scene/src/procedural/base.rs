//! The base layer, row by row: large- and small-scale noise, the field of
//! each pixel (decided per block where a block lies inside one parcel),
//! stripes, grain, and hedges or tracks on boundaries.

use super::noise::{Fbm, FbmRows, floor_fast};
use super::parcels::{Boundary, Parcel, Parcels};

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
    ///
    /// Per row, the pixels of runs of blocks whose parcel is known without a
    /// parcel boundary nearby (a uniform block, or one with a single
    /// candidate site) go through [`FieldRun`], compiled for the dispatched
    /// instruction set; the other pixels (two or more candidate sites) go
    /// through [`Base::pixel`] one at a time. Both do the operations of
    /// [`Base::rows_reference`] (the former per-pixel loop) in the same order,
    /// so the bytes are the same.
    pub(super) fn rows(&self, y0: usize, out: &mut [f32]) {
        let w = self.width;
        let arch = pulp::Arch::new();
        let mut macro_rows = FbmRows::new(self.macro_noise, w);
        let mut micro_rows = FbmRows::new(self.micro_noise, w);
        let mut macro_row = vec![0.0_f32; w];
        let mut micro_row = vec![0.0_f32; w];
        let mut grain_line = vec![0.0_f32; w];
        let mut candidates = vec![(0_usize, [0_u32; 9]); self.blocks_x];
        let mut candidates_row = usize::MAX;
        // per block: the parcel when no boundary can be near, else usize::MAX
        let mut simple = vec![usize::MAX; self.blocks_x];
        for (dy, out_row) in out.chunks_exact_mut(w).enumerate() {
            let y = y0 + dy;
            macro_rows.row(y, &mut macro_row);
            micro_rows.row(y, &mut micro_row);
            let by = y / BLOCK;
            if by != candidates_row {
                candidates_row = by;
                self.block_candidates(by, &mut candidates);
                let block_row = &self.block_label[by * self.blocks_x..][..self.blocks_x];
                for ((s, &label), (n, list)) in simple.iter_mut().zip(block_row).zip(&candidates) {
                    *s = if label != usize::MAX {
                        label
                    } else if *n == 1 {
                        list[0] as usize
                    } else {
                        usize::MAX
                    };
                }
            }
            let grain_row = &self.grain[(y % GRAIN_ROWS) * GRAIN_COLUMNS..][..GRAIN_COLUMNS];
            for chunk in grain_line.chunks_mut(GRAIN_COLUMNS) {
                chunk.copy_from_slice(&grain_row[..chunk.len()]);
            }
            let yf = y as f32;
            let mut bx = 0;
            while bx < self.blocks_x {
                let x0 = bx * BLOCK;
                let label = simple[bx];
                if label == usize::MAX {
                    let (n, list) = &candidates[bx];
                    for x in x0..(x0 + BLOCK).min(w) {
                        let xf = x as f32;
                        let (parcel, boundary) = self.nearest_parcel(&list[..*n], xf, yf);
                        out_row[x] = self.pixel(
                            parcel,
                            boundary,
                            xf,
                            yf,
                            macro_row[x],
                            micro_row[x],
                            grain_line[x],
                        );
                    }
                    bx += 1;
                    continue;
                }
                let mut end = bx + 1;
                while end < self.blocks_x && simple[end] == label {
                    end += 1;
                }
                let x1 = (end * BLOCK).min(w);
                arch.dispatch(FieldRun {
                    parcel: &self.parcels.parcels[label],
                    hedge_half_width: self.hedge_half_width,
                    x0,
                    y,
                    macro_noise: &macro_row[x0..x1],
                    micro_noise: &micro_row[x0..x1],
                    grain: &grain_line[x0..x1],
                    out: &mut out_row[x0..x1],
                });
                bx = end;
            }
        }
    }

    /// The candidate sites of the blocks of block row `by` that are not
    /// uniform (the uniform ones keep stale lists, never read).
    fn block_candidates(&self, by: usize, candidates: &mut [(usize, [u32; 9])]) {
        let margin = self.hedge_half_width + 1.0;
        let block_row = &self.block_label[by * self.blocks_x..][..self.blocks_x];
        let top = (by * BLOCK) as f32;
        for (bx, (&label, (n, list))) in block_row.iter().zip(candidates).enumerate() {
            if label == usize::MAX {
                let left = (bx * BLOCK) as f32;
                let span = (BLOCK - 1) as f32;
                *n = self
                    .parcels
                    .candidates(left, top, left + span, top + span, margin, list);
            }
        }
    }

    /// The parcel of a pixel with two or more candidate sites, and the
    /// parcel boundary (kind, distance) when the pixel may be on it.
    #[inline]
    fn nearest_parcel(&self, list: &[u32], xf: f32, yf: f32) -> (&Parcel, Option<(Boundary, f32)>) {
        let (l1, d1, l2, d2) = self.parcels.nearest_two_among(list, xf, yf);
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
    }

    /// One pixel of `parcel` (with the parcel boundary found so far):
    /// the field, its tone, noise, stripes and grain, and the hedge or track
    /// of the nearer boundary.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn pixel(
        &self,
        parcel: &Parcel,
        mut boundary: Option<(Boundary, f32)>,
        xf: f32,
        yf: f32,
        macro_noise: f32,
        micro: f32,
        grain: f32,
    ) -> f32 {
        let (field, split_distance) = parcel.field_at(xf, yf);
        if split_distance < self.hedge_half_width + 1.0
            && boundary.is_none_or(|(_, edge)| split_distance < edge)
        {
            boundary = Some((parcel.split_boundary, split_distance));
        }
        let stripe =
            triangle(xf * field.stripe_step[0] + yf * field.stripe_step[1] + field.stripe_phase);
        let mut v = field.tone
            + MACRO_AMPLITUDE * macro_noise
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
        v
    }

    /// [`Base::rows`] as first written, every pixel through the same scalar
    /// loop: the reference the runs must match bit for bit.
    #[cfg(test)]
    pub(super) fn rows_reference(&self, y0: usize, out: &mut [f32]) {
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
            macro_rows.row_reference(y, &mut macro_row);
            micro_rows.row_reference(y, &mut micro_row);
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

/// A run of pixels `x0 ..` of row `y` inside one parcel with no parcel
/// boundary within reach: [`Base::pixel`] without a boundary, written as
/// straight-line selects so that it compiles to lanes of the dispatched
/// instruction set (the two fields' constants are chosen per pixel by the
/// side of the split line; the split line's hedge or track is blended where
/// it is near). The same operations in the same order as the scalar pixel,
/// no fused multiply-add.
struct FieldRun<'a> {
    parcel: &'a Parcel,
    hedge_half_width: f32,
    x0: usize,
    y: usize,
    macro_noise: &'a [f32],
    micro_noise: &'a [f32],
    grain: &'a [f32],
    out: &'a mut [f32],
}

impl pulp::WithSimd for FieldRun<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let FieldRun {
            parcel,
            hedge_half_width,
            x0,
            y,
            macro_noise,
            micro_noise,
            grain,
            out,
        } = self;
        let yf = y as f32;
        let (first, second) = (parcel.first, parcel.second);
        let normal_y = parcel.normal[1] * yf;
        let offset = parcel.offset;
        let normal_x = parcel.normal[0];
        // the two fields' constants, as [first, second]
        let tones = [first.tone, second.tone];
        let micro_amplitudes = [first.micro_amplitude, second.micro_amplitude];
        let stripe_amplitudes = [first.stripe_amplitude, second.stripe_amplitude];
        let steps_x = [first.stripe_step[0], second.stripe_step[0]];
        let steps_y = [first.stripe_step[1] * yf, second.stripe_step[1] * yf];
        let phases = [first.stripe_phase, second.stripe_phase];
        let limit = hedge_half_width + 1.0;
        // the split line's look: tone `base + slope·micro` (Plain: the pixel's own)
        let (plain, base, slope, half) = match parcel.split_boundary {
            Boundary::Hedge => (false, 0.12, 0.08, hedge_half_width),
            Boundary::Track => (false, 0.62, 0.03, 0.5 * hedge_half_width),
            Boundary::Plain => (true, 0.0, 0.0, 0.0),
        };
        let reach = half + 0.5;
        let pixels = out
            .iter_mut()
            .zip(macro_noise)
            .zip(micro_noise)
            .zip(grain)
            .enumerate();
        // map columns are below 2^28 (MapConfig::validate), so i32 holds them
        let x0 = x0 as i32;
        for (k, (((o, &macro_value), &micro), &grain)) in pixels {
            let xf = (x0 + k as i32) as f32;
            let signed = normal_x * xf + normal_y - offset;
            let is_second = signed > 0.0;
            let pick = |pair: [f32; 2]| if is_second { pair[1] } else { pair[0] };
            let tone = pick(tones);
            let micro_amplitude = pick(micro_amplitudes);
            let stripe_amplitude = pick(stripe_amplitudes);
            let step_x = pick(steps_x);
            let step_y = pick(steps_y);
            let phase = pick(phases);
            let stripe = triangle_lanes(xf * step_x + step_y + phase);
            let v = tone
                + MACRO_AMPLITUDE * macro_value
                + micro_amplitude * micro
                + stripe_amplitude * stripe
                + GRAIN_AMPLITUDE * grain;
            let edge = signed.abs();
            let line_tone = if plain { v } else { base + slope * micro };
            let coverage = (reach - edge).clamp(0.0, 1.0);
            let blended = v + coverage * (line_tone - v);
            *o = if edge < limit { blended } else { v };
        }
    }
}

/// [`triangle`] with `floor` (one rounding instruction in the dispatched
/// lanes, where `floor_fast`'s saturating conversion is not). The same
/// value: the stripe phases are below 2^31 in magnitude (columns and rows
/// below 2^28, steps at most 1/2.5 per pixel, phases in [0, 1)), where
/// `floor_fast` is `floor` but for the sign of a zero, which the `− 0.5`
/// that follows erases.
#[inline(always)]
fn triangle_lanes(phase: f32) -> f32 {
    4.0 * (phase - phase.floor() - 0.5).abs() - 1.0
}
