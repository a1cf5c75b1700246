//! `iei`, `cei`, `transform`: a plane transform of one image, built from the
//! aligner spec exactly as `beenav entropy` builds it.

use entropy_image::Block;
use motion_model::{AlignerSpec, EntropyModelKind, TransformKind};
use numpy::PyArray2;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::array::{plane_from_py, plane_to_py, value_error};
use crate::spec::{spec_error, spec_with, validate};

/// `threads=` when not given: sequential, `Par::default()`.
pub const DEFAULT_THREADS: i64 = 1;

/// A block side or stride: `n` (square) or `(columns, rows)`.
pub struct Side([usize; 2]);

/// A non-negative integer argument; `name` for the error.
pub fn count(name: &str, value: &Bound<'_, PyAny>) -> PyResult<usize> {
    let n: i64 = value
        .extract()
        .map_err(|_| value_error(name, format!("expected an int, got {value}")))?;
    non_negative(name, n)
}

impl Side {
    /// `n` or `(columns, rows)`.
    fn parse(name: &str, value: &Bound<'_, PyAny>) -> PyResult<Self> {
        if let Ok((w, h)) = value.extract::<(Bound<'_, PyAny>, Bound<'_, PyAny>)>() {
            return Ok(Self([count(name, &w)?, count(name, &h)?]));
        }
        let n = count(name, value).map_err(|_| {
            value_error(
                name,
                format!("expected an int or (columns, rows), got {value}"),
            )
        })?;
        Ok(Self([n, n]))
    }

    fn pair(&self) -> [usize; 2] {
        self.0
    }
}

/// An optional [`Side`] argument.
fn side(name: &str, value: Option<&Bound<'_, PyAny>>) -> PyResult<Option<Side>> {
    value.map(|v| Side::parse(name, v)).transpose()
}

/// An int argument that must not be negative.
pub fn non_negative(name: &str, n: i64) -> PyResult<usize> {
    usize::try_from(n).map_err(|_| value_error(name, format!("{n} is negative")))
}

/// The spec field an `iei`/`cei` keyword sets, as the keyword.
fn keyword(field: &str) -> String {
    match field {
        "entropy_block.size" => "block",
        "entropy_block.stride" => "stride",
        "contrast_block.size" => "contrast_block",
        "contrast_block.stride" => "contrast_stride",
        other => other,
    }
    .to_owned()
}

/// A block of the spec with the given side and stride (`None` keeps it).
fn block(mut base: Block, size: Option<&Side>, stride: Option<&Side>) -> Block {
    if let Some(size) = size {
        base.size = size.pair();
    }
    if let Some(stride) = stride {
        base.stride = stride.pair();
    }
    base
}

/// `proportional` or `histogram`.
fn entropy_model(name: &str) -> PyResult<EntropyModelKind> {
    serde_json::from_value(serde_json::Value::String(name.to_owned())).map_err(|_| {
        value_error(
            "entropy_model",
            format!("unknown model {name:?} (known: \"proportional\", \"histogram\")"),
        )
    })
}

/// The entropy-image parameters shared by `iei` and `cei`.
struct EntropyArgs<'a> {
    block: Option<&'a Side>,
    stride: Option<&'a Side>,
    threshold: Option<f32>,
    entropy_model: Option<&'a str>,
    histogram_bins: Option<usize>,
}

impl EntropyArgs<'_> {
    fn apply(&self, spec: &mut AlignerSpec) -> PyResult<()> {
        spec.entropy_block = block(spec.entropy_block, self.block, self.stride);
        if let Some(t) = self.threshold {
            spec.threshold = t;
        }
        if let Some(model) = self.entropy_model {
            spec.entropy_model = entropy_model(model)?;
        }
        if let Some(bins) = self.histogram_bins {
            spec.histogram_bins = bins;
        }
        Ok(())
    }
}

/// Apply the transform of `spec` to `image` (the GIL released).
fn apply<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    spec: &AlignerSpec,
    threads: usize,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let transform = spec
        .transform()
        .map_err(|e| spec_error(&e, &|f| keyword(f)))?;
    let plane = plane_from_py("image", image)?;
    let mapped = crate::par::run(py, threads, |par| transform.apply(&plane, par))?
        .map_err(|e| value_error("image", format!("{}: {e}", transform.name())))?;
    plane_to_py(py, mapped.plane)
}

/// The intensity entropy image (IEI) of a 2-D image: the normalised block
/// entropy of the intensities, values in [0, 1], shape `(rows − block_h)/sy
/// + 1` × `(columns − block_w)/sx + 1` ("valid" blocks; output pixel (0, 0)
/// sits at source pixel ((block_w − 1)/2, (block_h − 1)/2)).
///
/// Every parameter left as None takes the library's default
/// (`AlignerSpec::default()`, i.e. `entropy_image::IeiConfig::paper()`):
/// block 9, stride 1, threshold 0.1, entropy_model "proportional",
/// histogram_bins 32 (histogram model only). `block` and `stride` are an
/// int or `(columns, rows)`. `threads`: 1 sequential, 0 all cores, n a pool
/// of n threads (the same numbers for every value).
///
/// Raises `ValueError` naming the bad parameter, `TypeError` for an
/// unsupported dtype.
#[pyfunction]
#[pyo3(signature = (image, *, block = None, stride = None, threshold = None, entropy_model = None, histogram_bins = None, threads = DEFAULT_THREADS))]
#[allow(clippy::too_many_arguments)]
pub fn iei<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    block: Option<&Bound<'py, PyAny>>,
    stride: Option<&Bound<'py, PyAny>>,
    threshold: Option<f32>,
    entropy_model: Option<&str>,
    histogram_bins: Option<i64>,
    threads: i64,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let (block, stride) = (side("block", block)?, side("stride", stride)?);
    let histogram_bins = histogram_bins
        .map(|n| non_negative("histogram_bins", n))
        .transpose()?;
    let threads = non_negative("threads", threads)?;
    let mut spec = AlignerSpec {
        transform: TransformKind::Iei,
        ..AlignerSpec::default()
    };
    EntropyArgs {
        block: block.as_ref(),
        stride: stride.as_ref(),
        threshold,
        entropy_model,
        histogram_bins,
    }
    .apply(&mut spec)?;
    validate(&spec, &keyword)?;
    apply(py, image, &spec, threads)
}

/// The contrast entropy image (CEI) of a 2-D image: the local standard
/// deviation over `contrast_block` (paper eq. 3), then the normalised block
/// entropy of that over `block`, values in [0, 1].
///
/// Every parameter left as None takes the library's default
/// (`AlignerSpec::default()`, i.e. `entropy_image::CeiConfig::paper()`):
/// contrast_block 5, contrast_stride 1, block 9, stride 1, threshold 0.1,
/// contrast_floor 0.15 (a fraction of the image's half-range; 0 is the
/// paper's CEI), entropy_model "proportional", histogram_bins 32. Sides
/// and strides are an int or `(columns, rows)`; `threads` as in `iei`.
///
/// Raises `ValueError` naming the bad parameter, `TypeError` for an
/// unsupported dtype.
#[pyfunction]
#[pyo3(signature = (image, *, block = None, stride = None, contrast_block = None, contrast_stride = None, threshold = None, contrast_floor = None, entropy_model = None, histogram_bins = None, threads = DEFAULT_THREADS))]
#[allow(clippy::too_many_arguments)]
pub fn cei<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    block: Option<&Bound<'py, PyAny>>,
    stride: Option<&Bound<'py, PyAny>>,
    contrast_block: Option<&Bound<'py, PyAny>>,
    contrast_stride: Option<&Bound<'py, PyAny>>,
    threshold: Option<f32>,
    contrast_floor: Option<f32>,
    entropy_model: Option<&str>,
    histogram_bins: Option<i64>,
    threads: i64,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let (block, stride) = (side("block", block)?, side("stride", stride)?);
    let contrast_block = side("contrast_block", contrast_block)?;
    let contrast_stride = side("contrast_stride", contrast_stride)?;
    let histogram_bins = histogram_bins
        .map(|n| non_negative("histogram_bins", n))
        .transpose()?;
    let threads = non_negative("threads", threads)?;
    let mut spec = AlignerSpec {
        transform: TransformKind::Cei,
        ..AlignerSpec::default()
    };
    EntropyArgs {
        block: block.as_ref(),
        stride: stride.as_ref(),
        threshold,
        entropy_model,
        histogram_bins,
    }
    .apply(&mut spec)?;
    spec.contrast_block = self::block(
        spec.contrast_block,
        contrast_block.as_ref(),
        contrast_stride.as_ref(),
    );
    if let Some(floor) = contrast_floor {
        spec.contrast_floor = floor;
    }
    validate(&spec, &keyword)?;
    apply(py, image, &spec, threads)
}

/// The plane any aligner spec's `transform` computes from an image —
/// `"identity"`, `"iei"`, `"cei"` or `"gradient"` (the normalised gradient
/// magnitude, `gradient_radius`) — with the spec's keys as keyword
/// arguments (`entropy_block={"size": [7, 7], "stride": [1, 1]}`, …; see
/// `spec_defaults()`). This is the plane `align` compares.
///
/// Raises `ValueError` naming an unknown or bad parameter.
#[pyfunction]
#[pyo3(signature = (image, kind = None, *, threads = DEFAULT_THREADS, **spec))]
pub fn transform<'py>(
    py: Python<'py>,
    image: &Bound<'py, PyAny>,
    kind: Option<&str>,
    threads: i64,
    spec: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let threads = non_negative("threads", threads)?;
    let mut base = AlignerSpec::default();
    if let Some(kind) = kind {
        base.transform = serde_json::from_value(serde_json::Value::String(kind.to_owned()))
            .map_err(|_| {
                value_error(
                    "kind",
                    format!(
                        "unknown transform {kind:?} (known: \"identity\", \"iei\", \"cei\", \"gradient\")"
                    ),
                )
            })?;
    }
    let spec = spec_with(&base, spec)?;
    apply(py, image, &spec, threads)
}
