//! `cargo xtask align-eval`: the accuracy and speed of every transform ×
//! estimator on rendered 256² nadir pairs with known offsets (issue 3).
//!
//! Pairs: procedural paper-scale maps (one per `--maps`, seeded), a
//! reference at 2000 m at a random place away from the edges, a live image
//! shifted by `(dx, dy)` reference pixels, each uniform in ±20, and zoomed by
//! `s` uniform in [0.93, 1.08] (z_live = z_ref / s, nav-scene's pair recipe),
//! both with Gaussian sensor noise σ = 0.01 (independent seeds). The
//! *photometric* set adds to the live image a gain in [0.7, 1.3], an offset in
//! [−0.1, 0.1] and a gamma in [0.7, 1.5]. Truth: `a1 = a5 = s − 1`,
//! `(a3, a6) = (dx, dy)`, `a2 = a4 = 0`.
//!
//! With `--source texture` the pairs are analytic textures instead, exact
//! to the last bit (see `texture_pairs`); the table then says `texture`.
//!
//! Errors: translation error `|t̂ − t|` (px, Euclidean), scale error
//! `|ŝ − s| / s` (%); a failed estimate is counted, not averaged in. Times
//! are wall time of one `align` call on one thread (indicative: the criterion
//! benches in `benches/` are the reference measurement).

use std::time::Instant;

use entropy_image::{Par, Plane};
use motion_model::{Affine, Aligner, TransformKind};
use nav_scene::{Appearance, Camera, Map, MapConfig, Pose};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::output::OutDir;
use crate::stats::{Summary, quantile, summarise};

/// One pair with its truth.
pub struct Pair {
    pub reference: Plane,
    pub live: Plane,
    pub truth: Affine,
}

/// Where the pairs come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum PairSource {
    /// Nadir images of procedural maps (the default).
    Rendered,
    /// Analytic textures sampled at exactly warped coordinates.
    Texture,
}

impl std::str::FromStr for PairSource {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "rendered" => Ok(Self::Rendered),
            "texture" => Ok(Self::Texture),
            other => Err(format!("unknown pair source `{other}` (rendered, texture)")),
        }
    }
}

/// Options of the task.
pub struct Options {
    pub pairs_per_map: usize,
    pub maps: usize,
    pub seed: u64,
    pub source: PairSource,
    pub out: std::path::PathBuf,
}

fn make_pairs(options: &Options, photometric: bool) -> Result<Vec<Pair>, String> {
    let camera = Camera::paper();
    let mut pairs = Vec::new();
    for m in 0..options.maps {
        let map_seed = options.seed.wrapping_add(1000 * m as u64);
        let map = Map::procedural(&MapConfig::paper(), map_seed, Par::Rayon(0))
            .map_err(|e| e.to_string())?;
        let mut rng = ChaCha8Rng::seed_from_u64(map_seed ^ 0x5eed_a119);
        let [x_min, x_max, y_min, y_max] = map.bounds_m();
        let margin = 600.0;
        for k in 0..options.pairs_per_map {
            let z_ref = 2000.0;
            let reference_pose = Pose::new(
                rng.random_range(x_min + margin..x_max - margin),
                rng.random_range(y_min + margin..y_max - margin),
                z_ref,
            );
            let dx: f64 = rng.random_range(-20.0..20.0);
            let dy: f64 = rng.random_range(-20.0..20.0);
            let s: f64 = rng.random_range(0.93..1.08);
            let z_live = z_ref / s;
            let gsd = camera.gsd(z_live);
            let live_pose = Pose::new(
                reference_pose.x_m - gsd * dx,
                reference_pose.y_m - gsd * dy,
                z_live,
            );
            let noise = Appearance {
                noise_sigma: 0.01,
                ..Appearance::neutral()
            };
            let live_look = if photometric {
                Appearance {
                    gain: rng.random_range(0.7..1.3),
                    offset: rng.random_range(-0.1..0.1),
                    gamma: rng.random_range(0.7..1.5),
                    ..noise
                }
            } else {
                noise
            };
            let pair_seed = map_seed.wrapping_mul(7919).wrapping_add(k as u64);
            let reference = noise
                .apply(
                    &camera
                        .render(&map, reference_pose)
                        .map_err(|e| e.to_string())?,
                    pair_seed,
                )
                .map_err(|e| e.to_string())?;
            let live = live_look
                .apply(
                    &camera.render(&map, live_pose).map_err(|e| e.to_string())?,
                    pair_seed ^ 1,
                )
                .map_err(|e| e.to_string())?;
            pairs.push(Pair {
                reference,
                live,
                truth: Affine {
                    a: [s - 1.0, 0.0, dx, 0.0, s - 1.0, dy],
                },
            });
        }
    }
    Ok(pairs)
}

/// One row of the table.
#[derive(serde::Serialize)]
pub struct Row {
    pub method: String,
    pub source: PairSource,
    pub photometric: bool,
    pub n_pairs: usize,
    pub n_failed: usize,
    pub translation_px: Option<Summary>,
    pub scale_percent: Option<Summary>,
    pub median_time_ms: Option<f64>,
}

fn evaluate(
    name: &str,
    aligner: &dyn Aligner,
    pairs: &[Pair],
    source: PairSource,
    photometric: bool,
) -> Row {
    let mut translation = Vec::new();
    let mut scale = Vec::new();
    let mut times = Vec::new();
    let mut failed = 0;
    for pair in pairs {
        let start = Instant::now();
        let result = aligner.align(&pair.reference, &pair.live, Par::Seq);
        times.push(start.elapsed().as_secs_f64() * 1e3);
        match result {
            Ok(estimate) if estimate.affine.a.iter().all(|v| v.is_finite()) => {
                let (tx, ty) = estimate.affine.translation();
                translation
                    .push(((tx - pair.truth.a[2]).powi(2) + (ty - pair.truth.a[5]).powi(2)).sqrt());
                let s = pair.truth.scale();
                scale.push((estimate.affine.scale() - s).abs() / s * 100.0);
            }
            _ => failed += 1,
        }
    }
    Row {
        method: name.to_string(),
        source,
        photometric,
        n_pairs: pairs.len(),
        n_failed: failed,
        translation_px: summarise(&translation),
        scale_percent: summarise(&scale),
        median_time_ms: quantile(&times, 0.5),
    }
}

fn fmt(value: Option<f64>, digits: usize) -> String {
    value.map_or_else(|| "—".to_string(), |v| format!("{v:.digits$}"))
}

/// The markdown table of `rows`.
pub fn table(rows: &[Row]) -> String {
    let mut out = String::from(
        "| transform / estimator | pairs from | photometric | pairs | failed | trans. median px | trans. p95 px | scale median % | scale p95 % | time ms |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.method,
            match r.source {
                PairSource::Rendered => "rendered",
                PairSource::Texture => "texture",
            },
            if r.photometric { "yes" } else { "no" },
            r.n_pairs,
            r.n_failed,
            fmt(r.translation_px.map(|s| s.median), 3),
            fmt(r.translation_px.map(|s| s.p95), 3),
            fmt(r.scale_percent.map(|s| s.median), 3),
            fmt(r.scale_percent.map(|s| s.p95), 3),
            fmt(r.median_time_ms, 2),
        ));
    }
    out
}

/// Run the evaluation, print the table and write it with the JSON.
pub fn run(options: &Options) -> Result<(), String> {
    let out = OutDir::claim(&options.out)?;
    let mut rows = Vec::new();
    for photometric in [false, true] {
        let pairs = match options.source {
            PairSource::Rendered => make_pairs(options, photometric)?,
            PairSource::Texture => crate::texture_pairs::make_pairs(
                options.pairs_per_map * options.maps,
                photometric,
                options.seed.wrapping_add(u64::from(photometric)),
            ),
        };
        let mut all = Vec::new();
        for transform in [
            TransformKind::Identity,
            TransformKind::Iei,
            TransformKind::Cei,
        ] {
            all.extend(crate::flow_methods::methods(transform)?);
        }
        for (name, aligner) in &all {
            eprintln!("align-eval: {name} (photometric: {photometric})");
            rows.push(evaluate(
                name,
                aligner.as_ref(),
                &pairs,
                options.source,
                photometric,
            ));
        }
    }
    let table = table(&rows);
    println!("{table}");
    out.write("table.md", table.as_bytes())?;
    let json = serde_json::to_string_pretty(&rows).map_err(|e| e.to_string())?;
    let path = out.write("results.json", json.as_bytes())?;
    println!("written: {} and table.md beside it", path.display());
    Ok(())
}
