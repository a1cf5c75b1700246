//! The tables `reproduce` writes: `table1.md` (the paper's Table 1 beside
//! ours, then the Monte-Carlo table), `results.json` (everything, no
//! timings: same seed, same bytes), one `runs-<variant>.csv` per variant and
//! the `trajectory-<variant>.csv` of the default-seed CEI and IEI runs.
//!
//! Table 1 is run 0 (the paper scenario on its default seeds).

use std::collections::BTreeMap;

use nav_sim::{RunResult, Scenario};
use serde::Serialize;

use super::runs::{RunRow, VariantSummary};
use super::variants::PHOTOMETRIC;
use crate::output::OutDir;
use crate::stats::Summary;

/// The paper's Table 1: final |error| after 75 steps, X m, Y m, Z km.
const PAPER_CEI: [f64; 3] = [8.097, 0.174, 0.008];
const PAPER_IEI: [f64; 3] = [18.104, 60.438, 0.574];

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

/// The filter-consistency table: per variant, the Monte-Carlo mean NEES and
/// NIS beside their χ² expectation (the state dimension) and the 95 % band
/// of the mean (nav_sim's consistency module: NEES band over runs, NIS band
/// over samples).
fn consistency_md(summaries: &[VariantSummary]) -> String {
    let mut out = String::from(
        "## Filter consistency — Monte-Carlo mean NEES and NIS vs χ² (dof = state dimension; 95 % band of the mean)\n\n| variant | dof | mean NEES | NEES band | mean NIS | NIS band | NIS samples | mean unreliable steps |\n|---|---|---|---|---|---|---|---|\n",
    );
    let cell = |m: Option<nav_sim::ChiSquareMean>| match m {
        Some(m) => (
            format!("{:.2}{}", m.mean, if m.is_consistent() { "" } else { " ✗" }),
            format!("{:.2} – {:.2}", m.band[0], m.band[1]),
            m.n_samples.to_string(),
        ),
        None => ("—".into(), "—".into(), "0".into()),
    };
    for s in summaries {
        let (nees, nees_band, _) = cell(s.consistency.and_then(|c| c.nees));
        let (nis, nis_band, nis_n) = cell(s.consistency.and_then(|c| c.nis));
        let dof = s
            .consistency
            .and_then(|c| c.nees.or(c.nis))
            .map_or_else(|| "—".into(), |m| m.dof.to_string());
        out.push_str(&format!(
            "| {} | {dof} | {nees} | {nees_band} | {nis} | {nis_band} | {nis_n} | {:.2} |\n",
            s.variant.name, s.mean_unreliable_steps,
        ));
    }
    out.push_str("\n✗: outside the band (above: the filter is overconfident, its R or P too small; below: too cautious).\n");
    out
}

/// Table 1 from the default-seed results of each variant.
fn table1_of(run0: &BTreeMap<String, RunResult>) -> BTreeMap<String, Table1Row> {
    run0.iter()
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
        .collect()
}

/// Write every table into `out`; gives the markdown (`table1.md`).
pub(super) fn write_tables(
    out: &OutDir,
    runs: usize,
    rows: &BTreeMap<String, Vec<RunRow>>,
    run0: &BTreeMap<String, RunResult>,
    summaries: &[VariantSummary],
) -> Result<String, String> {
    let table1 = table1_of(run0);
    let mut markdown = String::from("# beenav — reproduction of Huang, Liu & Liu (2015)\n\n");
    markdown.push_str(&table1_md(&table1));
    markdown.push('\n');
    markdown.push_str(&monte_carlo_md(summaries));
    markdown.push('\n');
    markdown.push_str(&consistency_md(summaries));
    out.write("table1.md", markdown.as_bytes())?;
    let scenario0 = Scenario::paper();
    let results = Results {
        runs_per_variant: runs,
        scenario: &scenario0,
        photometric_gain_offset_gamma: [PHOTOMETRIC.0, PHOTOMETRIC.1, PHOTOMETRIC.2],
        table1: table1.clone(),
        variants: summaries,
        runs: rows
            .iter()
            .map(|(k, v)| (k.clone(), v.as_slice()))
            .collect(),
    };
    let json = serde_json::to_string_pretty(&results).map_err(|e| e.to_string())?;
    out.write("results.json", json.as_bytes())?;
    for (name, variant_rows) in rows {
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
    Ok(markdown)
}
