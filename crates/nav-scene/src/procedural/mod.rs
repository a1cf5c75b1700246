//! Procedural aerial terrain: fields, hedges, forests, roads, a river and
//! villages over multi-octave value noise, deterministic from a seed.
//!
//! **Noise** ([`noise`]): an octave is a lattice of uniform values in
//! [−1, 1] with cell `c` pixels, read at `u = (x + o)/c` by bilinear
//! interpolation with smoothstep weights `s(t) = t²(3 − 2t)`; a sum of
//! octaves weighs octave `k` by `c_k^roughness / Σ c^roughness`.
//! **Parcels** ([`parcels`]): the Voronoi cells of a grid of sites jittered
//! by ±0.425 cell, each split in two fields by a random line in 55 % of the
//! cells. **Base layer** ([`base`]): per pixel
//! `v = tone + 0.09·macro + a_micro·micro + a_stripe·tri(k·x + φ) + 0.012·grain`,
//! then hedges and tracks blended by their coverage
//! `clamp(half + 0.5 − distance, 0, 1)` to the boundary (the bisector of the
//! two nearest sites, `(d₂² − d₁²)/(2·|s₁ − s₂|)`). **Overlays**
//! ([`strokes`], [`buildings`]): rivers and roads as thick polylines with
//! the same one-pixel anti-aliasing, roofs and shadows as rotated
//! rectangles. [`generate`] draws every random number from one ChaCha8
//! stream in a fixed order, so the same seed gives the same bytes.
//!
//! **Speed.** The per-pixel loops (the noise rows, the pixels of a parcel
//! away from its boundaries, the blocks' nearest sites, the summed-area
//! table) are compiled for the instruction set found at run time
//! (`pulp`), with the operations of the scalar loops they replaced in the
//! same order and no fused multiply-add, so every instruction set gives the
//! same bytes (tests against the former loops; `examples/map_hash.rs`
//! prints a map's hash).

mod base;
mod buildings;
mod config;
mod generate;
mod noise;
mod parcels;
mod strokes;

use entropy_image::Par;

use crate::{Map, SceneError};
pub use config::{FlatPatch, MapConfig};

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
        let plane = generate::generate(config, seed, par);
        Map::from_plane(plane, config.metres_per_px)
    }
}
