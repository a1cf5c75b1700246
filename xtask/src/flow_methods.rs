//! The estimators of the evaluation, for one transform: the direct
//! estimator, the flow-based ones (the paper's single Lucas–Kanade step and
//! the pyramid, then the affine fit with the automatic threshold) and the
//! re-transforming loop around the direct estimator and around the pyramid,
//! each an `AlignerSpec` with the library defaults.

use motion_model::{Aligner, AlignerSpec, EstimatorKind, ModelKind, TransformKind};

/// A method's name and its aligner.
pub type Method = (String, Box<dyn Aligner>);

/// Every estimator on `transform`.
pub fn methods(transform: TransformKind) -> Result<Vec<Method>, String> {
    let name = format!("{transform:?}").to_lowercase();
    let spec = |estimator, inner_estimator| AlignerSpec {
        transform,
        estimator,
        inner_estimator,
        ..AlignerSpec::paper()
    };
    use EstimatorKind::{Direct, PaperLk, PyramidLk, Retransform};
    [
        ("direct", spec(Direct, Direct)),
        ("retransform(direct)", spec(Retransform, Direct)),
        ("paper LK + fit", spec(PaperLk, Direct)),
        ("pyramid LK + fit", spec(PyramidLk, Direct)),
        (
            "pyramid LK + similarity fit",
            AlignerSpec {
                motion_model: ModelKind::Similarity,
                ..spec(PyramidLk, Direct)
            },
        ),
        (
            "retransform(pyramid LK + fit)",
            spec(Retransform, PyramidLk),
        ),
    ]
    .into_iter()
    .map(|(method, spec)| {
        let aligner = spec.build().map_err(|e| e.to_string())?;
        Ok((format!("{name} / {method}"), aligner))
    })
    .collect()
}
