//! `Scene::render_shared_into` into one kept plane gives `Scene::render`'s
//! images bit for bit.

// Test helpers may unwrap (clippy.toml allows it only inside #[test] fns).
#![allow(clippy::unwrap_used)]

use entropy_image::{Par, Plane};
use nav_scene::Appearance;
use nav_sim::{MapSpec, Pose, ReferenceMode, Role, Scenario, Scene};

/// Both roles, both reference modes, with and without an appearance
/// change (noise included), poses and sizes changing on the way: the
/// images of `render`, whatever the kept plane held before.
#[test]
fn rendering_into_a_kept_plane_is_rendering() {
    let mut scenario = Scenario {
        map: MapSpec::Procedural {
            seed: 3,
            width_px: 600,
            height_px: 600,
            metres_per_px: 1.4,
        },
        ..Scenario::paper()
    };
    let map = scenario.procedural_map(Par::Seq).unwrap().unwrap();
    let poses = [
        Pose {
            x_m: 420.0,
            y_m: 400.0,
            z_m: 1960.0,
            yaw_rad: 0.0,
        },
        Pose {
            x_m: 380.0,
            y_m: 430.0,
            z_m: 2030.0,
            yaw_rad: 0.05,
        },
        Pose {
            x_m: 400.0,
            y_m: 410.0,
            z_m: 1880.0,
            yaw_rad: 0.0,
        },
    ];
    let bits = |p: &Plane| {
        (
            p.dimensions(),
            p.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
        )
    };
    let mut out = Plane::new(3, 5);
    for mode in [ReferenceMode::PaperRig, ReferenceMode::Camera] {
        for size in [64, 48] {
            scenario.camera.reference_images = mode;
            scenario.camera.image_size_px = size;
            let mut scene = scenario.scene(map.clone()).unwrap();
            for appearance in [
                Appearance::neutral(),
                Appearance {
                    gain: 1.2,
                    gamma: 1.1,
                    noise_sigma: 0.02,
                    ..Appearance::neutral()
                },
            ] {
                scene.appearance = appearance;
                for (step, pose) in poses.iter().enumerate() {
                    for role in [Role::Reference, Role::Live] {
                        let expected = scene.render(pose, role, step).unwrap();
                        let got = scene
                            .render_shared_into(pose, role, step, &mut out)
                            .unwrap();
                        assert_eq!(
                            bits(got),
                            bits(&expected),
                            "{mode:?} {size} {role:?} {step}"
                        );
                    }
                }
            }
        }
    }
}
