//! A linear Kalman filter of any state and measurement size over
//! [faer](https://docs.rs/faer), with the Joseph-form covariance update,
//! the normalised innovation squared (NIS) and a chi-square gate.
//!
//! # Model
//!
//! State `x ∈ ℝⁿ` with covariance `P`, control `u ∈ ℝᵏ`, measurement
//! `z ∈ ℝᵐ`:
//!
//! ```text
//! x_{t+1} = F x_t + B u_t + w,   w ~ N(0, Q)
//! z_t     = H x_t + v,           v ~ N(0, R)
//! ```
//!
//! **Predict** ([`KalmanFilter::predict`], [`KalmanFilter::predict_with_control`]):
//!
//! ```text
//! x⁻ = F x + B u
//! P⁻ = F P Fᵀ + Q
//! ```
//!
//! **Update** ([`KalmanFilter::update`]):
//!
//! ```text
//! y  = z − H x⁻                       innovation
//! S  = H P⁻ Hᵀ + R                    its covariance (Cholesky-factored, never inverted)
//! K  = P⁻ Hᵀ S⁻¹                      gain, from Kᵀ = S⁻¹ H P⁻
//! x⁺ = x⁻ + K y
//! P⁺ = (I − K H) P⁻ (I − K H)ᵀ + K R Kᵀ   Joseph form
//! NIS = yᵀ S⁻¹ y                      ~ χ²_m when the model is right
//! ```
//!
//! `P` is symmetrised, `(P + Pᵀ)/2`, after every step; the Joseph form keeps
//! it positive semi-definite under rounding for any gain. Every step checks
//! its shapes (an error names the matrix, expected and found sizes), rejects
//! non-finite and asymmetric inputs, and changes the filter only when it
//! succeeds.
//!
//! **Gating** ([`ChiSquareGate`], [`KalmanFilter::update_gated`]): a
//! measurement is accepted when `NIS ≤ χ²_m(p)`. The quantile is computed
//! here: the chi-square CDF is the regularised lower incomplete gamma
//! `F(x; m) = P(m/2, x/2)` (series below `a + 1`, Lentz continued fraction
//! above, Lanczos `ln Γ`), inverted by bracketing and bisection.
//!
//! **Consistency** ([`KalmanFilter::nees`]): in a simulation, where the true
//! state is known, `NEES = (x_true − x)ᵀ P⁻¹ (x_true − x)` is χ²_n when the
//! filter's covariance is honest; its Monte-Carlo mean beside `n` (and the
//! NIS mean beside `m`) is the standard consistency check.
//!
//! In beenav the navigation filter's state is the carrier's offset from its
//! plan and the correction it commands is the control input.
//!
//! # Examples
//!
//! A constant 1-D position observed with noise:
//!
//! ```
//! use faer::{Col, Mat};
//! use kalman::{ChiSquareGate, GatedUpdate, KalmanFilter};
//!
//! let mut filter = KalmanFilter::new(Col::from_fn(1, |_| 0.0), Mat::from_fn(1, 1, |_, _| 100.0))?;
//! let f = Mat::<f64>::identity(1, 1);
//! let q = Mat::from_fn(1, 1, |_, _| 0.01);
//! let h = Mat::<f64>::identity(1, 1);
//! let r = Mat::from_fn(1, 1, |_, _| 4.0);
//! let gate = ChiSquareGate::new(0.99, 1)?;
//! for z in [5.1, 4.7, 5.3, 4.9, 5.0] {
//!     filter.predict(f.as_ref(), q.as_ref())?;
//!     let outcome = filter.update_gated(h.as_ref(), r.as_ref(), Col::from_fn(1, |_| z).as_ref(), &gate)?;
//!     assert!(matches!(outcome, GatedUpdate::Accepted(_)));
//! }
//! assert!((filter.state()[0] - 5.0).abs() < 0.3);
//! assert!(filter.covariance()[(0, 0)] < 1.0);
//! assert!((gate.bound - 6.634_896_6).abs() < 1e-6);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod chi2;
mod error;
mod filter;

pub use chi2::{
    ChiSquareGate, chi_square_cdf, chi_square_interval, chi_square_quantile, ln_gamma,
    regularized_lower_gamma, regularized_upper_gamma,
};
pub use error::KalmanError;
pub use faer::{Col, ColRef, Mat, MatRef};
pub use filter::{GatedUpdate, Innovation, KalmanFilter};
