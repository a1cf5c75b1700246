//! Holds the criterion benches of the workspace under `benches/benches/`;
//! run them with `cargo bench -p benches`. Shared input generators live here.

use entropy_image::Plane;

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
