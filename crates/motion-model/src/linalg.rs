//! Small symmetric positive definite solves over faer: a Cholesky (LLᵀ)
//! factorisation of a normal matrix, its condition number from the
//! eigenvalues, the solution for a right-hand side and `N⁻¹` obtained by
//! solving `N·X = I` (never an explicit inverse routine).

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{cholesky_in_place, cholesky_in_place_scratch};
use faer::linalg::cholesky::llt::solve::{solve_in_place_scratch, solve_in_place_with_conj};
use faer::{Conj, Mat, Side};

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
    let mut factor = SpdFactor::new(n, normal, model)?;
    Ok(SpdSolution {
        solution: rhs.iter().map(|b| factor.solve(b)).collect(),
        inverse: factor.inverse(),
    })
}

/// A Cholesky factor kept for repeated solves (the direct estimator solves
/// the same Gauss–Newton matrix for many right-hand sides).
///
/// Its buffers are faer's own (`Mat::zeros`, the factorisation's scratch),
/// kept for the next [`SpdFactor::refactor`], [`SpdFactor::solve_into`] and
/// [`SpdFactor::inverse_into`] of the same size, which therefore allocate
/// nothing. They run the very faer calls `Mat::llt` and `Llt::solve` make,
/// on matrices of the same layout, so the factor and every solution are the
/// same bits as faer's `Llt` gives (test `a_reused_factor_is_faer_s_llt`).
pub(crate) struct SpdFactor {
    /// `L` (lower triangle; the strict upper zero), laid out by `Mat::zeros`.
    l: Mat<f64>,
    /// The right-hand side of [`SpdFactor::solve_into`], `n × 1`.
    column: Mat<f64>,
    /// `N·X = I` of [`SpdFactor::inverse_into`], `n × n` (made on first use).
    square: Option<Mat<f64>>,
    /// The factorisation's scratch.
    scratch: MemBuffer,
    n: usize,
}

impl SpdFactor {
    /// Buffers for `n × n` systems (no factor yet).
    fn with_size(n: usize) -> Self {
        Self {
            l: Mat::zeros(n, n),
            column: Mat::zeros(n, 1),
            square: None,
            scratch: MemBuffer::new(cholesky_in_place_scratch::<f64>(
                n,
                faer::get_global_parallelism(),
                Default::default(),
            )),
            n,
        }
    }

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
        let mut factor = Self::with_size(n);
        factor.refactor(n, normal, model)?;
        Ok(factor)
    }

    /// [`SpdFactor::new`] of another matrix in this factor's buffers (no
    /// allocation when `n` is the size they were made for). After an `Err`
    /// the factor holds no usable system until the next `Ok`.
    pub(crate) fn refactor(
        &mut self,
        n: usize,
        normal: &[f64],
        model: &'static str,
    ) -> Result<(), MotionError> {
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
        if n != self.n {
            *self = Self::with_size(n);
        }
        let factored = self.factor(normal);
        let bounded = factored
            .as_ref()
            .is_ok_and(|()| condition_bound(n, normal, self.l.as_ref()) <= 0.5 * MAX_CONDITION);
        if bounded {
            return Ok(());
        }
        let condition = scaled_condition(n, normal).map_err(|()| singular(f64::INFINITY))?;
        if condition.is_nan() || condition > MAX_CONDITION {
            return Err(singular(condition));
        }
        factored.map_err(|()| singular(condition))
    }

    /// `Llt::new(A, Side::Lower)` of `A = normal` (lower triangle) into
    /// `self.l`: the lower triangle copied into a zeroed `Mat`, faer's
    /// in-place Cholesky with the global parallelism and default
    /// parameters, the strict upper triangle zeroed.
    fn factor(&mut self, normal: &[f64]) -> Result<(), ()> {
        let n = self.n;
        for j in 0..n {
            for i in 0..n {
                self.l[(i, j)] = if i >= j { normal[i * n + j] } else { 0.0 };
            }
        }
        let par = faer::get_global_parallelism();
        let req = cholesky_in_place_scratch::<f64>(n, par, Default::default());
        if !MemStack::new(&mut self.scratch).can_hold(req) {
            self.scratch = MemBuffer::new(req);
        }
        let result = cholesky_in_place(
            self.l.as_mut(),
            Default::default(),
            par,
            MemStack::new(&mut self.scratch),
            Default::default(),
        );
        for j in 0..n {
            for i in 0..j {
                self.l[(i, j)] = 0.0;
            }
        }
        result.map(|_| ()).map_err(|_| ())
    }

    /// `N⁻¹·b` into `x` (both of length `n`).
    pub(crate) fn solve_into(&mut self, b: &[f64], x: &mut [f64]) {
        let n = self.n;
        for (i, value) in b.iter().take(n).enumerate() {
            self.column[(i, 0)] = *value;
        }
        llt_solve_in_place(self.l.as_ref(), self.column.as_mut());
        for (i, value) in x.iter_mut().take(n).enumerate() {
            *value = self.column[(i, 0)];
        }
    }

    /// `N⁻¹·b`.
    pub(crate) fn solve(&mut self, b: &[f64]) -> Vec<f64> {
        let mut x = vec![0.0; self.n];
        self.solve_into(b, &mut x);
        x
    }

    /// `N⁻¹` (row-major, `n²` values) into `out`, by solving `N·X = I`.
    pub(crate) fn inverse_into(&mut self, out: &mut [f64]) {
        let n = self.n;
        let inv = self.square.get_or_insert_with(|| Mat::zeros(n, n));
        for j in 0..n {
            for i in 0..n {
                inv[(i, j)] = if i == j { 1.0 } else { 0.0 };
            }
        }
        llt_solve_in_place(self.l.as_ref(), inv.as_mut());
        for i in 0..n {
            for j in 0..n {
                out[i * n + j] = 0.5 * (inv[(i, j)] + inv[(j, i)]);
            }
        }
    }

    /// `N⁻¹` (row-major), by solving `N·X = I`.
    pub(crate) fn inverse(&mut self) -> Vec<f64> {
        let mut out = vec![0.0; self.n * self.n];
        self.inverse_into(&mut out);
        out
    }
}

/// `Llt::solve_in_place` (what `Llt::solve` runs on its copy of the
/// right-hand side): faer's in-place LLᵀ solve with the global parallelism
/// (it needs no scratch).
fn llt_solve_in_place(l: faer::MatRef<'_, f64>, rhs: faer::MatMut<'_, f64>) {
    let par = faer::get_global_parallelism();
    let req = solve_in_place_scratch::<f64>(l.nrows(), rhs.ncols(), par);
    let mut scratch = MemBuffer::new(req);
    solve_in_place_with_conj(l, Conj::No, rhs, par, MemStack::new(&mut scratch));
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
    use faer::prelude::Solve;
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
                (Ok(mut factor), Ok(())) => {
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

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(100))]

        /// One factor refactored for a run of matrices (sizes changing and
        /// repeating, some refused on the way) gives faer's `Llt` bits for
        /// each: the factor, a solve and the symmetrised `N⁻¹` of `N·X = I`.
        #[test]
        fn a_reused_factor_is_faer_s_llt(
            systems in proptest::collection::vec(
                (
                    2usize..=8,
                    proptest::collection::vec(-1.0f64..1.0, 64),
                    proptest::collection::vec(0.0f64..14.0, 8),
                    proptest::collection::vec(-3.0f64..3.0, 8),
                ),
                1..6,
            ),
        ) {
            let mut kept: Option<SpdFactor> = None;
            for (n, raw, exponents, scale) in systems {
                let scale: Vec<f64> = scale.iter().map(|e| 10f64.powf(*e)).collect();
                let normal = spd(n, &raw, &exponents, &scale);
                let fresh = SpdFactor::new(n, &normal, "test");
                let factor = match kept.as_mut() {
                    Some(factor) => factor.refactor(n, &normal, "test").map(|()| factor),
                    None => SpdFactor::new(n, &normal, "test").map(|f| kept.insert(f)),
                };
                let factor = match (factor, fresh) {
                    (Ok(factor), Ok(_)) => factor,
                    (Err(e), Err(f)) => {
                        prop_assert_eq!(e.to_string(), f.to_string());
                        continue;
                    }
                    (got, fresh) => {
                        prop_assert!(false, "{:?} vs {:?}", got.map(|_| ()), fresh.map(|_| ()));
                        continue;
                    }
                };
                let matrix = Mat::<f64>::from_fn(n, n, |i, j| normal[i.max(j) * n + i.min(j)]);
                let llt = matrix.llt(Side::Lower);
                prop_assert!(llt.is_ok());
                let Ok(llt) = llt else { continue };
                for j in 0..n {
                    for i in 0..n {
                        prop_assert_eq!(factor.l[(i, j)].to_bits(), llt.L()[(i, j)].to_bits());
                    }
                }
                let b: Vec<f64> = (0..n).map(|i| raw[i] * 7.0 - 1.5).collect();
                let expected = llt.solve(Mat::<f64>::from_fn(n, 1, |i, _| b[i]));
                let mut x = vec![f64::NAN; n];
                factor.solve_into(&b, &mut x);
                for (i, x) in x.iter().enumerate() {
                    prop_assert_eq!(x.to_bits(), expected[(i, 0)].to_bits());
                }
                let inv = llt.solve(Mat::<f64>::identity(n, n));
                let mut inverse = vec![f64::NAN; n * n];
                factor.inverse_into(&mut inverse);
                for i in 0..n {
                    for j in 0..n {
                        let expected = 0.5 * (inv[(i, j)] + inv[(j, i)]);
                        prop_assert_eq!(inverse[i * n + j].to_bits(), expected.to_bits());
                    }
                }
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
