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
mod shard;
mod tables;
mod variants;

use std::path::PathBuf;
use std::time::Instant;

use nav_sim::RunStatus;

pub use shard::Shard;

use crate::output::OutDir;
use crate::plot;
use runs::Flown;
use variants::Variant;

/// Options of the task.
pub struct Options {
    pub quick: bool,
    pub runs: Option<usize>,
    /// Fly only this shard's pairs and write its partial (see [`merge`]).
    pub shard: Option<Shard>,
    /// Fly only the variants whose name contains this text (exploration:
    /// the tables and results.json hold those variants, the figures are
    /// skipped); not with `shard`.
    pub only: Option<String>,
    /// The aligner of the real pairs' `default` variants instead of the
    /// navigation preset's (`nav_sim::Scenario::real`), e.g. an opt-in
    /// under trial; results.json records the spec that flew.
    pub real_spec: Option<motion_model::AlignerSpec>,
    pub out: PathBuf,
}

/// Options of `merge`.
pub struct MergeOptions {
    /// Partials, or directories holding them.
    pub partials: Vec<PathBuf>,
    pub out: PathBuf,
}

/// Run the whole task (or one shard of it).
pub fn run(options: &Options) -> Result<(), String> {
    variants::real_ecc_plane()?;
    let mut all = variants::variants();
    if let Some(spec) = options.real_spec {
        spec.validate().map_err(|e| format!("--real-spec: {e}"))?;
        for v in all.iter_mut().filter(|v| v.is_real_default()) {
            v.aligner = spec;
        }
    }
    if let Some(only) = &options.only {
        if options.shard.is_some() {
            return Err(
                "--only cannot be combined with --shard (a merge needs every variant)".into(),
            );
        }
        all.retain(|v| v.name.contains(only.as_str()));
        if all.is_empty() {
            return Err(format!("--only {only:?}: no variant's name contains it"));
        }
    }
    run_with(&all, options)
}

/// [`run`] over the given variants (the tests fly a few).
fn run_with(variants: &[Variant], options: &Options) -> Result<(), String> {
    let started = Instant::now();
    let runs = options.runs.unwrap_or(if options.quick { 2 } else { 100 });
    let out = OutDir::claim(&options.out)?;
    let total = runs * variants.len();
    let pairs = options.shard.map_or(0..total, |s| s.pairs(total));
    let shard_note = options
        .shard
        .map_or_else(String::new, |s| format!(" (shard {s}: pairs {pairs:?})"));
    eprintln!(
        "reproduce: {} variants × {runs} runs = {total} navigation runs of 75 steps{shard_note} on {} threads",
        variants.len(),
        rayon::current_num_threads()
    );
    let flown = runs::fly_pairs(variants, pairs.clone())?;
    let compute_seconds = started.elapsed().as_secs_f64();
    let timing = format!(
        "{} runs in {compute_seconds:.1} s ({:.1} ms per run per thread)",
        pairs.len(),
        compute_seconds * 1e3 * rayon::current_num_threads() as f64 / pairs.len().max(1) as f64,
    );
    if let Some(shard) = options.shard {
        let sweep = shard::SweepOptions {
            runs_per_variant: runs,
            quick: options.quick,
        };
        let path = shard::write_partial(&out, shard, &sweep, variants, flown)?;
        println!("{timing}; partial in {}", path.display());
        return Ok(());
    }
    let figures = options.only.is_none();
    write_outputs(&out, variants, runs, flown, figures)?;
    if !figures {
        println!("figures skipped: --only flew some of the variants");
    }
    println!("{timing}; outputs in {}", out.root().display());
    Ok(())
}

/// `cargo xtask merge DIR…`: the tables, figures and results.json of the
/// sweep whose shards' partials are under `DIR…`, byte for byte those of an
/// unsharded run.
pub fn merge(options: &MergeOptions) -> Result<(), String> {
    merge_with(&variants::variants(), options)
}

fn merge_with(variants: &[Variant], options: &MergeOptions) -> Result<(), String> {
    let merged = shard::read_partials(&options.partials, variants)?;
    let out = OutDir::claim(&options.out)?;
    let total = merged.flown.len();
    write_outputs(
        &out,
        variants,
        merged.options.runs_per_variant,
        merged.flown,
        true,
    )?;
    println!(
        "merged {} shards ({total} runs); outputs in {}",
        merged.shards,
        out.root().display()
    );
    Ok(())
}

/// How long flying a set of reproduce runs took.
pub struct TimedRuns {
    pub variants: usize,
    pub runs: usize,
    pub threads: usize,
    pub seconds: f64,
}

/// Fly `runs_per_variant` runs of every variant (maps included, on every
/// thread) and time it; for `bench-report`.
pub fn time_quick_runs(runs_per_variant: usize) -> Result<TimedRuns, String> {
    let variants = variants::variants();
    let total = runs_per_variant * variants.len();
    let started = Instant::now();
    let flown = runs::fly_pairs(&variants, 0..total)?;
    let seconds = started.elapsed().as_secs_f64();
    if let Some(Err(e)) = flown.iter().find(|f| f.is_err()) {
        return Err(format!("a reproduce run failed: {e}"));
    }
    Ok(TimedRuns {
        variants: variants.len(),
        runs: total,
        threads: rayon::current_num_threads(),
        seconds,
    })
}

/// Everything after the flying, shared by an unsharded run and `merge`:
/// `flown` holds every pair in run-major order.
fn write_outputs(
    out: &OutDir,
    variants: &[Variant],
    runs: usize,
    flown: Vec<Flown>,
    figures: bool,
) -> Result<(), String> {
    plot::register_font()?;
    let (rows, run0) = runs::collect(variants, flown)?;
    let summaries: Vec<runs::VariantSummary> = variants
        .iter()
        .map(|v| runs::summarise_variant(v, rows.get(&v.name).map_or(&[][..], Vec::as_slice)))
        .collect();
    let markdown = tables::write_tables(out, runs, &rows, &run0, &summaries)?;
    if figures {
        figures::write_figures(out, &run0, &summaries, &rows)?;
    }

    println!("{markdown}");
    let left = run0
        .values()
        .filter(|r| matches!(r.status, RunStatus::LeftMap { .. }))
        .count();
    if left > 0 {
        println!("note: {left} default-seed runs left the map");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;
    use std::fs;
    use std::path::Path;

    use super::*;

    /// Every file of `dir` (name → bytes).
    fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
        fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.is_file())
            .map(|p| {
                let name = p.file_name().unwrap().to_string_lossy().into_owned();
                (name, fs::read(&p).unwrap())
            })
            .collect()
    }

    fn options(runs: usize, shard: Option<Shard>, out: PathBuf) -> Options {
        Options {
            quick: false,
            runs: Some(runs),
            shard,
            only: None,
            real_spec: None,
            out,
        }
    }

    fn merge_into(variants: &[Variant], partials: &[&Path], out: &Path) -> Result<(), String> {
        merge_with(
            variants,
            &MergeOptions {
                partials: partials.iter().map(|p| p.to_path_buf()).collect(),
                out: out.to_path_buf(),
            },
        )
    }

    /// A tiny sweep (the three main variants × 2 runs) split 2 and 3 ways
    /// and merged gives every output of the unsharded run byte for byte;
    /// missing, duplicate and mismatched shards are refused by name.
    #[test]
    fn merged_shards_give_the_unsharded_outputs_byte_for_byte() {
        let base = std::env::temp_dir().join(format!("xtask-shard-{}", std::process::id()));
        let _ = fs::remove_dir_all(&base);
        let variants: Vec<Variant> = variants::variants()
            .into_iter()
            .filter(|v| v.group == "main")
            .collect();
        assert_eq!(variants.len(), 3);
        let runs = 2;
        let whole = base.join("whole");
        run_with(&variants, &options(runs, None, whole.clone())).unwrap();
        let expected = files(&whole);
        assert!(expected.contains_key("results.json"));
        assert!(expected.contains_key("figure1-entropy-images.png"));

        for count in [2, 3] {
            // 2 ways into one shared directory, 3 ways into one directory each
            let dirs: Vec<PathBuf> = (0..count)
                .map(|i| {
                    if count == 2 {
                        base.join("two")
                    } else {
                        base.join(format!("three-{i}"))
                    }
                })
                .collect();
            for (index, dir) in dirs.iter().enumerate() {
                let shard = Shard { index, count };
                run_with(&variants, &options(runs, Some(shard), dir.clone())).unwrap();
                assert!(dir.join(shard.file_name()).is_file());
            }
            let merged = base.join(format!("merged-{count}"));
            let partials: Vec<&Path> = dirs.iter().map(PathBuf::as_path).collect();
            merge_into(&variants, &partials, &merged).unwrap();
            let got = files(&merged);
            assert_eq!(
                got.keys().collect::<Vec<_>>(),
                expected.keys().collect::<Vec<_>>()
            );
            for (name, bytes) in &expected {
                assert!(&got[name] == bytes, "{count} shards: {name} differs");
            }
        }

        let three: Vec<PathBuf> = (0..3).map(|i| base.join(format!("three-{i}"))).collect();
        let out = base.join("refused");
        let error = merge_into(&variants, &[&three[0], &three[2]], &out).unwrap_err();
        assert!(error.contains("missing shard 1/3"), "{error}");
        // the same file twice is one partial; a copy of it is a duplicate
        let copy = base.join("copy");
        fs::create_dir_all(&copy).unwrap();
        fs::copy(
            three[1].join("partial-1-of-3.json"),
            copy.join("partial-1-of-3.json"),
        )
        .unwrap();
        let error = merge_into(&variants, &[&three[0], &three[1], &copy], &out).unwrap_err();
        assert!(error.contains("shard 1/3 given twice"), "{error}");
        let two = base.join("two");
        let error = merge_into(&variants, &[&two, &three[0]], &out).unwrap_err();
        assert!(error.contains("different splits"), "{error}");
        // a shard of another sweep (other runs per variant)
        let other = base.join("other");
        fs::create_dir_all(&other).unwrap();
        let mut partial: serde_json::Value =
            serde_json::from_slice(&fs::read(three[1].join("partial-1-of-3.json")).unwrap())
                .unwrap();
        partial["options"]["runs_per_variant"] = 100.into();
        fs::write(
            other.join("partial-1-of-3.json"),
            serde_json::to_vec(&partial).unwrap(),
        )
        .unwrap();
        let error = merge_into(&variants, &[&three[0], &other, &three[2]], &out).unwrap_err();
        assert!(error.contains("different sweeps"), "{error}");
        // a build with other variants
        let error = merge_into(&variants[..2], &[&two], &out).unwrap_err();
        assert!(error.contains("variants differ"), "{error}");
        let error = merge_into(&variants, &[&base], &out).unwrap_err();
        assert!(error.contains("holds no partial"), "{error}");
        assert!(!out.join("results.json").exists());
        fs::remove_dir_all(&base).unwrap();
    }
}
