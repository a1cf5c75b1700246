//! Keyword arguments as an [`AlignerSpec`] (through serde, so every key and
//! default is the spec's), Python values as JSON and back.

use motion_model::{AlignerSpec, MotionError};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyList, PyString, PyTuple};
use serde_json::{Map, Value};

/// A Python value (None, bool, int, float, str, list/tuple, dict with str
/// keys, numpy scalars and arrays) as JSON; `name` is the parameter, for
/// errors.
///
/// # Errors
/// `TypeError` for anything else, `ValueError` for a non-finite float.
pub fn to_json(name: &str, value: &Bound<'_, PyAny>) -> PyResult<Value> {
    if value.is_none() {
        return Ok(Value::Null);
    }
    if let Ok(flag) = value.cast::<PyBool>() {
        return Ok(Value::Bool(flag.is_true()));
    }
    if let Ok(text) = value.cast::<PyString>() {
        return Ok(Value::String(text.extract::<String>()?));
    }
    if let Ok(dict) = value.cast::<PyDict>() {
        let mut map = Map::new();
        for (key, item) in dict.iter() {
            let key: String = key
                .extract()
                .map_err(|_| PyTypeError::new_err(format!("{name}: dict keys must be str")))?;
            let inner = format!("{name}.{key}");
            let item = to_json(&inner, &item)?;
            map.insert(key, item);
        }
        return Ok(Value::Object(map));
    }
    if value.cast::<PyList>().is_ok() || value.cast::<PyTuple>().is_ok() {
        let items: PyResult<Vec<Value>> = value
            .try_iter()?
            .map(|item| to_json(name, &item?))
            .collect();
        return Ok(Value::Array(items?));
    }
    if value.cast::<numpy::PyUntypedArray>().is_ok() {
        return to_json(name, &value.call_method0("tolist")?);
    }
    if value.cast::<PyFloat>().is_err() {
        // ints, numpy integers (anything with __index__)
        if let Ok(n) = value.extract::<i64>() {
            return Ok(Value::from(n));
        }
        if let Ok(n) = value.extract::<u64>() {
            return Ok(Value::from(n));
        }
    }
    if let Ok(x) = value.extract::<f64>() {
        return serde_json::Number::from_f64(x)
            .map(Value::Number)
            .ok_or_else(|| PyValueError::new_err(format!("{name}: {x} is not a finite number")));
    }
    Err(PyTypeError::new_err(format!(
        "{name}: a {} cannot be a parameter value (use None, bool, int, float, str, list or dict)",
        value.get_type().name()?
    )))
}

/// JSON as plain Python values (dict, list, str, int, float, bool, None).
///
/// # Errors
/// None in practice.
pub fn from_json<'py>(py: Python<'py>, value: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match value {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => {
            if let Some(i) = n.as_i64() {
                i.into_pyobject(py)?.into_any()
            } else if let Some(u) = n.as_u64() {
                u.into_pyobject(py)?.into_any()
            } else {
                n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any()
            }
        }
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Array(items) => {
            let list = PyList::empty(py);
            for item in items {
                list.append(from_json(py, item)?)?;
            }
            list.into_any()
        }
        Value::Object(map) => {
            let dict = PyDict::new(py);
            for (key, item) in map {
                dict.set_item(key, from_json(py, item)?)?;
            }
            dict.into_any()
        }
    })
}

/// `patch` written over `base`: objects key by key (recursively), anything
/// else replaced. A sub-table given in part keeps the other keys.
fn merge(base: &mut Value, patch: Value) {
    match (base, patch) {
        (Value::Object(base), Value::Object(patch)) => {
            for (key, value) in patch {
                match base.get_mut(&key) {
                    Some(slot) => merge(slot, value),
                    None => {
                        base.insert(key, value);
                    }
                }
            }
        }
        (slot, value) => *slot = value,
    }
}

/// A named preset of the spec: `"default"` ([`AlignerSpec::default`], the
/// real-imagery aligner) or `"paper"` ([`AlignerSpec::paper`]).
///
/// # Errors
/// `ValueError` for another name.
pub fn preset(name: &str) -> PyResult<AlignerSpec> {
    match name {
        "default" => Ok(AlignerSpec::default()),
        "paper" => Ok(AlignerSpec::paper()),
        other => Err(PyValueError::new_err(format!(
            "preset: unknown preset {other:?} (known: \"default\", \"paper\")"
        ))),
    }
}

fn spec_json(spec: &AlignerSpec) -> PyResult<Value> {
    serde_json::to_value(spec)
        .map_err(|e| PyValueError::new_err(format!("internal error: the spec as JSON: {e}")))
}

fn spec_from_json(value: Value) -> Result<AlignerSpec, serde_json::Error> {
    serde_json::from_value(value)
}

/// `base` with the keyword arguments `kwargs` written over it, each a spec
/// key (`transform="cei"`, `ecc={"max_iterations": 50}`, `entropy_block=
/// {"size": [7, 7], "stride": [1, 1]}`), then validated.
///
/// # Errors
/// `ValueError` naming an unknown key, a value of the wrong type or out of
/// range (the field as the spec names it: `ecc.max_iterations`).
pub fn spec_with(base: &AlignerSpec, kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<AlignerSpec> {
    let Some(kwargs) = kwargs.filter(|k| !k.is_empty()) else {
        validate(base, &|field| field.to_owned())?;
        return Ok(*base);
    };
    let mut value = spec_json(base)?;
    for (key, item) in kwargs.iter() {
        let key: String = key.extract()?;
        let known = value.as_object().is_some_and(|m| m.contains_key(&key));
        if !known {
            let keys: Vec<String> = value
                .as_object()
                .map(|m| m.keys().cloned().collect())
                .unwrap_or_default();
            return Err(PyValueError::new_err(format!(
                "unknown parameter {key:?}: not an aligner spec key (known: {})",
                keys.join(", ")
            )));
        }
        let patch = to_json(&key, &item)?;
        let mut next = value.clone();
        if let Some(map) = next.as_object_mut() {
            let slot = map.entry(key.clone()).or_insert(Value::Null);
            merge(slot, patch);
        }
        // deserialize now, so that a wrong value is named by its key
        spec_from_json(next.clone())
            .map_err(|e| PyValueError::new_err(format!("invalid {key}: {e}")))?;
        value = next;
    }
    let spec = spec_from_json(value)
        .map_err(|e| PyValueError::new_err(format!("invalid aligner spec: {e}")))?;
    validate(&spec, &|field| field.to_owned())?;
    Ok(spec)
}

/// [`AlignerSpec::validate`] as a `ValueError` naming the parameter
/// (`rename` turns a spec field into the Python name).
///
/// # Errors
/// The first bad field.
pub fn validate(spec: &AlignerSpec, rename: &dyn Fn(&str) -> String) -> PyResult<()> {
    spec.validate().map_err(|e| spec_error(&e, rename))
}

/// A motion-model error of a spec as a `ValueError` naming the parameter.
pub fn spec_error(error: &MotionError, rename: &dyn Fn(&str) -> String) -> PyErr {
    match error {
        MotionError::InvalidSpec { field, value, why } => {
            PyValueError::new_err(format!("invalid {} = {value}: {why}", rename(field)))
        }
        other => PyValueError::new_err(other.to_string()),
    }
}

/// The aligner spec of a preset as a dict: every key `align` (and a
/// scenario's `[aligner]` table) takes, with the library's default.
///
/// `preset` is `"default"` (`AlignerSpec::default()`: gradient plane, ECC,
/// global stage, the orientation channels as the fallback) or `"paper"` (`AlignerSpec::paper()`: CEI, direct
/// estimator).
#[pyfunction]
#[pyo3(signature = (preset = "default"))]
pub fn spec_defaults<'py>(py: Python<'py>, preset: &str) -> PyResult<Bound<'py, PyAny>> {
    from_json(py, &spec_json(&self::preset(preset)?)?)
}
