//! Loop closing end to end: the synthetic `loop` preset walks a 21.5 m loop around a
//! room and on past its start into a second lap; `rdhslam run` must detect the revisit, close
//! the loop (run.json says when) and end within 4.5 cm ATE over the 21.5 m walk, at least 1.5x
//! lower than the same run with `--no-loop-closing`. (How much lower depends on how far the
//! odometry drifts without the loop: 28 cm when every frame's keyframe decision saw local
//! mapping idle, 7 cm with the deterministic schedule's mapping delay; with loop closing 3.5 and
//! 3.3 cm.)
//!
//! The walk is rendered at 0.75 scale (depth 384x318): at full scale the render costs ~770
//! CPU-s, at 0.5 scale tracking is lost in the first corner (frames 120-470).
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use common::{ate, rdhslam_concurrently, rendered, run_json};

/// Frames of the rendered walk (30 fps).
const FRAMES: usize = 600;
/// Image scale of the render.
const SCALE: &str = "0.75";

#[test]
#[ignore = "renders 600 frames of the loop preset (270 CPU-s) and runs them twice: ~5 min"]
fn loop_preset_loop_is_closed_within_4_5_cm_and_1_5x_lower_than_without_loop_closing() {
    let dir = tempfile::tempdir().unwrap();
    let seq = rendered("loop", FRAMES, &["--scale", SCALE]);
    let s = seq.to_str().unwrap();
    let (with, without) = (dir.path().join("with"), dir.path().join("without"));
    let common = ["--deterministic", "--no-map", "-q"];
    rdhslam_concurrently(&[
        &[&["run", s, with.to_str().unwrap()][..], &common].concat(),
        &[
            &["run", s, without.to_str().unwrap(), "--no-loop-closing"][..],
            &common,
        ]
        .concat(),
    ]);
    let j = run_json(&with);
    let lc = &j["loop_closing"];
    println!("loop closing counters: {}", lc["counters"]);
    let loops = lc["loops"].as_array().unwrap();
    for l in loops {
        println!(
            "loop closed at frame {} (keyframe {}) with the keyframe of frame {} (keyframe {}): \
             {} BoW matches, {} RANSAC inliers, {} inliers, corrected by {:.3} m / {:.2} deg, \
             {} points fused, global BA done: {}",
            l["frame_index"],
            l["keyframe"],
            l["loop_frame_index"],
            l["loop_keyframe"],
            l["bow_matches"],
            l["ransac_inliers"],
            l["inliers"],
            l["correction_m"].as_f64().unwrap(),
            l["correction_deg"].as_f64().unwrap(),
            l["points_fused"],
            l["global_ba_done"],
        );
    }
    let (a, na) = ate(&seq, &with);
    let (b, nb) = ate(&seq, &without);
    println!(
        "loop preset ({FRAMES} frames, scale {SCALE}): ATE RMSE {:.2} cm with loop closing ({na} poses), \
         {:.2} cm without ({nb} poses), ratio {:.2}",
        a * 100.0,
        b * 100.0,
        b / a
    );
    assert_eq!(j["states"]["lost"], 0, "frames lost with loop closing");
    assert_eq!(
        run_json(&without)["states"]["lost"],
        0,
        "frames lost without"
    );
    assert_eq!((na, nb), (FRAMES, FRAMES), "every frame tracked");
    assert!(!loops.is_empty(), "no loop closed: {}", lc["counters"]);
    assert_eq!(
        lc["counters"]["loops_closed"].as_u64().unwrap() as usize,
        loops.len()
    );
    // The loop is closed on the return: the detecting keyframe is late in the walk, the matched
    // one early.
    let l = &loops[0];
    let (at, to) = (
        l["frame_index"].as_u64().unwrap() as usize,
        l["loop_frame_index"].as_u64().unwrap() as usize,
    );
    assert!(
        at > FRAMES / 2 && to < FRAMES / 4,
        "loop from frame {at} to {to}"
    );
    assert!(a <= 0.045, "ATE {a} m with loop closing");
    assert!(a * 1.5 <= b, "ATE {a} m with loop closing, {b} m without");
}

/// Seed 3 of the same walk: at frames 128-144 a person fills much of the view, the mask removes
/// them and 26-60 verified points remain matched (beside 80-190 points outside the thermal view
/// that agree with the pose but are not verified yet). Those frames must stay tracked, so the
/// loop is closed as without the mask, at no more than the unmasked run's ATE + 10 %
/// (measured 1.9 cm masked, 3.9 cm unmasked).
#[test]
#[ignore = "renders 600 frames of the loop preset with another seed (270 CPU-s) and runs them twice: ~4 min"]
fn a_person_filling_the_view_loses_no_frame_and_the_loop_still_closes() {
    let dir = tempfile::tempdir().unwrap();
    let seq = rendered("loop", FRAMES, &["--scale", SCALE, "--seed", "3"]);
    let s = seq.to_str().unwrap();
    let (masked, unmasked) = (dir.path().join("masked"), dir.path().join("unmasked"));
    let common = ["--deterministic", "--no-map", "-q"];
    rdhslam_concurrently(&[
        &[&["run", s, masked.to_str().unwrap()][..], &common].concat(),
        &[
            &["run", s, unmasked.to_str().unwrap(), "--no-thermal-mask"][..],
            &common,
        ]
        .concat(),
    ]);
    let j = run_json(&masked);
    let (a, na) = ate(&seq, &masked);
    let (b, nb) = ate(&seq, &unmasked);
    println!(
        "loop preset seed 3: ATE {:.2} cm masked ({na} poses), {:.2} cm unmasked ({nb} poses); \
         loops {}",
        a * 100.0,
        b * 100.0,
        j["loop_closing"]["counters"]
    );
    assert_eq!(j["states"]["lost"], 0, "frames lost with the mask");
    assert_eq!(na, FRAMES);
    assert!(
        !j["loop_closing"]["loops"].as_array().unwrap().is_empty(),
        "no loop closed with the mask"
    );
    assert!(
        a <= 1.1 * b,
        "ATE {:.2} cm masked against {:.2} cm unmasked",
        a * 100.0,
        b * 100.0
    );
}
