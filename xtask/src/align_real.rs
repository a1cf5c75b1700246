//! `cargo xtask align-real` (and the second table of `cargo xtask
//! align-eval`): the aligners on **real imagery** — windows of Landsat tiles
//! (cross-band, cross-sensor, cross-year; exact common grids), windows of a
//! real aerial photo (Brighton Beach) under exact known warps, and
//! consecutive real drone frames — into `real.md`, `real.json` and
//! `real.csv` (one line per case and method, for calibrating the status
//! thresholds).
//!
//! The data is **not** in the repository: it lives beside it, in
//! `../shared/data` (`--data DIR` to point elsewhere); `align-real` says so
//! and exits non-zero when it is absent, `align-eval` skips this table with
//! one line. Front ends do IO: the TIFFs (multi-band uint8, int16) are read
//! here with the `tiff` crate, the PNGs with `image`.
//!
//! Columns:
//! - *small warp* (cross-band, cross-sensor/year, inverted, same sensor,
//!   gain-gamma): a reference window `R` cropped from one image and a live
//!   window `L(p) = I_live(o + c + T⁻¹(p − c))` resampled (bilinear, clamped)
//!   from the other image under the truth `T` (reference → live, centred
//!   window pixels; shift ≤ 3 px, rotation ≤ 5°, zoom 0.95–1.05: a local
//!   method's range);
//! - *any yaw*, *far offset*: 192² windows of the 18 Brighton frames under
//!   exact similarity warps (global-align's generators, shared through
//!   `crates/global-align/tests/support`): yaw 0–360°, zoom 0.8–1.25, shift
//!   ≤ 25 % of the side per component (any yaw) or 25–40 % of the side in
//!   magnitude (far offset); the live view unchanged, inverted or
//!   gain-gamma changed in turn;
//! - *consecutive*: neighbouring frames within a strip at 500×281; the truth
//!   is OpenCV SIFT + RANSAC's estimate (a feature-based estimate with tree
//!   parallax, not exact), so a failure there is > 5 px;
//! - *cross-resolution* (small warp, its own seeded stream after the other
//!   columns, so they keep their cases): a map at about twice the live
//!   view's pixel size or the reverse, from **one acquisition**, so the grid
//!   truth is exact — Landsat 8 and 7 panchromatic (15 m) against their own
//!   30 m red and green bands resampled onto the 15 m grid (area-weighted by
//!   `geo_raster::GeoRaster::resample_onto`, or bilinear between the 30 m
//!   centres), and Olinda bands 3/5/3 against bands 2/7/4 degraded to 2.2×
//!   their pixel size (28.5 → 63 m, exact area average) and brought back;
//!   each pair both ways (map coarse, live coarse).
//!
//! **The cross-sensor/year truth is not exact below a pixel.** The tiles
//! share one grid, but their geolocation does not agree to the sub-pixel:
//! whole-tile translations (OpenCV `findTransformECC` on the intensities and
//! on Sobel gradient magnitudes, `xtask/scripts/landsat_tile_offsets.py`)
//! put Landsat 5 2010 at (0.04–0.23, 0.27–0.51) px from 2000 on the
//! gradients and (−0.35–0.16, 0.75–1.11) px on the intensities (dry vs wet
//! season shading), Landsat 8 at (0.10–0.22, −0.20–0.10) px from Landsat 7
//! on the intensities, consistently over the bands; `beenav align` on the
//! whole Landsat 5 tiles agrees (default aligner, (0.12–0.24, 0.25–0.34)
//! px). A median of ≈ 0.4 px there is mostly the
//! data's own offset; the cross-resolution column is the exact-truth
//! measure of accuracy across sensors and resolutions.
//!
//! Error = the largest displacement error over the window's corners.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use global_align::{FeatureConfig, FeatureMatcher, GlobalAligner, GlobalConfig, Similarity};
use rayon::prelude::*;

use entropy_flow::LucasKanade;
use entropy_image::{
    CeiConfig, EntropyError, GradientMagnitude, Identity, IeiConfig, Mapped, Par, PixelMap, Plane,
    PlaneTransform,
};

#[path = "../../crates/global-align/tests/support/mod.rs"]
mod brighton;
use brighton::{CONSECUTIVE_TOLERANCE_PX, Photometric, SIFT_REFERENCE};
use motion_model::assess::DEFAULT_PROBE_RADIUS_PX;
use motion_model::{
    Affine, AffineFit, Aligner, AlignerSpec, AssessConfig, DirectAligner, DirectEstimator,
    EccAligner, EccConfig, EccEstimator, EccModel, FlowFitAligner, GlobalEccAligner, GlobalMode,
    Status, assess_planes, peak_sharpness,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Settings of the task.
pub struct Options {
    /// Cases per small-warp column (Landsat, same / inverted / gain-gamma).
    pub cases: usize,
    /// Cases per any-yaw and far-offset column.
    pub poses: usize,
    /// Seed of the windows and warps.
    pub seed: u64,
    /// The shared data folder (holding `landsat/` and `brighton-beach/`).
    pub data: PathBuf,
    /// Output folder.
    pub out: PathBuf,
    /// Also write the first N pairs of every column as 16-bit PNGs with
    /// their truth, for the OpenCV peers.
    pub dump_pairs: usize,
    /// Run only the methods whose name contains this text (exploration).
    pub only: Option<String>,
    /// Extra rows: each an `AlignerSpec` as TOML (what differs from the
    /// default), named `spec: TEXT` — how the sweeps quoted in the docs
    /// (`[intensity_refine] max_disagreement_sigmas`, `[ecc] cluster_px`,
    /// `[ecc] smoothing_sigma_px`, …) are rerun.
    pub specs: Vec<String>,
}

/// A failure is an error above this, source pixels (max corner error).
const FAILURE_PX: f64 = 2.0;

/// Side of the any-yaw and far-offset windows (global-align's test side).
const POSE_SIDE: u32 = 192;

/// Largest shift per component of the any-yaw column, fraction of the side.
const ANY_YAW_SHIFT: f64 = 0.25;

/// Far offset: shift magnitude from … to … of the side.
const FAR_SHIFT: (f64, f64) = (0.25, 0.40);

/// The table's columns (the case families).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Column {
    CrossBand,
    CrossSensor,
    CrossResolution,
    AnyYaw,
    FarOffset,
    Inverted,
    Consecutive,
    Same,
    GainGamma,
}

impl Column {
    const ALL: [Column; 9] = [
        Column::CrossBand,
        Column::CrossSensor,
        Column::CrossResolution,
        Column::AnyYaw,
        Column::FarOffset,
        Column::Inverted,
        Column::Consecutive,
        Column::Same,
        Column::GainGamma,
    ];

    fn name(self) -> &'static str {
        match self {
            Column::CrossBand => "cross-band",
            Column::CrossSensor => "cross-sensor/year",
            Column::CrossResolution => "cross-resolution",
            Column::AnyYaw => "any yaw",
            Column::FarOffset => "far offset",
            Column::Inverted => "inverted",
            Column::Consecutive => "consecutive frames*",
            Column::Same => "same sensor",
            Column::GainGamma => "gain-gamma",
        }
    }

    /// Max corner error above which a case is a failure: the consecutive
    /// frames' truth is itself a feature-based estimate (SIFT + RANSAC, tree
    /// parallax), so it gets global-align's tolerance against it.
    fn failure_px(self) -> f64 {
        match self {
            Column::Consecutive => CONSECUTIVE_TOLERANCE_PX,
            _ => FAILURE_PX,
        }
    }
}

/// One registration case.
struct Case {
    column: Column,
    what: String,
    reference: Plane,
    live: Plane,
    truth: Affine,
}

/// A grey image as f32 samples (any range).
struct Gray {
    width: usize,
    height: usize,
    data: Vec<f32>,
}

impl Gray {
    /// Scaled to [0, 1] by its own min and max.
    fn normalised(mut self) -> Self {
        let (lo, hi) = self
            .data
            .iter()
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let span = (hi - lo).max(1e-6);
        for v in &mut self.data {
            *v = (*v - lo) / span;
        }
        self
    }

    fn at(&self, x: f64, y: f64) -> f32 {
        let x = x.clamp(0.0, self.width as f64 - 1.0);
        let y = y.clamp(0.0, self.height as f64 - 1.0);
        let x0 = (x as usize).min(self.width - 2);
        let y0 = (y as usize).min(self.height - 2);
        let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
        let k = y0 * self.width + x0;
        let d = &self.data;
        let top = d[k] + fx * (d[k + 1] - d[k]);
        let bottom = d[k + self.width] + fx * (d[k + self.width + 1] - d[k + self.width]);
        top + fy * (bottom - top)
    }

    /// The `size²` window at `(x0, y0)`, resampled under `truth` (identity
    /// for the reference).
    fn window(&self, x0: usize, y0: usize, size: usize, truth: &Affine) -> Result<Plane, String> {
        let inverse = truth.inverse().ok_or("singular truth")?;
        let c = (size as f64 - 1.0) / 2.0;
        let mut data = Vec::with_capacity(size * size);
        for i in 0..size {
            for j in 0..size {
                let (x, y) = inverse.map_point(j as f64 - c, i as f64 - c);
                data.push(self.at(x0 as f64 + c + x, y0 as f64 + c + y));
            }
        }
        Plane::from_raw(size as u32, size as u32, data).ok_or_else(|| "window size".to_string())
    }
}

/// Every band of a TIFF (uint8, uint16 or int16 samples, chunky or planar).
fn read_tiff_bands(path: &Path) -> Result<Vec<Gray>, String> {
    use tiff::decoder::{Decoder, DecodingResult};
    use tiff::tags::Tag;
    let file = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let err = |e: tiff::TiffError| format!("{}: {e}", path.display());
    let mut decoder = Decoder::new(std::io::BufReader::new(file)).map_err(err)?;
    let (w, h) = decoder.dimensions().map_err(err)?;
    let samples = usize::from(decoder.colortype().map_err(err)?.num_samples());
    let planar = decoder.get_tag_u32(Tag::PlanarConfiguration).unwrap_or(1) == 2;
    let mut result = DecodingResult::U8(Vec::new());
    decoder.read_image_to_buffer(&mut result).map_err(err)?;
    let values: Vec<f32> = match result {
        DecodingResult::U8(v) => v.into_iter().map(f32::from).collect(),
        DecodingResult::U16(v) => v.into_iter().map(f32::from).collect(),
        DecodingResult::I16(v) => v.into_iter().map(f32::from).collect(),
        DecodingResult::I8(v) => v.into_iter().map(f32::from).collect(),
        _ => return Err(format!("{}: unsupported sample type", path.display())),
    };
    let (w, h) = (w as usize, h as usize);
    let n = w * h;
    if values.len() < n * samples {
        return Err(format!(
            "{}: {} samples, expected {w}x{h}x{samples}",
            path.display(),
            values.len()
        ));
    }
    Ok((0..samples)
        .map(|b| Gray {
            width: w,
            height: h,
            data: if planar {
                values[b * n..(b + 1) * n].to_vec()
            } else {
                values
                    .iter()
                    .skip(b)
                    .step_by(samples)
                    .take(n)
                    .copied()
                    .collect()
            },
        })
        .collect())
}

fn read_tiff(path: &Path) -> Result<Gray, String> {
    read_tiff_bands(path)?
        .into_iter()
        .next()
        .ok_or_else(|| format!("{}: no band", path.display()))
}

fn read_plane(path: &Path) -> Result<Plane, String> {
    let image = image::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(image.to_luma32f())
}

fn gray(plane: &Plane) -> Gray {
    Gray {
        width: plane.width() as usize,
        height: plane.height() as usize,
        data: plane.as_raw().clone(),
    }
}

/// A far pose: any yaw, zoom 0.8–1.25 as [`brighton::random_pose`], the
/// shift of magnitude [`FAR_SHIFT`] × `side` in any direction.
fn far_pose(state: &mut u64, side: f64) -> Similarity {
    let mut pose = brighton::random_pose(state, 0.0);
    let r = side * (FAR_SHIFT.0 + (FAR_SHIFT.1 - FAR_SHIFT.0) * brighton::unit_random(state));
    let phi = std::f64::consts::TAU * brighton::unit_random(state);
    pose.translation = [r * phi.cos(), r * phi.sin()];
    pose
}

/// The any-yaw or far-offset cases: windows of the photos under exact
/// similarity warps, the live view unchanged, inverted, gain-gamma in turn.
fn pose_cases(column: Column, photos: &[Plane], n: usize, seed: u64) -> Vec<Case> {
    let side = f64::from(POSE_SIDE);
    let mut state = seed;
    (0..n)
        .map(|k| {
            let index = k % photos.len();
            let photo = &photos[index];
            let mode = Photometric::ALL[(k + k / photos.len()) % Photometric::ALL.len()];
            let (truth, reach_shift) = if column == Column::FarOffset {
                // random_centre keeps `√2 · max_shift` free: the magnitude
                (
                    far_pose(&mut state, side),
                    FAR_SHIFT.1 * side / std::f64::consts::SQRT_2,
                )
            } else {
                let max_shift = ANY_YAW_SHIFT * side;
                (brighton::random_pose(&mut state, max_shift), max_shift)
            };
            let centre = brighton::random_centre(&mut state, photo, POSE_SIDE, reach_shift);
            let (reference, mut live) = brighton::window_pair(photo, centre, POSE_SIDE, &truth);
            mode.apply(&mut live);
            Case {
                column,
                what: format!(
                    "brighton frame {} {mode:?} yaw {:.0} zoom {:.2} shift ({:.0}; {:.0})",
                    index + 18,
                    truth.rotation_rad.to_degrees(),
                    truth.scale,
                    truth.translation[0],
                    truth.translation[1]
                ),
                reference,
                live,
                truth: Affine { a: truth.affine() },
            }
        })
        .collect()
}

/// Neighbouring frames within each strip at 500×281 against the OpenCV SIFT
/// + RANSAC reference global-align's tests hold.
fn consecutive_cases(photos: &[Plane]) -> Vec<Case> {
    let small: Vec<Plane> = photos.iter().map(brighton::half).collect();
    let mut out = Vec::new();
    let mut pair = 0;
    for strip in [18..23, 24..29, 30..35] {
        for n in strip {
            let [scale, rotation_deg, tx, ty] = SIFT_REFERENCE[pair];
            pair += 1;
            out.push(Case {
                column: Column::Consecutive,
                what: format!("brighton frames {n} -> {}", n + 1),
                reference: small[n - 18].clone(),
                live: small[n - 17].clone(),
                truth: Affine::from_similarity(scale, rotation_deg.to_radians(), tx, ty),
            });
        }
    }
    out
}

/// A random small warp (a local method's range).
fn small_warp(rng: &mut ChaCha8Rng) -> Affine {
    Affine::from_similarity(
        rng.random_range(0.95..1.05),
        rng.random_range(-5.0f64..5.0).to_radians(),
        rng.random_range(-3.0..3.0),
        rng.random_range(-3.0..3.0),
    )
}

/// A case from two co-registered images: a window of `size` (the whole
/// image when it is that small) at a random place.
fn pair_case(
    column: Column,
    what: String,
    reference: &Gray,
    live: &Gray,
    size: usize,
    rng: &mut ChaCha8Rng,
) -> Result<Case, String> {
    let size = size.min(reference.width).min(reference.height);
    let x0 = rng.random_range(0..=reference.width - size);
    let y0 = rng.random_range(0..=reference.height - size);
    let truth = small_warp(rng);
    Ok(Case {
        column,
        what,
        reference: reference.window(x0, y0, size, &Affine::identity())?,
        live: live.window(x0, y0, size, &truth)?,
        truth,
    })
}

fn photometric(plane: &Plane, f: impl Fn(f32) -> f32) -> Plane {
    let data = plane.as_raw().iter().map(|&v| f(v)).collect();
    Plane::from_raw(plane.width(), plane.height(), data).unwrap_or_else(|| plane.clone())
}

/// The Brighton Beach frames `DJI_0018.png … DJI_0035.png` of `dir`.
fn brighton_photos(dir: &Path) -> Result<Vec<Plane>, String> {
    (18..=35)
        .map(|id| read_plane(&dir.join(format!("DJI_{id:04}.png"))))
        .collect()
}

/// Every case, seeded.
fn cases(options: &Options) -> Result<Vec<Case>, String> {
    let landsat = options.data.join("landsat");
    let brighton = options.data.join("brighton-beach/small");
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    let mut out = Vec::new();
    let n = options.cases;
    // cross-band: Olinda ETM+ bands 1–5, 7 (index 0–5)
    let olinda: Vec<Gray> = read_tiff_bands(&landsat.join("olinda-l7-etm/L7_ETMs.tif"))?
        .into_iter()
        .map(Gray::normalised)
        .collect();
    let band_pairs = [
        (3, 2, "4 vs 3"),
        (2, 1, "3 vs 2"),
        (4, 5, "5 vs 7"),
        (3, 4, "4 vs 5"),
    ];
    for k in 0..n {
        let (a, b, what) = band_pairs[k % band_pairs.len()];
        out.push(pair_case(
            Column::CrossBand,
            format!("olinda band {what}"),
            &olinda[a],
            &olinda[b],
            128,
            &mut rng,
        )?);
    }
    // cross-sensor / cross-year: L7 2001 vs L8 2013 (same band meaning),
    // L5 2000 vs 2010
    let l78 = landsat.join("l7-2001-l8-2013");
    let l7 = |b: &str| {
        read_tiff(&l78.join(format!("LE07_L1TP_195025_20010730_20170204_01_T1_B{b}.TIF")))
    };
    let l8 = |b: &str| {
        read_tiff(&l78.join(format!("LC08_L1TP_195025_20130707_20170503_01_T1_B{b}.TIF")))
    };
    let l5 = landsat.join("l5-2000-2010");
    let l5a =
        |b: &str| read_tiff(&l5.join(format!("LT05_L1TP_167055_20000309_20161214_01_T1_B{b}.TIF")));
    let l5b = |b: &str| read_tiff(&l5.join(format!("LT51670552010352MLK00_B{b}.tif")));
    let mut sensor_pairs = Vec::new();
    for (b7, b8) in [
        ("8", "8"),
        ("3", "4"),
        ("4", "5"),
        ("5", "6"),
        ("2", "3"),
        ("7", "7"),
    ] {
        sensor_pairs.push((
            format!("L7 B{b7} 2001 vs L8 B{b8} 2013"),
            l7(b7)?.normalised(),
            l8(b8)?.normalised(),
            82,
        ));
    }
    for b in ["1", "2", "3", "4", "5", "7"] {
        sensor_pairs.push((
            format!("L5 B{b} 2000 vs 2010"),
            l5a(b)?.normalised(),
            l5b(b)?.normalised(),
            64,
        ));
    }
    for k in 0..n {
        let (what, a, b, size) = &sensor_pairs[k % sensor_pairs.len()];
        out.push(pair_case(
            Column::CrossSensor,
            what.clone(),
            a,
            b,
            *size,
            &mut rng,
        )?);
    }
    // aerial photo windows: same / inverted / gain-gamma
    let photos = brighton_photos(&brighton)?;
    let frames: Vec<Gray> = photos.iter().map(gray).collect();
    // (the offsets the columns had before the global columns came in)
    for (column, offset) in [
        (Column::Same, 3),
        (Column::Inverted, 2),
        (Column::GainGamma, 4),
    ] {
        for k in 0..n {
            let frame = &frames[(k * 7 + offset) % frames.len()];
            let mut case = pair_case(column, String::new(), frame, frame, 256, &mut rng)?;
            case.what = format!("brighton frame {}", (k * 7 + offset) % frames.len() + 18);
            match column {
                Column::Inverted => case.live = photometric(&case.live, |v| 1.0 - v),
                Column::GainGamma => {
                    case.live = photometric(&case.live, |v| 0.6 * v.max(0.0).powf(0.6) + 0.15);
                }
                _ => {}
            }
            out.push(case);
        }
    }
    out.extend(pose_cases(
        Column::AnyYaw,
        &photos,
        options.poses,
        options.seed ^ 0xA11_7A3,
    ));
    out.extend(pose_cases(
        Column::FarOffset,
        &photos,
        options.poses,
        options.seed ^ 0xFA2_0FF,
    ));
    out.extend(consecutive_cases(&photos));
    // (its own stream, so the columns above keep their cases)
    out.extend(cross_resolution_cases(
        &landsat,
        &olinda,
        n,
        options.seed ^ 0x2E5_0A7,
    )?);
    Ok(out)
}

/// A band read with its georeference (for resampling onto another grid).
fn read_geo(path: &Path) -> Result<geo_raster::GeoRaster, String> {
    geo_raster::read(path, 1).map_err(|e| format!("{}: {e}", path.display()))
}

fn geo_gray(raster: &geo_raster::GeoRaster) -> Gray {
    Gray {
        width: raster.width as usize,
        height: raster.height as usize,
        data: raster.data.clone(),
    }
}

/// `coarse` on the grid of `fine` (same CRS, nested grids), either
/// area-weighted — each coarse pixel a uniform square, the blocky map a
/// GIS tool makes by nearest or area resampling — or bilinear between the
/// coarse pixel centres (a smooth upsampling).
fn onto_grid(
    coarse: &geo_raster::GeoRaster,
    fine: &geo_raster::GeoRaster,
    bilinear: bool,
) -> Result<Gray, String> {
    let target = fine
        .georef
        .ok_or("fine grid without georeference")?
        .transform;
    if !bilinear {
        let resampled = coarse
            .resample_onto(&target, fine.width, fine.height)
            .map_err(|e| e.to_string())?;
        if resampled.data.iter().any(|v| !v.is_finite()) {
            return Err("the coarse band does not cover the fine grid".into());
        }
        return Ok(geo_gray(&resampled));
    }
    let source = coarse
        .georef
        .ok_or("coarse band without georeference")?
        .transform;
    let grid = geo_gray(coarse);
    let mut data = Vec::with_capacity(fine.data.len());
    for row in 0..fine.height {
        for col in 0..fine.width {
            let (e, n) = target.pixel_to_map(f64::from(col) + 0.5, f64::from(row) + 0.5);
            let (x, y) = source.map_to_pixel(e, n);
            data.push(grid.at(x - 0.5, y - 0.5));
        }
    }
    Ok(Gray {
        width: fine.width as usize,
        height: fine.height as usize,
        data,
    })
}

/// `band` degraded to `ratio` times its pixel size (exact area average)
/// and brought back onto its own grid, area-weighted or bilinear.
fn degraded(band: &Gray, ratio: f64, bilinear: bool) -> Result<Gray, String> {
    use geo_raster::{GeoRaster, GeoReference, GeoTransform, SampleFormat};
    let transform = GeoTransform::new(0.0, 0.0, 1.0, 1.0).map_err(|e| e.to_string())?;
    let fine = GeoRaster::new(
        band.width as u32,
        band.height as u32,
        band.data.clone(),
        SampleFormat::F32,
        Some(GeoReference {
            transform,
            crs: None,
        }),
    )
    .map_err(|e| e.to_string())?;
    let coarse_transform = GeoTransform::new(0.0, 0.0, ratio, ratio).map_err(|e| e.to_string())?;
    // whole coarse pixels inside the fine grid only
    let cw = (band.width as f64 / ratio).floor() as u32;
    let ch = (band.height as f64 / ratio).floor() as u32;
    let coarse = fine
        .resample_onto(&coarse_transform, cw, ch)
        .map_err(|e| e.to_string())?;
    // the fine grid that the coarse one covers
    let covered = GeoRaster::new(
        (f64::from(cw) * ratio).floor() as u32,
        (f64::from(ch) * ratio).floor() as u32,
        vec![0.0; ((f64::from(cw) * ratio).floor() * (f64::from(ch) * ratio).floor()) as usize],
        SampleFormat::F32,
        Some(GeoReference {
            transform,
            crs: None,
        }),
    )
    .map_err(|e| e.to_string())?;
    onto_grid(&coarse, &covered, bilinear)
}

/// The cross-resolution column: a map at about twice the live view's pixel
/// size (or the reverse) from the same acquisition, so the grid truth is
/// exact — Landsat 8 and 7 panchromatic (15 m) against their own 30 m
/// bands resampled onto the 15 m grid, and Olinda bands against another
/// band degraded to 2.2× its pixel size (28.5 → 63 m).
fn cross_resolution_cases(
    landsat: &Path,
    olinda: &[Gray],
    n: usize,
    seed: u64,
) -> Result<Vec<Case>, String> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let l78 = landsat.join("l7-2001-l8-2013");
    let l8 =
        |b: &str| read_geo(&l78.join(format!("LC08_L1TP_195025_20130707_20170503_01_T1_B{b}.TIF")));
    let l7 =
        |b: &str| read_geo(&l78.join(format!("LE07_L1TP_195025_20010730_20170204_01_T1_B{b}.TIF")));
    // (what, sharp, coarse-on-the-sharp-grid, window)
    let mut pairs: Vec<(String, Gray, Gray, usize)> = Vec::new();
    let (p8, p7) = (l8("8")?, l7("8")?);
    for (sensor, pan, band, name) in [
        ("L8", &p8, l8("4")?, "B4 red"),
        ("L8", &p8, l8("3")?, "B3 green"),
        ("L7", &p7, l7("3")?, "B3 red"),
        ("L7", &p7, l7("2")?, "B2 green"),
    ] {
        for bilinear in [false, true] {
            let how = if bilinear { "bilinear" } else { "area" };
            pairs.push((
                format!("{sensor} B8 15 m vs {name} 30 m ({how})"),
                geo_gray(pan).normalised(),
                onto_grid(&band, pan, bilinear)?.normalised(),
                64,
            ));
        }
    }
    for (a, b, what) in [(2, 1, "3 vs 2"), (4, 5, "5 vs 7"), (2, 3, "3 vs 4")] {
        for bilinear in [false, true] {
            let how = if bilinear { "bilinear" } else { "area" };
            let coarse = degraded(&olinda[b], 2.2, bilinear)?.normalised();
            let sharp = Gray {
                width: coarse.width,
                height: coarse.height,
                data: (0..coarse.height)
                    .flat_map(|i| {
                        olinda[a].data[i * olinda[a].width..i * olinda[a].width + coarse.width]
                            .iter()
                            .copied()
                    })
                    .collect(),
            }
            .normalised();
            pairs.push((
                format!("olinda band {what} at 2.2x pixels ({how})"),
                sharp,
                coarse,
                128,
            ));
        }
    }
    // every pair both ways at least once
    let round = 2 * pairs.len();
    let mut out = Vec::new();
    for k in 0..n.div_ceil(round) * round {
        let (what, sharp, coarse, size) = &pairs[k % pairs.len()];
        // the stored map is the coarse one in even cases, the live view in odd
        let (reference, live, side) = if (k / pairs.len()).is_multiple_of(2) {
            (coarse, sharp, "map coarse")
        } else {
            (sharp, coarse, "live coarse")
        };
        out.push(pair_case(
            Column::CrossResolution,
            format!("{what}, {side}"),
            reference,
            live,
            *size,
            &mut rng,
        )?);
    }
    Ok(out)
}

/// A plane normalised to zero local mean and unit local standard deviation
/// over a `(2r + 1)²` box (prototype of a cross-sensor plane).
#[derive(Clone, Copy)]
struct LocalNorm {
    radius: usize,
}

/// Box sums of a `w × h` array by an integral image; the box is clipped.
fn box_mean(data: &[f64], w: usize, h: usize, r: usize) -> Vec<f64> {
    let mut integral = vec![0.0; (w + 1) * (h + 1)];
    for i in 0..h {
        let mut row = 0.0;
        for j in 0..w {
            row += data[i * w + j];
            integral[(i + 1) * (w + 1) + j + 1] = integral[i * (w + 1) + j + 1] + row;
        }
    }
    let mut out = vec![0.0; w * h];
    for i in 0..h {
        let (i0, i1) = (i.saturating_sub(r), (i + r + 1).min(h));
        for j in 0..w {
            let (j0, j1) = (j.saturating_sub(r), (j + r + 1).min(w));
            let s = integral[i1 * (w + 1) + j1]
                - integral[i0 * (w + 1) + j1]
                - integral[i1 * (w + 1) + j0]
                + integral[i0 * (w + 1) + j0];
            out[i * w + j] = s / ((i1 - i0) * (j1 - j0)) as f64;
        }
    }
    out
}

impl PlaneTransform for LocalNorm {
    fn apply(&self, src: &Plane, _par: Par) -> Result<Mapped, EntropyError> {
        let (w, h) = (src.width() as usize, src.height() as usize);
        let data: Vec<f64> = src.as_raw().iter().map(|&v| f64::from(v)).collect();
        let squares: Vec<f64> = data.iter().map(|v| v * v).collect();
        let mean = box_mean(&data, w, h, self.radius);
        let mean_sq = box_mean(&squares, w, h, self.radius);
        let floor = 1e-4;
        let out = (0..w * h)
            .map(|k| {
                let var = (mean_sq[k] - mean[k] * mean[k]).max(0.0);
                ((data[k] - mean[k]) / (var + floor).sqrt()) as f32
            })
            .collect();
        Ok(Mapped {
            plane: Plane::from_raw(src.width(), src.height(), out).unwrap_or_else(|| src.clone()),
            map: PixelMap::identity(src.width(), src.height()),
        })
    }

    fn name(&self) -> &'static str {
        "local-norm"
    }
}

/// How a method aligns.
enum Kind {
    /// A local aligner; the transform gives the assessment numbers.
    Local {
        aligner: Box<dyn Aligner>,
        transform: Arc<dyn PlaneTransform>,
    },
    /// global-align's phase correlation alone (translation).
    GlobalTranslation,
    /// global-align's Fourier–Mellin similarity alone.
    GlobalSimilarity,
    /// global-align's feature-based similarity alone (`FeatureMatcher`).
    Features,
}

/// A method: its name and how it aligns.
struct Method {
    name: String,
    kind: Kind,
}

fn methods() -> Vec<Method> {
    let transforms: Vec<Arc<dyn PlaneTransform>> = vec![
        Arc::new(Identity),
        Arc::new(IeiConfig::paper()),
        Arc::new(CeiConfig::paper()),
        Arc::new(LocalNorm { radius: 7 }),
        Arc::new(GradientMagnitude::defaults()),
    ];
    let mut out = Vec::new();
    let local =
        |name: String, aligner: Box<dyn Aligner>, transform: &Arc<dyn PlaneTransform>| Method {
            name,
            kind: Kind::Local {
                aligner,
                transform: transform.clone(),
            },
        };
    for t in &transforms {
        let name = t.name();
        let with_model = |model| {
            EccEstimator::new(EccConfig {
                model,
                nearest_similarity: false,
                ..EccConfig::defaults()
            })
        };
        for (label, estimator) in [
            ("ecc affine", with_model(EccModel::Affine)),
            ("ecc similarity", with_model(EccModel::Similarity)),
        ] {
            out.push(local(
                format!("{name} / {label}"),
                Box::new(EccAligner {
                    transform: t.clone(),
                    assess: AssessConfig::for_ecc(&estimator.config),
                    estimator,
                }),
                t,
            ));
        }
        out.push(local(
            format!("{name} / direct (SSD)"),
            Box::new(DirectAligner {
                transform: t.clone(),
                estimator: DirectEstimator::default(),
            }),
            t,
        ));
        if matches!(name, "identity" | "grad-mag") {
            out.push(local(
                format!("{name} / pyramid LK + fit"),
                Box::new(FlowFitAligner {
                    transform: t.clone(),
                    flow: LucasKanade::default(),
                    fit: AffineFit::paper_defaults(),
                }),
                t,
            ));
        }
    }
    out.push(Method {
        name: "global-align translation (no refinement)".to_string(),
        kind: Kind::GlobalTranslation,
    });
    out.push(Method {
        name: "global-align similarity (no refinement)".to_string(),
        kind: Kind::GlobalSimilarity,
    });
    out.push(Method {
        name: "global-align features (no refinement)".to_string(),
        kind: Kind::Features,
    });
    // the library's default aligner (`beenav align` with no method flags):
    // global similarity, then ECC affine on the gradient-magnitude plane,
    // reported as its nearest similarity (refitted when the affine is ok and
    // sheared), the orientation channels as the fallback of an estimate that
    // is not ok
    match AlignerSpec::default().build() {
        Ok(aligner) => {
            let gradient: Arc<dyn PlaneTransform> = Arc::new(GradientMagnitude::defaults());
            out.push(local(
                "default: global + grad-mag / ecc affine, nearest similarity refitted when sheared, orientation fallback (AlignerSpec::default)".to_string(),
                aligner,
                &gradient,
            ));
        }
        Err(e) => eprintln!("align-real: the default AlignerSpec does not build: {e}"),
    }
    // the default without each of its last two additions (the refinement
    // on the intensities, the cluster-robust covariance, the similarity
    // refit), and with its similarity nearest in the fit's metric (opt-in):
    // before/after rows
    let with_ecc = |ecc: EccConfig| AlignerSpec {
        ecc,
        ..AlignerSpec::default()
    };
    let ecc = EccConfig::defaults();
    for (label, spec) in [
        (
            "default without the orientation fallback (ecc_plane = \"transform\", the navigation preset's)",
            AlignerSpec {
                ecc_plane: motion_model::EccPlane::Transform,
                ..AlignerSpec::default()
            },
        ),
        (
            "default without the feature start (features.enabled = false, the default up to session 12)",
            AlignerSpec {
                features: motion_model::FeatureStage {
                    enabled: false,
                    ..motion_model::FeatureStage::defaults()
                },
                ..AlignerSpec::default()
            },
        ),
        (
            "default without intensity refinement",
            AlignerSpec {
                intensity_refine: motion_model::IntensityRefine::off(),
                ..AlignerSpec::default()
            },
        ),
        (
            "default with the classic covariance",
            with_ecc(EccConfig {
                cluster_px: 0,
                ..ecc
            }),
        ),
        (
            "default with the nearest similarity in the fit's metric",
            with_ecc(EccConfig {
                weighted_similarity: true,
                ..ecc
            }),
        ),
        (
            "default without the similarity refit (the projection alone, the default up to session 10)",
            with_ecc(EccConfig {
                refit_similarity: false,
                ..ecc
            }),
        ),
        (
            "default with the orientation plane (ecc_plane = \"orientation\")",
            AlignerSpec {
                ecc_plane: motion_model::EccPlane::Orientation,
                ..AlignerSpec::default()
            },
        ),
    ] {
        match spec.build() {
            Ok(aligner) => {
                let gradient: Arc<dyn PlaneTransform> = Arc::new(GradientMagnitude::defaults());
                out.push(local(label.to_string(), aligner, &gradient));
            }
            Err(e) => eprintln!("align-real: {label} does not build: {e}"),
        }
    }
    // the previous default, ECC affine reported with its shear, and ECC
    // similarity fitted as such, after the same global stage (before/after)
    for (label, model) in [
        (
            "default with ecc affine (the previous default)",
            EccModel::Affine,
        ),
        ("default with ecc similarity fitted", EccModel::Similarity),
    ] {
        match GlobalEccAligner::new(
            GradientMagnitude::defaults(),
            GlobalMode::Auto,
            GlobalConfig::default(),
            EccEstimator::new(EccConfig {
                model,
                nearest_similarity: false,
                ..EccConfig::defaults()
            }),
            AssessConfig::for_ecc(&EccConfig::defaults()),
        ) {
            Ok(aligner) => {
                let gradient: Arc<dyn PlaneTransform> = Arc::new(GradientMagnitude::defaults());
                out.push(local(label.to_string(), Box::new(aligner), &gradient));
            }
            Err(e) => eprintln!("align-real: {label} does not build: {e}"),
        }
    }
    out
}

/// What one method did on one case.
struct Outcome {
    error_px: f64,
    flagged: bool,
    line: String,
    time_ms: f64,
    /// The estimate's own largest corner standard deviation (NaN when it
    /// has no covariance).
    corner_std_px: f64,
}

fn corner_error(estimate: &Affine, truth: &Affine, reference: &Plane) -> f64 {
    let d = Affine {
        a: std::array::from_fn(|k| estimate.a[k] - truth.a[k]),
    };
    d.max_corner_flow(
        f64::from(reference.width()) / 2.0,
        f64::from(reference.height()) / 2.0,
    )
}

/// The CSV fields after the error: status, zncc, overlap, corner σ, scale,
/// anisotropy, psr, the peak sharpness (neighbour ratio, relative; empty
/// where the method has none).
fn status_text(status: &Status) -> String {
    match status {
        Status::Ok => "ok".to_string(),
        Status::Unreliable(u) => format!("{u}").replace(',', ";"),
        _ => "other".to_string(),
    }
}

fn run_case(method: &Method, case: &Case, global: &mut GlobalAligner) -> Outcome {
    let start = Instant::now();
    // (affine, flagged, csv fields after the error, corner σ)
    let result: Result<(Affine, bool, String, f64), String> = match &method.kind {
        Kind::Local { aligner, transform } => aligner
            .align(&case.reference, &case.live, Par::Seq)
            .map_err(|e| e.to_string())
            .map(|estimate| {
                let assessment = match (
                    transform.apply(&case.reference, Par::Seq),
                    transform.apply(&case.live, Par::Seq),
                ) {
                    (Ok(r), Ok(l)) => Some((
                        assess_planes(&r, &l, &estimate),
                        peak_sharpness(&r, &l, &estimate.affine, DEFAULT_PROBE_RADIUS_PX),
                    )),
                    _ => None,
                };
                let numbers = assessment.map_or_else(
                    || ",,,,,,,".to_string(),
                    |(a, s)| {
                        format!(
                            "{:.4},{:.4},{:.4},{:.5},{:.5},,{:.4},{:.4}",
                            a.zncc,
                            a.overlap,
                            a.corner_std_px,
                            a.scale,
                            a.anisotropy,
                            s.neighbour_ratio,
                            s.relative
                        )
                    },
                );
                (
                    estimate.affine,
                    !estimate.status.is_ok(),
                    format!("{},{numbers}", status_text(&estimate.status)),
                    motion_model::corner_std(
                        &estimate.covariance,
                        f64::from(case.reference.width()) / 2.0,
                        f64::from(case.reference.height()) / 2.0,
                    ),
                )
            }),
        Kind::GlobalTranslation => global
            .translation(&case.reference, &case.live)
            .map_err(|e| e.to_string())
            .map(|t| {
                let reliable = t.is_reliable();
                (
                    Affine::from_similarity(1.0, 0.0, t.translation[0], t.translation[1]),
                    !reliable,
                    format!(
                        "{},,,,,,{:.2},,",
                        if reliable { "ok" } else { "low psr" },
                        t.confidence.psr
                    ),
                    f64::NAN,
                )
            }),
        Kind::Features => FeatureMatcher::new(FeatureConfig::default())
            .and_then(|m| m.similarity(&case.reference, &case.live))
            .map_err(|e| e.to_string())
            .and_then(|found| found.ok_or_else(|| "no feature estimate".to_string()))
            .map(|f| {
                let reliable = f.is_reliable();
                (
                    Affine { a: f.affine },
                    !reliable,
                    format!(
                        "{},,,,,,,,",
                        if reliable {
                            "ok".to_string()
                        } else {
                            format!("{} inliers of {} matches", f.inliers, f.matches)
                        }
                    ),
                    f64::NAN,
                )
            }),
        Kind::GlobalSimilarity => global
            .similarity(&case.reference, &case.live)
            .map_err(|e| e.to_string())
            .map(|s| {
                let reliable = s.is_reliable();
                (
                    Affine { a: s.affine },
                    !reliable,
                    format!(
                        "{},,,,,,{:.2},,",
                        if reliable { "ok" } else { "low psr" },
                        s.confidence.psr
                    ),
                    f64::NAN,
                )
            }),
    };
    let time_ms = start.elapsed().as_secs_f64() * 1e3;
    match result {
        Ok((affine, flagged, fields, corner_std_px)) => {
            let error_px = corner_error(&affine, &case.truth, &case.reference);
            let error_px = if error_px.is_finite() {
                error_px
            } else {
                f64::INFINITY
            };
            Outcome {
                error_px,
                flagged,
                line: format!("{error_px:.4},{fields}"),
                time_ms,
                corner_std_px,
            }
        }
        Err(e) => Outcome {
            error_px: f64::INFINITY,
            flagged: true,
            line: format!("inf,error: {},,,,,,,,", e.replace(',', ";")),
            time_ms,
            corner_std_px: f64::NAN,
        },
    }
}

/// Median of finite values (failures count as +∞, so they push the median up).
fn median(values: &mut [f64]) -> f64 {
    if values.is_empty() {
        return f64::NAN;
    }
    values.sort_by(f64::total_cmp);
    let m = values.len() / 2;
    if values.len() % 2 == 1 {
        values[m]
    } else {
        0.5 * (values[m - 1] + values[m])
    }
}

/// Write the first `n` cases of each column as 16-bit PNGs and a truth table.
fn dump_pairs(cases: &[Case], n: usize, dir: &Path) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut truth = String::from("id\tcolumn\ta1\ta2\ta3\ta4\ta5\ta6\n");
    for column in Column::ALL {
        for (k, case) in cases
            .iter()
            .filter(|c| c.column == column)
            .take(n)
            .enumerate()
        {
            let id = format!("{}-{k}", column.name().replace(['/', ' ', '*'], "-"));
            for (plane, suffix) in [(&case.reference, "ref"), (&case.live, "live")] {
                let (w, h) = plane.dimensions();
                let data: Vec<u16> = plane
                    .as_raw()
                    .iter()
                    .map(|v| (v.clamp(0.0, 1.0) * 65535.0).round() as u16)
                    .collect();
                let image = image::ImageBuffer::<image::Luma<u16>, _>::from_raw(w, h, data)
                    .ok_or("png buffer")?;
                let path = dir.join(format!("{id}_{suffix}.png"));
                image
                    .save(&path)
                    .map_err(|e| format!("{}: {e}", path.display()))?;
            }
            let a = case.truth.a;
            let _ = writeln!(
                truth,
                "{id}\t{}\t{}\t{}\t{}\t{}\t{}\t{}",
                column.name(),
                a[0],
                a[1],
                a[2],
                a[3],
                a[4],
                a[5]
            );
        }
    }
    std::fs::write(dir.join("truth.tsv"), truth).map_err(|e| e.to_string())
}

/// One cell of the table.
#[derive(serde::Serialize)]
struct Cell {
    method: String,
    column: &'static str,
    cases: usize,
    failure_px: f64,
    median_error_px: Option<f64>,
    failures: usize,
    failures_flagged: usize,
    good: usize,
    false_alarms: usize,
    /// Median of error / the estimate's own corner σ over the good cases
    /// (how far the covariance can be trusted; ≈ 1–2 when honest).
    median_error_over_sigma: Option<f64>,
}

/// Whether `data` holds what the task reads.
pub fn data_present(data: &Path) -> bool {
    data.join("landsat").is_dir() && data.join("brighton-beach").is_dir()
}

/// A CSV field, quoted (RFC 4180) when it holds a comma, a quote or a line
/// break.
fn csv_field(text: &str) -> String {
    if text.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

/// The table, into `options.out`: `real.md`, `real.json`, `real.csv`.
pub fn run(options: &Options) -> Result<(), String> {
    if !data_present(&options.data) {
        return Err(format!(
            "align-real needs the real imagery beside the repository, in {} (landsat/ and \
             brighton-beach/; see their READMEs); it is not part of the repository — pass \
             --data DIR if it lives elsewhere",
            options.data.display()
        ));
    }
    let started = Instant::now();
    let cases = cases(options)?;
    std::fs::create_dir_all(&options.out).map_err(|e| format!("{}: {e}", options.out.display()))?;
    if options.dump_pairs > 0 {
        dump_pairs(&cases, options.dump_pairs, &options.out.join("pairs"))?;
    }
    let mut methods = methods();
    for text in &options.specs {
        let spec: AlignerSpec =
            toml::from_str(text).map_err(|e| format!("--spec {text:?}: {e}"))?;
        let built = |e: motion_model::MotionError| format!("--spec {text:?}: {e}");
        let transform: Arc<dyn PlaneTransform> = Arc::from(spec.transform().map_err(built)?);
        methods.push(Method {
            name: format!("spec: {}", text.replace('\n', "; ")),
            kind: Kind::Local {
                aligner: spec.build().map_err(built)?,
                transform,
            },
        });
    }
    if let Some(only) = &options.only {
        methods.retain(|m| m.name.contains(only.as_str()));
    }
    let mut csv = String::from(
        "method,column,case,error_px,status,zncc,overlap,corner_std_px,scale,anisotropy,psr,neighbour_ratio,sharpness\n",
    );
    let count = |column| cases.iter().filter(|c| c.column == column).count();
    let mut table = String::new();
    let _ = writeln!(
        table,
        "# Real imagery (seed {})\n\n\
         Data: `../shared/data` beside the repository (Landsat: USGS, public domain; Brighton \
         Beach drone frames: BSD-2). Cases per column: {} cross-band, {} cross-sensor/year, {} \
         cross-resolution, {} any yaw, {} far offset, {} inverted, {} consecutive, {} same sensor, {} gain-gamma.\n\n\
         Cell: median max-corner error px / failures / failures flagged / false alarms of the \
         good ones (good but status not ok). A failure is an error > {FAILURE_PX} px or an \
         error return; *consecutive frames: the truth is OpenCV SIFT + RANSAC's estimate (a \
         feature-based estimate with tree parallax, not exact), failure > \
         {CONSECUTIVE_TOLERANCE_PX} px. Small-warp columns (cross-band, cross-sensor/year, \
         cross-resolution, inverted, same sensor, gain-gamma): shift ≤ 3 px, yaw ≤ 5°, zoom 0.95–1.05. Any yaw: \
         {POSE_SIDE}² windows, yaw 0–360°, zoom 0.8–1.25, shift ≤ {:.0} % of the side per \
         component; far offset: shift {:.0}–{:.0} % of the side; both with the live view \
         unchanged, inverted, gain-gamma in turn.\n",
        options.seed,
        count(Column::CrossBand),
        count(Column::CrossSensor),
        count(Column::CrossResolution),
        count(Column::AnyYaw),
        count(Column::FarOffset),
        count(Column::Inverted),
        count(Column::Consecutive),
        count(Column::Same),
        count(Column::GainGamma),
        100.0 * ANY_YAW_SHIFT,
        100.0 * FAR_SHIFT.0,
        100.0 * FAR_SHIFT.1,
    );
    let _ = write!(table, "| method |");
    for column in Column::ALL {
        let _ = write!(table, " {} |", column.name());
    }
    let _ = writeln!(
        table,
        " median ms |\n|---|{}---|",
        "---|".repeat(Column::ALL.len())
    );
    let mut cells = Vec::new();
    let mut calibration = String::new();
    for method in &methods {
        let method_start = Instant::now();
        let outcomes: Vec<Outcome> = cases
            .par_iter()
            .map_init(
                || GlobalAligner::new(GlobalConfig::default()),
                |global, case| match global {
                    Ok(global) => run_case(method, case, global),
                    Err(e) => Outcome {
                        error_px: f64::INFINITY,
                        flagged: true,
                        line: format!("inf,error: {e},,,,,,,,"),
                        time_ms: 0.0,
                        corner_std_px: f64::NAN,
                    },
                },
            )
            .collect();
        let _ = write!(table, "| {} |", method.name);
        let mut times = Vec::new();
        let mut calibration_row = format!("| {} |", method.name);
        let mut any_sigma = false;
        for column in Column::ALL {
            let mut errors = Vec::new();
            let mut ratios = Vec::new();
            let (mut failures, mut flagged_failures, mut false_alarms, mut good) = (0, 0, 0, 0);
            for (case, outcome) in cases
                .iter()
                .zip(&outcomes)
                .filter(|(c, _)| c.column == column)
            {
                let _ = writeln!(
                    csv,
                    "{},{},{},{}",
                    csv_field(&method.name),
                    csv_field(column.name()),
                    csv_field(&case.what),
                    outcome.line
                );
                times.push(outcome.time_ms);
                errors.push(outcome.error_px);
                if outcome.error_px > column.failure_px() {
                    failures += 1;
                    flagged_failures += usize::from(outcome.flagged);
                } else {
                    good += 1;
                    false_alarms += usize::from(outcome.flagged);
                    if outcome.corner_std_px > 0.0 {
                        ratios.push(outcome.error_px / outcome.corner_std_px);
                    }
                }
            }
            let median_error = median(&mut errors);
            let ratio = median(&mut ratios);
            any_sigma |= ratio.is_finite();
            let _ = write!(calibration_row, " {ratio:.2} |");
            let _ = write!(
                table,
                " {median_error:.3} / {failures} / {flagged_failures} / {false_alarms} of {good} |",
            );
            cells.push(Cell {
                method: method.name.clone(),
                column: column.name(),
                cases: errors.len(),
                failure_px: column.failure_px(),
                median_error_px: median_error.is_finite().then_some(median_error),
                failures,
                failures_flagged: flagged_failures,
                good,
                false_alarms,
                median_error_over_sigma: ratio.is_finite().then_some(ratio),
            });
        }
        if any_sigma {
            let _ = writeln!(calibration, "{calibration_row}");
        }
        let median_ms = median(&mut times);
        let _ = writeln!(table, " {median_ms:.2} |");
        eprintln!(
            "align-real: {} ({:.1} s)",
            method.name,
            method_start.elapsed().as_secs_f64()
        );
    }
    let _ = writeln!(
        table,
        "\nmedian ms: wall time of one call, all columns, {} threads sharing the machine \
         (indicative only; the criterion benches are the reference).",
        rayon::current_num_threads()
    );
    let _ = write!(
        table,
        "\n## Calibration of the covariance\n\nMedian over the good cases (error within the \
         failure bound) of error / the estimate's own largest corner standard deviation: about \
         1–2 when the covariance is honest, larger when it is optimistic (the \
         consecutive column's truth is itself uncertain by pixels).\n\n| method |"
    );
    for column in Column::ALL {
        let _ = write!(table, " {} |", column.name());
    }
    let _ = writeln!(table, "\n|---|{}", "---|".repeat(Column::ALL.len()));
    table.push_str(&calibration);
    let json = serde_json::to_string_pretty(&cells).map_err(|e| e.to_string())?;
    for (name, bytes) in [
        ("real.md", table.as_bytes()),
        ("real.json", json.as_bytes()),
        ("real.csv", csv.as_bytes()),
    ] {
        let path = options.out.join(name);
        crate::output::write_atomic(&path, bytes)
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    print!("{table}");
    eprintln!(
        "align-real: wrote {} (and real.json, real.csv) in {:.0} s",
        options.out.join("real.md").display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// No silent failure on the consecutive drone frames: every one of the
    /// 15 pairs is within the SIFT reference's tolerance or flagged. The
    /// default up to session 10, which reported the affine's projection,
    /// failed this on frames 30 → 31 (5.3 px off with status `ok`); the
    /// shear-gated similarity refit (`EccConfig::refit_similarity`) lands
    /// it at 2.1 px. Needs `../shared/data/brighton-beach` (skipped, with a
    /// message, when absent).
    #[test]
    fn the_default_reports_no_consecutive_frame_failure_as_ok() {
        let dir =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/brighton-beach/small");
        if !dir.is_dir() {
            eprintln!(
                "SKIPPED: the consecutive-frame check needs {} (../shared/data/brighton-beach beside the checkout); absent here",
                dir.display()
            );
            return;
        }
        let photos = brighton_photos(&dir).unwrap();
        let aligner = AlignerSpec::default().build().unwrap();
        let mut silent = Vec::new();
        let mut beyond = Vec::new();
        for case in consecutive_cases(&photos) {
            let estimate = aligner
                .align_from(&case.reference, &case.live, None, Par::Seq)
                .unwrap();
            let error = corner_error(&estimate.affine, &case.truth, &case.reference);
            if error.is_nan() || error > CONSECUTIVE_TOLERANCE_PX {
                beyond.push(format!("{}: {error:.2} px", case.what));
                if estimate.status.is_ok() {
                    silent.push(format!("{}: {error:.2} px", case.what));
                }
            }
        }
        assert!(silent.is_empty(), "ok beyond the tolerance: {silent:?}");
        // the feature-based start (`FeatureStage`) registers the forest
        // strip, where every Fourier start fails: 0 of 15 measured (5 of 15
        // without it, all 12–121 px off in frames 18 → 23); one is allowed
        // for a platform's last bits
        assert!(beyond.len() <= 1, "beyond the tolerance: {beyond:?}");
    }

    #[test]
    fn csv_fields_with_commas_or_quotes_are_quoted() {
        assert_eq!(csv_field("plain"), "plain");
        assert_eq!(
            csv_field("default: a, nearest similarity"),
            "\"default: a, nearest similarity\""
        );
        assert_eq!(csv_field("say \"hi\""), "\"say \"\"hi\"\"\"");
    }
}
