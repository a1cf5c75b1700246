//! Flying the runs: every variant over the map of each run index, in
//! parallel but collected by index (same seed, same bytes), and the
//! per-variant statistics of their final errors.
//!
//! All variants of run `r` share one map (built once).

use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use entropy_image::Par;
use nav_scene::Map;
use nav_sim::{ImageMeasure, RunResult, Scenario, StepStatus, navigate};
use rayon::prelude::*;
use serde::Serialize;

use super::variants::{Variant, scenario};
use crate::stats::{Summary, summarise};

/// The paper's claim: "less than 10 m in all three directions".
pub(super) const CLAIM_M: f64 = 10.0;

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
        nav_sim::MapSpec::Image { .. } | nav_sim::MapSpec::GeoTiff { .. } => 0,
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

pub(super) fn summarise_variant(variant: &Variant, rows: &[RunRow]) -> VariantSummary {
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

/// The rows of every run, by variant name.
pub(super) type RowsByVariant = BTreeMap<String, Vec<RunRow>>;
/// The results of run 0 (the default seeds), by variant name.
pub(super) type DefaultSeedRuns = BTreeMap<String, RunResult>;

/// What flying one variant over one run index gave.
type Flown = Result<(Scenario, RunResult), String>;

/// Fly `runs` runs of every variant, with a progress bar on stderr; the
/// outer vector is indexed by run, the inner one by variant.
pub(super) fn fly_all(variants: &[Variant], runs: usize) -> Result<Vec<Vec<Flown>>, String> {
    let total = runs * variants.len();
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
    let flown: Vec<Vec<Flown>> = (0..runs)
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
    Ok(flown)
}

/// The rows of every variant by name, and the results of run 0 (the
/// default seeds) by variant name; the first failed run is an error.
pub(super) fn collect(
    variants: &[Variant],
    flown: Vec<Vec<Flown>>,
) -> Result<(RowsByVariant, DefaultSeedRuns), String> {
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
    Ok((rows, run0))
}
