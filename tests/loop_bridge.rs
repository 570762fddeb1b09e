//! Building blocks of loop closing through the cxx bridge: the pose-graph edge cost's AutoDiff
//! Jacobians against central differences, and the SE(3) RANSAC of the loop transform on a
//! synthetic cloud with gross outliers (fixed-seed generator, so every number is reproducible).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;
use common::Rng;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rdhslam::slam::test_hooks::{check_pose_graph_jacobian, fit_loop_transform};
use rdhslam::slam::Pinhole;

const CAM: Pinhole = Pinhole {
    fx: 365.0,
    fy: 365.0,
    cx: 256.0,
    cy: 212.0,
};
const BF: f64 = 0.08 * 365.0;

fn pose(axis_angle: [f64; 3], t: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_scaled_axis(Vector3::from(axis_angle)),
    )
}

#[test]
fn pose_graph_edge_cost_matches_central_differences() {
    let mut rng = Rng(71);
    for _ in 0..20 {
        let mut random_pose = |rot: f64, trans: f64| {
            pose(
                [
                    rng.uniform(-rot, rot),
                    rng.uniform(-rot, rot),
                    rng.uniform(-rot, rot),
                ],
                [
                    rng.uniform(-trans, trans),
                    rng.uniform(-trans, trans),
                    rng.uniform(-trans, trans),
                ],
            )
        };
        let a = random_pose(1.5, 3.0);
        let b = random_pose(1.5, 3.0);
        // A measurement a few degrees and centimetres off the poses' own relative pose, so the
        // residual is not zero.
        let measured = random_pose(0.1, 0.1) * a * b.inverse();
        let c = check_pose_graph_jacobian(&a, &b, &measured, 2.0).unwrap();
        for (name, block) in [("pose_i", c.pose_i), ("pose_j", c.pose_j)] {
            assert_eq!(block.residuals, 6);
            assert!(
                block.relative_error < 1e-6,
                "{name}: relative Jacobian error {:e} (max abs {:e})",
                block.relative_error,
                block.max_abs_error
            );
            assert!(block.residual_difference < 1e-12);
        }
    }
    assert!(check_pose_graph_jacobian(
        &Isometry3::identity(),
        &Isometry3::identity(),
        &Isometry3::identity(),
        0.0
    )
    .is_err());
}

#[test]
fn loop_transform_ransac_recovers_the_pose_despite_40_percent_outliers() {
    let mut rng = Rng(5);
    let truth = pose([0.2, -0.6, 0.1], [1.5, -0.3, 2.0]);
    let mut cam_points = Vec::new();
    let mut world_points = Vec::new();
    let mut outlier = Vec::new();
    for i in 0..200 {
        // Points 1-5 m in front of the camera, inside its view.
        let z = rng.uniform(1.0, 5.0);
        let p_c = Point3::new(rng.uniform(-0.6, 0.6) * z, rng.uniform(-0.5, 0.5) * z, z);
        let mut p_w = truth.inverse() * p_c;
        let bad = i % 5 < 2;
        if bad {
            // A wrong match: a point elsewhere in the room.
            p_w += Vector3::new(
                rng.uniform(-2.0, 2.0),
                rng.uniform(-2.0, 2.0),
                rng.uniform(0.5, 2.0),
            );
        } else {
            // Depth noise of ~1 cm.
            p_w += Vector3::new(
                rng.uniform(-0.005, 0.005),
                rng.uniform(-0.005, 0.005),
                rng.uniform(-0.01, 0.01),
            );
        }
        cam_points.push(p_c);
        world_points.push(p_w);
        outlier.push(bad);
    }
    let r = fit_loop_transform(&cam_points, &world_points, &CAM, BF).unwrap();
    assert!(r.found);
    let error = truth * r.cam_from_world.inverse();
    let dt = error.translation.vector.norm();
    let dr = error.rotation.angle().to_degrees();
    println!(
        "RANSAC: {} inliers of 200 (120 true), error {:.2} mm, {:.3} deg",
        r.n_inliers,
        dt * 1e3,
        dr
    );
    assert!(dt < 0.01, "translation error {dt} m");
    assert!(dr < 0.3, "rotation error {dr} deg");
    let wrong_in = (0..200).filter(|&i| outlier[i] && r.inliers[i]).count();
    let right_in = (0..200).filter(|&i| !outlier[i] && r.inliers[i]).count();
    assert!(wrong_in <= 2, "{wrong_in} gross outliers accepted");
    assert!(right_in >= 100, "only {right_in} of 120 true matches kept");

    // Only wrong pairs (i is never paired with itself): no transform.
    let scrambled: Vec<Point3<f64>> = (0..200)
        .map(|i| world_points[(i * 37 + 11) % 200])
        .collect();
    let none = fit_loop_transform(&cam_points, &scrambled, &CAM, BF).unwrap();
    assert!(!none.found, "a transform from scrambled matches: {none:?}");
    assert!(fit_loop_transform(&cam_points[..3], &world_points[..4], &CAM, BF).is_err());
}
