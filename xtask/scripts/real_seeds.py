#!/usr/bin/env python3
"""Failures, silent failures and false alarms of the default rows of several `cargo xtask
align-real` runs (one per seed), side by side: how the thresholds chosen on seed 2026 hold on
poses and windows they were not chosen on.

    for s in 2026 2027 2028 2029; do
      cargo xtask align-real --seed $s --spec 'ecc_plane = "orientation"' --out target/ar-seed$s
    done
    python3 xtask/scripts/real_seeds.py target/ar-seed2026 target/ar-seed2027 ...
    python3 xtask/scripts/real_seeds.py --rows spec: target/ar-seed2026 ...   # the --spec rows

A failure is an error above the column's tolerance (2 px; 5 px on the consecutive frames, whose
15 pairs are the same for every seed); silent = a failure with status `ok`; fa = a good case not
`ok`. The last lines count, over all methods, the `ambiguous` verdicts (peak-sharpness check) on
good estimates and the `ok` estimates more than 16 px off, by method."""
import collections, csv, os, sys

from real_counts import stats, tolerance

# --rows PREFIX: count the rows whose method starts with PREFIX instead of the `default*` ones
# (e.g. --rows spec: for the rows of `align-real --spec`)
args = sys.argv[1:]
prefix = 'default'
if len(args) >= 2 and args[0] == '--rows':
    prefix, args = args[1], args[2:]

for d in args:
    rows = list(csv.DictReader(open(os.path.join(d, 'real.csv'))))
    per = collections.defaultdict(list)
    for r in rows:
        per[r['method']].append(r)
    print(d)
    for m, mine in per.items():
        if m.startswith(prefix):
            fail, silent, fa, good, _ = stats(mine)
            print(f"  {m[:62]:62s} fail {fail:3d}  silent {silent:2d}  "
                  f"fa {fa:2d}/{good} ({100 * fa / max(good, 1):.1f} %)")
    amb_good = sum(float(r['error_px']) <= tolerance(r['column'])
                   and r['status'].startswith('ambiguous') for r in rows)
    far = collections.Counter(r['method'] for r in rows
                              if float(r['error_px']) > 16 and r['status'] == 'ok')
    print(f"  ambiguous on good estimates: {amb_good};  ok > 16 px: {dict(far)}")
