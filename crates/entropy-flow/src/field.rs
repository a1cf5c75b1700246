//! The flow field: what a [`FlowEstimator`](crate::FlowEstimator) returns.

/// Why a flow point carries no flow.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum InvalidReason {
    /// The smaller eigenvalue of the point's weighted 2×2 structure matrix is
    /// under the threshold (aperture problem or no texture).
    SmallEigenvalue {
        /// The smaller eigenvalue found.
        min_eigenvalue: f32,
    },
    /// The window left the plane during refinement.
    OutOfBounds,
    /// The point lies where the reference plane is zero (sparse planes only).
    ZeroPlane,
    /// The iteration produced a non-finite or exploding update.
    Diverged,
}

/// Whether a flow point is usable.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PointStatus {
    /// The flow is a real estimate.
    Valid,
    /// No flow; `u`, `v` are zero and must not be used.
    Invalid(InvalidReason),
}

/// One flow point, in **source-image pixels** (the transform's map-back has
/// been applied): the feature at `(x, y)` in the reference appears at
/// `(x + u, y + v)` in the live image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlowPoint {
    /// Column of the point in the reference source image.
    pub x: f32,
    /// Row of the point in the reference source image.
    pub y: f32,
    /// Displacement along x, source pixels.
    pub u: f32,
    /// Displacement along y, source pixels.
    pub v: f32,
    /// Valid, or why not.
    pub status: PointStatus,
}

impl FlowPoint {
    /// Whether the point carries a real estimate.
    #[must_use]
    pub fn is_valid(&self) -> bool {
        matches!(self.status, PointStatus::Valid)
    }
}

/// A sparse flow field between a reference and a live image.
#[derive(Clone, Debug, PartialEq)]
pub struct FlowField {
    /// Width and height of the source images, pixels.
    pub source_size: [u32; 2],
    /// Every point examined, valid or not.
    pub points: Vec<FlowPoint>,
}

impl FlowField {
    /// The points with a real estimate.
    pub fn valid_points(&self) -> impl Iterator<Item = &FlowPoint> {
        self.points.iter().filter(|p| p.is_valid())
    }

    /// Number of valid points.
    #[must_use]
    pub fn n_valid(&self) -> usize {
        self.valid_points().count()
    }

    /// Centre of the source image, `((w − 1)/2, (h − 1)/2)`.
    #[must_use]
    pub fn source_centre(&self) -> (f64, f64) {
        (
            (f64::from(self.source_size[0]) - 1.0) / 2.0,
            (f64::from(self.source_size[1]) - 1.0) / 2.0,
        )
    }
}
