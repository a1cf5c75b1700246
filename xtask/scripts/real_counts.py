#!/usr/bin/env python3
"""Failure, silent-failure and false-alarm counts of two `cargo xtask align-real` runs, per
(method, column) where they differ, then the totals over all methods (`a`, `b`) and over the
default row (`da`, `db`):

    python3 xtask/scripts/real_counts.py OLD/real.csv NEW/real.csv

A failure is an error above the column's tolerance (2 px; 5 px on the consecutive frames);
silent = a failure with status `ok`; fa = a good case not `ok`; amb = status `ambiguous`.
Session 8: the peak-sharpness check, `deb7ef6`'s run against `main`'s: silent 265 -> 225,
fa 129 -> 129, default row unchanged."""
import collections, csv, sys


def tolerance(column):
    """The failure bound of a column, px."""
    return 5.0 if column.startswith('consecutive') else 2.0


def stats(rows):
    """(fails, silent, fa, good, amb) of one (method, column)'s rows."""
    fails = silent = fa = good = amb = 0
    for r in rows:
        bad, ok = float(r['error_px']) > tolerance(r['column']), r['status'] == 'ok'
        fails += bad
        silent += bad and ok
        fa += (not bad) and not ok
        good += not bad
        amb += r['status'].startswith('ambiguous')
    return fails, silent, fa, good, amb


def load(p):
    d = {}
    for r in csv.DictReader(open(p)):
        d.setdefault((r['method'], r['column']), []).append(r)
    return d


if __name__ == '__main__':
    A = load(sys.argv[1]); B = load(sys.argv[2])
    tot = collections.Counter()
    for k in A:
        sa, sb = stats(A[k]), stats(B.get(k, []))
        if sa != sb:
            print(f"{k[0][:40]:40s} {k[1][:14]:14s} fails/silent/FA/good/amb {sa} -> {sb}")
        for i, n in enumerate(['fails', 'silent', 'fa', 'good', 'amb']):
            tot[(n, 'a')] += sa[i]; tot[(n, 'b')] += sb[i]
            if k[0].startswith('default: global'):  # the default row
                tot[(n, 'da')] += sa[i]; tot[(n, 'db')] += sb[i]
    print({k: v for k, v in sorted(tot.items())})
