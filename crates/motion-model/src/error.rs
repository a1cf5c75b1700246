//! The crate's one error type.

/// Everything that can go wrong in this crate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MotionError {
    /// Fewer valid points than the model needs.
    #[error("too few valid points: {found}, the {model} model needs at least {needed}")]
    TooFewPoints {
        /// Valid points found.
        found: usize,
        /// Minimum for the model.
        needed: usize,
        /// Model name.
        model: &'static str,
    },
    /// The normal equations of a least-squares problem are (numerically) singular.
    #[error(
        "singular {model} system: condition number {} exceeds {max_condition:e} (points collinear or all alike)",
        ConditionNumber(*.condition)
    )]
    Singular {
        /// Which system (`"affine"`, `"similarity"`, `"direct"`).
        model: &'static str,
        /// Ratio of the largest to the smallest eigenvalue of the normalised
        /// normal matrix (infinite when the smallest is not positive).
        condition: f64,
        /// The largest condition accepted.
        max_condition: f64,
    },
    /// A valid flow point with a NaN or infinite coordinate or flow.
    #[error("non-finite flow point at index {index}: ({x}, {y}) flow ({u}, {v})")]
    NonFiniteFlow {
        /// Index of the point in `FlowField::points`.
        index: usize,
        /// Column.
        x: f32,
        /// Row.
        y: f32,
        /// Flow along x.
        u: f32,
        /// Flow along y.
        v: f32,
    },
    /// A plane sample that is NaN or infinite.
    #[error("non-finite sample in the {which} plane at pixel ({x}, {y})")]
    NonFinitePlane {
        /// `"reference"` or `"live"`.
        which: &'static str,
        /// Column.
        x: u32,
        /// Row.
        y: u32,
    },
    /// A non-finite or degenerate affine where a usable one is needed.
    #[error("unusable affine {a:?}: {why}")]
    BadAffine {
        /// The parameters.
        a: [f64; 6],
        /// What is wrong with it.
        why: &'static str,
    },
    /// An estimate with a NaN or infinite part (from planes whose values
    /// overflow the sums, for example samples near 1e30).
    #[error("non-finite {what} = {value} in the {model} estimate (plane values too extreme?)")]
    NonFiniteEstimate {
        /// Which part (`"affine"`, `"rms"`, `"covariance"`).
        what: &'static str,
        /// The first non-finite value.
        value: f64,
        /// Which estimator (`"direct"`, `"retransform"`).
        model: &'static str,
    },
    /// The direct estimator found (almost) no gradient energy.
    #[error(
        "textureless planes at pyramid level {level}: gradient energy {gradient_energy:e} per pixel over {n_pixels} pixels, need at least {min_energy:e}"
    )]
    Textureless {
        /// Pyramid level (0 is full resolution).
        level: usize,
        /// Mean squared gradient magnitude, per source pixel².
        gradient_energy: f64,
        /// Pixels used.
        n_pixels: usize,
        /// Threshold.
        min_energy: f64,
    },
    /// Reference and live images (or planes) differ in size or pixel map.
    #[error("sizes differ: reference {reference_w}x{reference_h}, live {live_w}x{live_h} ({what})")]
    SizeMismatch {
        /// Reference width.
        reference_w: u32,
        /// Reference height.
        reference_h: u32,
        /// Live width.
        live_w: u32,
        /// Live height.
        live_h: u32,
        /// `"images"`, `"planes"` or `"pixel maps"`.
        what: &'static str,
    },
    /// A plane too small for the estimator.
    #[error("plane {width}x{height} is too small for the {what}, need at least {min}x{min}")]
    PlaneTooSmall {
        /// Width.
        width: u32,
        /// Height.
        height: u32,
        /// Minimum side.
        min: u32,
        /// Who needs it.
        what: &'static str,
    },
    /// A configuration parameter out of range.
    #[error("invalid parameter {name} = {value}: {why}")]
    InvalidParameter {
        /// Field name.
        name: &'static str,
        /// Value given.
        value: f64,
        /// The allowed range.
        why: &'static str,
    },
    /// The transform of one of the two images failed.
    #[error("{which} image: {source}")]
    Transform {
        /// `"reference"` or `"live"`.
        which: &'static str,
        /// What the transform reported.
        source: entropy_image::EntropyError,
    },
    /// An [`AlignerSpec`](crate::AlignerSpec) field out of range.
    #[error("invalid aligner {field} = {value}: {why}")]
    InvalidSpec {
        /// The field, as a dotted path in the spec (`direct.max_iterations`).
        field: String,
        /// The value given, as text.
        value: String,
        /// The allowed range.
        why: String,
    },
    /// The flow estimator failed.
    #[error(transparent)]
    Flow(#[from] entropy_flow::FlowError),
}

/// A condition number for a message: `1.5e13`, or `unbounded` when it is
/// infinite or undefined (a matrix that is not positive definite), so that
/// no message prints a non-finite number.
struct ConditionNumber(f64);

impl std::fmt::Display for ConditionNumber {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.0.is_finite() {
            write!(f, "{:e}", self.0)
        } else {
            f.write_str("unbounded")
        }
    }
}
