#!/usr/bin/env python3
"""Failure, silent-failure and false-alarm counts of two `cargo xtask align-real` runs, per
(method, column) where they differ, then the totals over all methods (`a`, `b`) and over the
default row (`da`, `db`):

    python3 xtask/scripts/real_counts.py OLD/real.csv NEW/real.csv

A failure is an error above the column's tolerance (2 px; 5 px on the consecutive frames);
silent = a failure with status `ok`; fa = a good case not `ok`; amb = status `ambiguous`.
Session 8: the peak-sharpness check, `deb7ef6`'s run against `main`'s: silent 265 -> 225,
fa 129 -> 129, default row unchanged."""
import csv,sys,collections
def load(p):
    d={}
    for r in csv.DictReader(open(p)):
        d.setdefault((r['method'],r['column']),[]).append(r)
    return d
A=load(sys.argv[1]); B=load(sys.argv[2])
tot=collections.Counter()
for k in A:
    a=A[k]; b=B.get(k,[])
    def stats(rows):
        tol=5 if k[1].startswith('consecutive') else 2
        fails=sum(float(r['error_px'])>tol for r in rows)
        silent=sum(float(r['error_px'])>tol and r['status']=='ok' for r in rows)
        fa=sum(float(r['error_px'])<=tol and r['status']!='ok' for r in rows)
        good=sum(float(r['error_px'])<=tol for r in rows)
        amb=sum(r['status'].startswith('ambiguous') for r in rows)
        return fails,silent,fa,good,amb
    sa,sb=stats(a),stats(b)
    if sa!=sb: print(f"{k[0][:40]:40s} {k[1][:14]:14s} fails/silent/FA/good/amb {sa} -> {sb}")
    for i,n in enumerate(['fails','silent','fa','good','amb']):
        tot[(n,'a')]+=sa[i]; tot[(n,'b')]+=sb[i]
        if k[0].startswith('default: global'):  # the default row
            tot[(n,'da')]+=sa[i]; tot[(n,'db')]+=sb[i]
print({k:v for k,v in sorted(tot.items())})
