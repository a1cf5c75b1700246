//! `navigate` and `Scenario`: a `nav_sim::Scenario` flown as `beenav
//! navigate` flies it, its per-step records as numpy arrays.

use nav_scene::Map;
use std::sync::Arc;

use nav_sim::{Ground, ImageMeasure, MapSpec, RunResult, StepRecord, StepStatus};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};

use crate::array::{plane_from_py, value_error};
use crate::entropy::{DEFAULT_THREADS, non_negative};
use crate::spec::{from_json, to_json};

/// A navigation scenario (`nav_sim::Scenario`): every constant of a run —
/// start and planned poses, plan, carrier, Kalman tracker, camera, aligner
/// spec, appearance, map. Build one with `Scenario.paper()`,
/// `Scenario.real()`, `Scenario.from_toml(text)` or `Scenario.from_dict(d)`;
/// `to_dict()` gives the dict to edit.
#[pyclass(frozen, skip_from_py_object, module = "beenav", name = "Scenario")]
#[derive(Clone)]
pub struct Scenario {
    inner: nav_sim::Scenario,
}

fn nav_error(error: &nav_sim::NavError) -> PyErr {
    match error {
        // a map or world file that cannot be read is an OS-level error, as
        // for any file Python cannot open
        nav_sim::NavError::MapFile { .. } => PyOSError::new_err(format!("map: {error}")),
        _ => PyValueError::new_err(format!("scenario: {error}")),
    }
}

impl Scenario {
    fn checked(inner: nav_sim::Scenario) -> PyResult<Self> {
        inner.validate().map_err(|e| nav_error(&e))?;
        Ok(Self { inner })
    }

    fn from_json_value(value: serde_json::Value) -> PyResult<Self> {
        let inner: nav_sim::Scenario = serde_json::from_value(value)
            .map_err(|e| PyValueError::new_err(format!("scenario: {e}")))?;
        Self::checked(inner)
    }

    /// A scenario argument: a `Scenario`, a dict, a TOML text or a preset
    /// name (`"paper"`, `"real"`).
    fn from_argument(value: &Bound<'_, PyAny>) -> PyResult<Self> {
        if let Ok(scenario) = value.cast::<Scenario>() {
            return Ok(scenario.get().clone());
        }
        if let Ok(text) = value.cast::<PyString>() {
            let text: String = text.extract()?;
            if !text.contains('=') {
                return nav_sim::Scenario::preset(text.trim())
                    .map(|inner| Self { inner })
                    .map_err(|e| nav_error(&e));
            }
            return Self::from_toml(&text);
        }
        if value.cast::<PyDict>().is_ok() {
            return Self::from_json_value(to_json("scenario", value)?);
        }
        Err(PyTypeError::new_err(
            "scenario: expected a Scenario, a dict, a TOML text or a preset name",
        ))
    }
}

#[pymethods]
impl Scenario {
    /// The paper's scenario (`nav_sim::Scenario::paper`: CEI, the direct
    /// estimator, 75 steps over a procedural 3.36 km map).
    #[staticmethod]
    fn paper() -> Self {
        Self {
            inner: nav_sim::Scenario::paper(),
        }
    }

    /// The paper's flight with the library's default (real-imagery) aligner
    /// (`nav_sim::Scenario::real`).
    #[staticmethod]
    fn real() -> Self {
        Self {
            inner: nav_sim::Scenario::real(),
        }
    }

    /// Parse and validate a TOML scenario (every field required except the
    /// aligner's keys and the yaw ones; `crates/nav-sim/scenarios/paper.toml`
    /// is the paper preset). Raises `ValueError` naming the key.
    #[staticmethod]
    fn from_toml(text: &str) -> PyResult<Self> {
        let inner = nav_sim::Scenario::from_toml_str(text).map_err(|e| nav_error(&e))?;
        Ok(Self { inner })
    }

    /// A scenario from a dict of the TOML's structure (as `to_dict` gives).
    #[staticmethod]
    fn from_dict(value: &Bound<'_, PyDict>) -> PyResult<Self> {
        Self::from_json_value(to_json("scenario", value.as_any())?)
    }

    /// The scenario as TOML text.
    fn to_toml(&self) -> PyResult<String> {
        self.inner
            .to_toml_string()
            .map_err(|e| PyValueError::new_err(format!("scenario: {e}")))
    }

    /// The scenario as a dict (edit it and pass it to `navigate` or
    /// `Scenario.from_dict`).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let value = serde_json::to_value(&self.inner)
            .map_err(|e| PyValueError::new_err(format!("scenario: {e}")))?;
        from_json(py, &value)
    }

    /// The scenario's name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name.clone()
    }

    /// Seed of the carrier's motion error and the sensor noise.
    #[getter]
    fn seed(&self) -> u64 {
        self.inner.seed
    }

    /// Steps to fly.
    #[getter]
    fn iterations(&self) -> usize {
        self.inner.iterations
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario(name={:?}, seed={}, iterations={}, transform={:?}, estimator={:?})",
            self.inner.name,
            self.inner.seed,
            self.inner.iterations,
            crate::align::serde_name(self.inner.aligner.transform),
            crate::align::serde_name(self.inner.aligner.estimator),
        )
    }
}

/// Columns of `records` with `n` values each.
fn column(records: &[StepRecord], value: impl Fn(&StepRecord) -> f64) -> Array1<f64> {
    records.iter().map(value).collect()
}

/// `records` as a dict of numpy arrays (and the run's summary).
fn records_dict<'py>(
    py: Python<'py>,
    run: &RunResult,
    scenario: &nav_sim::Scenario,
) -> PyResult<Bound<'py, PyDict>> {
    let r = &run.records;
    let dict = PyDict::new(py);
    let set = |key: &str, array: Array1<f64>| dict.set_item(key, array.into_pyarray(py));
    let nan = f64::NAN;
    let step: Array1<i64> = r.iter().map(|s| s.step as i64).collect();
    dict.set_item("step", step.into_pyarray(py))?;
    set("true_x_m", column(r, |s| s.truth.x_m))?;
    set("true_y_m", column(r, |s| s.truth.y_m))?;
    set("true_z_m", column(r, |s| s.truth.z_m))?;
    set("true_yaw_rad", column(r, |s| s.truth.yaw_rad))?;
    set("planned_x_m", column(r, |s| s.planned.x_m))?;
    set("planned_y_m", column(r, |s| s.planned.y_m))?;
    set("planned_z_m", column(r, |s| s.planned.z_m))?;
    set("planned_yaw_rad", column(r, |s| s.planned.yaw_rad))?;
    set("error_x_m", column(r, |s| s.true_offset.dx_m))?;
    set("error_y_m", column(r, |s| s.true_offset.dy_m))?;
    set("error_z_m", column(r, |s| s.true_offset.dz_m))?;
    set("error_yaw_rad", column(r, |s| s.true_offset.dyaw_rad))?;
    let measured = |f: fn(&nav_sim::PoseDelta) -> f64| {
        column(r, move |s| s.measurement.as_ref().map_or(nan, f))
    };
    set("measured_x_m", measured(|m| m.dx_m))?;
    set("measured_y_m", measured(|m| m.dy_m))?;
    set("measured_z_m", measured(|m| m.dz_m))?;
    set("measured_yaw_rad", measured(|m| m.dyaw_rad))?;
    set("estimate_x_m", column(r, |s| s.estimate.dx_m))?;
    set("estimate_y_m", column(r, |s| s.estimate.dy_m))?;
    set("estimate_z_m", column(r, |s| s.estimate.dz_m))?;
    set("estimate_yaw_rad", column(r, |s| s.estimate.dyaw_rad))?;
    let n = r
        .first()
        .map_or(3, |s| (s.covariance.len() as f64).sqrt().round() as usize);
    let sigma = |k: usize| {
        column(r, move |s| {
            s.covariance
                .get(k * n + k)
                .map_or(nan, |v| v.max(0.0).sqrt())
        })
    };
    set("sigma_x_m", sigma(0))?;
    set("sigma_y_m", sigma(1))?;
    set("sigma_z_m", sigma(2))?;
    set("nis", column(r, |s| s.nis.unwrap_or(nan)))?;
    set("nees", column(r, |s| s.nees.unwrap_or(nan)))?;
    set("correction_x_m", column(r, |s| s.correction.dx_m))?;
    set("correction_y_m", column(r, |s| s.correction.dy_m))?;
    set("correction_z_m", column(r, |s| s.correction.dz_m))?;
    set("correction_yaw_rad", column(r, |s| s.correction.dyaw_rad))?;
    set("motion_error_x_m", column(r, |s| s.motion_error.dx_m))?;
    set("motion_error_y_m", column(r, |s| s.motion_error.dy_m))?;
    set("motion_error_z_m", column(r, |s| s.motion_error.dz_m))?;
    set(
        "motion_error_yaw_rad",
        column(r, |s| s.motion_error.dyaw_rad),
    )?;
    let mut covariance = Array3::from_elem((r.len(), n, n), nan);
    let mut affine = Array2::from_elem((r.len(), 6), nan);
    for (k, s) in r.iter().enumerate() {
        for (index, v) in s.covariance.iter().take(n * n).enumerate() {
            covariance[[k, index / n, index % n]] = *v;
        }
        if let Some(fit) = &s.fit {
            for (j, v) in fit.affine.iter().enumerate() {
                affine[[k, j]] = *v;
            }
        }
    }
    dict.set_item("covariance", covariance.into_pyarray(py))?;
    dict.set_item("affine", affine.into_pyarray(py))?;
    let counts = |f: fn(&nav_sim::FitSummary) -> usize| -> Array1<i64> {
        r.iter()
            .map(|s| s.fit.as_ref().map_or(-1, |fit| f(fit) as i64))
            .collect()
    };
    dict.set_item("n_points", counts(|f| f.n_points).into_pyarray(py))?;
    dict.set_item("n_inliers", counts(|f| f.n_inliers).into_pyarray(py))?;
    set("rms", column(r, |s| s.fit.as_ref().map_or(nan, |f| f.rms)))?;
    let numpy = py.import("numpy")?;
    let status: Vec<&str> = r.iter().map(|s| s.status.name()).collect();
    dict.set_item("status", numpy.call_method1("array", (status,))?)?;
    let reason: Vec<String> = r
        .iter()
        .map(|s| match &s.status {
            StepStatus::EstimateFailed { reason } => reason.clone(),
            _ => String::new(),
        })
        .collect();
    dict.set_item("reason", numpy.call_method1("array", (reason,))?)?;
    // the run
    let e = run.final_error;
    dict.set_item(
        "final_error_m",
        PyArray1::from_slice(py, &[e.dx_m, e.dy_m, e.dz_m]),
    )?;
    dict.set_item("run_status", run.status.name())?;
    dict.set_item("iterations_flown", run.iterations_flown)?;
    dict.set_item("n_failed_steps", run.n_failed_steps)?;
    dict.set_item("n_gated_steps", run.n_gated_steps)?;
    dict.set_item("n_reset_steps", run.n_reset_steps)?;
    dict.set_item("seed", scenario.seed)?;
    dict.set_item("name", scenario.name.clone())?;
    Ok(dict)
}

/// Fly a navigation scenario — `nav_sim::navigate` with the scenario's
/// scene and aligner, as `beenav navigate` flies it — and return its
/// per-step records as a dict of numpy arrays.
///
/// `scenario`: a `Scenario`, a dict (`Scenario.paper().to_dict()` edited), a
/// TOML text or a preset name (`"paper"`, `"real"`); None is the paper
/// scenario. `seed` and `iterations` override the scenario's. A scenario
/// over an image map (`map = {kind = "image", path, metres_per_px}`) reads
/// its `path` as `beenav navigate` does, unless `map` gives the image as a
/// 2-D array. `threads` as in `iei` (the same numbers for every value).
///
/// Per step (arrays of length n = steps flown): `step`, `true_{x,y,z}_m`,
/// `planned_*`, `error_*` (true − planned), `measured_*` (NaN when none),
/// `estimate_*` (filtered), `sigma_*` (filter σ), `nis` and `nees` (NaN when none),
/// `correction_*`, `motion_error_*` (and `_yaw_rad` of each), `covariance`
/// (n × 3 × 3), `affine` (n × 6, NaN when none), `n_points`, `n_inliers`
/// (−1 when none), `rms`, `status` ("ok", "estimate_failed", "gated_out",
/// "reset"), `reason`. The run: `final_error_m` (3,), `run_status`
/// ("completed", "left_map"), `iterations_flown`, `n_failed_steps`,
/// `n_gated_steps`, `n_reset_steps`, `seed`, `name`.
#[pyfunction]
#[pyo3(signature = (scenario = None, *, seed = None, iterations = None, map = None, threads = DEFAULT_THREADS))]
pub fn navigate<'py>(
    py: Python<'py>,
    scenario: Option<&Bound<'py, PyAny>>,
    seed: Option<u64>,
    iterations: Option<i64>,
    map: Option<&Bound<'py, PyAny>>,
    threads: i64,
) -> PyResult<Bound<'py, PyDict>> {
    let threads = non_negative("threads", threads)?;
    let mut scenario = match scenario {
        Some(value) => Scenario::from_argument(value)?.inner,
        None => nav_sim::Scenario::paper(),
    };
    if let Some(seed) = seed {
        scenario.seed = seed;
    }
    if let Some(n) = iterations {
        let n = non_negative("iterations", n)?;
        if n == 0 {
            return Err(value_error("iterations", "must be at least 1"));
        }
        scenario.iterations = n;
    }
    scenario.validate().map_err(|e| nav_error(&e))?;
    let image = match (&scenario.map, map) {
        (MapSpec::Image { metres_per_px, .. }, Some(array)) => {
            if scenario.world.is_some() {
                return Err(value_error(
                    "map",
                    "an array map cannot be combined with the scenario's [world]; name both as files",
                ));
            }
            Some((plane_from_py("map", array)?, *metres_per_px))
        }
        (_, Some(_)) => {
            return Err(value_error(
                "map",
                "an array map needs the scenario's map = {kind = \"image\", path = …, metres_per_px = …}",
            ));
        }
        (_, None) => None,
    };
    // PyErr is Send and built lazily: the closure can make it without the GIL
    let run = crate::par::run(py, threads, |par| -> PyResult<RunResult> {
        // the map (and world) the scenario names: procedural, image or GeoTIFF
        let ground = match image {
            Some((plane, metres_per_px)) => Ground::from(Arc::new(
                Map::from_plane(plane, metres_per_px).map_err(|e| value_error("map", e))?,
            )),
            None => scenario.ground(par).map_err(|e| nav_error(&e))?,
        };
        let plan = scenario.plan().map_err(|e| nav_error(&e))?;
        let mut measure = ImageMeasure {
            scene: scenario.scene_over(ground).map_err(|e| nav_error(&e))?,
            aligner: scenario
                .aligner
                .build()
                .map_err(|e| crate::spec::spec_error(&e, &|f| format!("aligner.{f}")))?,
            sampling: scenario.sampling(),
            par,
        };
        nav_sim::navigate(&scenario.loop_config(), &plan, &mut measure)
            .map_err(|e| PyRuntimeError::new_err(format!("navigation: {e}")))
    })??;
    records_dict(py, &run, &scenario)
}
