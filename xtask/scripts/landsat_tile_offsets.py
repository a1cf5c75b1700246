#!/usr/bin/env python3
"""How far apart are the Landsat tiles that share one grid? Whole-tile translations by OpenCV's
findTransformECC (MOTION_TRANSLATION, Gaussian 5, 200 iterations, eps 1e-6), on the intensities and
on Sobel gradient magnitudes, for every cross-year / cross-sensor pair of `cargo xtask align-real`
(README "Real imagery": why the cross-sensor/year grid truth is not exact below a pixel):

    target/py-venv/bin/python xtask/scripts/landsat_tile_offsets.py [../shared/data/landsat]

(the venv of crates/beenav-py/scripts/test.sh has numpy and opencv-python-headless). Prints one line
per pair: (tx, ty) in pixels, reference -> live, for both planes; a pair OpenCV cannot align prints
its error instead."""
import sys
import numpy as np, cv2

root = sys.argv[1] if len(sys.argv) > 1 else '../shared/data/landsat'
cv2.setLogLevel(0) if hasattr(cv2, 'setLogLevel') else None

def read(path):
    a = cv2.imread(path, cv2.IMREAD_UNCHANGED)
    if a is None:
        sys.exit(f'cannot read {path}')
    a = a.astype(np.float32)
    return (a - a.min()) / max(float(a.max() - a.min()), 1e-6)

def magnitude(a):
    return np.hypot(cv2.Sobel(a, cv2.CV_32F, 1, 0), cv2.Sobel(a, cv2.CV_32F, 0, 1))

def translation(ref, live):
    warp = np.eye(2, 3, dtype=np.float32)
    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 200, 1e-6)
    _, warp = cv2.findTransformECC(ref, live, warp, cv2.MOTION_TRANSLATION, crit, None, 5)
    return warp[0, 2], warp[1, 2]

l5 = f'{root}/l5-2000-2010'
l78 = f'{root}/l7-2001-l8-2013'
pairs = [(f'L5 B{b} 2000 vs 2010',
          f'{l5}/LT05_L1TP_167055_20000309_20161214_01_T1_B{b}.TIF',
          f'{l5}/LT51670552010352MLK00_B{b}.tif') for b in (1, 2, 3, 4, 5, 7)]
pairs += [(f'L7 B{b7} 2001 vs L8 B{b8} 2013',
           f'{l78}/LE07_L1TP_195025_20010730_20170204_01_T1_B{b7}.TIF',
           f'{l78}/LC08_L1TP_195025_20130707_20170503_01_T1_B{b8}.TIF')
          for b7, b8 in ((8, 8), (3, 4), (4, 5), (5, 6), (2, 3), (7, 7))]
for name, a, b in pairs:
    ref, live = read(a), read(b)
    cells = []
    for plane, f in (('intensity', lambda x: x), ('gradient', magnitude)):
        try:
            tx, ty = translation(f(ref), f(live))
            cells.append(f'{plane} ({tx:+.2f}, {ty:+.2f})')
        except cv2.error as e:
            cells.append(f'{plane}: {str(e).splitlines()[-1][:60]}')
    print(f'{name}: ' + '; '.join(cells))
