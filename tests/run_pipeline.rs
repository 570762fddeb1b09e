//! End-to-end runs of `rdhslam run` (registration, thermal mask, tracking, local mapping) on
//! synthetic sequences rendered by `rdhslam synth` (exact ground truth) and on the real 7-Scenes
//! frames, evaluated with SE(3)-aligned ATE.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{ate, rdhslam, rendered, run_json, run_with_settings, BIN};
use rdhslam::core::real_data::require_shared_data_dir;
use rdhslam::core::{Distortion, PinholeCamera, Pose, Rig};
use std::path::{Path, PathBuf};
use std::process::Command;

const FRAMES: usize = 100;

/// ATE of deterministic runs of `seq` with the thermal mask and without (`--no-map`):
/// (masked RMSE, masked poses, unmasked RMSE, unmasked poses, the masked run's folder).
fn masked_and_plain_ate(seq: &Path, dir: &Path) -> (f64, usize, f64, usize, PathBuf) {
    let (masked, plain) = (dir.join("masked"), dir.join("plain"));
    let s = seq.to_str().unwrap();
    let common = ["--deterministic", "--no-map", "-q"];
    rdhslam(&[&["run", s, masked.to_str().unwrap()][..], &common].concat());
    let p = plain.to_str().unwrap();
    rdhslam(&[&["run", s, p, "--no-thermal-mask"][..], &common].concat());
    let (m, nm) = ate(seq, &masked);
    let (u, nu) = ate(seq, &plain);
    (m, nm, u, nu, masked)
}

/// Mean share of the depth frame the run's mask called person.
fn person_share(out: &Path) -> f64 {
    let frames = run_json(out)["per_frame"].as_array().unwrap().clone();
    frames
        .iter()
        .map(|f| f["person_share"].as_f64().unwrap())
        .sum::<f64>()
        / frames.len() as f64
}

#[test]
fn static_preset_is_tracked_within_1_5_cm_and_repeatable() {
    let dir = tempfile::tempdir().unwrap();
    let seq = rendered("static", FRAMES, &[]);
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    rdhslam(&[
        "run",
        seq.to_str().unwrap(),
        a.to_str().unwrap(),
        "--deterministic",
        "-q",
    ]);
    let (rmse, n) = ate(&seq, &a);
    let j = run_json(&a);
    println!(
        "static: ATE RMSE {:.2} cm over {n} frames, {} keyframes, tracking median {:.1} ms",
        rmse * 100.0,
        j["keyframes_in_map"],
        j["timing"]["tracking"]["median_ms"].as_f64().unwrap()
    );
    assert_eq!(n, 100, "every frame tracked");
    assert!(rmse <= 0.015, "ATE RMSE {rmse} m");
    assert_eq!(j["states"]["lost"], 0);
    // The second run reads every frame before tracking and gives OpenCV's pool one thread
    // (the ORB levels then run one after another): neither may change the result.
    let out = Command::new(BIN)
        .args([
            "run",
            seq.to_str().unwrap(),
            b.to_str().unwrap(),
            "--deterministic",
            "--preload",
            "-q",
        ])
        .env("OPENCV_FOR_THREADS_NUM", "1")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let ta = std::fs::read_to_string(a.join("CameraTrajectory.txt")).unwrap();
    let tb = std::fs::read_to_string(b.join("CameraTrajectory.txt")).unwrap();
    assert_eq!(
        ta, tb,
        "two deterministic runs differ (the second preloaded, one thread)"
    );
    let (ma, mb) = (
        std::fs::read(a.join("map.ply")).unwrap(),
        std::fs::read(b.join("map.ply")).unwrap(),
    );
    assert!(ma.len() > 1000);
    assert!(ma == mb, "two deterministic runs give different maps");
}

/// Where nobody walks the geometric check should cost little: the points outside the narrow
/// thermal view that agree with the verified points' pose refine it (without them the pose rests
/// on the thermal view's centre alone: 0.54 against 0.33 cm unmasked on this render), from the
/// map's first frames on while the thermal camera has seen nobody (with the chi-square bound
/// there too: 0.42 cm; without it 0.29).
#[test]
fn static_preset_geometric_check_costs_at_most_a_tenth_more_ate_than_no_mask() {
    let dir = tempfile::tempdir().unwrap();
    let seq = rendered("static", FRAMES, &[]);
    let (masked, nm, plain, np, _) = masked_and_plain_ate(&seq, dir.path());
    println!(
        "static: masked {:.2} cm ({nm} poses), unmasked {:.2} cm ({np} poses)",
        masked * 100.0,
        plain * 100.0
    );
    assert_eq!((nm, np), (FRAMES, FRAMES), "every frame tracked");
    assert!(
        masked <= 1.1 * plain,
        "masked {masked} m against {plain} m unmasked"
    );
}

/// Renders `preset` (100 frames) with `rig`, runs it with and without the thermal mask and
/// asserts the walking criterion: every frame tracked, masked ATE ≤ 2.5 cm and at least
/// 5x lower than without the mask.
fn assert_walking_preset(preset: &str, rig: &str) {
    let dir = tempfile::tempdir().unwrap();
    let seq = rendered(preset, FRAMES, &["--rig", rig]);
    let (m, nm, p, np, masked) = masked_and_plain_ate(&seq, dir.path());
    println!(
        "{preset} ({rig} rig): masked ATE {:.2} cm ({nm} frames, mask person share {:.1}%), \
         unmasked {:.2} cm ({np} frames), ratio {:.1}",
        m * 100.0,
        person_share(&masked) * 100.0,
        p * 100.0,
        p / m
    );
    assert_eq!(nm, 100, "masked run tracked only {nm} of 100 frames");
    assert!(m <= 0.025, "masked ATE RMSE {m} m");
    assert!(p >= 5.0 * m, "unmasked {p} m is not 5x the masked {m} m");
    // The feature strip: four 512x424 frames with captions and a legend; the rejected
    // features on people (red crosses) only where there is a mask.
    let (masked_red, plain_red) = (
        strip_pixels_on_people(&masked),
        strip_pixels_on_people(&dir.path().join("plain")),
    );
    println!("feature strips: {masked_red} red pixels masked, {plain_red} unmasked");
    assert!(
        masked_red >= 200,
        "{masked_red} red pixels in the masked strip"
    );
    assert_eq!(plain_red, 0);
}

/// Pixels of a run's features.png in the colour of rejected features on people, after checking
/// the strip's size.
fn strip_pixels_on_people(out: &Path) -> usize {
    let strip = rdhslam::core::sequence::read_rgb(&out.join("features.png")).unwrap();
    assert_eq!((strip.width, strip.height), (4 * 512, 30 + 424 + 34));
    strip
        .data
        .chunks_exact(3)
        .filter(|p| p == &[240, 30, 30])
        .count()
}

// The walkers pass 0.9-1.7 m from the camera and spend long stretches near the image edges,
// outside the paper rig's narrow thermal view (26 x 20 degrees), where the mask can only say
// "unknown". The wide-thermal rig sees them; the paper rig relies on the geometric check.

#[test]
fn walking_xyz_thermal_mask_within_2_5_cm_and_5x_better_than_without() {
    assert_walking_preset("walking_xyz", "wide_thermal");
}

#[test]
fn walking_halfsphere_thermal_mask_within_2_5_cm_and_5x_better_than_without() {
    assert_walking_preset("walking_halfsphere", "wide_thermal");
}

/// The paper rig's thermal camera sees only the centre of the depth frame. With the default
/// `Mask.unknown: geometric_check` the walkers outside it steer nothing until verified; the
/// same run with `static` (every unknown pixel trusted) must be clearly worse.
#[test]
fn walking_xyz_paper_rig_geometric_check_within_2_5_cm_and_better_than_trusting_unknown_pixels() {
    let dir = tempfile::tempdir().unwrap();
    let seq = rendered("walking_xyz", FRAMES, &["--rig", "paper"]);
    let (m, nm, u, nu, masked) = masked_and_plain_ate(&seq, dir.path());
    let trusted = dir.path().join("trusted");
    let s = rdhslam::pipeline::settings::RunSettings {
        unknown: rdhslam::mask::UnknownPolicy::Static,
        ..Default::default()
    };
    run_with_settings(&seq, &trusted, &s);
    let (t, _) = ate(&seq, &trusted);
    let frames = run_json(&masked)["per_frame"].as_array().unwrap().clone();
    let verified: i64 = frames
        .iter()
        .map(|f| f["slam"]["n_points_verified"].as_i64().unwrap())
        .sum();
    println!(
        "walking_xyz (paper rig): geometric check {:.2} cm ({nm} frames, {verified} points \
         verified), unknown pixels trusted {:.2} cm, no mask {:.2} cm ({nu} frames)",
        m * 100.0,
        t * 100.0,
        u * 100.0
    );
    assert_eq!(nm, 100, "masked run tracked only {nm} of 100 frames");
    assert!(m <= 0.025, "masked ATE RMSE {m} m");
    assert!(u >= 5.0 * m, "unmasked {u} m is not 5x the masked {m} m");
    assert!(
        t >= 2.0 * m,
        "trusting unknown pixels ({t} m) is not 2x worse than {m} m"
    );
    assert!(verified > 100, "only {verified} points verified");
}

/// In the deterministic mode local mapping takes a keyframe two frames after it was made, so
/// ORB-SLAM2's "local mapping is idle" condition can hold a keyframe back as it does in the
/// threaded mode; processing each keyframe at once (delay 0) never looks busy, and among
/// walkers under the geometric check nearly every frame became a keyframe.
#[test]
fn deterministic_mapping_delay_cuts_keyframes_among_walkers_without_losing_accuracy() {
    let dir = tempfile::tempdir().unwrap();
    let seq = rendered("walking_xyz", FRAMES, &["--rig", "paper"]);
    let run = |delay: i32| {
        let out = dir.path().join(format!("delay{delay}"));
        let s = rdhslam::pipeline::settings::RunSettings {
            mapping_delay_frames: delay,
            ..Default::default()
        };
        run_with_settings(&seq, &out, &s);
        let (ate_m, tracked) = ate(&seq, &out);
        let made = run_json(&out)["keyframes_created"].as_i64().unwrap();
        (ate_m, tracked, made)
    };
    let default = rdhslam::pipeline::settings::RunSettings::default().mapping_delay_frames;
    assert_eq!(default, 2);
    let (at_once, n0, made0) = run(0);
    let (delayed, n2, made2) = run(default);
    println!(
        "walking_xyz (paper rig), {FRAMES} frames: mapping at once {made0} keyframes, \
         {:.2} cm; two frames later {made2} keyframes, {:.2} cm",
        at_once * 100.0,
        delayed * 100.0
    );
    assert_eq!((n0, n2), (FRAMES, FRAMES));
    assert!(
        (made2 as f64) <= 0.85 * made0 as f64,
        "delayed mapping made {made2} keyframes, at once {made0}"
    );
    assert!(delayed <= 0.025, "delayed mapping ATE {delayed} m");
    assert!(
        delayed <= 1.3 * at_once + 0.002,
        "delayed mapping ATE {delayed} m against {at_once} m at once"
    );
}

/// The local bundle adjustment moves at most `LocalMapping.windowKeyframes` keyframes and holds
/// at most `LocalMapping.fixedKeyframes` fixed, so its cost follows the bounds and not the map;
/// in this small room the unbounded window spans most of the map.
#[test]
fn local_bundle_adjustment_stays_within_its_bounds_without_losing_accuracy() {
    let dir = tempfile::tempdir().unwrap();
    let seq = rendered("walking_xyz", FRAMES, &["--rig", "paper"]);
    const BOUND: i32 = 8;
    let run = |bound: i32| {
        let out = dir.path().join(format!("bound{bound}"));
        let s = rdhslam::pipeline::settings::RunSettings {
            ba_window_keyframes: bound,
            ba_fixed_keyframes: bound,
            ..Default::default()
        };
        run_with_settings(&seq, &out, &s);
        let (ate_m, tracked) = ate(&seq, &out);
        let ba = run_json(&out)["local_ba"].clone();
        let max = |key: &str| ba[key]["max"].as_f64().unwrap();
        (
            ate_m,
            tracked,
            max("window"),
            max("fixed"),
            max("observations"),
        )
    };
    let defaults = rdhslam::pipeline::settings::RunSettings::default();
    assert_eq!(
        (defaults.ba_window_keyframes, defaults.ba_fixed_keyframes),
        (20, 20)
    );
    let (free, n_free, window_free, fixed_free, obs_free) = run(0);
    let (bounded, n_bounded, window, fixed, obs) = run(BOUND);
    println!(
        "walking_xyz (paper rig), {FRAMES} frames: unbounded window max {window_free}, fixed max \
         {fixed_free}, observations max {obs_free}, ATE {:.2} cm; bounded to {BOUND} + {BOUND}: \
         window max {window}, fixed max {fixed}, observations max {obs}, ATE {:.2} cm",
        free * 100.0,
        bounded * 100.0
    );
    assert_eq!((n_free, n_bounded), (FRAMES, FRAMES));
    assert!(
        window_free > f64::from(BOUND),
        "the unbounded window ({window_free}) never exceeded the bound: the test shows nothing"
    );
    assert!(window <= f64::from(BOUND), "window of {window} keyframes");
    assert!(fixed <= f64::from(BOUND), "{fixed} fixed keyframes");
    assert!(
        obs < obs_free,
        "observations {obs} against {obs_free} unbounded"
    );
    assert!(bounded <= 0.025, "bounded ATE {bounded} m");
    assert!(
        bounded <= 1.3 * free + 0.002,
        "bounded ATE {bounded} m against {free} m unbounded"
    );
}

#[test]
fn crowded_people_near_the_camera_thermal_mask_within_2_5_cm_and_5x_better_than_without() {
    // Four people walking 1-2 m in front of the camera cover about a third of the frame; the
    // wide-thermal rig sees all of them (the paper's narrow thermal view sees only the centre).
    let dir = tempfile::tempdir().unwrap();
    let seq = rendered("crowded", 90, &["--rig", "wide_thermal"]);
    let (m, nm, u, nu, masked) = masked_and_plain_ate(&seq, dir.path());
    println!(
        "crowded (wide thermal): masked ATE {:.2} cm ({nm}/90 tracked, person share {:.1}%), \
         unmasked {:.2} cm ({nu}/90 tracked), ratio {:.1}",
        m * 100.0,
        person_share(&masked) * 100.0,
        u * 100.0,
        u / m
    );
    assert!(nm >= 85, "masked run tracked only {nm} of 90 frames");
    assert!(m <= 0.025, "masked ATE RMSE {m} m");
    assert!(u >= 5.0 * m, "unmasked {u} m is not 5x the masked {m} m");
}

#[test]
#[ignore = "needs real data in ../shared/data or $RDH_DATA_DIR"]
fn seven_scenes_through_the_cli_tracks_all_frames_within_3_cm() {
    let root = require_shared_data_dir().join("7scenes-50");
    let dir = tempfile::tempdir().unwrap();
    // 7-Scenes' depth is registered to colour: one pinhole camera, no distortion, no thermal.
    let cam = PinholeCamera::new(
        640,
        480,
        [585.0, 585.0, 320.0, 240.0],
        Distortion::default(),
    );
    let rig = Rig {
        depth: cam,
        depth_factor: 1000.0,
        rgb: cam,
        rgb_from_depth: Pose::identity(),
        thermal: None,
    };
    // The shipped calibration for 7-Scenes says the same.
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/7scenes_calibration.yaml");
    assert_eq!(Rig::read(&shipped).unwrap(), rig);
    let calib = dir.path().join("calibration.yaml");
    rig.write(&calib).unwrap();
    let out = dir.path().join("run");
    let args = [
        "run",
        root.to_str().unwrap(),
        out.to_str().unwrap(),
        "--calibration",
        calib.to_str().unwrap(),
    ];
    // Without --deterministic local mapping runs in its own thread. Without thermal the
    // thermal mask is impossible, and the error says what to do.
    let refused = Command::new(BIN).args(args).output().unwrap();
    assert!(!refused.status.success());
    let e = String::from_utf8_lossy(&refused.stderr);
    assert!(
        e.contains("no thermal camera") && e.contains("--no-thermal-mask"),
        "{e}"
    );
    rdhslam(&[&args[..], &["--no-thermal-mask", "-q"]].concat());
    // The dense map of a real run: written and non-empty.
    assert!(std::fs::metadata(out.join("map.ply")).unwrap().len() > 1000);
    let (rmse, n) = ate(&root, &out);
    println!(
        "7-Scenes via CLI: ATE RMSE {:.2} cm over {n} frames",
        rmse * 100.0
    );
    assert_eq!(n, 50);
    assert!(rmse <= 0.03, "ATE RMSE {rmse} m");
    assert!(out.join("KeyFrameTrajectory.txt").exists());
}

#[test]
fn missing_sequence_and_bad_settings_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope");
    let out = Command::new(BIN)
        .args([
            "run",
            missing.to_str().unwrap(),
            dir.path().join("o").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("nope") && e.contains("calibration.yaml"), "{e}");
    let settings = dir.path().join("settings.yaml");
    std::fs::write(&settings, "%YAML:1.0\nThDepth: 40\n").unwrap();
    let out = Command::new(BIN)
        .args([
            "run",
            missing.to_str().unwrap(),
            dir.path().join("o").to_str().unwrap(),
            "--settings",
            settings.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("settings.yaml") && e.contains("missing key"),
        "{e}"
    );
}
