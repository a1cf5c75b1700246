//! The scenario: every constant of a run, as TOML, with the paper preset.

use geo_raster::{GeoRaster, GeoReference};
use motion_model::{AlignerSpec, GroundSampling};
use nav_scene::{
    Appearance, Camera, CameraConfig, Imager, Map, MapConfig, ReferenceRig, RigConfig,
};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::error::check_pose;
use crate::scene::World;
use crate::{
    CarrierConfig, LoopConfig, MapScene, NavError, Plan, PlanSpec, Pose, PoseDelta, Role, Scene,
    TrackerConfig,
};

/// Metres per map pixel in the paper's figures and start coordinates.
pub const PAPER_METRES_PER_MAP_PX: f64 = 2.8;

/// How reference images are made.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReferenceMode {
    /// Rendered directly at the planned pose.
    Camera,
    /// The paper's rig: snapshots at 1850, 1900, …, 2150 m, rescaled.
    PaperRig,
}

/// The nadir camera.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    /// Image side, pixels (square images).
    pub image_size_px: u32,
    /// Ground sampling at `reference_altitude_m`, metres per pixel.
    pub metres_per_px_at: f64,
    /// Altitude of that sampling, metres.
    pub reference_altitude_m: f64,
    /// How reference images are made.
    pub reference_images: ReferenceMode,
}

/// The live image's photometric change against the reference (see
/// `nav_scene::Appearance`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AppearanceSpec {
    /// Multiplicative gain.
    pub gain: f64,
    /// Additive offset.
    pub offset: f64,
    /// Gamma exponent.
    pub gamma: f64,
    /// Gaussian sensor noise σ (intensity units).
    pub noise_sigma: f64,
    /// Gaussian blur σ, pixels (0 = none).
    pub blur_sigma_px: f64,
}

impl From<AppearanceSpec> for Appearance {
    fn from(spec: AppearanceSpec) -> Self {
        Appearance {
            gain: spec.gain,
            offset: spec.offset,
            gamma: spec.gamma,
            noise_sigma: spec.noise_sigma,
            blur_sigma_px: spec.blur_sigma_px,
        }
    }
}

/// Where the ground comes from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum MapSpec {
    /// `nav_scene::Map::procedural` with `MapConfig::paper()` features at
    /// this size.
    Procedural {
        /// Terrain seed.
        seed: u64,
        /// Width, map pixels.
        width_px: u32,
        /// Height, map pixels.
        height_px: u32,
        /// Metres per map pixel.
        metres_per_px: f64,
    },
    /// An image file (any format the `image` crate reads, as luma in
    /// `[0, 1]`) with its ground sampling.
    Image {
        /// Path of the image.
        path: String,
        /// Metres per image pixel.
        metres_per_px: f64,
    },
    /// One band of a GeoTIFF (`geo_raster::read`; also a plain TIFF), its
    /// samples stretched to `[0, 1]` (`nav_scene::Map::from_geo_raster`),
    /// georeferenced when the file is.
    #[serde(rename = "geotiff")]
    GeoTiff {
        /// Path of the file.
        path: String,
        /// Band, numbered from 1 (default 1).
        #[serde(default = "first_band")]
        band: u16,
        /// Metres per pixel when the file has no georeferencing (or one in
        /// degrees); ignored otherwise — the file's pixel size wins.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        metres_per_px: Option<f64>,
    },
}

fn first_band() -> u16 {
    1
}

impl MapSpec {
    /// Loads the ground this spec names: builds the procedural map, or
    /// reads the file.
    ///
    /// # Errors
    /// [`NavError::MapFile`] for a file that cannot be read or decoded;
    /// [`NavError::Scene`] for a map that cannot be built from it.
    pub fn load(&self, par: entropy_image::Par) -> Result<Map, NavError> {
        match self {
            MapSpec::Procedural {
                seed,
                width_px,
                height_px,
                metres_per_px,
            } => {
                let config = MapConfig {
                    metres_per_px: *metres_per_px,
                    ..MapConfig::with_size(*width_px, *height_px)
                };
                Ok(Map::procedural(&config, *seed, par)?)
            }
            MapSpec::Image {
                path,
                metres_per_px,
            } => {
                let plane = image::open(path)
                    .map_err(|source| NavError::MapFile {
                        path: path.clone(),
                        reason: source.to_string(),
                    })?
                    .to_luma32f();
                Map::from_plane(plane, *metres_per_px).map_err(|source| NavError::MapData {
                    path: path.clone(),
                    source,
                })
            }
            MapSpec::GeoTiff {
                path,
                band,
                metres_per_px,
            } => {
                let raster = geo_raster::read(path, *band).map_err(|source| NavError::MapFile {
                    path: path.clone(),
                    reason: source.to_string(),
                })?;
                Map::from_geo_raster(&raster, *metres_per_px).map_err(|source| NavError::MapData {
                    path: path.clone(),
                    source,
                })
            }
        }
    }

    /// The raster of a [`MapSpec::GeoTiff`], `None` for the other forms.
    ///
    /// # Errors
    /// [`NavError::MapFile`] naming the file and what is wrong with it.
    pub fn read_raster(&self) -> Result<Option<GeoRaster>, NavError> {
        match self {
            MapSpec::GeoTiff { path, band, .. } => {
                geo_raster::read(path, *band)
                    .map(Some)
                    .map_err(|source| NavError::MapFile {
                        path: path.clone(),
                        reason: source.to_string(),
                    })
            }
            _ => Ok(None),
        }
    }

    /// The file this spec reads, if any.
    #[must_use]
    pub fn path(&self) -> Option<&str> {
        match self {
            MapSpec::Procedural { .. } => None,
            MapSpec::Image { path, .. } | MapSpec::GeoTiff { path, .. } => Some(path),
        }
    }

    /// Checks the spec's values (not the file); `section` is `"map"` or
    /// `"world"`.
    fn validate(&self, section: &'static str) -> Result<(), NavError> {
        let mpp = match self {
            MapSpec::Procedural {
                metres_per_px,
                width_px,
                height_px,
                ..
            } => {
                if *width_px == 0 || *height_px == 0 {
                    return Err(NavError::InvalidConfig {
                        field: if section == "map" {
                            "map.width_px"
                        } else {
                            "world.width_px"
                        },
                        value: format!("{width_px}x{height_px}"),
                        reason: "must be non-zero",
                    });
                }
                Some(*metres_per_px)
            }
            MapSpec::Image { metres_per_px, .. } => Some(*metres_per_px),
            MapSpec::GeoTiff {
                band,
                metres_per_px,
                ..
            } => {
                if *band == 0 {
                    return Err(NavError::InvalidConfig {
                        field: if section == "map" {
                            "map.band"
                        } else {
                            "world.band"
                        },
                        value: "0".into(),
                        reason: "bands are numbered from 1",
                    });
                }
                *metres_per_px
            }
        };
        if let Some(mpp) = mpp
            && !(mpp.is_finite() && mpp > 0.0)
        {
            return Err(NavError::InvalidConfig {
                field: if section == "map" {
                    "map.metres_per_px"
                } else {
                    "world.metres_per_px"
                },
                value: mpp.to_string(),
                reason: "must be finite and positive",
            });
        }
        Ok(())
    }

    /// The nav-frame bounds of a procedural map, known without building it.
    fn procedural_bounds_m(&self) -> Option<[f64; 4]> {
        match self {
            MapSpec::Procedural {
                width_px,
                height_px,
                metres_per_px: m,
                ..
            } => Some([
                -0.5 * m,
                (f64::from(*width_px) - 0.5) * m,
                -0.5 * m,
                (f64::from(*height_px) - 0.5) * m,
            ]),
            _ => None,
        }
    }
}

/// The ground of a run: the map (reference images) and, when the scenario
/// has a `[world]`, the imagery the live camera sees, on the map's grid.
#[derive(Clone, Debug)]
pub struct Ground {
    /// The map: reference images come from it, positions are in its frame.
    pub map: Arc<Map>,
    /// The live camera's ground, `None` = the map itself.
    pub world: Option<World>,
}

impl From<Arc<Map>> for Ground {
    fn from(map: Arc<Map>) -> Self {
        Self { map, world: None }
    }
}

impl From<Map> for Ground {
    fn from(map: Map) -> Self {
        Arc::new(map).into()
    }
}

/// A whole navigation scenario. Unknown fields are errors; every field is
/// required except the keys of `aligner` and the yaw ones (`yaw_rad`, `dyaw_rad`, `carrier.yaw_gain`,
/// `carrier.yaw_sigma_rad`, `tracker.yaw`: default 0 / none) and
/// `tracker.reset_after_gated` (default none) and `world` (default: the
/// map). Start from
/// [`Scenario::paper`] (`scenarios/paper.toml` in this crate is its TOML).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// A name for reports.
    pub name: String,
    /// Seed of the carrier's motion error (and, plus the step, of the live
    /// image noise).
    pub seed: u64,
    /// Steps to fly.
    pub iterations: usize,
    /// The carrier's true start pose, metres.
    pub start: Pose,
    /// The plan's first pose, metres.
    pub planned_start: Pose,
    /// The plan from `planned_start`.
    pub plan: PlanSpec,
    /// Steering and motion error.
    pub carrier: CarrierConfig,
    /// The offset filter.
    pub tracker: TrackerConfig,
    /// The camera.
    pub camera: CameraSpec,
    /// The measurement: transform, entropy model, estimator and their
    /// parameters (`motion_model::AlignerSpec`; every key optional, the
    /// library defaults for the others).
    pub aligner: AlignerSpec,
    /// Live-versus-reference appearance.
    pub appearance: AppearanceSpec,
    /// The ground: the reference images, and the frame of every position.
    pub map: MapSpec,
    /// The imagery the live camera sees, in the same form as `map`
    /// (optional; default: the map itself, as without it). Must share the
    /// map's CRS and overlap it; see [`Scenario::ground`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world: Option<MapSpec>,
}

impl Scenario {
    /// The paper's scenario (section 4.1) and the constants it leaves open:
    ///
    /// - **start** (160, 160, 1.86) and **planned start** (140, 180, 2.00)
    ///   in (map px of 2.8 m, map px, km), i.e. (448, 448, 1860) m and
    ///   (392, 504, 2000) m: an initial offset of (+56, −56, −140) m, which
    ///   at 2000 m is (+20, −20) image pixels and a zoom of 2000/1860 ≈ 1.075;
    /// - **75 iterations** (paper);
    /// - **plan**: a straight line at constant altitude, (+4, +4, 0) m per
    ///   step (5.7 m per step, 424 m in all) toward the map's interior. The
    ///   paper does not give its speed; a step of about two image pixels
    ///   keeps the reference and live images dominated by the offset being
    ///   corrected, as in the paper's setting where "the reference point is
    ///   moved with the flight", and keeps every footprint on the 3.36 km map;
    /// - **carrier motion error** σ = 2 m per step in X, Y and Z: the
    ///   "inevitable random error" of the paper, chosen below its 10 m claim
    ///   so that the claim tests the measurement and not the disturbance;
    /// - **steering gain** 0.5 per axis: halves the estimated offset each
    ///   step (56 m → under 2 m in about 6 steps with a good estimate) while
    ///   passing only half of any single bad measurement into the path;
    /// - **tracker**: prior σ (100, 100, 200) m (covers the unknown initial
    ///   offset, so the first measurement passes the gate), process σ equal
    ///   to the motion error, measurement σ (1.5, 1.5, 5) m (about half an
    ///   image pixel in X/Y; a scale error of 0.25 % in Z), NIS gate at
    ///   probability 0.999 on 3 degrees of freedom (bound 16.27);
    /// - **camera**: 256 × 256 pixels (the size the speed goal names),
    ///   2.8 m per pixel at 2000 m (the paper's camera), references from the paper's
    ///   rig (snapshots every 50 m from 1850 to 2150 m);
    /// - **aligner**: CEI (the paper's method) with the proportional model and
    ///   the direct estimator ([`AlignerSpec::paper`], pinned: the
    ///   library's default aligner is the real-imagery one, see
    ///   [`Scenario::real`]);
    /// - **appearance**: neutral gain/offset/gamma with sensor noise σ 0.01
    ///   (about 1 % of the intensity range), no blur: the live camera is not
    ///   the one that took the references;
    /// - **map**: procedural, seed 1, 2400 × 2400 px at 1.4 m (3.36 km, half
    ///   the camera's sampling at 2000 m, as `nav_scene::MapConfig::paper`).
    #[must_use]
    pub fn paper() -> Self {
        Self {
            name: "paper".into(),
            seed: 2015,
            iterations: 75,
            // (160, 160, 1.86) and (140, 180, 2.00) in (px of 2.8 m, px, km),
            // written in exact metres so that the TOML reads cleanly.
            start: Pose::new(448.0, 448.0, 1860.0),
            planned_start: Pose::new(392.0, 504.0, 2000.0),
            plan: PlanSpec::Straight {
                step: PoseDelta::new(4.0, 4.0, 0.0),
            },
            carrier: CarrierConfig::paper(),
            tracker: TrackerConfig::paper(),
            camera: CameraSpec {
                image_size_px: 256,
                metres_per_px_at: 2.8,
                reference_altitude_m: 2000.0,
                reference_images: ReferenceMode::PaperRig,
            },
            aligner: AlignerSpec::paper(),
            appearance: AppearanceSpec {
                gain: 1.0,
                offset: 0.0,
                gamma: 1.0,
                noise_sigma: 0.01,
                blur_sigma_px: 0.0,
            },
            map: MapSpec::Procedural {
                seed: 1,
                width_px: 2400,
                height_px: 2400,
                metres_per_px: 1.4,
            },
            world: None,
        }
    }

    /// The paper's scenario flown with the library's default aligner but its
    /// orientation fallback
    /// ([`AlignerSpec::default`]: the gradient-magnitude plane, ECC affine
    /// reported as its nearest similarity,
    /// the global stage when the filter's prior does not converge), the
    /// method measured best on real imagery, and a filter that uses what the
    /// aligner knows ([`TrackerConfig::real`]): `R` from each estimate's
    /// covariance with the measured inflation and floor
    /// ([`crate::MeasurementNoise::real`]), unreliable estimates flown on
    /// prediction. Without [`AlignerSpec::default`]'s orientation fallback
    /// (`ecc_plane = "transform"`): flown in `cargo xtask reproduce` (100
    /// runs, session 9, `BEENAV_REPRODUCE_REAL_ECC_PLANE=orientation_fallback`) the fallback made the Landsat 7 → 8 flight's altitude
    /// worse (Z median 20.6 → 27.1 m, within 10 m 15 → 12 %; X 6.3 → 2.5 m)
    /// and did not rescue the Olinda near-infrared/red flight, at 2.5× that
    /// variant's time. With the default's shear-gated similarity refit
    /// (`motion_model::EccConfig::refit_similarity`, session 11; `cargo
    /// xtask reproduce --only -default --real-spec …` beside the projection
    /// alone, 100 runs): the one Olinda step the projection let through as
    /// `Ok` is flagged, Landsat 7 → 8 X median 6.0 → 4.7 m, Z 20.6 → 22.5 m,
    /// within 10 m 17 → 19 %, the Landsat 5 flights unchanged, at the same
    /// flight time.
    #[must_use]
    pub fn real() -> Self {
        Self {
            name: "real".into(),
            aligner: AlignerSpec {
                ecc_plane: motion_model::EccPlane::Transform,
                ..AlignerSpec::default()
            },
            tracker: TrackerConfig::real(),
            ..Self::paper()
        }
    }

    /// The paper's flight scaled to a small satellite tile: a 48 × 48
    /// camera of 30 m per pixel at 2000 m (1.44 km across, the Landsat
    /// pixel size), start (1556, 1444, 1860) m and planned start (1500,
    /// 1500, 2000) m — the paper's (+56, −56, −140) m offset around the
    /// middle of a 101 × 101 tile of 30 m (3.03 km) — and the paper's plan,
    /// which ends at (1800, 1800) m, inside such a tile. Everything else
    /// (aligner, filter, procedural map unless a file replaces it) is the
    /// paper's. For `beenav navigate --preset tile --map A.tif --world B.tif`.
    #[must_use]
    pub fn tile() -> Self {
        let paper = Self::paper();
        Self {
            name: "tile".into(),
            start: Pose::new(1556.0, 1444.0, 1860.0),
            planned_start: Pose::new(1500.0, 1500.0, 2000.0),
            camera: CameraSpec {
                image_size_px: 48,
                metres_per_px_at: 30.0,
                ..paper.camera
            },
            ..paper
        }
    }

    /// A named preset (`"paper"`, `"real"`, `"tile"`).
    ///
    /// # Errors
    /// An unknown name.
    pub fn preset(name: &str) -> Result<Self, NavError> {
        match name {
            "paper" => Ok(Self::paper()),
            "real" => Ok(Self::real()),
            "tile" => Ok(Self::tile()),
            _ => Err(NavError::InvalidConfig {
                field: "preset",
                value: name.to_string(),
                reason: "unknown preset (known: paper, real, tile)",
            }),
        }
    }

    /// Parses and validates a TOML scenario.
    ///
    /// # Errors
    /// Syntax errors, unknown or missing fields, invalid values.
    pub fn from_toml_str(text: &str) -> Result<Self, NavError> {
        let scenario: Scenario = toml::from_str(text)?;
        scenario.validate()?;
        Ok(scenario)
    }

    /// The scenario as TOML.
    ///
    /// # Errors
    /// Serialisation failure (not expected for valid scenarios).
    pub fn to_toml_string(&self) -> Result<String, NavError> {
        Ok(toml::to_string(self)?)
    }

    /// Checks every value.
    ///
    /// # Errors
    /// The first invalid field.
    pub fn validate(&self) -> Result<(), NavError> {
        if self.iterations == 0 {
            return Err(NavError::InvalidConfig {
                field: "iterations",
                value: "0".into(),
                reason: "must be at least 1",
            });
        }
        check_pose(&self.start, "start")?;
        check_pose(&self.planned_start, "planned_start")?;
        self.carrier.validate()?;
        self.tracker.validate()?;
        self.camera()?;
        Appearance::from(self.appearance).validate()?;
        self.map.validate("map")?;
        if let Some(world) = &self.world {
            world.validate("world")?;
        }
        // A procedural ground's size is known now: the camera must fit on
        // it at the start (live) and the planned start (reference).
        let camera = self.camera()?;
        if let Some(bounds) = self.map.procedural_bounds_m() {
            check_footprint(&camera, &self.planned_start, "planned_start", "map", bounds)?;
            if self.world.is_none() {
                check_footprint(&camera, &self.start, "start", "map", bounds)?;
            }
        }
        if let Some(bounds) = self.world.as_ref().and_then(MapSpec::procedural_bounds_m) {
            check_footprint(&camera, &self.start, "start", "world", bounds)?;
        }
        self.aligner.validate()?;
        self.plan()?;
        Ok(())
    }

    /// The plan of `iterations` steps.
    ///
    /// # Errors
    /// As [`PlanSpec::build`].
    pub fn plan(&self) -> Result<Plan, NavError> {
        self.plan.build(self.planned_start, self.iterations)
    }

    /// The loop settings.
    #[must_use]
    pub fn loop_config(&self) -> LoopConfig {
        LoopConfig {
            start: self.start,
            iterations: self.iterations,
            carrier: self.carrier,
            tracker: self.tracker,
            seed: self.seed,
        }
    }

    /// The camera's sampling law for the pose conversion.
    #[must_use]
    pub fn sampling(&self) -> GroundSampling {
        GroundSampling {
            metres_per_px_at: self.camera.metres_per_px_at,
            reference_altitude_m: self.camera.reference_altitude_m,
        }
    }

    /// The `nav-scene` camera.
    ///
    /// # Errors
    /// An invalid size or sampling.
    pub fn camera(&self) -> Result<Camera, NavError> {
        if !(self.camera.reference_altitude_m.is_finite() && self.camera.reference_altitude_m > 0.0)
        {
            return Err(NavError::InvalidConfig {
                field: "camera.reference_altitude_m",
                value: self.camera.reference_altitude_m.to_string(),
                reason: "must be finite and positive",
            });
        }
        Ok(Camera::new(CameraConfig {
            size_px: self.camera.image_size_px,
            gsd_per_altitude: self.camera.metres_per_px_at / self.camera.reference_altitude_m,
        })?)
    }

    /// The procedural map, or `None` for an image map (the front end loads
    /// it and calls `nav_scene::Map::from_plane`).
    ///
    /// # Errors
    /// As `nav_scene::Map::procedural`.
    pub fn procedural_map(&self, par: entropy_image::Par) -> Result<Option<Map>, NavError> {
        match &self.map {
            MapSpec::Procedural {
                seed,
                width_px,
                height_px,
                metres_per_px,
            } => {
                let config = MapConfig {
                    metres_per_px: *metres_per_px,
                    ..MapConfig::with_size(*width_px, *height_px)
                };
                Ok(Some(Map::procedural(&config, *seed, par)?))
            }
            MapSpec::Image { .. } | MapSpec::GeoTiff { .. } => Ok(None),
        }
    }

    /// Loads the map and the world (see [`MapSpec::load`]) and puts the
    /// world on the map's grid:
    ///
    /// - no `[world]`: the map itself;
    /// - both georeferenced: they must name the same CRS
    ///   ([`NavError::CrsMismatch`], no reprojection) and overlap
    ///   ([`NavError::NoOverlap`]); a world on another grid (origin, pixel
    ///   size or extent) is resampled onto the map's at load, each map pixel
    ///   the exact area mean of the world over it
    ///   (`geo_raster::GeoRaster::resample_onto`), then stretched to
    ///   `[0, 1]`; the live camera must stay where the world has data;
    /// - neither georeferenced: both grids start at pixel (0, 0) and each
    ///   keeps its own metres per pixel;
    /// - one georeferenced, the other not: [`NavError::GroundMismatch`].
    ///
    /// # Errors
    /// As above, and as [`MapSpec::load`].
    pub fn ground(&self, par: entropy_image::Par) -> Result<Ground, NavError> {
        let map = self.map.load(par)?;
        let Some(world_spec) = &self.world else {
            return Ok(Arc::new(map).into());
        };
        let world = match (map.georeference().copied(), world_spec.read_raster()?) {
            (Some(map_ref), Some(raster)) => {
                let Some(world_ref) = raster.georef else {
                    return Err(NavError::GroundMismatch {
                        reason: format!(
                            "the map is georeferenced ({}), the world {} is not",
                            crs_name(map_ref.epsg()),
                            world_spec.path().unwrap_or("")
                        ),
                    });
                };
                world_on_map_grid(&map, map_ref, &raster, world_ref, world_spec)?
            }
            (Some(map_ref), None) => {
                return Err(NavError::GroundMismatch {
                    reason: format!(
                        "the map is georeferenced ({}), the world ({}) is not",
                        crs_name(map_ref.epsg()),
                        world_spec.path().unwrap_or("procedural")
                    ),
                });
            }
            (None, raster) => {
                let fallback = match world_spec {
                    MapSpec::GeoTiff { metres_per_px, .. } => {
                        Some(metres_per_px.unwrap_or(map.metres_per_px()))
                    }
                    _ => None,
                };
                let world = match raster {
                    Some(raster) => {
                        if let Some(world_ref) = raster.georef {
                            return Err(NavError::GroundMismatch {
                                reason: format!(
                                    "the world {} is georeferenced ({}), the map is not",
                                    world_spec.path().unwrap_or(""),
                                    crs_name(world_ref.epsg())
                                ),
                            });
                        }
                        Map::from_geo_raster(&raster, fallback).map_err(|source| {
                            NavError::MapData {
                                path: world_spec.path().unwrap_or("").to_string(),
                                source,
                            }
                        })?
                    }
                    None => world_spec.load(par)?,
                };
                let coverage_m = world.bounds_m();
                World {
                    ground: Arc::new(world),
                    coverage_m,
                }
            }
        };
        Ok(Ground {
            map: Arc::new(map),
            world: Some(world),
        })
    }

    /// The [`crate::Scene`] of this scenario over `map` (the live camera
    /// sees the map itself): [`Scenario::scene_over`] without a world.
    ///
    /// # Errors
    /// As [`Scenario::scene_over`].
    pub fn scene(&self, map: impl Into<Arc<Map>>) -> Result<MapScene, NavError> {
        self.scene_over(Ground {
            map: map.into(),
            world: None,
        })
    }

    /// The [`crate::Scene`] of this scenario over `ground` (from
    /// [`Scenario::ground`], or any map): references from the map, live
    /// images from the world (or the map) with the appearance change.
    ///
    /// # Errors
    /// An invalid camera or appearance; [`NavError::FootprintOffGround`]
    /// when the reference camera at `planned_start` does not fit on the map
    /// or the live camera at `start` does not fit on the world (or the map):
    /// a ground too small for the camera is an error before the first step.
    pub fn scene_over(&self, ground: Ground) -> Result<MapScene, NavError> {
        let camera = self.camera()?;
        let reference = match self.camera.reference_images {
            ReferenceMode::Camera => Imager::Camera(camera),
            ReferenceMode::PaperRig => Imager::Rig(ReferenceRig::new(camera, &RigConfig::paper())?),
        };
        let appearance = Appearance::from(self.appearance);
        appearance.validate()?;
        let scene = MapScene {
            map: ground.map,
            world: ground.world,
            reference,
            live: camera,
            appearance,
            seed: self.seed ^ 0x5EED_1AAE,
        };
        let off = |pose: &Pose, what, ground, bounds_m| {
            let footprint_m = camera.footprint_m(*pose).unwrap_or([f64::NAN; 4]);
            NavError::FootprintOffGround {
                ground,
                what,
                at: Box::new(crate::error::Footprint {
                    pose: *pose,
                    footprint_m,
                    bounds_m,
                }),
            }
        };
        if !scene.contains(&self.planned_start, Role::Reference) {
            return Err(off(
                &self.planned_start,
                "planned_start",
                "map",
                scene.map.bounds_m(),
            ));
        }
        if !scene.contains(&self.start, Role::Live) {
            let (name, bounds) = match &scene.world {
                Some(world) => (
                    "world",
                    intersect(world.ground.bounds_m(), world.coverage_m),
                ),
                None => ("map", scene.map.bounds_m()),
            };
            return Err(off(&self.start, "start", name, bounds));
        }
        Ok(scene)
    }
}

/// The part of two nav-frame rectangles both cover.
fn intersect(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    [
        a[0].max(b[0]),
        a[1].min(b[1]),
        a[2].max(b[2]),
        a[3].min(b[3]),
    ]
}

fn crs_name(epsg: Option<u16>) -> String {
    epsg.map_or_else(|| "no EPSG code".to_string(), |code| format!("EPSG:{code}"))
}

/// [`NavError::FootprintOffGround`] unless the camera's footprint at `pose`
/// lies in `bounds_m`.
fn check_footprint(
    camera: &Camera,
    pose: &Pose,
    what: &'static str,
    ground: &'static str,
    bounds_m: [f64; 4],
) -> Result<(), NavError> {
    let f = camera.footprint_m(*pose)?;
    let tolerance = 1e-9 * (bounds_m[1] - bounds_m[0]).abs().max(1.0);
    if f[0] >= bounds_m[0] - tolerance
        && f[1] <= bounds_m[1] + tolerance
        && f[2] >= bounds_m[2] - tolerance
        && f[3] <= bounds_m[3] + tolerance
    {
        Ok(())
    } else {
        Err(NavError::FootprintOffGround {
            ground,
            what,
            at: Box::new(crate::error::Footprint {
                pose: *pose,
                footprint_m: f,
                bounds_m,
            }),
        })
    }
}

/// The world raster on the map's grid (both georeferenced): same CRS,
/// overlapping, resampled unless the grids are equal.
fn world_on_map_grid(
    map: &Map,
    map_ref: GeoReference,
    raster: &GeoRaster,
    world_ref: GeoReference,
    spec: &MapSpec,
) -> Result<World, NavError> {
    if map_ref.crs != world_ref.crs {
        return Err(NavError::CrsMismatch {
            map: crs_name(map_ref.epsg()),
            world: crs_name(world_ref.epsg()),
        });
    }
    let map_bounds = map_ref.transform.bounds(map.width(), map.height());
    let world_bounds = world_ref.transform.bounds(raster.width, raster.height);
    let Some(common) = map_bounds.intersection(&world_bounds) else {
        return Err(NavError::NoOverlap {
            map: format!("{map_bounds:?}"),
            world: format!("{world_bounds:?}"),
        });
    };
    let same_grid = world_ref.transform == map_ref.transform
        && (raster.width, raster.height) == (map.width(), map.height());
    let mut on_grid = if same_grid {
        raster.clone()
    } else {
        raster
            .resample_onto(&map_ref.transform, map.width(), map.height())
            .map_err(|source| NavError::MapFile {
                path: spec.path().unwrap_or("").to_string(),
                reason: source.to_string(),
            })?
    };
    // Map pixels the world does not cover get its mean: the live camera
    // never sees them (it must stay inside `coverage_m`), but the map type
    // needs finite samples.
    let (sum, n) = on_grid
        .data
        .iter()
        .filter(|v| v.is_finite())
        .fold((0.0_f64, 0usize), |(s, n), &v| (s + f64::from(v), n + 1));
    #[allow(clippy::cast_possible_truncation)]
    let mean = if n > 0 { (sum / n as f64) as f32 } else { 0.0 };
    for v in &mut on_grid.data {
        if !v.is_finite() {
            *v = mean;
        }
    }
    let world = Map::from_geo_raster(&on_grid, Some(map.metres_per_px())).map_err(|source| {
        NavError::MapData {
            path: spec.path().unwrap_or("").to_string(),
            source,
        }
    })?;
    // `common` in the nav frame: x = (col − ½)·m, y = (row − ½)·m
    let m = map.metres_per_px();
    let t = map_ref.transform;
    let (c0, r0) = t.map_to_pixel(common.min_easting, common.max_northing);
    let (c1, r1) = t.map_to_pixel(common.max_easting, common.min_northing);
    let coverage_m = [
        (c0 - 0.5) * m,
        (c1 - 0.5) * m,
        (r0 - 0.5) * m,
        (r1 - 0.5) * m,
    ];
    Ok(World {
        ground: Arc::new(world),
        coverage_m,
    })
}
