//! Camera, rig, map and appearance against their documented behaviour.

// The helpers below are test code too (clippy's test allowance covers only
// `#[test]` functions).
#![allow(clippy::unwrap_used)]

use entropy_image::{Par, Plane};
use nav_scene::{
    Appearance, Camera, CameraConfig, FlatPatch, Imager, Map, MapConfig, Pose, ReferenceRig,
    RigConfig, SceneError,
};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_plane(width: u32, height: u32, seed: u64) -> Plane {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    Plane::from_fn(width, height, |_, _| image::Luma([rng.random::<f32>()]))
}

fn camera(size_px: u32) -> Camera {
    Camera::new(CameraConfig {
        size_px,
        ..CameraConfig::paper()
    })
    .unwrap()
}

/// Exact mean of the piecewise-constant map over the axis-aligned square of
/// side `g` (map pixels) centred on `(u, v)` (map pixel coordinates).
fn naive_box_mean(plane: &Plane, u: f64, v: f64, g: f64) -> f64 {
    let (x0, x1) = (u - g / 2.0, u + g / 2.0);
    let (y0, y1) = (v - g / 2.0, v + g / 2.0);
    let mut sum = 0.0;
    for r in 0..plane.height() {
        let oy = (y1.min(f64::from(r) + 0.5) - y0.max(f64::from(r) - 0.5)).max(0.0);
        if oy == 0.0 {
            continue;
        }
        for c in 0..plane.width() {
            let ox = (x1.min(f64::from(c) + 0.5) - x0.max(f64::from(c) - 0.5)).max(0.0);
            sum += ox * oy * f64::from(plane.get_pixel(c, r)[0]);
        }
    }
    sum / (g * g)
}

/// The naive render by the documented formula, pixel by pixel.
fn naive_render(plane: &Plane, m: f64, camera: &Camera, pose: Pose) -> Vec<f64> {
    let n = camera.size();
    let c = (f64::from(n) - 1.0) / 2.0;
    let gsd = camera.gsd(pose.z_m);
    let (sin, cos) = pose.yaw_rad.sin_cos();
    let mut out = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let (a, b) = (f64::from(j) - c, f64::from(i) - c);
            let x = pose.x_m + gsd * (cos * a - sin * b);
            let y = pose.y_m + gsd * (sin * a + cos * b);
            out.push(naive_box_mean(plane, x / m, y / m, gsd / m));
        }
    }
    out
}

#[test]
fn renders_the_map_patch_exactly_at_the_reference_altitude() {
    // gsd(2000 m) = 2.8 m = the map's metres per pixel.
    let m = 2.8;
    let plane = random_plane(64, 48, 1);
    let map = Map::from_plane(plane.clone(), m).unwrap();
    for n in [16_u32, 15] {
        let cam = camera(n);
        let half = (f64::from(n) - 1.0) / 2.0;
        let (c0, r0) = (20_u32, 9_u32);
        let pose = Pose::new(
            (f64::from(c0) + half) * m,
            (f64::from(r0) + half) * m,
            2000.0,
        );
        let image = cam.render(&map, pose).unwrap();
        for i in 0..n {
            for j in 0..n {
                let expected = plane.get_pixel(c0 + j, r0 + i)[0];
                let got = image.get_pixel(j, i)[0];
                assert!(
                    (got - expected).abs() < 1e-6,
                    "N {n} pixel ({j}, {i}): {got} vs {expected}"
                );
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The fast renders (axis-aligned corner grid and rotated path) equal
    /// the exact area integral of the documented geometry.
    #[test]
    fn render_matches_naive_area_integral(
        seed in 0_u64..1000,
        n in 1_u32..7,
        z in 1000.0_f64..6000.0,
        fx in 0.0_f64..1.0,
        fy in 0.0_f64..1.0,
        yaw in prop_oneof![Just(0.0_f64), -3.2_f64..3.2],
    ) {
        let m = 2.0;
        let plane = random_plane(24, 20, seed);
        let map = Map::from_plane(plane.clone(), m).unwrap();
        let cam = camera(n);
        let [min_x, max_x, min_y, max_y] = map.bounds_m();
        let reach = cam.footprint_m(Pose::new(0.0, 0.0, z).with_yaw(yaw)).unwrap()[1];
        prop_assume!(2.0 * reach < max_x - min_x && 2.0 * reach < max_y - min_y);
        let x = min_x + reach + fx * (max_x - min_x - 2.0 * reach);
        let y = min_y + reach + fy * (max_y - min_y - 2.0 * reach);
        let pose = Pose::new(x, y, z).with_yaw(yaw);
        let fast = cam.render(&map, pose).unwrap();
        let naive = naive_render(&plane, m, &cam, pose);
        for (k, (a, b)) in fast.as_raw().iter().zip(&naive).enumerate() {
            prop_assert!((f64::from(*a) - b).abs() < 1e-5, "pixel {k}: {a} vs {b}");
        }
    }
}

/// Bilinear sample with clamping (test helper).
fn bilinear(plane: &Plane, x: f64, y: f64) -> f64 {
    let w = plane.width() as usize;
    let h = plane.height() as usize;
    let x = x.clamp(0.0, (w - 1) as f64);
    let y = y.clamp(0.0, (h - 1) as f64);
    let (ix, iy) = ((x as usize).min(w - 2), (y as usize).min(h - 2));
    let (fx, fy) = (x - ix as f64, y - iy as f64);
    let p = |c: usize, r: usize| f64::from(plane.as_raw()[r * w + c]);
    let top = p(ix, iy) + fx * (p(ix + 1, iy) - p(ix, iy));
    let bottom = p(ix, iy + 1) + fx * (p(ix + 1, iy + 1) - p(ix, iy + 1));
    top + fy * (bottom - top)
}

/// Coarse-to-fine Gauss–Newton fit of `to(p) ≈ from(c + s·(p − c) + t)`
/// over the interior: returns `(s, tx, ty)`. Coarse levels are Gaussian
/// blurs of both images (σ = 4, 2, 1 px), then the images themselves.
fn fit_zoom_shift(from: &Plane, to: &Plane, margin: u32) -> (f64, f64, f64) {
    let mut params = [1.0_f64, 0.0, 0.0];
    for sigma in [4.0, 2.0, 1.0, 0.0] {
        let blur = Appearance {
            blur_sigma_px: sigma,
            ..Appearance::neutral()
        };
        let (f, t) = (blur.apply(from, 0).unwrap(), blur.apply(to, 0).unwrap());
        params = gauss_newton(&f, &t, margin, params);
    }
    (params[0], params[1], params[2])
}

fn gauss_newton(from: &Plane, to: &Plane, margin: u32, mut params: [f64; 3]) -> [f64; 3] {
    let n = to.width();
    let c = (f64::from(n) - 1.0) / 2.0;
    for _ in 0..12 {
        let mut normal = [[0.0_f64; 3]; 3];
        let mut rhs = [0.0_f64; 3];
        for i in margin..n - margin {
            for j in margin..n - margin {
                let (a, b) = (f64::from(j) - c, f64::from(i) - c);
                let x = c + params[0] * a + params[1];
                let y = c + params[0] * b + params[2];
                let value = bilinear(from, x, y);
                let gx = (bilinear(from, x + 0.5, y) - bilinear(from, x - 0.5, y)) / 1.0;
                let gy = (bilinear(from, x, y + 0.5) - bilinear(from, x, y - 0.5)) / 1.0;
                let jac = [gx * a + gy * b, gx, gy];
                let r = f64::from(to.get_pixel(j, i)[0]) - value;
                for p in 0..3 {
                    rhs[p] += jac[p] * r;
                    for q in 0..3 {
                        normal[p][q] += jac[p] * jac[q];
                    }
                }
            }
        }
        let delta = solve3(normal, rhs);
        for p in 0..3 {
            params[p] += delta[p];
        }
    }
    params
}

fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> [f64; 3] {
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(a);
    let mut out = [0.0; 3];
    for (k, value) in out.iter_mut().enumerate() {
        let mut m = a;
        for r in 0..3 {
            m[r][k] = b[r];
        }
        *value = det(m) / d;
    }
    out
}

fn test_map() -> Map {
    Map::procedural(&MapConfig::with_size(900, 900), 3, Par::Seq).unwrap()
}

#[test]
fn zoom_and_shift_between_altitudes_follow_the_ground_sampling_law() {
    let map = test_map();
    let cam = Camera::paper();
    let centre = 450.0 * map.metres_per_px();
    let z_ref = 2000.0;
    let reference = cam.render(&map, Pose::new(centre, centre, z_ref)).unwrap();
    let edge = 127.5;
    for (scale, dx, dy) in [
        (1.05_f64, 0.0_f64, 0.0_f64),
        (0.93, 4.3, -7.6),
        (1.08, -12.25, 3.5),
    ] {
        // Live pose from the crate docs' recipe: a feature at centred
        // reference pixel p appears at live pixel s·p + (dx, dy).
        let z_live = z_ref / scale;
        let gsd_live = cam.gsd(z_live);
        let live_pose = Pose::new(centre - gsd_live * dx, centre - gsd_live * dy, z_live);
        let live = cam.render(&map, live_pose).unwrap();
        // live(q) = reference(c + (q − c − d)/s): fit from the reference.
        let (s, tx, ty) = fit_zoom_shift(&reference, &live, 24);
        let (expected_s, expected_tx, expected_ty) = (1.0 / scale, -dx / scale, -dy / scale);
        let scale_error_px = (s - expected_s).abs() * edge;
        let shift_error_px = ((tx - expected_tx).powi(2) + (ty - expected_ty).powi(2)).sqrt();
        assert!(
            scale_error_px < 0.03 && shift_error_px < 0.03,
            "scale {scale} shift ({dx}, {dy}): fitted s {s} vs {expected_s} ({scale_error_px} px at the edge), t ({tx}, {ty}) vs ({expected_tx}, {expected_ty})"
        );
    }
}

#[test]
fn area_averaging_does_not_alias_a_fine_pattern() {
    // Stripes of period 2 map pixels: a point-sampling camera at 2.3 map
    // pixels per camera pixel would show full-contrast false stripes.
    let plane = Plane::from_fn(400, 400, |x, _| image::Luma([(x % 2) as f32]));
    let map = Map::from_plane(plane, 1.0).unwrap();
    let cam = Camera::new(CameraConfig {
        size_px: 64,
        gsd_per_altitude: 1.0 / 1000.0,
    })
    .unwrap();
    for z in [2300.0, 2650.0, 3100.0] {
        let image = cam.render(&map, Pose::new(200.0, 200.0, z)).unwrap();
        let mean = image.iter().map(|v| f64::from(*v)).sum::<f64>() / image.len() as f64;
        let std = (image
            .iter()
            .map(|v| (f64::from(*v) - mean).powi(2))
            .sum::<f64>()
            / image.len() as f64)
            .sqrt();
        // (a point-sampling camera gives std 0.5 here)
        assert!(
            (mean - 0.5).abs() < 0.02 && std < 0.15,
            "z {z}: mean {mean} std {std}"
        );
    }
}

#[test]
fn yaw_quarter_turns_are_transposes_and_flips() {
    let map = test_map();
    let cam = camera(64);
    let centre = 450.0 * map.metres_per_px();
    let pose = Pose::new(centre + 3.1, centre - 7.7, 1900.0);
    let straight = cam.render(&map, pose).unwrap();
    let quarter = cam
        .render(&map, pose.with_yaw(std::f64::consts::FRAC_PI_2))
        .unwrap();
    let half = cam
        .render(&map, pose.with_yaw(std::f64::consts::PI))
        .unwrap();
    let n = 64;
    for i in 0..n {
        for j in 0..n {
            // yaw 90°: pixel (i, j) sees ground offset (−(i − c), j − c)·gsd.
            let q = quarter.get_pixel(j, i)[0];
            let s = straight.get_pixel(n - 1 - i, j)[0];
            assert!((q - s).abs() < 1e-5, "quarter ({j}, {i}): {q} vs {s}");
            let h = half.get_pixel(j, i)[0];
            let s = straight.get_pixel(n - 1 - j, n - 1 - i)[0];
            assert!((h - s).abs() < 1e-5, "half ({j}, {i}): {h} vs {s}");
        }
    }
}

#[test]
fn out_of_map_and_invalid_poses_are_errors() {
    let m = 1.4;
    let map = Map::from_plane(random_plane(300, 200, 2), m).unwrap();
    let cam = camera(100);
    let gsd = cam.gsd(1000.0); // 1.4 m: the footprint is 100 map pixels
    // Exactly touching the top-left corner of the map is inside.
    let corner = Pose::new(49.5 * gsd, 49.5 * gsd, 1000.0);
    assert!(cam.contains(&map, corner));
    assert!(cam.render(&map, corner).is_ok());
    // One metre further out is not.
    let outside = Pose::new(49.5 * gsd - 1.0, 100.0, 1000.0);
    assert!(!cam.contains(&map, outside));
    assert!(matches!(
        cam.render(&map, outside),
        Err(SceneError::OutOfMap { .. })
    ));
    // Too high: the footprint is larger than the map.
    assert!(matches!(
        cam.render(&map, Pose::new(210.0, 140.0, 3000.0)),
        Err(SceneError::OutOfMap { .. })
    ));
    // Yaw makes the footprint's bounding box larger.
    let fits_straight = Pose::new(150.0 * m, 100.0 * m, 1800.0);
    assert!(cam.contains(&map, fits_straight));
    assert!(!cam.contains(&map, fits_straight.with_yaw(0.785)));
    for bad in [
        Pose::new(210.0, 140.0, 0.0),
        Pose::new(210.0, 140.0, -5.0),
        Pose::new(f64::NAN, 140.0, 1000.0),
        Pose::new(210.0, 140.0, 1000.0).with_yaw(f64::INFINITY),
    ] {
        assert!(
            matches!(cam.render(&map, bad), Err(SceneError::InvalidPose { .. })),
            "{bad:?}"
        );
        assert!(!cam.contains(&map, bad));
    }
    let mut small = Plane::new(10, 10);
    assert!(matches!(
        cam.render_into(&map, Pose::new(210.0, 140.0, 1000.0), &mut small),
        Err(SceneError::BufferSize { .. })
    ));
    for bad in [
        CameraConfig {
            size_px: 0,
            ..CameraConfig::paper()
        },
        CameraConfig {
            gsd_per_altitude: 0.0,
            ..CameraConfig::paper()
        },
        CameraConfig {
            gsd_per_altitude: f64::NAN,
            ..CameraConfig::paper()
        },
    ] {
        assert!(matches!(
            Camera::new(bad),
            Err(SceneError::InvalidParameter { .. })
        ));
    }
}

#[test]
fn procedural_maps_are_deterministic_and_in_range() {
    let config = MapConfig::with_size(500, 420);
    let a = Map::procedural(&config, 11, Par::Seq).unwrap();
    let b = Map::procedural(&config, 11, Par::Seq).unwrap();
    let parallel = Map::procedural(&config, 11, Par::Rayon(3)).unwrap();
    let other = Map::procedural(&config, 12, Par::Seq).unwrap();
    assert_eq!(a.plane().as_raw(), b.plane().as_raw());
    assert_eq!(a.plane().as_raw(), parallel.plane().as_raw());
    assert_ne!(a.plane().as_raw(), other.plane().as_raw());
    assert_eq!((a.width(), a.height(), a.metres_per_px()), (500, 420, 1.4));
    assert!(a.plane().iter().all(|v| (0.0..=1.0).contains(v)));
    // It has texture: a spread of values, not a flat field.
    let mean = a.plane().iter().map(|v| f64::from(*v)).sum::<f64>() / a.plane().len() as f64;
    let var = a
        .plane()
        .iter()
        .map(|v| (f64::from(*v) - mean).powi(2))
        .sum::<f64>()
        / a.plane().len() as f64;
    assert!(var.sqrt() > 0.05, "std {}", var.sqrt());
}

#[test]
fn procedural_config_is_validated() {
    let bad = [
        MapConfig {
            width_px: 0,
            ..MapConfig::with_size(10, 10)
        },
        MapConfig {
            metres_per_px: 0.0,
            ..MapConfig::with_size(10, 10)
        },
        MapConfig {
            field_size_m: f64::NAN,
            ..MapConfig::with_size(10, 10)
        },
        MapConfig {
            road_spacing_m: -1.0,
            ..MapConfig::with_size(10, 10)
        },
        MapConfig {
            flat_patches: vec![FlatPatch {
                min_x_m: 0.0,
                min_y_m: 0.0,
                max_x_m: 5.0,
                max_y_m: 5.0,
                value: 2.0,
            }],
            ..MapConfig::with_size(10, 10)
        },
    ];
    for config in bad {
        assert!(Map::procedural(&config, 0, Par::Seq).is_err(), "{config:?}");
    }
    // Tiny maps still work.
    assert!(Map::procedural(&MapConfig::with_size(1, 1), 0, Par::Seq).is_ok());
    assert!(Map::procedural(&MapConfig::with_size(37, 5), 0, Par::Seq).is_ok());
}

#[test]
fn flat_patch_gives_a_textureless_image() {
    let patch = FlatPatch {
        min_x_m: 200.0,
        min_y_m: 300.0,
        max_x_m: 600.0,
        max_y_m: 650.0,
        value: 0.9,
    };
    let config = MapConfig {
        flat_patches: vec![patch],
        ..MapConfig::with_size(600, 600)
    };
    let map = Map::procedural(&config, 5, Par::Seq).unwrap();
    let cam = camera(64);
    // 64 px at 2.8 m = 179 m: inside the 400 m x 350 m patch.
    let image = cam.render(&map, Pose::new(400.0, 475.0, 2000.0)).unwrap();
    assert!(image.iter().all(|v| (v - 0.9).abs() < 1e-5));
    let textured = cam.render(&map, Pose::new(180.0, 180.0, 2000.0)).unwrap();
    let (lo, hi) = textured
        .iter()
        .fold((1.0_f32, 0.0_f32), |(lo, hi), v| (lo.min(*v), hi.max(*v)));
    assert!(hi - lo > 0.1);
}

#[test]
fn rig_equals_the_camera_at_snapshot_altitudes_and_zooms_between() {
    let map = test_map();
    let cam = Camera::paper();
    let rig = ReferenceRig::paper(cam);
    assert_eq!(
        rig.altitudes_m(),
        &[1850.0, 1900.0, 1950.0, 2000.0, 2050.0, 2100.0, 2150.0]
    );
    assert_eq!(rig.snapshot_altitude(1921.0), 1900.0);
    assert_eq!(rig.snapshot_altitude(1930.0), 1950.0);
    assert_eq!(rig.snapshot_altitude(1700.0), 1850.0);
    assert_eq!(rig.snapshot_altitude(2400.0), 2150.0);
    let centre = 450.0 * map.metres_per_px();
    let at_snapshot = Pose::new(centre + 1.3, centre - 2.2, 1950.0).with_yaw(0.2);
    assert_eq!(
        rig.render(&map, at_snapshot).unwrap(),
        cam.render(&map, at_snapshot).unwrap()
    );

    // Between snapshots the scale law holds (zoom against the 2000 m image).
    let reference = cam.render(&map, Pose::new(centre, centre, 2000.0)).unwrap();
    for z in [
        1860.0, 1922.0, 1974.0, 2020.0, 2070.0, 2130.0, 2140.0, 2145.0,
    ] {
        let image = rig.render(&map, Pose::new(centre, centre, z)).unwrap();
        assert_eq!(image.dimensions(), (256, 256));
        let (s, tx, ty) = fit_zoom_shift(&reference, &image, 24);
        let direct = cam.render(&map, Pose::new(centre, centre, z)).unwrap();
        let expected = z / 2000.0;
        // Bilinear resampling of the snapshot costs some accuracy: measured
        // up to 0.09 px at the image edge (the direct camera: 0.01 px).
        assert!(
            (s - expected).abs() * 127.5 < 0.15 && tx.abs() < 0.05 && ty.abs() < 0.05,
            "z {z}: s {s} vs {expected}, t ({tx}, {ty})"
        );
        // and it looks like the direct image at that altitude
        let mad = image
            .iter()
            .zip(direct.iter())
            .map(|(a, b)| f64::from((a - b).abs()))
            .sum::<f64>()
            / image.len() as f64;
        assert!(mad < 0.02, "z {z}: mean |rig − direct| {mad}");
    }
    let imager = Imager::Rig(rig.clone());
    assert!(imager.contains(&map, Pose::new(centre, centre, 2000.0)));
    assert!(!imager.contains(&map, Pose::new(10.0, 10.0, 2000.0)));
    assert!(matches!(
        rig.render(&map, Pose::new(10.0, 10.0, 2000.0)),
        Err(SceneError::OutOfMap { .. })
    ));
    assert!(
        ReferenceRig::new(
            cam,
            &RigConfig {
                altitudes_m: vec![]
            }
        )
        .is_err()
    );
    assert!(
        ReferenceRig::new(
            cam,
            &RigConfig {
                altitudes_m: vec![1000.0, -1.0]
            }
        )
        .is_err()
    );
}

#[test]
fn neutral_appearance_is_the_identity() {
    let image = random_plane(50, 40, 9);
    let out = Appearance::neutral().apply(&image, 1).unwrap();
    assert_eq!(out, image);
    // An empty image passes through every setting.
    let busy = Appearance {
        gain: 2.0,
        gamma: 0.5,
        noise_sigma: 0.1,
        blur_sigma_px: 2.0,
        ..Appearance::neutral()
    };
    assert_eq!(
        busy.apply(&Plane::new(0, 7), 1).unwrap().dimensions(),
        (0, 7)
    );
}

#[test]
fn appearance_photometry_follows_its_formula() {
    let flat = Plane::from_pixel(40, 30, image::Luma([0.25]));
    let exposure = Appearance {
        gain: 1.5,
        offset: 0.1,
        gamma: 2.0,
        ..Appearance::neutral()
    };
    let out = exposure.apply(&flat, 0).unwrap();
    assert!(out.iter().all(|v| (v - (1.5 * 0.0625 + 0.1)).abs() < 1e-6));
    // Saturation: clamped to [0, 1].
    let bright = Appearance {
        gain: 5.0,
        ..Appearance::neutral()
    }
    .apply(&flat, 0)
    .unwrap();
    assert!(bright.iter().all(|v| *v == 1.0));
    // Blur keeps a constant image and the sum of an interior impulse, and
    // spreads it by about sigma.
    let blur = Appearance {
        blur_sigma_px: 1.5,
        ..Appearance::neutral()
    };
    let blurred_flat = blur.apply(&flat, 0).unwrap();
    assert!(blurred_flat.iter().all(|v| (v - 0.25).abs() < 1e-6));
    let mut impulse = Plane::new(31, 31);
    impulse.put_pixel(15, 15, image::Luma([1.0]));
    let spread = blur.apply(&impulse, 0).unwrap();
    let total: f64 = spread.iter().map(|v| f64::from(*v)).sum();
    let second_moment: f64 = spread
        .enumerate_pixels()
        .map(|(x, _, p)| f64::from(p[0]) * (f64::from(x) - 15.0).powi(2))
        .sum::<f64>()
        / total;
    assert!((total - 1.0).abs() < 1e-4, "sum {total}");
    assert!(
        (second_moment.sqrt() - 1.5).abs() < 0.05,
        "sigma {}",
        second_moment.sqrt()
    );
}

#[test]
fn measured_noise_matches_the_requested_sigma_and_is_seeded() {
    let grey = Plane::from_pixel(256, 256, image::Luma([0.5]));
    for sigma in [0.01, 0.03] {
        let noisy = Appearance {
            noise_sigma: sigma,
            ..Appearance::neutral()
        };
        let out = noisy.apply(&grey, 77).unwrap();
        let n = out.len() as f64;
        let mean = out.iter().map(|v| f64::from(*v)).sum::<f64>() / n;
        let std = (out
            .iter()
            .map(|v| (f64::from(*v) - mean).powi(2))
            .sum::<f64>()
            / n)
            .sqrt();
        assert!(
            (mean - 0.5).abs() < 3.0 * sigma / n.sqrt() + 1e-6,
            "mean {mean}"
        );
        assert!(
            (std / sigma - 1.0).abs() < 0.02,
            "sigma {sigma}: measured {std}"
        );
        assert_eq!(out, noisy.apply(&grey, 77).unwrap());
        assert_ne!(out, noisy.apply(&grey, 78).unwrap());
        let mut rng = ChaCha8Rng::seed_from_u64(77);
        assert_eq!(out, noisy.apply_with_rng(&grey, &mut rng).unwrap());
    }
}

#[test]
fn appearance_rejects_bad_parameters_and_input() {
    let image = random_plane(8, 8, 0);
    for bad in [
        Appearance {
            gain: -1.0,
            ..Appearance::neutral()
        },
        Appearance {
            offset: f64::NAN,
            ..Appearance::neutral()
        },
        Appearance {
            gamma: 0.0,
            ..Appearance::neutral()
        },
        Appearance {
            noise_sigma: -0.1,
            ..Appearance::neutral()
        },
        Appearance {
            blur_sigma_px: f64::INFINITY,
            ..Appearance::neutral()
        },
    ] {
        assert!(
            matches!(
                bad.apply(&image, 0),
                Err(SceneError::InvalidParameter { .. })
            ),
            "{bad:?}"
        );
    }
    let mut nan = image.clone();
    nan.put_pixel(3, 4, image::Luma([f32::NAN]));
    assert_eq!(
        Appearance::neutral().apply(&nan, 0).err(),
        Some(SceneError::NonFinite {
            what: "image",
            x: 3,
            y: 4
        })
    );
}
