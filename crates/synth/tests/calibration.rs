//! Calibration sets: files, true corners, and the board's appearance in each modality.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::Point3;
use rdh_core::image::Image;
use rdh_core::sequence::{read_gray_png, read_rgb};
use rdh_core::{PinholeCamera, Pose, Rig};
use rdh_synth::{write_calibration_set, CalibrationConfig};

fn sample(img: &Image<u8>, cam: &PinholeCamera, cam_from_board: &Pose, x: f64, y: f64) -> f64 {
    let q = cam
        .project(&(cam_from_board * Point3::new(x, y, 0.0)))
        .unwrap();
    let px = img.pixel(q.x.round() as usize, q.y.round() as usize);
    px.iter().map(|v| *v as f64).sum::<f64>() / px.len() as f64
}

#[test]
fn calibration_set_shows_the_hollow_board_in_every_camera() {
    let dir = tempfile::tempdir().unwrap();
    let config = CalibrationConfig {
        views: 4,
        solo_views: [1, 1, 1],
        scale: 0.35,
        ..CalibrationConfig::default()
    };
    let views = write_calibration_set(&config, dir.path(), false, &|_| {}).unwrap();
    assert_eq!(views.len(), 4 + 3);
    // The per-camera views are written for their camera only.
    for (v, cam) in views[4..].iter().zip(["ir", "rgb", "thermal"]) {
        assert_eq!(v.cameras, [cam]);
        for sub in ["rgb", "ir", "thermal"] {
            assert_eq!(
                dir.path().join(sub).join(&v.name).is_file(),
                sub == cam,
                "{sub} {}",
                v.name
            );
        }
    }
    let rig = Rig::read(&dir.path().join("truth.yaml")).unwrap();
    let thermal = rig.thermal.unwrap();
    let b = config.board;
    let s = b.square;
    for v in &views[..4] {
        for sub in ["rgb", "ir", "thermal", "depth"] {
            assert!(dir.path().join(sub).join(&v.name).is_file());
        }
        assert_eq!(v.corners_rgb.len(), 18);
        let depth_from_board = Pose::from_parts(
            nalgebra::Translation3::from(nalgebra::Vector3::from(v.t_depth_from_board)),
            nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                v.q_depth_from_board[3],
                v.q_depth_from_board[0],
                v.q_depth_from_board[1],
                v.q_depth_from_board[2],
            )),
        );
        let rgb = read_rgb(&dir.path().join("rgb").join(&v.name)).unwrap();
        let ir = read_gray_png(&dir.path().join("ir").join(&v.name)).unwrap();
        let th = read_gray_png(&dir.path().join("thermal").join(&v.name)).unwrap();
        for (name, img, cam, cam_from_depth) in [
            ("rgb", &rgb, &rig.rgb, rig.rgb_from_depth),
            ("ir", &ir, &rig.depth, Pose::identity()),
            ("thermal", &th, &thermal.camera, thermal.thermal_from_depth),
        ] {
            let cam_from_board = cam_from_depth * depth_from_board;
            let (mut steel, mut hole) = (Vec::new(), Vec::new());
            for row in 0..b.squares_y {
                for col in 0..b.squares_x {
                    let x = (col as f64 - 0.5) * s;
                    let y = (row as f64 - 0.5) * s;
                    let g = sample(img, cam, &cam_from_board, x, y);
                    if b.is_hole(col, row) {
                        hole.push(g);
                    } else {
                        steel.push(g);
                    }
                }
            }
            let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
            let (st, ho) = (mean(&steel), mean(&hole));
            let min_steel = steel.iter().copied().fold(f64::INFINITY, f64::min);
            let max_hole = hole.iter().copied().fold(0.0, f64::max);
            // Every steel square differs from every hole square: the pattern is at the true pose.
            assert!(
                min_steel > max_hole + 30.0,
                "{name} {}: steel {steel:?} holes {hole:?}",
                v.name
            );
            if name == "thermal" {
                // Black-hot: the warm holes are dark; in temperature they are the hot squares.
                assert!(thermal.temperature_of(ho as u8) > thermal.temperature_of(st as u8) + 4.0);
            }
        }
        // True corners lie inside the images.
        for (c, cam) in [
            (&v.corners_rgb, &rig.rgb),
            (&v.corners_ir, &rig.depth),
            (&v.corners_thermal, &thermal.camera),
        ] {
            assert!(c.iter().all(|p| p[0] > 0.0
                && p[1] > 0.0
                && p[0] < cam.width as f64
                && p[1] < cam.height as f64));
        }
    }
    let text = std::fs::read_to_string(dir.path().join("truth.yaml")).unwrap();
    assert!(text.contains("board_poses: !!opencv-matrix"));
}

#[test]
fn calibration_views_differ_and_are_reproducible() {
    let config = CalibrationConfig {
        views: 40,
        scale: 0.1,
        ..CalibrationConfig::default()
    };
    let a = rdh_synth::CalibrationWorld::new(&config).unwrap();
    let b = rdh_synth::CalibrationWorld::new(&config).unwrap();
    assert_eq!(a.poses, b.poses);
    // Views spread in distance and tilt.
    let dist: Vec<f64> = a
        .poses
        .iter()
        .map(|p| p.translation.vector.norm())
        .collect();
    let spread = dist.iter().copied().fold(0.0, f64::max)
        - dist.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(spread > 0.3, "distance spread {spread}");
    let tilts: Vec<f64> = a
        .poses
        .iter()
        .map(|p| (p.rotation * nalgebra::Vector3::z()).z.acos())
        .collect();
    assert!(tilts.iter().copied().fold(0.0, f64::max) > 0.4);
}
