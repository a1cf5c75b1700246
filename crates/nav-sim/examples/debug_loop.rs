//! Prints the first steps of the paper scenario on a small procedural map
//! (a debugging aid): `cargo run --release -p nav-sim --example debug_loop -- cei|iei|identity [rig|camera]`.

use entropy_flow::LucasKanade;
use entropy_image::{CeiConfig, Identity, IeiConfig, Par, PlaneTransform};
use motion_model::{AffineFit, FlowFitAligner};
use nav_sim::{ImageMeasure, MapSpec, ReferenceMode, Scenario, navigate};

fn run<T: PlaneTransform>(
    transform: T,
    scenario: &Scenario,
) -> Result<(), Box<dyn std::error::Error>> {
    let map = scenario
        .procedural_map(Par::Seq)?
        .ok_or("procedural map expected")?;
    let mut measure = ImageMeasure {
        scene: scenario.scene(map)?,
        aligner: FlowFitAligner {
            transform,
            flow: LucasKanade::default(),
            fit: AffineFit::paper_defaults(),
        },
        sampling: scenario.sampling(),
        par: Par::Seq,
    };
    let start = std::time::Instant::now();
    let result = navigate(&scenario.loop_config(), &scenario.plan()?, &mut measure)?;
    let elapsed = start.elapsed();
    for r in &result.records {
        let t = r.true_offset;
        let (mx, my, mz) = r
            .measurement
            .map_or((f64::NAN, f64::NAN, f64::NAN), |m| (m.dx_m, m.dy_m, m.dz_m));
        let inl = r.fit.map_or(0, |f| f.n_inliers);
        println!(
            "{:3} true ({:7.2} {:7.2} {:7.2}) meas ({:7.2} {:7.2} {:7.2}) est ({:7.2} {:7.2} {:7.2}) inl {:4} nis {:8.2} {:?}",
            r.step,
            t.dx_m,
            t.dy_m,
            t.dz_m,
            mx,
            my,
            mz,
            r.estimate.dx_m,
            r.estimate.dy_m,
            r.estimate.dz_m,
            inl,
            r.nis.unwrap_or(f64::NAN),
            r.status
        );
    }
    println!(
        "final {:?} status {:?} failed {} gated {} in {:?}",
        result.final_error, result.status, result.n_failed_steps, result.n_gated_steps, elapsed
    );
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let mut scenario = Scenario {
        map: MapSpec::Procedural {
            seed: 1,
            width_px: 1200,
            height_px: 1200,
            metres_per_px: 1.4,
        },
        ..Scenario::paper()
    };
    if args.get(2).map(String::as_str) == Some("camera") {
        scenario.camera.reference_images = ReferenceMode::Camera;
    }
    match args.get(1).map(String::as_str).unwrap_or("cei") {
        "iei" => run(IeiConfig::paper(), &scenario),
        "identity" => run(Identity, &scenario),
        _ => run(CeiConfig::paper(), &scenario),
    }
}
