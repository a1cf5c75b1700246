//! The crate's one error type.

/// Everything that can go wrong in this crate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum KalmanError {
    /// A matrix or vector has the wrong shape for the filter.
    #[error("{matrix} is {found_rows}x{found_cols}, expected {expected_rows}x{expected_cols}")]
    DimensionMismatch {
        /// Which argument (`"F"`, `"Q"`, `"B"`, `"u"`, `"H"`, `"R"`, `"z"`, `"x0"`, `"P0"`).
        matrix: &'static str,
        /// Rows the filter needs.
        expected_rows: usize,
        /// Columns the filter needs.
        expected_cols: usize,
        /// Rows given.
        found_rows: usize,
        /// Columns given.
        found_cols: usize,
    },
    /// The filter was asked to have no state.
    #[error("the state dimension must be at least 1")]
    EmptyState,
    /// A measurement with no components.
    #[error("the measurement dimension must be at least 1")]
    EmptyMeasurement,
    /// An input holds NaN or an infinity.
    #[error("{matrix} has a non-finite entry at ({row}, {col})")]
    NonFinite {
        /// Which argument.
        matrix: &'static str,
        /// Row of the first bad entry.
        row: usize,
        /// Column of the first bad entry.
        col: usize,
    },
    /// A covariance argument is not symmetric.
    #[error(
        "{matrix} is not symmetric: |{matrix}[{row},{col}] - {matrix}[{col},{row}]| = {asymmetry:e}"
    )]
    NotSymmetric {
        /// Which argument.
        matrix: &'static str,
        /// Row of the worst pair.
        row: usize,
        /// Column of the worst pair.
        col: usize,
        /// Absolute difference of the pair.
        asymmetry: f64,
    },
    /// `S = H P Hᵀ + R` has no Cholesky factor.
    #[error(
        "innovation covariance S ({dim}x{dim}) is not positive definite: pivot {pivot} is not positive"
    )]
    InnovationNotPositiveDefinite {
        /// Measurement dimension.
        dim: usize,
        /// Index of the first non-positive pivot.
        pivot: usize,
    },
    /// The state covariance `P` has no Cholesky factor (a NEES needs `P⁻¹`).
    #[error(
        "state covariance P ({dim}x{dim}) is not positive definite: pivot {pivot} is not positive"
    )]
    CovarianceNotPositiveDefinite {
        /// State dimension.
        dim: usize,
        /// Index of the first non-positive pivot.
        pivot: usize,
    },
    /// A step overflowed and would leave the filter with non-finite numbers;
    /// the filter is left as it was.
    #[error("{step} produced a non-finite {what}; the filter state was not changed")]
    NonFiniteResult {
        /// `"predict"` or `"update"`.
        step: &'static str,
        /// `"state"` or `"covariance"`.
        what: &'static str,
    },
    /// A probability outside (0, 1).
    #[error("probability {probability} is outside the open interval (0, 1)")]
    InvalidProbability {
        /// The probability given.
        probability: f64,
    },
    /// Zero degrees of freedom.
    #[error("degrees of freedom must be at least 1, found {dof}")]
    InvalidDegreesOfFreedom {
        /// The degrees of freedom given.
        dof: usize,
    },
    /// A gate built for another measurement dimension.
    #[error(
        "gate has {gate_dof} degrees of freedom but the measurement has {measurement_dim} components"
    )]
    GateDimension {
        /// Degrees of freedom of the gate.
        gate_dof: usize,
        /// Components of the measurement.
        measurement_dim: usize,
    },
}
