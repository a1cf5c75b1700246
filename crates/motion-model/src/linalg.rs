//! Small symmetric positive definite solves over faer: a Cholesky (LLᵀ)
//! factorisation of a normal matrix, its condition number from the
//! eigenvalues, the solution for a right-hand side and `N⁻¹` obtained by
//! solving `N·X = I` (never an explicit inverse routine).

use faer::prelude::Solve;
use faer::{Mat, Side};

use crate::MotionError;

/// Largest condition number of a (normalised) normal matrix accepted.
pub const MAX_CONDITION: f64 = 1e12;

/// A solved normal system.
pub(crate) struct SpdSolution {
    /// `N⁻¹·rhs`, column-major per right-hand side: `solution[k][i]`.
    pub solution: Vec<Vec<f64>>,
    /// `N⁻¹` (row-major `n × n`), from the solve `N·X = I`.
    pub inverse: Vec<f64>,
}

/// Solve `N·x = b_k` for the symmetric positive definite `n × n` matrix
/// `normal` (row-major; only the lower triangle is read) and each right-hand
/// side `rhs[k]` (length `n`).
pub(crate) fn solve_spd(
    n: usize,
    normal: &[f64],
    rhs: &[&[f64]],
    model: &'static str,
) -> Result<SpdSolution, MotionError> {
    let factor = SpdFactor::new(n, normal, model)?;
    Ok(SpdSolution {
        solution: rhs.iter().map(|b| factor.solve(b)).collect(),
        inverse: factor.inverse(),
    })
}

/// A Cholesky factor kept for repeated solves (the direct estimator solves
/// the same Gauss–Newton matrix for many right-hand sides).
pub(crate) struct SpdFactor {
    llt: faer::linalg::solvers::Llt<f64>,
    n: usize,
}

impl SpdFactor {
    /// Factor the `n × n` symmetric matrix (row-major; lower triangle read), refusing a
    /// condition number above [`MAX_CONDITION`].
    pub(crate) fn new(n: usize, normal: &[f64], model: &'static str) -> Result<Self, MotionError> {
        let matrix = Mat::<f64>::from_fn(n, n, |i, j| normal[i.max(j) * n + i.min(j)]);
        let singular = |condition: f64| MotionError::Singular {
            model,
            condition,
            max_condition: MAX_CONDITION,
        };
        if normal.iter().take(n * n).any(|v| !v.is_finite()) {
            return Err(singular(f64::INFINITY));
        }
        // condition of the Jacobi-scaled matrix D·N·D (D = diag(1/sqrt(N_ii))),
        // which is what the solve's accuracy depends on
        let mut diag = vec![0.0; n];
        for (i, d) in diag.iter_mut().enumerate() {
            let v = normal[i * n + i];
            if v.is_nan() || v <= 0.0 {
                return Err(singular(f64::INFINITY));
            }
            *d = 1.0 / v.sqrt();
        }
        let scaled = Mat::<f64>::from_fn(n, n, |i, j| matrix[(i, j)] * diag[i] * diag[j]);
        let eigenvalues = scaled
            .self_adjoint_eigenvalues(Side::Lower)
            .map_err(|_| singular(f64::INFINITY))?;
        let smallest = eigenvalues.first().copied().unwrap_or(0.0);
        let largest = eigenvalues.last().copied().unwrap_or(0.0);
        let condition = if smallest > 0.0 {
            largest / smallest
        } else {
            f64::INFINITY
        };
        if condition.is_nan() || condition > MAX_CONDITION {
            return Err(singular(condition));
        }
        let llt = matrix.llt(Side::Lower).map_err(|_| singular(condition))?;
        Ok(Self { llt, n })
    }

    /// `N⁻¹·b`.
    pub(crate) fn solve(&self, b: &[f64]) -> Vec<f64> {
        let rhs = Mat::<f64>::from_fn(self.n, 1, |i, _| b[i]);
        let x = self.llt.solve(&rhs);
        (0..self.n).map(|i| x[(i, 0)]).collect()
    }

    /// `N⁻¹` (row-major), by solving `N·X = I`.
    pub(crate) fn inverse(&self) -> Vec<f64> {
        let inv = self.llt.solve(Mat::<f64>::identity(self.n, self.n));
        let n = self.n;
        let mut out = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                out[i * n + j] = 0.5 * (inv[(i, j)] + inv[(j, i)]);
            }
        }
        out
    }
}

/// `J·C·Jᵀ` of a covariance `C` (`n × n`) under a linear map `J` (`m × n`):
/// the covariance of `J·x` for `x` of covariance `C`. Each entry is the sum
/// of `J[r][p]·C[p][q]·J[c][q]` over `p`, then `q`, in index order.
pub(crate) fn congruence<const M: usize, const N: usize>(
    j: &[[f64; N]; M],
    c: &[[f64; N]; N],
) -> [[f64; M]; M] {
    let mut out = [[0.0; M]; M];
    for (r, row) in out.iter_mut().enumerate() {
        for (col, value) in row.iter_mut().enumerate() {
            let mut sum = 0.0;
            for (p, c_row) in c.iter().enumerate() {
                for (q, entry) in c_row.iter().enumerate() {
                    sum += j[r][p] * entry * j[col][q];
                }
            }
            *value = sum;
        }
    }
    out
}
