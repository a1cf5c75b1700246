//! Synthetic aerial scenes for the navigation simulator, the flow and motion
//! tests and the benches: a ground [`Map`] (procedural from a seed, or any
//! decoded image with its metres per pixel), a nadir [`Camera`] that renders
//! it area-averaged, the paper's [`ReferenceRig`] (snapshots at 1850, 1900,
//! …, 2150 m, other altitudes by rescaling), and photometric [`Appearance`]
//! changes between live and reference images.
//!
//! # Coordinates and units
//!
//! World `x` runs east along map columns, `y` along map rows (down the map
//! image), `z` is the altitude; everything is in metres. The centre of map
//! pixel (column `c`, row `r`) is at `(c·m, r·m)`, `m` the map's metres per
//! pixel, so a position "in map pixels" (as the paper gives them) is
//! `metres / m`.
//!
//! The camera has ground sampling
//! `gsd(z) = k·z`, by default `k = 2.8 m / 2000 m`; camera pixel (row `i`,
//! column `j`) of an `N × N` image is centred on
//!
//! ```text
//! (x, y) = (x_m, y_m) + gsd(z) · R(yaw) · (j − c, i − c),   c = (N − 1)/2,
//! R(ψ) = [[cos ψ, −sin ψ], [sin ψ, cos ψ]]
//! ```
//!
//! and is the exact mean of the (piecewise-constant) map over the square of
//! side `gsd(z)` around that point, from a summed-area table built once per
//! map: no aliasing as the altitude changes, and at `gsd(z) = m`, zero yaw and
//! pixel-aligned centres the image is the map patch itself.
//!
//! # Accuracy and cost
//!
//! - The camera equals a brute-force area integral to 1e-5 (proptest), and the
//!   zoom and shift between renders at two altitudes follow `gsd(z) = k·z` to
//!   better than 0.03 px at the image edge (a coarse-to-fine Gauss–Newton fit
//!   in the tests). The rig, which resamples a snapshot bilinearly, is within
//!   0.1 px at the edge (measured up to 0.09 px).
//! - A 256² render at zero yaw reads a `(N+1)²` grid of table corners (about
//!   0.15–0.3 ms on one thread of the 2-core dev machine, `bench_scene`); at
//!   non-zero yaw each pixel needs sixteen table reads (about 1–2 ms).
//! - [`Map::procedural`] of the paper map (2400², [`MapConfig::paper`]) takes
//!   about 135 ms of CPU on one thread (`Par::Rayon` splits the base layer by
//!   rows, bit-identical); a map holds 12 bytes per pixel (plane + `f64`
//!   summed-area table): 69 MB for the paper map.
//!
//! # Evaluation pairs for the motion model
//!
//! A reference/live pair with a known translation and scale is two renders.
//! With the camera at reference altitude `z_ref`, a live image shifted by
//! `(dx, dy)` *reference pixels* and zoomed by `s` (a ground feature at
//! centred reference pixel `p` appears at live pixel `s·p + (dx, dy)`;
//! motion-model conventions: `u = a1·x + a2·y + a3` with `a1 = a5 = s − 1`,
//! `(a3, a6) = (dx, dy)`) comes from
//!
//! ```text
//! z_live = z_ref / s,     (x, y)_live = (x, y)_ref − gsd(z_live) · (dx, dy)
//! ```
//!
//! which is motion-model's pose-offset formula (`motion_model::pose_offset`:
//! `s = 1 + (a1 + a5)/2`, `z_live = z_ref/s`, `ΔXY = −gsd(z_live)·(a3, a6)`)
//! read backwards. Offsets up to
//! ±20 px and scales 0.93–1.08 at `z_ref = 2000 m` keep a 256² footprint
//! (≈ 717 m across) comfortably inside the 3.36 km paper map when the
//! reference sits near the middle.
//!
//! # Examples
//!
//! ```
//! use entropy_image::Par;
//! use nav_scene::{Appearance, Camera, CameraConfig, Map, MapConfig, Pose, ReferenceRig};
//!
//! // A small procedural map, 600 × 600 px at 1.4 m (840 m across); the
//! // paper-scale one is `MapConfig::paper()`.
//! let map = Map::procedural(&MapConfig::with_size(600, 600), 7, Par::Seq)?;
//! // The paper's ground sampling (2.8 m per pixel at 2000 m), 128² pixels.
//! let camera = Camera::new(CameraConfig { size_px: 128, ..CameraConfig::paper() })?;
//! let centre = 300.0 * map.metres_per_px();
//!
//! // A reference at 2000 m and a live image shifted by (+3, −2) reference
//! // pixels and zoomed by s = 1.05 (the carrier is lower).
//! let z_ref = 2000.0;
//! let reference_pose = Pose::new(centre, centre, z_ref);
//! let s = 1.05;
//! let z_live = z_ref / s;
//! let gsd_live = camera.gsd(z_live);
//! let live_pose = Pose::new(centre - 3.0 * gsd_live, centre + 2.0 * gsd_live, z_live);
//!
//! // The reference as the paper's rig makes it, the live image with a
//! // darker exposure and sensor noise.
//! let reference = ReferenceRig::paper(camera).render(&map, reference_pose)?;
//! let live = camera.render(&map, live_pose)?;
//! let live = Appearance { gain: 0.9, noise_sigma: 0.01, ..Appearance::neutral() }
//!     .apply(&live, 42)?;
//! assert_eq!(reference.dimensions(), (128, 128));
//! assert_eq!(live.dimensions(), (128, 128));
//!
//! // Leaving the map is an error, not a panic.
//! let off_map = Pose::new(0.0, 0.0, z_ref);
//! assert!(!camera.contains(&map, off_map));
//! assert!(camera.render(&map, off_map).is_err());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod appearance;
mod camera;
mod error;
mod map;
mod normal;
mod pose;
mod procedural;
mod rig;

pub use appearance::Appearance;
pub use camera::{Camera, CameraConfig};
pub use entropy_image::Plane;
pub use error::SceneError;
/// The georeference types a [`Map`] carries (from `geo-raster`).
pub use geo_raster::{Crs, GeoRaster, GeoReference, GeoTransform};
pub use map::Map;
pub use pose::{Pose, PoseDelta, wrap_angle};
pub use procedural::{FlatPatch, MapConfig};
pub use rig::{Imager, ReferenceRig, RigConfig};
