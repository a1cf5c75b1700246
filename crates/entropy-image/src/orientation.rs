//! The doubled-angle gradient-orientation planes: two channels for
//! registering images of **different bands, resolutions or sensors**, where
//! an edge keeps its direction but not its contrast, nor even its sign.
//!
//! With Scharr gradients `(gx, gy)` (kernel `[3 10 3]ᵀ·[−1 0 1] / 32`, no
//! pre-blur, the border reflected without repeating the edge sample),
//!
//! ```text
//! C1(p) = (gx² − gy²) / E(p),   C2(p) = 2·gx·gy / E(p),
//! E(p)  = mean_B(p)(|∇I|²) + ε,  ε = ORIENTATION_FLOOR_REL · mean(|∇I|²)
//! ```
//!
//! (`B(p)` the `(2r + 1)²` box around `p` clipped to the image): the complex
//! number `C1 + i·C2 = (gx + i·gy)² / E` has the gradient's **doubled**
//! angle, so an edge and its inversion (`∇I → −∇I`) give the same value, and
//! its length is the local gradient energy relative to its neighbourhood
//! (`|C| = |∇I|² / E`). A rotation of the image by `θ` turns the pair by
//! `2θ`: an estimator that warps the live channels by a rotation `θ` must
//! turn them back by `−2θ` (motion-model's multi-channel ECC does).
//!
//! Measured by the numpy prototype `xtask/scripts/orientation_ecc.py`
//! (radius 7 best of 3, 5, 7, 10, 15) on the real pairs of `cargo xtask
//! align-real`: ECC on these two channels from the identity fails on 0
//! cross-band and 0 cross-resolution cases where the gradient magnitude
//! fails on 5 and 8.
//!
//! # Examples
//!
//! ```
//! use entropy_image::{GradientOrientation, plane_from_vec};
//! let (w, h) = (32u32, 24u32);
//! let ramp = plane_from_vec(w, h, (0..w * h).map(|k| ((k % w) as f32 * 0.3).sin()).collect())?;
//! let inverted = plane_from_vec(w, h, ramp.as_raw().iter().map(|v| 2.0 - 3.0 * v).collect())?;
//! let planes = GradientOrientation::defaults();
//! let (a, b) = (planes.channels(&ramp)?, planes.channels(&inverted)?);
//! // a gain of −3 and an offset change nothing
//! for k in 0..2 {
//!     for (x, y) in a[k].plane.as_raw().iter().zip(b[k].plane.as_raw()) {
//!         assert!((x - y).abs() < 1e-3);
//!     }
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::gradient::checked_gradient_input;
use crate::{EntropyError, Mapped, PixelMap, Plane};

/// Default [`GradientOrientation::radius`] (the prototype's best; see the
/// module docs).
pub const DEFAULT_ORIENTATION_RADIUS: usize = 7;

/// `ε` of the normalisation relative to the image's mean `|∇I|²`.
pub const ORIENTATION_FLOOR_REL: f64 = 1e-3;

/// The doubled-angle orientation planes (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct GradientOrientation {
    /// Half-side of the normalisation box, pixels.
    pub radius: usize,
}

impl GradientOrientation {
    /// Radius [`DEFAULT_ORIENTATION_RADIUS`].
    #[must_use]
    pub fn defaults() -> Self {
        Self {
            radius: DEFAULT_ORIENTATION_RADIUS,
        }
    }

    /// The two channels `[C1, C2]` of `src`, each on the source's pixel grid.
    ///
    /// # Errors
    /// An empty or non-finite image, a zero radius.
    pub fn channels(&self, src: &Plane) -> Result<[Mapped; 2], EntropyError> {
        let (w, h) = checked_gradient_input(src, self.radius)?;
        let (c1, c2) = orientation_channels(src.as_raw(), w, h, self.radius);
        let map = PixelMap::identity(src.width(), src.height());
        let plane = |data: Vec<f32>| {
            Plane::from_raw(src.width(), src.height(), data).ok_or(EntropyError::SizeMismatch {
                expected: w * h,
                actual: 0,
            })
        };
        Ok([
            Mapped {
                plane: plane(c1)?,
                map,
            },
            Mapped {
                plane: plane(c2)?,
                map,
            },
        ])
    }
}

impl Default for GradientOrientation {
    fn default() -> Self {
        Self::defaults()
    }
}

/// Index `k` reflected into `0..n` without repeating the edge (`−1 → 1`,
/// `n → n − 2`); a single sample reflects onto itself.
fn reflect(k: isize, n: usize) -> usize {
    if n == 1 {
        return 0;
    }
    let n = n as isize;
    let mut k = k;
    if k < 0 {
        k = -k;
    }
    if k >= n {
        k = 2 * (n - 1) - k;
    }
    k.clamp(0, n - 1) as usize
}

/// The Scharr gradients `(gx, gy)` (f64) of a `w × h` image, separably:
/// per row (its ends reflected) the difference `I[j+1] − I[j−1]` and the
/// smoothing `3·I[j−1] + 10·I[j] + 3·I[j+1]`, then across the rows (reflected
/// alike) `gx = (3·d[i−1] + 10·d[i] + 3·d[i+1])/32`, `gy = (s[i+1] − s[i−1])/32`.
fn scharr(d: &[f32], w: usize, h: usize) -> (Vec<f64>, Vec<f64>) {
    let mut diff = vec![0.0_f64; w * h];
    let mut smooth = vec![0.0_f64; w * h];
    for i in 0..h {
        let row = &d[i * w..(i + 1) * w];
        let at = |j: isize| f64::from(row[reflect(j, w)]);
        for j in 0..w {
            let (left, centre, right) = if j == 0 || j + 1 >= w {
                let j = j as isize;
                (at(j - 1), at(j), at(j + 1))
            } else {
                (
                    f64::from(row[j - 1]),
                    f64::from(row[j]),
                    f64::from(row[j + 1]),
                )
            };
            diff[i * w + j] = right - left;
            smooth[i * w + j] = 3.0 * left + 10.0 * centre + 3.0 * right;
        }
    }
    let mut gx = vec![0.0; w * h];
    let mut gy = vec![0.0; w * h];
    for i in 0..h {
        let (up, down) = (reflect(i as isize - 1, h), reflect(i as isize + 1, h));
        for j in 0..w {
            let k = i * w + j;
            gx[k] = (3.0 * diff[up * w + j] + 10.0 * diff[k] + 3.0 * diff[down * w + j]) / 32.0;
            gy[k] = (smooth[down * w + j] - smooth[up * w + j]) / 32.0;
        }
    }
    (gx, gy)
}

/// `C1`, `C2` of the module docs, the box means by a summed-area table (f64).
fn orientation_channels(d: &[f32], w: usize, h: usize, r: usize) -> (Vec<f32>, Vec<f32>) {
    let (gx, gy) = scharr(d, w, h);
    let energy: Vec<f64> = gx.iter().zip(&gy).map(|(x, y)| x * x + y * y).collect();
    let floor = ORIENTATION_FLOOR_REL * energy.iter().sum::<f64>() / (w * h) as f64;
    // summed-area table with a zero first row and column
    let mut table = vec![0.0_f64; (w + 1) * (h + 1)];
    for i in 0..h {
        let mut row = 0.0;
        for j in 0..w {
            row += energy[i * w + j];
            table[(i + 1) * (w + 1) + j + 1] = table[i * (w + 1) + j + 1] + row;
        }
    }
    let mut c1 = vec![0.0_f32; w * h];
    let mut c2 = vec![0.0_f32; w * h];
    for i in 0..h {
        let (i0, i1) = (i.saturating_sub(r), (i + r + 1).min(h));
        for j in 0..w {
            let (j0, j1) = (j.saturating_sub(r), (j + r + 1).min(w));
            let sum =
                table[i1 * (w + 1) + j1] - table[i0 * (w + 1) + j1] - table[i1 * (w + 1) + j0]
                    + table[i0 * (w + 1) + j0];
            let mean = sum.max(0.0) / ((i1 - i0) * (j1 - j0)) as f64;
            let e = mean + floor;
            let k = i * w + j;
            let (x, y) = (gx[k], gy[k]);
            if e > 0.0 && e.is_finite() {
                c1[k] = ((x * x - y * y) / e) as f32;
                c2[k] = (2.0 * x * y / e) as f32;
            }
        }
    }
    (c1, c2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The channels by the definition: per pixel the Scharr sums and the
    /// box mean by a loop over the clipped box.
    fn naive(d: &[f32], w: usize, h: usize, r: usize) -> (Vec<f64>, Vec<f64>) {
        let px = |i: isize, j: isize| f64::from(d[reflect(i, h) * w + reflect(j, w)]);
        let grad = |i: isize, j: isize| {
            let mut gx = 0.0;
            let mut gy = 0.0;
            for (t, wt) in [(-1_isize, 3.0), (0, 10.0), (1, 3.0)] {
                gx += wt * (px(i + t, j + 1) - px(i + t, j - 1));
                gy += wt * (px(i + 1, j + t) - px(i - 1, j + t));
            }
            (gx / 32.0, gy / 32.0)
        };
        let energy = |i: usize, j: usize| {
            let (x, y) = grad(i as isize, j as isize);
            x * x + y * y
        };
        let mut total = 0.0;
        for i in 0..h {
            for j in 0..w {
                total += energy(i, j);
            }
        }
        let floor = ORIENTATION_FLOOR_REL * total / (w * h) as f64;
        let mut c1 = vec![0.0; w * h];
        let mut c2 = vec![0.0; w * h];
        for i in 0..h {
            for j in 0..w {
                let mut s = 0.0;
                let mut n = 0.0;
                for a in i.saturating_sub(r)..(i + r + 1).min(h) {
                    for b in j.saturating_sub(r)..(j + r + 1).min(w) {
                        s += energy(a, b);
                        n += 1.0;
                    }
                }
                let e = s / n + floor;
                let (x, y) = grad(i as isize, j as isize);
                if e > 0.0 {
                    c1[i * w + j] = (x * x - y * y) / e;
                    c2[i * w + j] = 2.0 * x * y / e;
                }
            }
        }
        (c1, c2)
    }

    proptest! {
        #[test]
        fn channels_match_the_naive_definition(
            w in 1usize..20, h in 1usize..20, r in 1usize..9,
            seed in any::<u64>(),
        ) {
            let mut state = seed | 1;
            let d: Vec<f32> = (0..w * h).map(|_| {
                state ^= state << 13; state ^= state >> 7; state ^= state << 17;
                (state >> 40) as f32 / (1u64 << 24) as f32
            }).collect();
            let (c1, c2) = orientation_channels(&d, w, h, r);
            let (n1, n2) = naive(&d, w, h, r);
            for k in 0..w * h {
                // |C| ≤ |∇I|²/ε, well inside f32; the box sums' f64 rounding
                // is far below the f32 output's
                let tol = 1e-5 * (1.0 + n1[k].abs().max(n2[k].abs()));
                prop_assert!((f64::from(c1[k]) - n1[k]).abs() <= tol, "c1 {} {} at {}", c1[k], n1[k], k);
                prop_assert!((f64::from(c2[k]) - n2[k]).abs() <= tol, "c2 {} {} at {}", c2[k], n2[k], k);
            }
        }
    }

    #[test]
    fn inversion_invariant_and_a_quarter_turn_negates() -> Result<(), EntropyError> {
        let (w, h) = (24usize, 24usize);
        let d: Vec<f32> = (0..w * h)
            .map(|k| ((k % w) as f32 * 0.5).sin() * ((k / w) as f32 * 0.3).cos())
            .collect();
        let img =
            Plane::from_raw(w as u32, h as u32, d.clone()).ok_or(EntropyError::EmptyImage {
                width: 0,
                height: 0,
            })?;
        let inv = Plane::from_raw(
            w as u32,
            h as u32,
            d.iter().map(|v| 1.0 - 2.0 * v).collect(),
        )
        .ok_or(EntropyError::EmptyImage {
            width: 0,
            height: 0,
        })?;
        // transpose: swaps gx and gy, so C1 → −C1 and C2 stays
        let tr = Plane::from_raw(
            w as u32,
            h as u32,
            (0..w * h).map(|k| d[(k % w) * w + k / w]).collect(),
        )
        .ok_or(EntropyError::EmptyImage {
            width: 0,
            height: 0,
        })?;
        let o = GradientOrientation::defaults();
        let (a, b, t) = (o.channels(&img)?, o.channels(&inv)?, o.channels(&tr)?);
        for k in 0..w * h {
            for c in 0..2 {
                assert!((a[c].plane.as_raw()[k] - b[c].plane.as_raw()[k]).abs() < 1e-4);
            }
            let kt = (k % w) * w + k / w;
            assert!((a[0].plane.as_raw()[k] + t[0].plane.as_raw()[kt]).abs() < 1e-4);
            assert!((a[1].plane.as_raw()[k] - t[1].plane.as_raw()[kt]).abs() < 1e-4);
        }
        Ok(())
    }

    #[test]
    fn zero_radius_and_empty_image_are_errors() {
        let img = Plane::new(8, 8);
        assert!(matches!(
            GradientOrientation { radius: 0 }.channels(&img),
            Err(EntropyError::ZeroRadius { .. })
        ));
        assert!(matches!(
            GradientOrientation::defaults().channels(&Plane::new(0, 3)),
            Err(EntropyError::EmptyImage { .. })
        ));
    }
}
