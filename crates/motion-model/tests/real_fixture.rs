//! The default aligner on a real cross-year pair (the repository's Landsat 5
//! fixture, 2000 vs 2010, one exact grid) under known similarity warps at
//! any yaw: every estimate is within 2 px of the truth or flagged (no silent
//! failure), most are recovered, and a refinement started far from the truth
//! without the global stage is flagged.

use entropy_image::{Par, Plane};
use motion_model::{Affine, Aligner, AlignerSpec, GlobalMode};

/// The cross-year pair: Landsat 5 TM band 3 (red), 2000-03 and 2010-12.
const L5_2000_B3: &str = "l5-2000-2010/LT05_L1TP_167055_20000309_20161214_01_T1_B3.TIF";
const L5_2010_B3: &str = "l5-2000-2010/LT51670552010352MLK00_B3.tif";

/// Side of the windows (the tiles are 101²).
const SIDE: usize = 64;

/// A failure is a max-corner error above this, pixels (as `cargo xtask
/// align-real`).
const FAILURE_PX: f64 = 2.0;

/// A tile as samples scaled to [0, 1] by its own range, with its width.
fn tile(relative: &str) -> (Vec<f32>, usize, usize) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../fixtures/landsat")
        .join(relative);
    let raster = geo_raster::read(&path, 1).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let (lo, hi) = raster
        .data
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let span = (hi - lo).max(1e-6);
    let data = raster.data.iter().map(|v| (v - lo) / span).collect();
    (data, raster.width as usize, raster.height as usize)
}

/// The centred `SIDE²` window of a tile resampled under `truth` (reference →
/// live, centred pixels): `L(p) = I(c + T⁻¹(p − c))`, bilinear, clamped.
fn window((data, w, h): &(Vec<f32>, usize, usize), truth: &Affine) -> Plane {
    let inverse = truth.inverse().unwrap_or_default();
    let (cx, cy) = ((*w as f64 - 1.0) / 2.0, (*h as f64 - 1.0) / 2.0);
    let c = (SIDE as f64 - 1.0) / 2.0;
    let at = |x: f64, y: f64| -> f32 {
        let x = x.clamp(0.0, *w as f64 - 1.0);
        let y = y.clamp(0.0, *h as f64 - 1.0);
        let (x0, y0) = ((x as usize).min(w - 2), (y as usize).min(h - 2));
        let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
        let k = y0 * w + x0;
        let top = data[k] + fx * (data[k + 1] - data[k]);
        let bottom = data[k + w] + fx * (data[k + w + 1] - data[k + w]);
        top + fy * (bottom - top)
    };
    Plane::from_fn(SIDE as u32, SIDE as u32, |j, i| {
        let (x, y) = inverse.map_point(f64::from(j) - c, f64::from(i) - c);
        [at(cx + x, cy + y)].into()
    })
}

fn corner_error(estimate: &Affine, truth: &Affine) -> f64 {
    let d = Affine {
        a: std::array::from_fn(|k| estimate.a[k] - truth.a[k]),
    };
    let half = SIDE as f64 / 2.0;
    d.max_corner_flow(half, half)
}

#[test]
fn cross_year_pair_at_any_yaw_is_recovered_or_flagged() {
    let (map, live_tile) = (tile(L5_2000_B3), tile(L5_2010_B3));
    let reference = window(&map, &Affine::identity());
    let aligner = AlignerSpec::default().build().unwrap();
    let mut recovered = 0;
    let yaws = [0.0, 40.0, 85.0, 130.0, 175.0, -140.0, -95.0, -50.0];
    for (k, yaw) in yaws.iter().enumerate() {
        let zoom = 0.96 + 0.01 * k as f64;
        let truth = Affine::from_similarity(zoom, f64::to_radians(*yaw), 2.5, -1.5);
        let live = window(&live_tile, &truth);
        let estimate = aligner.align(&reference, &live, Par::Seq);
        let Ok(estimate) = estimate else {
            continue; // an error is a flagged failure
        };
        let error = corner_error(&estimate.affine, &truth);
        assert!(
            error <= FAILURE_PX || !estimate.status.is_ok(),
            "yaw {yaw}: off by {error:.2} px with status ok"
        );
        recovered += usize::from(error <= FAILURE_PX && estimate.status.is_ok());
    }
    assert!(recovered >= yaws.len() - 2, "recovered {recovered}");
}

#[test]
fn a_far_start_on_the_real_pair_is_flagged() {
    let (map, live_tile) = (tile(L5_2000_B3), tile(L5_2010_B3));
    let reference = window(&map, &Affine::identity());
    let truth = Affine::from_similarity(1.0, 0.05, 1.0, 0.5);
    let live = window(&live_tile, &truth);
    let spec = AlignerSpec {
        global: GlobalMode::Never,
        ..AlignerSpec::default()
    };
    let aligner = spec.build().unwrap();
    for start in [
        Affine::from_similarity(1.0, 0.0, 20.0, 0.0),
        Affine::from_similarity(1.0, 0.8, 0.0, 0.0),
    ] {
        if let Ok(estimate) = aligner.align_from(&reference, &live, Some(&start), Par::Seq) {
            let error = corner_error(&estimate.affine, &truth);
            assert!(
                error <= FAILURE_PX || !estimate.status.is_ok(),
                "off by {error:.2} px with status ok"
            );
        }
    }
}
