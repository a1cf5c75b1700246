//! The planned trajectory: a list of poses, one per step, and generators.

use serde::{Deserialize, Serialize};

use crate::error::check_pose;
use crate::{NavError, Pose, PoseDelta};

/// The planned poses `P_0, P_1, …`; a run of `n` iterations needs `n + 1`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    poses: Vec<Pose>,
}

impl Plan {
    /// A plan from explicit poses.
    ///
    /// # Errors
    /// An empty list or an invalid pose (non-finite, `z ≤ 0`).
    pub fn from_poses(poses: Vec<Pose>) -> Result<Self, NavError> {
        if poses.is_empty() {
            return Err(NavError::PlanTooShort {
                needed: 1,
                found: 0,
            });
        }
        for pose in &poses {
            check_pose(pose, "plan")?;
        }
        Ok(Self { poses })
    }

    /// `P_k = start + k·step`, `k = 0..=n_steps`.
    ///
    /// # Errors
    /// An invalid pose along the line.
    pub fn straight(start: Pose, step: PoseDelta, n_steps: usize) -> Result<Self, NavError> {
        let poses = (0..=n_steps)
            .map(|k| {
                let k = k as f64;
                start.moved_by(&PoseDelta::from_array(step.to_array().map(|v| v * k)))
            })
            .collect();
        Self::from_poses(poses)
    }

    /// A horizontal circular arc about `(centre_x_m, centre_y_m)` through
    /// `start`, turning `angle_per_step_rad` per step (positive from +X toward
    /// +Y) at the start's altitude and yaw (the camera keeps its axes on the
    /// map axes; the paper's carrier does not rotate).
    ///
    /// # Errors
    /// `start` on the centre (no radius) or an invalid pose.
    pub fn arc(
        start: Pose,
        centre_x_m: f64,
        centre_y_m: f64,
        angle_per_step_rad: f64,
        n_steps: usize,
    ) -> Result<Self, NavError> {
        let (rx, ry) = (start.x_m - centre_x_m, start.y_m - centre_y_m);
        let radius = rx.hypot(ry);
        if !(radius > 0.0 && radius.is_finite()) {
            return Err(NavError::InvalidConfig {
                field: "plan.centre",
                value: format!("({centre_x_m}, {centre_y_m})"),
                reason: "the arc centre must differ from the planned start",
            });
        }
        let angle0 = ry.atan2(rx);
        let poses = (0..=n_steps)
            .map(|k| {
                let angle = angle0 + angle_per_step_rad * k as f64;
                Pose {
                    x_m: centre_x_m + radius * angle.cos(),
                    y_m: centre_y_m + radius * angle.sin(),
                    ..start
                }
            })
            .collect();
        Self::from_poses(poses)
    }

    /// Through `start` and then each of `waypoints` in turn at a constant
    /// 3-D spacing of `spacing_m` per step (Z and yaw interpolated linearly
    /// along each leg); after the last waypoint the plan holds there.
    ///
    /// # Errors
    /// A non-positive spacing or an invalid pose.
    pub fn waypoints(
        start: Pose,
        waypoints: &[Pose],
        spacing_m: f64,
        n_steps: usize,
    ) -> Result<Self, NavError> {
        if !(spacing_m > 0.0 && spacing_m.is_finite()) {
            return Err(NavError::InvalidConfig {
                field: "plan.spacing_m",
                value: spacing_m.to_string(),
                reason: "must be finite and positive",
            });
        }
        check_pose(&start, "plan")?;
        for pose in waypoints {
            check_pose(pose, "plan")?;
        }
        let mut corners = vec![start];
        corners.extend_from_slice(waypoints);
        // Cumulative distance at each corner.
        let mut cumulative = vec![0.0];
        for pair in corners.windows(2) {
            let d = pair[1].offset_from(&pair[0]);
            let length = (d.dx_m * d.dx_m + d.dy_m * d.dy_m + d.dz_m * d.dz_m).sqrt();
            let last = cumulative.last().copied().unwrap_or(0.0);
            cumulative.push(last + length);
        }
        let total = cumulative.last().copied().unwrap_or(0.0);
        let mut poses = Vec::with_capacity(n_steps + 1);
        let mut leg = 0;
        for k in 0..=n_steps {
            let s = (spacing_m * k as f64).min(total);
            while leg + 1 < corners.len() - 1 && cumulative[leg + 1] < s {
                leg += 1;
            }
            let pose = if corners.len() == 1 {
                start
            } else {
                let (a, b) = (corners[leg], corners[leg + 1]);
                let length = cumulative[leg + 1] - cumulative[leg];
                let t = if length > 0.0 {
                    ((s - cumulative[leg]) / length).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                let d = b.offset_from(&a);
                a.moved_by(&PoseDelta::from_array(d.to_array().map(|v| v * t)))
            };
            poses.push(pose);
        }
        Self::from_poses(poses)
    }

    /// The poses.
    #[must_use]
    pub fn poses(&self) -> &[Pose] {
        &self.poses
    }

    /// Number of poses.
    #[must_use]
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    /// Never true (a plan has at least one pose); for clippy's sake.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    /// `P_{k+1} − P_k`, or zero past the end (the plan holds).
    #[must_use]
    pub fn increment(&self, k: usize) -> PoseDelta {
        match (self.poses.get(k), self.poses.get(k + 1)) {
            (Some(a), Some(b)) => b.offset_from(a),
            _ => PoseDelta::default(),
        }
    }
}

/// How a scenario describes its plan; every generator starts at the
/// scenario's planned start.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum PlanSpec {
    /// [`Plan::straight`]: a constant increment per step.
    Straight {
        /// The increment, metres (and radians) per step.
        step: PoseDelta,
    },
    /// [`Plan::arc`].
    Arc {
        /// Centre X, metres.
        centre_x_m: f64,
        /// Centre Y, metres.
        centre_y_m: f64,
        /// Turn per step, radians.
        angle_per_step_rad: f64,
    },
    /// [`Plan::waypoints`].
    Waypoints {
        /// Poses to fly through after the planned start.
        points: Vec<Pose>,
        /// Distance per step, metres.
        spacing_m: f64,
    },
    /// Explicit poses (the planned start is ignored; the first pose is it).
    Poses {
        /// `P_0, P_1, …`.
        poses: Vec<Pose>,
    },
}

impl PlanSpec {
    /// The plan of `n_steps` steps from `planned_start`.
    ///
    /// # Errors
    /// As the generators; explicit poses fewer than `n_steps + 1`.
    pub fn build(&self, planned_start: Pose, n_steps: usize) -> Result<Plan, NavError> {
        let plan = match self {
            PlanSpec::Straight { step } => Plan::straight(planned_start, *step, n_steps)?,
            PlanSpec::Arc {
                centre_x_m,
                centre_y_m,
                angle_per_step_rad,
            } => Plan::arc(
                planned_start,
                *centre_x_m,
                *centre_y_m,
                *angle_per_step_rad,
                n_steps,
            )?,
            PlanSpec::Waypoints { points, spacing_m } => {
                Plan::waypoints(planned_start, points, *spacing_m, n_steps)?
            }
            PlanSpec::Poses { poses } => Plan::from_poses(poses.clone())?,
        };
        if plan.len() < n_steps + 1 {
            return Err(NavError::PlanTooShort {
                needed: n_steps + 1,
                found: plan.len(),
            });
        }
        Ok(plan)
    }
}
