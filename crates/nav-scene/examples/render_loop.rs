//! Render a few 256² images at yaw 0 and yaw 0.3 (for instruction counts
//! under a profiler): `cargo run -p nav-scene --release --example render_loop`.

use entropy_image::{Par, Plane};
use nav_scene::{Camera, Map, MapConfig, Pose};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let map = Map::procedural(&MapConfig::with_size(900, 900), 1, Par::Seq)?;
    let camera = Camera::paper();
    let centre = 450.0 * map.metres_per_px();
    let mut out = Plane::new(256, 256);
    let mut total = 0.0_f64;
    for k in 0..10 {
        let pose = Pose::new(centre + f64::from(k), centre, 1930.0);
        camera.render_into(&map, pose, &mut out)?;
        total += f64::from(out.as_raw()[1000]);
        camera.render_into(&map, pose.with_yaw(0.3), &mut out)?;
        total += f64::from(out.as_raw()[1000]);
    }
    println!("{total}");
    Ok(())
}
