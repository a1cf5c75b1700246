//! numpy arrays to planes and back, and the command line's image decoding.

use entropy_image::{Plane, check_finite, plane_from_vec};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

/// The dtypes an image may have, for error messages.
const DTYPES: &str = "float32, float64, uint8 or uint16";

/// A `ValueError` whose message starts with the parameter's name.
pub fn value_error(name: &str, message: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(format!("{name}: {message}"))
}

/// `(width, height)` of a `rows × columns` shape as the plane's `u32`s.
fn plane_size(name: &str, shape: &[usize]) -> PyResult<(u32, u32)> {
    let [rows, columns] = shape else {
        return Err(value_error(
            name,
            format!(
                "expected a 2-D array (rows × columns), got {} dimensions, shape {shape:?}",
                shape.len()
            ),
        ));
    };
    if *rows == 0 || *columns == 0 {
        return Err(value_error(
            name,
            format!("the image is empty, shape {shape:?}"),
        ));
    }
    let side = |n: usize| {
        u32::try_from(n).map_err(|_| value_error(name, format!("side {n} is too large")))
    };
    Ok((side(*columns)?, side(*rows)?))
}

/// The samples of a 2-D array in row-major order: a slice copy when the
/// array is C-contiguous, an element walk otherwise (any strides, negative
/// ones included).
fn row_major<T: numpy::Element + Copy>(array: &Bound<'_, PyArray2<T>>) -> PyResult<Vec<T>> {
    let view = array.try_readonly()?;
    // `as_slice` also accepts a Fortran-order array (column-major samples)
    let c_order = array.is_c_contiguous();
    Ok(match view.as_slice() {
        Ok(slice) if c_order => slice.to_vec(),
        _ => view.as_array().iter().copied().collect(),
    })
}

/// A luma buffer of `u8`/`u16` samples as the command line decodes an image
/// of that depth: `image::DynamicImage::to_luma32f` (`v/255`, `v/65535`).
fn normalised<P>(
    name: &str,
    width: u32,
    height: u32,
    data: Vec<P::Subpixel>,
    wrap: fn(image::ImageBuffer<P, Vec<P::Subpixel>>) -> image::DynamicImage,
) -> PyResult<Plane>
where
    P: image::Pixel,
{
    let buffer = image::ImageBuffer::<P, _>::from_raw(width, height, data)
        .ok_or_else(|| value_error(name, "internal error: buffer size"))?;
    Ok(wrap(buffer).to_luma32f())
}

/// A 2-D numpy array (or anything `numpy.asarray` takes) as a plane, with
/// the conversions of the module docs; `name` is the parameter, for errors.
///
/// # Errors
/// `TypeError` for an unsupported dtype, `ValueError` for a shape that is
/// not 2-D or empty and for a non-finite sample (with its pixel).
pub fn plane_from_py(name: &str, object: &Bound<'_, PyAny>) -> PyResult<Plane> {
    let py = object.py();
    let object = if object.cast::<PyUntypedArray>().is_ok() {
        object.clone()
    } else {
        py.import("numpy")?
            .call_method1("asarray", (object,))
            .map_err(|e| PyTypeError::new_err(format!("{name}: not an array: {e}")))?
    };
    let untyped = object.cast::<PyUntypedArray>()?;
    let (width, height) = plane_size(name, untyped.shape())?;
    let plane = if let Ok(array) = object.cast::<PyArray2<f32>>() {
        plane_from_vec(width, height, row_major(array)?).map_err(|e| value_error(name, e))?
    } else if let Ok(array) = object.cast::<PyArray2<f64>>() {
        // as the command line reads a float64 .npy: narrowed, then checked
        let data = row_major(array)?.into_iter().map(|v| v as f32).collect();
        plane_from_vec(width, height, data).map_err(|e| value_error(name, e))?
    } else if let Ok(array) = object.cast::<PyArray2<u8>>() {
        normalised::<image::Luma<u8>>(
            name,
            width,
            height,
            row_major(array)?,
            image::DynamicImage::ImageLuma8,
        )?
    } else if let Ok(array) = object.cast::<PyArray2<u16>>() {
        normalised::<image::Luma<u16>>(
            name,
            width,
            height,
            row_major(array)?,
            image::DynamicImage::ImageLuma16,
        )?
    } else {
        let dtype = untyped.dtype();
        return Err(PyTypeError::new_err(format!(
            "{name}: dtype {} is not supported: use {DTYPES}",
            dtype.str()?
        )));
    };
    check_finite(&plane).map_err(|e| match e {
        entropy_image::EntropyError::NonFinite { x, y } => value_error(
            name,
            format!(
                "value {} at row {y}, column {x} is not a finite float32",
                plane.get_pixel(x, y).0[0]
            ),
        ),
        other => value_error(name, other),
    })?;
    Ok(plane)
}

/// A plane as a `rows × columns` float32 array, moved (not copied) into numpy.
///
/// # Errors
/// None in practice (the plane's buffer always has `width × height` samples).
pub fn plane_to_py(py: Python<'_>, plane: Plane) -> PyResult<Bound<'_, PyArray2<f32>>> {
    let (width, height) = plane.dimensions();
    let array = Array2::from_shape_vec((height as usize, width as usize), plane.into_raw())
        .map_err(|e| PyValueError::new_err(format!("internal error: {e}")))?;
    Ok(array.into_pyarray(py))
}

/// Read an image file as the command line does (`beenav::io::load_luma`):
/// PNG, JPEG, TIFF, BMP, PNM (colour → luma; 8-bit samples `v/255`, 16-bit
/// `v/65535`, float as they are) or a 2-D float32/float64 `.npy`. Returns a
/// float32 array, rows × columns.
///
/// Raises `OSError` when the file cannot be read or decoded.
#[pyfunction]
pub fn load_image<'py>(
    py: Python<'py>,
    path: std::path::PathBuf,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let plane = py
        .detach(|| beenav::io::load_luma(&path))
        .map_err(|e| pyo3::exceptions::PyOSError::new_err(e.to_string()))?;
    plane_to_py(py, plane)
}
