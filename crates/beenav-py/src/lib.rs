//! `beenav-py`: the Python package `beenav`, a thin front end over the
//! workspace's crates, like the `beenav` command line — numpy arrays in,
//! numpy arrays out, no algorithm of its own.
//!
//! The extension module is `beenav._beenav`; the package (`python/beenav`)
//! re-exports it with its type stubs. Build it with maturin (`maturin
//! develop --release` in a virtual environment, or `pip install
//! ./crates/beenav-py`); `scripts/test.sh` builds it into `target/py-venv`
//! and runs the pytest suite.
//!
//! | Python | Rust |
//! |---|---|
//! | `iei`, `cei`, `transform` | `motion_model::AlignerSpec::transform` → `entropy_image::PlaneTransform::apply` |
//! | `align` | `AlignerSpec::build` → `motion_model::Aligner::align_from`, `motion_model::pose_offset_with_covariance` |
//! | `navigate`, `Scenario` | `nav_sim::Scenario`, `nav_sim::ImageMeasure`, `nav_sim::navigate` |
//! | `load_image` | `beenav::io::load_luma` (the command line's decoding) |
//! | `threads=` | `entropy_image::Par` (1 → `Seq`, 0 → `Rayon(0)` on the global pool, n → `Rayon(n)` on a pool of n threads) |
//!
//! Parameters are the [`motion_model::AlignerSpec`] keys with the spec's
//! defaults (one spec, not a parallel one): keyword arguments become spec
//! fields through serde, an unknown keyword is a `ValueError` naming it,
//! and `AlignerSpec::validate` names a bad value. The GIL is released while
//! the Rust code runs.
//!
//! Inputs: a 2-D `float32` array is taken as it is (one copy into the
//! plane the library owns, `memcpy` when C-contiguous), `float64` is
//! narrowed to `float32` (as the command line reads a float64 `.npy`),
//! `uint8` and `uint16` are mapped to [0, 1] by `v/255` and `v/65535` (as the
//! command line decodes 8- and 16-bit images); other dtypes are a
//! `TypeError`. Outputs are moved into numpy without a copy.

mod align;
mod array;
mod entropy;
mod nav;
mod par;
mod spec;

use pyo3::prelude::*;

pyo3::create_exception!(
    _beenav,
    AlignmentError,
    pyo3::exceptions::PyRuntimeError,
    "An alignment that produced no usable estimate: an estimator failure (too \
     few points, a singular system, textureless planes), or with `strict=True` \
     an estimate whose status is unreliable (then `.result` holds it)."
);

/// The extension module `beenav._beenav`.
#[pymodule]
fn _beenav(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("AlignmentError", m.py().get_type::<AlignmentError>())?;
    m.add_function(wrap_pyfunction!(entropy::iei, m)?)?;
    m.add_function(wrap_pyfunction!(entropy::cei, m)?)?;
    m.add_function(wrap_pyfunction!(entropy::transform, m)?)?;
    m.add_function(wrap_pyfunction!(align::align, m)?)?;
    m.add_function(wrap_pyfunction!(spec::spec_defaults, m)?)?;
    m.add_function(wrap_pyfunction!(nav::navigate, m)?)?;
    m.add_function(wrap_pyfunction!(array::load_image, m)?)?;
    m.add_class::<align::AlignResult>()?;
    m.add_class::<nav::Scenario>()?;
    Ok(())
}
