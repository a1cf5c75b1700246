//! Global initialisation of image alignment: the pose of a live image
//! against a reference at **any rotation**, scale 0.5–2× and shifts up to
//! half the image side, by FFT phase correlation and the log-polar
//! Fourier–Mellin transform. It is meant to be accurate to a pixel or two and
//! a degree or so, cheaply, so that a local (Gauss–Newton) refinement, whose
//! capture range is far smaller, can start inside it.
//!
//! # Conventions
//!
//! A [`Similarity`] `x' = s·R(θ)·x + t` maps a reference point `x` to where
//! it lies in the live image, both in source pixels relative to the image
//! centre `((w − 1)/2, (h − 1)/2)`; `θ` turns +x toward +y. As the
//! six-parameter affine flow of beenav's motion model,
//! `u = a1·x + a2·y + a3`, `v = a4·x + a5·y + a6` (reference → live):
//! `a1 = a5 = s·cos θ − 1`, `a4 = −a2 = s·sin θ`, `(a3, a6) = t`.
//!
//! # Method
//!
//! **Working copies.** Images with a side above
//! [`GlobalConfig::max_side`] are box-averaged by the smallest integer factor
//! that fits; each copy has its window-weighted mean removed and is multiplied
//! by a separable Tukey window `w(x)` (apodisation: the image edges otherwise
//! act as a strong, unmoving feature), then zero-padded to an FFT length with
//! factors 2, 3, 5 only.
//!
//! **Phase correlation.** If `b(x) = a(x − d)` then `B(k) = A(k)·e^{−2πi k·d}`.
//! The whitened cross-power spectrum
//! `Q(k) = G(k) · conj(A(k))·B(k) / |conj(A(k))·B(k)|` keeps only the phase
//! difference, and its inverse transform `r(x)` is a sharp peak at `x = d`
//! whatever the spectra's magnitudes (blur, gain, texture). `G` is a Gaussian
//! low-pass, normalised so that identical images give `r(d) = 1`, which makes
//! the peak a Gaussian of [`GlobalConfig::peak_sigma`] pixels and damps the
//! noisiest bins. If the live contrast is inverted, `B = −A·e^{−2πi k·d}` and
//! the peak is **negative**: the extreme of `|r|` is taken and its sign
//! reported ([`TranslationEstimate::inverted`]).
//!
//! **Sub-pixel peak.** Per axis, a parabola through the extreme and its two
//! neighbours (sign-corrected): `δ = (r₋ − r₊) / (2(r₋ − 2r₀ + r₊))`, clamped
//! to ±½.
//!
//! **Confidence.** [`Confidence`] holds the signed peak `r(d)` (the fraction
//! of the weighted spectrum that moves coherently), the ratio of `|r(d)|` to
//! the second-highest `|r|` outside a ±[`PEAK_EXCLUSION_RADIUS`] box, and the
//! peak-to-sidelobe ratio `psr = (|r(d)| − μ)/σ` over the same region. For
//! unrelated images `r` is close to white noise of `σ ≈ 1/√N`, so its maximum
//! over `N` shifts lies near `√(2 ln N) ≈ 4.5–5σ`: [`MIN_RELIABLE_PSR`]` = 8`
//! calls an estimate reliable ([`SimilarityEstimate::is_reliable`]).
//!
//! **Log-polar stage.** A rotation by `α` and scaling by `s` of the image,
//! `live(x) = ref(A⁻¹(x − t))` with `A = s·R(α)`, leave in the magnitude
//! spectrum only `|F_live|(k) = s²·|F_ref|(s·R(−α)k)`: the translation is
//! gone. In log-polar coordinates `(ln ρ, θ)` this is a plain shift,
//! `L_live(ln ρ, θ) = L_ref(ln ρ + ln s, θ − α)`, which phase correlation
//! finds (`θ` is circular, `ln ρ` windowed). The magnitudes are high-pass
//! emphasised by `H = (1 − X)(2 − X)`, `X = cos(π fx)·cos(π fy)` (Reddy &
//! Chatterji 1996), after compression by `log₂(1 + |F|/mean|F|)`, on `ρ` from
//! two bins to 0.45 cycles per pixel. A real image's magnitude spectrum is
//! point-symmetric, so only `θ ∈ [−π/2, π/2)` (the stored half plane) is
//! sampled and `α` is known **modulo 180°**.
//!
//! **The 180° ambiguity.** The live image is de-rotated and de-scaled by
//! `M = s·R(α)` (`live(c + M·x)`, bilinear) and correlated with the
//! reference; so is its 180° twin `−M`. The twin needs no second warp nor
//! FFT: `live(c − M·x)` is the point reflection of the first, so its spectrum
//! is `e^{−2πi k·p/n}·conj(G(k))` with `p = (w − 1, h − 1)`. The candidate
//! with the stronger `|peak|` wins ([`SimilarityEstimate::twin_confidence`]
//! reports the other); its peak `d` gives the translation `t = M·d`.
//!
//! **Far shifts without rotation: the overlap-normalised correlation.**
//! [`GlobalAligner::overlap_candidates`] computes, at every integer shift,
//! the zero-mean normalised correlation of the two images over their common
//! rectangle only (Padfield 2012, "Masked object registration in the Fourier
//! domain"; one zero-padded FFT correlation for `Σ f·g`, summed-area tables
//! for the per-overlap means and variances), and returns its strongest
//! distinct peaks ([`OverlapEstimate`]). It needs no window, so a shift of a
//! third of the side does not push the common content into a taper. It does
//! not see rotation or scale. On the Brighton Beach consecutive frames (≈ 105
//! px of 281, test `the_overlap_correlation_finds_consecutive_frame_shifts`,
//! which prints its counts with `--nocapture`)
//! the SIFT shift is within 12 px of one of its three peaks on the gradient
//! planes in 13 of 15 pairs, against 10 of 15 for the windowed
//! [`GlobalAligner::translation`] of the raw frames, which misses four of the
//! five forest pairs.
//!
//! **When the whole image does not move as one: matched corners.**
//! [`FeatureMatcher`] (module `features`) matches oriented Harris corners
//! by steered binary descriptors (the ORB recipe) and keeps the similarity
//! the largest set of matches agrees on (seeded RANSAC). On the five forest
//! pairs of the consecutive frames, where tree canopies move with parallax
//! beside a road whose edges correlate at any shift along them, every
//! Fourier stage above misses (12–121 px), and the matcher lands within
//! 0.4–3.6 px of the SIFT reference with 10–30 inliers; at any yaw it
//! finds 144/144 192² windows within 2 px (example `feature_eval 8`). It is
//! not invariant to a contrast inversion (it finds nothing there, and says
//! so: [`FeatureEstimate::is_reliable`]) and costs far more than they do
//! (15 ms at 256², 67 ms at 512², 70 ms at 1024² on its box average
//! above [`FeatureConfig::max_side`]; criterion `global/features`, load
//! 1.5), so it is the fallback: motion-model's
//! `GlobalEccAligner` runs it only when no Fourier start's refinement is
//! `Ok`.
//!
//! **Cost.** A [`GlobalAligner`] plans its FFTs (`realfft` rows, `rustfft`
//! columns) and allocates its tables and buffers once per image size; further
//! calls at that size allocate nothing but a few bytes. One similarity costs
//! three forward and two inverse FFTs at the working size plus two forward and
//! one inverse at the log-polar size.
//!
//! # Examples
//!
//! ```
//! use global_align::{GlobalAligner, GlobalConfig, Plane, Similarity};
//!
//! // A texture, and the live view of it under a known similarity: the
//! // reference point x lies at s·R(θ)·x + t in the live image.
//! let truth = Similarity { scale: 1.1, rotation_rad: 2.5, translation: [20.0, -12.0] };
//! // Value noise: a hashed lattice every 4 px, bilinearly interpolated.
//! let hash = |i: i64, j: i64| {
//!     let z = (i.wrapping_mul(0x9E37_79B9) ^ j.wrapping_mul(0x85EB_CA6B)).wrapping_mul(0x2C1B_3C6D);
//!     ((z >> 16) & 0xFFFF) as f64 / 65535.0
//! };
//! let pattern = |x: f64, y: f64| {
//!     let (i, j) = ((x / 4.0).floor(), (y / 4.0).floor());
//!     let (fx, fy) = (x / 4.0 - i, y / 4.0 - j);
//!     let (i, j) = (i as i64, j as i64);
//!     ((hash(i, j) * (1.0 - fx) + hash(i + 1, j) * fx) * (1.0 - fy)
//!         + (hash(i, j + 1) * (1.0 - fx) + hash(i + 1, j + 1) * fx) * fy) as f32
//! };
//! let n = 128u32;
//! let c = (f64::from(n) - 1.0) / 2.0;
//! let reference = Plane::from_fn(n, n, |x, y| [pattern(f64::from(x) - c, f64::from(y) - c)].into());
//! let (sin, cos) = truth.rotation_rad.sin_cos();
//! let live = Plane::from_fn(n, n, |x, y| {
//!     let (px, py) = (f64::from(x) - c - truth.translation[0], f64::from(y) - c - truth.translation[1]);
//!     let (u, v) = ((cos * px + sin * py) / truth.scale, (-sin * px + cos * py) / truth.scale);
//!     [pattern(u, v)].into()
//! });
//!
//! let mut aligner = GlobalAligner::new(GlobalConfig::default())?;
//! let estimate = aligner.similarity(&reference, &live)?;
//! assert!(estimate.is_reliable());
//! let found = estimate.similarity;
//! assert!((found.rotation_rad - truth.rotation_rad).abs().to_degrees() < 1.0);
//! assert!((found.scale / truth.scale - 1.0).abs() < 0.02);
//! assert!((found.translation[0] - 20.0).abs() < 1.5 && (found.translation[1] + 12.0).abs() < 1.5);
//!
//! // The affine convention: the flow (u, v) = (a1·x + a2·y + a3, a4·x + a5·y + a6)
//! // carries a reference point onto the live image.
//! let a = estimate.affine;
//! let (x, y) = (30.0, -10.0);
//! let (lx, ly) = truth.map_point(x, y);
//! let (u, v) = (a[0] * x + a[1] * y + a[2], a[3] * x + a[4] * y + a[5]);
//! assert!((x + u - lx).abs() < 2.0 && (y + v - ly).abs() < 2.0);
//! let (sin, cos) = found.rotation_rad.sin_cos();
//! assert!((a[0] - (found.scale * cos - 1.0)).abs() < 1e-12 && (a[3] - found.scale * sin).abs() < 1e-12);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod aligner;
mod correlate;
mod error;
mod features;
mod fft2;
mod logpolar;
mod overlap;
mod prepare;
#[cfg(test)]
mod tests;

pub use aligner::{
    CandidateSearch, GlobalAligner, GlobalConfig, MIN_RELIABLE_PSR, MIN_SIDE, Similarity,
    SimilarityEstimate, TranslationEstimate,
};
pub use correlate::{Confidence, PEAK_EXCLUSION_RADIUS};
pub use entropy_image::Plane;
pub use error::GlobalError;
pub use features::{FeatureConfig, FeatureEstimate, FeatureMatcher};
pub use overlap::{DEFAULT_MIN_OVERLAP, OverlapEstimate};
