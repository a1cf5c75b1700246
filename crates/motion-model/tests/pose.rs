//! Pose conversion: affines from known poses come back as those poses.

use motion_model::{
    Affine, GroundSampling, MotionError, PoseOffset, affine_from_pose, pose_offset,
};
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn pose_round_trips(
        dx in -80.0f64..80.0, dy in -80.0f64..80.0, z_live in 1800.0f64..2200.0,
        yaw in -0.3f64..0.3, z_ref in 1850.0f64..2150.0,
    ) {
        let sampling = GroundSampling::paper();
        let pose = PoseOffset { dx_m: dx, dy_m: dy, z_live_m: z_live, yaw_rad: yaw };
        let affine = affine_from_pose(&pose, z_ref, &sampling).unwrap();
        let back = pose_offset(&affine, z_ref, &sampling).unwrap();
        prop_assert!((back.dx_m - dx).abs() < 1e-8);
        prop_assert!((back.dy_m - dy).abs() < 1e-8);
        prop_assert!((back.z_live_m - z_live).abs() < 1e-8);
        prop_assert!((back.yaw_rad - yaw).abs() < 1e-12);
    }

    #[test]
    fn ground_points_land_where_the_affine_says(
        dx in -80.0f64..80.0, dy in -80.0f64..80.0, z_live in 1800.0f64..2200.0,
        yaw in -0.3f64..0.3, gx in -300.0f64..300.0, gy in -300.0f64..300.0,
    ) {
        // project a ground point through both cameras (reference at the origin, 2000 m)
        let sampling = GroundSampling::paper();
        let z_ref = 2000.0;
        let affine = affine_from_pose(&PoseOffset { dx_m: dx, dy_m: dy, z_live_m: z_live, yaw_rad: yaw }, z_ref, &sampling).unwrap();
        let (rx, ry) = (gx / sampling.gsd(z_ref), gy / sampling.gsd(z_ref));
        let (px, py) = (gx - dx, gy - dy);
        let (s, c) = yaw.sin_cos();
        let g = sampling.gsd(z_live);
        let (lx, ly) = ((c * px + s * py) / g, (-s * px + c * py) / g);
        let (mx, my) = affine.map_point(rx, ry);
        prop_assert!((mx - lx).abs() < 1e-9 && (my - ly).abs() < 1e-9);
    }
}

#[test]
fn design_formula_without_rotation() {
    // s = 1 + (a1 + a5)/2, z_live = z_ref / s, ΔXY = −gsd(z_live)·(a3, a6)
    let affine = Affine {
        a: [0.04, 0.0, 3.0, 0.0, 0.04, -2.0],
    };
    let pose = pose_offset(&affine, 2000.0, &GroundSampling::paper()).unwrap();
    let z = 2000.0 / 1.04;
    assert!((pose.z_live_m - z).abs() < 1e-9);
    let g = 2.8 * z / 2000.0;
    assert!((pose.dx_m + g * 3.0).abs() < 1e-9 && (pose.dy_m - g * 2.0).abs() < 1e-9);
    assert!(pose.yaw_rad.abs() < 1e-15);
}

#[test]
fn bad_inputs_are_typed_errors() {
    let s = GroundSampling::paper();
    assert!(matches!(
        pose_offset(
            &Affine {
                a: [f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0]
            },
            2000.0,
            &s
        ),
        Err(MotionError::BadAffine { .. })
    ));
    assert!(matches!(
        pose_offset(
            &Affine {
                a: [-1.0, 0.0, 0.0, 0.0, -1.0, 0.0]
            },
            2000.0,
            &s
        ),
        Err(MotionError::BadAffine { .. })
    ));
    assert!(matches!(
        pose_offset(&Affine::identity(), -5.0, &s),
        Err(MotionError::InvalidParameter {
            name: "z_ref_m",
            ..
        })
    ));
    let bad = GroundSampling {
        metres_per_px_at: 0.0,
        ..s
    };
    assert!(matches!(
        pose_offset(&Affine::identity(), 2000.0, &bad),
        Err(MotionError::InvalidParameter { .. })
    ));
}
