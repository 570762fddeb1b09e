//! Frame-to-frame RGB-D visual odometry through the cxx bridge: two synthetic textured walls
//! seen by a translating camera (exact ground truth), the error paths, and the real 7-Scenes 50
//! frames evaluated with SE(3)-aligned ATE against their ground truth.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;
use common::{to_gray, Rng};
use rdhslam::core::real_data::require_shared_data_dir;
use rdhslam::core::tum::{read_tum, write_tum};
use rdhslam::core::{Sequence, SequenceOptions, StampedPose, Trajectory};
use rdhslam::eval::{ape, AlignMode, ApeOptions};
use rdhslam::slam::{OdometrySettings, OrbSettings, Pinhole, RgbdOdometry};
use std::time::Instant;

const CAM: Pinhole = Pinhole {
    fx: 585.0,
    fy: 585.0,
    cx: 320.0,
    cy: 240.0,
};
const W: usize = 640;
const H: usize = 480;

/// A `w` x `h` texture of random rectangles with +-4 grey noise.
fn texture(w: usize, h: usize, seed: u64) -> Vec<u8> {
    let mut rng = Rng(seed);
    let mut img = vec![128u8; w * h];
    for _ in 0..(w * h / 340) {
        let (rw, rh) = (4 + rng.below(76), 4 + rng.below(76));
        let (x0, y0) = (rng.below(w), rng.below(h));
        let v = rng.below(256) as u8;
        for y in y0..(y0 + rh).min(h) {
            for x in x0..(x0 + rw).min(w) {
                img[y * w + x] = v;
            }
        }
    }
    for p in &mut img {
        *p = (*p as i32 + rng.below(9) as i32 - 4).clamp(0, 255) as u8;
    }
    img
}

#[test]
fn translating_past_two_textured_walls_follows_the_true_motion() {
    // Two fronto-parallel walls: a near one (1.5 m) covering world x < 0 and a far one (3 m)
    // behind it. The camera slides along x and y by 2 * 1.5 / fx metres per frame, so the near
    // wall's texture moves 2 px per frame and the far wall's 1 px: every frame is rendered
    // exactly from two textures, depth included.
    let (z_near, z_far) = (1.5f64, 3.0f64);
    let step_m = 2.0 * z_near / CAM.fx;
    let frames = 15usize;
    let (tw, th) = (W + 2 * frames + 4, H + 2 * frames + 4);
    let near = texture(tw, th, 31);
    let far = texture(tw, th, 32);
    let mut vo =
        RgbdOdometry::new(&CAM, &OrbSettings::default(), &OdometrySettings::default()).unwrap();
    let mut worst: f64 = 0.0;
    for k in 0..frames {
        let t = k as f64 * step_m;
        // Image column of the near wall's edge (world x = 0) in frame k.
        let edge = CAM.fx * (0.0 - t) / z_near + CAM.cx;
        let mut gray = vec![0u8; W * H];
        let mut depth = vec![0f32; W * H];
        for y in 0..H {
            for x in 0..W {
                let (tex, shift, z) = if (x as f64) < edge {
                    (&near, 2 * k, z_near)
                } else {
                    (&far, k, z_far)
                };
                gray[y * W + x] = tex[(y + shift) * tw + x + shift];
                depth[y * W + x] = z as f32;
            }
        }
        let step = vo.track(&gray, &depth, W, H, None).unwrap();
        assert!(step.tracked, "frame {k}: {step:?}");
        assert_eq!(step.initialised, k == 0);
        let want = nalgebra::Vector3::new(t, t, 0.0);
        let err = (step.world_from_cam.translation.vector - want).norm();
        let rot = step.world_from_cam.rotation.angle().to_degrees();
        worst = worst.max(err);
        if k > 0 {
            assert!(step.n_inliers >= 200, "frame {k}: {step:?}");
        }
        assert!(
            err < 0.005 && rot < 0.2,
            "frame {k}: {err} m, {rot} deg, {step:?}"
        );
    }
    println!(
        "synthetic walls: worst position error {:.2} mm over {frames} frames ({:.1} cm path)",
        worst * 1e3,
        (frames - 1) as f64 * step_m * 2f64.sqrt() * 100.0
    );
}

#[test]
fn wrong_sizes_and_bad_settings_are_errors() {
    let mut vo =
        RgbdOdometry::new(&CAM, &OrbSettings::default(), &OdometrySettings::default()).unwrap();
    let gray = vec![0u8; 64 * 48];
    let e = vo
        .track(&gray, &[1.0; 10], 64, 48, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("depth buffer holds 10 values"), "{e}");
    let e = vo
        .track(&gray, &vec![1.0; 64 * 48], 64, 48, Some(&[0u8; 3]))
        .unwrap_err()
        .to_string();
    assert!(e.contains("mask buffer holds 3 values"), "{e}");
    // Nothing to see: not tracked, not an error.
    let step = vo.track(&gray, &vec![1.0; 64 * 48], 64, 48, None).unwrap();
    assert!(!step.tracked && step.n_features == 0);
    let bad = OdometrySettings {
        min_inliers: 2,
        ..OdometrySettings::default()
    };
    let e = RgbdOdometry::new(&CAM, &OrbSettings::default(), &bad).unwrap_err();
    assert!(e.to_string().contains("min_inliers"), "{e}");
}

#[test]
#[ignore = "needs real data in ../shared/data or $RDH_DATA_DIR"]
fn seven_scenes_50_frames_odometry_ate() {
    let root = require_shared_data_dir().join("7scenes-50");
    let seq = Sequence::open(&root, &SequenceOptions::default()).unwrap();
    let mut vo =
        RgbdOdometry::new(&CAM, &OrbSettings::default(), &OdometrySettings::default()).unwrap();
    let mut poses = Vec::new();
    let mut times = Vec::new();
    let mut inliers = Vec::new();
    for i in 0..seq.len() {
        let frame = seq.load(i).unwrap();
        let gray = to_gray(&frame.rgb.data);
        let depth: Vec<f32> = frame
            .depth
            .data
            .iter()
            .map(|&d| d as f32 / 1000.0)
            .collect();
        let t = Instant::now();
        let step = vo
            .track(&gray, &depth, frame.rgb.width, frame.rgb.height, None)
            .unwrap();
        times.push(t.elapsed().as_secs_f64() * 1e3);
        assert!(step.tracked, "frame {i} lost: {step:?}");
        inliers.push(step.n_inliers);
        poses.push(StampedPose {
            timestamp: frame.timestamp,
            world_from_cam: step.world_from_cam,
        });
    }
    let estimate = Trajectory::new(poses);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("CameraTrajectory.txt");
    write_tum(&path, &estimate).unwrap();
    let estimate = read_tum(&path).unwrap();
    let reference = read_tum(&root.join("groundtruth.txt")).unwrap();
    let options = ApeOptions {
        align: AlignMode::Se3,
        ..ApeOptions::default()
    };
    let result = ape(&reference, &estimate, &options).unwrap();
    times.sort_by(f64::total_cmp);
    inliers.sort_unstable();
    println!(
        "7-Scenes 50: {} poses, ATE RMSE {:.2} cm, max {:.2} cm (path {:.2} m); \
         median inliers {}, min {}; per-frame time median {:.1} ms",
        result.num_associated,
        result.stats.rmse * 100.0,
        result.stats.max * 100.0,
        reference.path_length(),
        inliers[inliers.len() / 2],
        inliers[1],
        times[times.len() / 2]
    );
    assert_eq!(result.num_associated, 50);
    // Measured: 2.18 cm RMSE, 4.00 cm max (frame-to-frame drift; no map or keyframes yet).
    assert!(result.stats.rmse < 0.03, "ATE RMSE {} m", result.stats.rmse);
    assert!(result.stats.max < 0.06, "ATE max {} m", result.stats.max);
}
