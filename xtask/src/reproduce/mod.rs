//! `cargo xtask reproduce`: the paper's Table 1 and figures, then a
//! Monte-Carlo over seeds for every variant and the ablations.
//!
//! Seeds: run `r` of every variant flies the paper scenario with carrier and
//! noise seed `2015 + r` over the procedural map of seed `1 + r`; run 0 is
//! therefore the paper scenario on its default seeds, and its CEI and IEI
//! rows are Table 1. All variants of run `r` share one map (built once).
//!
//! The folder, one idea a file: `variants` (what is flown and on which
//! seeds), `runs` (flying them and their statistics), `tables` (Table 1,
//! the Monte-Carlo table, results.json and the CSVs) and `figures`.

mod figures;
mod runs;
mod tables;
mod variants;

use std::path::PathBuf;
use std::time::Instant;

use nav_sim::RunStatus;

use crate::output::OutDir;
use crate::plot;

/// Options of the task.
pub struct Options {
    pub quick: bool,
    pub runs: Option<usize>,
    pub out: PathBuf,
}

/// Run the whole task.
pub fn run(options: &Options) -> Result<(), String> {
    let started = Instant::now();
    let runs = options.runs.unwrap_or(if options.quick { 2 } else { 100 });
    let out = OutDir::claim(&options.out)?;
    plot::register_font()?;
    let variants = variants::variants();
    let total = runs * variants.len();
    eprintln!(
        "reproduce: {} variants × {runs} runs = {total} navigation runs of 75 steps on {} threads",
        variants.len(),
        rayon::current_num_threads()
    );
    let flown = runs::fly_all(&variants, runs)?;
    let compute_seconds = started.elapsed().as_secs_f64();

    let (rows, run0) = runs::collect(&variants, flown)?;
    let summaries: Vec<runs::VariantSummary> = variants
        .iter()
        .map(|v| runs::summarise_variant(v, rows.get(&v.name).map_or(&[][..], Vec::as_slice)))
        .collect();
    let markdown = tables::write_tables(&out, runs, &rows, &run0, &summaries)?;
    figures::write_figures(&out, &run0, &summaries, &rows)?;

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
