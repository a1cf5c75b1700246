//! Holds the criterion benches of the workspace under `benches/benches/`;
//! run them with `cargo bench -p benches`. Shared input generators live here.

use entropy_image::Plane;
use motion_model::Affine;

/// A deterministic textured test image of `width × height` in [0, 1]: hash
/// noise over a ramp, with flat cells on a 16-pixel grid, so that entropy
/// images have both texture and empty regions. Same `seed`, same image.
#[must_use]
pub fn textured_plane(width: u32, height: u32, seed: u32) -> Plane {
    Plane::from_fn(width, height, |x, y| {
        let mut z = x.wrapping_mul(0x9E37_79B9) ^ y.wrapping_mul(0x85EB_CA6B) ^ seed;
        z ^= z >> 15;
        z = z.wrapping_mul(0x2C1B_3C6D);
        z ^= z >> 12;
        let noise = (z & 0xFFFF) as f32 / 65535.0;
        let value = if (x / 16 + y / 16) % 5 == 0 {
            0.4
        } else {
            0.5 * noise + 0.3 * (x as f32 / width as f32)
        };
        [value].into()
    })
}

/// A smooth analytic texture (seven sine waves around 0.5) of `n × n` seen
/// through `affine` (reference → live, centred pixel coordinates): the
/// alignment benches' pair is `wave_texture(n, &Affine::identity())` and
/// `wave_texture(n, &truth)`.
#[must_use]
pub fn wave_texture(n: u32, affine: &Affine) -> Plane {
    let inverse = affine.inverse().unwrap_or_default();
    let c = (f64::from(n) - 1.0) / 2.0;
    let waves = [
        (0.31, 0.17, 0.0, 0.12),
        (-0.41, 0.23, 1.0, 0.10),
        (0.53, 0.37, 2.0, 0.08),
        (0.05, -0.09, 0.5, 0.15),
        (0.9, -0.6, 1.7, 0.05),
        (-1.1, -0.8, 0.3, 0.04),
        (0.12, 0.02, 2.5, 0.1),
    ];
    Plane::from_fn(n, n, |x, y| {
        let (u, v) = inverse.map_point(f64::from(x) - c, f64::from(y) - c);
        let (u, v) = (u + c, v + c);
        let value: f64 = 0.5
            + waves
                .iter()
                .map(|(wx, wy, p, a)| a * (wx * u + wy * v + p).sin())
                .sum::<f64>();
        [value as f32].into()
    })
}
