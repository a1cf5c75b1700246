//! From an affine between a reference and a live nadir image to the pose
//! offset of the live camera against the reference camera.
//!
//! Frames: world X east along reference image x, Y along reference image y
//! (image y is down), Z altitude; the reference camera looks straight down
//! with its image axes on X and Y. A ground point `G` appears in the
//! reference at centred pixel `c_ref = (G − P_ref) / gsd(z_ref)` and in a
//! live camera at `P_live`, altitude `z_live`, yaw `ψ` (its image x axis
//! turned by `ψ` from X toward Y) at `c_live = R(−ψ)·(G − P_live) / gsd(z_live)`.
//! Hence the flow's map `c_live = M·c_ref + t` has
//!
//! - `M = s·R(−ψ)` with `s = gsd(z_ref)/gsd(z_live) = z_ref/z_live`: the image
//!   content turns by `θ = −ψ`, and `z_live = z_ref / s`;
//! - `t = R(−ψ)·(P_ref − P_live) / gsd(z_live)`, so
//!   `P_live − P_ref = −gsd(z_live)·R(ψ)·t`.
//!
//! With `ψ = 0` this is the design's `ΔXY = −gsd(z_live)·(a3, a6)` and
//! `s = 1 + (a1 + a5)/2`. For a general affine the similarity part is used:
//! `s = |((2 + a1 + a5)/2, (a4 − a2)/2)|`, `θ = atan2(a4 − a2, 2 + a1 + a5)`
//! (the least-squares nearest rotation-and-scale), which reduces to the
//! design's formula when the rotation is zero.

use crate::{Affine, MotionError};

/// The camera's ground sampling law `gsd(z) = metres_per_px_at · z / reference_altitude_m`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GroundSampling {
    /// Metres per image pixel at `reference_altitude_m`.
    pub metres_per_px_at: f64,
    /// The altitude at which `metres_per_px_at` holds, metres.
    pub reference_altitude_m: f64,
}

impl GroundSampling {
    /// The paper's camera: 2.8 m per pixel at 2000 m.
    #[must_use]
    pub fn paper() -> Self {
        Self {
            metres_per_px_at: 2.8,
            reference_altitude_m: 2000.0,
        }
    }

    /// Metres per pixel at altitude `z_m`.
    #[must_use]
    pub fn gsd(&self, z_m: f64) -> f64 {
        self.metres_per_px_at * z_m / self.reference_altitude_m
    }

    fn validate(&self) -> Result<(), MotionError> {
        for (name, value) in [
            ("metres_per_px_at", self.metres_per_px_at),
            ("reference_altitude_m", self.reference_altitude_m),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(MotionError::InvalidParameter {
                    name,
                    value,
                    why: "must be finite and positive",
                });
            }
        }
        Ok(())
    }
}

impl Default for GroundSampling {
    fn default() -> Self {
        Self::paper()
    }
}

/// The live camera's pose against the reference camera's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseOffset {
    /// `X_live − X_ref`, metres.
    pub dx_m: f64,
    /// `Y_live − Y_ref`, metres.
    pub dy_m: f64,
    /// Live altitude, metres.
    pub z_live_m: f64,
    /// Live heading minus reference heading, radians, positive from +X toward +Y.
    pub yaw_rad: f64,
}

/// The pose offset of the live camera from the affine (see the module docs
/// for frames and formulas) given the reference altitude.
///
/// # Errors
/// A non-finite affine, a non-positive scale, a bad sampling law or altitude.
pub fn pose_offset(
    affine: &Affine,
    z_ref_m: f64,
    sampling: &GroundSampling,
) -> Result<PoseOffset, MotionError> {
    sampling.validate()?;
    if !(z_ref_m.is_finite() && z_ref_m > 0.0) {
        return Err(MotionError::InvalidParameter {
            name: "z_ref_m",
            value: z_ref_m,
            why: "must be finite and positive",
        });
    }
    if !affine.is_finite() {
        return Err(MotionError::BadAffine {
            a: affine.a,
            why: "not finite",
        });
    }
    let scale = affine.similarity_scale();
    if scale.is_nan() || scale <= 1e-6 {
        return Err(MotionError::BadAffine {
            a: affine.a,
            why: "scale is not positive",
        });
    }
    let theta = affine.rotation_rad();
    let yaw = -theta;
    let z_live = z_ref_m / scale;
    let g = sampling.gsd(z_live);
    let (tx, ty) = affine.translation();
    let (sin, cos) = yaw.sin_cos();
    // −g·R(ψ)·t
    Ok(PoseOffset {
        dx_m: -g * (cos * tx - sin * ty),
        dy_m: -g * (sin * tx + cos * ty),
        z_live_m: z_live,
        yaw_rad: yaw,
    })
}

/// The affine a live camera at `offset` would produce against a reference at
/// altitude `z_ref_m` (the exact similarity of the module docs); the inverse
/// of [`pose_offset`].
///
/// # Errors
/// A non-positive or non-finite altitude, a bad sampling law.
pub fn affine_from_pose(
    offset: &PoseOffset,
    z_ref_m: f64,
    sampling: &GroundSampling,
) -> Result<Affine, MotionError> {
    sampling.validate()?;
    for (name, value) in [("z_ref_m", z_ref_m), ("z_live_m", offset.z_live_m)] {
        if !(value.is_finite() && value > 0.0) {
            return Err(MotionError::InvalidParameter {
                name,
                value,
                why: "must be finite and positive",
            });
        }
    }
    let scale = z_ref_m / offset.z_live_m;
    let g = sampling.gsd(offset.z_live_m);
    let (sin, cos) = offset.yaw_rad.sin_cos();
    // t = R(−ψ)·(P_ref − P_live)/g
    let (px, py) = (-offset.dx_m / g, -offset.dy_m / g);
    let tx = cos * px + sin * py;
    let ty = -sin * px + cos * py;
    Ok(Affine::from_similarity(scale, -offset.yaw_rad, tx, ty))
}

/// Covariance of `(dx_m, dy_m, z_live_m, yaw_rad)` (4×4, row-major, in
/// metres and radians).
pub type PoseCovariance = [[f64; 4]; 4];

/// [`pose_offset`] and its covariance `J·C·Jᵀ`, with `C` the 6×6 covariance of
/// the affine parameters (e.g. [`MotionEstimate::covariance`](crate::MotionEstimate))
/// and `J = ∂(dx, dy, z, ψ)/∂(a1 … a6)` in closed form (first-order
/// propagation): with `c = (2 + a1 + a5)/2`, `σ = (a4 − a2)/2`,
/// `s = |(c, σ)|`, `θ = atan2(σ, c)`,
/// `∂s = (c·∂c + σ·∂σ)/s`, `∂θ = (c·∂σ − σ·∂c)/s²`, `∂z = −z·∂s/s`,
/// `∂ψ = −∂θ`, `∂g = g·∂z/z`, `∂dx = dx·∂g/g − dy·∂ψ − g·(cos ψ·∂a3 − sin ψ·∂a6)`,
/// `∂dy = dy·∂g/g + dx·∂ψ − g·(sin ψ·∂a3 + cos ψ·∂a6)`.
///
/// # Errors
/// As [`pose_offset`]; a non-finite covariance.
pub fn pose_offset_with_covariance(
    affine: &Affine,
    covariance: &[[f64; 6]; 6],
    z_ref_m: f64,
    sampling: &GroundSampling,
) -> Result<(PoseOffset, PoseCovariance), MotionError> {
    let offset = pose_offset(affine, z_ref_m, sampling)?;
    if let Some(value) = covariance.iter().flatten().find(|v| !v.is_finite()) {
        return Err(MotionError::InvalidParameter {
            name: "covariance",
            value: *value,
            why: "must be finite",
        });
    }
    let jacobian = pose_jacobian(affine, &offset, sampling);
    Ok((offset, crate::linalg::congruence(&jacobian, covariance)))
}

/// `∂(dx, dy, z, ψ)/∂(a1 … a6)` at `affine` (whose pose is `offset`).
fn pose_jacobian(affine: &Affine, offset: &PoseOffset, sampling: &GroundSampling) -> [[f64; 6]; 4] {
    let a = &affine.a;
    let c = (2.0 + a[0] + a[4]) / 2.0;
    let sigma = (a[3] - a[1]) / 2.0;
    let s = c.hypot(sigma);
    let z = offset.z_live_m;
    let g = sampling.gsd(z);
    let (sin, cos) = offset.yaw_rad.sin_cos();
    // ∂c and ∂σ per parameter
    let dc = [0.5, 0.0, 0.0, 0.0, 0.5, 0.0];
    let dsigma = [0.0, -0.5, 0.0, 0.5, 0.0, 0.0];
    let mut jacobian = [[0.0; 6]; 4];
    for p in 0..6 {
        let ds = (c * dc[p] + sigma * dsigma[p]) / s;
        let dtheta = (c * dsigma[p] - sigma * dc[p]) / (s * s);
        let dz = -z * ds / s;
        let dyaw = -dtheta;
        let dg = g * dz / z;
        let (dtx, dty) = (f64::from(u8::from(p == 2)), f64::from(u8::from(p == 5)));
        jacobian[0][p] = offset.dx_m * dg / g - offset.dy_m * dyaw - g * (cos * dtx - sin * dty);
        jacobian[1][p] = offset.dy_m * dg / g + offset.dx_m * dyaw - g * (sin * dtx + cos * dty);
        jacobian[2][p] = dz;
        jacobian[3][p] = dyaw;
    }
    jacobian
}
