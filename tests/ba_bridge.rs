//! Ceres bundle adjustment through the cxx bridge: the two-block (pose, point) reprojection
//! costs' AutoDiff Jacobians against central differences, the adjustment on a synthetic arc of
//! keyframes with noise and gross outliers, repeatability, fixed-pose handling and the error
//! paths.
//!
//! Scenes come from a fixed-seed SplitMix64 generator with Box-Muller noise, so every number
//! asserted here is reproducible.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;
use common::Rng;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rdhslam::slam::test_hooks::check_ba_jacobian;
use rdhslam::slam::{
    bundle_adjust, BaObservation, BaPose, BaResult, BaSettings, Pinhole, PoseObservation, SlamError,
};
use std::time::Instant;

const CAM: Pinhole = Pinhole {
    fx: 585.0,
    fy: 585.0,
    cx: 320.0,
    cy: 240.0,
};
/// Virtual stereo baseline x fx: a Kinect-like 8 cm baseline.
const BF: f64 = 0.08 * 585.0;
const WIDTH: f64 = 640.0;
const HEIGHT: f64 = 480.0;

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

fn unit_vector(rng: &mut Rng) -> Vector3<f64> {
    loop {
        let v = Vector3::new(
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
        );
        let n = v.norm();
        if n > 0.1 && n <= 1.0 {
            return v / n;
        }
    }
}

#[test]
fn both_blocks_of_every_ba_cost_match_central_differences() {
    let mut rng = Rng(31);
    // [mono, stereo] x [pose, point]
    let mut worst = [[0.0f64; 2]; 2];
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
            let c = check_ba_jacobian(&obs, &CAM, BF, weight, &cam_from_world).unwrap();
            let kind = if k == 0 { "mono" } else { "stereo" };
            for (b, block) in [c.pose, c.point].into_iter().enumerate() {
                assert_eq!(block.residuals, 2 + k);
                assert!(block.residual_difference < 1e-12, "{c:?}");
                assert!(
                    block.relative_error < 1e-6,
                    "case {case} ({kind}, block {b}): {c:?}"
                );
                worst[k][b] = worst[k][b].max(block.relative_error);
            }
        }
    }
    println!(
        "BA Jacobian check over 200 poses/points: worst relative error mono pose {:.2e} point \
         {:.2e}; stereo pose {:.2e} point {:.2e}",
        worst[0][0], worst[0][1], worst[1][0], worst[1][1]
    );
    let obs = PoseObservation {
        point_in_world: Point3::new(0.0, 0.0, -1.0),
        pixel: [320.0, 240.0],
        u_right: None,
        sigma: 1.0,
    };
    let e = check_ba_jacobian(&obs, &CAM, BF, 0.0, &Isometry3::identity()).unwrap_err();
    assert!(e.to_string().contains("failed to evaluate"), "{e}");
}

/// Ground truth, a perturbed start and the observations.
struct Scene {
    truth_poses: Vec<Isometry3<f64>>,
    truth_points: Vec<Point3<f64>>,
    start: Vec<BaPose>,
    start_points: Vec<Point3<f64>>,
    obs: Vec<BaObservation>,
    is_outlier: Vec<bool>,
}

/// `n_poses` cameras on a 4 m arc (+-25 degrees) looking at a 3 x 2 x 3 m box of `n_points`
/// points; every point visible in a 640 x 480 image is observed with `noise` px Gaussian noise
/// (sigma 1), depth-backed for every other point when `stereo`; a share `outliers` of the
/// observations is moved 50 px in a random direction. The first two poses are fixed; the
/// others start ~5 cm / 2 degrees off, the points 5 cm off.
fn scene(
    rng: &mut Rng,
    n_poses: usize,
    n_points: usize,
    noise: f64,
    outliers: f64,
    stereo: bool,
) -> Scene {
    let truth_poses: Vec<Isometry3<f64>> = (0..n_poses)
        .map(|k| {
            let a = (-25.0 + 50.0 * k as f64 / (n_poses - 1) as f64).to_radians();
            let eye = Point3::new(4.0 * a.sin(), 0.3 * (k as f64 * 0.7).sin(), -4.0 * a.cos());
            // face_towards maps the camera's +z onto the viewing direction: world_from_cam.
            let world_from_cam =
                Isometry3::face_towards(&eye, &Point3::origin(), &Vector3::new(0.0, -1.0, 0.0));
            world_from_cam.inverse()
        })
        .collect();
    let truth_points: Vec<Point3<f64>> = (0..n_points)
        .map(|_| {
            Point3::new(
                rng.uniform(-1.5, 1.5),
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.5, 1.5),
            )
        })
        .collect();
    let mut obs = Vec::new();
    let mut is_outlier = Vec::new();
    for (j, p_w) in truth_points.iter().enumerate() {
        for (k, t) in truth_poses.iter().enumerate() {
            let p_c = t * p_w;
            if p_c.z < 0.3 {
                continue;
            }
            let uv = project(&p_c);
            if !(0.0..WIDTH).contains(&uv[0]) || !(0.0..HEIGHT).contains(&uv[1]) {
                continue;
            }
            let mut pixel = [
                uv[0] + noise * rng.gaussian(),
                uv[1] + noise * rng.gaussian(),
            ];
            let mut u_right =
                (stereo && j % 2 == 0).then(|| uv[0] - BF / p_c.z + noise * rng.gaussian());
            let bad = rng.uniform(0.0, 1.0) < outliers;
            if bad {
                let a = rng.uniform(0.0, std::f64::consts::TAU);
                pixel[0] += 50.0 * a.cos();
                pixel[1] += 50.0 * a.sin();
                u_right = u_right.map(|ur| ur + 50.0 * a.cos());
            }
            obs.push(BaObservation {
                pose: k,
                point: j,
                pixel,
                u_right,
                sigma: 1.0,
            });
            is_outlier.push(bad);
        }
    }
    let start = truth_poses
        .iter()
        .enumerate()
        .map(|(k, t)| {
            if k < 2 {
                return BaPose {
                    cam_from_world: *t,
                    fixed: true,
                };
            }
            // Move the camera centre 5 cm and turn it 2 degrees about a random axis.
            let world_from_cam = t.inverse();
            let dr = UnitQuaternion::from_scaled_axis(unit_vector(rng) * 2f64.to_radians());
            let moved = Isometry3::from_parts(
                Translation3::from(world_from_cam.translation.vector + unit_vector(rng) * 0.05),
                world_from_cam.rotation * dr,
            );
            BaPose {
                cam_from_world: moved.inverse(),
                fixed: false,
            }
        })
        .collect();
    let start_points = truth_points
        .iter()
        .map(|p| p + unit_vector(rng) * 0.05)
        .collect();
    Scene {
        truth_poses,
        truth_points,
        start,
        start_points,
        obs,
        is_outlier,
    }
}

/// Camera-centre distance (m) and rotation angle (degrees) between two T_c_w.
fn pose_error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    let centre = (a.inverse().translation.vector - b.inverse().translation.vector).norm();
    (
        centre,
        (a.rotation.inverse() * b.rotation).angle().to_degrees(),
    )
}

/// Largest pose errors (m, degrees) and the point RMS error (m).
fn errors(s: &Scene, poses: &[Isometry3<f64>], points: &[Point3<f64>]) -> (f64, f64, f64) {
    let (mut dt, mut dr) = (0.0f64, 0.0f64);
    for (t, e) in s.truth_poses.iter().zip(poses) {
        let (a, b) = pose_error(t, e);
        dt = dt.max(a);
        dr = dr.max(b);
    }
    (dt, dr, point_rms(s, points, &vec![true; points.len()]))
}

/// RMS error (m) of the points flagged in `keep`.
fn point_rms(s: &Scene, points: &[Point3<f64>], keep: &[bool]) -> f64 {
    let (sq, n) = s
        .truth_points
        .iter()
        .zip(points)
        .zip(keep)
        .filter(|(_, &k)| k)
        .fold((0.0, 0usize), |(sq, n), ((t, e), _)| {
            (sq + (t - e).norm_squared(), n + 1)
        });
    (sq / n.max(1) as f64).sqrt()
}

fn settings() -> BaSettings {
    BaSettings {
        bf: BF,
        ..BaSettings::default()
    }
}

/// Run the adjustment on `s`, print and check accuracy and the outlier classification.
fn adjust_and_check(name: &str, s: &Scene, settings: &BaSettings) -> BaResult {
    let start_poses: Vec<Isometry3<f64>> = s.start.iter().map(|p| p.cam_from_world).collect();
    let (dt0, dr0, rms0) = errors(s, &start_poses, &s.start_points);
    let t0 = Instant::now();
    let r = bundle_adjust(&s.start, &s.start_points, &s.obs, &CAM, settings).unwrap();
    let elapsed = t0.elapsed();
    let (dt, dr, rms_all) = errors(s, &r.cam_from_world, &r.points_in_world);
    // A map keeps the points left with two or more inlier observations; a point whose
    // observations are mostly gross outliers cannot be recovered and is flagged instead.
    let mut inlier_views = vec![0usize; s.truth_points.len()];
    for (o, &inl) in s.obs.iter().zip(&r.inliers) {
        inlier_views[o.point] += usize::from(inl);
    }
    let kept_points: Vec<bool> = inlier_views.iter().map(|&n| n >= 2).collect();
    let n_dropped = kept_points.iter().filter(|&&k| !k).count();
    let rms = point_rms(s, &r.points_in_world, &kept_points);
    let n_out = s.is_outlier.iter().filter(|&&b| b).count();
    let flagged = s
        .is_outlier
        .iter()
        .zip(&r.inliers)
        .filter(|(&bad, &inl)| bad && !inl)
        .count();
    let kept = s
        .is_outlier
        .iter()
        .zip(&r.inliers)
        .filter(|(&bad, &inl)| !bad && inl)
        .count();
    let n_good = s.obs.len() - n_out;
    println!(
        "{name}: {} poses, {} points, {} observations in {:.1} ms; start {:.1} mm / {:.3} deg, \
         points RMS {:.1} mm -> max pose error {:.2} mm / {:.4} deg, points RMS {:.2} mm \
         ({:.2} mm over all, {n_dropped} points left with < 2 inliers); {flagged}/{n_out} \
         outliers flagged, {kept}/{n_good} inliers kept; cost {:.1} -> {:.1}",
        s.start.len(),
        s.start_points.len(),
        s.obs.len(),
        elapsed.as_secs_f64() * 1e3,
        dt0 * 1e3,
        dr0,
        rms0 * 1e3,
        dt * 1e3,
        dr,
        rms * 1e3,
        rms_all * 1e3,
        r.initial_cost,
        r.final_cost,
    );
    assert_eq!(r.cam_from_world.len(), s.start.len());
    assert_eq!(r.points_in_world.len(), s.start_points.len());
    assert_eq!(r.inliers.len(), s.obs.len());
    assert_eq!(r.n_inliers, r.inliers.iter().filter(|&&b| b).count());
    // The fixed poses do not move at all.
    for (p, e) in s.start.iter().zip(&r.cam_from_world) {
        if p.fixed {
            assert_eq!(p.cam_from_world, *e);
        }
    }
    assert!(dt < 0.01, "pose position error {dt} m");
    assert!(dr < 0.1, "pose rotation error {dr} deg");
    assert!(rms < 0.01, "point RMS error {rms} m");
    assert!(
        n_dropped * 100 <= s.truth_points.len(),
        "{n_dropped} points dropped"
    );
    assert!(
        flagged as f64 >= 0.95 * n_out as f64,
        "{flagged} of {n_out} outliers flagged"
    );
    // 0.5 px noise against sigma 1: true inliers fall far inside the 95 % gate.
    assert!(
        kept as f64 >= 0.98 * n_good as f64,
        "{kept} of {n_good} kept"
    );
    r
}

#[test]
fn adjustment_recovers_poses_and_points_with_depth() {
    let s = scene(&mut Rng(41), 10, 300, 0.5, 0.0, true);
    adjust_and_check("mono+stereo", &s, &settings());
}

#[test]
fn adjustment_recovers_poses_and_points_monocular() {
    // Two fixed poses fix the scale of a purely monocular problem.
    let s = scene(&mut Rng(42), 10, 300, 0.5, 0.0, false);
    adjust_and_check("mono", &s, &settings());
}

#[test]
fn gross_outliers_are_flagged_and_do_not_bias_the_result() {
    let s = scene(&mut Rng(43), 10, 300, 0.5, 0.1, true);
    let r = adjust_and_check("mono+stereo, 10% outliers", &s, &settings());
    assert!(r.n_inliers < s.obs.len());
    let s = scene(&mut Rng(44), 10, 300, 0.5, 0.1, false);
    adjust_and_check("mono, 10% outliers", &s, &settings());
}

#[test]
fn larger_problem_timing() {
    // Timing is printed, not asserted; the accuracy checks still apply.
    let s = scene(&mut Rng(45), 10, 1000, 0.5, 0.1, true);
    adjust_and_check("timing 10 poses / 1000 points", &s, &settings());
    let s = scene(&mut Rng(46), 30, 3000, 0.5, 0.1, true);
    adjust_and_check("timing 30 poses / 3000 points", &s, &settings());
}

fn bits(r: &BaResult) -> Vec<u64> {
    let mut out = Vec::new();
    for p in &r.cam_from_world {
        out.extend(p.rotation.coords.iter().map(|x| x.to_bits()));
        out.extend(p.translation.vector.iter().map(|x| x.to_bits()));
    }
    for p in &r.points_in_world {
        out.extend(p.coords.iter().map(|x| x.to_bits()));
    }
    out.push(r.initial_cost.to_bits());
    out.push(r.final_cost.to_bits());
    out
}

#[test]
fn deterministic_runs_are_bit_identical() {
    let s = scene(&mut Rng(47), 10, 300, 0.5, 0.1, true);
    let a = bundle_adjust(&s.start, &s.start_points, &s.obs, &CAM, &settings()).unwrap();
    let b = bundle_adjust(&s.start, &s.start_points, &s.obs, &CAM, &settings()).unwrap();
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(a.inliers, b.inliers);
    // The multi-threaded mode gives the same answer up to rounding.
    let c = bundle_adjust(
        &s.start,
        &s.start_points,
        &s.obs,
        &CAM,
        &BaSettings {
            deterministic: false,
            ..settings()
        },
    )
    .unwrap();
    let (dt, dr, _) = errors(&s, &c.cam_from_world, &c.points_in_world);
    assert!(dt < 0.01 && dr < 0.1, "{dt} m, {dr} deg");
}

#[test]
fn points_seen_only_by_fixed_poses_still_move() {
    let mut s = scene(&mut Rng(48), 6, 200, 0.5, 0.0, true);
    for (p, t) in s.start.iter_mut().zip(&s.truth_poses) {
        *p = BaPose {
            cam_from_world: *t,
            fixed: true,
        };
    }
    let r = bundle_adjust(&s.start, &s.start_points, &s.obs, &CAM, &settings()).unwrap();
    for (p, e) in s.start.iter().zip(&r.cam_from_world) {
        assert_eq!(p.cam_from_world, *e);
    }
    let (_, _, rms0) = errors(&s, &s.truth_poses, &s.start_points);
    let (_, _, rms) = errors(&s, &r.cam_from_world, &r.points_in_world);
    println!(
        "structure only: point RMS {:.1} mm -> {:.2} mm",
        rms0 * 1e3,
        rms * 1e3
    );
    assert!(rms < 0.005, "point RMS {rms} m");
    // A point no observation touches comes back unchanged.
    let mut points = s.start_points.clone();
    points.push(Point3::new(9.0, 9.0, 9.0));
    let r = bundle_adjust(&s.start, &points, &s.obs, &CAM, &settings()).unwrap();
    assert_eq!(r.points_in_world.last(), Some(&Point3::new(9.0, 9.0, 9.0)));
}

#[test]
fn single_round_and_points_behind_the_camera() {
    let s = scene(&mut Rng(49), 10, 300, 0.5, 0.0, true);
    let one = BaSettings {
        single_round: true,
        iterations_first: 15,
        ..settings()
    };
    let r = bundle_adjust(&s.start, &s.start_points, &s.obs, &CAM, &one).unwrap();
    let (dt, dr, rms) = errors(&s, &r.cam_from_world, &r.points_in_world);
    assert!(
        dt < 0.01 && dr < 0.1 && rms < 0.01,
        "{dt} m, {dr} deg, {rms} m"
    );
    // A point moved behind its cameras: its observations are outliers, not an error.
    let mut points = s.start_points.clone();
    points[0] = Point3::new(0.0, 0.0, -100.0);
    let r = bundle_adjust(&s.start, &points, &s.obs, &CAM, &settings()).unwrap();
    for (o, &inl) in s.obs.iter().zip(&r.inliers) {
        if o.point == 0 {
            assert!(!inl);
        }
    }
    let (dt, dr, _) = errors(&s, &r.cam_from_world, &r.points_in_world);
    assert!(dt < 0.01 && dr < 0.1, "{dt} m, {dr} deg");
}

#[test]
fn bad_inputs_are_errors() {
    let s = scene(&mut Rng(50), 4, 30, 0.5, 0.0, true);
    let msg = |r: Result<BaResult, SlamError>| r.unwrap_err().to_string();
    let run = |poses: &[BaPose], points: &[Point3<f64>], obs: &[BaObservation], st: &BaSettings| {
        msg(bundle_adjust(poses, points, obs, &CAM, st))
    };
    let st = settings();

    let mut obs = s.obs.clone();
    obs[2].pose = 4;
    let e = run(&s.start, &s.start_points, &obs, &st);
    assert!(e.contains("observation 2 refers to pose 4 of 4"), "{e}");
    let mut obs = s.obs.clone();
    obs[3].point = 30;
    let e = run(&s.start, &s.start_points, &obs, &st);
    assert!(e.contains("observation 3 refers to point 30 of 30"), "{e}");
    let mut obs = s.obs.clone();
    obs[5].sigma = 0.0;
    let e = run(&s.start, &s.start_points, &obs, &st);
    assert!(e.contains("observation 5 has sigma 0"), "{e}");
    let mut obs = s.obs.clone();
    obs[6].pixel[1] = f64::NAN;
    let e = run(&s.start, &s.start_points, &obs, &st);
    assert!(e.contains("observation 6 is not finite"), "{e}");
    let mut obs = s.obs.clone();
    obs[0].u_right = Some(f64::INFINITY);
    let e = run(&s.start, &s.start_points, &obs, &st);
    assert!(e.contains("observation 0 is not finite"), "{e}");
    let mut points = s.start_points.clone();
    points[7].y = f64::NAN;
    let e = run(&s.start, &points, &s.obs, &st);
    assert!(e.contains("point 7 is not finite"), "{e}");
    let mut poses = s.start.clone();
    poses[3].cam_from_world.translation.vector.x = f64::NAN;
    let e = run(&poses, &s.start_points, &s.obs, &st);
    assert!(e.contains("pose 3 is not finite"), "{e}");
    // Nothing to adjust: no observations (e.g. all poses fixed and no points).
    let fixed: Vec<BaPose> = s
        .start
        .iter()
        .map(|p| BaPose { fixed: true, ..*p })
        .collect();
    let e = run(&fixed, &[], &[], &st);
    assert!(e.contains("no observations"), "{e}");
    let e = run(&s.start, &s.start_points, &[], &st);
    assert!(e.contains("no observations"), "{e}");
    // Depth-backed observations need bf.
    let e = run(&s.start, &s.start_points, &s.obs, &BaSettings::default());
    assert!(e.contains("bf is not > 0"), "{e}");
    let e = run(
        &s.start,
        &s.start_points,
        &s.obs,
        &BaSettings {
            iterations_first: 0,
            ..st
        },
    );
    assert!(e.contains("iterations_first"), "{e}");
    let e = run(
        &s.start,
        &s.start_points,
        &s.obs,
        &BaSettings {
            chi2_mono: -1.0,
            ..st
        },
    );
    assert!(e.contains("chi-square"), "{e}");
    let cam = Pinhole { fy: -1.0, ..CAM };
    let e = msg(bundle_adjust(&s.start, &s.start_points, &s.obs, &cam, &st));
    assert!(e.contains("intrinsics"), "{e}");
}
