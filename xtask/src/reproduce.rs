//! `cargo xtask reproduce`: the paper's Table 1 and figures, then a
//! Monte-Carlo over seeds for every variant and the ablations.
//!
//! Seeds: run `r` of every variant flies the paper scenario with carrier and
//! noise seed `2015 + r` over the procedural map of seed `1 + r`; run 0 is
//! therefore the paper scenario on its default seeds, and its CEI and IEI
//! rows are Table 1. All variants of run `r` share one map (built once).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use entropy_image::{CeiConfig, IeiConfig, Par, PlaneTransform};
use nav_scene::Map;
use nav_sim::{
    AlignerSpec, EntropyModelKind, EstimatorKind, ImageMeasure, RunResult, RunStatus, Scenario,
    StepStatus, TransformKind, navigate,
};
use plotters::style::RGBColor;
use rayon::prelude::*;
use serde::Serialize;

use crate::output::OutDir;
use crate::plot::{self, Chart, ChartRow, ImageRow, Panel, Series, SeriesStyle};
use crate::stats::{Summary, summarise};

/// The paper's Table 1: final |error| after 75 steps, X m, Y m, Z km.
const PAPER_CEI: [f64; 3] = [8.097, 0.174, 0.008];
const PAPER_IEI: [f64; 3] = [18.104, 60.438, 0.574];
/// The paper's claim: "less than 10 m in all three directions".
const CLAIM_M: f64 = 10.0;
/// Seeds of run `r`.
const SCENARIO_SEED: u64 = 2015;
const MAP_SEED: u64 = 1;

/// Options of the task.
pub struct Options {
    pub quick: bool,
    pub runs: Option<usize>,
    pub out: PathBuf,
}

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
const PHOTOMETRIC: (f64, f64, f64) = (0.8, 0.05, 1.3);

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
    let best = AlignerSpec::default();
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
fn scenario(variant: &Variant, r: usize) -> Scenario {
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

/// One finished run, as results.json and the CSV record it.
#[derive(Clone, Debug, Serialize)]
pub struct RunRow {
    pub run: usize,
    pub scenario_seed: u64,
    pub map_seed: u64,
    pub status: String,
    pub iterations_flown: usize,
    /// |true − planned| at the end, metres.
    pub final_abs_error_m: [f64; 3],
    pub n_failed_steps: usize,
    pub n_gated_steps: usize,
    pub n_reset_steps: usize,
    /// Reason of the first failed step, if any.
    pub first_failure: Option<String>,
}

fn row_of(run: usize, scenario: &Scenario, result: &RunResult) -> RunRow {
    let e = result.final_error;
    let map_seed = match &scenario.map {
        nav_sim::MapSpec::Procedural { seed, .. } => *seed,
        nav_sim::MapSpec::Image { .. } => 0,
    };
    RunRow {
        run,
        scenario_seed: scenario.seed,
        map_seed,
        status: result.status.name().to_string(),
        iterations_flown: result.iterations_flown,
        final_abs_error_m: [e.dx_m.abs(), e.dy_m.abs(), e.dz_m.abs()],
        n_failed_steps: result.n_failed_steps,
        n_gated_steps: result.n_gated_steps,
        n_reset_steps: result.n_reset_steps,
        first_failure: result.records.iter().find_map(|r| match &r.status {
            StepStatus::EstimateFailed { reason } => Some(reason.clone()),
            _ => None,
        }),
    }
}

fn fly(variant: &Variant, r: usize, map: Arc<Map>) -> Result<(Scenario, RunResult), String> {
    let scenario = scenario(variant, r);
    let scene = scenario.scene(map).map_err(|e| e.to_string())?;
    let aligner = variant.aligner.build().map_err(|e| e.to_string())?;
    let mut measure = ImageMeasure {
        scene,
        aligner,
        sampling: scenario.sampling(),
        par: Par::Seq,
    };
    let plan = scenario.plan().map_err(|e| e.to_string())?;
    let result =
        navigate(&scenario.loop_config(), &plan, &mut measure).map_err(|e| e.to_string())?;
    Ok((scenario, result))
}

/// Per-variant statistics.
#[derive(Clone, Debug, Serialize)]
pub struct VariantSummary {
    pub variant: Variant,
    pub runs: usize,
    pub completed: usize,
    pub x_m: Option<Summary>,
    pub y_m: Option<Summary>,
    pub z_m: Option<Summary>,
    /// Share of runs that completed within 10 m on all three axes.
    pub share_within_10m: f64,
    pub mean_failed_steps: f64,
}

fn summarise_variant(variant: &Variant, rows: &[RunRow]) -> VariantSummary {
    let completed: Vec<&RunRow> = rows.iter().filter(|r| r.status == "completed").collect();
    let axis = |k: usize| {
        summarise(
            &completed
                .iter()
                .map(|r| r.final_abs_error_m[k])
                .collect::<Vec<_>>(),
        )
    };
    let within = completed
        .iter()
        .filter(|r| r.final_abs_error_m.iter().all(|e| *e <= CLAIM_M))
        .count();
    VariantSummary {
        variant: variant.clone(),
        runs: rows.len(),
        completed: completed.len(),
        x_m: axis(0),
        y_m: axis(1),
        z_m: axis(2),
        share_within_10m: if rows.is_empty() {
            0.0
        } else {
            within as f64 / rows.len() as f64
        },
        mean_failed_steps: if rows.is_empty() {
            0.0
        } else {
            rows.iter().map(|r| r.n_failed_steps as f64).sum::<f64>() / rows.len() as f64
        },
    }
}

/// Everything results.json holds (no timings: same seed, same bytes).
#[derive(Serialize)]
struct Results<'a> {
    runs_per_variant: usize,
    scenario: &'a Scenario,
    photometric_gain_offset_gamma: [f64; 3],
    table1: BTreeMap<String, Table1Row>,
    variants: &'a [VariantSummary],
    runs: BTreeMap<String, &'a [RunRow]>,
}

#[derive(Clone, Copy, Debug, Serialize)]
struct Table1Row {
    x_m: f64,
    y_m: f64,
    z_km: f64,
    status: &'static str,
}

fn csv_of(rows: &[RunRow]) -> String {
    let mut out = String::from(
        "run,scenario_seed,map_seed,status,iterations_flown,abs_error_x_m,abs_error_y_m,abs_error_z_m,n_failed_steps,n_gated_steps,n_reset_steps,first_failure\n",
    );
    for r in rows {
        let e = r.final_abs_error_m;
        out.push_str(&format!(
            "{},{},{},{},{},{:.6},{:.6},{:.6},{},{},{},\"{}\"\n",
            r.run,
            r.scenario_seed,
            r.map_seed,
            r.status,
            r.iterations_flown,
            e[0],
            e[1],
            e[2],
            r.n_failed_steps,
            r.n_gated_steps,
            r.n_reset_steps,
            r.first_failure.as_deref().unwrap_or("").replace('"', "'"),
        ));
    }
    out
}

fn fmt_opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "—".into(), |v| format!("{v:.digits$}"))
}

fn table1_md(table1: &BTreeMap<String, Table1Row>) -> String {
    let mut out = String::from(
        "## Table 1 — final distance from the plan after 75 iterations (default seed)\n\n| algorithm | X (m) | Y (m) | Z (km) | status |\n|---|---|---|---|---|\n",
    );
    out.push_str(&format!(
        "| paper: navigation using CEI | {:.3} | {:.3} | {:.3} | — |\n| paper: navigation using IEI | {:.3} | {:.3} | {:.3} | — |\n",
        PAPER_CEI[0], PAPER_CEI[1], PAPER_CEI[2], PAPER_IEI[0], PAPER_IEI[1], PAPER_IEI[2]
    ));
    for name in ["cei", "iei", "identity"] {
        if let Some(row) = table1.get(name) {
            out.push_str(&format!(
                "| beenav: {name} | {:.3} | {:.3} | {:.3} | {} |\n",
                row.x_m, row.y_m, row.z_km, row.status
            ));
        }
    }
    out
}

fn monte_carlo_md(summaries: &[VariantSummary]) -> String {
    let mut out = String::from(
        "## Monte-Carlo — final |error| per axis over seeds (metres; median / 95th percentile / worst)\n\n| variant | group | runs | completed | X m | Y m | Z m | within 10 m on X, Y, Z | mean failed steps |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    let cell = |s: Option<Summary>| match s {
        Some(s) => format!("{:.2} / {:.2} / {:.2}", s.median, s.p95, s.worst),
        None => "—".into(),
    };
    for s in summaries {
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {:.1} % | {} |\n",
            s.variant.name,
            s.variant.group,
            s.runs,
            s.completed,
            cell(s.x_m),
            cell(s.y_m),
            cell(s.z_m),
            100.0 * s.share_within_10m,
            fmt_opt(Some(s.mean_failed_steps), 2),
        ));
    }
    out.push_str("\nVariants:\n\n");
    for s in summaries {
        out.push_str(&format!(
            "- `{}`: {}\n",
            s.variant.name, s.variant.description
        ));
    }
    out
}

/// Figure 1: the reference image at the planned start, its IEI and its CEI.
fn figure1(map: &Map) -> Result<ImageRow, String> {
    let scenario = Scenario::paper();
    let camera = scenario.camera().map_err(|e| e.to_string())?;
    let image = camera
        .render(map, nav_scene::Pose::from(scenario.planned_start))
        .map_err(|e| e.to_string())?;
    let iei = IeiConfig::paper()
        .apply(&image, Par::Seq)
        .map_err(|e| e.to_string())?;
    let cei = CeiConfig::paper()
        .apply(&image, Par::Seq)
        .map_err(|e| e.to_string())?;
    let cei_histogram = CeiConfig {
        model: entropy_image::EntropyModel::Histogram {
            bins: entropy_image::DEFAULT_HISTOGRAM_BINS,
        },
        ..CeiConfig::paper()
    }
    .apply(&image, Par::Seq)
    .map_err(|e| e.to_string())?;
    let panel = |title: &str, plane: &entropy_image::Plane| {
        Panel {
            title: title.to_string(),
            width: plane.width() as usize,
            height: plane.height() as usize,
            values: plane.as_raw().clone(),
        }
        .downsampled(128)
    };
    Ok(ImageRow {
        caption: "Figure 1 — nadir image at the planned start (2000 m), its IEI and its CEI (proportional and histogram models)".into(),
        panels: vec![
            panel("image", &image),
            panel("IEI (9×9 blocks)", &iei.plane),
            panel("CEI (5×5 contrast, 9×9 entropy)", &cei.plane),
            panel("CEI, histogram model (32 bins)", &cei_histogram.plane),
        ],
        side: 256,
    })
}

const PLANNED: RGBColor = RGBColor(230, 170, 0);
const TRUE: RGBColor = RGBColor(210, 30, 30);

/// Figure 2: planned and true trajectories in map pixels of 2.8 m.
fn figure2(runs: &[(&str, &RunResult)]) -> ChartRow {
    let px = nav_sim::PAPER_METRES_PER_MAP_PX;
    ChartRow {
        charts: runs
            .iter()
            .map(|(name, result)| Chart {
                title: format!("Figure 2 — {name}: planned (*) and true (•) positions"),
                x_label: "X (map px of 2.8 m)".into(),
                y_label: "Y (map px of 2.8 m)".into(),
                series: vec![
                    Series {
                        label: "planned".into(),
                        points: result
                            .records
                            .iter()
                            .map(|r| (r.planned.x_m / px, r.planned.y_m / px))
                            .collect(),
                        color: PLANNED,
                        style: SeriesStyle::Crosses,
                    },
                    Series {
                        label: "true".into(),
                        points: result
                            .records
                            .iter()
                            .map(|r| (r.truth.x_m / px, r.truth.y_m / px))
                            .collect(),
                        color: TRUE,
                        style: SeriesStyle::Dots,
                    },
                ],
                log_y: false,
                x_categories: vec![],
            })
            .collect(),
        panel_size: (520, 460),
    }
}

/// Figure 3: error in X, Y, Z against iteration.
fn figure3(runs: &[(&str, &RunResult)]) -> ChartRow {
    let colours = [
        RGBColor(200, 30, 30),
        RGBColor(30, 120, 30),
        RGBColor(30, 60, 200),
    ];
    ChartRow {
        charts: runs
            .iter()
            .map(|(name, result)| Chart {
                title: format!("Figure 3 — {name}: true − planned"),
                x_label: "iteration".into(),
                y_label: "error (m)".into(),
                series: (0..3)
                    .map(|k| Series {
                        label: ["error in X", "error in Y", "error in Z"][k].into(),
                        points: result
                            .records
                            .iter()
                            .map(|r| {
                                let e =
                                    [r.true_offset.dx_m, r.true_offset.dy_m, r.true_offset.dz_m];
                                (r.step as f64, e[k])
                            })
                            .collect(),
                        color: colours[k],
                        style: SeriesStyle::Line,
                    })
                    .collect(),
                log_y: false,
                x_categories: vec![],
            })
            .collect(),
        panel_size: (520, 400),
    }
}

/// Figure 4: the distribution of final errors per variant (largest axis).
fn figure4(summaries: &[VariantSummary], rows: &BTreeMap<String, Vec<RunRow>>) -> ChartRow {
    let names: Vec<String> = summaries.iter().map(|s| s.variant.name.clone()).collect();
    let mut points = Vec::new();
    let mut medians = Vec::new();
    for (k, name) in names.iter().enumerate() {
        let Some(runs) = rows.get(name) else { continue };
        let mut worst_axis: Vec<f64> = Vec::new();
        for (j, r) in runs.iter().enumerate() {
            let e = r
                .final_abs_error_m
                .iter()
                .copied()
                .fold(0.0, f64::max)
                .max(1e-3);
            // deterministic jitter within the category
            let jitter = ((j * 37) % 21) as f64 / 21.0 * 0.5 - 0.25;
            points.push((k as f64 + jitter, e));
            worst_axis.push(e);
        }
        if let Some(m) = crate::stats::quantile(&worst_axis, 0.5) {
            medians.push((k as f64, m));
        }
    }
    ChartRow {
        charts: vec![Chart {
            title: "Monte-Carlo — final error, largest of |X|, |Y|, |Z| per run (m)".into(),
            x_label: "variant".into(),
            y_label: "final error (m, log)".into(),
            series: vec![
                Series {
                    label: "one run".into(),
                    points,
                    color: RGBColor(60, 90, 200),
                    style: SeriesStyle::Dots,
                },
                Series {
                    label: "median".into(),
                    points: medians,
                    color: RGBColor(220, 40, 40),
                    style: SeriesStyle::Crosses,
                },
                Series {
                    label: "10 m".into(),
                    points: vec![(-0.5, CLAIM_M), (names.len() as f64 - 0.5, CLAIM_M)],
                    color: RGBColor(0, 0, 0),
                    style: SeriesStyle::Line,
                },
            ],
            log_y: true,
            x_categories: names,
        }],
        panel_size: (1300, 520),
    }
}

fn write_figure<F: plot::Figure>(out: &OutDir, stem: &str, figure: &F) -> Result<(), String> {
    let (png, svg) = plot::render(figure)?;
    out.write(&format!("{stem}.png"), &png)?;
    out.write(&format!("{stem}.svg"), svg.as_bytes())?;
    Ok(())
}

/// Run the whole task.
pub fn run(options: &Options) -> Result<(), String> {
    let started = Instant::now();
    let runs = options.runs.unwrap_or(if options.quick { 2 } else { 100 });
    let out = OutDir::claim(&options.out)?;
    plot::register_font()?;
    let variants = variants();
    let total = runs * variants.len();
    eprintln!(
        "reproduce: {} variants × {runs} runs = {total} navigation runs of 75 steps on {} threads",
        variants.len(),
        rayon::current_num_threads()
    );
    let progress = indicatif::ProgressBar::new(total as u64);
    progress.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} runs  {per_sec}  left {eta}",
        )
        .map_err(|e| e.to_string())?
        .progress_chars("=> "),
    );
    let done = AtomicUsize::new(0);
    // Per run index: build its map once, fly every variant over it.
    type Flown = Vec<Result<(Scenario, RunResult), String>>;
    let flown: Vec<Flown> = (0..runs)
        .into_par_iter()
        .map(|r| {
            let map = match scenario(&variants[0], r).procedural_map(Par::Seq) {
                Ok(Some(map)) => Arc::new(map),
                Ok(None) => {
                    return vec![
                        Err("the paper scenario has no procedural map".to_string());
                        variants.len()
                    ];
                }
                Err(e) => return vec![Err(e.to_string()); variants.len()],
            };
            variants
                .par_iter()
                .map(|v| {
                    let result = fly(v, r, Arc::clone(&map));
                    done.fetch_add(1, Ordering::Relaxed);
                    progress.inc(1);
                    result
                })
                .collect()
        })
        .collect();
    progress.finish_and_clear();
    let compute_seconds = started.elapsed().as_secs_f64();

    let mut rows: BTreeMap<String, Vec<RunRow>> = BTreeMap::new();
    let mut run0: BTreeMap<String, RunResult> = BTreeMap::new();
    for (r, per_variant) in flown.into_iter().enumerate() {
        for (v, result) in variants.iter().zip(per_variant) {
            let (scenario, result) =
                result.map_err(|e| format!("variant {} run {r}: {e}", v.name))?;
            rows.entry(v.name.clone())
                .or_default()
                .push(row_of(r, &scenario, &result));
            if r == 0 {
                run0.insert(v.name.clone(), result);
            }
        }
    }
    let summaries: Vec<VariantSummary> = variants
        .iter()
        .map(|v| summarise_variant(v, rows.get(&v.name).map_or(&[][..], Vec::as_slice)))
        .collect();
    let table1: BTreeMap<String, Table1Row> = run0
        .iter()
        .map(|(name, result)| {
            let e = result.final_error;
            (
                name.clone(),
                Table1Row {
                    x_m: e.dx_m.abs(),
                    y_m: e.dy_m.abs(),
                    z_km: e.dz_m.abs() / 1000.0,
                    status: result.status.name(),
                },
            )
        })
        .collect();

    // tables
    let mut markdown = String::from("# beenav — reproduction of Huang, Liu & Liu (2015)\n\n");
    markdown.push_str(&table1_md(&table1));
    markdown.push('\n');
    markdown.push_str(&monte_carlo_md(&summaries));
    out.write("table1.md", markdown.as_bytes())?;
    let scenario0 = Scenario::paper();
    let results = Results {
        runs_per_variant: runs,
        scenario: &scenario0,
        photometric_gain_offset_gamma: [PHOTOMETRIC.0, PHOTOMETRIC.1, PHOTOMETRIC.2],
        table1: table1.clone(),
        variants: &summaries,
        runs: rows
            .iter()
            .map(|(k, v)| (k.clone(), v.as_slice()))
            .collect(),
    };
    let json = serde_json::to_string_pretty(&results).map_err(|e| e.to_string())?;
    out.write("results.json", json.as_bytes())?;
    for (name, variant_rows) in &rows {
        out.write(&format!("runs-{name}.csv"), csv_of(variant_rows).as_bytes())?;
    }
    for name in ["cei", "iei"] {
        if let Some(result) = run0.get(name) {
            out.write(
                &format!("trajectory-{name}.csv"),
                result.records_csv().as_bytes(),
            )?;
        }
    }

    // figures
    let map0 = Scenario::paper()
        .procedural_map(Par::Rayon(0))
        .map_err(|e| e.to_string())?
        .ok_or("the paper scenario has no procedural map")?;
    write_figure(&out, "figure1-entropy-images", &figure1(&map0)?)?;
    let pair: Vec<(&str, &RunResult)> = ["cei", "iei"]
        .iter()
        .filter_map(|n| run0.get(*n).map(|r| (*n, r)))
        .collect();
    write_figure(&out, "figure2-trajectories", &figure2(&pair))?;
    write_figure(&out, "figure3-errors", &figure3(&pair))?;
    write_figure(&out, "figure4-monte-carlo", &figure4(&summaries, &rows))?;

    println!("{markdown}");
    let left = run0
        .values()
        .filter(|r| matches!(r.status, RunStatus::LeftMap { .. }))
        .count();
    if left > 0 {
        println!("note: {left} default-seed runs left the map");
    }
    println!(
        "{total} runs in {compute_seconds:.1} s ({:.1} ms per run per thread); outputs in {}",
        compute_seconds * 1e3 * rayon::current_num_threads() as f64 / total.max(1) as f64,
        out.root().display()
    );
    Ok(())
}
