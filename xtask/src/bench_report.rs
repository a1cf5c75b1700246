//! `cargo xtask bench-report [--out DIR]`: the key criterion benches, run
//! briefly, and the quick set of reproduce runs, timed, as one markdown
//! table — the README's speed figures, regenerated rather than typed.
//!
//! It runs `cargo bench -p benches` on the benches of [`KEYS`] only (a
//! filter), with short warm-up and measurement times and few samples, into
//! its own criterion directory (`DIR/criterion`, emptied first, so no stale
//! estimate is ever read), then reads each bench's `new/benchmark.json` (its
//! id and `Throughput`) and `new/estimates.json` (the median time per
//! iteration). A per-pixel or per-step figure is the median divided by the
//! bench's own throughput count, and a bench whose throughput is not of the
//! kind its row claims is an error. The reproduce row flies the quick
//! reproduce's runs (2 per variant) in this process on every thread.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

use serde::Deserialize;

use crate::output::write_atomic;
use crate::reproduce;

/// Criterion settings: brief, not precise (see the table's caption).
const WARM_UP_S: &str = "0.5";
const MEASUREMENT_S: &str = "1.5";
const SAMPLES: &str = "10";
/// Runs per variant of the reproduce row (the quick reproduce's).
const REPRODUCE_RUNS: usize = 2;

/// What one iteration of a bench is, and so the unit of its row.
#[derive(Clone, Copy)]
enum Unit {
    /// Throughput = the source image's pixels: ns/px and Mpx/s.
    Pixels,
    /// One alignment per iteration: ms/align (throughput = pixels, shown as Mpx/s).
    Align,
    /// Throughput = navigation steps: ms/step and steps/s.
    Steps,
}

/// One row of the table: a criterion bench by binary and full id.
struct Key {
    what: &'static str,
    bench: &'static str,
    id: &'static str,
    unit: Unit,
}

const fn key(what: &'static str, bench: &'static str, id: &'static str, unit: Unit) -> Key {
    Key {
        what,
        bench,
        id,
        unit,
    }
}

/// The rows, in order.
const KEYS: [Key; 11] = [
    key(
        "CEI, paper config (5×5 contrast, 9×9 entropy), 256², 1 thread",
        "bench_entropy",
        "cei/seq/entropy9/256",
        Unit::Pixels,
    ),
    key(
        "CEI, paper config, 1024², 1 thread",
        "bench_entropy",
        "cei/seq/entropy9/1024",
        Unit::Pixels,
    ),
    key(
        "CEI, paper config, 2048², 1 thread",
        "bench_entropy",
        "cei/seq/entropy9/2048",
        Unit::Pixels,
    ),
    key(
        "CEI, paper config, 2048², 2 threads (rayon)",
        "bench_entropy",
        "cei_parallel/rayon2/entropy9/2048",
        Unit::Pixels,
    ),
    key(
        "IEI, paper config (9×9 blocks), 256², 1 thread",
        "bench_entropy",
        "iei/seq/block9/256",
        Unit::Pixels,
    ),
    key(
        "IEI, paper config, 1024², 1 thread",
        "bench_entropy",
        "iei/seq/block9/1024",
        Unit::Pixels,
    ),
    key(
        "default aligner (`AlignerSpec::default`), no prior: global + ECC, 256²",
        "bench_ecc",
        "default_align/no prior (global + ecc)/256",
        Unit::Align,
    ),
    key(
        "default aligner, prior near the truth: ECC only, 256²",
        "bench_ecc",
        "default_align/with prior (ecc)/256",
        Unit::Align,
    ),
    key(
        "direct estimator on CEI (the paper method, `AlignerSpec::paper`'s kind), 256²",
        "bench_fit",
        "align_256/direct/cei",
        Unit::Align,
    ),
    key(
        "one navigation step, CEI (render 2 × 256², 2 CEIs, direct estimate, filter)",
        "bench_nav",
        "nav_step_256/cei",
        Unit::Steps,
    ),
    key(
        "one navigation step, identity (raw intensities)",
        "bench_nav",
        "nav_step_256/identity",
        Unit::Steps,
    ),
];

/// The parts of criterion's `new/benchmark.json` read here.
#[derive(Deserialize)]
struct SavedId {
    full_id: String,
    /// criterion's `Throughput`, externally tagged: `{"Elements": n}`, …
    throughput: Option<serde_json::Value>,
}

#[derive(Deserialize)]
struct Estimate {
    point_estimate: f64,
}

/// The part of criterion's `new/estimates.json` read here.
#[derive(Deserialize)]
struct Estimates {
    median: Estimate,
}

/// One measured bench: median ns per iteration and its element count.
struct Measured {
    median_ns: f64,
    elements: Option<u64>,
}

/// `text` with the regex metacharacters escaped.
fn regex_escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        if "\\.+*?()|[]{}^$".contains(c) {
            out.push('\\');
        }
        out.push(c);
    }
    out
}

/// Every `new/benchmark.json` under `dir`, recursively.
fn saved_benchmarks(dir: &Path, found: &mut Vec<PathBuf>) -> Result<(), String> {
    for entry in fs::read_dir(dir).map_err(|e| format!("cannot read {}: {e}", dir.display()))? {
        let path = entry.map_err(|e| e.to_string())?.path();
        if path.is_dir() {
            saved_benchmarks(&path, found)?;
        } else if path.file_name().is_some_and(|n| n == "benchmark.json")
            && path
                .parent()
                .and_then(Path::file_name)
                .is_some_and(|n| n == "new")
        {
            found.push(path);
        }
    }
    Ok(())
}

fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, String> {
    let bytes = fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    serde_json::from_slice(&bytes).map_err(|e| format!("{}: {e}", path.display()))
}

/// Run the benches of [`KEYS`] into `criterion_home`; their measurements by id.
fn run_benches(criterion_home: &Path) -> Result<BTreeMap<String, Measured>, String> {
    if criterion_home.exists() {
        fs::remove_dir_all(criterion_home)
            .map_err(|e| format!("cannot empty {}: {e}", criterion_home.display()))?;
    }
    fs::create_dir_all(criterion_home)
        .map_err(|e| format!("cannot create {}: {e}", criterion_home.display()))?;
    let mut benches: Vec<&str> = KEYS.iter().map(|k| k.bench).collect();
    benches.dedup();
    let filter = format!(
        "^(?:{})$",
        KEYS.iter()
            .map(|k| regex_escape(k.id))
            .collect::<Vec<_>>()
            .join("|")
    );
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let mut command = Command::new(cargo);
    command.args(["bench", "--package", "benches"]);
    for bench in &benches {
        command.args(["--bench", bench]);
    }
    command
        .args(["--", "--noplot", "--warm-up-time", WARM_UP_S])
        .args([
            "--measurement-time",
            MEASUREMENT_S,
            "--sample-size",
            SAMPLES,
        ])
        .arg(&filter)
        .env("CRITERION_HOME", criterion_home);
    eprintln!("bench-report: cargo bench -p benches {benches:?} -- … {filter}");
    let status = command
        .status()
        .map_err(|e| format!("cannot run cargo bench: {e}"))?;
    if !status.success() {
        return Err(format!("cargo bench failed ({status})"));
    }
    let mut files = Vec::new();
    saved_benchmarks(criterion_home, &mut files)?;
    let mut measured = BTreeMap::new();
    for file in files {
        let id: SavedId = read_json(&file)?;
        let estimates: Estimates = read_json(&file.with_file_name("estimates.json"))?;
        let elements = id
            .throughput
            .as_ref()
            .and_then(|t| t.get("Elements"))
            .and_then(serde_json::Value::as_u64);
        measured.insert(
            id.full_id,
            Measured {
                median_ns: estimates.median.point_estimate,
                elements,
            },
        );
    }
    Ok(measured)
}

/// The table row of `key`.
fn row(key: &Key, m: &Measured) -> Result<String, String> {
    let elements =
        m.elements
            .filter(|&n| n > 0)
            .ok_or_else(|| format!("bench {} has no Throughput::Elements", key.id))? as f64;
    let (per_unit, rate) = match key.unit {
        Unit::Pixels => (
            format!("{:.2} ns/px", m.median_ns / elements),
            format!("{:.0} Mpx/s", elements / m.median_ns * 1e3),
        ),
        Unit::Align => (
            format!("{:.2} ms/align", m.median_ns / 1e6),
            format!("{:.1} Mpx/s", elements / m.median_ns * 1e3),
        ),
        Unit::Steps => (
            format!("{:.2} ms/step", m.median_ns / elements / 1e6),
            format!("{:.0} steps/s", elements / m.median_ns * 1e9),
        ),
    };
    Ok(format!(
        "| {} | `{}` | {per_unit} | {rate} |\n",
        key.what, key.id
    ))
}

/// `model name` of the first CPU and the 1-minute load, when Linux says.
fn machine() -> String {
    let cpu = fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|text| {
            text.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let load = fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|t| t.split_whitespace().next().map(str::to_owned))
        .unwrap_or_else(|| "?".into());
    format!(
        "{cpu}, {} hardware threads, load average {load} when the report started",
        std::thread::available_parallelism().map_or(0, usize::from)
    )
}

/// Run the report; print the table and write it to `out/table.md`.
pub fn run(out: &Path) -> Result<(), String> {
    fs::create_dir_all(out).map_err(|e| format!("cannot create {}: {e}", out.display()))?;
    let machine = machine();
    // absolute: cargo runs the benches in their package's directory, where a
    // relative CRITERION_HOME would land
    let criterion_home = std::path::absolute(out.join("criterion"))
        .map_err(|e| format!("cannot resolve {}: {e}", out.display()))?;
    let measured = run_benches(&criterion_home)?;
    let mut table = String::from("| measurement | criterion bench | per unit | throughput |\n");
    table.push_str("|---|---|---|---|\n");
    for key in &KEYS {
        let m = measured.get(key.id).ok_or_else(|| {
            format!(
                "bench {} ({}) gave no measurement; was it renamed?",
                key.id, key.bench
            )
        })?;
        table.push_str(&row(key, m)?);
    }
    let timed = reproduce::time_quick_runs(REPRODUCE_RUNS)?;
    let _ = writeln!(
        table,
        "| reproduce: the quick set ({} variants × {REPRODUCE_RUNS} runs of 75 steps, maps included), {} threads | `reproduce --quick`'s runs | {:.0} ms/run per thread | {:.2} runs/s |",
        timed.variants,
        timed.threads,
        timed.seconds * 1e3 * timed.threads as f64 / timed.runs as f64,
        timed.runs as f64 / timed.seconds,
    );
    let text = format!(
        "{table}\nMedians of criterion's samples (warm-up {WARM_UP_S} s, measurement {MEASUREMENT_S} s, \
         {SAMPLES} samples where the bench does not set more), one thread unless said; {machine}.\n"
    );
    let path = out.join("table.md");
    write_atomic(&path, text.as_bytes())
        .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    println!("{text}");
    eprintln!("bench-report: table in {}", path.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_escaped_into_a_literal_regex() {
        assert_eq!(
            regex_escape("default_align/no prior (global + ecc)/256"),
            r"default_align/no prior \(global \+ ecc\)/256"
        );
    }

    #[test]
    fn rows_divide_by_the_benches_own_throughput() {
        let cei = &KEYS[1];
        let m = Measured {
            median_ns: 7.0 * 1024.0 * 1024.0,
            elements: Some(1024 * 1024),
        };
        assert!(row(cei, &m).unwrap().contains("| 7.00 ns/px | 143 Mpx/s |"));
        let step = KEYS.iter().find(|k| k.id == "nav_step_256/cei").unwrap();
        let m = Measured {
            median_ns: 3.5e6,
            elements: Some(1),
        };
        assert!(
            row(step, &m)
                .unwrap()
                .contains("| 3.50 ms/step | 286 steps/s |")
        );
        let m = Measured {
            median_ns: 1.0,
            elements: None,
        };
        assert!(row(step, &m).unwrap_err().contains("no Throughput"));
    }
}
