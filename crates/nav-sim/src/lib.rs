//! The navigation simulator of Huang, Liu & Liu (2015), section 3.3: a
//! carrier flies off its plan, measures its offset from the plan by
//! aligning a live nadir image with the reference image of the planned
//! pose, filters the offset with a Kalman filter, and steers back.
//!
//! # The loop
//!
//! With `P_k` the planned pose, `T_k` the true pose and `x_k = T_k − P_k`
//! the offset, each step ([`navigate`]):
//!
//! ```text
//! z_k     = measure(P_k, T_k)                 reference at P_k, live at T_k, align, convert
//! x̂_k     = Kalman update of x̂_k⁻ with z_k    H = I, R = diag(σ_z²) or from z_k's covariance, NIS gate
//! c_k     = g ⊙ x̂_k                           commanded correction
//! T_{k+1} = T_k + (P_{k+1} − P_k) − c_k + w_k  w_k ~ N(0, diag(σ_w²))
//! x̂_{k+1}⁻ = x̂_k − c_k,  P⁻ = P + Q           F = I, B = −I, u = c_k, Q = diag(σ_w²)
//! ```
//!
//! The measurement converts the aligner's affine (paper eq. 8, centred
//! source pixels) to a pose offset (motion-model's pose offset):
//! `s = 1 + (a1 + a5)/2`, `z_live = z_ref / s`,
//! `ΔXY = −gsd(z_live)·(a3, a6)`, `gsd(z) = 2.8 m · z / 2000 m`
//! ([`offset_from_affine`], over `motion_model::pose_offset`).
//!
//! A step whose estimate fails (too little texture, singular fit, a filter
//! rejection), whose NIS is gated out, or (under the `predict` policy) whose
//! estimate the aligner flags unreliable flies on prediction and is counted
//! ([`StepStatus`]); a step whose images would leave the map ends the run
//! with [`RunStatus::LeftMap`].
//!
//! # What the aligner knows
//!
//! A [`Measurement`] carries, besides the offset, the covariance of that
//! offset in its own world frame ([`MeasurementCovariance`]: the aligner's
//! 6×6 parameter covariance in centred source pixels, through
//! `motion_model::pose_offset_with_covariance` to metres and radians in the
//! reference image frame, turned by the reference heading,
//! [`offset_covariance_from_affine`]), the estimate's status and its
//! confidence. The tracker chooses ([`TrackerConfig`]):
//!
//! - `R` ([`MeasurementNoise`]): `fixed` = `diag(measurement_sigma_m²)` (the
//!   paper preset, unchanged), or `from_estimate` =
//!   `inflation · C + diag(floor²)`, the inflation and floor keeping an
//!   optimistic covariance from making the filter overconfident;
//! - an unreliable estimate ([`UnreliablePolicy`]): `use` it as before, or
//!   `predict`: fly the step on prediction ([`StepStatus::Unreliable`],
//!   counted in [`RunResult::n_unreliable_steps`]).
//!
//! [`Scenario::real`] takes both from the aligner. Every run reports its
//! consistency ([`Consistency`]: mean NEES of the estimate against the true
//! offset and mean NIS, each χ² with the state dimension as degrees of
//! freedom); [`monte_carlo_consistency`] pools runs with the 95 % band of the
//! Monte-Carlo mean.
//!
//! # Plugging in
//!
//! The loop speaks only [`Measure`]. [`ImageMeasure`] is the real one: any
//! [`Scene`] (here [`MapScene`] over `nav-scene`) plus any
//! `motion_model::Aligner`. [`OracleMeasure`] reads the exact affine off the
//! true and planned poses, for testing the loop without images.
//! [`Scenario`] holds every constant (TOML, `deny_unknown_fields`) with the
//! [`Scenario::paper`] preset.
//!
//! # Maps and worlds
//!
//! A scenario's `[map]` is procedural, an image file or a GeoTIFF band
//! ([`MapSpec`]); reference images come from it and every position is
//! metres in its frame. An optional `[world]` of the same forms is what the
//! live camera sees instead (another sensor, band or date), placed on the
//! map's grid by [`Scenario::ground`]: same CRS and overlapping, or an
//! error naming both; resampled (exact area means) when its grid differs.
//! [`Scenario::scene_over`] refuses a ground too small for the camera at
//! `start` / `planned_start` ([`NavError::FootprintOffGround`]) before the
//! first step. A georeferenced map turns nav-frame positions into its CRS
//! (`nav_scene::Map::to_map_coordinates`).
//!
//! # Examples
//!
//! The paper scenario flown with the exact oracle:
//!
//! ```
//! use nav_sim::{OracleMeasure, RunStatus, Scenario, navigate};
//!
//! let scenario = Scenario::paper();
//! let plan = scenario.plan()?;
//! let mut oracle = OracleMeasure::exact(scenario.sampling());
//! let run = navigate(&scenario.loop_config(), &plan, &mut oracle)?;
//! assert_eq!(run.status, RunStatus::Completed);
//! assert_eq!(run.iterations_flown, 75);
//! // Started (56, −56, −140) m off the plan; ends within a few σ of the
//! // 2 m motion error.
//! let e = run.final_error;
//! assert!(e.dx_m.abs() < 10.0 && e.dy_m.abs() < 10.0 && e.dz_m.abs() < 10.0);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod carrier;
mod config;
mod consistency;
mod error;
mod measure;
mod plan;
mod scene;
mod sim;
mod tracker;

pub use carrier::{Carrier, CarrierConfig};
pub use config::{
    AppearanceSpec, CameraSpec, Ground, MapSpec, PAPER_METRES_PER_MAP_PX, ReferenceMode, Scenario,
};
pub use consistency::{
    CONSISTENCY_BAND_PROBABILITY, ChiSquareMean, Consistency, MonteCarloConsistency,
    monte_carlo_consistency,
};
pub use error::{Footprint, NavError};
pub use measure::{
    FitSummary, ImageMeasure, Measure, Measurement, MeasurementCovariance, OracleMeasure,
    affine_between, offset_covariance_from_affine, offset_from_affine,
};
/// The scenario's `aligner` and its choices, from `motion-model`.
pub use motion_model::{AlignerSpec, EntropyModelKind, EstimatorKind, TransformKind};
/// An estimate's status and why it is unreliable ([`Measurement::status`]), from `motion-model`.
pub use motion_model::{Status as EstimateStatus, Unreliable};
pub use nav_scene::{Pose, PoseDelta, wrap_angle};
pub use plan::{Plan, PlanSpec};
pub use scene::{MapScene, Role, Scene, World};
pub use sim::{
    LoopConfig, RECORDS_CSV_HEADER, RunResult, RunStatus, StepRecord, StepStatus, navigate,
};
pub use tracker::{
    MeasurementNoise, OffsetTracker, REAL_COVARIANCE_INFLATION, REAL_FLOOR_SIGMA_RAD,
    REAL_FLOOR_SIGMA_XY_M, REAL_FLOOR_SIGMA_Z_M, TrackerConfig, TrackerUpdate, UnreliablePolicy,
    YawTracking,
};
