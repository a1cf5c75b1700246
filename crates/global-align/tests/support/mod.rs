//! Shared by the real-imagery test, the `brighton_eval` example and
//! `cargo xtask align-real` (included by path, one copy): the
//! Brighton Beach photographs (beside the checkout, `../shared`), windows
//! under exact known similarity warps, photometric changes.

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use std::path::PathBuf;

use global_align::{Plane, Similarity};

/// `../shared/data/brighton-beach/small` beside the checkout (or the
/// directory `BRIGHTON_SMALL_DIR` names).
pub fn brighton_dir() -> PathBuf {
    std::env::var_os("BRIGHTON_SMALL_DIR").map_or_else(
        || {
            PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("../../../shared/data/brighton-beach/small")
        },
        PathBuf::from,
    )
}

/// The frames `DJI_0018.png … DJI_0035.png` as planes in `[0, 1]`, or `None`
/// (with a message on stderr) when the shared data is absent.
pub fn brighton_frames() -> Option<Vec<Plane>> {
    let dir = brighton_dir();
    if !dir.is_dir() {
        eprintln!(
            "SKIPPED: real-imagery check needs {} (../shared/data/brighton-beach beside the checkout); absent here",
            dir.display()
        );
        return None;
    }
    let frames = (18..=35)
        .map(|n| {
            let path = dir.join(format!("DJI_00{n}.png"));
            image::open(&path)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
                .to_luma32f()
        })
        .collect();
    Some(frames)
}

/// SplitMix64 in `[0, 1)`.
pub fn unit_random(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

/// Bilinear sample of `image` at `(x, y)`, edge-clamped.
pub fn bilinear(image: &Plane, x: f64, y: f64) -> f32 {
    let (w, h) = (f64::from(image.width()), f64::from(image.height()));
    let x = x.clamp(0.0, w - 1.0);
    let y = y.clamp(0.0, h - 1.0);
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = ((x - x0) as f32, (y - y0) as f32);
    let (x0, y0) = (x0 as u32, y0 as u32);
    let (x1, y1) = (
        (x0 + 1).min(image.width() - 1),
        (y0 + 1).min(image.height() - 1),
    );
    let p = |x, y| image.get_pixel(x, y).0[0];
    let top = p(x0, y0) * (1.0 - fx) + p(x1, y0) * fx;
    let bottom = p(x0, y1) * (1.0 - fx) + p(x1, y1) * fx;
    top * (1.0 - fy) + bottom * fy
}

/// The `side × side` window of `photo` centred at `centre` (reference), and
/// the live window under `truth`: `live(S·x) = reference(x)`, both sampled
/// from the photo itself, so the live view is exact and has no borders.
pub fn window_pair(
    photo: &Plane,
    centre: [f64; 2],
    side: u32,
    truth: &Similarity,
) -> (Plane, Plane) {
    let c = (f64::from(side) - 1.0) / 2.0;
    let reference = Plane::from_fn(side, side, |x, y| {
        [bilinear(
            photo,
            centre[0] + f64::from(x) - c,
            centre[1] + f64::from(y) - c,
        )]
        .into()
    });
    let (sin, cos) = truth.rotation_rad.sin_cos();
    let live = Plane::from_fn(side, side, |x, y| {
        let (px, py) = (
            f64::from(x) - c - truth.translation[0],
            f64::from(y) - c - truth.translation[1],
        );
        let (u, v) = (
            (cos * px + sin * py) / truth.scale,
            (-sin * px + cos * py) / truth.scale,
        );
        [bilinear(photo, centre[0] + u, centre[1] + v)].into()
    });
    (reference, live)
}

/// A photometric change of the live view.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Photometric {
    /// Unchanged.
    None,
    /// `1 − L`.
    Inverted,
    /// `0.1 + 0.7 · L^1.6`.
    GainGamma,
}

impl Photometric {
    pub const ALL: [Photometric; 3] = [
        Photometric::None,
        Photometric::Inverted,
        Photometric::GainGamma,
    ];

    pub fn apply(self, plane: &mut Plane) {
        for p in plane.pixels_mut() {
            p.0[0] = match self {
                Photometric::None => p.0[0],
                Photometric::Inverted => 1.0 - p.0[0],
                Photometric::GainGamma => 0.1 + 0.7 * p.0[0].max(0.0).powf(1.6),
            };
        }
    }
}

/// A random pose: any yaw, zoom log-uniform in 0.8–1.25, each shift
/// component uniform within ±`max_shift`.
pub fn random_pose(state: &mut u64, max_shift: f64) -> Similarity {
    let rotation_rad = (unit_random(state) * 360.0 - 180.0).to_radians();
    let scale = (1.25f64.ln() * (2.0 * unit_random(state) - 1.0)).exp();
    let translation = [
        (2.0 * unit_random(state) - 1.0) * max_shift,
        (2.0 * unit_random(state) - 1.0) * max_shift,
    ];
    Similarity {
        scale,
        rotation_rad,
        translation,
    }
}

/// A window centre where the live window of side `side` under any pose of
/// [`random_pose`] (zoom ≥ 0.8, shift ≤ `max_shift`) stays inside `photo`.
pub fn random_centre(state: &mut u64, photo: &Plane, side: u32, max_shift: f64) -> [f64; 2] {
    let reach = (f64::from(side) / 2.0 * std::f64::consts::SQRT_2
        + max_shift * std::f64::consts::SQRT_2)
        / 0.8
        + 1.0;
    let (w, h) = (f64::from(photo.width()), f64::from(photo.height()));
    let x = reach + unit_random(state) * (w - 2.0 * reach).max(0.0);
    let y = reach + unit_random(state) * (h - 2.0 * reach).max(0.0);
    [x, y]
}

/// Errors of an estimate against the truth: rotation (degrees, wrapped),
/// relative scale, translation (pixels).
pub fn errors(estimate: &Similarity, truth: &Similarity) -> (f64, f64, f64) {
    let d = (estimate.rotation_rad - truth.rotation_rad).to_degrees();
    let rotation = (d + 180.0).rem_euclid(360.0) - 180.0;
    let scale = estimate.scale / truth.scale - 1.0;
    let translation = (estimate.translation[0] - truth.translation[0])
        .hypot(estimate.translation[1] - truth.translation[1]);
    (rotation.abs(), scale.abs(), translation)
}

/// Box-downsample by 2 (for the 500 × 281 consecutive-frame check).
pub fn half(plane: &Plane) -> Plane {
    let (w, h) = (plane.width() / 2, plane.height() / 2);
    Plane::from_fn(w, h, |x, y| {
        let p = |dx, dy| plane.get_pixel(2 * x + dx, 2 * y + dy).0[0];
        [(p(0, 0) + p(1, 0) + p(0, 1) + p(1, 1)) / 4.0].into()
    })
}

/// A consecutive pair "agrees" with the SIFT reference within this (the
/// reference itself suffers parallax from trees).
pub const CONSECUTIVE_TOLERANCE_PX: f64 = 5.0;

/// Consecutive frames `18→19 … 22→23, 24→25 … 28→29, 30→31 … 34→35`:
/// OpenCV SIFT (4000 features, ratio 0.75) + `estimateAffinePartial2D`
/// (RANSAC, 2 px) on the same 500 × 281 pairs (INTER_AREA resize), in the
/// centred convention: `[scale, rotation °, tx, ty]`. Rotations between
/// frames reach 11°.
pub const SIFT_REFERENCE: [[f64; 4]; 15] = [
    [0.992, 3.39, -13.8, 108.9],
    [1.018, -2.65, -7.1, 106.3],
    [1.012, -1.59, -2.5, 105.3],
    [1.011, -0.20, -6.8, 103.2],
    [1.024, 1.58, -10.6, 104.9],
    [1.000, -11.11, -10.4, -118.5],
    [1.005, -0.17, -7.3, -104.6],
    [1.010, 1.38, -7.6, -103.4],
    [1.005, 3.59, -4.7, -100.8],
    [1.016, -0.14, -8.6, -100.6],
    [0.991, 5.98, -9.9, 108.7],
    [1.006, -0.47, -7.9, 99.7],
    [1.006, -1.39, -10.4, 98.4],
    [1.015, -2.65, -3.9, 99.7],
    [1.011, -1.35, -3.9, 101.0],
];
