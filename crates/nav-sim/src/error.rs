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
