//! The variants `reproduce` flies — how the carrier measures its offset —
//! and the scenario of run `r` of each.
//!
//! Seeds: run `r` of every variant flies the paper scenario with carrier and
//! noise seed `2015 + r` over the procedural map of seed `1 + r`; run 0 is
//! therefore the paper scenario on its default seeds.

use nav_sim::{
    AlignerSpec, EntropyModelKind, EstimatorKind, MapSpec, Pose, Scenario, TrackerConfig,
    TransformKind,
};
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
    /// Flown over real tiles (map from one tile, the live camera's world
    /// from another) instead of the procedural map.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub real: Option<RealPair>,
}

impl Variant {
    /// A real pair's `default` method (the navigation preset's aligner).
    pub fn is_real_default(&self) -> bool {
        self.real.is_some() && self.name.ends_with("-default")
    }
}

/// A real-imagery flight: the map is one Landsat tile of `fixtures/landsat`,
/// the world the live camera sees another on the same grid (another band,
/// sensor or year), with a camera small enough for the tile.
#[derive(Clone, Debug, Serialize)]
pub struct RealPair {
    /// Short name (the variant is `real-<pair>-<method>`).
    pub pair: &'static str,
    /// A few characters for figure labels.
    pub label: &'static str,
    /// What differs between map and world.
    pub difference: &'static str,
    /// Map file under `fixtures/landsat/`, and its band (from 1).
    pub map: &'static str,
    pub map_band: u16,
    /// World file under `fixtures/landsat/`, and its band.
    pub world: &'static str,
    pub world_band: u16,
    /// Camera side (px) and metres per pixel at the reference altitude.
    pub camera_px: u32,
    pub camera_gsd_m: f64,
    /// Planned start (x, y) in the map frame, metres; the true start is the
    /// paper's offset (+56, −56, −140) m from it.
    pub planned_start_m: [f64; 2],
}

/// The real pairs, on the tiles copied into `fixtures/landsat` (see its
/// README for their origin and credit).
pub fn real_pairs() -> Vec<RealPair> {
    vec![
        RealPair {
            pair: "olinda-nir-red",
            label: "olinda",
            difference: "Landsat 7 ETM+ Olinda: map near-infrared (band 4), world red (band 3) — one scene, local contrast inversions",
            map: "olinda-l7-etm/L7_ETMs.tif",
            map_band: 4,
            world: "olinda-l7-etm/L7_ETMs.tif",
            world_band: 3,
            camera_px: 48,
            camera_gsd_m: 30.0,
            planned_start_m: [4000.0, 5000.0],
        },
        RealPair {
            pair: "l7-2001-l8-2013",
            label: "L7→L8",
            difference: "red band: map Landsat 7 ETM+ 2001-07-30 (B3), world Landsat 8 OLI 2013-07-07 (B4) — two sensors, 12 years",
            map: "l7-2001-l8-2013/LE07_L1TP_195025_20010730_20170204_01_T1_B3.TIF",
            map_band: 1,
            world: "l7-2001-l8-2013/LC08_L1TP_195025_20130707_20170503_01_T1_B4.TIF",
            world_band: 1,
            camera_px: 32,
            camera_gsd_m: 15.0,
            planned_start_m: [450.0, 450.0],
        },
        RealPair {
            pair: "l5-2000-2010",
            label: "L5 00→10",
            difference: "red band: map Landsat 5 TM 2000-03-09, world Landsat 5 TM 2010-12-18 — one sensor, 10 years, dry vs wet season",
            map: "l5-2000-2010/LT05_L1TP_167055_20000309_20161214_01_T1_B3.TIF",
            map_band: 1,
            world: "l5-2000-2010/LT51670552010352MLK00_B3.tif",
            world_band: 1,
            camera_px: 48,
            camera_gsd_m: 30.0,
            planned_start_m: [1500.0, 1500.0],
        },
        RealPair {
            pair: "l5-same",
            label: "L5 same",
            difference: "control: map and world both Landsat 5 TM 2000-03-09 red — the tile and camera without any sensor or date change",
            map: "l5-2000-2010/LT05_L1TP_167055_20000309_20161214_01_T1_B3.TIF",
            map_band: 1,
            world: "l5-2000-2010/LT05_L1TP_167055_20000309_20161214_01_T1_B3.TIF",
            world_band: 1,
            camera_px: 48,
            camera_gsd_m: 30.0,
            planned_start_m: [1500.0, 1500.0],
        },
    ]
}

/// The environment variable that sets the ECC plane of the real variants'
/// `default` method (`transform`, the navigation preset's, when unset): the
/// experiment behind `nav_sim::Scenario::real`'s choice, e.g.
/// `BEENAV_REPRODUCE_REAL_ECC_PLANE=orientation_fallback cargo xtask
/// reproduce`. The spec written into `results.json` says which plane flew.
pub const REAL_ECC_PLANE_VAR: &str = "BEENAV_REPRODUCE_REAL_ECC_PLANE";

/// The plane [`REAL_ECC_PLANE_VAR`] names (`None` when unset).
///
/// # Errors
/// A value that is not `transform`, `orientation` nor
/// `orientation_fallback`.
pub fn real_ecc_plane() -> Result<Option<motion_model::EccPlane>, String> {
    use motion_model::EccPlane;
    let Some(value) = std::env::var_os(REAL_ECC_PLANE_VAR) else {
        return Ok(None);
    };
    match value.to_str() {
        Some("transform") => Ok(Some(EccPlane::Transform)),
        Some("orientation") => Ok(Some(EccPlane::Orientation)),
        Some("orientation_fallback") => Ok(Some(EccPlane::OrientationFallback)),
        _ => Err(format!(
            "{REAL_ECC_PLANE_VAR}={value:?}: expected transform, orientation or orientation_fallback"
        )),
    }
}

/// The methods compared on every real pair.
fn real_methods() -> Vec<(&'static str, &'static str, AlignerSpec)> {
    let mut real = nav_sim::Scenario::real().aligner;
    // checked by `reproduce::run` before any variant is built
    if let Ok(Some(plane)) = real_ecc_plane() {
        real.ecc_plane = plane;
    }
    let paper = AlignerSpec::paper();
    vec![
        ("cei", "CEI + direct (the paper's method)", paper),
        (
            "iei",
            "IEI + direct",
            AlignerSpec {
                transform: TransformKind::Iei,
                ..paper
            },
        ),
        (
            "identity",
            "raw intensities + direct",
            AlignerSpec {
                transform: TransformKind::Identity,
                ..paper
            },
        ),
        (
            "default",
            "the real-imagery default: gradient-magnitude plane + global init + ECC",
            real,
        ),
    ]
}

/// The real-imagery variants: every pair × every method.
pub fn real_variants() -> Vec<Variant> {
    let mut out = Vec::new();
    for pair in real_pairs() {
        for (method, what, aligner) in real_methods() {
            out.push(Variant {
                name: format!("real-{}-{method}", pair.pair),
                group: "real",
                description: format!("{what}; {}", pair.difference),
                aligner,
                photometric: false,
                real: Some(pair.clone()),
            });
        }
    }
    out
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
        real: None,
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
    .into_iter()
    .chain(real_variants())
    .collect()
}

/// Where the fixtures are (the tiles the real variants fly over).
fn landsat_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/landsat")
}

/// The scenario of run `r` of `variant`.
pub(super) fn scenario(variant: &Variant, r: usize) -> Scenario {
    if let Some(pair) = &variant.real {
        return real_scenario(variant, pair, r);
    }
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

/// The scenario of run `r` of a real variant: the paper's flight (plan,
/// carrier, offsets, 75 steps) scaled to the tile, the map and world from
/// the fixtures, and the filter fed by the estimate's covariance with
/// unreliable estimates flown on prediction (`TrackerConfig::real`) — the
/// same filter for every method, so the methods differ only in the aligner.
fn real_scenario(variant: &Variant, pair: &RealPair, r: usize) -> Scenario {
    let mut s = Scenario::tile();
    s.name = format!("{}#{r}", variant.name);
    s.seed = SCENARIO_SEED + r as u64;
    let [x, y] = pair.planned_start_m;
    s.planned_start = Pose::new(x, y, 2000.0);
    s.start = Pose::new(x + 56.0, y - 56.0, 1860.0);
    s.camera.image_size_px = pair.camera_px;
    s.camera.metres_per_px_at = pair.camera_gsd_m;
    let file = |name: &str, band: u16| MapSpec::GeoTiff {
        path: landsat_dir().join(name).to_string_lossy().into_owned(),
        band,
        metres_per_px: None,
    };
    s.map = file(pair.map, pair.map_band);
    s.world = Some(file(pair.world, pair.world_band));
    s.tracker = TrackerConfig::real();
    s.aligner = variant.aligner;
    s
}
