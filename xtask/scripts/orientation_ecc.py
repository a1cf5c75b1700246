#!/usr/bin/env python3
"""Multi-channel ECC prototype: does a gradient-ORIENTATION plane register real cross-band /
cross-resolution / cross-sensor pairs better than the gradient-MAGNITUDE plane of the default
aligner? (Session 8 research prototype, numpy + cv2; nothing in Rust.)

Data: the pairs dumped by `cargo xtask align-real --dump-pairs 36 --out target/ar-dump`
(`pairs/ID_ref.png`, `ID_live.png`, 16-bit, 0..65535 = 0..1, and `pairs/truth.tsv`: the truth
affine u = a1 x + a2 y + a3, v = a4 x + a5 y + a6 in centred pixels, reference -> live, the
convention of `beenav align --json`). Error = the largest displacement error over the window's
corners (+-w/2, +-h/2), as `corner_error` in xtask/src/align_real.rs; failure > 2 px. Case `ID-k`
is the k-th case of its column in real.csv, whose per-case errors of the Rust default
(`rust:default`), the default without its intensity refinement (`rust:no-refine`) and
`grad-mag / ecc affine` from the identity (`rust:gm-ecc`) are added to the table (`--real-csv`).

One ECC implementation for every representation: K planes, coarse to fine (2x pyramid by
cv2.pyrDown of the planes, up to 4 levels while the smaller side stays >= 16 px), affine,
forward-additive Evangelidis & Psarakis (2008) closed-form update over the stacked vector of the
K channels, each channel zero-meaned over the overlap (and the Jacobian's columns likewise: a
bias per channel, one common gain), steps clamped to 2 level px at the corners, a step that
lowers rho undone and halved (twice at most), a level ends when a step moves no corner more than
0.1 level px (coarse) / 0.01 px (finest), 30 iterations per level at most. Start: the identity
(small-warp columns), or with `--start-near-truth` the truth composed with a similarity error
(`--init-error deg,scale,dx,dy`, default 2 deg, 1.02, (1.5, -1) px: a stand-in for the global
stage). Reported as the affine (`aff`) and its nearest similarity (`sim`, as the default does).

Planes (all from one gradient, Scharr/32 after a Gaussian pre-blur `--sigma`, except `gmB`):
  gmB     beenav's own grad-mag plane (central differences, no blur, /sqrt(box-mean_r15 |g|^2 +
          1e-3 mean |g|^2), = entropy_image::GradientMagnitude): ties the prototype to Rust;
  gm, gmn |g|, and |g| with gmB's normalisation;
  oc2w    doubled-angle orientation (gx^2 - gy^2, 2 gx gy), unnormalised;
  oc2n    oc2w / (box-mean_r15 |g|^2 + eps): normalised by the local energy (|oc2n| = gmn^2);
  oc2c    Gaussian(2)-smoothed oc2w / (smoothed |g|^2 + eps): the coherence vector, |.| <= 1;
  A+B     the channels of both (e.g. gmB+oc2n: three channels).
Suffix `:r`: the warped live orientation channels (and their gradients) are rotated by -2 theta,
theta the rotation of the current warp, every iteration, the Jacobian including d/dtheta of that
remix; `:m` the same remix without the Jacobian term; none: no remix.

    target/py-venv/bin/python xtask/scripts/orientation_ecc.py [--sigma 0] [--reps gmB,oc2n:r,...]
        [--cols cross-band,...] [--cv] [--start-near-truth [--init-error 2,1.02,1.5,-1]]

`--cv` adds OpenCV findTransformECC (same pyramid, gaussFiltSize 1, identity start; a level where
it throws keeps the warp) on the gmB and gmn planes: the sanity check of the single-channel path.
Prints per case `method:aff/sim` errors, then per method and column: median max-corner error
aff/sim, failures (> 2 px) aff/sim, mean ms per pair (numpy; one process on a loaded 2-core box).

Session 8 runs (S = this script; each 3-15 min): `S --sigma 0 --reps
gmB,gmn,oc2w,oc2w:r,oc2n,oc2n:r,gmB+oc2n,gmB+oc2n:r --cv` (the table), `S --sigma 1 --cv` (all
the default reps), `S --sigma 0.5 ...`, `S --radius 7|3 --reps gmB,oc2n:r,gmB+oc2n:r --cols
cross-band,cross-sensor/year,cross-resolution`, `S --cols 'any yaw' --start-near-truth --reps
gmB,oc2n,oc2n:r,oc2n:m,gmB+oc2n,gmB+oc2n:r --cv`, the capture run `--start-near-truth
--init-error 4,1.03,5,-4`, and `--cols 'consecutive frames*' --start-near-truth`.

Session 8 results (2026-12-22, 2 cores shared, load 4-6), `--sigma 0 --cv` on the 172 small-warp
cases (24 per column, 28 cross-resolution), identity start; cells median aff/sim px, failures a/s:

  method        cross-band        cross-sensor/yr   cross-resol.      inverted    same sensor  gain-gamma  ms
  gmB           0.300/0.181 5/4   0.577/0.490 0/0   0.523/0.428 8/6   0.022/0.016 0.022/0.018 0.026/0.022 290
  cv:gmB        0.286/0.161 4/3   0.606/0.504 1/1   0.605/0.530 8/5   0.016/0.014 0.019/0.014 0.029/0.023  72
  gmn           0.242/0.147 5/5   0.586/0.495 0/0   0.435/0.345 8/5   0.022/0.017 0.020/0.015 0.026/0.019 302
  oc2w          0.374/0.249 3/2   0.681/0.477 5/1   0.691/0.465 4/4   0.021/0.013 0.021/0.014 0.025/0.019 452
  oc2w:r        0.319/0.208 5/4   0.643/0.447 5/2   0.695/0.433 3/3   0.018/0.011 0.019/0.012 0.025/0.021 502
  oc2n          0.250/0.162 1/1   0.570/0.400 1/0   0.697/0.422 2/1   0.021/0.015 0.017/0.011 0.019/0.014 405
  oc2n:r        0.277/0.194 1/1   0.586/0.403 1/1   0.680/0.405 2/1   0.018/0.014 0.017/0.011 0.017/0.015 464
  gmB+oc2n      0.295/0.204 0/0   0.550/0.397 1/0   0.637/0.386 1/0   0.020/0.015 0.017/0.010 0.019/0.016 609
  gmB+oc2n:r    0.260/0.188 0/0   0.568/0.399 1/0   0.636/0.399 1/0   0.018/0.015 0.018/0.011 0.018/0.015 641
  rust:default  0.148 3           0.450 0           0.270 6           0.009       0.006       0.009
  rust:no-refine 0.141 3          0.450 0           0.491 6           0.013       0.016       0.019
  rust:gm-ecc   0.243 4           0.556 1           0.653 9           0.018       0.023       0.026
(no failures in the last three columns for any method but cv:gmB, 1 inverted.) The pre-blur
matters: `--sigma 1` (the first run) gave oc2n:r 1/1, 0/0, 5/2 failures (a/s) and oc2c (smoothed
coherence) was the worst everywhere (cross-band 4/2, cross-sensor 7/2, cross-resolution 11/9);
`--sigma 0.5`: oc2n:r 1/1, 1/0, 3/1, gmB+oc2n:r 0/0, 1/1, 2/0. Hard cases, nearest-similarity
error px (rust:default | gmB | oc2n:r | gmB+oc2n:r):
  Olinda b4 vs 3/5 (cross-band 0 3 4 7 12 15 16 20 23): rust 0.20 0.58 0.63 215.8 1.76 1.09 8.94
    99.4 0.56 | gmB 0.28 0.51 0.50 20.2 14.2 1.69 5.23 9.75 0.30 | oc2n:r 0.32 0.28 0.67 0.29 0.35
    0.31 4.64 0.39 0.28 | gmB+oc2n:r 0.32 0.32 0.23 0.29 0.36 0.31 0.92 0.40 0.35;
  L7 B8 pan vs B3/B2 (cross-resolution 4-7, 18-21): rust 3.30 0.88 0.90 2.16 1.20 3.41 1.14 1.37
    | gmB 1.88 6.28 1.32 4.44 3.24 5.08 1.49 0.70 | oc2n:r 0.96 0.78 0.79 0.63 0.78 1.49 0.53 0.68
    | gmB+oc2n:r 0.97 0.78 0.80 0.77 0.88 1.29 0.56 0.68;
  Olinda b3 vs 4 at 2.2x (cross-resolution 12 13 26 27): rust 7.54 0.56 18.2 312.4 | gmB 0.57
    0.64 22.0 6.90 | oc2n:r 0.31 7.92 0.88 0.42 | gmB+oc2n:r 0.40 0.43 1.20 0.40.
Capture (`--start-near-truth --init-error 4,1.03,5,-4`, 6.4 px + 4 deg off the truth), failures
a/s cross-band, cross-sensor, cross-resolution: gmB 6/5, 5/5, 8/6; oc2n:r 1/1, 2/2, 2/1;
gmB+oc2n:r 0/0, 2/1, 2/0 -- the orientation basin is not narrower.
Channel remix: on the small-warp columns (|theta| <= 5 deg, 2 theta <= 10 deg) it changes nothing
beyond noise (above). From a rotated start it is essential: `--cols 'any yaw' --start-near-truth`
(any yaw 0-360 deg, start 2 deg / 1.02 / (1.5, -1) px off): gmB 0.083 px median sim, 0/36
failures; oc2n 17/36 and gmB+oc2n 17/36 failures without remix (the channels are off by 2 theta:
at theta = 90 deg they are negated); oc2n:r 0.052, gmB+oc2n:r 0.051, 0/36 (cv:gmB 0.080).
The remix's own Jacobian term (`:r` against `:m`) does not matter: any yaw oc2n:m 0.051, gmB+oc2n:m
0.052, 0/36. Consecutive drone frames (`--cols 'consecutive frames*' --start-near-truth`; the
SIFT truth has parallax, tolerance 5 px): median sim 4.62 / 4.53 / 4.51 px and > 5 px 5 / 6 / 6
of 15 for gmB / oc2n:r / gmB+oc2n:r (the extra two at 5.2-5.4 px; case 0 12.0 -> 3.1 px, case 4
23.2 -> 8.0): a wash against an inexact truth.
The energy normalisation box (`--radius`, all normalised planes) matters most. Failures a/s and
median sim px, cross-band / cross-sensor / cross-resolution:
  --radius 15: oc2n:r 1/1 0.194, 1/1 0.403, 2/1 0.405;   gmB+oc2n:r 0/0 0.188, 1/0 0.399, 1/0 0.399
  --radius 7:  oc2n:r 0/0 0.104, 0/0 0.392, 0/0 0.338;   gmB+oc2n:r 0/0 0.118, 0/0 0.394, 0/0 0.310
               (gmB at radius 7: 6/6 0.206, 0/0 0.454, 6/3 0.242)
  --radius 3:  oc2n:r 0/0 0.088, 0/0 0.429, 3/2 0.231;   gmB+oc2n:r 0/0 0.095, 0/0 0.412, 1/1 0.258
  oc2n:r --radius 5: 0/0 0.084, 0/0 0.418, 1/1 0.289; --radius 10: 0/0 0.155, 0/0 0.437, 1/0 0.353
  (a smooth optimum at 5-10, but chosen on these same cases: confirm on fresh ones).
  Capture at radius 7 (start 6.4 px + 4 deg off): oc2n:r 0/0, 1/1, 2/1 (gmB radius 15: 6/5, 5/5,
  8/6). Far offset from the rotated start: oc2n:r (radius 7) 0.051 px, 0/36; gmB 0.084, 0/36.
At radius 7 oc2n:r brings every hard case under 1 px (sim): Olinda b4 vs 3/5 0.13 0.39 0.23 0.33
0.23 0.26 0.31 0.37 0.47; L7 pan 0.78 0.84 0.62 0.45 0.61 0.68 0.51 0.61; Olinda b3 vs 4 at 2.2x
0.29 0.44 0.85 0.25; and on the other columns: inverted 0.011, same sensor 0.010, gain-gamma
0.012 px median sim, 0 failures (gmB radius 15: 0.016, 0.018, 0.022); any yaw from the rotated
start 0.050 px, 0/36 (gmB 0.083). Time: 1.1-2.2x gmB's per pair in numpy (2 channels; more
iterations on the 192-px far-offset pairs), the 3-channel 2.1-2.7x.
Recommendation: build the two-channel oc2n plane (Scharr, no pre-blur, doubled angle / box-mean
|g|^2 over radius 7 + 1e-3 mean) into the Rust ECC as a multi-channel plane, with the -2 theta
remix of the live channels (mandatory: the global stage hands ECC any rotation); the three-channel
gmB+oc2n buys nothing over it at radius 7. Then rerun `cargo xtask align-real` (all columns, with
the global stage and the intensity refinement, which this prototype does not model; the status
thresholds are calibrated on grad-mag's zncc and need recalibrating on the new plane).
"""
import sys, time, math, argparse
import numpy as np, cv2

SMALL = ['cross-band', 'cross-sensor/year', 'cross-resolution', 'inverted', 'same sensor', 'gain-gamma']


def load(p):
    a = cv2.imread(p, cv2.IMREAD_UNCHANGED)
    if a is None:
        sys.exit(f'cannot read {p}')
    return a.astype(np.float64) / (65535.0 if a.dtype == np.uint16 else 255.0)


def box_mean_clipped(a, r):
    """Mean over the (2r+1)^2 box clipped to the image (entropy_image's normalisation box)."""
    k = (2 * r + 1, 2 * r + 1)
    s = cv2.boxFilter(a, -1, k, normalize=False, borderType=cv2.BORDER_CONSTANT)
    n = cv2.boxFilter(np.ones_like(a), -1, k, normalize=False, borderType=cv2.BORDER_CONSTANT)
    return s / n


def gradients(img, sigma=1.0):
    a = cv2.GaussianBlur(img, (0, 0), sigma) if sigma > 0 else img
    gx = cv2.Scharr(a, cv2.CV_64F, 1, 0) / 32.0
    gy = cv2.Scharr(a, cv2.CV_64F, 0, 1) / 32.0
    return gx, gy


def beenav_gm(img, r=15):
    gx = np.empty_like(img); gy = np.empty_like(img)
    gx[:, 1:-1] = (img[:, 2:] - img[:, :-2]) / 2; gx[:, 0] = img[:, 1] - img[:, 0]; gx[:, -1] = img[:, -1] - img[:, -2]
    gy[1:-1] = (img[2:] - img[:-2]) / 2; gy[0] = img[1] - img[0]; gy[-1] = img[-1] - img[-2]
    m2 = gx * gx + gy * gy
    return np.sqrt(m2 / (box_mean_clipped(m2, r) + 1e-3 * m2.mean()))


def planes(img, rep, sigma=1.0, r=15):
    """(list of K planes, list of index pairs that are doubled-angle orientation channels)."""
    out, pairs = [], []
    gx, gy = gradients(img, sigma)
    m2 = gx * gx + gy * gy
    eps = 1e-3 * m2.mean() + 1e-30
    E = box_mean_clipped(m2, r) + eps
    c1, c2 = gx * gx - gy * gy, 2 * gx * gy
    for part in rep.split('+'):
        if part == 'gmB':
            out.append(beenav_gm(img, r))
        elif part == 'gm':
            out.append(np.sqrt(m2))
        elif part == 'gmn':
            out.append(np.sqrt(m2 / E))
        elif part == 'oc2w':
            pairs.append((len(out), len(out) + 1)); s = 1.0 / math.sqrt(np.mean(m2 * m2) + 1e-300)
            out += [c1 * s, c2 * s]          # scale only, so the numbers are O(1)
        elif part == 'oc2n':
            pairs.append((len(out), len(out) + 1)); out += [c1 / E, c2 / E]
        elif part == 'oc2c':
            S = lambda a: cv2.GaussianBlur(a, (0, 0), 2.0)
            D = S(m2) + eps
            pairs.append((len(out), len(out) + 1)); out += [S(c1) / D, S(c2) / D]
        else:
            sys.exit(f'unknown plane {part}')
    return out, pairs


def corner_err(a, t, w, h):
    d = np.asarray(a) - np.asarray(t)
    return max(math.hypot(d[0] * x + d[1] * y + d[2], d[3] * x + d[4] * y + d[5])
               for x in (-w / 2, w / 2) for y in (-h / 2, h / 2))


def step_px(d, w, h):
    return corner_err(d, np.zeros(6), w, h)


def nearest_similarity(a):
    s, r = (a[0] + a[4]) / 2, (a[3] - a[1]) / 2
    return np.array([s, -r, a[2], r, s, a[5]])


def pyramid(ch, min_side=16, levels=4):
    pyr = [ch]
    while len(pyr) < levels:
        nxt = [cv2.pyrDown(c) for c in pyr[-1]]
        if min(nxt[0].shape) < min_side:
            break
        pyr.append(nxt)
    return pyr


def deriv(c):
    gx = np.zeros_like(c); gy = np.zeros_like(c)
    gx[:, 1:-1] = (c[:, 2:] - c[:, :-2]) / 2; gy[1:-1] = (c[2:] - c[:-2]) / 2
    gx[:, 0] = c[:, 1] - c[:, 0]; gx[:, -1] = c[:, -1] - c[:, -2]
    gy[0] = c[1] - c[0]; gy[-1] = c[-1] - c[-2]
    return gx, gy


class Level:
    def __init__(self, R, L):
        self.R = R
        self.L = [np.float32(c) for c in L]
        self.Lg = [tuple(np.float32(g) for g in deriv(c)) for c in L]
        h, w = R[0].shape
        self.h, self.w = h, w
        ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
        self.xs, self.ys = xs, ys
        self.xc, self.yc = xs - (w - 1) / 2, ys - (h - 1) / 2


def theta_of(a):
    return math.atan2(a[3] - a[1], 2 + a[0] + a[4])


def sample(lv, a, pairs, remix, want_jac=True):
    """Warped live channels over the overlap (stacked), Jacobian (n*K x 6), the mask."""
    mx = lv.xs + a[0] * lv.xc + a[1] * lv.yc + a[2]
    my = lv.ys + a[3] * lv.xc + a[4] * lv.yc + a[5]
    m = (mx >= 0) & (mx <= lv.w - 1) & (my >= 0) & (my <= lv.h - 1)
    if m.sum() < 36:
        return None
    fx, fy = np.float32(mx), np.float32(my)
    rm = lambda img: cv2.remap(img, fx, fy, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)[m].astype(np.float64)
    W = [rm(c) for c in lv.L]
    if want_jac:
        GX = [rm(g[0]) for g in lv.Lg]; GY = [rm(g[1]) for g in lv.Lg]
    xc, yc = lv.xc[m], lv.yc[m]
    extra = [None] * len(W)
    if remix and pairs:
        th = theta_of(a); c, s = math.cos(2 * th), math.sin(2 * th)
        N, D = a[3] - a[1], 2 + a[0] + a[4]; q = N * N + D * D
        dth = np.array([-N / q, -D / q, 0, D / q, -N / q, 0])
        for i, j in pairs:
            re, im = W[i], W[j]
            W[i], W[j] = c * re + s * im, -s * re + c * im
            if want_jac:
                for G in (GX, GY):  # the live gradients rotate with their channels
                    gr, gi = G[i], G[j]
                    G[i], G[j] = c * gr + s * gi, -s * gr + c * gi
                if remix == 'm':  # the remix without its own term in the Jacobian
                    continue
                # d(re')/dtheta = 2 im', d(im')/dtheta = -2 re'
                extra[i] = (2 * W[j])[:, None] * dth[None, :]
                extra[j] = (-2 * W[i])[:, None] * dth[None, :]
    if not want_jac:
        return W, None, m
    J = []
    for k in range(len(W)):
        gx, gy = GX[k], GY[k]
        Jk = np.stack([gx * xc, gx * yc, gx, gy * xc, gy * yc, gy], 1)
        if extra[k] is not None:
            Jk = Jk + extra[k]
        J.append(Jk)
    return W, J, m


def zncc_parts(lv, a, pairs, remix, want_jac=True):
    s = sample(lv, a, pairs, remix, want_jac)
    if s is None:
        return None
    W, J, m = s
    r = np.concatenate([c[m] - c[m].mean() for c in lv.R])
    w = np.concatenate([c - c.mean() for c in W])
    G = np.concatenate([Jk - Jk.mean(0) for Jk in J]) if want_jac else None
    nr, nw = np.linalg.norm(r), np.linalg.norm(w)
    rho = float(r @ w / (nr * nw)) if nr > 0 and nw > 0 else 0.0
    return r, w, G, rho


def ecc_level(lv, a, pairs, remix, tol, max_it=30, max_step=2.0):
    a = a.copy()
    p = zncc_parts(lv, a, pairs, remix)
    if p is None:
        return a, 0.0, 0
    r, w, G, rho = p
    it = 0
    while it < max_it:
        it += 1
        H = G.T @ G
        try:
            Hi = np.linalg.inv(H)
        except np.linalg.LinAlgError:
            break
        wp, rp = G.T @ w, G.T @ r
        num = w @ w - wp @ Hi @ wp
        den = r @ w - rp @ Hi @ wp
        if den > 0:
            lam = num / den
        else:  # EP 2008: the other root when the linearised correlation is not positive
            lam = math.sqrt(max(num, 0) / max(r @ r - rp @ Hi @ rp, 1e-300))
        d = Hi @ (G.T @ (lam * r - w))
        sp = step_px(d, lv.w, lv.h)
        if sp > max_step:
            d *= max_step / sp; sp = max_step
        ok = False
        for _ in range(3):
            q = zncc_parts(lv, a + d, pairs, remix)
            if q is not None and q[3] >= rho - 1e-9:
                ok = True
                break
            d *= 0.5; sp *= 0.5
        if not ok:
            break
        a = a + d
        r, w, G, rho = q
        if sp < tol:
            break
    return a, rho, it


def ecc(ref_planes, live_planes, pairs, remix, a0=None, levels=4, fine_tol=1e-2):
    pr, pl = pyramid(ref_planes, levels=levels), pyramid(live_planes, levels=levels)
    a = np.zeros(6) if a0 is None else np.array(a0, float)
    nl = len(pr)
    a = a.copy(); a[2] /= 2 ** (nl - 1); a[5] /= 2 ** (nl - 1)
    its = 0; rho = 0.0
    for k in range(nl - 1, -1, -1):
        lv = Level(pr[k], pl[k])
        a, rho, n = ecc_level(lv, a, pairs, remix, fine_tol if k == 0 else 0.1)
        its += n
        if k:
            a[2] *= 2; a[5] *= 2
    return a, rho, its


def near_truth(t, deg=2.0, s=1.02, dt=(1.5, -1.0)):
    """The truth composed with a similarity error (rotation deg, scale s, shift dt) about the centre."""
    c, si = s * math.cos(math.radians(deg)), s * math.sin(math.radians(deg))
    E = np.array([[c, -si], [si, c]])
    M = np.array([[1 + t[0], t[1]], [t[3], 1 + t[4]]]) @ E
    tt = np.array([t[2], t[5]]) + np.array(dt)
    return np.array([M[0, 0] - 1, M[0, 1], tt[0], M[1, 0], M[1, 1] - 1, tt[1]])


def cv_ecc(ref, live, levels=4, a0=None):
    """OpenCV findTransformECC on one plane, the same pyramid, centred result."""
    pr, pl = pyramid([np.float32(ref)], levels=levels), pyramid([np.float32(live)], levels=levels)
    h, w = ref.shape
    c = np.array([(w - 1) / 2, (h - 1) / 2])
    warp = np.eye(2, 3, dtype=np.float32)
    if a0 is not None:  # centred -> OpenCV's pixel-origin warp, at the coarsest level
        A = np.array([[1 + a0[0], a0[1]], [a0[3], 1 + a0[4]]])
        warp[:, :2] = A; warp[:, 2] = (np.array([a0[2], a0[5]]) + c - A @ c) / 2 ** (len(pr) - 1)
    crit = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 100, 1e-7)
    for k in range(len(pr) - 1, -1, -1):
        try:
            _, warp = cv2.findTransformECC(pr[k][0], pl[k][0], warp.copy(), cv2.MOTION_AFFINE, crit, None, 1)
        except cv2.error:  # its rho-denominator check trips on some small levels: keep the warp
            if k == 0:
                return None
        if k:
            warp[:, 2] *= 2.0
    A, t = warp[:, :2].astype(float), warp[:, 2].astype(float)
    tc = A @ c + t - c
    return np.array([A[0, 0] - 1, A[0, 1], tc[0], A[1, 0], A[1, 1] - 1, tc[1]])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--pairs', default='/work/main/target/ar-dump/pairs')
    ap.add_argument('--reps', default='gmB,gmn,oc2w,oc2w:r,oc2n,oc2n:r,oc2c,oc2c:r,gmn+oc2n,gmn+oc2n:r')
    ap.add_argument('--cols', default=','.join(SMALL))
    ap.add_argument('--sigma', type=float, default=0.0)
    ap.add_argument('--radius', type=int, default=15, help='half-side of the energy normalisation box')
    ap.add_argument('--cv', action='store_true')
    ap.add_argument('--only', default='')
    ap.add_argument('--init-error', default='2,1.02,1.5,-1',
                    help='with --start-near-truth: rotation deg, scale, dx, dy of the start error')
    ap.add_argument('--start-near-truth', action='store_true',
                    help='start from the truth composed with a 2 deg, 1.02x, (1.5, -1) px error (a stand-in '
                         'for the global stage, for the any-yaw / far-offset columns)')
    ap.add_argument('--real-csv', default='/work/main/target/ar-final7/real.csv',
                    help="beenav's own per-case errors on the same cases ('' for none)")
    o = ap.parse_args()
    cols = o.cols.split(',')
    ie = [float(x) for x in o.init_error.split(',')]
    rows = [l.split('\t') for l in open(f'{o.pairs}/truth.tsv').read().splitlines()[1:]]
    rows = [r for r in rows if r[1] in cols and (not o.only or o.only in r[0])]
    reps = [x for x in o.reps.split(',') if x]
    methods = reps + (['cv:gmB', 'cv:gmn'] if o.cv else [])
    res = {}  # (method, col) -> list of (id, aff_err, sim_err, ms)
    for r in rows:
        id_, col = r[0], r[1]
        t = np.array([float(v) for v in r[2:8]])
        ref, live = load(f'{o.pairs}/{id_}_ref.png'), load(f'{o.pairs}/{id_}_live.png')
        h, w = ref.shape
        line = []
        for meth in methods:
            t0 = time.perf_counter()
            if meth.startswith('cv:'):
                rep = meth[3:]
                P, _ = planes(ref, rep, o.sigma, o.radius); Q, _ = planes(live, rep, o.sigma, o.radius)
                a = cv_ecc(P[0], Q[0], a0=near_truth(t, *ie[:2], ie[2:]) if o.start_near_truth else None)
                rho = float('nan')
            else:
                rep, _, flag = meth.partition(':')
                P, pairs = planes(ref, rep, o.sigma, o.radius); Q, _ = planes(live, rep, o.sigma, o.radius)
                a, rho, its = ecc(P, Q, pairs, {'r': True, 'm': 'm'}.get(flag, False), a0=near_truth(t, *ie[:2], ie[2:]) if o.start_near_truth else None)
            ms = (time.perf_counter() - t0) * 1000
            if a is None or not np.all(np.isfinite(a)):
                ea = es = float('inf')
            else:
                ea, es = corner_err(a, t, w, h), corner_err(nearest_similarity(a), t, w, h)
            res.setdefault((meth, col), []).append((id_, ea, es, ms))
            line.append(f'{meth}:{ea:.2f}/{es:.2f}')
        print(f'{id_:22} ' + ' '.join(line), flush=True)
    if o.real_csv:
        import csv, os
        if os.path.exists(o.real_csv):
            rust = {}
            for x in list(csv.reader(open(o.real_csv)))[1:]:
                rust.setdefault((x[0], x[1]), []).append(float(x[3]))
            for name, key in [('rust:default', 'default: global'), ('rust:no-refine', 'default without intensity'),
                              ('rust:gm-ecc', 'grad-mag / ecc affine')]:
                m = next((k for k in {k[0] for k in rust} if k.startswith(key)), None)
                if m is None:
                    continue
                methods.append(name)
                for r in rows:
                    e = rust[(m, r[1])][int(r[0].rsplit('-', 1)[1])]
                    res.setdefault((name, r[1]), []).append((r[0], e, e, float('nan')))
    print()
    print(f"{'method':14} " + ' '.join(f'{c[:13]:>22}' for c in cols) + '   ms/pair')
    print(f"{'':14} " + ' '.join(f"{'med aff/sim  fail a/s':>22}" for c in cols))
    for meth in methods:
        cells, ms = [], []
        for c in cols:
            v = res.get((meth, c), [])
            if not v:
                cells.append(f"{'-':>22}"); continue
            ea = np.array([x[1] for x in v]); es = np.array([x[2] for x in v]); ms += [x[3] for x in v]
            cells.append(f'{np.median(ea):6.3f}/{np.median(es):6.3f} {(ea > 2).sum():3d}/{(es > 2).sum():<3d}'.rjust(22))
        print(f'{meth:14} ' + ' '.join(cells) + f'   {np.mean(ms):7.1f}')


if __name__ == '__main__':
    main()
