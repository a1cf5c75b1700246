//! The carrier: flies the planned increment minus the commanded correction,
//! plus random motion error.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::error::check_pose;
use crate::{NavError, Pose, PoseDelta};

/// How the carrier steers and how badly it flies.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CarrierConfig {
    /// Steering gain `g` per axis (X, Y, Z): the command is `c = g ⊙ x̂`,
    /// `x̂` the filtered offset from the plan. 1 removes the whole estimated
    /// offset in one step; values in (0, 2) are stable for a perfect estimate.
    pub gain: [f64; 3],
    /// Steering gain on the yaw offset (used only when yaw is tracked).
    #[serde(default)]
    pub yaw_gain: f64,
    /// Standard deviation of the random motion error per step in X, Y, Z, metres.
    pub motion_sigma_m: [f64; 3],
    /// Standard deviation of the random heading error per step, radians.
    #[serde(default)]
    pub yaw_sigma_rad: f64,
}

impl CarrierConfig {
    /// The paper preset: gain 0.5 on every axis, motion error σ = 2 m per
    /// step in X, Y and Z, no yaw. See [`crate::Scenario::paper`] for why.
    #[must_use]
    pub fn paper() -> Self {
        Self {
            gain: [0.5; 3],
            yaw_gain: 0.5,
            motion_sigma_m: [2.0; 3],
            yaw_sigma_rad: 0.0,
        }
    }

    /// # Errors
    /// A non-finite or negative gain or sigma.
    pub fn validate(&self) -> Result<(), NavError> {
        let values = [
            ("carrier.gain", self.gain[0]),
            ("carrier.gain", self.gain[1]),
            ("carrier.gain", self.gain[2]),
            ("carrier.yaw_gain", self.yaw_gain),
            ("carrier.motion_sigma_m", self.motion_sigma_m[0]),
            ("carrier.motion_sigma_m", self.motion_sigma_m[1]),
            ("carrier.motion_sigma_m", self.motion_sigma_m[2]),
            ("carrier.yaw_sigma_rad", self.yaw_sigma_rad),
        ];
        for (field, value) in values {
            if !(value.is_finite() && value >= 0.0) {
                return Err(NavError::InvalidConfig {
                    field,
                    value: value.to_string(),
                    reason: "must be finite and non-negative",
                });
            }
        }
        Ok(())
    }

    /// The command `c = g ⊙ x̂` for an estimated offset.
    #[must_use]
    pub fn correction(&self, estimate: &PoseDelta) -> PoseDelta {
        PoseDelta {
            dx_m: self.gain[0] * estimate.dx_m,
            dy_m: self.gain[1] * estimate.dy_m,
            dz_m: self.gain[2] * estimate.dz_m,
            dyaw_rad: self.yaw_gain * estimate.dyaw_rad,
        }
    }
}

/// The flying carrier: its true pose and its own random stream.
#[derive(Clone, Debug)]
pub struct Carrier {
    pose: Pose,
    config: CarrierConfig,
    noise: [Normal<f64>; 4],
    rng: ChaCha8Rng,
}

impl Carrier {
    /// A carrier at `start` whose motion error comes from `seed`.
    ///
    /// # Errors
    /// An invalid start or configuration.
    pub fn new(start: Pose, config: CarrierConfig, seed: u64) -> Result<Self, NavError> {
        check_pose(&start, "start")?;
        config.validate()?;
        let sigmas = [
            config.motion_sigma_m[0],
            config.motion_sigma_m[1],
            config.motion_sigma_m[2],
            config.yaw_sigma_rad,
        ];
        let mut noise = [Normal::new(0.0, 0.0).map_err(|_| NavError::InvalidConfig {
            field: "carrier.motion_sigma_m",
            value: "0".into(),
            reason: "normal distribution rejected",
        })?; 4];
        for (slot, sigma) in noise.iter_mut().zip(sigmas) {
            *slot = Normal::new(0.0, sigma).map_err(|_| NavError::InvalidConfig {
                field: "carrier.motion_sigma_m",
                value: sigma.to_string(),
                reason: "must be finite and non-negative",
            })?;
        }
        Ok(Self {
            pose: start,
            config,
            noise,
            rng: ChaCha8Rng::seed_from_u64(seed),
        })
    }

    /// The true pose.
    #[must_use]
    pub fn pose(&self) -> Pose {
        self.pose
    }

    /// The steering configuration.
    #[must_use]
    pub fn config(&self) -> &CarrierConfig {
        &self.config
    }

    /// One step: `T ← T + ΔP − c + w`, `w ~ N(0, diag(σ²))`. Returns `w`.
    pub fn fly(&mut self, planned_increment: &PoseDelta, correction: &PoseDelta) -> PoseDelta {
        let [nx, ny, nz, nyaw] = &self.noise;
        let error = PoseDelta {
            dx_m: nx.sample(&mut self.rng),
            dy_m: ny.sample(&mut self.rng),
            dz_m: nz.sample(&mut self.rng),
            dyaw_rad: nyaw.sample(&mut self.rng),
        };
        let p = planned_increment.to_array();
        let c = correction.to_array();
        let e = error.to_array();
        let step = PoseDelta::from_array([0, 1, 2, 3].map(|i| p[i] - c[i] + e[i]));
        self.pose = self.pose.moved_by(&step);
        error
    }
}
