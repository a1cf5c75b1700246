//! The crate's one error type.

use crate::Pose;

/// Everything that can go wrong in this crate.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum NavError {
    /// A configuration value out of range.
    #[error("invalid {field} = {value}: {reason}")]
    InvalidConfig {
        /// Which field (dotted path).
        field: &'static str,
        /// The value given, as text.
        value: String,
        /// Why it is rejected.
        reason: &'static str,
    },
    /// A pose with non-finite coordinates or a non-positive altitude.
    #[error(
        "invalid {what} pose (x {x_m} m, y {y_m} m, z {z_m} m, yaw {yaw_rad} rad): coordinates must be finite and z > 0"
    )]
    InvalidPose {
        /// Which pose (`"start"`, `"plan"`, …).
        what: &'static str,
        /// East, metres.
        x_m: f64,
        /// North-down, metres.
        y_m: f64,
        /// Altitude, metres.
        z_m: f64,
        /// Heading, radians.
        yaw_rad: f64,
    },
    /// The plan has fewer poses than the run needs.
    #[error("plan has {found} poses, the run needs {needed} (iterations + 1)")]
    PlanTooShort {
        /// Poses the run needs.
        needed: usize,
        /// Poses in the plan.
        found: usize,
    },
    /// A measurement that is not a finite number.
    #[error("measurement source returned a non-finite offset at step {step}")]
    NonFiniteMeasurement {
        /// Step index.
        step: usize,
    },
    /// A measurement whose reported covariance is not finite.
    #[error("measurement source reported a non-finite covariance")]
    NonFiniteCovariance,
    /// The scenario file does not parse.
    #[error("scenario file: {0}")]
    Toml(#[from] toml::de::Error),
    /// The scenario does not serialise.
    #[error("scenario serialisation: {0}")]
    TomlWrite(#[from] toml::ser::Error),
    /// The Kalman filter rejected its inputs.
    #[error(transparent)]
    Kalman(#[from] kalman::KalmanError),
    /// The motion estimate or its conversion failed.
    #[error(transparent)]
    Motion(#[from] motion_model::MotionError),
    /// The scene could not render.
    #[error(transparent)]
    Scene(#[from] nav_scene::SceneError),
    /// A map or world file that cannot be read or decoded.
    #[error("cannot read {path}: {reason}")]
    MapFile {
        /// The file.
        path: String,
        /// What is wrong (the reader's message).
        reason: String,
    },
    /// A map or world file that decodes but cannot be a map (no ground
    /// sampling, non-square pixels, NaN samples, …).
    #[error("map {path}: {source}")]
    MapData {
        /// The file.
        path: String,
        /// Why.
        source: nav_scene::SceneError,
    },
    /// Map and world in different coordinate systems (no reprojection).
    #[error(
        "map and world are in different coordinate systems: map {map}, world {world} (no reprojection: give both in one CRS)"
    )]
    CrsMismatch {
        /// The map's CRS (`EPSG:n`).
        map: String,
        /// The world's CRS.
        world: String,
    },
    /// Map and world do not overlap.
    #[error("map and world do not overlap: map covers {map}, world covers {world}")]
    NoOverlap {
        /// The map's extent, map coordinates.
        map: String,
        /// The world's extent.
        world: String,
    },
    /// Map and world cannot be put on one grid.
    #[error("map and world: {reason}")]
    GroundMismatch {
        /// Why.
        reason: String,
    },
    /// The camera at the start (or the reference camera at the planned
    /// start) does not fit on its ground: too small a map for the camera.
    #[error(
        "the camera footprint at {what} (x {} m, y {} m, z {} m) spans x [{:.1}, {:.1}] m, y [{:.1}, {:.1}] m, outside the {ground}'s [{:.1}, {:.1}] x [{:.1}, {:.1}] m: the {ground} is too small for this camera and pose (use a smaller camera, a lower altitude or another start)",
        at.pose.x_m, at.pose.y_m, at.pose.z_m, at.footprint_m[0], at.footprint_m[1], at.footprint_m[2], at.footprint_m[3], at.bounds_m[0], at.bounds_m[1], at.bounds_m[2], at.bounds_m[3]
    )]
    FootprintOffGround {
        /// `"map"` or `"world"`.
        ground: &'static str,
        /// `"start"` or `"planned_start"`.
        what: &'static str,
        /// Where, and how far off.
        at: Box<Footprint>,
    },
}

/// The numbers of [`NavError::FootprintOffGround`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Footprint {
    /// The pose.
    pub pose: Pose,
    /// The camera footprint `[min_x, max_x, min_y, max_y]`, metres.
    pub footprint_m: [f64; 4],
    /// The ground's usable extent, metres.
    pub bounds_m: [f64; 4],
}

/// [`NavError::InvalidPose`] naming `what` unless [`Pose::is_valid`].
pub(crate) fn check_pose(pose: &Pose, what: &'static str) -> Result<(), NavError> {
    if pose.is_valid() {
        Ok(())
    } else {
        Err(NavError::InvalidPose {
            what,
            x_m: pose.x_m,
            y_m: pose.y_m,
            z_m: pose.z_m,
            yaw_rad: pose.yaw_rad,
        })
    }
}
