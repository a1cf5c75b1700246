//! Unit tests on analytic textures (always run).

use super::*;

/// Deterministic pseudo-random numbers in [0, 1) (SplitMix64).
pub(crate) fn unit_random(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

/// Largest blob radius of [`texture`], pixels.
const BLOB_MAX_RADIUS: f64 = 5.0;
/// A blob's reach: `exp(−9) ≈ 1e-4` of its peak, `√18 · r`.
const BLOB_REACH: f64 = 4.25 * BLOB_MAX_RADIUS;

/// An analytic texture: Gaussian blobs of radius 1.5–5 px scattered over a
/// disc larger than the image, seen through `sim` (reference → live):
/// `live(S·x) = texture(x)`, exact at any pose. Blobs are bucketed in cells
/// of [`BLOB_REACH`] so each pixel visits only its 3 × 3 cells.
pub(crate) fn texture(width: u32, height: u32, sim: &Similarity, seed: u64) -> Plane {
    let (cx, cy) = ((f64::from(width) - 1.0) / 2.0, (f64::from(height) - 1.0) / 2.0);
    // Independent of `sim`, so reference and live see the same blobs.
    let extent = 3.0 * f64::from(width.max(height));
    let cells = (extent / BLOB_REACH).ceil() as usize + 2;
    let mut grid: Vec<Vec<[f64; 4]>> = vec![Vec::new(); cells * cells];
    let mut state = seed;
    let half = cells as f64 * BLOB_REACH / 2.0;
    for _ in 0..(extent * extent / 30.0) as usize {
        let x = (unit_random(&mut state) - 0.5) * extent;
        let y = (unit_random(&mut state) - 0.5) * extent;
        let r = 1.5 + (BLOB_MAX_RADIUS - 1.5) * unit_random(&mut state).powi(2);
        let a = unit_random(&mut state) - 0.5;
        let (i, j) = (((x + half) / BLOB_REACH) as usize, ((y + half) / BLOB_REACH) as usize);
        grid[j * cells + i].push([x, y, 1.0 / (2.0 * r * r), a]);
    }
    let (sin, cos) = sim.rotation_rad.sin_cos();
    let s = sim.scale;
    Plane::from_fn(width, height, |x, y| {
        // Inverse similarity: x = R(−θ)(x' − t)/s.
        let (px, py) = (f64::from(x) - cx - sim.translation[0], f64::from(y) - cy - sim.translation[1]);
        let (u, v) = ((cos * px + sin * py) / s, (-sin * px + cos * py) / s);
        let (i, j) = (((u + half) / BLOB_REACH) as i64, ((v + half) / BLOB_REACH) as i64);
        let mut value = 0.5;
        for dj in -1..=1 {
            for di in -1..=1 {
                let (ci, cj) = (i + di, j + dj);
                if ci < 0 || cj < 0 || ci >= cells as i64 || cj >= cells as i64 {
                    continue;
                }
                for b in &grid[cj as usize * cells + ci as usize] {
                    let e = ((u - b[0]).powi(2) + (v - b[1]).powi(2)) * b[2];
                    if e < 9.0 {
                        value += b[3] * (-e).exp();
                    }
                }
            }
        }
        [value as f32].into()
    })
}

#[test]
fn translation_recovers_a_shift() {
    let truth = Similarity { scale: 1.0, rotation_rad: 0.0, translation: [17.3, -40.6] };
    let reference = texture(200, 160, &Similarity::identity(), 1);
    let live = texture(200, 160, &truth, 1);
    let mut aligner = GlobalAligner::new(GlobalConfig::default()).unwrap();
    let est = aligner.translation(&reference, &live).unwrap();
    println!("{est:?}");
    assert!((est.translation[0] - 17.3).abs() < 0.5 && (est.translation[1] + 40.6).abs() < 0.5);
}

#[test]
fn similarity_any_angle() {
    let mut aligner = GlobalAligner::new(GlobalConfig::default()).unwrap();
    let reference = texture(256, 256, &Similarity::identity(), 2);
    for deg in [0.0f64, 10.0, 45.0, 100.0, 170.0, 200.0, -60.0] {
        for scale in [0.8, 1.0, 1.25] {
            let truth = Similarity { scale, rotation_rad: deg.to_radians(), translation: [12.0, -7.0] };
            let live = texture(256, 256, &truth, 2);
            let est = aligner.similarity(&reference, &live).unwrap();
            println!("truth {deg} {scale} -> {:.2} {:.3} {:?} conf {:?} twin {:?} rot {:?}", est.similarity.rotation_rad.to_degrees(), est.similarity.scale, est.similarity.translation, est.confidence, est.twin_confidence.psr, est.rotation_confidence.psr);
        }
    }
}
