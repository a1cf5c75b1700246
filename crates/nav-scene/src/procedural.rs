//! Procedural aerial terrain: fields, hedges, forests, roads, a river and
//! villages over multi-octave value noise, deterministic from a seed.

use entropy_image::{Par, Plane};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::{Map, SceneError};

/// A rectangle of constant value painted over the terrain: a textureless
/// region (calm water, snow, a fresh tarmac apron) for degenerate-scene tests.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlatPatch {
    /// West edge, metres (map coordinates, see [`Map`]).
    pub min_x_m: f64,
    /// Top edge, metres.
    pub min_y_m: f64,
    /// East edge, metres.
    pub max_x_m: f64,
    /// Bottom edge, metres.
    pub max_y_m: f64,
    /// The constant value, in `[0, 1]`.
    pub value: f32,
}

/// Parameters of the procedural terrain. Lengths are in metres and converted
/// with `metres_per_px`, so the same config at another resolution gives the
/// same landscape, only sampled differently.
#[derive(Clone, Debug, PartialEq)]
pub struct MapConfig {
    /// Map width, pixels.
    pub width_px: u32,
    /// Map height, pixels.
    pub height_px: u32,
    /// Ground size of a map pixel, metres.
    pub metres_per_px: f64,
    /// Mean spacing of the field parcels' centres (Voronoi sites on a
    /// jittered grid), metres.
    pub field_size_m: f64,
    /// Mean spacing of the main roads across the map, metres (0 = none).
    pub road_spacing_m: f64,
    /// Width of a main road, metres (village roads are 0.6 of it).
    pub road_width_m: f64,
    /// Number of meandering rivers.
    pub rivers: u32,
    /// Mean width of a river, metres.
    pub river_width_m: f64,
    /// Villages (building clusters) per square kilometre.
    pub villages_per_km2: f64,
    /// Mean number of buildings per village.
    pub buildings_per_village: u32,
    /// Textureless rectangles painted last.
    pub flat_patches: Vec<FlatPatch>,
}

impl MapConfig {
    /// The paper-scale map: 2400 × 2400 pixels at 1.4 m per pixel, i.e.
    /// 3.36 km × 3.36 km, twice as fine as the paper's camera samples the
    /// ground at 2000 m (2.8 m), so that the camera's area averaging always
    /// covers about 2 × 2 map pixels over the rig's 1850–2150 m. Fields of
    /// about 180 m, main roads every 900 m (8 m wide), one river (30 m),
    /// 0.8 villages per km² of about 30 buildings; no flat patch.
    #[must_use]
    pub fn paper() -> Self {
        Self {
            width_px: 2400,
            height_px: 2400,
            metres_per_px: 1.4,
            field_size_m: 180.0,
            road_spacing_m: 900.0,
            road_width_m: 8.0,
            rivers: 1,
            river_width_m: 30.0,
            villages_per_km2: 0.8,
            buildings_per_village: 30,
            flat_patches: Vec::new(),
        }
    }

    /// [`MapConfig::paper`] at another size in pixels (same metres per pixel
    /// and feature sizes): handy for small, fast test maps.
    #[must_use]
    pub fn with_size(width_px: u32, height_px: u32) -> Self {
        Self {
            width_px,
            height_px,
            ..Self::paper()
        }
    }

    fn validate(&self) -> Result<(), SceneError> {
        let positive = |name: &'static str, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(SceneError::InvalidParameter {
                    name,
                    value,
                    reason: "must be finite and > 0",
                })
            }
        };
        let non_negative = |name: &'static str, value: f64| {
            if value.is_finite() && value >= 0.0 {
                Ok(())
            } else {
                Err(SceneError::InvalidParameter {
                    name,
                    value,
                    reason: "must be finite and >= 0",
                })
            }
        };
        if self.width_px == 0 || self.height_px == 0 {
            return Err(SceneError::EmptyMap {
                width: self.width_px,
                height: self.height_px,
            });
        }
        if u64::from(self.width_px) * u64::from(self.height_px) > MAX_PIXELS {
            return Err(SceneError::InvalidParameter {
                name: "width_px * height_px",
                value: f64::from(self.width_px) * f64::from(self.height_px),
                reason: "must be at most 2^28 pixels",
            });
        }
        positive("metres_per_px", self.metres_per_px)?;
        positive("field_size_m", self.field_size_m)?;
        non_negative("road_spacing_m", self.road_spacing_m)?;
        positive("road_width_m", self.road_width_m)?;
        positive("river_width_m", self.river_width_m)?;
        non_negative("villages_per_km2", self.villages_per_km2)?;
        if self.rivers > 64 {
            return Err(SceneError::InvalidParameter {
                name: "rivers",
                value: f64::from(self.rivers),
                reason: "must be at most 64",
            });
        }
        for patch in &self.flat_patches {
            for (name, v) in [
                ("flat_patches.min_x_m", patch.min_x_m),
                ("flat_patches.min_y_m", patch.min_y_m),
                ("flat_patches.max_x_m", patch.max_x_m),
                ("flat_patches.max_y_m", patch.max_y_m),
            ] {
                if !v.is_finite() {
                    return Err(SceneError::InvalidParameter {
                        name,
                        value: v,
                        reason: "must be finite",
                    });
                }
            }
            if !(0.0..=1.0).contains(&patch.value) {
                return Err(SceneError::InvalidParameter {
                    name: "flat_patches.value",
                    value: f64::from(patch.value),
                    reason: "must be in [0, 1]",
                });
            }
        }
        Ok(())
    }
}

impl Default for MapConfig {
    /// [`MapConfig::paper`].
    fn default() -> Self {
        Self::paper()
    }
}

const MAX_PIXELS: u64 = 1 << 28;
/// Side of the blocks whose field label is decided from their corners.
const BLOCK: usize = 4;
/// Octave cells of the large-scale noise (soil and vegetation variation), metres.
const MACRO_CELLS_M: [f32; 4] = [540.0, 270.0, 135.0, 67.0];
/// Octave cells of the small-scale noise (crop and canopy texture), metres.
const MICRO_CELLS_M: [f32; 4] = [34.0, 17.0, 8.4, 4.2];
/// Amplitude of the large-scale variation added to every field.
const MACRO_AMPLITUDE: f32 = 0.09;
/// Size of the tile of per-pixel grain (co-prime sides, so the repeat is
/// not a short lattice).
const GRAIN_COLUMNS: usize = 509;
const GRAIN_ROWS: usize = 503;
/// Amplitude of the per-pixel grain.
const GRAIN_AMPLITUDE: f32 = 0.012;

impl Map {
    /// Generate the procedural terrain of `config` from `seed` (same seed and
    /// config, same bytes; `par` only changes the speed).
    ///
    /// Layers, in order: multi-octave value noise (smoothstep-interpolated
    /// lattices, four large octaves for soil/vegetation variation and four
    /// small ones for texture); field parcels (Voronoi cells of a jittered
    /// grid, each with its land use — ploughed soil with furrows, crops in
    /// rows, stubble, meadow, forest — tone, row direction and period);
    /// hedges and tracks on some parcel boundaries; a meandering river with
    /// darker banks; main roads crossing the map and village roads; villages
    /// of bright or dark rectangular roofs with shadows; the flat patches;
    /// finally clamped to `[0, 1]`.
    ///
    /// # Errors
    /// [`SceneError::EmptyMap`] or [`SceneError::InvalidParameter`] for a bad
    /// config.
    pub fn procedural(config: &MapConfig, seed: u64, par: Par) -> Result<Self, SceneError> {
        config.validate()?;
        let plane = generate(config, seed, par);
        Map::from_plane(plane, config.metres_per_px)
    }
}

// ---------------------------------------------------------------- noise

/// One octave of value noise: a lattice of uniform values in [−1, 1].
struct Octave {
    cell: f32,
    offset: [f32; 2],
    lattice_w: usize,
    lattice: Vec<f32>,
    amplitude: f32,
    /// Per map column: lattice column and smoothstep weight.
    columns: Vec<(u32, f32)>,
}

fn smoothstep(t: f32) -> f32 {
    t * t * (3.0 - 2.0 * t)
}

impl Octave {
    fn new(cell: f32, amplitude: f32, width: usize, height: usize, rng: &mut ChaCha8Rng) -> Self {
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
                let i = u.floor();
                (i as u32, smoothstep(u - i))
            })
            .collect();
        Self {
            cell,
            offset,
            lattice_w,
            lattice,
            amplitude,
            columns,
        }
    }

    fn lattice_row_of(&self, y: usize) -> (usize, f32) {
        let v = (y as f32 + self.offset[1]) / self.cell;
        let i = v.floor();
        (i as usize, smoothstep(v - i))
    }

    /// The noise interpolated along x on lattice row `ly`, for every column.
    fn fill_row(&self, ly: usize, row: &mut [f32]) {
        let lattice = &self.lattice[ly * self.lattice_w..(ly + 1) * self.lattice_w];
        for (value, &(ix, wx)) in row.iter_mut().zip(&self.columns) {
            let a = lattice[ix as usize];
            let b = lattice[ix as usize + 1];
            *value = a + wx * (b - a);
        }
    }

    /// The noise at one point (pixel coordinates).
    fn sample(&self, x: f32, y: f32) -> f32 {
        let u = ((x + self.offset[0]) / self.cell).max(0.0);
        let v = ((y + self.offset[1]) / self.cell).max(0.0);
        let (iu, iv) = (u.floor(), v.floor());
        let (wx, wy) = (smoothstep(u - iu), smoothstep(v - iv));
        let lattice_h = self.lattice.len() / self.lattice_w;
        let iu = (iu as usize).min(self.lattice_w - 2);
        let iv = (iv as usize).min(lattice_h - 2);
        let at = |r: usize, c: usize| self.lattice[r * self.lattice_w + c];
        let top = at(iv, iu) + wx * (at(iv, iu + 1) - at(iv, iu));
        let bottom = at(iv + 1, iu) + wx * (at(iv + 1, iu + 1) - at(iv + 1, iu));
        top + wy * (bottom - top)
    }
}

/// A sum of octaves, normalised so the amplitudes add to 1.
struct Fbm {
    octaves: Vec<Octave>,
}

impl Fbm {
    /// Octaves of the given cells (pixels), amplitude ∝ `cell^roughness`.
    fn new(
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

    fn sample(&self, x: f32, y: f32) -> f32 {
        self.octaves
            .iter()
            .map(|o| o.amplitude * o.sample(x, y))
            .sum()
    }
}

/// The two lattice rows bracketing the current map row, per octave, so each
/// map row costs one lerp per pixel per octave.
struct FbmRows<'a> {
    fbm: &'a Fbm,
    cached: Vec<(usize, Vec<f32>, Vec<f32>)>,
}

impl<'a> FbmRows<'a> {
    fn new(fbm: &'a Fbm, width: usize) -> Self {
        let cached = fbm
            .octaves
            .iter()
            .map(|_| (usize::MAX, vec![0.0; width], vec![0.0; width]))
            .collect();
        Self { fbm, cached }
    }

    /// Write the noise of map row `y` into `out`.
    fn row(&mut self, y: usize, out: &mut [f32]) {
        out.fill(0.0);
        for (octave, (current, top, bottom)) in self.fbm.octaves.iter().zip(&mut self.cached) {
            let (ly, wy) = octave.lattice_row_of(y);
            if *current != ly {
                if *current != usize::MAX && *current + 1 == ly {
                    std::mem::swap(top, bottom);
                } else {
                    octave.fill_row(ly, top);
                }
                octave.fill_row(ly + 1, bottom);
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

// ---------------------------------------------------------------- fields

#[derive(Clone, Copy)]
struct Field {
    tone: f32,
    micro_amplitude: f32,
    stripe_amplitude: f32,
    /// Stripe phase per pixel along x and y (direction / period).
    stripe_step: [f32; 2],
    stripe_phase: f32,
}

/// Voronoi parcels over a jittered grid of sites.
struct Parcels {
    cell: f32,
    /// Grid of sites with a margin of one cell: site of grid cell (a, b) is
    /// at index (a + 1) + (b + 1)·stride.
    stride: usize,
    rows: usize,
    sites: Vec<[f32; 2]>,
    parcels: Vec<Parcel>,
}

/// A Voronoi cell, optionally split in two fields by a straight line
/// `normal · p = offset` (side `>` is `second`).
struct Parcel {
    first: Field,
    second: Field,
    normal: [f32; 2],
    offset: f32,
    split_boundary: Boundary,
}

impl Parcel {
    /// The field at `(x, y)` and the distance to the split line.
    #[inline]
    fn field_at(&self, x: f32, y: f32) -> (&Field, f32) {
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
enum Boundary {
    Plain,
    Hedge,
    Track,
}

impl Parcels {
    fn new(cell: f32, width: usize, height: usize, landuse: &Fbm, rng: &mut ChaCha8Rng) -> Self {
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
    fn nearest(&self, x: f32, y: f32) -> usize {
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
    fn grid_cell(&self, x: f32, y: f32) -> (usize, usize) {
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
    fn candidates(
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
    fn nearest_two_among(&self, candidates: &[u32], x: f32, y: f32) -> (usize, f32, usize, f32) {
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

    fn boundary_between(&self, a: usize, b: usize) -> Boundary {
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

fn random_field(landuse: f32, rng: &mut ChaCha8Rng) -> Field {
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
fn hash32(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7FEB_352D);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846C_A68B);
    x ^= x >> 16;
    x
}

/// `floor` without a libm call (the x86-64 baseline has no `roundss`); exact
/// for |v| < 2^31.
#[inline]
fn floor_fast(v: f32) -> f32 {
    let t = v as i32 as f32;
    if t > v { t - 1.0 } else { t }
}

/// Triangle wave in [−1, 1] of a phase in cycles.
#[inline]
fn triangle(phase: f32) -> f32 {
    4.0 * (phase - floor_fast(phase) - 0.5).abs() - 1.0
}

// ---------------------------------------------------------------- base layer

struct Base<'a> {
    width: usize,
    macro_noise: &'a Fbm,
    micro_noise: &'a Fbm,
    parcels: &'a Parcels,
    blocks_x: usize,
    /// Per block: the field label when the block lies at least one block
    /// inside one parcel, else `usize::MAX`.
    block_label: Vec<usize>,
    hedge_half_width: f32,
    /// A tile of uniform values in [−1, 1], repeated over the map.
    grain: Vec<f32>,
}

impl Base<'_> {
    /// Render rows `y0 .. y0 + out.len()/width` into `out`.
    fn rows(&self, y0: usize, out: &mut [f32]) {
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

// ---------------------------------------------------------------- overlays

/// Coverage of thick polylines, merged by maximum, then blended once. Stored
/// sparsely (one column span per touched row) so a road across the map
/// touches only its own pixels' memory.
struct Strokes {
    width: usize,
    height: usize,
    /// Per row: first column of the span and the span's coverage.
    rows: Vec<(usize, Vec<f32>)>,
    touched: Vec<usize>,
}

impl Strokes {
    fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            rows: vec![(0, Vec::new()); height],
            touched: Vec::new(),
        }
    }

    /// The coverage of row `y`, columns `[x0, x1)`, growing the row's span.
    fn span(&mut self, y: usize, x0: usize, x1: usize) -> &mut [f32] {
        let (lo, data) = &mut self.rows[y];
        if data.is_empty() {
            self.touched.push(y);
            *lo = x0;
            data.resize(x1 - x0, 0.0);
        } else {
            let hi = *lo + data.len();
            if x0 < *lo {
                let mut grown = vec![0.0; hi.max(x1) - x0];
                grown[*lo - x0..hi - x0].copy_from_slice(data);
                *data = grown;
                *lo = x0;
            } else if x1 > hi {
                data.resize(x1 - *lo, 0.0);
            }
        }
        &mut data[x0 - *lo..x1 - *lo]
    }

    /// Add a segment from `p` to `q` of half-width `half` (pixels), with
    /// one-pixel anti-aliasing.
    fn segment(&mut self, p: [f32; 2], q: [f32; 2], half: f32) {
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

    fn polyline(&mut self, points: &[[f32; 2]], halves: &[f32]) {
        for (k, pair) in points.windows(2).enumerate() {
            self.segment(pair[0], pair[1], halves[k.min(halves.len() - 1)]);
        }
    }

    /// Blend `value ← value + coverage · (tone(x, y, value) − value)` and clear.
    fn blend(&mut self, plane: &mut [f32], tone: impl Fn(usize, usize, f32) -> f32) {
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
fn crossing_path(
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

struct Building {
    centre: [f32; 2],
    half: [f32; 2],
    angle: f32,
    tone: f32,
}

/// Paint a rotated rectangle (anti-aliased) with `tone` at opacity `alpha`.
fn paint_rectangle(
    plane: &mut [f32],
    width: usize,
    height: usize,
    b: &Building,
    shift: [f32; 2],
    tone: f32,
    alpha: f32,
) {
    let (sin, cos) = b.angle.sin_cos();
    let c = [b.centre[0] + shift[0], b.centre[1] + shift[1]];
    let reach = (b.half[0] * b.half[0] + b.half[1] * b.half[1]).sqrt() + 1.0;
    let x0 = (c[0] - reach).floor().max(0.0) as usize;
    let y0 = (c[1] - reach).floor().max(0.0) as usize;
    let x1 = ((c[0] + reach).ceil().max(0.0) as usize).min(width);
    let y1 = ((c[1] + reach).ceil().max(0.0) as usize).min(height);
    for y in y0..y1 {
        for x in x0..x1 {
            let r = [x as f32 - c[0], y as f32 - c[1]];
            let u = cos * r[0] + sin * r[1];
            let v = -sin * r[0] + cos * r[1];
            let coverage = (b.half[0] + 0.5 - u.abs()).clamp(0.0, 1.0)
                * (b.half[1] + 0.5 - v.abs()).clamp(0.0, 1.0);
            if coverage > 0.0 {
                let value = &mut plane[y * width + x];
                *value += alpha * coverage * (tone - *value);
            }
        }
    }
}

// ---------------------------------------------------------------- assembly

fn generate(config: &MapConfig, seed: u64, par: Par) -> Plane {
    let w = config.width_px as usize;
    let h = config.height_px as usize;
    let m = config.metres_per_px as f32;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);

    let to_px = |cells: &[f32]| -> Vec<f32> { cells.iter().map(|c| c / m).collect() };
    let macro_noise = Fbm::new(&to_px(&MACRO_CELLS_M), 0.8, w, h, &mut rng);
    let micro_noise = Fbm::new(&to_px(&MICRO_CELLS_M), 0.3, w, h, &mut rng);
    let landuse = Fbm::new(&to_px(&[900.0, 450.0]), 1.0, w, h, &mut rng);
    let parcels = Parcels::new(config.field_size_m as f32 / m, w, h, &landuse, &mut rng);
    let grain: Vec<f32> = (0..GRAIN_ROWS * GRAIN_COLUMNS)
        .map(|_| 2.0 * rng.random::<f32>() - 1.0)
        .collect();

    // Field labels of blocks: a block is uniform when the 4×4 block corners
    // around it (one block of margin) share a nearest site; Voronoi cells are
    // convex, so the block then lies inside that cell, at least BLOCK pixels
    // from its edge.
    let blocks_x = w.div_ceil(BLOCK);
    let blocks_y = h.div_ceil(BLOCK);
    let corners_x = blocks_x + 3;
    let corners_y = blocks_y + 3;
    let corner_label: Vec<usize> = (0..corners_x * corners_y)
        .map(|k| {
            let cx = (k % corners_x) as f32 - 1.0;
            let cy = (k / corners_x) as f32 - 1.0;
            parcels.nearest(cx * BLOCK as f32, cy * BLOCK as f32)
        })
        .collect();
    let block_label: Vec<usize> = (0..blocks_x * blocks_y)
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
        .collect();

    let hedge_half_width = (2.2 / m).clamp(0.5, BLOCK as f32 - 1.5);
    let base = Base {
        width: w,
        macro_noise: &macro_noise,
        micro_noise: &micro_noise,
        parcels: &parcels,
        blocks_x,
        block_label,
        hedge_half_width,
        grain,
    };
    let mut data = vec![0.0_f32; w * h];
    match par {
        Par::Seq => base.rows(0, &mut data),
        Par::Rayon(_) => {
            let rows_per_task = h.div_ceil(par.tasks() * 4).max(BLOCK);
            data.par_chunks_mut(rows_per_task * w)
                .enumerate()
                .for_each(|(k, chunk)| base.rows(k * rows_per_task, chunk));
        }
    }

    let (wf, hf) = (w as f32, h as f32);
    let mut strokes = Strokes::new(w, h);

    // Rivers: a dark band with darker, wider riparian vegetation.
    for _ in 0..config.rivers {
        let width_px = config.river_width_m as f32 / m;
        let path = crossing_path(
            wf,
            hf,
            (width_px * 0.5).max(3.0),
            0.15,
            Some((0.7, 60.0 * width_px)),
            &mut rng,
        );
        let phase: f32 = rng.random::<f32>() * std::f32::consts::TAU;
        let halves: Vec<f32> = (0..path.len())
            .map(|k| 0.5 * width_px * (1.0 + 0.25 * (k as f32 * 0.05 + phase).sin()))
            .collect();
        let banks: Vec<f32> = halves.iter().map(|hw| hw + 6.0 / m).collect();
        strokes.polyline(&path, &banks);
        strokes.blend(&mut data, |_, _, v| 0.6 * v + 0.4 * 0.14);
        strokes.polyline(&path, &halves);
        let noise = &macro_noise;
        strokes.blend(&mut data, |x, y, _| {
            0.10 + 0.03 * noise.sample(x as f32, y as f32)
        });
    }

    // Villages: centres, their roads, their buildings.
    let area_km2 =
        f64::from(config.width_px) * f64::from(config.height_px) * config.metres_per_px.powi(2)
            / 1e6;
    let mean_villages = config.villages_per_km2 * area_km2;
    let n_villages = (mean_villages + rng.random::<f64>() - 0.5).round().max(0.0) as usize;
    let villages: Vec<([f32; 2], f32)> = (0..n_villages)
        .map(|_| {
            (
                [rng.random::<f32>() * wf, rng.random::<f32>() * hf],
                rng.random::<f32>() * std::f32::consts::PI,
            )
        })
        .collect();

    // Main roads across the map, then village roads.
    let road_half = 0.5 * config.road_width_m as f32 / m;
    if config.road_spacing_m > 0.0 {
        let side_m =
            0.5 * (f64::from(config.width_px) + f64::from(config.height_px)) * config.metres_per_px;
        let n_roads = (side_m / config.road_spacing_m).round() as usize;
        for _ in 0..n_roads {
            let path = crossing_path(wf, hf, 30.0 / m, 0.12, None, &mut rng);
            strokes.polyline(&path, &[road_half]);
            strokes.blend(&mut data, |_, _, _| 0.58);
        }
    }
    for &(centre, angle) in &villages {
        let n = rng.random_range(2..=4);
        for k in 0..n {
            let heading = angle
                + k as f32 * std::f32::consts::TAU / n as f32
                + 0.3 * (rng.random::<f32>() - 0.5);
            let length = rng.random_range(250.0..800.0) / m;
            let steps = (length / (25.0 / m)).ceil() as usize;
            let mut p = centre;
            let mut h = heading;
            let mut path = vec![p];
            for _ in 0..steps {
                h += 0.15 * (rng.random::<f32>() - 0.5);
                p = [p[0] + 25.0 / m * h.cos(), p[1] + 25.0 / m * h.sin()];
                path.push(p);
            }
            strokes.polyline(&path, &[0.6 * road_half]);
            strokes.blend(&mut data, |_, _, _| 0.66);
        }
    }

    for &(centre, angle) in &villages {
        let lot = 18.0 / m;
        let spread = 3.5 * lot;
        let n = (config.buildings_per_village as f32 * rng.random_range(0.6..1.4)).round() as usize;
        let (sin, cos) = angle.sin_cos();
        let buildings: Vec<Building> = (0..n)
            .map(|_| {
                // lots on a grid aligned with the village, denser near its centre
                let gu = (gaussian(&mut rng) * spread / lot).round() * lot;
                let gv = (gaussian(&mut rng) * spread / lot).round() * lot;
                let bright = rng.random::<f32>() < 0.6;
                Building {
                    centre: [
                        centre[0] + cos * gu - sin * gv,
                        centre[1] + sin * gu + cos * gv,
                    ],
                    half: [
                        rng.random_range(4.0..10.0) / m,
                        rng.random_range(3.0..7.0) / m,
                    ],
                    angle: angle
                        + if rng.random::<f32>() < 0.3 {
                            std::f32::consts::FRAC_PI_2
                        } else {
                            0.0
                        },
                    tone: if bright {
                        rng.random_range(0.72..0.92)
                    } else {
                        rng.random_range(0.16..0.3)
                    },
                }
            })
            .collect();
        let shadow = 3.0 / m;
        for b in &buildings {
            paint_rectangle(&mut data, w, h, b, [shadow, shadow], 0.06, 0.7);
        }
        for b in &buildings {
            paint_rectangle(&mut data, w, h, b, [0.0, 0.0], b.tone, 1.0);
        }
    }

    for v in &mut data {
        *v = v.clamp(0.0, 1.0);
    }
    for patch in &config.flat_patches {
        let x0 = (patch.min_x_m / config.metres_per_px).ceil().max(0.0) as usize;
        let y0 = (patch.min_y_m / config.metres_per_px).ceil().max(0.0) as usize;
        let x1 =
            ((patch.max_x_m / config.metres_per_px).floor() + 1.0).clamp(0.0, w as f64) as usize;
        let y1 =
            ((patch.max_y_m / config.metres_per_px).floor() + 1.0).clamp(0.0, h as f64) as usize;
        for y in y0..y1.max(y0) {
            for x in x0..x1.max(x0) {
                data[y * w + x] = patch.value;
            }
        }
    }
    Plane::from_raw(config.width_px, config.height_px, data)
        .unwrap_or_else(|| Plane::new(config.width_px, config.height_px))
}

/// A standard normal deviate (Box–Muller; the generator's own stream).
fn gaussian(rng: &mut ChaCha8Rng) -> f32 {
    let u: f32 = rng.random::<f32>().max(1e-7);
    let v: f32 = rng.random();
    (-2.0 * u.ln()).sqrt() * (std::f32::consts::TAU * v).cos()
}
