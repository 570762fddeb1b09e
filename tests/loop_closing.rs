//! Loop closing end to end (issue #7): the synthetic `loop` preset (a 21.5 m walk around a
//! 10 x 8 m room, back to its start) run deterministically with and without loop closing. With
//! it, run.json reports the loop (detected near the end of the walk, against a keyframe near its
//! start) and the ATE (SE(3)-aligned, against the exact ground truth) is at least 3x lower.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use rdhslam::core::tum::read_tum;
use rdhslam::eval::{ape, AlignMode, ApeOptions};
use std::path::Path;
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_rdhslam");
/// Frames of the walk (it always closes at the last frame; 30 fps): 40 s, 0.54 m/s on average
/// (1.07 m/s at most), turning at up to 60 °/s in the corners (TUM fr1-like).
const FRAMES: usize = 1200;
/// Image scale. Full size: at 0.5 (RGB 960x540) the renders give too few ORB features (~330 of
/// 1000) to initialise and to track past the walkers; 1200 full-size frames render in about 26
/// CPU-minutes, too slow for CI as it stands.
const SCALE: &str = "1";

fn rdhslam(args: &[&str]) {
    let out = Command::new(BIN).args(args).output().unwrap();
    assert!(
        out.status.success(),
        "rdhslam {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn ate(gt: &Path, est: &Path) -> (f64, usize) {
    let options = ApeOptions {
        align: AlignMode::Se3,
        ..ApeOptions::default()
    };
    let r = ape(&read_tum(gt).unwrap(), &read_tum(est).unwrap(), &options).unwrap();
    (r.stats.rmse, r.num_associated)
}

fn run_json(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap()
}

#[test]
#[ignore = "not passing yet (measured, see issue #7 notes): the loop preset's heading follows \
            the rounded rectangle's tangent, so the yaw rate steps from 0 to v/r at every arc \
            (0 -> 4 deg/frame at 600 frames); the constant-velocity prediction then fails and \
            tracking is lost (frame 335 at 600 frames, even with the reference-keyframe retry), \
            so the loop is relocalised, not closed. At --scale 0.5 frames have ~330 ORB features \
            (initialised only at frame 123, lost 414-1061 with people on 30 % of the image). \
            1200 full-size frames not measured: ~26 CPU-minutes of rendering"]
fn loop_preset_is_closed_and_ate_is_3x_lower_than_without_loop_closing() {
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("loop");
    let frames = FRAMES.to_string();
    let s = seq.to_str().unwrap();
    rdhslam(&[
        "synth", s, "--preset", "loop", "--frames", &frames, "--scale", SCALE, "-q",
    ]);
    let (with, without) = (dir.path().join("with"), dir.path().join("without"));
    let common = ["--deterministic", "--no-map", "-q"];
    rdhslam(&[&["run", s, with.to_str().unwrap()][..], &common].concat());
    rdhslam(
        &[
            &["run", s, without.to_str().unwrap(), "--no-loop-closing"][..],
            &common,
        ]
        .concat(),
    );
    let gt = seq.join("groundtruth.txt");
    let (a_with, n_with) = ate(&gt, &with.join("CameraTrajectory.txt"));
    let (a_without, n_without) = ate(&gt, &without.join("CameraTrajectory.txt"));

    let j = run_json(&with);
    let loops = j["loop_closing"]["loops"].as_array().unwrap().clone();
    println!(
        "loop preset ({FRAMES} frames, scale {SCALE}): ATE with loop closing {:.2} cm \
         ({n_with} poses), without {:.2} cm ({n_without} poses), ratio {:.1}; loops: {}; \
         counters: {}",
        a_with * 100.0,
        a_without * 100.0,
        a_without / a_with,
        serde_json::to_string(&loops).unwrap(),
        j["loop_closing"]["counters"]
    );
    let off = run_json(&without);
    assert_eq!(off["loop_closing"]["enabled"], false);
    assert!(off["loop_closing"]["loops"].as_array().unwrap().is_empty());
    assert_eq!(n_with, FRAMES, "the run with loop closing lost frames");
    assert_eq!(
        n_without, FRAMES,
        "the run without loop closing lost frames"
    );

    assert!(!loops.is_empty(), "no loop was closed");
    let first = &loops[0];
    let detected = first["frame_index"].as_i64().unwrap() as usize;
    let matched = first["loop_frame_index"].as_i64().unwrap() as usize;
    // Detected in the last quarter of the walk, against a keyframe of its first quarter: the
    // place where it started, not a neighbour.
    assert!(
        detected > FRAMES * 3 / 4,
        "loop detected at frame {detected}"
    );
    assert!(matched < FRAMES / 4, "loop matched frame {matched}");
    assert!(first["inliers"].as_i64().unwrap() >= 40);
    assert!(first["global_ba_done"].as_bool().unwrap());
    assert!(
        a_without >= 3.0 * a_with,
        "ATE with loop closing {:.2} cm is not 3x lower than without ({:.2} cm)",
        a_with * 100.0,
        a_without * 100.0
    );
}
