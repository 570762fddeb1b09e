//! End to end on a calibration set rendered by `rdh-synth` (the heated hollow chessboard seen
//! by the IR, RGB and thermal cameras of the paper's rig, with the true rig in `truth.yaml` and
//! the true corner pixels of every view): folders -> detection -> calibration -> files.
//!
//! The set's views are placed for the narrow thermal camera (board 0.75–1.25 m in front of it),
//! so in the IR and RGB images every board sits in the central fifth of the image. That pins
//! the extrinsics down well but not the IR and RGB intrinsics (OpenCV's own standard deviations
//! on such a set are several percent in focal length and 10–20 px in principal point), so the
//! issue's thresholds are asserted here on the extrinsics with the intrinsics given (the usual
//! workflow with per-camera intrinsic sessions), and the intrinsics estimated from the set are
//! checked against OpenCV's uncertainty instead.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use nalgebra::Point2;
use rdh_calib::pipeline::ViewState;
use rdh_calib::{
    calibrate, detect_views, match_by_name, write_outputs, CalibOptions, CameraSource,
    ThermalSettings,
};
use rdh_core::{Pose, Rig, ThermalPolarity};
use rdh_synth::{write_calibration_set, CalibrationConfig};

fn errors(got: &Pose, want: &Pose) -> (f64, f64) {
    (
        1000.0 * (got.translation.vector - want.translation.vector).norm(),
        got.rotation.angle_to(&want.rotation).to_degrees(),
    )
}

fn rms(a: &[Point2<f64>], b: &[[f64; 2]]) -> f64 {
    let s: f64 = a
        .iter()
        .zip(b)
        .map(|(p, q)| (p - Point2::new(q[0], q[1])).norm_squared())
        .sum();
    (s / a.len() as f64).sqrt()
}

#[test]
fn rendered_calibration_set_gives_the_true_extrinsics() {
    let dir = tempfile::tempdir().unwrap();
    // White-hot thermal: its grey pattern is inverted with respect to the visible one.
    let config = CalibrationConfig {
        views: 16,
        scale: 0.75,
        polarity: ThermalPolarity::WhiteHot,
        ..CalibrationConfig::default()
    };
    let truth_views = write_calibration_set(&config, dir.path(), false, &|_| {}).unwrap();
    let truth = Rig::read(&dir.path().join("truth.yaml")).unwrap();
    let truth_thermal = truth.thermal.unwrap();

    let set = match_by_name(&[
        CameraSource::new("ir", dir.path().join("ir")),
        CameraSource::new("rgb", dir.path().join("rgb")),
        CameraSource::new("thermal", dir.path().join("thermal")),
    ])
    .unwrap();
    assert_eq!(set.names.len(), 16);
    let options = CalibOptions::default();
    let mut observations = detect_views(&set, &options, &mut |_| {}).unwrap();

    // 1. Intrinsics estimated from the set.
    let cal = calibrate(&set.names, &observations, &options).unwrap();
    eprintln!("{}", cal.table());
    let true_cams = [truth.depth, truth.rgb, truth_thermal.camera];
    for (cam, t) in cal.cameras.iter().zip(&true_cams) {
        assert!(
            cam.used() >= 14,
            "{}: only {} views found",
            cam.name,
            cam.used()
        );
        assert!(cam.rms < 0.5, "{}: RMS {}", cam.name, cam.rms);
        let k = &cam.camera;
        let dev = [k.fx - t.fx, k.fy - t.fy, k.cx - t.cx, k.cy - t.cy];
        eprintln!(
            "{}: error fx fy cx cy {dev:.2?} px, OpenCV sd {:.2?}",
            cam.name, cam.std_dev
        );
        for (d, sd) in dev.iter().zip(&cam.std_dev) {
            assert!(
                d.abs() < 3.0 * sd,
                "{}: error {dev:?} vs sd {:?}",
                cam.name,
                cam.std_dev
            );
        }
    }
    // Every detected corner is where the renderer put it, and in every view the three cameras
    // number the corners the same way (the 180° ambiguity resolved on real renders).
    for (v, tv) in truth_views.iter().enumerate() {
        let mut reversed = None;
        for (c, cam) in cal.cameras.iter().enumerate() {
            let view = &cam.views[v];
            if view.state != ViewState::Used {
                continue;
            }
            let corners = view.corners.as_ref().unwrap();
            let t = [&tv.corners_ir, &tv.corners_rgb, &tv.corners_thermal][c];
            let straight = rms(corners, t);
            let flipped = rms(&cal.board.reversed(corners), t);
            assert!(
                straight.min(flipped) < 0.6,
                "{} view {v}: {straight} / {flipped} px",
                cam.name
            );
            let r = flipped < straight;
            if c == 0 {
                reversed = Some(r);
            } else if cal.cameras[0].views[v].state == ViewState::Used {
                assert_eq!(
                    Some(r),
                    reversed,
                    "{} view {v}: corner order differs from ir",
                    cam.name
                );
            }
        }
    }

    // 2. The thresholds on the extrinsics, intrinsics given.
    for (obs, t) in observations.iter_mut().zip(&true_cams) {
        obs.known = Some(*t);
    }
    let cal = calibrate(&set.names, &observations, &options).unwrap();
    for (pair, want) in cal
        .pairs
        .iter()
        .zip([truth.rgb_from_depth, truth_thermal.thermal_from_depth])
    {
        let (dt, dr) = errors(&pair.refined, &want);
        eprintln!(
            "{}: {dt:.2} mm, {dr:.3}°, RMS {:.3} px, {} of {} views",
            pair.name,
            pair.rms,
            pair.inlier.iter().filter(|k| **k).count(),
            pair.shared()
        );
        assert!(dt < 3.0, "{}: translation off by {dt} mm", pair.name);
        assert!(dr < 0.2, "{}: rotation off by {dr}°", pair.name);
        assert!(pair.rms < 0.5, "{}: RMS {}", pair.name, pair.rms);
    }

    // 3. The files: the rig file reads back, with the thermal settings given.
    let settings = ThermalSettings {
        polarity: ThermalPolarity::WhiteHot,
        ..Default::default()
    };
    let rig = cal
        .to_rig("ir", "rgb", Some(("thermal", settings)), 1000.0)
        .unwrap();
    let out = dir.path().join("out");
    let outputs = write_outputs(&cal, Some(&rig), &out).unwrap();
    let back = Rig::read(outputs.calibration.as_ref().unwrap()).unwrap();
    assert_eq!(back.depth, truth.depth);
    assert_eq!(back.thermal.unwrap().polarity, ThermalPolarity::WhiteHot);
    assert!(errors(&back.rgb_from_depth, &rig.rgb_from_depth).0 < 1e-9);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&outputs.report).unwrap()).unwrap();
    assert_eq!(report["cameras"].as_array().unwrap().len(), 3);
    assert!(outputs.worst_view.as_ref().unwrap().is_file());
}
