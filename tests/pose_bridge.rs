//! Ceres pose optimisation through the cxx bridge: every reprojection cost's AutoDiff Jacobian
//! against central differences, the optimiser on synthetic scenes with noise and gross
//! outliers, and the error paths.
//!
//! Scenes come from a fixed-seed SplitMix64 generator with Box-Muller noise, so every number
//! asserted here is reproducible.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;
use common::Rng;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rdhslam::slam::test_hooks::check_reprojection_jacobian;
use rdhslam::slam::{optimize_pose, Pinhole, PoseObservation, PoseOptimSettings};

const CAM: Pinhole = Pinhole {
    fx: 585.0,
    fy: 585.0,
    cx: 320.0,
    cy: 240.0,
};
/// Virtual stereo baseline x fx: a Kinect-like 8 cm baseline.
const BF: f64 = 0.08 * 585.0;

fn pose(axis_angle: [f64; 3], t: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::from_scaled_axis(Vector3::from(axis_angle)),
    )
}

fn project(p_c: &Point3<f64>) -> [f64; 2] {
    [
        CAM.fx * p_c.x / p_c.z + CAM.cx,
        CAM.fy * p_c.y / p_c.z + CAM.cy,
    ]
}

#[test]
fn every_reprojection_cost_matches_central_differences() {
    let mut rng = Rng(11);
    let mut worst = [0.0f64; 2];
    let mut worst_abs = [0.0f64; 2];
    for case in 0..200 {
        // Rotations from ~0 (the angle-axis special case) up to ~3 rad.
        let scale = match case % 4 {
            0 => 1e-9,
            1 => 0.1,
            2 => 1.0,
            _ => 3.0 / 3f64.sqrt(),
        };
        let aa = [
            rng.uniform(-1.0, 1.0) * scale,
            rng.uniform(-1.0, 1.0) * scale,
            rng.uniform(-1.0, 1.0) * scale,
        ];
        let t = [
            rng.uniform(-2.0, 2.0),
            rng.uniform(-2.0, 2.0),
            rng.uniform(-2.0, 2.0),
        ];
        let cam_from_world = pose(aa, t);
        // A point in front of the camera, expressed in the world.
        let p_c = Point3::new(
            rng.uniform(-1.5, 1.5),
            rng.uniform(-1.0, 1.0),
            rng.uniform(0.4, 8.0),
        );
        let p_w = cam_from_world.inverse() * p_c;
        let uv = project(&p_c);
        let sigma = 1.2f64.powi(case % 8);
        for (k, u_right) in [None, Some(uv[0] - BF / p_c.z + 0.3)]
            .into_iter()
            .enumerate()
        {
            let obs = PoseObservation {
                point_in_world: p_w,
                pixel: [uv[0] + 0.7, uv[1] - 0.4],
                u_right,
                sigma,
            };
            // Half the cases weigh the disparity, half keep ORB-SLAM2's residual.
            let weight = if case % 2 == 0 { 0.0 } else { 10.0 };
            let c = check_reprojection_jacobian(&obs, &CAM, BF, weight, &cam_from_world).unwrap();
            assert_eq!(c.residuals, 2 + k);
            assert!(c.residual_difference < 1e-12, "{c:?}");
            assert!(
                c.relative_error < 1e-6,
                "case {case} ({}): {c:?}",
                if k == 0 { "mono" } else { "stereo" }
            );
            worst[k] = worst[k].max(c.relative_error);
            worst_abs[k] = worst_abs[k].max(c.max_abs_error);
        }
    }
    println!(
        "Jacobian check over 200 poses: relative error mono {:.2e}, stereo {:.2e}; \
         max abs mono {:.2e}, stereo {:.2e}",
        worst[0], worst[1], worst_abs[0], worst_abs[1]
    );
    // Behind the camera the cost cannot be evaluated: an error, not a crash.
    let obs = PoseObservation {
        point_in_world: Point3::new(0.0, 0.0, -1.0),
        pixel: [320.0, 240.0],
        u_right: None,
        sigma: 1.0,
    };
    let e = check_reprojection_jacobian(&obs, &CAM, BF, 0.0, &Isometry3::identity()).unwrap_err();
    assert!(e.to_string().contains("failed to evaluate"), "{e}");
}

/// Depth noise of a structured-light Kinect (Khoshelham and Elberink 2012: about 1.6 mm/m^2,
/// 4 cm at 5 m), metres at depth `z`.
fn kinect_depth_sigma(z: f64) -> f64 {
    1.6e-3 * z * z
}

/// Depth noise of a Kinect V2-like time-of-flight camera (the synthetic sequences' model:
/// 1.2 mm, growing by 0.4 mm/m^2 beyond 0.5 m; 6 mm at 4 m), metres at depth `z`.
fn time_of_flight_depth_sigma(z: f64) -> f64 {
    1.2e-3 + 0.4e-3 * (z - 0.5).max(0.0).powi(2)
}

/// A scene of `n` points seen from `truth`, 1 px noise, a share `outliers` of gross outliers
/// (15..60 px off), every other point depth-backed when `stereo`: its right coordinate made, as
/// an RGB-D frame makes it, from the observed u and a depth with Kinect noise when
/// `right_from_depth`, else the true one with 1 px noise of its own.
/// Returns the observations and which ones are outliers.
fn scene(
    rng: &mut Rng,
    truth: &Isometry3<f64>,
    n: usize,
    outliers: f64,
    stereo: bool,
    right_from_depth: bool,
) -> (Vec<PoseObservation>, Vec<bool>) {
    let mut obs = Vec::new();
    let mut is_outlier = Vec::new();
    for i in 0..n {
        let z = rng.uniform(0.8, 6.0);
        let uv = [rng.uniform(10.0, 630.0), rng.uniform(10.0, 470.0)];
        let p_c = Point3::new(
            (uv[0] - CAM.cx) * z / CAM.fx,
            (uv[1] - CAM.cy) * z / CAM.fy,
            z,
        );
        let mut pixel = [uv[0] + rng.gaussian(), uv[1] + rng.gaussian()];
        let mut u_right = (stereo && i % 2 == 0).then(|| {
            if right_from_depth {
                pixel[0] - BF / (z + kinect_depth_sigma(z) * rng.gaussian())
            } else {
                uv[0] - BF / z + rng.gaussian()
            }
        });
        let bad = rng.uniform(0.0, 1.0) < outliers;
        if bad {
            let r = rng.uniform(15.0, 60.0);
            let a = rng.uniform(0.0, std::f64::consts::TAU);
            pixel[0] += r * a.cos();
            pixel[1] += r * a.sin();
            u_right = u_right.map(|ur| ur + r * a.cos());
        }
        obs.push(PoseObservation {
            point_in_world: truth.inverse() * p_c,
            pixel,
            u_right,
            sigma: 1.0,
        });
        is_outlier.push(bad);
    }
    (obs, is_outlier)
}

fn pose_error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    let d = a.inverse() * b;
    let cam_centre_error = (a.inverse().translation.vector - b.inverse().translation.vector).norm();
    (cam_centre_error, d.rotation.angle().to_degrees())
}

fn run_noisy_scene(stereo: bool, seed: u64, disparity_weight: f64) {
    let mut rng = Rng(seed);
    let truth = pose([0.3, -0.5, 0.2], [0.4, -0.2, 1.5]);
    // ORB-SLAM2's residual is tested with the right coordinate's own pixel noise, as its 3-DOF
    // test expects; the weighted disparity with u_R made from the observed u and a noisy depth.
    let (obs, is_outlier) = scene(&mut rng, &truth, 400, 0.2, stereo, disparity_weight > 0.0);
    // Start 8 cm and ~4 degrees away.
    let initial = pose([0.3 + 0.05, -0.5 - 0.03, 0.2 + 0.04], [0.46, -0.25, 1.53]);
    let settings = PoseOptimSettings {
        bf: BF,
        disparity_weight,
        ..PoseOptimSettings::default()
    };
    let r = optimize_pose(&obs, &CAM, &initial, &settings).unwrap();
    let (dt, dr) = pose_error(&truth, &r.cam_from_world);
    let n_out = is_outlier.iter().filter(|&&b| b).count();
    let flagged = is_outlier
        .iter()
        .zip(&r.inliers)
        .filter(|(&bad, &inl)| bad && !inl)
        .count();
    let kept = is_outlier
        .iter()
        .zip(&r.inliers)
        .filter(|(&bad, &inl)| !bad && inl)
        .count();
    let correct = is_outlier
        .iter()
        .zip(&r.inliers)
        .filter(|(&bad, &inl)| bad != inl)
        .count();
    let share = correct as f64 / obs.len() as f64;
    println!(
        "{}: error {:.2} mm / {:.4} deg; {flagged}/{n_out} outliers flagged, {kept}/{} inliers kept, \
         {:.1}% classified correctly, {} inliers, final cost {:.1}, inlier chi2 {:.1}",
        if stereo { "mono+stereo" } else { "mono" },
        dt * 1e3,
        dr,
        obs.len() - n_out,
        100.0 * share,
        r.n_inliers,
        r.final_cost,
        r.inlier_chi2
    );
    assert!(dt < 0.01, "position error {dt} m");
    assert!(dr < 0.2, "rotation error {dr} deg");
    assert_eq!(r.inliers.len(), obs.len());
    assert_eq!(r.n_inliers, r.inliers.iter().filter(|&&b| b).count());
    assert!(
        flagged as f64 >= 0.95 * n_out as f64,
        "{flagged} of {n_out} outliers flagged"
    );
    // The chi-square test at 95 % drops ~5 % of true inliers by design.
    assert!(
        kept as f64 >= 0.9 * (obs.len() - n_out) as f64,
        "{kept} inliers kept"
    );
    assert!(share >= 0.93, "{share} classified correctly");
}

#[test]
fn optimiser_recovers_the_pose_and_flags_outliers_with_depth() {
    run_noisy_scene(true, 21, 0.0);
}

#[test]
fn optimiser_recovers_the_pose_and_flags_outliers_with_weighted_disparity() {
    run_noisy_scene(true, 23, 10.0);
}

#[test]
fn optimiser_recovers_the_pose_and_flags_outliers_monocular() {
    run_noisy_scene(false, 22, 0.0);
}

/// Camera-centre and rotation error RMS (m, degrees) over 20 views of a wall 4 m away with a
/// little relief, seen in the right half of the image only (a person near the camera hides the
/// left half), 1 px and time-of-flight depth noise.
fn far_wall_half_hidden_error(disparity_weight: f64) -> (f64, f64) {
    let truth = pose([0.02, -0.3, 0.01], [0.2, -0.1, 0.5]);
    let initial = pose([0.02, -0.3 + 0.015, 0.01], [0.23, -0.1, 0.5]);
    let settings = PoseOptimSettings {
        bf: BF,
        disparity_weight,
        ..PoseOptimSettings::default()
    };
    let mut sum_dt2 = 0.0;
    let mut sum_dr2 = 0.0;
    let views = 20;
    for seed in 0..views {
        let mut rng = Rng(100 + seed);
        let obs: Vec<PoseObservation> = (0..120)
            .map(|_| {
                let uv = [rng.uniform(330.0, 630.0), rng.uniform(10.0, 470.0)];
                let z = 4.0 + rng.uniform(-0.1, 0.1);
                let p_c = Point3::new(
                    (uv[0] - CAM.cx) * z / CAM.fx,
                    (uv[1] - CAM.cy) * z / CAM.fy,
                    z,
                );
                let pixel = [uv[0] + rng.gaussian(), uv[1] + rng.gaussian()];
                let measured_z = z + time_of_flight_depth_sigma(z) * rng.gaussian();
                PoseObservation {
                    point_in_world: truth.inverse() * p_c,
                    pixel,
                    u_right: Some(pixel[0] - BF / measured_z),
                    sigma: 1.0,
                }
            })
            .collect();
        let r = optimize_pose(&obs, &CAM, &initial, &settings).unwrap();
        let (dt, dr) = pose_error(&truth, &r.cam_from_world);
        sum_dt2 += dt * dt;
        sum_dr2 += dr * dr;
    }
    (
        (sum_dt2 / views as f64).sqrt(),
        (sum_dr2 / views as f64).sqrt(),
    )
}

/// From pixels alone a small turn and a sideways step look alike on a far wall, so there the
/// camera centre rests on the depth. ORB-SLAM2's residual weighs the depth as a disparity pixel
/// (0.34 m of depth noise at 4 m for this camera); the weighted disparity trusts it ten times
/// more, and the pose follows the depth.
#[test]
fn weighted_disparity_pins_the_pose_on_a_far_wall_half_hidden() {
    let (orb_dt, orb_dr) = far_wall_half_hidden_error(0.0);
    let (dt, dr) = far_wall_half_hidden_error(10.0);
    println!(
        "far wall, half hidden: camera centre error RMS {:.1} mm / rotation {:.3} deg with the \
         disparity weighted 10x, {:.1} mm / {:.3} deg with ORB-SLAM2's residual",
        dt * 1e3,
        dr,
        orb_dt * 1e3,
        orb_dr
    );
    assert!(dt < 0.017, "camera centre error RMS {dt} m");
    assert!(dr < 0.24, "rotation error RMS {dr} deg");
    assert!(
        dt < 0.8 * orb_dt,
        "{dt} m weighted vs {orb_dt} m unweighted"
    );
}

#[test]
fn noise_free_observations_give_the_exact_pose() {
    let mut rng = Rng(5);
    let truth = pose([-1.2, 0.4, 2.0], [-1.0, 0.5, 3.0]);
    let (mut obs, _) = scene(&mut rng, &truth, 50, 0.0, true, false);
    for o in &mut obs {
        let p_c = truth * o.point_in_world;
        o.pixel = project(&p_c);
        o.u_right = o.u_right.map(|_| o.pixel[0] - BF / p_c.z);
    }
    let initial = pose([-1.15, 0.45, 1.95], [-0.95, 0.45, 3.1]);
    let settings = PoseOptimSettings {
        bf: BF,
        iterations_per_round: 50,
        ..PoseOptimSettings::default()
    };
    let r = optimize_pose(&obs, &CAM, &initial, &settings).unwrap();
    let (dt, dr) = pose_error(&truth, &r.cam_from_world);
    assert!(dt < 1e-7 && dr < 1e-5, "{dt} m, {dr} deg");
    assert_eq!(r.n_inliers, obs.len());
    assert!(r.inlier_chi2 < 1e-10 && r.final_cost < 1e-10, "{r:?}");
}

#[test]
fn bad_inputs_are_errors() {
    let mut rng = Rng(9);
    let truth = Isometry3::identity();
    let (obs, _) = scene(&mut rng, &truth, 10, 0.0, true, false);
    let s = PoseOptimSettings {
        bf: BF,
        ..PoseOptimSettings::default()
    };
    let msg = |r: Result<_, rdhslam::slam::SlamError>| r.unwrap_err().to_string();
    let e = msg(optimize_pose(&obs[..2], &CAM, &truth, &s));
    assert!(e.contains("at least 3 observations (got 2)"), "{e}");
    let e = msg(optimize_pose(
        &obs,
        &CAM,
        &truth,
        &PoseOptimSettings::default(),
    ));
    assert!(e.contains("bf is not finite and > 0"), "{e}");
    let mut bad = obs.clone();
    bad[3].sigma = 0.0;
    let e = msg(optimize_pose(&bad, &CAM, &truth, &s));
    assert!(e.contains("observation 3 has sigma 0"), "{e}");
    let mut bad = obs.clone();
    bad[4].pixel[0] = f64::NAN;
    let e = msg(optimize_pose(&bad, &CAM, &truth, &s));
    assert!(e.contains("observation 4 is not finite"), "{e}");
    let cam = Pinhole { fx: 0.0, ..CAM };
    let e = msg(optimize_pose(&obs, &cam, &truth, &s));
    assert!(e.contains("intrinsics"), "{e}");
    let e = msg(optimize_pose(
        &obs,
        &CAM,
        &truth,
        &PoseOptimSettings { rounds: 0, ..s },
    ));
    assert!(e.contains("rounds"), "{e}");
}
