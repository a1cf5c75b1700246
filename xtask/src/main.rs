//! Developer tasks, run as `cargo xtask <task>` (see `.cargo/config.toml`):
//!
//! - `reproduce [--quick] [--runs N] [--threads N] [--shard I/N] [--only TEXT]
//!   [--real-spec TOML] [--out DIR]` —
//!   the paper's Table 1 and figures with Monte-Carlo statistics, into
//!   `target/reproduce/`; with `--shard I/N` only shard I (from 0) of N of
//!   the (variant, run) pairs, into `partial-I-of-N.json`; with
//!   `BEENAV_REPRODUCE_TIMING` set it also prints each variant's flight CPU
//!   time (and the run indices' maps and shared references) on stderr; with
//!   `BEENAV_REPRODUCE_REAL_ECC_PLANE` (`transform`, `orientation`,
//!   `orientation_fallback`) the real default variants fly that ECC plane;
//!   `--only TEXT` flies only the variants whose name contains TEXT (tables
//!   and results.json of those, no figures; not with `--shard`), and
//!   `--real-spec TOML` (a whole `AlignerSpec`, missing keys default) is the
//!   real pairs' `default` variants' aligner instead of the navigation
//!   preset's — the experiments behind the preset's choices;
//! - `merge [--out DIR] PARTIAL_DIR…` — the outputs of `reproduce` from the
//!   partials of all N shards, byte for byte those of an unsharded run;
//! - `bench-report [--out DIR]` — the key criterion benches, briefly, as one
//!   markdown table (the README's speed figures);
//! - `align-eval [--pairs N] [--maps N] [--seed S] [--source rendered|texture]
//!   [--data DIR] [--out DIR]` — accuracy and speed of every transform ×
//!   estimator on rendered pairs (or on exact analytic-texture pairs), then
//!   the real-imagery table of `align-real` (skipped, with one line, when
//!   the data is absent), into `target/align-eval/`;
//! - `align-real [--cases N] [--poses N] [--seed S] [--data DIR] [--dump-pairs N]
//!   [--out DIR]` — the aligners on real imagery beside the repository
//!   (`../shared/data`), into `target/align-real/`; fails when it is absent;
//! - `check-reproduce DIR` — the outputs of `reproduce` exist and parse;
//! - `fuzz [--iterations N] [--seed S]` — mutation fuzzing of `beenav`'s
//!   decode-and-transform path; panicking inputs go to `target/fuzz/`.

mod align_eval;
mod align_real;
mod bench_report;
mod check;
mod flow_methods;
mod fuzz;
mod output;
mod plot;
mod reproduce;
mod stats;
mod texture_pairs;

use std::path::PathBuf;
use std::process::ExitCode;

const USAGE: &str = "usage:
  cargo xtask reproduce  [--quick] [--runs N] [--threads N] [--shard I/N] [--only TEXT] [--real-spec TOML] [--out DIR]
  cargo xtask merge [--out DIR] PARTIAL_DIR...
  cargo xtask bench-report [--out DIR]
  cargo xtask align-eval [--pairs N] [--maps N] [--seed S] [--source rendered|texture] [--data DIR] [--out DIR]
  cargo xtask align-real [--cases N] [--poses N] [--seed S] [--data DIR] [--dump-pairs N] [--only TEXT] [--spec TOML]... [--out DIR]
  cargo xtask check-reproduce DIR
  cargo xtask fuzz [--iterations N] [--seed S]";

/// Command-line flags after the task name: `--flag value` pairs and bare
/// switches, std only.
struct Flags {
    args: Vec<String>,
}

impl Flags {
    fn switch(&mut self, name: &str) -> bool {
        if let Some(i) = self.args.iter().position(|a| a == name) {
            self.args.remove(i);
            true
        } else {
            false
        }
    }

    fn value<T: std::str::FromStr>(&mut self, name: &str) -> Result<Option<T>, String> {
        let Some(i) = self.args.iter().position(|a| a == name) else {
            return Ok(None);
        };
        if i + 1 >= self.args.len() {
            return Err(format!("{name} needs a value"));
        }
        let raw = self.args.remove(i + 1);
        self.args.remove(i);
        raw.parse()
            .map(Some)
            .map_err(|_| format!("{name}: cannot parse `{raw}`"))
    }

    /// Every value of a flag that may repeat, in order.
    fn values(&mut self, name: &str) -> Result<Vec<String>, String> {
        let mut out = Vec::new();
        while let Some(v) = self.value(name)? {
            out.push(v);
        }
        Ok(out)
    }

    fn finish(self) -> Result<(), String> {
        match self.args.first() {
            None => Ok(()),
            Some(extra) => Err(format!("unknown argument `{extra}`")),
        }
    }
}

/// The workspace's `target/` directory, wherever the task is run from
/// (`CARGO_TARGET_DIR` if set).
fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR").map_or_else(
        || {
            let xtask = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
            xtask.parent().unwrap_or(xtask).join("target")
        },
        PathBuf::from,
    )
}

/// `../shared/data` beside the repository.
fn default_data() -> PathBuf {
    target_dir().parent().map_or_else(
        || PathBuf::from("../shared/data"),
        |p| p.join("../shared/data"),
    )
}

/// Cases per small-warp column of the real table.
const REAL_CASES: usize = 24;
/// Cases per any-yaw / far-offset column of the real table.
const REAL_POSES: usize = 36;
/// Seed of the real table.
const REAL_SEED: u64 = 2026;

fn positive(name: &str, value: usize) -> Result<usize, String> {
    if value == 0 {
        Err(format!("{name} must be at least 1"))
    } else {
        Ok(value)
    }
}

fn set_threads(threads: Option<usize>) -> Result<(), String> {
    if let Some(n) = threads {
        positive("--threads", n)?;
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .map_err(|e| format!("cannot start {n} threads: {e}"))?;
    }
    Ok(())
}

fn run(task: &str, mut flags: Flags) -> Result<(), String> {
    match task {
        "align-eval" => {
            let data = flags
                .value::<PathBuf>("--data")?
                .unwrap_or_else(default_data);
            let options = align_eval::Options {
                pairs_per_map: positive("--pairs", flags.value("--pairs")?.unwrap_or(25))?,
                maps: positive("--maps", flags.value("--maps")?.unwrap_or(2))?,
                seed: flags.value("--seed")?.unwrap_or(2015),
                source: flags
                    .value("--source")?
                    .unwrap_or(align_eval::PairSource::Rendered),
                out: flags
                    .value::<PathBuf>("--out")?
                    .unwrap_or_else(|| target_dir().join("align-eval")),
            };
            flags.finish()?;
            align_eval::run(&options)?;
            if align_real::data_present(&data) {
                align_real::run(&align_real::Options {
                    cases: REAL_CASES,
                    poses: REAL_POSES,
                    seed: REAL_SEED,
                    data,
                    out: options.out,
                    dump_pairs: 0,
                    only: None,
                    specs: Vec::new(),
                })
            } else {
                println!(
                    "align-eval: real-imagery table skipped: {} (landsat/ and brighton-beach/, \
                     beside the repository, not part of it) is absent; --data DIR to point at it",
                    data.display()
                );
                Ok(())
            }
        }
        "align-real" => {
            let options = align_real::Options {
                cases: positive("--cases", flags.value("--cases")?.unwrap_or(REAL_CASES))?,
                poses: positive("--poses", flags.value("--poses")?.unwrap_or(REAL_POSES))?,
                seed: flags.value("--seed")?.unwrap_or(REAL_SEED),
                data: flags
                    .value::<PathBuf>("--data")?
                    .unwrap_or_else(default_data),
                out: flags
                    .value::<PathBuf>("--out")?
                    .unwrap_or_else(|| target_dir().join("align-real")),
                dump_pairs: flags.value("--dump-pairs")?.unwrap_or(0),
                only: flags.value("--only")?,
                specs: flags.values("--spec")?,
            };
            flags.finish()?;
            align_real::run(&options)
        }
        "reproduce" => {
            let quick = flags.switch("--quick");
            let runs = flags
                .value("--runs")?
                .map(|n| positive("--runs", n))
                .transpose()?;
            set_threads(flags.value("--threads")?)?;
            let shard = flags
                .value::<String>("--shard")?
                .map(|s| s.parse::<reproduce::Shard>())
                .transpose()?;
            let only = flags.value::<String>("--only")?;
            let real_spec = flags
                .value::<String>("--real-spec")?
                .map(|text| {
                    toml::from_str::<motion_model::AlignerSpec>(&text)
                        .map_err(|e| format!("--real-spec {text:?}: {e}"))
                })
                .transpose()?;
            let out = flags
                .value::<PathBuf>("--out")?
                .unwrap_or_else(|| target_dir().join("reproduce"));
            flags.finish()?;
            reproduce::run(&reproduce::Options {
                quick,
                runs,
                shard,
                only,
                real_spec,
                out,
            })
        }
        "merge" => {
            set_threads(flags.value("--threads")?)?;
            let out = flags
                .value::<PathBuf>("--out")?
                .unwrap_or_else(|| target_dir().join("reproduce"));
            if let Some(flag) = flags.args.iter().find(|a| a.starts_with("--")) {
                return Err(format!("unknown argument `{flag}`"));
            }
            let partials: Vec<PathBuf> = flags.args.drain(..).map(PathBuf::from).collect();
            if partials.is_empty() {
                return Err("merge needs the directories (or files) of the partials".into());
            }
            reproduce::merge(&reproduce::MergeOptions { partials, out })
        }
        "bench-report" => {
            let out = flags
                .value::<PathBuf>("--out")?
                .unwrap_or_else(|| target_dir().join("bench-report"));
            flags.finish()?;
            bench_report::run(&out)
        }
        "check-reproduce" => {
            let dir = flags
                .args
                .first()
                .cloned()
                .ok_or("check-reproduce needs the output directory")?;
            flags.args.remove(0);
            flags.finish()?;
            check::run(std::path::Path::new(&dir))
        }
        "fuzz" => {
            let options = fuzz::Options {
                iterations: positive(
                    "--iterations",
                    flags.value("--iterations")?.unwrap_or(20_000),
                )?,
                seed: flags.value("--seed")?.unwrap_or(1),
                out: target_dir().join("fuzz"),
            };
            flags.finish()?;
            fuzz::run(&options)
        }
        other => Err(format!("unknown task `{other}`")),
    }
}

fn main() -> ExitCode {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    if args.is_empty() || args.iter().any(|a| a == "-h" || a == "--help") {
        println!("{USAGE}");
        return ExitCode::SUCCESS;
    }
    let task = args.remove(0);
    match run(&task, Flags { args }) {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("xtask {task}: {message}");
            eprintln!("{USAGE}");
            ExitCode::from(2)
        }
    }
}
