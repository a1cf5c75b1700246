//! The filter: state, covariance, predict, update.

use faer::linalg::solvers::Solve;
use faer::{Col, ColRef, Mat, MatRef, Side};

use crate::{ChiSquareGate, KalmanError};

/// Relative tolerance on the asymmetry of `Q`, `R`, `P₀`, scaled by the
/// largest entry.
const SYMMETRY_RTOL: f64 = 1e-9;

/// A linear Kalman filter: state mean `x` (n) and covariance `P` (n×n).
#[derive(Clone, Debug, PartialEq)]
pub struct KalmanFilter {
    x: Col<f64>,
    p: Mat<f64>,
}

/// What an update saw: the innovation `y = z − H x⁻`, its covariance
/// `S = H P⁻ Hᵀ + R`, and the normalised innovation squared
/// `NIS = yᵀ S⁻¹ y`.
#[derive(Clone, Debug, PartialEq)]
pub struct Innovation {
    /// `y = z − H x⁻` (m).
    pub y: Col<f64>,
    /// `S = H P⁻ Hᵀ + R` (m×m, symmetrised).
    pub s: Mat<f64>,
    /// `yᵀ S⁻¹ y`, chi-square with m degrees of freedom when the model is right.
    pub nis: f64,
}

/// The outcome of [`KalmanFilter::update_gated`].
#[derive(Clone, Debug, PartialEq)]
pub enum GatedUpdate {
    /// The NIS passed the gate and the filter was updated.
    Accepted(Innovation),
    /// The NIS failed the gate; the filter was not changed.
    Rejected(Innovation),
}

impl GatedUpdate {
    /// The innovation, accepted or not.
    #[must_use]
    pub fn innovation(&self) -> &Innovation {
        match self {
            Self::Accepted(i) | Self::Rejected(i) => i,
        }
    }

    /// Whether the measurement was used.
    #[must_use]
    pub fn is_accepted(&self) -> bool {
        matches!(self, Self::Accepted(_))
    }
}

fn check_shape(
    matrix: &'static str,
    m: MatRef<'_, f64>,
    rows: usize,
    cols: usize,
) -> Result<(), KalmanError> {
    if m.nrows() != rows || m.ncols() != cols {
        return Err(KalmanError::DimensionMismatch {
            matrix,
            expected_rows: rows,
            expected_cols: cols,
            found_rows: m.nrows(),
            found_cols: m.ncols(),
        });
    }
    Ok(())
}

fn check_len(matrix: &'static str, v: ColRef<'_, f64>, rows: usize) -> Result<(), KalmanError> {
    if v.nrows() != rows {
        return Err(KalmanError::DimensionMismatch {
            matrix,
            expected_rows: rows,
            expected_cols: 1,
            found_rows: v.nrows(),
            found_cols: 1,
        });
    }
    Ok(())
}

fn check_finite_mat(matrix: &'static str, m: MatRef<'_, f64>) -> Result<(), KalmanError> {
    for col in 0..m.ncols() {
        for row in 0..m.nrows() {
            if !m[(row, col)].is_finite() {
                return Err(KalmanError::NonFinite { matrix, row, col });
            }
        }
    }
    Ok(())
}

fn check_finite_col(matrix: &'static str, v: ColRef<'_, f64>) -> Result<(), KalmanError> {
    for row in 0..v.nrows() {
        if !v[row].is_finite() {
            return Err(KalmanError::NonFinite {
                matrix,
                row,
                col: 0,
            });
        }
    }
    Ok(())
}

fn check_symmetric(matrix: &'static str, m: MatRef<'_, f64>) -> Result<(), KalmanError> {
    let n = m.nrows();
    let mut scale = 0.0_f64;
    for j in 0..n {
        for i in 0..n {
            scale = scale.max(m[(i, j)].abs());
        }
    }
    let tol = SYMMETRY_RTOL * scale.max(f64::MIN_POSITIVE);
    for j in 0..n {
        for i in (j + 1)..n {
            let asymmetry = (m[(i, j)] - m[(j, i)]).abs();
            if asymmetry > tol {
                return Err(KalmanError::NotSymmetric {
                    matrix,
                    row: i,
                    col: j,
                    asymmetry,
                });
            }
        }
    }
    Ok(())
}

/// `(M + Mᵀ)/2`, in place.
fn symmetrize(m: &mut Mat<f64>) {
    let n = m.nrows();
    for j in 0..n {
        for i in (j + 1)..n {
            let mean = 0.5 * (m[(i, j)] + m[(j, i)]);
            m[(i, j)] = mean;
            m[(j, i)] = mean;
        }
    }
}

fn all_finite_mat(m: &Mat<f64>) -> bool {
    check_finite_mat("", m.as_ref()).is_ok()
}

fn all_finite_col(v: &Col<f64>) -> bool {
    check_finite_col("", v.as_ref()).is_ok()
}

impl KalmanFilter {
    /// A filter with initial state `x0` (n) and covariance `p0` (n×n,
    /// symmetric; it is symmetrised exactly).
    ///
    /// # Errors
    /// Empty state, shape mismatch, non-finite or asymmetric input.
    pub fn new(x0: Col<f64>, p0: Mat<f64>) -> Result<Self, KalmanError> {
        let n = x0.nrows();
        if n == 0 {
            return Err(KalmanError::EmptyState);
        }
        check_shape("P0", p0.as_ref(), n, n)?;
        check_finite_col("x0", x0.as_ref())?;
        check_finite_mat("P0", p0.as_ref())?;
        check_symmetric("P0", p0.as_ref())?;
        let mut p = p0;
        symmetrize(&mut p);
        Ok(Self { x: x0, p })
    }

    /// A filter from a state slice and a row-major covariance slice.
    ///
    /// # Errors
    /// As [`KalmanFilter::new`]; a covariance slice whose length is not `n²`
    /// is a [`KalmanError::DimensionMismatch`] on `P0` (found as `len×1`).
    pub fn from_slices(x0: &[f64], p0_row_major: &[f64]) -> Result<Self, KalmanError> {
        let n = x0.len();
        if p0_row_major.len() != n * n {
            return Err(KalmanError::DimensionMismatch {
                matrix: "P0",
                expected_rows: n,
                expected_cols: n,
                found_rows: p0_row_major.len(),
                found_cols: 1,
            });
        }
        let x = Col::from_fn(n, |i| x0[i]);
        let p = Mat::from_fn(n, n, |i, j| p0_row_major[i * n + j]);
        Self::new(x, p)
    }

    /// State dimension n.
    #[must_use]
    pub fn dim(&self) -> usize {
        self.x.nrows()
    }

    /// The state mean `x`.
    #[must_use]
    pub fn state(&self) -> ColRef<'_, f64> {
        self.x.as_ref()
    }

    /// The state covariance `P` (exactly symmetric).
    #[must_use]
    pub fn covariance(&self) -> MatRef<'_, f64> {
        self.p.as_ref()
    }

    /// Replaces the state mean (e.g. after re-centring the plan).
    ///
    /// # Errors
    /// Wrong length or non-finite entries.
    pub fn set_state(&mut self, x: Col<f64>) -> Result<(), KalmanError> {
        check_len("x", x.as_ref(), self.dim())?;
        check_finite_col("x", x.as_ref())?;
        self.x = x;
        Ok(())
    }

    /// The normalised estimation error squared of the state against a known
    /// truth (a simulation's): `NEES = (x_true − x)ᵀ P⁻¹ (x_true − x)`
    /// (Cholesky solve, never an inverse), chi-square with n degrees of
    /// freedom when the filter is consistent (Bar-Shalom, Li & Kirubarajan
    /// 2001, §5.4).
    ///
    /// # Errors
    /// Wrong length or non-finite truth, `P` not positive definite.
    pub fn nees(&self, truth: ColRef<'_, f64>) -> Result<f64, KalmanError> {
        let n = self.dim();
        check_len("x_true", truth, n)?;
        check_finite_col("x_true", truth)?;
        let error = truth - &self.x;
        let llt = self.p.llt(Side::Lower).map_err(|e| {
            let pivot = match e {
                faer::linalg::cholesky::llt::factor::LltError::NonPositivePivot { index } => index,
            };
            KalmanError::CovarianceNotPositiveDefinite { dim: n, pivot }
        })?;
        let solved = llt.solve(&error);
        Ok((0..n).map(|i| error[i] * solved[i]).sum())
    }

    fn check_model(&self, f: MatRef<'_, f64>, q: MatRef<'_, f64>) -> Result<(), KalmanError> {
        let n = self.dim();
        check_shape("F", f, n, n)?;
        check_shape("Q", q, n, n)?;
        check_finite_mat("F", f)?;
        check_finite_mat("Q", q)?;
        check_symmetric("Q", q)
    }

    fn commit_predict(
        &mut self,
        x: Col<f64>,
        f: MatRef<'_, f64>,
        q: MatRef<'_, f64>,
    ) -> Result<(), KalmanError> {
        let mut p = f * &self.p * f.transpose() + q;
        symmetrize(&mut p);
        if !all_finite_col(&x) {
            return Err(KalmanError::NonFiniteResult {
                step: "predict",
                what: "state",
            });
        }
        if !all_finite_mat(&p) {
            return Err(KalmanError::NonFiniteResult {
                step: "predict",
                what: "covariance",
            });
        }
        self.x = x;
        self.p = p;
        Ok(())
    }

    /// Time update without control: `x⁻ = F x`, `P⁻ = F P Fᵀ + Q`.
    ///
    /// # Errors
    /// Shape mismatch, non-finite or asymmetric input, overflow; on error the
    /// filter is unchanged.
    pub fn predict(&mut self, f: MatRef<'_, f64>, q: MatRef<'_, f64>) -> Result<(), KalmanError> {
        self.check_model(f, q)?;
        let x = f * &self.x;
        self.commit_predict(x, f, q)
    }

    /// Time update with a control input: `x⁻ = F x + B u`,
    /// `P⁻ = F P Fᵀ + Q` (the control is known exactly; its execution error
    /// belongs in `Q`).
    ///
    /// # Errors
    /// Shape mismatch (`B` must be n×k and `u` of length k), non-finite or
    /// asymmetric input, overflow; on error the filter is unchanged.
    pub fn predict_with_control(
        &mut self,
        f: MatRef<'_, f64>,
        q: MatRef<'_, f64>,
        b: MatRef<'_, f64>,
        u: ColRef<'_, f64>,
    ) -> Result<(), KalmanError> {
        self.check_model(f, q)?;
        check_shape("B", b, self.dim(), b.ncols())?;
        check_len("u", u, b.ncols())?;
        check_finite_mat("B", b)?;
        check_finite_col("u", u)?;
        let x = f * &self.x + b * u;
        self.commit_predict(x, f, q)
    }

    /// The innovation a measurement would produce, without updating:
    /// `y = z − H x`, `S = H P Hᵀ + R`, `NIS = yᵀ S⁻¹ y` (Cholesky solve).
    ///
    /// # Errors
    /// Shape mismatch (`H` m×n, `R` m×m, `z` m), non-finite or asymmetric
    /// input, `S` not positive definite.
    pub fn innovation(
        &self,
        h: MatRef<'_, f64>,
        r: MatRef<'_, f64>,
        z: ColRef<'_, f64>,
    ) -> Result<Innovation, KalmanError> {
        self.prepare_update(h, r, z)
            .map(|prepared| prepared.innovation)
    }

    fn prepare_update(
        &self,
        h: MatRef<'_, f64>,
        r: MatRef<'_, f64>,
        z: ColRef<'_, f64>,
    ) -> Result<Prepared, KalmanError> {
        let n = self.dim();
        let m = z.nrows();
        if m == 0 {
            return Err(KalmanError::EmptyMeasurement);
        }
        check_shape("H", h, m, n)?;
        check_shape("R", r, m, m)?;
        check_finite_mat("H", h)?;
        check_finite_mat("R", r)?;
        check_finite_col("z", z)?;
        check_symmetric("R", r)?;

        let y = z - h * &self.x;
        let p_ht = &self.p * h.transpose(); // n×m
        let mut s = h * &p_ht + r;
        symmetrize(&mut s);
        if !all_finite_mat(&s) {
            return Err(KalmanError::NonFiniteResult {
                step: "update",
                what: "covariance",
            });
        }
        let llt = s.llt(Side::Lower).map_err(|e| {
            let pivot = match e {
                faer::linalg::cholesky::llt::factor::LltError::NonPositivePivot { index } => index,
            };
            KalmanError::InnovationNotPositiveDefinite { dim: m, pivot }
        })?;
        let s_inv_y = llt.solve(&y);
        let nis = (0..m).map(|i| y[i] * s_inv_y[i]).sum::<f64>();
        // Kᵀ = S⁻¹ (P Hᵀ)ᵀ, since S and P are symmetric.
        let k_t = llt.solve(p_ht.transpose());
        Ok(Prepared {
            innovation: Innovation { y, s, nis },
            k_t,
        })
    }

    fn commit_update(
        &mut self,
        prepared: &Prepared,
        h: MatRef<'_, f64>,
        r: MatRef<'_, f64>,
    ) -> Result<(), KalmanError> {
        let n = self.dim();
        let k = prepared.k_t.transpose();
        let x = &self.x + k * &prepared.innovation.y;
        // Joseph form: P = (I − K H) P (I − K H)ᵀ + K R Kᵀ.
        let i_kh = Mat::<f64>::identity(n, n) - k * h;
        let mut p = &i_kh * &self.p * i_kh.transpose() + k * r * k.transpose();
        symmetrize(&mut p);
        if !all_finite_col(&x) {
            return Err(KalmanError::NonFiniteResult {
                step: "update",
                what: "state",
            });
        }
        if !all_finite_mat(&p) {
            return Err(KalmanError::NonFiniteResult {
                step: "update",
                what: "covariance",
            });
        }
        self.x = x;
        self.p = p;
        Ok(())
    }

    /// Measurement update: gain `K = P Hᵀ S⁻¹` by a Cholesky solve of `S`,
    /// `x⁺ = x + K y`, and the Joseph form
    /// `P⁺ = (I − K H) P (I − K H)ᵀ + K R Kᵀ`, symmetrised.
    ///
    /// # Errors
    /// As [`KalmanFilter::innovation`], plus overflow; on error the filter
    /// is unchanged.
    pub fn update(
        &mut self,
        h: MatRef<'_, f64>,
        r: MatRef<'_, f64>,
        z: ColRef<'_, f64>,
    ) -> Result<Innovation, KalmanError> {
        let prepared = self.prepare_update(h, r, z)?;
        self.commit_update(&prepared, h, r)?;
        Ok(prepared.innovation)
    }

    /// Update only if the NIS passes `gate`; otherwise leave the filter as it
    /// is and report the rejected innovation.
    ///
    /// # Errors
    /// As [`KalmanFilter::update`], and a gate built for another dimension.
    pub fn update_gated(
        &mut self,
        h: MatRef<'_, f64>,
        r: MatRef<'_, f64>,
        z: ColRef<'_, f64>,
        gate: &ChiSquareGate,
    ) -> Result<GatedUpdate, KalmanError> {
        if gate.dof != z.nrows() {
            return Err(KalmanError::GateDimension {
                gate_dof: gate.dof,
                measurement_dim: z.nrows(),
            });
        }
        let prepared = self.prepare_update(h, r, z)?;
        if !gate.accepts(prepared.innovation.nis) {
            return Ok(GatedUpdate::Rejected(prepared.innovation));
        }
        self.commit_update(&prepared, h, r)?;
        Ok(GatedUpdate::Accepted(prepared.innovation))
    }
}

struct Prepared {
    innovation: Innovation,
    /// Transposed gain, m×n.
    k_t: Mat<f64>,
}
