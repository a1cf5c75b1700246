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
    ///
    /// The condition is that of the Jacobi-scaled matrix `S = D·N·D` (`D` =
    /// diag(1/√N_ii)), which is what the solve's accuracy depends on. Its
    /// eigenvalues are computed only when a cheap bound cannot decide: with
    /// unit diagonal, `λ_max(S) ≤ tr S = n` and `1/λ_min(S) ≤ tr S⁻¹ =
    /// Σ N_ii·(N⁻¹)_ii`, read off the Cholesky factor, so `κ(S) ≤ n·tr S⁻¹`.
    /// A bound at most half the limit accepts (the eigenvalues' own rounding
    /// is far below that factor 2); anything else — a failed factorisation,
    /// a bound near or above the limit — falls back to the eigenvalues, so
    /// every decision and every reported condition is what the eigenvalues
    /// alone give.
    pub(crate) fn new(n: usize, normal: &[f64], model: &'static str) -> Result<Self, MotionError> {
        let singular = |condition: f64| MotionError::Singular {
            model,
            condition,
            max_condition: MAX_CONDITION,
        };
        if normal.iter().take(n * n).any(|v| !v.is_finite()) {
            return Err(singular(f64::INFINITY));
        }
        for i in 0..n {
            let v = normal[i * n + i];
            if v.is_nan() || v <= 0.0 {
                return Err(singular(f64::INFINITY));
            }
        }
        let matrix = Mat::<f64>::from_fn(n, n, |i, j| normal[i.max(j) * n + i.min(j)]);
        let llt = matrix.llt(Side::Lower);
        let bounded = llt
            .as_ref()
            .is_ok_and(|f| condition_bound(n, normal, f.L()) <= 0.5 * MAX_CONDITION);
        let llt = match llt {
            Ok(llt) if bounded => return Ok(Self { llt, n }),
            other => other,
        };
        let condition = scaled_condition(n, normal).map_err(|()| singular(f64::INFINITY))?;
        if condition.is_nan() || condition > MAX_CONDITION {
            return Err(singular(condition));
        }
        let llt = llt.map_err(|_| singular(condition))?;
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

/// Systems up to this size get [`condition_bound`] (every system of this
/// crate: the fits' 3 and 4, the 6 of the direct estimator, ECC's at most 8).
const MAX_BOUNDED: usize = 8;

/// `n·tr S⁻¹` for the Jacobi-scaled `S = D·N·D` of `N = L·Lᵀ`: an upper
/// bound of `κ(S)` (see [`SpdFactor::new`]); `tr S⁻¹ = Σ_i N_ii·(N⁻¹)_ii`
/// with `(N⁻¹)_ii = Σ_k (L⁻¹)_ki²`, `L⁻¹` by forward substitution, one
/// column at a time (on the stack: no allocation). Infinite (undecided)
/// when the result is not finite or `n` is above [`MAX_BOUNDED`].
fn condition_bound(n: usize, normal: &[f64], l: faer::MatRef<'_, f64>) -> f64 {
    if n > MAX_BOUNDED {
        return f64::INFINITY;
    }
    let mut trace = 0.0;
    let mut column = [0.0; MAX_BOUNDED];
    for i in 0..n {
        // column i of L⁻¹: L·x = e_i, x_k = 0 for k < i
        let mut norm2 = 0.0;
        for k in i..n {
            let mut sum = if k == i { 1.0 } else { 0.0 };
            for (m, x) in column[..n].iter().enumerate().take(k).skip(i) {
                sum -= l[(k, m)] * x;
            }
            let x = sum / l[(k, k)];
            column[k] = x;
            norm2 += x * x;
        }
        trace += normal[i * n + i] * norm2;
    }
    let bound = n as f64 * trace;
    if bound.is_finite() {
        bound
    } else {
        f64::INFINITY
    }
}

/// The condition number of the Jacobi-scaled `D·N·D` from its eigenvalues
/// (`N`'s diagonal positive, checked by the caller); `Err` when the
/// eigenvalues cannot be computed.
fn scaled_condition(n: usize, normal: &[f64]) -> Result<f64, ()> {
    let diag: Vec<f64> = (0..n).map(|i| 1.0 / normal[i * n + i].sqrt()).collect();
    let scaled = Mat::<f64>::from_fn(n, n, |i, j| {
        normal[i.max(j) * n + i.min(j)] * diag[i] * diag[j]
    });
    let eigenvalues = scaled
        .self_adjoint_eigenvalues(Side::Lower)
        .map_err(|_| ())?;
    let smallest = eigenvalues.first().copied().unwrap_or(0.0);
    let largest = eigenvalues.last().copied().unwrap_or(0.0);
    Ok(if smallest > 0.0 {
        largest / smallest
    } else {
        f64::INFINITY
    })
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

#[cfg(test)]
mod tests {
    use proptest::prelude::{ProptestConfig, prop_assert, prop_assert_eq, proptest};

    use super::*;

    /// The former check: the eigenvalues of every matrix, then the factor.
    fn eigenvalues_only(n: usize, normal: &[f64]) -> Result<(), f64> {
        if normal.iter().take(n * n).any(|v| !v.is_finite())
            || (0..n).any(|i| normal[i * n + i].is_nan() || normal[i * n + i] <= 0.0)
        {
            return Err(f64::INFINITY);
        }
        let condition = scaled_condition(n, normal).map_err(|()| f64::INFINITY)?;
        if condition.is_nan() || condition > MAX_CONDITION {
            return Err(condition);
        }
        let matrix = Mat::<f64>::from_fn(n, n, |i, j| normal[i.max(j) * n + i.min(j)]);
        matrix.llt(Side::Lower).map(|_| ()).map_err(|_| condition)
    }

    /// `N = Q·diag(λ)·Qᵀ·s` (row-major) with `Q` from Gram–Schmidt on
    /// `raw`, eigenvalues `10^-exponent[k]`, rows and columns scaled by
    /// `scale` (which the Jacobi scaling undoes).
    fn spd(n: usize, raw: &[f64], exponents: &[f64], scale: &[f64]) -> Vec<f64> {
        let mut q: Vec<Vec<f64>> = Vec::new();
        for k in 0..n {
            let mut v: Vec<f64> = raw[k * n..(k + 1) * n].to_vec();
            v[k] += 3.0;
            for u in &q {
                let d: f64 = v.iter().zip(u).map(|(a, b)| a * b).sum();
                for (a, b) in v.iter_mut().zip(u) {
                    *a -= d * b;
                }
            }
            let norm = v.iter().map(|a| a * a).sum::<f64>().sqrt();
            q.push(v.into_iter().map(|a| a / norm).collect());
        }
        let mut out = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                let v: f64 = (0..n)
                    .map(|k| q[k][i] * 10f64.powf(-exponents[k]) * q[k][j])
                    .sum();
                out[i * n + j] = v * scale[i] * scale[j];
            }
        }
        out
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(400))]

        /// The bound changes no decision and no reported condition: every
        /// matrix, from well conditioned to beyond the limit, is accepted
        /// or refused with the condition exactly as by the eigenvalues
        /// alone, and an accepted factor solves as faer's own.
        #[test]
        fn the_bound_decides_as_the_eigenvalues(
            n in 2usize..=6,
            raw in proptest::collection::vec(-1.0f64..1.0, 36),
            exponents in proptest::collection::vec(0.0f64..13.5, 6),
            scale in proptest::collection::vec(-3.0f64..3.0, 6),
        ) {
            let scale: Vec<f64> = scale.iter().map(|e| 10f64.powf(*e)).collect();
            let normal = spd(n, &raw, &exponents, &scale);
            let reference = eigenvalues_only(n, &normal);
            match (SpdFactor::new(n, &normal, "test"), reference) {
                (Ok(factor), Ok(())) => {
                    let b: Vec<f64> = (0..n).map(|i| i as f64 - 1.5).collect();
                    let matrix = Mat::<f64>::from_fn(n, n, |i, j| normal[i.max(j) * n + i.min(j)]);
                    let rhs = Mat::<f64>::from_fn(n, 1, |i, _| b[i]);
                    let expected = matrix.llt(Side::Lower).map_err(|_| ()).map(|f| f.solve(&rhs));
                    prop_assert!(expected.is_ok());
                    if let Ok(expected) = expected {
                        let got = factor.solve(&b);
                        for (i, g) in got.iter().enumerate() {
                            prop_assert_eq!(g.to_bits(), expected[(i, 0)].to_bits());
                        }
                    }
                }
                (Err(MotionError::Singular { condition, .. }), Err(expected)) => {
                    prop_assert_eq!(condition.to_bits(), expected.to_bits());
                }
                (got, expected) => prop_assert!(false, "{got:?} vs {expected:?}", got = got.map(|_| ())),
            }
        }
    }

    /// A matrix that is not positive definite is refused with an unbounded
    /// condition, in words (no message prints a non-finite number).
    #[test]
    fn an_unbounded_condition_is_named_in_words() {
        let rank_one = [1.0, 1.0, 1.0, 1.0];
        for normal in [[0.0, 0.0, 0.0, 1.0], rank_one, [1.0, 0.0, f64::NAN, 1.0]] {
            let Err(e) = SpdFactor::new(2, &normal, "test") else {
                panic!("{normal:?} accepted");
            };
            let text = e.to_string();
            assert!(text.contains("condition number unbounded"), "{text}");
            assert!(!text.contains("inf") && !text.contains("NaN"), "{text}");
        }
        let near = 1.0 - 1e-14;
        let Err(e) = SpdFactor::new(2, &[1.0, near, near, 1.0], "test") else {
            panic!("condition ~2e14 accepted");
        };
        let text = e.to_string();
        assert!(text.contains("e14 exceeds 1e12"), "{text}");
    }

    /// The bound is an upper bound of the condition (so it never accepts
    /// what the eigenvalues refuse), and within `n²` of it.
    #[test]
    fn the_bound_brackets_the_condition() {
        let n = 6;
        let raw: Vec<f64> = (0..36)
            .map(|k| ((k * 37 % 17) as f64 / 17.0) - 0.5)
            .collect();
        for top in [0.0, 3.0, 6.0, 9.0, 11.0, 12.5] {
            let exponents: Vec<f64> = (0..n).map(|k| top * k as f64 / (n - 1) as f64).collect();
            let scale: Vec<f64> = (0..n).map(|k| 10f64.powi(k as i32 - 2)).collect();
            let normal = spd(n, &raw, &exponents, &scale);
            let condition = scaled_condition(n, &normal).unwrap_or(f64::NAN);
            let matrix = Mat::<f64>::from_fn(n, n, |i, j| normal[i.max(j) * n + i.min(j)]);
            let Ok(llt) = matrix.llt(Side::Lower) else {
                panic!("not positive definite at 1e{top}");
            };
            let bound = condition_bound(n, &normal, llt.L());
            assert!(
                bound >= condition * (1.0 - 1e-6)
                    && bound <= condition * (n * n) as f64 * (1.0 + 1e-6),
                "1e{top}: condition {condition:e}, bound {bound:e}"
            );
        }
    }
}
