//! End to end on a calibration set rendered by `rdh-synth` (the heated hollow chessboard seen
//! by the IR, RGB and thermal cameras of the paper's rig, with the true rig in `truth.yaml` and
//! the true corner pixels of every view): folders -> detection -> calibration -> files, checked
//! against the stated thresholds with every parameter estimated from the images.
//!
//! The set has synchronous views (the board inside all three images; the narrow thermal camera
//! keeps them central in the wide IR and RGB images) and per-camera views (the board waved in
//! front of one camera alone, reaching its corners and edges, tilted 15–45°). Each camera's
//! intrinsics come from all its views; the extrinsics only from the synchronous ones.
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
fn rendered_calibration_set_gives_the_true_rig() {
    let dir = tempfile::tempdir().unwrap();
    // White-hot thermal: its grey pattern is inverted with respect to the visible one.
    let config = CalibrationConfig {
        views: 16,
        solo_views: [120, 30, 120],
        scale: 0.75,
        polarity: ThermalPolarity::WhiteHot,
        ..CalibrationConfig::default()
    };
    let start = std::time::Instant::now();
    let truth_views = write_calibration_set(&config, dir.path(), false, &|_| {}).unwrap();
    eprintln!("rendered in {:.1} s", start.elapsed().as_secs_f64());
    let truth = Rig::read(&dir.path().join("truth.yaml")).unwrap();
    let truth_thermal = truth.thermal.unwrap();

    let set = match_by_name(&[
        CameraSource::new("ir", dir.path().join("ir")),
        CameraSource::new("rgb", dir.path().join("rgb")),
        CameraSource::new("thermal", dir.path().join("thermal")),
    ])
    .unwrap();
    assert_eq!(set.names.len(), 16 + 120 + 30 + 120);
    let options = CalibOptions::default();
    let observations = detect_views(&set, &options, &mut |_| {}).unwrap();
    let cal = calibrate(&set.names, &observations, &options).unwrap();
    eprintln!(
        "detected and calibrated in {:.1} s\n{}",
        start.elapsed().as_secs_f64(),
        cal.table()
    );

    // 1. Intrinsics: focal lengths within 0.5%, principal points within 2 px, RMS under 0.5 px.
    let true_cams = [truth.depth, truth.rgb, truth_thermal.camera];
    for (c, (cam, t)) in cal.cameras.iter().zip(&true_cams).enumerate() {
        let k = &cam.camera;
        let (dfx, dfy) = (100.0 * (k.fx - t.fx) / t.fx, 100.0 * (k.fy - t.fy) / t.fy);
        let (dcx, dcy) = (k.cx - t.cx, k.cy - t.cy);
        eprintln!(
            "{}: {} views, fx {dfx:+.3}% fy {dfy:+.3}%, cx {dcx:+.2} cy {dcy:+.2} px \
             (OpenCV sd {:.2?}), k1 {:+.4} vs {:+.4}, k2 {:+.4} vs {:+.4}, RMS {:.3} px",
            cam.name,
            cam.used(),
            cam.std_dev,
            k.distortion.k1,
            t.distortion.k1,
            k.distortion.k2,
            t.distortion.k2,
            cam.rms
        );
        // Every view showing the camera the board is found.
        assert!(
            cam.used() >= 16 + config.solo_views[c] - 1,
            "{}: only {} views found",
            cam.name,
            cam.used()
        );
        assert!(
            dfx.abs() < 0.5 && dfy.abs() < 0.5,
            "{}: focal off by {dfx}% / {dfy}%",
            cam.name
        );
        assert!(
            dcx.abs() < 2.0 && dcy.abs() < 2.0,
            "{}: principal point off by {dcx} / {dcy} px",
            cam.name
        );
        assert!(cam.rms < 0.5, "{}: RMS {}", cam.name, cam.rms);
    }

    // Every detected corner is where the renderer put it, and in every synchronous view the
    // three cameras number the corners the same way (the 180° ambiguity resolved on renders).
    for tv in &truth_views {
        let v = set
            .names
            .iter()
            .position(|n| format!("{n}.png") == tv.name)
            .unwrap();
        let mut reversed = None;
        for (c, cam) in cal.cameras.iter().enumerate() {
            let view = &cam.views[v];
            let shown = tv.cameras.contains(&cam.name);
            assert_eq!(
                view.state == ViewState::Missing,
                !shown,
                "{} view {}",
                cam.name,
                tv.name
            );
            if view.state != ViewState::Used {
                continue;
            }
            let corners = view.corners.as_ref().unwrap();
            let t = [&tv.corners_ir, &tv.corners_rgb, &tv.corners_thermal][c];
            let straight = rms(corners, t);
            let flipped = rms(&cal.board.reversed(corners), t);
            assert!(
                straight.min(flipped) < 0.6,
                "{} view {}: {straight} / {flipped} px",
                cam.name,
                tv.name
            );
            let r = flipped < straight;
            if c == 0 {
                reversed = Some(r);
            } else if cal.cameras[0].views[v].state == ViewState::Used {
                assert_eq!(
                    Some(r),
                    reversed,
                    "{} view {}: corner order differs from ir",
                    cam.name,
                    tv.name
                );
            }
        }
    }

    // 2. Extrinsics from the synchronous views only: translation within 3 mm, rotation within
    // 0.2°, RMS under 0.5 px.
    for (pair, want) in cal
        .pairs
        .iter()
        .zip([truth.rgb_from_depth, truth_thermal.thermal_from_depth])
    {
        let (dt, dr) = errors(&pair.refined, &want);
        let (ct, cr) = errors(&pair.combined, &want);
        eprintln!(
            "{}: {dt:.2} mm, {dr:.3}° (eq. 7-8 {ct:.2} mm, {cr:.3}°), RMS {:.3} px, {} of {} views",
            pair.name,
            pair.rms,
            pair.inlier.iter().filter(|k| **k).count(),
            pair.shared()
        );
        assert!(
            pair.shared() <= 16,
            "{}: {} shared views",
            pair.name,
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
    let (a, b) = (back.depth, rig.depth);
    assert!(
        (a.fx - b.fx).abs() < 1e-6
            && (a.cx - b.cx).abs() < 1e-6
            && (a.width, a.height) == (b.width, b.height)
    );
    assert_eq!(back.thermal.unwrap().polarity, ThermalPolarity::WhiteHot);
    assert!(errors(&back.rgb_from_depth, &rig.rgb_from_depth).0 < 1e-9);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&outputs.report).unwrap()).unwrap();
    assert_eq!(report["cameras"].as_array().unwrap().len(), 3);
    assert!(outputs.worst_view.as_ref().unwrap().is_file());
}
