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

/// The real-imagery table: per pair (map one tile, world another), every
/// method's final |error| over the seeds, the share within the paper's 10 m,
/// how many steps its aligner flagged unreliable (flown on prediction), and
/// the filter's mean NEES; then which method won each pair.
fn real_md(summaries: &[VariantSummary]) -> String {
    let real: Vec<&VariantSummary> = summaries
        .iter()
        .filter(|s| s.variant.real.is_some())
        .collect();
    if real.is_empty() {
        return String::new();
    }
    let mut out = String::from(
        "## Real imagery — map from one Landsat tile, live camera over another (final |error|, metres: median / 95th percentile)\n\nEvery method flies the same seeds with the same filter (R from the estimate's covariance, unreliable estimates flown on prediction). A run whose every step is unreliable flies the plan blind: its error is the start offset plus the carrier's drift.\n\n| pair | method | runs | completed | X m | Y m | Z m | within 10 m on X, Y, Z | mean unreliable steps (of 75) | mean NEES |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let cell = |s: Option<Summary>| match s {
        Some(s) => format!("{:.1} / {:.1}", s.median, s.p95),
        None => "—".into(),
    };
    for s in &real {
        let Some(pair) = &s.variant.real else {
            continue;
        };
        let method = s
            .variant
            .name
            .rsplit('-')
            .next()
            .unwrap_or(s.variant.name.as_str());
        out.push_str(&format!(
            "| {} | {method} | {} | {} | {} | {} | {} | {:.1} % | {:.1} | {} |\n",
            pair.pair,
            s.runs,
            s.completed,
            cell(s.x_m),
            cell(s.y_m),
            cell(s.z_m),
            100.0 * s.share_within_10m,
            s.mean_unreliable_steps,
            s.consistency
                .and_then(|c| c.nees)
                .map_or_else(|| "—".into(), |m| format!("{:.2}", m.mean)),
        ));
    }
    out.push_str("\nPairs:\n\n");
    let mut seen = Vec::new();
    for s in &real {
        if let Some(pair) = &s.variant.real
            && !seen.contains(&pair.pair)
        {
            seen.push(pair.pair);
            out.push_str(&format!(
                "- `{}`: {} (camera {} px at {} m/px at 2000 m).\n",
                pair.pair, pair.difference, pair.camera_px, pair.camera_gsd_m
            ));
        }
    }
    out.push_str("\nBest method per pair (the largest share within 10 m, then the smallest median of the largest axis):\n\n");
    for pair in &seen {
        let largest = |s: &VariantSummary| {
            [s.x_m, s.y_m, s.z_m]
                .iter()
                .map(|a| a.map_or(f64::INFINITY, |a| a.median))
                .fold(0.0, f64::max)
        };
        let best = real
            .iter()
            .filter(|s| s.variant.real.as_ref().is_some_and(|p| p.pair == *pair))
            .min_by(|a, b| {
                b.share_within_10m
                    .total_cmp(&a.share_within_10m)
                    .then(largest(a).total_cmp(&largest(b)))
            });
        if let Some(best) = best.filter(|b| b.mean_unreliable_steps < BLIND_STEPS) {
            out.push_str(&format!(
                "- `{pair}`: `{}` ({:.1} % within 10 m, largest-axis median {:.1} m)\n",
                best.variant.name,
                100.0 * best.share_within_10m,
                largest(best)
            ));
        } else {
            out.push_str(&format!(
                "- `{pair}`: none — the best method still flagged nearly every step unreliable and flew the plan blind\n"
            ));
        }
    }
    out
}

/// Mean unreliable steps (of 75) above which a method is said to have flown
/// blind rather than navigated.
const BLIND_STEPS: f64 = 67.5;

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
    let real = real_md(summaries);
    if !real.is_empty() {
        markdown.push('\n');
        markdown.push_str(&real);
    }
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
