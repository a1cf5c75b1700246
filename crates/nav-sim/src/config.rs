//! The scenario: every constant of a run, as TOML, with the paper preset.

use motion_model::{AlignerSpec, GroundSampling};
use nav_scene::{
    Appearance, Camera, CameraConfig, Imager, Map, MapConfig, ReferenceRig, RigConfig,
};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::error::check_pose;
use crate::{
    CarrierConfig, LoopConfig, MapScene, NavError, Plan, PlanSpec, Pose, PoseDelta, TrackerConfig,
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
    /// An image file (loaded by the front end) with its ground sampling.
    Image {
        /// Path of the image.
        path: String,
        /// Metres per image pixel.
        metres_per_px: f64,
    },
}

/// A whole navigation scenario. Unknown fields are errors; every field is
/// required except the keys of `aligner` and the yaw ones (`yaw_rad`, `dyaw_rad`, `carrier.yaw_gain`,
/// `carrier.yaw_sigma_rad`, `tracker.yaw`: default 0 / none) and
/// `tracker.reset_after_gated` (default none). Start from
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
    /// The ground.
    pub map: MapSpec,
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
        }
    }

    /// The paper's scenario flown with the library's default aligner
    /// ([`AlignerSpec::default`]: the gradient-magnitude plane, ECC affine,
    /// the global stage when the filter's prior does not converge), the
    /// method measured best on real imagery, and a filter that uses what the
    /// aligner knows ([`TrackerConfig::real`]): `R` from each estimate's
    /// covariance with the measured inflation and floor
    /// ([`crate::MeasurementNoise::real`]), unreliable estimates flown on
    /// prediction.
    #[must_use]
    pub fn real() -> Self {
        Self {
            name: "real".into(),
            aligner: AlignerSpec::default(),
            tracker: TrackerConfig::real(),
            ..Self::paper()
        }
    }

    /// A named preset (`"paper"`, `"real"`).
    ///
    /// # Errors
    /// An unknown name.
    pub fn preset(name: &str) -> Result<Self, NavError> {
        match name {
            "paper" => Ok(Self::paper()),
            "real" => Ok(Self::real()),
            _ => Err(NavError::InvalidConfig {
                field: "preset",
                value: name.to_string(),
                reason: "unknown preset (known: paper, real)",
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
        let mpp = match &self.map {
            MapSpec::Procedural {
                metres_per_px,
                width_px,
                height_px,
                ..
            } => {
                if *width_px == 0 || *height_px == 0 {
                    return Err(NavError::InvalidConfig {
                        field: "map.width_px",
                        value: format!("{width_px}x{height_px}"),
                        reason: "must be non-zero",
                    });
                }
                *metres_per_px
            }
            MapSpec::Image { metres_per_px, .. } => *metres_per_px,
        };
        if !(mpp.is_finite() && mpp > 0.0) {
            return Err(NavError::InvalidConfig {
                field: "map.metres_per_px",
                value: mpp.to_string(),
                reason: "must be finite and positive",
            });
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
            MapSpec::Image { .. } => Ok(None),
        }
    }

    /// The [`crate::Scene`] of this scenario over `map`.
    ///
    /// # Errors
    /// An invalid camera or appearance.
    pub fn scene(&self, map: impl Into<Arc<Map>>) -> Result<MapScene, NavError> {
        let map = map.into();
        let camera = self.camera()?;
        let reference = match self.camera.reference_images {
            ReferenceMode::Camera => Imager::Camera(camera),
            ReferenceMode::PaperRig => Imager::Rig(ReferenceRig::new(camera, &RigConfig::paper())?),
        };
        let appearance = Appearance::from(self.appearance);
        appearance.validate()?;
        Ok(MapScene {
            map,
            reference,
            live: camera,
            appearance,
            seed: self.seed ^ 0x5EED_1AAE,
        })
    }
}
