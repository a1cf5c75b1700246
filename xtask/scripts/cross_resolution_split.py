#!/usr/bin/env python3
"""The default row's cross-resolution column of `cargo xtask align-real` runs, split by how
alike the two bands are: median max-corner error and failures (> 2 px) per seed, over the
pairs whose bands cover about the same wavelengths (Landsat 8 panchromatic, 0.50-0.68 um,
against its red or green band; Olinda bands 3 vs 2 and 5 vs 7) and over the others (Landsat 7
panchromatic, 0.52-0.90 um, which includes the near-infrared, against its green and red bands;
Olinda red vs near-infrared, band 3 vs 4). The split is by the bands' spectra, chosen after
looking at the per-case errors, not by the errors themselves.

    for s in 2026 2027 2028 2029; do
      cargo xtask align-real --seed $s --only 'default: global' --out target/ar-seed$s
    done
    python3 xtask/scripts/cross_resolution_split.py target/ar-seed2026 target/ar-seed2027 ...

`--method PREFIX` splits the rows whose method starts with PREFIX instead (of a full run,
e.g. `--method 'identity / ecc affine'`, `--method 'local-norm / ecc similarity'`)."""
import csv, math, os, statistics, sys

args = sys.argv[1:]
method = "default: global"
if len(args) >= 2 and args[0] == "--method":
    method, args = args[1], args[2:]


def error(row):
    try:
        return float(row["error_px"])
    except ValueError:
        return math.inf


def unlike(case):
    return case.startswith("L7 B8") or "band 3 vs 4" in case


def summary(rows):
    errors = [error(r) for r in rows]
    if not errors:
        return "none"
    failures = sum(e > 2.0 for e in errors)
    return f"{statistics.median(errors):.3f} px median, {failures}/{len(errors)} failures"


for run in args:
    with open(os.path.join(run, "real.csv"), newline="") as f:
        rows = [
            r
            for r in csv.DictReader(f)
            if r["method"].startswith(method) and r["column"] == "cross-resolution"
        ]
    alike = [r for r in rows if not unlike(r["case"])]
    other = [r for r in rows if unlike(r["case"])]
    print(f"{run}: all {summary(rows)}; alike bands {summary(alike)}; unlike bands {summary(other)}")
