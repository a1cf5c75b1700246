//! `align`: the aligner an [`AlignerSpec`] names, on two numpy images, and
//! its result with everything a `MotionEstimate` carries plus the pose
//! offset — the numbers `beenav align --json` prints.

use motion_model::{
    Affine, AlignerSpec, GroundSampling, MotionError, MotionEstimate, PoseCovariance, PoseOffset,
    Status, pose_offset, pose_offset_with_covariance,
};
use numpy::{PyArray1, PyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::AlignmentError;
use crate::array::{plane_from_py, value_error};
use crate::entropy::{DEFAULT_THREADS, non_negative};
use crate::spec::{from_json, preset, spec_with};

/// The result of `align`: the affine motion from the reference to the live
/// image (paper eq. 8: `u = a1·x + a2·y + a3`, `v = a4·x + a5·y + a6`, `x`, `y`
/// in source pixels from the image centre `((w − 1)/2, (h − 1)/2)`), its
/// covariance and assessment, and the live camera's pose offset.
#[pyclass(frozen, module = "beenav", name = "AlignResult")]
pub struct AlignResult {
    estimate: MotionEstimate,
    pose: Option<PoseOffset>,
    pose_covariance: Option<PoseCovariance>,
    transform: &'static str,
    estimator: String,
    size: (u32, u32),
    ref_altitude_m: f64,
    gsd_at_ref_m: f64,
}

/// A serde name (`"affine"`, `"ecc"`) of a spec enum.
pub(crate) fn serde_name(value: impl serde::Serialize) -> String {
    match serde_json::to_value(value) {
        Ok(serde_json::Value::String(s)) => s,
        _ => String::from("?"),
    }
}

fn rows<'py, const N: usize, const M: usize>(
    py: Python<'py>,
    matrix: &[[f64; M]; N],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let rows: Vec<Vec<f64>> = matrix.iter().map(|r| r.to_vec()).collect();
    PyArray2::from_vec2(py, &rows).map_err(|e| PyValueError::new_err(format!("internal: {e}")))
}

impl AlignResult {
    fn reason_text(&self) -> Option<String> {
        match self.estimate.status {
            Status::Ok => None,
            Status::Unreliable(reason) => Some(reason.to_string()),
            other => Some(format!("{other:?}")),
        }
    }

    /// `x_live = M · (x_ref, y_ref, 1)` in absolute pixel coordinates
    /// (origin at the top-left pixel's centre).
    fn pixel_matrix(&self) -> [[f64; 3]; 2] {
        let (m, t) = self.estimate.affine.matrix();
        let cx = (f64::from(self.size.0) - 1.0) / 2.0;
        let cy = (f64::from(self.size.1) - 1.0) / 2.0;
        [
            [m[0][0], m[0][1], t[0] + cx - m[0][0] * cx - m[0][1] * cy],
            [m[1][0], m[1][1], t[1] + cy - m[1][0] * cx - m[1][1] * cy],
        ]
    }

    /// The object `beenav align --json` prints.
    fn json(&self) -> serde_json::Value {
        let affine = &self.estimate.affine;
        let (tx, ty) = affine.translation();
        let reason = self.reason_text();
        serde_json::json!({
            "a": affine.a,
            "scale": affine.similarity_scale(),
            "rotation_deg": affine.rotation_rad().to_degrees(),
            "translation_px": [tx, ty],
            "n_points": self.estimate.n_points,
            "n_inliers": self.estimate.n_inliers,
            "rms": self.estimate.rms,
            "transform": self.transform,
            "estimator": self.estimator,
            "model": serde_name(self.estimate.model),
            "pose": self.pose.map(|p| serde_json::json!({
                "dx_m": p.dx_m,
                "dy_m": p.dy_m,
                "z_live_m": p.z_live_m,
                "yaw_deg": p.yaw_rad.to_degrees(),
                "ref_altitude_m": self.ref_altitude_m,
                "gsd_at_ref_m": self.gsd_at_ref_m,
            })),
            "status": if reason.is_some() { "unreliable" } else { "ok" },
            "reason": reason,
            "confidence": self.estimate.confidence,
            "covariance": self.estimate.covariance,
            "pose_covariance": self.pose_covariance,
        })
    }
}

#[pymethods]
impl AlignResult {
    /// `[a1, a2, a3, a4, a5, a6]`, float64 (centred source pixels).
    #[getter]
    fn a<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.estimate.affine.a)
    }

    /// The 2 × 3 matrix mapping a reference pixel `(x, y, 1)` to the live
    /// image in absolute pixel coordinates (the convention of OpenCV's
    /// `warpAffine(..., WARP_INVERSE_MAP)` and `findTransformECC`).
    #[getter]
    fn matrix<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows(py, &self.pixel_matrix())
    }

    /// 6 × 6 covariance of `a`.
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows(py, &self.estimate.covariance)
    }

    /// Scale of the similarity part (live size / reference size).
    #[getter]
    fn scale(&self) -> f64 {
        self.estimate.affine.similarity_scale()
    }

    /// Rotation of the live image against the reference, degrees.
    #[getter]
    fn rotation_deg(&self) -> f64 {
        self.estimate.affine.rotation_rad().to_degrees()
    }

    /// `(a3, a6)`: the flow at the image centre, pixels.
    #[getter]
    fn translation_px(&self) -> (f64, f64) {
        self.estimate.affine.translation()
    }

    /// Points (or pixels) that entered the estimate.
    #[getter]
    fn n_points(&self) -> usize {
        self.estimate.n_points
    }

    /// Points kept after outlier rejection.
    #[getter]
    fn n_inliers(&self) -> usize {
        self.estimate.n_inliers
    }

    /// RMS residual over the inliers, source pixels.
    #[getter]
    fn rms(&self) -> f64 {
        self.estimate.rms
    }

    /// The motion model of the estimate: `"affine"`, `"similarity"`, `"translation"`.
    #[getter]
    fn model(&self) -> String {
        serde_name(self.estimate.model)
    }

    /// `"ok"` or `"unreliable"`.
    #[getter]
    fn status(&self) -> &'static str {
        if self.estimate.status.is_ok() {
            "ok"
        } else {
            "unreliable"
        }
    }

    /// `True` when the status is `"ok"`.
    #[getter]
    fn ok(&self) -> bool {
        self.estimate.status.is_ok()
    }

    /// Why the estimate is unreliable (`None` when ok).
    #[getter]
    fn reason(&self) -> Option<String> {
        self.reason_text()
    }

    /// `|ρ|` of the reference against the warped live plane, in [0, 1].
    #[getter]
    fn confidence(&self) -> f64 {
        self.estimate.confidence
    }

    /// Live camera east of the reference camera, metres (`None` when the
    /// affine gives no pose, e.g. a non-positive scale).
    #[getter]
    fn dx_m(&self) -> Option<f64> {
        self.pose.map(|p| p.dx_m)
    }

    /// Live camera along the image rows from the reference camera, metres.
    #[getter]
    fn dy_m(&self) -> Option<f64> {
        self.pose.map(|p| p.dy_m)
    }

    /// Live camera altitude, metres.
    #[getter]
    fn z_live_m(&self) -> Option<f64> {
        self.pose.map(|p| p.z_live_m)
    }

    /// Live heading minus reference heading, degrees.
    #[getter]
    fn yaw_deg(&self) -> Option<f64> {
        self.pose.map(|p| p.yaw_rad.to_degrees())
    }

    /// 4 × 4 covariance of `(dx_m, dy_m, z_live_m, yaw_rad)` (first-order
    /// propagation of `covariance`), or `None` when it is not finite.
    #[getter]
    fn pose_covariance<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyArray2<f64>>>> {
        self.pose_covariance.map(|c| rows(py, &c)).transpose()
    }

    /// The plane compared, by the transform's own name as `beenav align
    /// --json` prints it (`"grad-mag"` for `transform="gradient"`, `"cei"`,
    /// `"iei"`, `"identity"`).
    #[getter]
    fn transform(&self) -> &'static str {
        self.transform
    }

    /// The estimator (`"ecc"`, `"direct"`, …).
    #[getter]
    fn estimator(&self) -> String {
        self.estimator.clone()
    }

    /// Everything as the dict `beenav align --json` prints (plain Python
    /// values: lists, floats, str, None).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        from_json(py, &self.json())
    }

    fn __repr__(&self) -> String {
        let (tx, ty) = self.estimate.affine.translation();
        format!(
            "AlignResult(status={:?}, translation_px=({tx:.4}, {ty:.4}), scale={:.6}, rotation_deg={:.4}, confidence={:.3}{})",
            self.status(),
            self.scale(),
            self.rotation_deg(),
            self.estimate.confidence,
            self.reason_text()
                .map_or(String::new(), |r| format!(", reason={r:?}")),
        )
    }
}

/// The prior as an affine: an `AlignResult` or six numbers `a1..a6`.
fn prior_affine(prior: &Bound<'_, PyAny>) -> PyResult<Affine> {
    if let Ok(result) = prior.cast::<AlignResult>() {
        return Ok(result.get().estimate.affine);
    }
    let values: Vec<f64> = prior.extract().map_err(|_| {
        value_error(
            "prior",
            "expected an AlignResult or six numbers [a1, a2, a3, a4, a5, a6]",
        )
    })?;
    let a: [f64; 6] = values.as_slice().try_into().map_err(|_| {
        value_error(
            "prior",
            format!("expected six numbers a1..a6, got {}", values.len()),
        )
    })?;
    if a.iter().any(|v| !v.is_finite()) {
        return Err(value_error("prior", format!("{a:?} is not finite")));
    }
    Ok(Affine { a })
}

/// A positive finite float argument.
fn positive(name: &str, value: f64) -> PyResult<f64> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(value_error(name, format!("{value} must be finite and > 0")))
    }
}

/// A motion-model error of an alignment as a Python exception: bad input
/// is a `ValueError` naming `reference` or `live`, an estimator failure an
/// `AlignmentError`.
fn align_error(error: MotionError) -> PyErr {
    match &error {
        MotionError::Transform { which, source } => value_error(which, source),
        MotionError::SizeMismatch { .. } => value_error("live", &error),
        MotionError::NonFinitePlane { which, .. } => value_error(which, &error),
        MotionError::PlaneTooSmall { .. } => value_error("reference", &error),
        MotionError::InvalidSpec { .. } | MotionError::InvalidParameter { .. } => {
            PyValueError::new_err(error.to_string())
        }
        _ => AlignmentError::new_err(error.to_string()),
    }
}

/// Estimate the global affine motion from `reference` to `live` (2-D arrays
/// of one size) and the live camera's pose offset.
///
/// The aligner is the one `motion_model::AlignerSpec` names: `preset`
/// (`"default"`: gradient plane, global stage, ECC affine reported as a
/// similarity — the command
/// line's default; `"paper"`: CEI and the direct estimator) with any spec
/// key given as a keyword written over it — `transform` ("identity", "iei",
/// "cei", "gradient"), `estimator` ("paper_lk", "pyramid_lk", "direct",
/// "retransform", "ecc"), `motion_model` ("affine", "similarity"), `global`
/// ("never", "auto", "always"), `threshold`, `contrast_floor`, sub-tables as
/// dicts (`ecc={"max_iterations": 50}`), …; `spec_defaults()` lists them
/// all with their defaults. An unknown keyword or a bad value is a
/// `ValueError` naming it.
///
/// `prior`: an `AlignResult` or `[a1..a6]` to start from (the ECC aligners
/// use it; the others ignore it). `ref_altitude` (metres) and `gsd_at_ref`
/// (metres per pixel at 2000 m) give the pose offset; None takes
/// `GroundSampling::paper()` (2000 m, 2.8 m). `threads` as in `iei`.
///
/// Returns an `AlignResult`. An estimate whose assessment fails is still
/// returned with `status == "unreliable"` and its `reason`, unless
/// `strict=True`: then `AlignmentError` is raised (its `.result` holds the
/// estimate). An estimator that produces no estimate at all raises
/// `AlignmentError` (with `.result = None`).
#[pyfunction]
#[pyo3(signature = (reference, live, *, preset = "default", prior = None, threads = DEFAULT_THREADS, strict = false, ref_altitude = None, gsd_at_ref = None, **spec))]
#[allow(clippy::too_many_arguments)]
pub fn align<'py>(
    py: Python<'py>,
    reference: &Bound<'py, PyAny>,
    live: &Bound<'py, PyAny>,
    preset: &str,
    prior: Option<&Bound<'py, PyAny>>,
    threads: i64,
    strict: bool,
    ref_altitude: Option<f64>,
    gsd_at_ref: Option<f64>,
    spec: Option<&Bound<'py, PyDict>>,
) -> PyResult<AlignResult> {
    let threads = non_negative("threads", threads)?;
    let spec: AlignerSpec = spec_with(&self::preset(preset)?, spec)?;
    let paper = GroundSampling::paper();
    let sampling = GroundSampling {
        metres_per_px_at: positive("gsd_at_ref", gsd_at_ref.unwrap_or(paper.metres_per_px_at))?,
        reference_altitude_m: paper.reference_altitude_m,
    };
    let ref_altitude = positive(
        "ref_altitude",
        ref_altitude.unwrap_or(paper.reference_altitude_m),
    )?;
    let prior = prior.map(prior_affine).transpose()?;
    let transform = spec
        .transform()
        .map_err(|e| crate::spec::spec_error(&e, &|f| f.to_owned()))?
        .name();
    let aligner = spec
        .build()
        .map_err(|e| crate::spec::spec_error(&e, &|f| f.to_owned()))?;
    let reference = plane_from_py("reference", reference)?;
    let live = plane_from_py("live", live)?;
    let estimate = crate::par::run(py, threads, |par| match &prior {
        None => aligner.align(&reference, &live, par),
        Some(prior) => aligner.align_from(&reference, &live, Some(prior), par),
    })?
    .map_err(|e| {
        let err = align_error(e);
        if err.is_instance_of::<AlignmentError>(py) {
            // no estimate to attach
            let _ = err.value(py).setattr("result", py.None());
        }
        err
    })?;
    let pose = pose_offset(&estimate.affine, ref_altitude, &sampling).ok();
    let pose_covariance = pose_offset_with_covariance(
        &estimate.affine,
        &estimate.covariance,
        ref_altitude,
        &sampling,
    )
    .ok()
    .map(|(_, c)| c);
    let result = AlignResult {
        estimate,
        pose,
        pose_covariance,
        transform,
        estimator: serde_name(spec.estimator),
        size: reference.dimensions(),
        ref_altitude_m: ref_altitude,
        gsd_at_ref_m: sampling.metres_per_px_at,
    };
    if strict && !result.estimate.status.is_ok() {
        let reason = result.reason_text().unwrap_or_default();
        let err = AlignmentError::new_err(format!("unreliable estimate: {reason}"));
        err.value(py).setattr("result", Bound::new(py, result)?)?;
        return Err(err);
    }
    Ok(result)
}
