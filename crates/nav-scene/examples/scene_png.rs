//! Write a procedural map, a crop of it and a camera image as PNGs, with
//! rough timings: `cargo run -p nav-scene --release --example scene_png -- OUT_DIR [SEED]`.

use std::time::Instant;

use entropy_image::{Par, Plane};
use nav_scene::{Camera, Map, MapConfig, Pose};

fn save(plane: &Plane, path: &std::path::Path) -> Result<(), Box<dyn std::error::Error>> {
    let bytes: Vec<u8> = plane
        .iter()
        .map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
        .collect();
    image::GrayImage::from_raw(plane.width(), plane.height(), bytes)
        .ok_or("size")?
        .save(path)?;
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let dir = std::path::PathBuf::from(args.next().unwrap_or_else(|| "target/scene".into()));
    let seed: u64 = args.next().map_or(Ok(1), |s| s.parse())?;
    std::fs::create_dir_all(&dir)?;
    let mut best = f64::INFINITY;
    let mut map = None;
    for _ in 0..5 {
        let start = Instant::now();
        map = Some(Map::procedural(&MapConfig::paper(), seed, Par::Seq)?);
        best = best.min(start.elapsed().as_secs_f64() * 1e3);
    }
    let map = map.ok_or("no map")?;
    println!("map 2400x2400 (Seq): best of 5 {best:.1} ms");
    save(map.plane(), &dir.join("map_full.png"))?;
    let crop = image::imageops::crop_imm(map.plane(), 800, 800, 800, 800).to_image();
    save(&crop, &dir.join("map_crop_800.png"))?;
    let camera = Camera::paper();
    let c = 1200.0 * map.metres_per_px();
    let image = camera.render(&map, Pose::new(c, c, 2000.0))?;
    save(&image, &dir.join("camera_2000m.png"))?;
    let rotated = camera.render(&map, Pose::new(c, c, 2000.0).with_yaw(0.5))?;
    save(&rotated, &dir.join("camera_2000m_yaw.png"))?;
    println!("wrote {}", dir.display());
    Ok(())
}
