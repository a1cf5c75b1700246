//! The variants `reproduce` flies — how the carrier measures its offset —
//! and the scenario of run `r` of each.
//!
//! Seeds: run `r` of every variant flies the paper scenario with carrier and
//! noise seed `2015 + r` over the procedural map of seed `1 + r`; run 0 is
//! therefore the paper scenario on its default seeds.

use nav_sim::{AlignerSpec, EntropyModelKind, EstimatorKind, Scenario, TransformKind};
use serde::Serialize;

/// Seeds of run `r`.
const SCENARIO_SEED: u64 = 2015;
const MAP_SEED: u64 = 1;

/// One variant: how the carrier measures its offset.
#[derive(Clone, Debug, Serialize)]
pub struct Variant {
    pub name: String,
    /// Which question it answers: `main`, `model`, `estimator`, `photometric`.
    pub group: &'static str,
    pub description: String,
    pub aligner: AlignerSpec,
    /// Live image differs in gain/offset/gamma from the reference.
    pub photometric: bool,
}

/// Gain, offset, gamma of the photometric ablation's live camera.
pub(super) const PHOTOMETRIC: (f64, f64, f64) = (0.8, 0.05, 1.3);

fn variant(
    name: &str,
    group: &'static str,
    description: &str,
    aligner: AlignerSpec,
    photometric: bool,
) -> Variant {
    Variant {
        name: name.to_string(),
        group,
        description: description.to_string(),
        aligner,
        photometric,
    }
}

/// Every variant, main ones first.
pub fn variants() -> Vec<Variant> {
    // pinned to the paper method (AlignerSpec::default is the real-imagery one)
    let best = AlignerSpec::paper();
    let with = |transform, estimator, entropy_model| AlignerSpec {
        transform,
        estimator,
        entropy_model,
        ..best
    };
    let histogram = EntropyModelKind::Histogram;
    let proportional = EntropyModelKind::Proportional;
    use EstimatorKind::*;
    use TransformKind::*;
    vec![
        variant(
            "cei",
            "main",
            "CEI, proportional model, direct estimator (the project's default)",
            with(Cei, best.estimator, proportional),
            false,
        ),
        variant(
            "iei",
            "main",
            "IEI, proportional model, direct estimator",
            with(Iei, best.estimator, proportional),
            false,
        ),
        variant(
            "identity",
            "main",
            "raw intensities, direct estimator (control)",
            with(Identity, best.estimator, proportional),
            false,
        ),
        variant(
            "cei-no-floor",
            "model",
            "CEI without the contrast floor (the paper's CEI exactly)",
            AlignerSpec {
                contrast_floor: 0.0,
                ..with(Cei, best.estimator, proportional)
            },
            false,
        ),
        variant(
            "cei-histogram",
            "model",
            "CEI, histogram probability model (32 bins)",
            with(Cei, best.estimator, histogram),
            false,
        ),
        variant(
            "iei-histogram",
            "model",
            "IEI, histogram probability model (32 bins)",
            with(Iei, best.estimator, histogram),
            false,
        ),
        variant(
            "cei-paper-lk",
            "estimator",
            "CEI, the paper's single-step Lucas–Kanade + affine fit",
            with(Cei, PaperLk, proportional),
            false,
        ),
        variant(
            "iei-paper-lk",
            "estimator",
            "IEI, the paper's single-step Lucas–Kanade + affine fit",
            with(Iei, PaperLk, proportional),
            false,
        ),
        variant(
            "cei-pyramid-lk",
            "estimator",
            "CEI, pyramidal Lucas–Kanade + affine fit",
            with(Cei, PyramidLk, proportional),
            false,
        ),
        variant(
            "cei-photometric",
            "photometric",
            "CEI, live gain 0.8, offset +0.05, gamma 1.3",
            with(Cei, best.estimator, proportional),
            true,
        ),
        variant(
            "iei-photometric",
            "photometric",
            "IEI, live gain 0.8, offset +0.05, gamma 1.3",
            with(Iei, best.estimator, proportional),
            true,
        ),
        variant(
            "identity-photometric",
            "photometric",
            "raw intensities, live gain 0.8, offset +0.05, gamma 1.3",
            with(Identity, best.estimator, proportional),
            true,
        ),
    ]
}

/// The scenario of run `r` of `variant`.
pub(super) fn scenario(variant: &Variant, r: usize) -> Scenario {
    let mut s = Scenario::paper();
    s.name = format!("{}#{r}", variant.name);
    s.seed = SCENARIO_SEED + r as u64;
    if let nav_sim::MapSpec::Procedural { seed, .. } = &mut s.map {
        *seed = MAP_SEED + r as u64;
    }
    s.aligner = variant.aligner;
    if variant.photometric {
        s.appearance.gain = PHOTOMETRIC.0;
        s.appearance.offset = PHOTOMETRIC.1;
        s.appearance.gamma = PHOTOMETRIC.2;
    }
    s
}
