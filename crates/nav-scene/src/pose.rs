//! Poses and pose differences in world metres: where the camera is, and the
//! arithmetic of moving it.

use serde::{Deserialize, Serialize};

use crate::SceneError;

/// Where the camera (the carrier) is: ground position, altitude and heading.
///
/// `x_m` east (map columns), `y_m` along map rows (down the map image),
/// `z_m` altitude above ground, all in metres; `yaw_rad` the rotation of the
/// camera's axes against the map's, radians, positive from +X toward +Y
/// (0 = camera axes on the map axes; see [`Camera`](crate::Camera) for the
/// exact formula).
///
/// # Examples
///
/// ```
/// use nav_scene::{Pose, PoseDelta};
///
/// let a = Pose::new(100.0, 50.0, 2000.0).with_yaw(0.1);
/// let b = a.moved_by(&PoseDelta::new(3.0, -4.0, 0.0));
/// assert_eq!(b.offset_from(&a).horizontal_m(), 5.0);
/// assert!(b.is_valid());
/// assert!(!Pose::new(0.0, 0.0, 0.0).is_valid()); // z must be > 0
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pose {
    /// East coordinate of the optical axis on the ground, metres.
    pub x_m: f64,
    /// Row-direction coordinate of the optical axis on the ground, metres.
    pub y_m: f64,
    /// Altitude above ground, metres (> 0).
    pub z_m: f64,
    /// Heading, radians (0 = camera axes along the map's axes).
    #[serde(default)]
    pub yaw_rad: f64,
}

/// `a − b` of two poses, or a motion increment: metres and radians.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseDelta {
    /// X difference, metres.
    pub dx_m: f64,
    /// Y difference, metres.
    pub dy_m: f64,
    /// Z difference, metres.
    pub dz_m: f64,
    /// Heading difference, radians, wrapped to (−π, π].
    #[serde(default)]
    pub dyaw_rad: f64,
}

/// Wraps an angle to (−π, π].
#[must_use]
pub fn wrap_angle(angle: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let wrapped = angle - tau * (angle / tau).round();
    if wrapped <= -std::f64::consts::PI {
        wrapped + tau
    } else {
        wrapped
    }
}

impl Pose {
    /// A pose with zero yaw.
    #[must_use]
    pub fn new(x_m: f64, y_m: f64, z_m: f64) -> Self {
        Self {
            x_m,
            y_m,
            z_m,
            yaw_rad: 0.0,
        }
    }

    /// The same pose with heading `yaw_rad`.
    #[must_use]
    pub fn with_yaw(self, yaw_rad: f64) -> Self {
        Self { yaw_rad, ..self }
    }

    /// A pose given the paper's way: X and Y in map pixels of
    /// `metres_per_px`, Z in kilometres.
    #[must_use]
    pub fn from_map_px(x_px: f64, y_px: f64, z_km: f64, metres_per_px: f64) -> Self {
        Self::new(x_px * metres_per_px, y_px * metres_per_px, z_km * 1000.0)
    }

    /// `self − reference` (yaw wrapped).
    #[must_use]
    pub fn offset_from(&self, reference: &Pose) -> PoseDelta {
        PoseDelta {
            dx_m: self.x_m - reference.x_m,
            dy_m: self.y_m - reference.y_m,
            dz_m: self.z_m - reference.z_m,
            dyaw_rad: wrap_angle(self.yaw_rad - reference.yaw_rad),
        }
    }

    /// `self + delta` (yaw wrapped).
    #[must_use]
    pub fn moved_by(&self, delta: &PoseDelta) -> Pose {
        Pose {
            x_m: self.x_m + delta.dx_m,
            y_m: self.y_m + delta.dy_m,
            z_m: self.z_m + delta.dz_m,
            yaw_rad: wrap_angle(self.yaw_rad + delta.dyaw_rad),
        }
    }

    /// Finite coordinates and `z > 0`.
    #[must_use]
    pub fn is_valid(&self) -> bool {
        [self.x_m, self.y_m, self.z_m, self.yaw_rad]
            .iter()
            .all(|v| v.is_finite())
            && self.z_m > 0.0
    }

    /// [`SceneError::InvalidPose`] unless [`Pose::is_valid`].
    pub(crate) fn validate(&self) -> Result<(), SceneError> {
        if self.is_valid() {
            Ok(())
        } else {
            Err(SceneError::InvalidPose {
                x_m: self.x_m,
                y_m: self.y_m,
                z_m: self.z_m,
                yaw_rad: self.yaw_rad,
            })
        }
    }
}

impl PoseDelta {
    /// A translation-only delta.
    #[must_use]
    pub fn new(dx_m: f64, dy_m: f64, dz_m: f64) -> Self {
        Self {
            dx_m,
            dy_m,
            dz_m,
            dyaw_rad: 0.0,
        }
    }

    /// `[dx, dy, dz, dyaw]`.
    #[must_use]
    pub fn to_array(&self) -> [f64; 4] {
        [self.dx_m, self.dy_m, self.dz_m, self.dyaw_rad]
    }

    /// From `[dx, dy, dz, dyaw]`.
    #[must_use]
    pub fn from_array(values: [f64; 4]) -> Self {
        Self {
            dx_m: values[0],
            dy_m: values[1],
            dz_m: values[2],
            dyaw_rad: values[3],
        }
    }

    /// Componentwise `−self`.
    #[must_use]
    pub fn neg(&self) -> Self {
        Self::from_array(self.to_array().map(|v| -v))
    }

    /// All components finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }

    /// Horizontal distance `√(dx² + dy²)`, metres.
    #[must_use]
    pub fn horizontal_m(&self) -> f64 {
        self.dx_m.hypot(self.dy_m)
    }
}
