//! A feature-based similarity: oriented corners, steered binary descriptors,
//! ratio-test matching and RANSAC (the ORB recipe of Rublee et al. 2011,
//! with Harris corners and a seeded random test pattern).
//!
//! The Fourier stages of [`GlobalAligner`](crate::GlobalAligner) look at the
//! whole image at once: when most of it does not move as one plane (tree
//! canopies with parallax beside a road, whose straight edges correlate at
//! any shift along them), their strongest peaks can be the wrong motion.
//! Matching small patches and keeping the largest set that agrees on one
//! similarity finds the motion of whatever part of the scene is consistent,
//! however small. It is a fallback: not invariant to a contrast inversion
//! and slower than the Fourier stages, so callers run it when those fail.
//!
//! # Method
//!
//! 1. **Pyramid**: [`FeatureConfig::levels`] levels, each
//!    [`FeatureConfig::level_scale`] times smaller than the last
//!    (`[1 2 1]/4` blur, then bilinear), so matches across levels cover
//!    scales `level_scale^±(levels − 1)`; an image with a side above
//!    [`FeatureConfig::max_side`] starts from its box average by the
//!    smallest integer factor that fits (the estimate is in source pixels
//!    all the same).
//! 2. **Corners**: the Harris response `det M − 0.04 (tr M)²` of the Sobel
//!    structure tensor summed over 5×5, its strict 3×3 local maxima at
//!    least [`FeatureConfig::patch_radius`] + 1 px from the border, the
//!    strongest [`FeatureConfig::max_features`] in all, shared over the
//!    levels in proportion to their areas.
//! 3. **Orientation**: the intensity centroid of the disc of radius
//!    `patch_radius`, `θ = atan2(Σ y·I, Σ x·I)`.
//! 4. **Descriptor**: 256 intensity comparisons `I(p) < I(q)` on the level
//!    smoothed by a 5×5 box, the pairs `(p, q)` drawn once (seeded) from a
//!    Gaussian of σ = `patch_radius / 2.5` within the disc and turned by
//!    `θ` (nearest pixel).
//! 5. **Matching**: each reference descriptor's nearest live descriptor in
//!    Hamming distance, kept when it is closer than
//!    [`FeatureConfig::ratio`] times the second nearest.
//! 6. **RANSAC**: [`FeatureConfig::ransac_iterations`] similarities from two
//!    random matches (seeded: the same images give the same estimate), the
//!    one with most matches within [`FeatureConfig::inlier_px`], refitted
//!    by least squares on its inliers (twice, recounting).
//!
//! The estimate is [`FeatureEstimate::is_reliable`] when at least
//! [`FeatureConfig::min_inliers`] (7) matches agree. Were false matches
//! spread at random over an image of area `A`, a wrong similarity would
//! collect one within `r` px with probability `πr²/A` (≈ 2·10⁻⁴ at 3 px on
//! 500×281), and three beyond the two it was drawn from would be rare; but
//! false matches cluster (repeated texture), and measured on
//! inverted 192² windows of real photographs (example `feature_eval 2`) the
//! best chance consensus reached 5 inliers, while true matches had 10–30
//! on the forest frames with parallax and over 100 elsewhere: 7 sits in the
//! gap. The local refinement and its assessment then decide whether the
//! estimate holds.
//!
//! # Examples
//!
//! ```
//! use global_align::{FeatureConfig, FeatureMatcher, Plane};
//!
//! // A texture of blobs, and the live view shifted by (12, -7) px and turned by 20°.
//! let hash = |i: i64, j: i64| {
//!     let z = (i.wrapping_mul(0x9E37_79B9) ^ j.wrapping_mul(0x85EB_CA6B)).wrapping_mul(0x2C1B_3C6D);
//!     ((z >> 16) & 0xFFFF) as f64 / 65535.0
//! };
//! let pattern = |x: f64, y: f64| {
//!     let (i, j) = ((x / 6.0).floor(), (y / 6.0).floor());
//!     let (fx, fy) = (x / 6.0 - i, y / 6.0 - j);
//!     let (i, j) = (i as i64, j as i64);
//!     ((hash(i, j) * (1.0 - fx) + hash(i + 1, j) * fx) * (1.0 - fy)
//!         + (hash(i, j + 1) * (1.0 - fx) + hash(i + 1, j + 1) * fx) * fy) as f32
//! };
//! let n = 160u32;
//! let c = (f64::from(n) - 1.0) / 2.0;
//! let (sin, cos) = 20f64.to_radians().sin_cos();
//! let reference = Plane::from_fn(n, n, |x, y| [pattern(f64::from(x) - c, f64::from(y) - c)].into());
//! let live = Plane::from_fn(n, n, |x, y| {
//!     let (px, py) = (f64::from(x) - c - 12.0, f64::from(y) - c + 7.0);
//!     [pattern(cos * px + sin * py, -sin * px + cos * py)].into()
//! });
//! let estimate = FeatureMatcher::new(FeatureConfig::default())?
//!     .similarity(&reference, &live)?
//!     .expect("enough matches agree");
//! assert!(estimate.is_reliable());
//! let s = estimate.similarity;
//! assert!((s.rotation_rad.to_degrees() - 20.0).abs() < 1.0, "{s:?}");
//! assert!((s.translation[0] - 12.0).abs() < 1.5 && (s.translation[1] + 7.0).abs() < 1.5, "{s:?}");
//! # Ok::<(), global_align::GlobalError>(())
//! ```

use crate::aligner::{Similarity, check_pair as check_images, first_invalid};
use crate::{GlobalError, Plane};

/// Settings of [`FeatureMatcher`]; [`FeatureConfig::default`] is the
/// measured default (example `feature_eval`, on the Brighton Beach
/// photographs; every key optional when deserialised).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FeatureConfig {
    /// Images whose longer side exceeds this are box-averaged by the
    /// smallest integer factor that brings them within it (the cost grows
    /// with the pixels; the default 512 leaves a 500×281 frame as it is).
    pub max_side: u32,
    /// Corners kept per image, over all levels.
    pub max_features: usize,
    /// Pyramid levels.
    pub levels: usize,
    /// Size ratio of neighbouring levels, above 1.
    pub level_scale: f64,
    /// Radius of the orientation disc and of the descriptor's pattern, px.
    pub patch_radius: usize,
    /// Lowe's ratio test: best / second-best Hamming distance below it.
    pub ratio: f64,
    /// RANSAC hypotheses.
    pub ransac_iterations: usize,
    /// A match is an inlier when the similarity carries its reference point
    /// within this distance of its live point, px.
    pub inlier_px: f64,
    /// Inliers an estimate needs to be reliable (module docs: the chance
    /// consensus measured reached 5, true matches 10 or more).
    pub min_inliers: usize,
    /// Smallest and largest scale (live / reference) a hypothesis may have.
    pub scale_range: [f64; 2],
    /// Seed of the test pattern and of RANSAC.
    pub seed: u64,
}

impl Default for FeatureConfig {
    fn default() -> Self {
        Self {
            max_side: 512,
            max_features: 1000,
            levels: 4,
            level_scale: 1.25,
            patch_radius: 15,
            ratio: 0.8,
            ransac_iterations: 1000,
            inlier_px: 3.0,
            min_inliers: 7,
            scale_range: [0.5, 2.0],
            seed: 0x0B5E_55ED,
        }
    }
}

impl FeatureConfig {
    /// # Errors
    /// [`GlobalError::InvalidConfig`] naming the first field out of range.
    pub fn validate(&self) -> Result<(), GlobalError> {
        let checks: [(&'static str, f64, bool, &'static str); 10] = [
            (
                "features.max_side",
                f64::from(self.max_side),
                self.max_side >= 64,
                "at least 64",
            ),
            (
                "features.max_features",
                self.max_features as f64,
                (2..=100_000).contains(&self.max_features),
                "2 to 100000",
            ),
            (
                "features.levels",
                self.levels as f64,
                (1..=16).contains(&self.levels),
                "1 to 16",
            ),
            (
                "features.level_scale",
                self.level_scale,
                self.level_scale > 1.0 && self.level_scale <= 2.0,
                "in (1, 2]",
            ),
            (
                "features.patch_radius",
                self.patch_radius as f64,
                (3..=64).contains(&self.patch_radius),
                "3 to 64",
            ),
            (
                "features.ratio",
                self.ratio,
                self.ratio > 0.0 && self.ratio <= 1.0,
                "in (0, 1]",
            ),
            (
                "features.ransac_iterations",
                self.ransac_iterations as f64,
                (1..=1_000_000).contains(&self.ransac_iterations),
                "1 to 1000000",
            ),
            (
                "features.inlier_px",
                self.inlier_px,
                self.inlier_px > 0.0 && self.inlier_px.is_finite(),
                "positive",
            ),
            (
                "features.min_inliers",
                self.min_inliers as f64,
                self.min_inliers >= 2,
                "at least 2",
            ),
            (
                "features.scale_range",
                self.scale_range[0],
                self.scale_range[0] > 0.0
                    && self.scale_range[0] <= 1.0
                    && self.scale_range[1] >= 1.0
                    && self.scale_range[1].is_finite(),
                "[min in (0, 1], max at least 1]",
            ),
        ];
        first_invalid(checks)
    }
}

/// The result of [`FeatureMatcher::similarity`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FeatureEstimate {
    /// The similarity of the largest consistent set of matches.
    pub similarity: Similarity,
    /// The same as six affine parameters ([`Similarity::affine`]).
    pub affine: [f64; 6],
    /// Corners found in the reference and the live image.
    pub keypoints: [usize; 2],
    /// Matches that passed the ratio test.
    pub matches: usize,
    /// Matches within [`FeatureConfig::inlier_px`] of the similarity.
    pub inliers: usize,
    /// RMS distance of the inliers from the similarity, px.
    pub rms_px: f64,
    /// The inliers needed for [`FeatureEstimate::is_reliable`]
    /// ([`FeatureConfig::min_inliers`]).
    pub min_inliers: usize,
}

impl FeatureEstimate {
    /// At least [`FeatureConfig::min_inliers`] matches agree.
    #[must_use]
    pub fn is_reliable(&self) -> bool {
        self.inliers >= self.min_inliers
    }
}

/// Oriented corners, binary descriptors and RANSAC; see the module docs.
#[derive(Clone, Debug)]
pub struct FeatureMatcher {
    config: FeatureConfig,
    /// The test pattern turned by each of [`ANGLE_BINS`] angles, rounded
    /// to the nearest pixel: `[(pu, pv), (qu, qv)]`, bin after bin.
    turned: Vec<[[i32; 2]; 2]>,
    /// Half-widths of the disc's rows, `dy = 0..=r`.
    disc: Vec<i32>,
}

/// Angles the test pattern is turned by, over a full turn (ORB's 12°
/// steps are 30; 32 gives 11.25°).
const ANGLE_BINS: usize = 32;

/// A corner in one image.
#[derive(Clone, Copy, Debug)]
struct Keypoint {
    /// Level-0 pixel coordinates, centred on the image centre.
    x: f64,
    y: f64,
    descriptor: [u64; 4],
}

/// One pyramid level: the image and its 5×5 box-smoothed copy.
struct Level {
    w: usize,
    h: usize,
    image: Vec<f32>,
    smooth: Vec<f32>,
    /// Level-0 pixels per level pixel, per axis.
    step: [f64; 2],
}

/// SplitMix64: a small seeded generator (pattern and RANSAC draws).
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`.
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `0..n` (`n > 0`).
    fn below(&mut self, n: usize) -> usize {
        (((self.next() >> 32) * n as u64) >> 32) as usize
    }
}

impl FeatureMatcher {
    /// A matcher with `config`; draws the test pattern from its seed.
    ///
    /// # Errors
    /// [`GlobalError::InvalidConfig`] for a field out of range.
    pub fn new(config: FeatureConfig) -> Result<Self, GlobalError> {
        config.validate()?;
        let r = config.patch_radius as i32;
        let disc: Vec<i32> = (0..=r)
            .map(|dy| {
                let dy = f64::from(dy);
                (f64::from(r) * f64::from(r) - dy * dy)
                    .max(0.0)
                    .sqrt()
                    .floor() as i32
            })
            .collect();
        let mut rng = SplitMix(config.seed ^ 0xD15C_0DE5);
        let sigma = f64::from(r) / 2.5;
        // inside the disc of radius r − 1, so that the turned point,
        // rounded, stays within the disc's bounding box
        let limit = (f64::from(r) - 1.0).powi(2);
        let mut point = || loop {
            let (u1, u2) = (rng.unit().max(1e-300), rng.unit());
            let radius = sigma * (-2.0 * u1.ln()).sqrt();
            let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
            let (x, y) = (radius * c, radius * s);
            if x * x + y * y <= limit {
                return [x as f32, y as f32];
            }
        };
        let pattern: Vec<[f32; 4]> = (0..256)
            .map(|_| {
                loop {
                    let (p, q) = (point(), point());
                    if p != q {
                        return [p[0], p[1], q[0], q[1]];
                    }
                }
            })
            .collect();
        let radius = f64::from(r);
        let mut turned = Vec::with_capacity(ANGLE_BINS * pattern.len());
        for bin in 0..ANGLE_BINS {
            let (sin, cos) = (std::f64::consts::TAU * bin as f64 / ANGLE_BINS as f64).sin_cos();
            let turn = |px: f32, py: f32| {
                let (px, py) = (f64::from(px), f64::from(py));
                [
                    (cos * px - sin * py).round().clamp(-radius, radius) as i32,
                    (sin * px + cos * py).round().clamp(-radius, radius) as i32,
                ]
            };
            for &[px, py, qx, qy] in &pattern {
                turned.push([turn(px, py), turn(qx, qy)]);
            }
        }
        Ok(Self {
            config,
            turned,
            disc,
        })
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &FeatureConfig {
        &self.config
    }

    /// The similarity from `reference` to `live` ([`Similarity`]'s
    /// convention), or `None` when fewer than two matches pass the ratio
    /// test or no hypothesis has two inliers. Deterministic: the same
    /// images and configuration give the same estimate.
    ///
    /// # Errors
    /// Empty images, images of different sizes or smaller than
    /// [`MIN_SIDE`](crate::MIN_SIDE), a non-finite sample.
    pub fn similarity(
        &self,
        reference: &Plane,
        live: &Plane,
    ) -> Result<Option<FeatureEstimate>, GlobalError> {
        check_images(reference, live)?;
        let a = self.keypoints(reference);
        let b = self.keypoints(live);
        let matches = self.matches(&a, &b);
        let keypoints = [a.len(), b.len()];
        if matches.len() < 2 {
            return Ok(None);
        }
        let pairs: Vec<[f64; 4]> = matches
            .iter()
            .map(|&(i, j)| [a[i].x, a[i].y, b[j].x, b[j].y])
            .collect();
        Ok(self
            .ransac(&pairs)
            .map(|(similarity, inliers, rms_px)| FeatureEstimate {
                similarity,
                affine: similarity.affine(),
                keypoints,
                matches: pairs.len(),
                inliers,
                rms_px,
                min_inliers: self.config.min_inliers,
            }))
    }

    /// The pyramid of `plane`.
    fn pyramid(&self, plane: &Plane) -> Vec<Level> {
        let (w, h) = (plane.width() as usize, plane.height() as usize);
        let min_side = 2 * (self.config.patch_radius + 1) + 8;
        // a larger image: its box average by the smallest integer factor
        // that fits (the remainder rows and columns dropped)
        let factor = w.max(h).div_ceil(self.config.max_side as usize).max(1);
        let first = if factor == 1 {
            Level::new(w, h, plane.as_raw().to_vec(), [1.0, 1.0])
        } else {
            let (ww, wh) = (w / factor, h / factor);
            let data = plane.as_raw();
            let scale = 1.0 / (factor * factor) as f32;
            let mut image = vec![0.0f32; ww * wh];
            for (y, row) in image.chunks_exact_mut(ww).enumerate() {
                for sy in y * factor..(y + 1) * factor {
                    let src = &data[sy * w..sy * w + ww * factor];
                    for (out, block) in row.iter_mut().zip(src.chunks_exact(factor)) {
                        *out += block.iter().sum::<f32>();
                    }
                }
                row.iter_mut().for_each(|v| *v *= scale);
            }
            Level::new(ww, wh, image, [factor as f64, factor as f64])
        };
        // the source pixels the first level spans
        let (span_w, span_h) = (
            first.w as f64 * first.step[0],
            first.h as f64 * first.step[1],
        );
        let mut levels = vec![first];
        while levels.len() < self.config.levels {
            let last = &levels[levels.len() - 1];
            let (nw, nh) = (
                (last.w as f64 / self.config.level_scale).round() as usize,
                (last.h as f64 / self.config.level_scale).round() as usize,
            );
            if nw < min_side || nh < min_side {
                break;
            }
            let next = last.reduced(nw, nh, [span_w / nw as f64, span_h / nh as f64]);
            levels.push(next);
        }
        levels
    }

    /// Corners with their descriptors, over the levels.
    fn keypoints(&self, plane: &Plane) -> Vec<Keypoint> {
        let levels = self.pyramid(plane);
        let areas: Vec<f64> = levels.iter().map(|l| (l.w * l.h) as f64).collect();
        let total: f64 = areas.iter().sum();
        let (cx, cy) = (
            (plane.width() as f64 - 1.0) / 2.0,
            (plane.height() as f64 - 1.0) / 2.0,
        );
        let mut out = Vec::new();
        for (level, area) in levels.iter().zip(&areas) {
            let quota = ((self.config.max_features as f64 * area / total).round() as usize).max(1);
            let steered = self.steered(level.w);
            for (x, y) in self.corners(level, quota) {
                let angle = self.orientation(level, x, y);
                let descriptor = Self::describe(level, &steered, x, y, angle);
                out.push(Keypoint {
                    x: (x as f64 + 0.5) * level.step[0] - 0.5 - cx,
                    y: (y as f64 + 0.5) * level.step[1] - 0.5 - cy,
                    descriptor,
                });
            }
        }
        out
    }

    /// The `quota` strongest strict 3×3 maxima of the Harris response away
    /// from the border, strongest first.
    fn corners(&self, level: &Level, quota: usize) -> Vec<(usize, usize)> {
        let response = harris(&level.image, level.w, level.h);
        let border = self.config.patch_radius + 1;
        let (w, h) = (level.w, level.h);
        let mut found = Vec::new();
        if w <= 2 * border || h <= 2 * border {
            // no pixel has its whole patch inside
            return Vec::new();
        }
        for y in border..h - border {
            for x in border..w - border {
                let r = response[y * w + x];
                if r <= 0.0 {
                    continue;
                }
                let is_max = (-1isize..=1).all(|dy| {
                    (-1isize..=1).all(|dx| {
                        (dx == 0 && dy == 0)
                            || r > response
                                [(y as isize + dy) as usize * w + (x as isize + dx) as usize]
                    })
                });
                if is_max {
                    found.push((r, x, y));
                }
            }
        }
        // strongest first; ties by position, so the order is total
        found.sort_by(|a, b| b.0.total_cmp(&a.0).then((a.2, a.1).cmp(&(b.2, b.1))));
        found.truncate(quota);
        found.into_iter().map(|(_, x, y)| (x, y)).collect()
    }

    /// The intensity centroid's angle over the disc at `(x, y)`.
    fn orientation(&self, level: &Level, x: usize, y: usize) -> f64 {
        let (mut m10, mut m01) = (0.0f64, 0.0f64);
        let r = self.config.patch_radius as isize;
        for dy in -r..=r {
            let half = self.disc[dy.unsigned_abs()] as usize;
            let start = (y as isize + dy) as usize * level.w + x;
            let row = &level.image[start - half..=start + half];
            let (mut sum, mut moment) = (0.0f32, 0.0f32);
            for (dx, &v) in (-(half as isize)..).zip(row) {
                sum += v;
                moment += dx as f32 * v;
            }
            m10 += f64::from(moment);
            m01 += dy as f64 * f64::from(sum);
        }
        m01.atan2(m10)
    }

    /// The turned test pattern as offsets into a row-major image of width
    /// `w`.
    fn steered(&self, w: usize) -> Vec<[isize; 2]> {
        let offset = |[u, v]: [i32; 2]| v as isize * w as isize + u as isize;
        self.turned
            .iter()
            .map(|&[p, q]| [offset(p), offset(q)])
            .collect()
    }

    /// The steered test pattern's 256 bits at `(x, y)`, turned by the angle
    /// bin nearest `angle` (`steered` holds the level's offsets).
    fn describe(level: &Level, steered: &[[isize; 2]], x: usize, y: usize, angle: f64) -> [u64; 4] {
        let turns = angle / std::f64::consts::TAU;
        let bin = ((turns - turns.floor()) * ANGLE_BINS as f64).round() as usize % ANGLE_BINS;
        let pattern = &steered[bin * 256..(bin + 1) * 256];
        let centre = (y * level.w + x) as isize;
        let at = |offset: isize| level.smooth[(centre + offset) as usize];
        let mut bits = [0u64; 4];
        for (word, pairs) in bits.iter_mut().zip(pattern.chunks_exact(64)) {
            for (k, &[p, q]) in pairs.iter().enumerate() {
                *word |= u64::from(at(p) < at(q)) << k;
            }
        }
        bits
    }

    /// Each reference descriptor's nearest live one, when it passes the
    /// ratio test and the reference descriptor is that live one's nearest
    /// too (one to one): `(reference index, live index)`.
    fn matches(&self, a: &[Keypoint], b: &[Keypoint]) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        if b.len() < 2 {
            return out;
        }
        let da: Vec<[u64; 4]> = a.iter().map(|k| k.descriptor).collect();
        let db: Vec<[u64; 4]> = b.iter().map(|k| k.descriptor).collect();
        let (forward, back) = pulp::Arch::new().dispatch(Nearest { a: &da, b: &db });
        for (i, &(best, second, at)) in forward.iter().enumerate() {
            if f64::from(best) < self.config.ratio * f64::from(second) && back[at].1 == i {
                out.push((i, at));
            }
        }
        out
    }

    /// The similarity most matches agree on: `(similarity, inliers, rms)`.
    fn ransac(&self, pairs: &[[f64; 4]]) -> Option<(Similarity, usize, f64)> {
        let n = pairs.len();
        let mut rng = SplitMix(self.config.seed);
        let threshold2 = self.config.inlier_px * self.config.inlier_px;
        let [min_scale, max_scale] = self.config.scale_range;
        let mut best: Option<(usize, f64, Similarity)> = None;
        for _ in 0..self.config.ransac_iterations {
            let i = rng.below(n);
            let j = rng.below(n);
            let Some(model) = two_point(&pairs[i], &pairs[j]) else {
                continue;
            };
            if !(min_scale..=max_scale).contains(&model.scale) {
                continue;
            }
            let (count, err) = score(&model, pairs, threshold2);
            let better = best
                .as_ref()
                .is_none_or(|&(c, e, _)| count > c || (count == c && err < e));
            if count >= 2 && better {
                best = Some((count, err, model));
            }
        }
        let (_, _, mut model) = best?;
        for _ in 0..2 {
            let a = model.affine();
            let inliers: Vec<[f64; 4]> = pairs
                .iter()
                .copied()
                .filter(|p| residual2(&a, p) <= threshold2)
                .collect();
            match least_squares(&inliers) {
                Some(refit) if (min_scale..=max_scale).contains(&refit.scale) => model = refit,
                _ => break,
            }
        }
        let (count, err) = score(&model, pairs, threshold2);
        (count >= 2).then(|| (model, count, (err / count as f64).sqrt()))
    }
}

impl Level {
    fn new(w: usize, h: usize, image: Vec<f32>, step: [f64; 2]) -> Self {
        let smooth = box5(&image, w, h);
        Self {
            w,
            h,
            image,
            smooth,
            step,
        }
    }

    /// This level blurred by `[1 2 1]/4` and resampled (bilinear) to
    /// `nw × nh`.
    fn reduced(&self, nw: usize, nh: usize, step: [f64; 2]) -> Self {
        let blurred = blur121(&self.image, self.w, self.h);
        let (sx, sy) = (self.w as f64 / nw as f64, self.h as f64 / nh as f64);
        let columns: Vec<(usize, f32)> = (0..nw)
            .map(|x| {
                let fx = ((x as f64 + 0.5) * sx - 0.5).clamp(0.0, (self.w - 1) as f64);
                let x0 = (fx.floor() as usize).min(self.w - 2);
                (x0, (fx - x0 as f64) as f32)
            })
            .collect();
        let mut image = Vec::with_capacity(nw * nh);
        for y in 0..nh {
            let fy = ((y as f64 + 0.5) * sy - 0.5).clamp(0.0, (self.h - 1) as f64);
            let y0 = (fy.floor() as usize).min(self.h - 2);
            let ty = (fy - y0 as f64) as f32;
            let (upper, lower) = (
                &blurred[y0 * self.w..(y0 + 1) * self.w],
                &blurred[(y0 + 1) * self.w..(y0 + 2) * self.w],
            );
            for &(x0, tx) in &columns {
                let top = upper[x0] * (1.0 - tx) + upper[x0 + 1] * tx;
                let bottom = lower[x0] * (1.0 - tx) + lower[x0 + 1] * tx;
                image.push(top * (1.0 - ty) + bottom * ty);
            }
        }
        Self::new(nw, nh, image, step)
    }
}

/// Each `a` descriptor's nearest and second-nearest `b` distance and the
/// nearest's index, and each `b` descriptor's nearest `a` distance and
/// index (the first on ties), in one pass; dispatched so that
/// `count_ones` is the CPU's `popcnt` where it has one.
struct Nearest<'a> {
    a: &'a [[u64; 4]],
    b: &'a [[u64; 4]],
}

impl pulp::WithSimd for Nearest<'_> {
    type Output = (Vec<(u32, u32, usize)>, Vec<(u32, usize)>);

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> Self::Output {
        let mut back = vec![(u32::MAX, usize::MAX); self.b.len()];
        let mut forward = Vec::with_capacity(self.a.len());
        for (i, da) in self.a.iter().enumerate() {
            let (mut best, mut second, mut at) = (u32::MAX, u32::MAX, 0);
            for (j, (db, nearest)) in self.b.iter().zip(back.iter_mut()).enumerate() {
                let d = hamming(da, db);
                if d < nearest.0 {
                    *nearest = (d, i);
                }
                if d < best {
                    second = best;
                    best = d;
                    at = j;
                } else if d < second {
                    second = d;
                }
            }
            forward.push((best, second, at));
        }
        (forward, back)
    }
}

#[inline(always)]
fn hamming(a: &[u64; 4], b: &[u64; 4]) -> u32 {
    (a[0] ^ b[0]).count_ones()
        + (a[1] ^ b[1]).count_ones()
        + (a[2] ^ b[2]).count_ones()
        + (a[3] ^ b[3]).count_ones()
}

/// The similarity `z' = m·z + t` (complex) through two matches, `None` when
/// their reference points nearly coincide.
fn two_point(p: &[f64; 4], q: &[f64; 4]) -> Option<Similarity> {
    let (dzx, dzy) = (q[0] - p[0], q[1] - p[1]);
    let (dwx, dwy) = (q[2] - p[2], q[3] - p[3]);
    let norm = dzx * dzx + dzy * dzy;
    if norm < 4.0 {
        return None;
    }
    // m = dw / dz
    let (mr, mi) = (
        (dwx * dzx + dwy * dzy) / norm,
        (dwy * dzx - dwx * dzy) / norm,
    );
    Some(from_complex(mr, mi, p))
}

/// The similarity with complex factor `m = (mr, mi)` through the match `p`.
fn from_complex(mr: f64, mi: f64, p: &[f64; 4]) -> Similarity {
    let t = [
        p[2] - (mr * p[0] - mi * p[1]),
        p[3] - (mi * p[0] + mr * p[1]),
    ];
    Similarity {
        scale: mr.hypot(mi),
        rotation_rad: mi.atan2(mr),
        translation: t,
    }
}

/// Squared distance of `p`'s live point from where the affine `a` of a
/// similarity ([`Similarity::affine`]) carries its reference point (as
/// [`Similarity::map_point`]).
fn residual2(a: &[f64; 6], p: &[f64; 4]) -> f64 {
    let (x, y) = (
        p[0] + a[0] * p[0] + a[1] * p[1] + a[2],
        p[1] + a[3] * p[0] + a[4] * p[1] + a[5],
    );
    (x - p[2]).powi(2) + (y - p[3]).powi(2)
}

/// Inliers within `threshold2` and the sum of their squared residuals.
fn score(model: &Similarity, pairs: &[[f64; 4]], threshold2: f64) -> (usize, f64) {
    let a = model.affine();
    let mut count = 0;
    let mut sum = 0.0;
    for p in pairs {
        let r2 = residual2(&a, p);
        if r2 <= threshold2 {
            count += 1;
            sum += r2;
        }
    }
    (count, sum)
}

/// The least-squares similarity of the matches (complex regression of the
/// live points on the reference points), `None` for fewer than two or
/// coincident reference points.
fn least_squares(pairs: &[[f64; 4]]) -> Option<Similarity> {
    if pairs.len() < 2 {
        return None;
    }
    let n = pairs.len() as f64;
    let mean = |k: usize| pairs.iter().map(|p| p[k]).sum::<f64>() / n;
    let (zx, zy, wx, wy) = (mean(0), mean(1), mean(2), mean(3));
    let (mut num_r, mut num_i, mut den) = (0.0, 0.0, 0.0);
    for p in pairs {
        let (ax, ay, bx, by) = (p[0] - zx, p[1] - zy, p[2] - wx, p[3] - wy);
        // Σ conj(a)·b and Σ |a|²
        num_r += ax * bx + ay * by;
        num_i += ax * by - ay * bx;
        den += ax * ax + ay * ay;
    }
    if den < 1e-9 {
        return None;
    }
    Some(from_complex(num_r / den, num_i / den, &[zx, zy, wx, wy]))
}

/// The Harris response of the Sobel structure tensor summed over 5×5
/// (zero on the outermost three pixels).
fn harris(image: &[f32], w: usize, h: usize) -> Vec<f32> {
    let mut xx = vec![0.0f32; w * h];
    let mut yy = vec![0.0f32; w * h];
    let mut xy = vec![0.0f32; w * h];
    for y in 1..h - 1 {
        let (up, mid, down) = (
            &image[(y - 1) * w..y * w],
            &image[y * w..(y + 1) * w],
            &image[(y + 1) * w..(y + 2) * w],
        );
        for x in 1..w - 1 {
            let gx = (up[x + 1] + 2.0 * mid[x + 1] + down[x + 1])
                - (up[x - 1] + 2.0 * mid[x - 1] + down[x - 1]);
            let gy =
                (down[x - 1] + 2.0 * down[x] + down[x + 1]) - (up[x - 1] + 2.0 * up[x] + up[x + 1]);
            let k = y * w + x;
            xx[k] = gx * gx;
            yy[k] = gy * gy;
            xy[k] = gx * gy;
        }
    }
    let (sxx, syy, sxy) = (
        box_sum(&xx, w, h, 2),
        box_sum(&yy, w, h, 2),
        box_sum(&xy, w, h, 2),
    );
    let mut response = vec![0.0f32; w * h];
    for y in 3..h.saturating_sub(3) {
        for x in 3..w.saturating_sub(3) {
            let k = y * w + x;
            let (a, b, c) = (sxx[k], syy[k], sxy[k]);
            response[k] = a * b - c * c - 0.04 * (a + b) * (a + b);
        }
    }
    response
}

/// Sums over the `(2r + 1)²` box, clamped to the image (separable
/// running sums).
fn box_sum(values: &[f32], w: usize, h: usize, r: usize) -> Vec<f32> {
    let mut rows = vec![0.0f32; w * h];
    for (line, out) in values.chunks_exact(w).zip(rows.chunks_exact_mut(w)) {
        let mut sum: f32 = line[..r.min(w)].iter().sum();
        for x in 0..w {
            if x + r < w {
                sum += line[x + r];
            }
            out[x] = sum;
            if x >= r {
                sum -= line[x - r];
            }
        }
    }
    let mut out = vec![0.0f32; w * h];
    let mut sum = vec![0.0f32; w];
    for row in rows.chunks_exact(w).take(r.min(h)) {
        sum.iter_mut().zip(row).for_each(|(s, v)| *s += v);
    }
    for y in 0..h {
        if y + r < h {
            let add = &rows[(y + r) * w..(y + r + 1) * w];
            sum.iter_mut().zip(add).for_each(|(s, v)| *s += v);
        }
        out[y * w..(y + 1) * w].copy_from_slice(&sum);
        if y >= r {
            let sub = &rows[(y - r) * w..(y - r + 1) * w];
            sum.iter_mut().zip(sub).for_each(|(s, v)| *s -= v);
        }
    }
    out
}

/// The 5×5 box mean, clamped to the image.
fn box5(values: &[f32], w: usize, h: usize) -> Vec<f32> {
    let sums = box_sum(values, w, h, 2);
    let count = |i: usize, n: usize| ((i + 3).min(n) - i.saturating_sub(2)) as f32;
    let mut out = sums;
    for y in 0..h {
        for x in 0..w {
            out[y * w + x] /= count(x, w) * count(y, h);
        }
    }
    out
}

/// The separable `[1 2 1]/4` blur, edges replicated.
fn blur121(values: &[f32], w: usize, h: usize) -> Vec<f32> {
    let mut rows = vec![0.0f32; w * h];
    for y in 0..h {
        for x in 0..w {
            let l = values[y * w + x.saturating_sub(1)];
            let r = values[y * w + (x + 1).min(w - 1)];
            rows[y * w + x] = 0.25 * l + 0.5 * values[y * w + x] + 0.25 * r;
        }
    }
    let mut out = vec![0.0f32; w * h];
    for y in 0..h {
        let (up, down) = (y.saturating_sub(1), (y + 1).min(h - 1));
        for x in 0..w {
            out[y * w + x] =
                0.25 * rows[up * w + x] + 0.5 * rows[y * w + x] + 0.25 * rows[down * w + x];
        }
    }
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use proptest::prelude::*;

    use super::*;
    use crate::tests::{texture, unit_random};

    fn matcher() -> FeatureMatcher {
        FeatureMatcher::new(FeatureConfig::default()).unwrap()
    }

    /// Largest displacement between two similarities over the corners of a
    /// `w × h` image.
    fn corner_error(a: &Similarity, b: &Similarity, w: u32, h: u32) -> f64 {
        let (cx, cy) = ((f64::from(w) - 1.0) / 2.0, (f64::from(h) - 1.0) / 2.0);
        [(-cx, -cy), (cx, -cy), (-cx, cy), (cx, cy)]
            .iter()
            .map(|&(x, y)| {
                let (p, q) = (a.map_point(x, y), b.map_point(x, y));
                (p.0 - q.0).hypot(p.1 - q.1)
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn a_similarity_at_any_yaw_and_far_shift_is_recovered() {
        let mut state = 7u64;
        for k in 0..6 {
            let truth = Similarity {
                scale: (0.25 * (2.0 * unit_random(&mut state) - 1.0)).exp(),
                rotation_rad: (unit_random(&mut state) * 360.0 - 180.0).to_radians(),
                translation: [
                    (2.0 * unit_random(&mut state) - 1.0) * 40.0,
                    (2.0 * unit_random(&mut state) - 1.0) * 40.0,
                ],
            };
            let reference = texture(160, 128, &Similarity::identity(), 100 + k);
            let live = texture(160, 128, &truth, 100 + k);
            let found = matcher()
                .similarity(&reference, &live)
                .unwrap()
                .expect("an estimate");
            assert!(found.is_reliable(), "{k}: {found:?}");
            let error = corner_error(&found.similarity, &truth, 160, 128);
            assert!(error < 2.0, "{k}: {error:.2} px, {found:?} vs {truth:?}");
            assert_eq!(found.affine, found.similarity.affine());
        }
    }

    /// An image above `max_side` is matched on its box average, and the
    /// estimate is in source pixels all the same.
    #[test]
    fn a_large_image_is_reduced_and_estimated_in_source_pixels() {
        let truth = Similarity {
            scale: 1.05,
            rotation_rad: 0.4,
            translation: [31.0, -17.0],
        };
        let (w, h) = (700, 400);
        let reference = texture(w, h, &Similarity::identity(), 77);
        let live = texture(w, h, &truth, 77);
        let small = FeatureMatcher::new(FeatureConfig {
            max_side: 256,
            ..FeatureConfig::default()
        })
        .unwrap();
        for matcher in [matcher(), small] {
            let found = matcher
                .similarity(&reference, &live)
                .unwrap()
                .expect("an estimate");
            assert!(found.is_reliable(), "{found:?}");
            let error = corner_error(&found.similarity, &truth, w, h);
            assert!(
                error < 3.0,
                "max_side {}: {error:.2} px",
                matcher.config().max_side
            );
        }
    }

    /// Unrelated textures: no similarity gathers the inliers a real match
    /// has. The chance consensus stays below `min_inliers`.
    #[test]
    fn unrelated_textures_are_not_reliable() {
        for seed in 0..6 {
            let a = texture(160, 128, &Similarity::identity(), 300 + seed);
            let b = texture(160, 128, &Similarity::identity(), 900 + seed);
            let found = matcher().similarity(&a, &b).unwrap();
            assert!(
                found.is_none_or(|f| !f.is_reliable()),
                "seed {seed}: {found:?}"
            );
        }
    }

    #[test]
    fn the_same_images_give_the_same_estimate() {
        let truth = Similarity {
            scale: 1.1,
            rotation_rad: 1.0,
            translation: [5.0, -9.0],
        };
        let (a, b) = (
            texture(128, 128, &Similarity::identity(), 5),
            texture(128, 128, &truth, 5),
        );
        let first = matcher().similarity(&a, &b).unwrap();
        let second = matcher().similarity(&a, &b).unwrap();
        assert_eq!(first, second);
        assert!(first.is_some());
    }

    #[test]
    fn bad_input_and_bad_settings_are_typed_errors() {
        let a = texture(64, 64, &Similarity::identity(), 1);
        let b = texture(64, 48, &Similarity::identity(), 1);
        assert!(matches!(
            matcher().similarity(&a, &b),
            Err(GlobalError::SizeMismatch { .. })
        ));
        let mut c = a.clone();
        c.put_pixel(3, 4, [f32::NAN].into());
        assert!(matches!(
            matcher().similarity(&a, &c),
            Err(GlobalError::NonFinite {
                image: "live",
                x: 3,
                y: 4
            })
        ));
        for config in [
            FeatureConfig {
                ratio: 0.0,
                ..FeatureConfig::default()
            },
            FeatureConfig {
                level_scale: 1.0,
                ..FeatureConfig::default()
            },
            FeatureConfig {
                inlier_px: f64::NAN,
                ..FeatureConfig::default()
            },
            FeatureConfig {
                min_inliers: 1,
                ..FeatureConfig::default()
            },
            FeatureConfig {
                max_side: 10,
                ..FeatureConfig::default()
            },
        ] {
            assert!(matches!(
                FeatureMatcher::new(config),
                Err(GlobalError::InvalidConfig { .. })
            ));
        }
    }

    /// An image smaller than the patch has no corner (no panic).
    #[test]
    fn an_image_smaller_than_the_patch_gives_no_estimate() {
        let a = texture(40, 24, &Similarity::identity(), 3);
        let matcher = FeatureMatcher::new(FeatureConfig {
            patch_radius: 30,
            ..FeatureConfig::default()
        })
        .unwrap();
        assert_eq!(matcher.similarity(&a, &a).unwrap(), None);
    }

    /// A flat image has no corner: no estimate, no error, no NaN.
    #[test]
    fn a_flat_image_gives_no_estimate() {
        let flat = Plane::from_pixel(96, 96, [0.5].into());
        assert_eq!(matcher().similarity(&flat, &flat).unwrap(), None);
    }

    /// `from_complex`'s similarity, naively: `x' = s·R(θ)·x + t`.
    fn naive_map(s: &Similarity, x: f64, y: f64) -> (f64, f64) {
        let (sin, cos) = s.rotation_rad.sin_cos();
        (
            s.scale * (cos * x - sin * y) + s.translation[0],
            s.scale * (sin * x + cos * y) + s.translation[1],
        )
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]

        /// Two points and the least squares of exact matches give the
        /// similarity back.
        #[test]
        fn exact_matches_give_the_similarity(
            scale in 0.5f64..2.0, angle in -3.1f64..3.1, tx in -50.0f64..50.0, ty in -50.0f64..50.0,
            seed in 0u64..1000,
        ) {
            let truth = Similarity { scale, rotation_rad: angle, translation: [tx, ty] };
            let mut state = seed;
            let pairs: Vec<[f64; 4]> = (0..12)
                .map(|_| {
                    let (x, y) = (200.0 * unit_random(&mut state) - 100.0, 200.0 * unit_random(&mut state) - 100.0);
                    let (u, v) = naive_map(&truth, x, y);
                    [x, y, u, v]
                })
                .collect();
            for found in [two_point(&pairs[0], &pairs[1]), least_squares(&pairs)] {
                let found = found.unwrap();
                for p in &pairs {
                    let (u, v) = found.map_point(p[0], p[1]);
                    prop_assert!((u - p[2]).abs() < 1e-6 && (v - p[3]).abs() < 1e-6);
                }
            }
        }

        /// RANSAC finds the similarity of 30 % exact matches among 70 %
        /// random ones, and counts them.
        #[test]
        fn ransac_finds_the_consensus_among_outliers(
            scale in 0.6f64..1.6, angle in -3.1f64..3.1, seed in 0u64..1000,
        ) {
            let truth = Similarity { scale, rotation_rad: angle, translation: [7.0, -3.0] };
            let mut state = seed;
            let mut pairs = Vec::new();
            for k in 0..60 {
                let (x, y) = (200.0 * unit_random(&mut state) - 100.0, 200.0 * unit_random(&mut state) - 100.0);
                let (u, v) = if k % 10 < 3 {
                    naive_map(&truth, x, y)
                } else {
                    (200.0 * unit_random(&mut state) - 100.0, 200.0 * unit_random(&mut state) - 100.0)
                };
                pairs.push([x, y, u, v]);
            }
            let (found, inliers, rms) = matcher().ransac(&pairs).unwrap();
            prop_assert!(inliers >= 18, "{inliers}");
            prop_assert!(rms < 1.0);
            let (u, v) = found.map_point(50.0, -20.0);
            let (eu, ev) = naive_map(&truth, 50.0, -20.0);
            prop_assert!((u - eu).abs() < 0.5 && (v - ev).abs() < 0.5);
        }

        /// The one-pass nearest search is the naive double loop.
        #[test]
        fn nearest_matches_the_naive_search(n in 2usize..40, m in 2usize..40, seed in 0u64..1000) {
            let mut state = seed;
            let mut word = || ((unit_random(&mut state) * 65536.0) as u64) << 48 | ((unit_random(&mut state) * 65536.0) as u64);
            let a: Vec<[u64; 4]> = (0..n).map(|_| [word(), word(), word(), word()]).collect();
            let b: Vec<[u64; 4]> = (0..m).map(|_| [word(), word(), word(), word()]).collect();
            let (forward, back) = pulp::Arch::new().dispatch(Nearest { a: &a, b: &b });
            let naive = |x: &[u64; 4], y: &[u64; 4]| (0..4).map(|k| (x[k] ^ y[k]).count_ones()).sum::<u32>();
            for (i, da) in a.iter().enumerate() {
                let mut d: Vec<(u32, usize)> = b.iter().enumerate().map(|(j, db)| (naive(da, db), j)).collect();
                d.sort();
                prop_assert_eq!(forward[i], (d[0].0, d[1].0, d[0].1));
            }
            for (j, db) in b.iter().enumerate() {
                let best = a.iter().enumerate().map(|(i, da)| (naive(da, db), i)).min().unwrap();
                prop_assert_eq!(back[j], best);
            }
        }
    }
}
