#!/usr/bin/env python3
"""Why the forest strip of the consecutive-frames column fails (README "Real imagery"): for each
consecutive Brighton Beach pair at 500x281 (INTER_AREA), the zero-mean NCC of the two frames over
their overlap at the SIFT + RANSAC warp of `SIFT_REFERENCE` (read from crates/global-align/tests/support/mod.rs),
on the raw frames and on a normalised gradient magnitude (central differences, |grad I|^2 over its
31x31 box mean, square root: entropy_image::GradientMagnitude's form), and where the raw frames'
overlap-normalised correlation peaks (translation only, 2x-reduced frames):

    target/py-venv/bin/python xtask/scripts/consecutive_layers.py [../shared/data/brighton-beach]

(the venv of crates/beenav-py/scripts/test.sh has numpy and opencv-python-headless)."""
import math
import os
import re
import sys
import numpy as np, cv2

root = sys.argv[1] if len(sys.argv) > 1 else '../shared/data/brighton-beach'
SUPPORT = os.path.join(os.path.dirname(__file__), '../../crates/global-align/tests/support/mod.rs')


def sift_reference():
    """`SIFT_REFERENCE` as the Rust tests hold it: `[scale, rotation deg, tx, ty]` per pair."""
    text = open(SUPPORT).read()
    body = re.search(r'SIFT_REFERENCE: \[\[f64; 4\]; 15\] = \[(.*?)\];', text, re.S)
    if body is None:
        sys.exit(f'no SIFT_REFERENCE in {SUPPORT}')
    return [[float(v) for v in row.split(',')] for row in re.findall(r'\[([^\[\]]+)\]', body.group(1))]


SIFT = sift_reference()
PAIRS = [n for strip in (range(18, 23), range(24, 29), range(30, 35)) for n in strip]


def load(n):
    im = cv2.imread(f'{root}/small/DJI_00{n}.png', cv2.IMREAD_GRAYSCALE)
    if im is None:
        sys.exit(f'cannot read {root}/small/DJI_00{n}.png')
    return cv2.resize(im, (500, 281), interpolation=cv2.INTER_AREA).astype(np.float64)


def gradient(im, radius=15):
    gx, gy = np.zeros_like(im), np.zeros_like(im)
    gx[:, 1:-1] = (im[:, 2:] - im[:, :-2]) / 2
    gy[1:-1, :] = (im[2:, :] - im[:-2, :]) / 2
    m = gx * gx + gy * gy
    e = cv2.boxFilter(m, -1, (2 * radius + 1, 2 * radius + 1), borderType=cv2.BORDER_REPLICATE)
    return np.sqrt(m / (e + 1e-3 * m.mean()))


def ncc_at(a, b, warp):
    """NCC of a(x) and b(warp(x)) over the pixels whose warp lies inside b."""
    h, w = a.shape
    bw = cv2.warpAffine(b, warp, (w, h), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                        borderMode=cv2.BORDER_CONSTANT, borderValue=np.nan)
    mask = ~np.isnan(bw)
    x, y = a[mask] - a[mask].mean(), bw[mask] - bw[mask].mean()
    return float(np.dot(x, y) / math.sqrt(np.dot(x, x) * np.dot(y, y)))


def overlap_peak(a, b, min_overlap=0.25):
    """The overlap-normalised correlation's strongest shift (live = ref shifted by t)."""
    h, w = a.shape
    shape = (2 * h, 2 * w)
    corr = lambda p, q: np.fft.irfft2(np.conj(np.fft.rfft2(p, shape)) * np.fft.rfft2(q, shape), shape)
    ones = np.ones_like(a)
    a, b = a - a.mean(), b - b.mean()
    n = np.maximum(np.round(corr(ones, ones)), 1)
    sa, sb, saa, sbb, sab = corr(a, ones), corr(ones, b), corr(a * a, ones), corr(ones, b * b), corr(a, b)
    r = (sab - sa * sb / n) / np.sqrt(np.maximum(saa - sa * sa / n, 1e-9) * np.maximum(sbb - sb * sb / n, 1e-9))
    r[n < min_overlap * h * w] = -2
    j, i = np.unravel_index(np.argmax(r), r.shape)
    return (i - 2 * w if i >= w else i, j - 2 * h if j >= h else j), float(r.max())


print('pair     SIFT (tx, ty)     NCC at SIFT: raw  gradient   raw overlap-NCC peak (tx, ty) ncc')
for n, (s, rot, tx, ty) in zip(PAIRS, SIFT):
    a, b = load(n), load(n + 1)
    h, w = a.shape
    cx, cy = (w - 1) / 2, (h - 1) / 2
    c, sn = s * math.cos(math.radians(rot)), s * math.sin(math.radians(rot))
    # the reference point x (centred) lies at s R x + t in the live frame
    warp = np.array([[c, -sn, cx + tx - (c * cx - sn * cy)], [sn, c, cy + ty - (sn * cx + c * cy)]])
    raw, grad = ncc_at(a, b, warp), ncc_at(gradient(a), gradient(b), warp)
    small = lambda im: cv2.resize(im, (w // 2, h // 2), interpolation=cv2.INTER_AREA)
    (px, py), peak = overlap_peak(small(a), small(b))
    print(f'{n}->{n + 1}  ({tx:6.1f}, {ty:6.1f})        {raw:5.2f}  {grad:5.2f}        ({2 * px:5d}, {2 * py:5d}) {peak:5.2f}')
