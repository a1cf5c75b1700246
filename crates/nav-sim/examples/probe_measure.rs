//! Measures known offsets with each transform (a debugging aid):
//! `cargo run --release -p nav-sim --example probe_measure`.

use entropy_flow::LucasKanade;
use entropy_image::{CeiConfig, Identity, IeiConfig, Par, PlaneTransform};
use motion_model::{AffineFit, FlowFitAligner};
use nav_sim::{ImageMeasure, MapSpec, Measure, Pose, PoseDelta, ReferenceMode, Scenario};

fn probe<T: PlaneTransform>(
    name: &str,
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
    let planned = Pose::new(700.0, 700.0, 2000.0);
    for offset in [
        PoseDelta::new(28.0, 0.0, 0.0),
        PoseDelta::new(0.0, -28.0, 0.0),
        PoseDelta::new(0.0, 0.0, -40.0),
        PoseDelta::new(0.0, 0.0, -140.0),
        PoseDelta::new(0.0, 0.0, 100.0),
        PoseDelta::new(56.0, -56.0, -140.0),
    ] {
        let truth = planned.moved_by(&offset);
        match measure.measure(&planned, &truth, 0) {
            Ok(m) => println!(
                "{name:8} true ({:6.1} {:6.1} {:6.1}) meas ({:7.2} {:7.2} {:7.2}) a {:?}",
                offset.dx_m,
                offset.dy_m,
                offset.dz_m,
                m.offset.dx_m,
                m.offset.dy_m,
                m.offset.dz_m,
                m.fit
                    .map(|f| f.affine.map(|v| (v * 1000.0).round() / 1000.0))
            ),
            Err(e) => println!("{name:8} {offset:?}: {e}"),
        }
    }
    Ok(())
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
    probe("identity", Identity, &scenario)?;
    probe("iei", IeiConfig::paper(), &scenario)?;
    probe("cei", CeiConfig::paper(), &scenario)?;
    Ok(())
}
