//! Multi-octave value noise: smoothstep-interpolated lattices of uniform
//! values, summed with amplitudes `∝ cell^roughness`, by point or by row.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// One octave of value noise: a lattice of uniform values in [−1, 1].
pub(super) struct Octave {
    pub(super) cell: f32,
    pub(super) offset: [f32; 2],
    pub(super) lattice_w: usize,
    pub(super) lattice_h: usize,
    pub(super) lattice: Vec<f32>,
    pub(super) amplitude: f32,
    /// Per map column: lattice column and smoothstep weight.
    pub(super) columns: Vec<(u32, f32)>,
}

pub(super) fn smoothstep(t: f32) -> f32 {
    t * t * (3.0 - 2.0 * t)
}

impl Octave {
    pub(super) fn new(
        cell: f32,
        amplitude: f32,
        width: usize,
        height: usize,
        rng: &mut ChaCha8Rng,
    ) -> Self {
        let cell = cell.max(1.0);
        let offset = [rng.random::<f32>() * cell, rng.random::<f32>() * cell];
        let lattice_w = ((width as f32 + cell) / cell) as usize + 2;
        let lattice_h = ((height as f32 + cell) / cell) as usize + 2;
        let lattice = (0..lattice_w * lattice_h)
            .map(|_| rng.random::<f32>() * 2.0 - 1.0)
            .collect();
        let columns = (0..width)
            .map(|x| {
                let u = (x as f32 + offset[0]) / cell;
                // u ≥ 0: floor_fast is floor (below 2^31), without libm
                let i = floor_fast(u);
                (i as u32, smoothstep(u - i))
            })
            .collect();
        Self {
            cell,
            offset,
            lattice_w,
            lattice_h,
            lattice,
            amplitude,
            columns,
        }
    }

    pub(super) fn lattice_row_of(&self, y: usize) -> (usize, f32) {
        let v = (y as f32 + self.offset[1]) / self.cell;
        // v ≥ 0: floor_fast is floor (below 2^31), without libm
        let i = floor_fast(v);
        (i as usize, smoothstep(v - i))
    }

    /// The noise interpolated along x on lattice row `ly`, for every column
    /// (compiled for the dispatched instruction set: `a + wx·(b − a)`, not
    /// fused).
    pub(super) fn fill_row(&self, arch: pulp::Arch, ly: usize, row: &mut [f32]) {
        let lattice = &self.lattice[ly * self.lattice_w..(ly + 1) * self.lattice_w];
        arch.dispatch(FillRow {
            lattice,
            columns: &self.columns,
            row,
        });
    }

    /// [`Octave::fill_row`] as first written (the reference).
    #[cfg(test)]
    pub(super) fn fill_row_reference(&self, ly: usize, row: &mut [f32]) {
        let lattice = &self.lattice[ly * self.lattice_w..(ly + 1) * self.lattice_w];
        for (value, &(ix, wx)) in row.iter_mut().zip(&self.columns) {
            let a = lattice[ix as usize];
            let b = lattice[ix as usize + 1];
            *value = a + wx * (b - a);
        }
    }

    /// The noise at one point (pixel coordinates).
    pub(super) fn sample(&self, x: f32, y: f32) -> f32 {
        let u = ((x + self.offset[0]) / self.cell).max(0.0);
        let v = ((y + self.offset[1]) / self.cell).max(0.0);
        // u, v ≥ 0: floor_fast is floor (below 2^31), without libm
        let (iu, iv) = (floor_fast(u), floor_fast(v));
        let (wx, wy) = (smoothstep(u - iu), smoothstep(v - iv));
        let iu = (iu as usize).min(self.lattice_w - 2);
        let iv = (iv as usize).min(self.lattice_h - 2);
        let at = |r: usize, c: usize| self.lattice[r * self.lattice_w + c];
        let top = at(iv, iu) + wx * (at(iv, iu + 1) - at(iv, iu));
        let bottom = at(iv + 1, iu) + wx * (at(iv + 1, iu + 1) - at(iv + 1, iu));
        top + wy * (bottom - top)
    }
}

/// [`Octave::fill_row`]'s loop. Every column's lattice cell is at most
/// `lattice.len() − 2` (the lattice has two columns of margin past the
/// map), so the `min` is a no-op that spares the bounds checks.
struct FillRow<'a> {
    lattice: &'a [f32],
    columns: &'a [(u32, f32)],
    row: &'a mut [f32],
}

impl pulp::WithSimd for FillRow<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let FillRow {
            lattice,
            columns,
            row,
        } = self;
        let Some(last) = lattice.len().checked_sub(2) else {
            return;
        };
        for (value, &(ix, wx)) in row.iter_mut().zip(columns) {
            let ix = (ix as usize).min(last);
            let a = lattice[ix];
            let b = lattice[ix + 1];
            *value = a + wx * (b - a);
        }
    }
}

/// A sum of octaves, normalised so the amplitudes add to 1.
pub(super) struct Fbm {
    octaves: Vec<Octave>,
}

impl Fbm {
    /// Octaves of the given cells (pixels), amplitude ∝ `cell^roughness`.
    pub(super) fn new(
        cells_px: &[f32],
        roughness: f32,
        width: usize,
        height: usize,
        rng: &mut ChaCha8Rng,
    ) -> Self {
        let weights: Vec<f32> = cells_px
            .iter()
            .map(|c| c.max(1.0).powf(roughness))
            .collect();
        let total: f32 = weights.iter().sum();
        let octaves = cells_px
            .iter()
            .zip(&weights)
            .map(|(&cell, &w)| Octave::new(cell, w / total, width, height, rng))
            .collect();
        Self { octaves }
    }

    pub(super) fn sample(&self, x: f32, y: f32) -> f32 {
        self.octaves
            .iter()
            .map(|o| o.amplitude * o.sample(x, y))
            .sum()
    }
}

/// The two lattice rows bracketing the current map row, per octave, so each
/// map row costs one lerp per pixel per octave.
pub(super) struct FbmRows<'a> {
    fbm: &'a Fbm,
    cached: Vec<(usize, Vec<f32>, Vec<f32>)>,
    arch: pulp::Arch,
}

impl<'a> FbmRows<'a> {
    pub(super) fn new(fbm: &'a Fbm, width: usize) -> Self {
        let cached = fbm
            .octaves
            .iter()
            .map(|_| (usize::MAX, vec![0.0; width], vec![0.0; width]))
            .collect();
        Self {
            fbm,
            cached,
            arch: pulp::Arch::new(),
        }
    }

    /// Write the noise of map row `y` into `out`: per pixel, starting from
    /// 0, `out += a·(1 − wy)·top + a·wy·bottom` octave after octave (each
    /// octave's pass compiled for the dispatched instruction set, the same
    /// operations in the same order as [`FbmRows::row_reference`], so the same
    /// bits).
    pub(super) fn row(&mut self, y: usize, out: &mut [f32]) {
        if self.fbm.octaves.is_empty() {
            out.fill(0.0);
        }
        for (k, (octave, (current, top, bottom))) in
            self.fbm.octaves.iter().zip(&mut self.cached).enumerate()
        {
            let (ly, wy) = octave.lattice_row_of(y);
            if *current != ly {
                if *current != usize::MAX && *current + 1 == ly {
                    std::mem::swap(top, bottom);
                } else {
                    octave.fill_row(self.arch, ly, top);
                }
                octave.fill_row(self.arch, ly + 1, bottom);
                *current = ly;
            }
            let a = octave.amplitude;
            self.arch.dispatch(AccumulateOctave {
                first: k == 0,
                out: &mut *out,
                top,
                bottom,
                weight_top: a * (1.0 - wy),
                weight_bottom: a * wy,
            });
        }
    }

    /// [`FbmRows::row`] as first written, one scalar pass per octave after
    /// zeroing: the reference of the dispatched passes.
    #[cfg(test)]
    pub(super) fn row_reference(&mut self, y: usize, out: &mut [f32]) {
        out.fill(0.0);
        for (octave, (current, top, bottom)) in self.fbm.octaves.iter().zip(&mut self.cached) {
            let (ly, wy) = octave.lattice_row_of(y);
            if *current != ly {
                if *current != usize::MAX && *current + 1 == ly {
                    std::mem::swap(top, bottom);
                } else {
                    octave.fill_row_reference(ly, top);
                }
                octave.fill_row_reference(ly + 1, bottom);
                *current = ly;
            }
            let a = octave.amplitude;
            let (aw_top, aw_bottom) = (a * (1.0 - wy), a * wy);
            for ((o, &t), &b) in out.iter_mut().zip(top.iter()).zip(bottom.iter()) {
                *o += aw_top * t + aw_bottom * b;
            }
        }
    }
}

/// One octave's vertical lerp added to a row: `out = 0 + (…)` for the
/// first octave (as adding to a zeroed row), else `out += (…)`, with
/// `(…) = weight_top·top + weight_bottom·bottom` (two products and a sum,
/// not fused).
struct AccumulateOctave<'a> {
    first: bool,
    out: &'a mut [f32],
    top: &'a [f32],
    bottom: &'a [f32],
    weight_top: f32,
    weight_bottom: f32,
}

impl pulp::WithSimd for AccumulateOctave<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let AccumulateOctave {
            first,
            out,
            top,
            bottom,
            weight_top,
            weight_bottom,
        } = self;
        let lanes = out.iter_mut().zip(top).zip(bottom);
        if first {
            for ((o, &t), &b) in lanes {
                *o = 0.0 + (weight_top * t + weight_bottom * b);
            }
        } else {
            for ((o, &t), &b) in lanes {
                *o += weight_top * t + weight_bottom * b;
            }
        }
    }
}

/// `floor` without a libm call (the x86-64 baseline has no `roundss`); exact
/// for |v| < 2^31.
#[inline]
pub(super) fn floor_fast(v: f32) -> f32 {
    let t = v as i32 as f32;
    if t > v { t - 1.0 } else { t }
}
