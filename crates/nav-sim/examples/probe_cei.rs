//! CEI of a reference and a 10-pixel-shifted live image: is the CEI
//! shift-equivariant here? (a debugging aid)
//! `cargo run --release -p nav-sim --example probe_cei`.

use entropy_image::{CeiConfig, IeiConfig, Par, PlaneTransform};
use nav_sim::{MapSpec, Pose, ReferenceMode, Role, Scenario, Scene};

fn stats(name: &str, p: &entropy_image::Plane) {
    let v: Vec<f32> = p.pixels().map(|q| q.0[0]).collect();
    let zeros = v.iter().filter(|&&x| x == 0.0).count() as f64 / v.len() as f64;
    let ones = v.iter().filter(|&&x| x >= 0.999).count() as f64 / v.len() as f64;
    let mean = v.iter().map(|&x| f64::from(x)).sum::<f64>() / v.len() as f64;
    println!(
        "{name}: {}x{} mean {mean:.3} zeros {zeros:.3} ones {ones:.3}",
        p.width(),
        p.height()
    );
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut scenario = Scenario {
        map: MapSpec::Procedural {
            seed: 1,
            width_px: 1200,
            height_px: 1200,
            metres_per_px: 1.4,
        },
        ..Scenario::paper()
    };
    scenario.camera.reference_images = ReferenceMode::Camera;
    scenario.appearance.noise_sigma = 0.0;
    let scene = scenario.scene(scenario.procedural_map(Par::Seq)?.ok_or("map")?)?;
    let planned = Pose::new(700.0, 700.0, 2000.0);
    let live_pose = Pose::new(700.0 + 28.0, 700.0, 2000.0); // 10 px east: content moves 10 px west
    let reference = scene.render(&planned, Role::Reference, 0)?;
    let live = scene.render(&live_pose, Role::Live, 0)?;
    stats("reference", &reference);
    for (name, t) in [
        (
            "iei",
            Box::new(IeiConfig::paper()) as Box<dyn PlaneTransform>,
        ),
        ("cei", Box::new(CeiConfig::paper())),
    ] {
        let r = t.apply(&reference, Par::Seq)?;
        let l = t.apply(&live, Par::Seq)?;
        stats(&format!("{name} ref"), &r.plane);
        stats(&format!("{name} live"), &l.plane);
        println!("{name} map {:?}", r.map);
        // Mean |l(x − 10) − r(x)| over the overlap versus at zero shift.
        let (w, h) = r.plane.dimensions();
        for shift in [0i64, -10, 10] {
            let mut sum = 0.0;
            let mut n = 0;
            for y in 0..h {
                for x in 20..w - 20 {
                    let xl = x as i64 + shift;
                    let a = f64::from(r.plane.get_pixel(x, y).0[0]);
                    let b = f64::from(l.plane.get_pixel(xl as u32, y).0[0]);
                    sum += (a - b).abs();
                    n += 1;
                }
            }
            println!(
                "{name} shift {shift:3}: mean |diff| {:.4}",
                sum / f64::from(n)
            );
        }
    }
    Ok(())
}
