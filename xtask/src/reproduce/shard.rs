//! Sharding: `reproduce --shard I/N` flies only its share of the
//! (variant, run) pairs and writes a partial; `merge DIR…` reads the N
//! partials back and hands the whole, in order, to the same tables and
//! figures as an unsharded run.
//!
//! The pairs are numbered run-major, `k = r · variants + v` (the order an
//! unsharded run collects them in), and shard `I` of `N` (I counts from 0,
//! as `SLURM_ARRAY_TASK_ID` and `JOB_COMPLETION_INDEX` do) takes the
//! contiguous block `⌊I·total/N⌋ .. ⌊(I+1)·total/N⌋`: every pair exactly
//! once, shard sizes within one of each other, and a shard builds the
//! procedural map of only the few runs its block touches.
//!
//! A partial holds the options (so merge can check that the shards agree),
//! the variants as serialized by this build, its block, and every flown
//! pair in full — the scenario and the whole `RunResult` (or the error) —
//! so anything the tables and figures read from a run flows through merge
//! unchanged. Numbers survive the JSON exactly (`serde_json`'s
//! `float_roundtrip`); the shard reads its partial back before it reports
//! success, so a value that would not survive (a non-finite number) fails
//! there, on the machine that flew it.

use std::fmt;
use std::fs;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::runs::Flown;
use super::variants::Variant;
use crate::output::OutDir;

/// What a partial says it is (bumped when the layout changes).
const FORMAT: &str = "beenav-reproduce-partial/1";

/// Shard `index` of `count` (index counts from 0).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// The block of pair indices of this shard out of `total` pairs.
    pub fn pairs(self, total: usize) -> Range<usize> {
        let bound = |i: usize| (i as u128 * total as u128 / self.count as u128) as usize;
        bound(self.index)..bound(self.index + 1)
    }

    /// The partial's file name, `partial-I-of-N.json`.
    pub fn file_name(self) -> String {
        format!("partial-{}-of-{}.json", self.index, self.count)
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = String;

    /// `I/N` with `0 ≤ I < N`.
    fn from_str(text: &str) -> Result<Self, String> {
        let bad = || format!("--shard {text}: expected I/N with 0 ≤ I < N (I counts from 0)");
        let (index, count) = text.split_once('/').ok_or_else(bad)?;
        let index: usize = index.trim().parse().map_err(|_| bad())?;
        let count: usize = count.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }
}

/// The options every shard of one sweep must share.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepOptions {
    pub runs_per_variant: usize,
    pub quick: bool,
}

/// One partial, as written to `partial-I-of-N.json`.
#[derive(Serialize, Deserialize)]
struct Partial {
    format: String,
    shard: Shard,
    options: SweepOptions,
    /// The variants of the build that flew it (merge compares them to its own).
    variants: serde_json::Value,
    /// The block of pair indices, `start..end`.
    pairs: Range<usize>,
    /// One entry per pair of the block, in order.
    flown: Vec<Flown>,
}

fn variants_json(variants: &[Variant]) -> Result<serde_json::Value, String> {
    serde_json::to_value(variants).map_err(|e| format!("cannot serialize the variants: {e}"))
}

/// Write the partial of `shard` into `out`; `flown` is its block, in order.
/// Reads it back and fails if it does not give the same runs.
pub fn write_partial(
    out: &OutDir,
    shard: Shard,
    options: &SweepOptions,
    variants: &[Variant],
    flown: Vec<Flown>,
) -> Result<PathBuf, String> {
    let pairs = shard.pairs(options.runs_per_variant * variants.len());
    if flown.len() != pairs.len() {
        return Err(format!(
            "shard {shard}: flew {} pairs, its block {pairs:?} has {}",
            flown.len(),
            pairs.len()
        ));
    }
    let partial = Partial {
        format: FORMAT.to_string(),
        shard,
        options: options.clone(),
        variants: variants_json(variants)?,
        pairs,
        flown,
    };
    let bytes = serde_json::to_vec(&partial)
        .map_err(|e| format!("shard {shard}: cannot serialize the partial: {e}"))?;
    let back: Partial = serde_json::from_slice(&bytes).map_err(|e| {
        format!(
            "shard {shard}: the partial does not read back ({e}); a non-finite number in a run?"
        )
    })?;
    if back.flown != partial.flown {
        return Err(format!(
            "shard {shard}: the partial does not read back to the same runs (a non-finite number?)"
        ));
    }
    out.write(&shard.file_name(), &bytes)
}

/// The partial files named by `paths`: each a `partial-*.json` file, or a
/// directory whose `partial-*.json` files are taken; each file once.
fn partial_files(paths: &[PathBuf]) -> Result<Vec<PathBuf>, String> {
    let is_partial = |p: &Path| {
        p.file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.starts_with("partial-") && n.ends_with(".json"))
    };
    let mut files = Vec::new();
    for path in paths {
        if path.is_dir() {
            let mut found: Vec<PathBuf> = fs::read_dir(path)
                .map_err(|e| format!("cannot read {}: {e}", path.display()))?
                .filter_map(|entry| entry.ok().map(|e| e.path()))
                .filter(|p| p.is_file() && is_partial(p))
                .collect();
            if found.is_empty() {
                return Err(format!(
                    "{} holds no partial-*.json (written by `reproduce --shard I/N`)",
                    path.display()
                ));
            }
            found.sort();
            files.extend(found);
        } else if path.is_file() {
            files.push(path.clone());
        } else {
            return Err(format!("{}: no such file or directory", path.display()));
        }
    }
    // the same file named twice (a directory and its file, `dir dir/`) is one partial
    let mut seen = std::collections::BTreeSet::new();
    files.retain(|f| seen.insert(fs::canonicalize(f).unwrap_or_else(|_| f.clone())));
    Ok(files)
}

/// What merge hands to the tables: the shared options and every pair, in
/// order.
pub struct Merged {
    pub options: SweepOptions,
    pub shards: usize,
    pub flown: Vec<Flown>,
}

/// Read and check the partials under `paths` against this build's
/// `variants`: one sweep (same format, options, variants and shard count),
/// every shard exactly once, each holding exactly its block.
pub fn read_partials(paths: &[PathBuf], variants: &[Variant]) -> Result<Merged, String> {
    let files = partial_files(paths)?;
    let ours = variants_json(variants)?;
    let mut partials: Vec<(PathBuf, Partial)> = Vec::with_capacity(files.len());
    for file in files {
        let bytes = fs::read(&file).map_err(|e| format!("cannot read {}: {e}", file.display()))?;
        let format = serde_json::from_slice::<serde_json::Value>(&bytes)
            .ok()
            .and_then(|v| v.get("format").and_then(|f| f.as_str()).map(str::to_owned));
        if format.as_deref() != Some(FORMAT) {
            return Err(format!(
                "{}: not a reproduce partial of this build (format {}, expected {FORMAT})",
                file.display(),
                format.unwrap_or_else(|| "missing".into())
            ));
        }
        let partial: Partial = serde_json::from_slice(&bytes)
            .map_err(|e| format!("{}: cannot parse the partial: {e}", file.display()))?;
        partials.push((file, partial));
    }
    let Some((first_file, first)) = partials.first() else {
        return Err("merge needs at least one partial".into());
    };
    let (count, options) = (first.shard.count, first.options.clone());
    for (file, p) in &partials {
        if p.shard.count != count {
            return Err(format!(
                "shards of different splits: {} is shard {} but {} is shard {}",
                first_file.display(),
                first.shard,
                file.display(),
                p.shard
            ));
        }
        if p.options != options {
            return Err(format!(
                "shards of different sweeps: {} has {:?} but {} has {:?}",
                first_file.display(),
                options,
                file.display(),
                p.options
            ));
        }
        if p.variants != ours {
            return Err(format!(
                "{}: its variants differ from this build's (flown by another version of beenav); \
                 merge with the build that flew the shards",
                file.display()
            ));
        }
    }
    let mut by_index: Vec<Option<(PathBuf, Partial)>> = (0..count).map(|_| None).collect();
    for (file, p) in partials {
        let slot = &mut by_index[p.shard.index];
        if let Some((earlier, _)) = slot {
            return Err(format!(
                "shard {} given twice: {} and {}",
                p.shard,
                earlier.display(),
                file.display()
            ));
        }
        *slot = Some((file, p));
    }
    let missing: Vec<String> = by_index
        .iter()
        .enumerate()
        .filter(|(_, slot)| slot.is_none())
        .map(|(i, _)| format!("{i}/{count}"))
        .collect();
    if !missing.is_empty() {
        return Err(format!(
            "missing shard{} {} ({} of {count} given)",
            if missing.len() == 1 { "" } else { "s" },
            missing.join(", "),
            count - missing.len()
        ));
    }
    let total = options.runs_per_variant * variants.len();
    let mut flown = Vec::with_capacity(total);
    for (file, p) in by_index.into_iter().flatten() {
        let expected = p.shard.pairs(total);
        if p.pairs != expected || p.flown.len() != expected.len() {
            return Err(format!(
                "{}: shard {} holds pairs {:?} ({} runs), expected {expected:?}",
                file.display(),
                p.shard,
                p.pairs,
                p.flown.len()
            ));
        }
        flown.extend(p.flown);
    }
    Ok(Merged {
        options,
        shards: count,
        flown,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn shard_parses_i_of_n_and_refuses_the_rest() {
        assert_eq!("0/2".parse(), Ok(Shard { index: 0, count: 2 }));
        assert_eq!("4/5".parse(), Ok(Shard { index: 4, count: 5 }));
        for bad in ["2/2", "1/0", "0", "a/2", "-1/2", "1/2/3", ""] {
            let error = bad.parse::<Shard>().err().unwrap_or_default();
            assert!(error.contains("expected I/N"), "{bad}: {error}");
        }
        assert_eq!(
            Shard { index: 1, count: 3 }.file_name(),
            "partial-1-of-3.json"
        );
    }

    proptest! {
        /// The N blocks tile 0..total in order: every pair exactly once,
        /// sizes within one of each other.
        #[test]
        fn shards_cover_every_pair_exactly_once(total in 0usize..5000, count in 1usize..300) {
            let mut seen = vec![0u32; total];
            let mut next = 0;
            let (low, high) = (total / count, total.div_ceil(count));
            for index in 0..count {
                let block = Shard { index, count }.pairs(total);
                prop_assert_eq!(block.start, next);
                prop_assert!(block.len() >= low && block.len() <= high);
                for k in block.clone() {
                    seen[k] += 1;
                }
                next = block.end;
            }
            prop_assert_eq!(next, total);
            prop_assert!(seen.iter().all(|&n| n == 1));
        }
    }
}
