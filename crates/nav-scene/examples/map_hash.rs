//! Generate a procedural map and print an FNV-1a hash of its samples' bytes
//! (little-endian f32, row-major), to
//! check that a change to the generator keeps the maps bit for bit:
//! `cargo run -p nav-scene --release --example map_hash -- [SEED [SIDE]]`
//! (default seed 1, the paper's 2400 × 2400 map).

use entropy_image::Par;
use nav_scene::{Map, MapConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let seed: u64 = args.next().map_or(Ok(1), |s| s.parse())?;
    let config = match args.next() {
        Some(side) => {
            let side: u32 = side.parse()?;
            MapConfig::with_size(side, side)
        }
        None => MapConfig::paper(),
    };
    let map = Map::procedural(&config, seed, Par::Seq)?;
    let mut hash = 0xcbf2_9ce4_8422_2325_u64;
    for v in map.plane().iter() {
        for byte in v.to_le_bytes() {
            hash ^= u64::from(byte);
            hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    println!(
        "seed {seed} {}x{}: fnv1a64 {hash:016x}",
        config.width_px, config.height_px
    );
    Ok(())
}
