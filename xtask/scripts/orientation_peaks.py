#!/usr/bin/env python3
"""Which gradient representation peaks closest to the truth across bands and sensors? For each
small-warp case dumped by `cargo xtask align-real --dump-pairs 36 --out target/ar-dump`, the live
window is warped back by its truth and the correlation is scanned over shifts of -3..3 px in
0.25 px steps, for: gradient magnitude (`gm`, zero-mean NCC), the doubled-angle gradient
orientation (gx^2 - gy^2, 2 gx gy) normalised by |g|^2 + median (`oc2`) and unnormalised
(`oc2w`), and raw intensity (`int`, |NCC|). Prints per case `rep:NCC at the truth/peak offset
px`, then per column the median peak offset and the count above 1 px:

    target/py-venv/bin/python xtask/scripts/orientation_peaks.py

(the venv of crates/beenav-py/scripts/test.sh has numpy and opencv-python-headless). Session 7
(2026-12-22): `oc2w` peaked nearest (cross-band median 0.0 px / 0 of 24 above 1 px, against
`gm` 0.125 / 1; cross-resolution 0.25 / 0 against 0.25 / 1; cross-sensor/year 0.25 against
0.43), a hint for a two-channel orientation ECC; translation only, 8-bit dumps."""
import sys, numpy as np, cv2
d = '/work/main/target/ar-dump/pairs'
rows = [l.split('\t') for l in open(f'{d}/truth.tsv').read().splitlines()[1:]]
def load(p): return cv2.imread(p, cv2.IMREAD_UNCHANGED).astype(np.float32)/255.0
def grads(a, s=1.0):
    a = cv2.GaussianBlur(a, (0,0), s)
    gx = cv2.Sobel(a, cv2.CV_32F, 1, 0, ksize=3)/8; gy = cv2.Sobel(a, cv2.CV_32F, 0, 1, ksize=3)/8
    return gx, gy
def reps(a):
    gx, gy = grads(a)
    m2 = gx*gx+gy*gy; z = (gx+1j*gy)**2
    eps = np.median(m2)
    return {'gm': [np.sqrt(m2)], 'oc2': [ (z/(m2+eps)).real, (z/(m2+eps)).imag ],
            'oc2w': [z.real, z.imag], 'int': [a]}
def shift(img, dx, dy):
    M = np.float32([[1,0,dx],[0,1,dy]])
    return cv2.warpAffine(img, M, (img.shape[1], img.shape[0]), flags=cv2.INTER_LINEAR|cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REPLICATE)
def ncc(A, B, m, zero_mean):
    num = 0; na = 0; nb = 0
    for a, b in zip(A, B):
        a = a[m]; b = b[m]
        if zero_mean: a = a - a.mean(); b = b - b.mean()
        num += (a*b).sum(); na += (a*a).sum(); nb += (b*b).sum()
    return num/np.sqrt(na*nb)
grid = np.arange(-3, 3.01, 0.25)
res = {}
for r in rows:
    id_, col = r[0], r[1]
    if col not in ('cross-band', 'cross-sensor/year', 'cross-resolution'): continue
    t = np.array([float(v) for v in r[2:8]])
    ref, live = load(f'{d}/{id_}_ref.png'), load(f'{d}/{id_}_live.png')
    h, w = ref.shape
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    xc, yc = xs-(w-1)/2, ys-(h-1)/2
    mx = xs + t[0]*xc + t[1]*yc + t[2]; my = ys + t[3]*xc + t[4]*yc + t[5]
    la = cv2.remap(live, mx.astype(np.float32), my.astype(np.float32), cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    R, L = reps(ref), reps(la)
    m = np.zeros_like(ref, bool); b = 8; m[b:-b, b:-b] = True
    out = []
    for k in R:
        zm = k in ('gm', 'int')
        best = (-9, 0, 0); c0 = None
        for dy in grid:
            for dx in grid:
                v = ncc(R[k], [shift(x, dx, dy) for x in L[k]], m, zm)
                if k == 'int': v = abs(v)
                if dx == 0 and dy == 0: c0 = v
                if v > best[0]: best = (v, dx, dy)
        out.append(f"{k}:{c0:.2f}/{np.hypot(best[1],best[2]):.2f}")
        res.setdefault((col, k), []).append(np.hypot(best[1], best[2]))
    print(f"{col[:10]:10} {id_:22} " + "  ".join(out), flush=True)
for (col, k), v in sorted(res.items()):
    v = np.array(v); print(col, k, 'median peak err', np.median(v).round(3), '>1px', (v > 1).sum(), 'of', len(v))
