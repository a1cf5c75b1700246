//! Flow-based estimators for the evaluation: pyramidal Lucas–Kanade (and the
//! paper's single step), then the affine fit with the automatic threshold.

use entropy_flow::LucasKanade;
use entropy_image::PlaneTransform;
use motion_model::{
    AffineFit, Aligner, FlowFitAligner, FlowThenFit, RetransformAligner, RetransformConfig,
};

/// Flow-then-fit aligners for `transform`.
pub fn methods<T: PlaneTransform + Clone + 'static>(
    transform: T,
) -> Vec<(String, Box<dyn Aligner>)> {
    let name = transform.name();
    let pyramid = FlowThenFit {
        flow: LucasKanade::default(),
        fit: AffineFit::paper_defaults(),
    };
    vec![
        (
            format!("{name} / paper LK + fit"),
            Box::new(FlowFitAligner {
                transform: transform.clone(),
                flow: LucasKanade::paper(),
                fit: AffineFit::paper_defaults(),
            }),
        ),
        (
            format!("{name} / pyramid LK + fit"),
            Box::new(FlowFitAligner {
                transform: transform.clone(),
                flow: LucasKanade::default(),
                fit: AffineFit::paper_defaults(),
            }),
        ),
        (
            format!("{name} / retransform(pyramid LK + fit)"),
            Box::new(RetransformAligner {
                transform,
                initial: pyramid.clone(),
                residual: pyramid,
                config: RetransformConfig::defaults(),
            }),
        ),
    ]
}
