//! Working copies: the apodisation window, mean removal and zero padding,
//! and the bilinear de-rotation of the live image (box downsampling is
//! [`entropy_image::pyramid::box_reduce`], bilinear sampling
//! [`entropy_image::sample::PlaneView`]).

use entropy_image::sample::PlaneView;

/// The mean of `values` (summed in `f64`; 0 for none).
pub(crate) fn mean(values: &[f32]) -> f32 {
    (values.iter().map(|v| f64::from(*v)).sum::<f64>() / values.len().max(1) as f64) as f32
}

/// A Tukey (tapered cosine) window of `n` samples: flat in the middle, a
/// raised-cosine taper over the fraction `taper` of its length (`1` = Hann).
pub(crate) fn tukey(n: usize, taper: f64) -> Vec<f32> {
    if n < 2 {
        return vec![1.0; n];
    }
    let edge = (taper * (n - 1) as f64 / 2.0).max(f64::MIN_POSITIVE);
    (0..n)
        .map(|i| {
            let d = (i as f64).min((n - 1 - i) as f64);
            if d >= edge {
                1.0
            } else {
                (0.5 - 0.5 * (std::f64::consts::PI * d / edge).cos()) as f32
            }
        })
        .collect()
}

/// Write `window · (img − m)` into the top-left `w × h` of the zero-padded
/// `nx`-wide buffer `out`, with `m` the window-weighted mean (so the result
/// has no DC). `img` is `w × h`, row-major.
pub(crate) fn windowed(
    img: &[f32],
    w: usize,
    h: usize,
    wx: &[f32],
    wy: &[f32],
    nx: usize,
    out: &mut [f32],
) {
    let (mut sum, mut weight) = (0.0f64, 0.0f64);
    for (y, row) in img.chunks_exact(w).take(h).enumerate() {
        let (mut s, mut ws) = (0.0f64, 0.0f64);
        for (v, a) in row.iter().zip(wx) {
            s += f64::from(*v * a);
            ws += f64::from(*a);
        }
        sum += f64::from(wy[y]) * s;
        weight += f64::from(wy[y]) * ws;
    }
    let mean = (sum / weight.max(f64::MIN_POSITIVE)) as f32;
    for (y, row) in img.chunks_exact(w).take(h).enumerate() {
        let out_row = &mut out[y * nx..(y + 1) * nx];
        for ((o, v), a) in out_row.iter_mut().zip(row).zip(wx) {
            *o = (v - mean) * a * wy[y];
        }
        out_row[w..].fill(0.0);
    }
}

/// `out(x) = img(c + M·(x − c))` for every pixel `x` of the `w × h` grid
/// (`c` the centre), bilinear; samples outside the image take `fill`.
pub(crate) fn warp(img: &[f32], w: usize, h: usize, m: [[f64; 2]; 2], fill: f32, out: &mut [f32]) {
    let Some(view) = PlaneView::new(img, w, h) else {
        out.fill(fill);
        return;
    };
    let (cx, cy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
    for y in 0..h {
        let py = y as f64 - cy;
        // Start of the row and the per-column step, in source coordinates.
        let mut sx = cx + m[0][0] * -cx + m[0][1] * py;
        let mut sy = cy + m[1][0] * -cx + m[1][1] * py;
        let row = &mut out[y * w..(y + 1) * w];
        for value in row.iter_mut() {
            *value = view.bilinear(sx, sy).unwrap_or(fill);
            sx += m[0][0];
            sy += m[1][0];
        }
    }
}
