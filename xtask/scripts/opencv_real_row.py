#!/usr/bin/env python3
"""OpenCV's findTransformECC (affine; one level and 4-level pyramid) on the real-imagery
cases, as rows of `cargo xtask align-real`'s table (README "Real imagery"):

    cargo xtask align-real --dump-pairs 36 --out target/ar-dump
    python3 -m venv target/peers-venv && target/peers-venv/bin/pip install numpy opencv-python-headless
    target/peers-venv/bin/python xtask/scripts/opencv_real_row.py target/ar-dump/pairs [../shared/tools/opencv_peers.py]

The peers are those of ../shared/tools/opencv_peers.py (its functions are loaded, not copied).
Cell: median max-corner error px / failures (> 2 px, > 5 px on consecutive frames, or a throw) /
throws (OpenCV has no status: a throw is its only flag) / — of the good ones."""
import sys, statistics
import numpy as np, cv2
src = open(sys.argv[2] if len(sys.argv) > 2 else '../shared/tools/opencv_peers.py').read()
exec(src[:src.index('ref, live = load')])
d = sys.argv[1]
cols = {}
order = []
for line in open(f'{d}/truth.tsv').read().splitlines()[1:]:
    f = line.split('\t'); id_, col = f[0], f[1]; t = np.array([float(v) for v in f[2:8]])
    ref, live = load(f'{d}/{id_}_ref.png'), load(f'{d}/{id_}_live.png')
    h, w = ref.shape
    if col not in cols: cols[col] = {k: [] for k in ('ecc', 'ecc-pyramid')}; order.append(col)
    for name, lv in (('ecc', 1), ('ecc-pyramid', 4)):
        try:
            a = np.array(ecc(ref, live, lv)); e = a - t
            err = max(np.hypot(e[0]*x + e[1]*y + e[2], e[3]*x + e[4]*y + e[5]) for x in (-w/2, w/2) for y in (-h/2, h/2))
            if not np.isfinite(err): err = float('inf')
        except cv2.error:
            err = float('inf')
        cols[col][name].append(err)
for name in ('ecc', 'ecc-pyramid'):
    cells = []
    for col in order:
        errs = cols[col][name]; tol = 5.0 if col.startswith('consecutive') else 2.0
        fail = sum(e > tol for e in errs); thrown = sum(e == float('inf') for e in errs)
        cells.append(f'{statistics.median(errs):.3f} / {fail} / {thrown} / — of {len(errs) - fail}')
    print(f'| OpenCV findTransformECC {name} (affine) | ' + ' | '.join(cells) + ' |')
print('columns: ' + ', '.join(order))
